//! Rig structure: procedural rigs per morphology and imported WebXR hand skins are valid,
//! exportable skins whose rest pose matches θ_d (eq 5–7) or the source file.

use std::path::Path;

use glam::{DQuat, DVec3, Mat4};
use graspxr::grasp::MAX_FINGERS;
use graspxr::grasp::grasper::Grasper;
use graspxr::grasp::shape::{Morphology, reference_tips};
use graspxr::hand::{HandPose, HandRig};
use graspxr::math::Pose;

fn check_structure(rig: &HandRig) {
    rig.validate().expect("valid rig");
    assert_eq!(rig.fingers.len(), rig.morphology.fingers());
    // Acyclic: walking up from any joint reaches the wrist in fewer steps than joints.
    for j in 0..rig.joints.len() {
        let (mut k, mut steps) = (j, 0);
        while let Some(p) = rig.joints[k].parent {
            k = p;
            steps += 1;
            assert!(steps < rig.joints.len(), "cycle at {}", rig.joints[j].name);
        }
        assert_eq!(k, rig.wrist);
    }
    let m = &rig.mesh;
    for w in &m.weights {
        assert!((w.iter().sum::<f32>() - 1.0).abs() <= 1e-5);
    }
    assert!(
        m.joints
            .iter()
            .flatten()
            .all(|&j| (j as usize) < rig.joints.len())
    );
    for (ib, bind) in m.inverse_bind.iter().zip(rig.bind_poses()) {
        let b =
            Mat4::from_rotation_translation(bind.rotation.as_quat(), bind.translation.as_vec3());
        assert!((*ib * b).abs_diff_eq(Mat4::IDENTITY, 1e-5), "{ib:?}");
    }
}

#[test]
fn procedural_rigs_are_valid_and_rest_near_reference_tips() {
    for m in Morphology::ALL {
        let rig = HandRig::procedural(m);
        check_structure(&rig);
        let expected_joints = match m {
            Morphology::Human => 25, // WebXR layout
            Morphology::Tripod | Morphology::Pinch | Morphology::Finger => 1 + m.fingers() * 4,
            Morphology::Claw => 1 + m.fingers() * 3,
        };
        assert_eq!(rig.joints.len(), expected_joints, "{m}");
        assert!(!rig.mesh.indices.is_empty());
        let g = Grasper {
            pose: Pose::new(DQuat::from_rotation_x(0.4), DVec3::new(0.1, 1.0, -0.2)),
            aperture: 0.06,
            pointing: DVec3::NEG_Z,
        };
        let mut tips = [Pose::IDENTITY; MAX_FINGERS];
        reference_tips(&g, &m.default_shape(), &mut tips);
        let rest = rig.rest_pose(&g.pose);
        for (f, tip) in tips.iter().take(m.fingers()).enumerate() {
            let at = rig.fingertip_world(&rest, f);
            let d = (at.translation - tip.translation).length();
            assert!(d < 0.03, "{m} finger {f}: rest tip {d} m from θ_d");
            // Pad faces the grasp axis at rest (within 60°).
            assert!(
                (at.rotation * DVec3::Z).dot(tip.rotation * DVec3::Z) > 0.5,
                "{m} {f}"
            );
        }
    }
}

/// Node world poses straight from the file (independent of the importer).
fn gltf_joint_worlds(path: &Path) -> Vec<(String, DVec3)> {
    let bytes = std::fs::read(path).expect("read");
    let g = gltf::Gltf::from_slice(&bytes).expect("parse");
    let nodes: Vec<gltf::Node> = g.document.nodes().collect();
    let mut parent = vec![None; nodes.len()];
    for n in &nodes {
        for c in n.children() {
            parent[c.index()] = Some(n.index());
        }
    }
    let skin = g.document.skins().next().expect("skin");
    skin.joints()
        .map(|j| {
            let mut m = Mat4::IDENTITY;
            let mut k = Some(j.index());
            while let Some(i) = k {
                m = Mat4::from_cols_array_2d(&nodes[i].transform().matrix()) * m;
                k = parent[i];
            }
            (
                j.name().unwrap_or("").to_owned(),
                m.w_axis.truncate().as_dvec3(),
            )
        })
        .collect()
}

