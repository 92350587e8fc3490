//! Import of any glTF/GLB skin whose joint names are WebXR/OpenXR hand joints
//! (`wrist`, `thumb-metacarpal`, …, `pinky-finger-tip`; or `XR_HAND_JOINT_INDEX_PROXIMAL_EXT`).
//!
//! Why rebuild the hierarchy: such assets (e.g. the WebXR generic hands) are often *flat*, every
//! joint a child of the armature, which is fine for a tracked hand that sets every joint's
//! world pose but useless for IK (§4.5), where a finger is a chain hanging from the wrist. So the
//! parents are taken from the names (wrist → metacarpal → proximal → intermediate → distal →
//! tip; the thumb has no intermediate), each joint's rest is re-expressed relative to its new
//! parent from the world bind pose, and the mesh is re-expressed in the wrist frame (the rig's
//! mesh space) with inverse bind matrices recomputed for the new hierarchy.
//!
//! The joints keep their source axes (WebXR: −Z distal, +Y dorsal), so tracked joint poses can
//! drive the rig directly; in these axes flexion is a *negative* x rotation, which the limits
//! below encode. Left hands import fine, but θ_d is right-handed: mirror the shape (negate φ)
//! for them.

use std::path::Path;

use glam::{DMat3, DMat4, DQuat, DVec3};

use super::procedural::human_wrist_offset;
use super::rig::{FingerChain, HandRig, Joint, JointLimits, SkinnedMesh, pose_to_mat4};
use super::wrist_fit::fit_wrist_offset;
use crate::grasp::shape::Morphology;
use crate::math::Pose;

/// Why a rig could not be built from a file: one line naming the file and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a valid glTF/GLB: {msg}")]
    Parse { path: String, msg: String },
    #[error("{path}: {what}")]
    Invalid { path: String, what: String },
}

const FINGERS: [&str; 5] = ["thumb", "index", "middle", "ring", "little"];
const BONES: [&str; 5] = ["metacarpal", "proximal", "intermediate", "distal", "tip"];

/// What a joint name denotes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Role {
    Wrist,
    Palm,
    Bone { finger: usize, bone: usize },
    Other,
}

/// Classifies a WebXR (`index-finger-phalanx-proximal`) or OpenXR
/// (`XR_HAND_JOINT_INDEX_PROXIMAL_EXT`) joint name by its tokens.
fn role(name: &str) -> Role {
    let lower = name.to_ascii_lowercase();
    let tokens: Vec<&str> = lower
        .split(|c: char| !c.is_ascii_alphanumeric())
        .filter(|t| !t.is_empty())
        .collect();
    let has = |t: &str| tokens.contains(&t);
    if has("wrist") {
        return Role::Wrist;
    }
    if has("palm") {
        return Role::Palm;
    }
    let finger = if has("pinky") || has("little") {
        Some(4)
    } else {
        FINGERS.iter().position(|f| has(f))
    };
    let bone = BONES.iter().position(|b| has(b));
    match (finger, bone) {
        (Some(finger), Some(bone)) => Role::Bone { finger, bone },
        _ => Role::Other,
    }
}

fn node_pose(node: &gltf::Node) -> Pose {
    let (t, r, _scale) = node.transform().decomposed();
    Pose::new(
        DQuat::from_xyzw(r[0] as f64, r[1] as f64, r[2] as f64, r[3] as f64).normalize(),
        DVec3::new(t[0] as f64, t[1] as f64, t[2] as f64),
    )
}

/// Imported limits in WebXR axes (flexion = −x), anatomical ranges about the bind pose.
fn limits(finger: usize, bone: usize) -> JointLimits {
    match (finger, bone) {
        (0, 0) => JointLimits {
            min: DVec3::new(-0.8, -0.6, 0.0),
            max: DVec3::new(0.8, 0.6, 0.0),
        },
        (0, 1) => JointLimits::hinge(-1.0, 0.3),
        (0, 3) => JointLimits::hinge(-1.4, 0.4),
        (_, 1) => JointLimits::flex_spread(-1.6, 0.4, 0.35),
        (_, 2) => JointLimits::hinge(-1.9, 0.1),
        (_, 3) => JointLimits::hinge(-1.4, 0.2),
        _ => JointLimits::FIXED,
    }
}

