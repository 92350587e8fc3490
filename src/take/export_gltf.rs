//! GLB export of a take for review in any glTF viewer (Blender, three.js, model-viewer).
//!
//! One file holds the hand as a skinned mesh on a joint hierarchy plus one node per object,
//! all animated on one timeline. glTF is f32 and metres, right-handed, y-up by convention;
//! graspxr's world frame is exported as is (no axis swap), so a take's numbers and the file's
//! numbers agree.
//!
//! The exporter writes only what the Khronos validator accepts (the test
//! `export_glb_validates` runs it): unit quaternions and normals, normalised skin weights,
//! strictly increasing key times starting at 0, exact accessor min/max.

use super::TakeError;
use crate::geom::mesh::TriMesh;
use crate::hand::rig::{HandPose, HandRig};
use crate::math::Pose;
use glam::{DMat4, DQuat, Mat4};
use gltf::json;
use json::accessor::{ComponentType, GenericComponentType, Type};
use json::animation::{Channel, Interpolation, Property, Sampler, Target};
use json::buffer::Target as BufTarget;
use json::validation::{Checked::Valid, USize64};
use json::{Accessor, Index, Node, Root};
use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

/// One object to export: its name, its mesh (object frame) and its world pose over time
/// (seconds on the take's clock).
pub type ObjectTrack<'a> = (String, &'a TriMesh, Vec<(f64, Pose)>);