#[test]
fn generic_webxr_hands_import_with_a_rebuilt_hierarchy() {
    // The repository's copies (assets/hands/README.md): present in every clone.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands");
    for side in ["left", "right"] {
        let path = dir.join(format!("generic-hand-{side}.glb"));
        let rig = HandRig::from_gltf(&path).expect("import");
        check_structure(&rig);
        assert_eq!(rig.joints.len(), 25);
        assert_eq!(rig.joints[rig.wrist].name, "wrist");
        assert_eq!(rig.fingers.len(), 5);
        for (c, len) in rig.fingers.iter().zip([4, 5, 5, 5, 5]) {
            assert_eq!(c.joints.len(), len, "{side} {}", c.name);
            assert!(rig.joints[*c.joints.last().unwrap()].name.ends_with("-tip"));
        }
        let src = gltf_joint_worlds(&path);
        let wrist = src.iter().find(|(n, _)| n == "wrist").expect("wrist").1;
        let bytes = std::fs::read(&path).unwrap();
        let g = gltf::Gltf::from_slice(&bytes).unwrap();
        let wnode = g
            .document
            .nodes()
            .find(|n| n.name() == Some("wrist"))
            .unwrap();
        let (_, r, _) = wnode.transform().decomposed();
        let wrot = DQuat::from_xyzw(r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64).normalize();
        // The armature is untransformed in these assets, so the wrist node pose is its world pose.
        let pose = HandPose::from_angles(Pose::new(wrot, wrist), vec![DVec3::ZERO; 25]);
        let mut worlds = Vec::new();
        rig.joint_world_poses(&pose, &mut worlds);
        for (j, joint) in rig.joints.iter().enumerate() {
            let want = src.iter().find(|(n, _)| *n == joint.name).expect("name").1;
            assert!(
                (worlds[j].translation - want).length() < 1e-5,
                "{side} {}",
                joint.name
            );
        }
        for (f, c) in rig.fingers.iter().enumerate() {
            let tip = rig.fingertip_world(&pose, f).translation;
            let want = src
                .iter()
                .find(|(n, _)| *n == rig.joints[*c.joints.last().unwrap()].name)
                .unwrap()
                .1;
            assert!((tip - want).length() < 1e-5, "{side} finger {f}");
        }
    }
}

#[test]
fn bad_files_give_one_line_errors() {
    let dir = std::env::temp_dir().join(format!("graspxr-hand-rigs-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let missing = dir.join("nope.glb");
    let junk = dir.join("junk.glb");
    std::fs::write(&junk, b"glTF\x02\x00\x00\x00garbage").unwrap();
    let noskin = dir.join("noskin.gltf");
    std::fs::write(
        &noskin,
        br#"{"asset":{"version":"2.0"},"nodes":[{"name":"wrist"}]}"#,
    )
    .unwrap();
    for (p, what) in [
        (&missing, "cannot read"),
        (&junk, "not a valid"),
        (&noskin, "no skin"),
    ] {
        let e = HandRig::from_gltf(p).expect_err("must fail").to_string();
        assert!(
            e.contains(&p.display().to_string()) && e.contains(what),
            "{e}"
        );
        assert!(!e.contains('\n'), "{e}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

/// The hand drawn by default is the WebXR generic right hand compiled into the binary, the
/// same bytes as the repository's file, imported as that file is; the robots' are the
/// procedural rigs, whose smooth skins blend every bending joint with its parent.
#[test]
fn shipped_hands_are_the_embedded_webxr_hand_and_the_procedural_robots() {
    use graspxr::hand::shipped::GENERIC_HAND_RIGHT_GLB;
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/generic-hand-right.glb");
    assert_eq!(
        std::fs::read(&path).expect("assets/hands/generic-hand-right.glb"),
        GENERIC_HAND_RIGHT_GLB,
        "the embedded hand is the repository's file"
    );
    let from_file = HandRig::from_gltf(&path).expect("import");
    let shipped = HandRig::shipped(Morphology::Human);
    check_structure(&shipped);
    assert_eq!(shipped.joints.len(), 25);
    assert_eq!(shipped.mesh.indices.len(), from_file.mesh.indices.len());
    assert_eq!(shipped.mesh.positions, from_file.mesh.positions);
    assert!(
        (shipped.wrist_offset.translation - from_file.wrist_offset.translation).length() < 1e-12,
        "same fitted wrist"
    );
    // 2314 triangles, as the asset's licence table says.
    assert_eq!(shipped.mesh.indices.len() / 3, 2314);
    for m in [
        Morphology::Tripod,
        Morphology::Claw,
        Morphology::Pinch,
        Morphology::Finger,
    ] {
        let rig = HandRig::shipped(m);
        check_structure(&rig);
        assert_eq!(rig.joints.len(), HandRig::procedural(m).joints.len());
        // Smooth: every DoF joint of every finger shares vertices with its parent joint
        // (weights on both sides of the joint), so the skin folds round it.
        for c in &rig.fingers {
            for &j in c.joints.iter().filter(|&&j| rig.joints[j].limits.dof() > 0) {
                let parent = rig.joints[j].parent.unwrap() as u16;
                let shared = rig
                    .mesh
                    .joints
                    .iter()
                    .zip(&rig.mesh.weights)
                    .filter(|(js, ws)| {
                        let w = |k: u16| -> f32 {
                            js.iter()
                                .zip(ws.iter())
                                .filter(|(a, _)| **a == k)
                                .map(|(_, w)| *w)
                                .sum()
                        };
                        w(j as u16) > 0.2 && w(parent) > 0.2
                    })
                    .count();
                assert!(
                    shared >= 16,
                    "{m} {}: only {shared} vertices blend it with its parent",
                    rig.joints[j].name
                );
            }
        }
    }
}