/// The file's buffers: the GLB blob, base64 data URIs, or files next to it (`dir`; a skin
/// read from memory has none and must be self-contained).
fn buffer_data(
    name: &str,
    dir: Option<&Path>,
    gltf: &gltf::Gltf,
) -> Result<Vec<Vec<u8>>, HandError> {
    let name = name.to_owned();
    let mut out = Vec::new();
    for buffer in gltf.document.buffers() {
        let data = match buffer.source() {
            gltf::buffer::Source::Bin => gltf.blob.clone().unwrap_or_default(),
            gltf::buffer::Source::Uri(uri) => {
                if let Some(rest) = uri.strip_prefix("data:") {
                    let b64 = rest.split_once(";base64,").map(|(_, d)| d).ok_or_else(|| {
                        HandError::Invalid {
                            path: name.clone(),
                            what: "buffer data URI is not base64".into(),
                        }
                    })?;
                    use base64::Engine as _;
                    base64::engine::general_purpose::STANDARD
                        .decode(b64)
                        .map_err(|e| HandError::Invalid {
                            path: name.clone(),
                            what: format!("buffer data URI: {e}"),
                        })?
                } else {
                    let Some(dir) = dir else {
                        return Err(HandError::Invalid {
                            path: name,
                            what: format!(
                                "buffer `{uri}` is an external file; an in-memory skin must be a self-contained GLB"
                            ),
                        });
                    };
                    let file = dir.join(uri);
                    std::fs::read(&file).map_err(|source| HandError::Io {
                        path: file.display().to_string(),
                        source,
                    })?
                }
            }
        };
        if data.len() < buffer.length() {
            return Err(HandError::Invalid {
                path: name,
                what: format!("buffer {} shorter than declared", buffer.index()),
            });
        }
        out.push(data);
    }
    Ok(out)
}

