//! The GLB exporter's output passes the Khronos glTF-Validator with zero errors.
//!
//! Needs Node.js and the npm package `gltf-validator` (scripts/test.sh installs it into
//! tools/node_modules). Without them this test fails and says so: a silently skipped
//! validator would let invalid exports through.

use glam::{DQuat, DVec3, Mat4};
use graspxr::geom::shapes::boxed;
use graspxr::grasp::shape::Morphology;
use graspxr::hand::rig::{FingerChain, HandPose, HandRig, Joint, JointLimits, SkinnedMesh};
use graspxr::math::Pose;
use graspxr::take::export_glb;
use std::path::Path;
use std::process::Command;

/// A wrist and two fingers of three joints each, skinned by an 8-vertex box.
fn synthetic_rig() -> HandRig {
    let mut joints = vec![Joint {
        name: "wrist".into(),
        parent: None,
        rest: Pose::IDENTITY,
        limits: JointLimits::FIXED,
    }];
    let mut fingers = Vec::new();
    for (f, x) in [("thumb", 0.02), ("index", -0.02)] {
        let mut chain = Vec::new();
        for (k, len) in [0.06, 0.03, 0.025].into_iter().enumerate() {
            let parent = chain.last().copied().unwrap_or(0);
            let offset = if k == 0 {
                DVec3::new(x, len, 0.0)
            } else {
                DVec3::new(0.0, len, 0.0)
            };
            chain.push(joints.len());
            joints.push(Joint {
                name: format!("{f}-{k}"),
                parent: Some(parent),
                rest: Pose::new(DQuat::from_rotation_z(0.1 * x.signum()), offset),
                limits: JointLimits {
                    min: DVec3::splat(-1.5),
                    max: DVec3::splat(1.5),
                },
            });
        }
        fingers.push(FingerChain {
            name: f.into(),
            joints: chain,
            tip_offset: DVec3::new(0.0, 0.02, 0.0),
            tip_rotation: DQuat::IDENTITY,
        });
    }
    // Global rest transforms, for the inverse bind matrices.
    let mut global = vec![Pose::IDENTITY; joints.len()];
    for j in 0..joints.len() {
        global[j] = match joints[j].parent {
            Some(p) => global[p].mul_pose(&joints[j].rest),
            None => joints[j].rest,
        };
    }
    let inverse_bind = global
        .iter()
        .map(|g| {
            let inv = g.inverse();
            Mat4::from_rotation_translation(inv.rotation.as_quat(), inv.translation.as_vec3())
        })
        .collect();
    // Box corners: bottom ones on the wrist, top ones split between the last two joints of
    // the finger on their side.
    let mut positions = Vec::new();
    let mut normals = Vec::new();
    let mut skin_joints = Vec::new();
    let mut weights = Vec::new();
    for corner in 0..8u32 {
        let (x, y, z) = (corner & 1, (corner >> 1) & 1, (corner >> 2) & 1);
        let p = [
            (x as f32 - 0.5) * 0.05,
            y as f32 * 0.13,
            (z as f32 - 0.5) * 0.02,
        ];
        positions.push(p);
        let n = glam::Vec3::new(x as f32 - 0.5, y as f32 - 0.5, z as f32 - 0.5).normalize();
        normals.push(n.to_array());
        if y == 0 {
            skin_joints.push([0, 0, 0, 0]);
            weights.push([1.0, 0.0, 0.0, 0.0]);
        } else {
            let tip = if x == 1 { 3 } else { 6 };
            skin_joints.push([tip, tip - 1, 0, 0]);
            weights.push([0.7, 0.3, 0.0, 0.0]);
        }
    }
    #[rustfmt::skip]
    let indices = vec![
        0, 2, 1, 1, 2, 3, // z = 0
        4, 5, 6, 5, 7, 6, // z = 1
        0, 1, 4, 1, 5, 4, // y = 0
        2, 6, 3, 3, 6, 7, // y = 1
        0, 4, 2, 2, 4, 6, // x = 0
        1, 3, 5, 3, 7, 5, // x = 1
    ];
    HandRig {
        morphology: Morphology::Pinch,
        joints,
        wrist: 0,
        fingers,
        wrist_offset: Pose::from_translation(DVec3::new(0.0, -0.08, 0.0)),
        mesh: SkinnedMesh {
            positions,
            normals,
            joints: skin_joints,
            weights,
            indices,
            inverse_bind,
        },
    }
}

fn validator_script() -> std::path::PathBuf {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let installed = root.join("tools/node_modules/gltf-validator");
    assert!(
        installed.exists(),
        "the Khronos glTF-Validator is not installed ({} missing): run scripts/test.sh, which \
         installs it with `npm install --prefix tools`",
        installed.display()
    );
    root.join("tools/gltf-validate.mjs")
}

#[test]
fn exported_glb_has_no_validator_errors() {
    let script = validator_script();
    let rig = synthetic_rig();
    let n = rig.joints.len();
    // 2 s at 30 Hz: the wrist travels and turns, the fingers curl and open.
    let hand_frames: Vec<(f64, HandPose)> = (0..60)
        .map(|k| {
            let t = 10.0 + k as f64 / 30.0; // take clock, not starting at 0
            let curl = (t * 3.0).sin() * 0.6;
            let wrist = Pose::new(
                DQuat::from_rotation_y(t * 0.5),
                DVec3::new(0.1 * t, 1.0, 0.2),
            );
            let rotations = (0..n)
                .map(|j| {
                    if j == 0 {
                        DQuat::IDENTITY
                    } else {
                        DQuat::from_rotation_x(curl)
                    }
                })
                .collect();
            let angles = vec![DVec3::ZERO; n];
            (
                t,
                HandPose {
                    wrist,
                    rotations,
                    angles,
                },
            )
        })
        .collect();
    let cube = boxed(DVec3::splat(0.025), 1).expect("cube mesh");
    let cube_track: Vec<(f64, Pose)> = (0..120)
        .map(|k| {
            let t = 10.0 + k as f64 / 60.0;
            (
                t,
                Pose::new(
                    DQuat::from_rotation_z(t),
                    DVec3::new(0.0, 1.0 + 0.05 * t.sin(), 0.3),
                ),
            )
        })
        .collect();
    let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("export-test.glb");
    export_glb(
        &out,
        &rig,
        &hand_frames,
        &[("cube".to_string(), &cube, cube_track)],
    )
    .expect("export");

    // Structure, read back with the gltf crate.
    let bytes = std::fs::read(&out).unwrap();
    let doc = gltf::Gltf::from_slice(&bytes).expect("gltf parses the GLB");
    let skin = doc.skins().next().expect("a skin");
    assert_eq!(skin.joints().count(), n);
    let anim = doc.animations().next().expect("an animation");
    assert_eq!(
        anim.channels().count(),
        n + 2 + 2,
        "joints + hand root T/R + cube T/R"
    );
    assert_eq!(doc.meshes().count(), 2);

    let run = Command::new("node").arg(&script).arg(&out).output();
    let run = run.unwrap_or_else(|e| {
        panic!("cannot run node ({e}): install Node.js 20+ and run scripts/test.sh")
    });
    let stdout = String::from_utf8_lossy(&run.stdout);
    let stderr = String::from_utf8_lossy(&run.stderr);
    let report: serde_json::Value = serde_json::from_str(&stdout)
        .unwrap_or_else(|e| panic!("validator printed no report ({e}); stderr: {stderr}"));
    println!("{report:#}");
    assert_eq!(report["numErrors"], 0, "glTF-Validator errors: {report:#}");
    assert!(
        run.status.success(),
        "validator exit status {:?}",
        run.status
    );
}