/// Writes `path` as one binary glTF: the rig's skeleton, skin and skinned mesh animated by
/// `hand_frames`, and one mesh node per object animated by its pose track.
///
/// `HandPose::wrist` drives a root node "hand" above the skeleton; each joint's animated
/// local rotation is `rest.rotation · rotations[j]` (the pose's rotations are relative to the
/// rest orientation, about the joint's own axes). Times are seconds on the take's clock and
/// are shifted so the earliest key is 0; keys not strictly after the previous one (in f32)
/// are dropped, as glTF requires.
pub fn export_glb(
    path: impl AsRef<Path>,
    rig: &HandRig,
    hand_frames: &[(f64, HandPose)],
    objects: &[ObjectTrack<'_>],
) -> Result<(), TakeError> {
    let path = path.as_ref();
    let invalid = |reason: String| TakeError::InvalidInput {
        path: path.to_path_buf(),
        reason: format!("cannot export GLB: {reason}"),
    };
    check_rig(rig, hand_frames).map_err(invalid)?;
    for (name, mesh, track) in objects {
        check_object(name, mesh, track).map_err(invalid)?;
    }
    let glb = build(rig, hand_frames, objects).map_err(invalid)?;
    std::fs::write(path, glb).map_err(|source| TakeError::Write {
        path: path.to_path_buf(),
        source,
    })
}

fn check_rig(rig: &HandRig, frames: &[(f64, HandPose)]) -> Result<(), String> {
    let n = rig.joints.len();
    if n == 0 || rig.wrist >= n {
        return Err(format!("rig has {n} joints and wrist index {}", rig.wrist));
    }
    for (j, joint) in rig.joints.iter().enumerate() {
        // Walking up at most n steps from every joint rules out both bad indices and cycles.
        let mut at = joint.parent;
        for _ in 0..=n {
            match at {
                None => break,
                Some(p) if p >= n => return Err(format!("joint {j} has parent {p} of {n}")),
                Some(p) => at = rig.joints[p].parent,
            }
        }
        if at.is_some() {
            return Err(format!("joint {j} ({}) is on a parent cycle", joint.name));
        }
        if !joint.rest.is_finite() {
            return Err(format!(
                "joint {j} ({}) has a non-finite rest pose",
                joint.name
            ));
        }
    }
    let m = &rig.mesh;
    let v = m.positions.len();
    if v > 0 {
        if (!m.normals.is_empty() && m.normals.len() != v)
            || m.joints.len() != v
            || m.weights.len() != v
        {
            return Err(format!(
                "skinned mesh has {v} positions but {} normals, {} joint sets, {} weight sets",
                m.normals.len(),
                m.joints.len(),
                m.weights.len()
            ));
        }
        if m.indices.is_empty() || !m.indices.len().is_multiple_of(3) {
            return Err(format!("skinned mesh has {} indices", m.indices.len()));
        }
        if m.indices.iter().any(|&i| i as usize >= v) {
            return Err("skinned mesh index out of range".into());
        }
        if m.joints.iter().flatten().any(|&j| j as usize >= n) {
            return Err(format!("skinned mesh references a joint past {n}"));
        }
        if m.positions.iter().flatten().any(|x| !x.is_finite()) {
            return Err("skinned mesh has non-finite positions".into());
        }
        if !m.inverse_bind.is_empty() && m.inverse_bind.len() != n {
            return Err(format!(
                "{} inverse bind matrices for {n} joints",
                m.inverse_bind.len()
            ));
        }
    }
    for (k, (t, pose)) in frames.iter().enumerate() {
        if pose.rotations.len() != n {
            return Err(format!(
                "hand frame {k} has {} rotations for {n} joints",
                pose.rotations.len()
            ));
        }
        if !t.is_finite()
            || !pose.wrist.is_finite()
            || !pose.rotations.iter().all(|q| q.is_finite())
        {
            return Err(format!("hand frame {k} has non-finite values"));
        }
    }
    Ok(())
}

fn check_object(name: &str, mesh: &TriMesh, track: &[(f64, Pose)]) -> Result<(), String> {
    if mesh.vertices.is_empty() || mesh.triangles.is_empty() {
        return Err(format!("object {name} has an empty mesh"));
    }
    let v = mesh.vertices.len();
    if mesh.triangles.iter().flatten().any(|&i| i as usize >= v) {
        return Err(format!("object {name}: triangle index out of range"));
    }
    if !mesh.vertices.iter().all(|p| p.is_finite()) {
        return Err(format!("object {name}: non-finite vertex"));
    }
    if !track.iter().all(|(t, p)| t.is_finite() && p.is_finite()) {
        return Err(format!("object {name}: non-finite pose or time"));
    }
    Ok(())
}

/// Binary buffer under construction plus the JSON that describes it.
struct Builder {
    root: Root,
    bin: Vec<u8>,
}

impl Builder {
    /// Appends one tightly packed buffer view (4-byte aligned, as every component here is).
    fn view(&mut self, bytes: &[u8], target: Option<BufTarget>) -> Index<json::buffer::View> {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        self.root.push(json::buffer::View {
            buffer: Index::new(0),
            byte_length: USize64::from(bytes.len()),
            byte_offset: Some(USize64::from(offset)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    fn accessor(
        &mut self,
        bytes: &[u8],
        count: usize,
        component: ComponentType,
        type_: Type,
        target: Option<BufTarget>,
        bounds: Option<(Vec<f32>, Vec<f32>)>,
    ) -> Index<Accessor> {
        let view = self.view(bytes, target);
        let (min, max) = match bounds {
            Some((lo, hi)) => (Some(lo.into()), Some(hi.into())),
            None => (None, None),
        };
        self.root.push(Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    /// f32 elements of `N` components; `bounds` adds the exact per-component min/max.
    fn floats<const N: usize>(
        &mut self,
        data: &[[f32; N]],
        type_: Type,
        target: Option<BufTarget>,
        bounds: bool,
    ) -> Index<Accessor> {
        let bytes: Vec<u8> = data
            .iter()
            .flatten()
            .flat_map(|x| x.to_le_bytes())
            .collect();
        let minmax = bounds.then(|| {
            let mut lo = [f32::INFINITY; N];
            let mut hi = [f32::NEG_INFINITY; N];
            for e in data {
                for c in 0..N {
                    lo[c] = lo[c].min(e[c]);
                    hi[c] = hi[c].max(e[c]);
                }
            }
            (lo.to_vec(), hi.to_vec())
        });
        self.accessor(
            &bytes,
            data.len(),
            ComponentType::F32,
            type_,
            target,
            minmax,
        )
    }

    fn indices(&mut self, indices: &[u32]) -> Index<Accessor> {
        let bytes: Vec<u8> = indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let target = Some(BufTarget::ElementArrayBuffer);
        self.accessor(
            &bytes,
            indices.len(),
            ComponentType::U32,
            Type::Scalar,
            target,
            None,
        )
    }
}

/// One animation track: key times (already shifted and filtered) and poses.
struct Track<'a, T> {
    keys: Vec<(f32, &'a T)>,
}

impl<'a, T> Track<'a, T> {
    fn new(samples: impl Iterator<Item = (f64, &'a T)>, t0: f64) -> Self {
        let mut keys: Vec<(f32, &T)> = Vec::new();
        for (t, v) in samples {
            let t = (t - t0) as f32;
            if keys.last().is_none_or(|&(prev, _)| t > prev) {
                keys.push((t.max(0.0), v));
            }
        }
        Self { keys }
    }
}

fn quat(q: DQuat) -> [f32; 4] {
    let q = q.normalize().as_quat().normalize();
    q.to_array()
}

fn vec3(v: glam::DVec3) -> [f32; 3] {
    v.as_vec3().to_array()
}

fn build(
    rig: &HandRig,
    hand_frames: &[(f64, HandPose)],
    objects: &[ObjectTrack<'_>],
) -> Result<Vec<u8>, String> {
    let mut b = Builder {
        root: Root {
            asset: json::Asset {
                generator: Some(format!("graspxr {}", env!("CARGO_PKG_VERSION"))),
                ..Default::default()
            },
            ..Default::default()
        },
        bin: Vec::new(),
    };
    let t0 = hand_frames
        .first()
        .map(|f| f.0)
        .into_iter()
        .chain(objects.iter().filter_map(|o| o.2.first().map(|k| k.0)))
        .fold(f64::INFINITY, f64::min);
    let t0 = if t0.is_finite() { t0 } else { 0.0 };
    let mut channels = Vec::new();
    let mut samplers = Vec::new();
    let mut animate = |node: Index<Node>, times: Index<Accessor>, out, path| {
        let sampler = Index::push(
            &mut samplers,
            Sampler {
                extensions: None,
                extras: Default::default(),
                input: times,
                interpolation: Valid(Interpolation::Linear),
                output: out,
            },
        );
        channels.push(Channel {
            sampler,
            target: Target {
                extensions: None,
                extras: Default::default(),
                node,
                path: Valid(path),
            },
            extensions: None,
            extras: Default::default(),
        });
    };

    // Hand root (wrist pose in the world) and the joint hierarchy below it.
    let hand_track = Track::new(hand_frames.iter().map(|(t, p)| (*t, p)), t0);
    let first = hand_track.keys.first().map(|k| k.1);
    let hand_root = b.root.push(Node {
        name: Some("hand".into()),
        translation: first.map(|p| vec3(p.wrist.translation)),
        rotation: first.map(|p| json::scene::UnitQuaternion(quat(p.wrist.rotation))),
        ..Default::default()
    });
    let base = b.root.nodes.len() as u32;
    let joint_node = |j: usize| Index::<Node>::new(base + j as u32);
    for (j, joint) in rig.joints.iter().enumerate() {
        let children: Vec<Index<Node>> = (0..rig.joints.len())
            .filter(|&c| rig.joints[c].parent == Some(j))
            .map(joint_node)
            .collect();
        let rotation = first.map_or(joint.rest.rotation, |p| {
            joint.rest.rotation * p.rotations[j]
        });
        b.root.push(Node {
            name: Some(joint.name.clone()),
            translation: Some(vec3(joint.rest.translation)),
            rotation: Some(json::scene::UnitQuaternion(quat(rotation))),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }
    let roots: Vec<Index<Node>> = (0..rig.joints.len())
        .filter(|&j| rig.joints[j].parent.is_none())
        .map(joint_node)
        .collect();
    b.root.nodes[hand_root.value()].children = Some(roots);
    let mut scene_nodes = vec![hand_root];

    if !hand_track.keys.is_empty() {
        let times: Vec<[f32; 1]> = hand_track.keys.iter().map(|k| [k.0]).collect();
        let input = b.floats(&times, Type::Scalar, None, true);
        let tr: Vec<[f32; 3]> = hand_track
            .keys
            .iter()
            .map(|k| vec3(k.1.wrist.translation))
            .collect();
        let out = b.floats(&tr, Type::Vec3, None, false);
        animate(hand_root, input, out, Property::Translation);
        let rot: Vec<[f32; 4]> = hand_track
            .keys
            .iter()
            .map(|k| quat(k.1.wrist.rotation))
            .collect();
        let out = b.floats(&rot, Type::Vec4, None, false);
        animate(hand_root, input, out, Property::Rotation);
        for (j, joint) in rig.joints.iter().enumerate() {
            let rot: Vec<[f32; 4]> = hand_track
                .keys
                .iter()
                .map(|k| quat(joint.rest.rotation * k.1.rotations[j]))
                .collect();
            let out = b.floats(&rot, Type::Vec4, None, false);
            animate(joint_node(j), input, out, Property::Rotation);
        }
    }

    // Skin and skinned mesh. The mesh node sits at the scene root without a transform: glTF
    // ignores a skinned mesh node's own transform, and the validator warns about one.
    if !rig.mesh.positions.is_empty() {
        let m = &rig.mesh;
        let ibm: Vec<[f32; 16]> = if m.inverse_bind.is_empty() {
            rest_inverse_binds(rig)
        } else {
            m.inverse_bind.iter().map(Mat4::to_cols_array).collect()
        };
        let ibm = b.floats(&ibm, Type::Mat4, None, false);
        let skin = b.root.push(json::Skin {
            extensions: None,
            extras: Default::default(),
            inverse_bind_matrices: Some(ibm),
            joints: (0..rig.joints.len()).map(joint_node).collect(),
            name: Some("hand-skin".into()),
            skeleton: Some(joint_node(rig.wrist)),
        });
        let mut attributes = BTreeMap::new();
        let pos = b.floats(&m.positions, Type::Vec3, Some(BufTarget::ArrayBuffer), true);
        attributes.insert(Valid(json::mesh::Semantic::Positions), pos);
        if !m.normals.is_empty() {
            let normals: Vec<[f32; 3]> = m.normals.iter().map(|n| unit_normal(*n)).collect();
            let nrm = b.floats(&normals, Type::Vec3, Some(BufTarget::ArrayBuffer), false);
            attributes.insert(Valid(json::mesh::Semantic::Normals), nrm);
        }
        let (joints, weights) = skin_influences(m.joints.as_slice(), &m.weights, rig.wrist as u16);
        let jbytes: Vec<u8> = joints
            .iter()
            .flatten()
            .flat_map(|j| j.to_le_bytes())
            .collect();
        let target = Some(BufTarget::ArrayBuffer);
        let jnt = b.accessor(
            &jbytes,
            joints.len(),
            ComponentType::U16,
            Type::Vec4,
            target,
            None,
        );
        attributes.insert(Valid(json::mesh::Semantic::Joints(0)), jnt);
        let wgt = b.floats(&weights, Type::Vec4, target, false);
        attributes.insert(Valid(json::mesh::Semantic::Weights(0)), wgt);
        let indices = b.indices(&m.indices);
        let mesh = b.root.push(mesh_with(attributes, indices, "hand-mesh"));
        scene_nodes.push(b.root.push(Node {
            name: Some("hand-mesh".into()),
            mesh: Some(mesh),
            skin: Some(skin),
            ..Default::default()
        }));
    }

    // Objects: a mesh node each, with translation + rotation channels.
    for (name, tri, track) in objects {
        let positions: Vec<[f32; 3]> = tri.vertices.iter().map(|v| vec3(*v)).collect();
        let pos = b.floats(&positions, Type::Vec3, Some(BufTarget::ArrayBuffer), true);
        let indices: Vec<u32> = tri.triangles.iter().flatten().copied().collect();
        let indices = b.indices(&indices);
        let attributes = BTreeMap::from([(Valid(json::mesh::Semantic::Positions), pos)]);
        let mesh = b.root.push(mesh_with(attributes, indices, name));
        let keys = Track::new(track.iter().map(|(t, p)| (*t, p)), t0);
        let first = keys.keys.first().map(|k| k.1);
        let node = b.root.push(Node {
            name: Some(name.clone()),
            mesh: Some(mesh),
            translation: first.map(|p| vec3(p.translation)),
            rotation: first.map(|p| json::scene::UnitQuaternion(quat(p.rotation))),
            ..Default::default()
        });
        scene_nodes.push(node);
        if !keys.keys.is_empty() {
            let times: Vec<[f32; 1]> = keys.keys.iter().map(|k| [k.0]).collect();
            let input = b.floats(&times, Type::Scalar, None, true);
            let tr: Vec<[f32; 3]> = keys.keys.iter().map(|k| vec3(k.1.translation)).collect();
            let out = b.floats(&tr, Type::Vec3, None, false);
            animate(node, input, out, Property::Translation);
            let rot: Vec<[f32; 4]> = keys.keys.iter().map(|k| quat(k.1.rotation)).collect();
            let out = b.floats(&rot, Type::Vec4, None, false);
            animate(node, input, out, Property::Rotation);
        }
    }

    if !channels.is_empty() {
        b.root.push(json::Animation {
            extensions: None,
            extras: Default::default(),
            channels,
            name: Some("take".into()),
            samplers,
        });
    }
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("take".into()),
        nodes: scene_nodes,
    });
    b.root.scene = Some(scene);
    while !b.bin.len().is_multiple_of(4) {
        b.bin.push(0);
    }
    b.root.push(json::Buffer {
        byte_length: USize64::from(b.bin.len()),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let json = b.root.to_string().map_err(|e| format!("glTF JSON: {e}"))?;
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0, // computed by to_vec
        },
        json: Cow::Owned(json.into_bytes()),
        bin: Some(Cow::Owned(b.bin)),
    };
    glb.to_vec().map_err(|e| format!("GLB container: {e}"))
}

fn mesh_with(
    attributes: BTreeMap<json::validation::Checked<json::mesh::Semantic>, Index<Accessor>>,
    indices: Index<Accessor>,
    name: &str,
) -> json::Mesh {
    json::Mesh {
        extensions: None,
        extras: Default::default(),
        name: Some(name.to_owned()),
        primitives: vec![json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(indices),
            material: None,
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        }],
        weights: None,
    }
}

/// Inverse bind matrices of the rest pose, for rigs that do not supply their own: joint j's
/// rest transform relative to the hand root, inverted.
fn rest_inverse_binds(rig: &HandRig) -> Vec<[f32; 16]> {
    (0..rig.joints.len())
        .map(|j| {
            let mut m = DMat4::IDENTITY;
            let mut at = Some(j);
            // check_rig ruled out cycles, so this walk ends within joints.len() steps.
            for _ in 0..rig.joints.len() {
                let Some(k) = at else { break };
                let rest = &rig.joints[k].rest;
                m = DMat4::from_rotation_translation(rest.rotation.normalize(), rest.translation)
                    * m;
                at = rig.joints[k].parent;
            }
            m.inverse().as_mat4().to_cols_array()
        })
        .collect()
}

/// glTF requires unit normals; a degenerate normal is replaced by +z rather than failing.
fn unit_normal(n: [f32; 3]) -> [f32; 3] {
    glam::Vec3::from(n)
        .try_normalize()
        .unwrap_or(glam::Vec3::Z)
        .to_array()
}

/// Weights normalised to sum 1 and unused slots (weight 0) pointing at joint 0, as the
/// validator requires; a vertex with no influence at all is bound to the wrist.
fn skin_influences(
    joints: &[[u16; 4]],
    weights: &[[f32; 4]],
    wrist: u16,
) -> (Vec<[u16; 4]>, Vec<[f32; 4]>) {
    joints
        .iter()
        .zip(weights)
        .map(|(j, w)| {
            let w = w.map(|x| if x.is_finite() && x > 0.0 { x } else { 0.0 });
            let sum: f32 = w.iter().sum();
            if sum <= 0.0 {
                return ([wrist, 0, 0, 0], [1.0, 0.0, 0.0, 0.0]);
            }
            let w = w.map(|x| x / sum);
            let j = std::array::from_fn(|k| if w[k] > 0.0 { j[k] } else { 0 });
            (j, w)
        })
        .unzip()
}