impl HandRig {
    /// Imports a hand skin (module docs). Errors are one line naming the file and what is
    /// missing; malformed files never panic.
    pub fn from_gltf(path: &Path) -> Result<HandRig, HandError> {
        let name = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| HandError::Io {
            path: name.clone(),
            source,
        })?;
        Self::from_gltf_bytes(&bytes, &name, Some(path.parent().unwrap_or(Path::new("."))))
    }

    /// [`Self::from_gltf`] from bytes already in memory (a skin compiled into the binary,
    /// [`super::shipped`]); `name` names it in errors, `dir` is where external buffers
    /// would be (None: the file must be self-contained).
    pub fn from_gltf_bytes(
        bytes: &[u8],
        name: &str,
        dir: Option<&Path>,
    ) -> Result<HandRig, HandError> {
        let name = name.to_owned();
        let invalid = |what: String| HandError::Invalid {
            path: name.clone(),
            what,
        };
        let gltf = gltf::Gltf::from_slice(bytes).map_err(|e| HandError::Parse {
            path: name.clone(),
            msg: e.to_string(),
        })?;
        let buffers = buffer_data(&name, dir, &gltf)?;
        let get = |b: gltf::Buffer| buffers.get(b.index()).map(|d| d.as_slice());
        let doc = &gltf.document;

        // World transforms of all nodes from the scene graph.
        let count = doc.nodes().len();
        let mut parent = vec![None; count];
        for n in doc.nodes() {
            for c in n.children() {
                parent[c.index()] = Some(n.index());
            }
        }
        let local: Vec<Pose> = doc.nodes().map(|n| node_pose(&n)).collect();
        let mut world = vec![None::<Pose>; count];
        for i in 0..count {
            let mut chain = vec![i];
            while let Some(p) = parent[*chain.last().unwrap_or(&i)] {
                if chain.len() > count {
                    return Err(invalid("node hierarchy has a cycle".into()));
                }
                chain.push(p);
            }
            let mut w = Pose::IDENTITY;
            for &k in chain.iter().rev() {
                w = w.mul_pose(&local[k]);
            }
            world[i] = Some(w);
        }
        let world: Vec<Pose> = world.into_iter().map(|w| w.unwrap_or_default()).collect();

        let skin = doc
            .skins()
            .next()
            .ok_or_else(|| invalid("no skin".into()))?;
        let skin_joints: Vec<gltf::Node> = skin.joints().collect();
        let roles: Vec<Role> = skin_joints
            .iter()
            .map(|n| role(n.name().unwrap_or("")))
            .collect();

        // New order: wrist, palm, fingers bone by bone, anything else.
        let find = |r: Role| roles.iter().position(|&x| x == r);
        let wrist_src = find(Role::Wrist).ok_or_else(|| invalid("no wrist joint".into()))?;
        let mut missing = Vec::new();
        for (f, finger) in FINGERS.iter().enumerate() {
            for (b, bone) in BONES.iter().enumerate() {
                if (f, b) != (0, 2) && find(Role::Bone { finger: f, bone: b }).is_none() {
                    missing.push(format!("{finger} {bone}"));
                }
            }
        }
        if !missing.is_empty() {
            return Err(invalid(format!(
                "missing hand joints: {}",
                missing.join(", ")
            )));
        }
        let mut order = vec![wrist_src];
        let mut new_parent = vec![None];
        if let Some(p) = find(Role::Palm) {
            order.push(p);
            new_parent.push(Some(0));
        }
        let mut chains = Vec::new();
        for f in 0..5 {
            let mut prev = 0;
            let mut chain = Vec::new();
            for b in 0..5 {
                if let Some(src) = find(Role::Bone { finger: f, bone: b }) {
                    order.push(src);
                    new_parent.push(Some(prev));
                    prev = order.len() - 1;
                    chain.push(prev);
                }
            }
            chains.push(chain);
        }
        for (i, r) in roles.iter().enumerate() {
            if !order.contains(&i) {
                if *r != Role::Other {
                    return Err(invalid(format!(
                        "duplicate hand joint {:?}",
                        skin_joints[i].name().unwrap_or("")
                    )));
                }
                order.push(i);
                new_parent.push(Some(0));
            }
        }
        let mut remap = vec![0u16; skin_joints.len()];
        for (new, &src) in order.iter().enumerate() {
            remap[src] = new as u16;
        }

        // Bind poses in the wrist frame (the new mesh space).
        let w_wrist = world[skin_joints[wrist_src].index()];
        let to_wrist = w_wrist.inverse();
        let bind: Vec<Pose> = order
            .iter()
            .map(|&src| to_wrist.mul_pose(&world[skin_joints[src].index()]))
            .collect();
        let joints: Vec<Joint> = order
            .iter()
            .enumerate()
            .map(|(new, &src)| {
                let rest = match new_parent[new] {
                    Some(p) => bind[p].inverse().mul_pose(&bind[new]),
                    None => Pose::IDENTITY,
                };
                let lim = match roles[src] {
                    Role::Bone { finger, bone } => limits(finger, bone),
                    _ => JointLimits::FIXED,
                };
                Joint {
                    name: skin_joints[src].name().unwrap_or("").to_owned(),
                    parent: new_parent[new],
                    rest,
                    limits: lim,
                }
            })
            .collect();

        // Skin matrices world_j · IBM_j of the source, to re-express the mesh.
        let ibm: Vec<DMat4> = match skin.reader(get).read_inverse_bind_matrices() {
            Some(it) => it
                .map(|m| glam::Mat4::from_cols_array_2d(&m).as_dmat4())
                .collect(),
            None => vec![DMat4::IDENTITY; skin_joints.len()],
        };
        if ibm.len() != skin_joints.len() {
            return Err(invalid(
                "inverse bind matrix count differs from joint count".into(),
            ));
        }
        let skin_mats: Vec<DMat4> = skin_joints
            .iter()
            .zip(&ibm)
            .map(|(n, m)| {
                let w = world[n.index()];
                DMat4::from_rotation_translation(w.rotation, w.translation) * *m
            })
            .collect();
        let to_wrist_m = DMat4::from_rotation_translation(to_wrist.rotation, to_wrist.translation);

        let mut mesh = SkinnedMesh::default();
        let skinned = doc
            .nodes()
            .filter(|n| n.skin().is_some_and(|s| s.index() == skin.index()))
            .find_map(|n| n.mesh())
            .ok_or_else(|| invalid("no mesh uses the skin".into()))?;
        for prim in skinned.primitives() {
            let reader = prim.reader(get);
            let base = mesh.positions.len() as u32;
            let pos: Vec<[f32; 3]> = reader
                .read_positions()
                .ok_or_else(|| invalid("mesh has no POSITION".into()))?
                .collect();
            let nrm: Vec<[f32; 3]> = match reader.read_normals() {
                Some(it) => it.collect(),
                None => vec![[0.0, 1.0, 0.0]; pos.len()],
            };
            let js: Vec<[u16; 4]> = reader
                .read_joints(0)
                .ok_or_else(|| invalid("mesh has no JOINTS_0".into()))?
                .into_u16()
                .collect();
            let ws: Vec<[f32; 4]> = reader
                .read_weights(0)
                .ok_or_else(|| invalid("mesh has no WEIGHTS_0".into()))?
                .into_f32()
                .collect();
            if nrm.len() != pos.len() || js.len() != pos.len() || ws.len() != pos.len() {
                return Err(invalid("mesh attribute counts differ".into()));
            }
            for v in 0..pos.len() {
                let (j, w) = (js[v], ws[v]);
                if j.iter().any(|&k| k as usize >= skin_joints.len()) {
                    return Err(invalid(format!(
                        "vertex {v} has a joint index out of range"
                    )));
                }
                let sum: f32 = w.iter().sum();
                let w = if sum > 0.0 {
                    w.map(|x| x / sum)
                } else {
                    [1.0, 0.0, 0.0, 0.0]
                };
                let mut m = DMat4::ZERO;
                for k in 0..4 {
                    m += skin_mats[j[k] as usize] * w[k] as f64;
                }
                let m = to_wrist_m * m;
                let p = m.transform_point3(DVec3::from(pos[v].map(f64::from)));
                let n = DMat3::from_mat4(m) * DVec3::from(nrm[v].map(f64::from));
                mesh.positions.push(p.as_vec3().to_array());
                mesh.normals
                    .push(n.normalize_or(DVec3::Y).as_vec3().to_array());
                let j = if sum > 0.0 {
                    j.map(|k| remap[k as usize])
                } else {
                    [0; 4]
                };
                mesh.joints.push(j);
                mesh.weights.push(w);
            }
            match reader.read_indices() {
                Some(it) => {
                    for i in it.into_u32() {
                        if i as usize >= pos.len() {
                            return Err(invalid("index out of range".into()));
                        }
                        mesh.indices.push(base + i);
                    }
                }
                None => mesh.indices.extend(base..base + pos.len() as u32),
            }
        }
        mesh.inverse_bind = bind.iter().map(|b| pose_to_mat4(&b.inverse())).collect();

        let fingers = chains
            .into_iter()
            .enumerate()
            .map(|(f, chain)| {
                // Pad frame at the tip joint: +Y toward the previous joint, +Z = −(dorsal +Y).
                let tip = chain[chain.len() - 1];
                let prev = chain[chain.len().saturating_sub(2)];
                let back = bind[tip].inverse_transform_point(bind[prev].translation);
                let y = back.normalize_or(DVec3::Z);
                let z0 = DVec3::NEG_Y - y * DVec3::NEG_Y.dot(y);
                let z = z0.normalize_or(y.any_orthonormal_vector());
                FingerChain {
                    name: FINGERS[f].into(),
                    joints: chain,
                    tip_offset: DVec3::ZERO,
                    tip_rotation: DQuat::from_mat3(&DMat3::from_cols(y.cross(z), y, z)).normalize(),
                }
            })
            .collect();
        let mut rig = HandRig {
            morphology: Morphology::Human,
            joints,
            wrist: 0,
            fingers,
            // Placeholder until the fit below: the procedural wrist turned into WebXR axes
            // (−Z distal = the procedural +Z turned by π about Y).
            wrist_offset: human_wrist_offset().mul_pose(&Pose::new(
                DQuat::from_rotation_y(std::f64::consts::PI),
                DVec3::ZERO,
            )),
            mesh,
        };
        rig.validate().map_err(invalid)?;
        // The artist's proportions decide where the wrist must sit for θ_d (wrist_fit docs).
        if let Some(fit) = fit_wrist_offset(&rig, &Morphology::Human.default_shape()) {
            rig.wrist_offset = fit.offset;
        }
        Ok(rig)
    }
}
