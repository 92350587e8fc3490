//! Hand rigs: a joint hierarchy with rest pose and limits, finger chains ending at the
//! fingertip (where the compliant fingertip h̃_i must land, §4.5), and a skinned mesh.
//!
//! One type serves procedural rigs (built per morphology, [`super::procedural`]) and imported
//! glTF skins ([`super::gltf_skin`]), so IK, export and the renderer never care where a rig
//! came from.
//!
//! # Conventions (every rig obeys them; [`HandRig::validate`] checks the structural ones)
//! * Joints are stored parents first (`parent < index`), so forward kinematics is one pass.
//! * The root joint is the wrist and its `rest` is the identity: the mesh space *is* the wrist
//!   frame at bind time, and [`HandPose::wrist`] is the wrist joint's world pose before its own
//!   local rotation (which is normally identity too).
//! * A joint's local transform is `rest · R(angles)` with
//!   `R(a) = R_y(a.y) · R_x(a.x) · R_z(a.z)` (spread, then flex, then twist, see
//!   [`joint_rotation`]); [`JointLimits`] bound `a` per axis and an axis with `min == max` is
//!   not a degree of freedom. Procedural bones point along local +Z (distal) with +Y dorsal, so
//!   +x is flexion toward the palm; imported skins keep their own axes (WebXR: −Z distal).

use crate::grasp::shape::Morphology;
use crate::math::Pose;
use glam::{DQuat, DVec3, Mat4};

/// A revolute or ball joint of the rig.
#[derive(Clone, Debug)]
pub struct Joint {
    /// Name; for imported skins the WebXR/OpenXR hand-joint name ("index-finger-phalanx-proximal").
    pub name: String,
    pub parent: Option<usize>,
    /// Rest transform relative to the parent (or to the wrist/root frame for the root).
    pub rest: Pose,
    pub limits: JointLimits,
}

/// Rotation limits relative to the rest orientation, as Euler-like bounds about the joint's
/// local axes (radians): x = flexion (curl), y = abduction (spread), z = twist.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointLimits {
    pub min: DVec3,
    pub max: DVec3,
}

impl JointLimits {
    pub const FIXED: JointLimits = JointLimits {
        min: DVec3::ZERO,
        max: DVec3::ZERO,
    };

    /// A hinge about local x (flexion) with bounds `[lo, hi]`.
    pub const fn hinge(lo: f64, hi: f64) -> Self {
        Self {
            min: DVec3::new(lo, 0.0, 0.0),
            max: DVec3::new(hi, 0.0, 0.0),
        }
    }

    /// Flexion `[flex_lo, flex_hi]` plus spread `±spread` (an MCP-like 2-DoF joint).
    pub const fn flex_spread(flex_lo: f64, flex_hi: f64, spread: f64) -> Self {
        Self {
            min: DVec3::new(flex_lo, -spread, 0.0),
            max: DVec3::new(flex_hi, spread, 0.0),
        }
    }

    /// Whether axis `k` (0 = x, 1 = y, 2 = z) is a degree of freedom.
    #[inline]
    pub fn is_free(&self, k: usize) -> bool {
        self.max[k] > self.min[k]
    }

    /// Number of degrees of freedom.
    pub fn dof(&self) -> usize {
        (0..3).filter(|&k| self.is_free(k)).count()
    }

    #[inline]
    pub fn clamp(&self, a: DVec3) -> DVec3 {
        a.clamp(self.min, self.max)
    }

    /// `a` within the bounds up to `eps` on every axis.
    pub fn contains(&self, a: DVec3, eps: f64) -> bool {
        (0..3).all(|k| a[k] >= self.min[k] - eps && a[k] <= self.max[k] + eps)
    }
}

/// Local rotation of a joint for angles `a` (x flex, y spread, z twist): `R_y · R_x · R_z`.
/// Spread first so that flexion happens in the (spread) finger plane, as at a knuckle.
#[inline]
pub fn joint_rotation(a: DVec3) -> DQuat {
    DQuat::from_euler(glam::EulerRot::YXZ, a.y, a.x, a.z)
}

/// The chain of joints driving one fingertip, root (knuckle/carpometacarpal) to last phalanx.
#[derive(Clone, Debug)]
pub struct FingerChain {
    pub name: String,
    /// Joint indices, root first; fixed joints (e.g. a `*-tip` joint) may be included.
    pub joints: Vec<usize>,
    /// The fingertip pad centre in the last joint's frame.
    pub tip_offset: DVec3,
    /// The fingertip frame of `grasp::shape` (+Z pad normal, +Y toward the knuckles) in the
    /// last joint's frame, so IK can compare the rig's pad with the target pad (§4.5).
    pub tip_rotation: DQuat,
}

/// Skinned triangle mesh bound to the rig (glTF conventions: 4 influences per vertex).
#[derive(Clone, Debug, Default)]
pub struct SkinnedMesh {
    pub positions: Vec<[f32; 3]>,
    pub normals: Vec<[f32; 3]>,
    pub joints: Vec<[u16; 4]>,
    pub weights: Vec<[f32; 4]>,
    pub indices: Vec<u32>,
    /// Inverse bind matrix per joint (joint space ← mesh space at bind time).
    pub inverse_bind: Vec<Mat4>,
}

/// A complete hand.
#[derive(Clone, Debug)]
pub struct HandRig {
    pub morphology: Morphology,
    pub joints: Vec<Joint>,
    /// Index of the root (wrist) joint.
    pub wrist: usize,
    /// One chain per fingertip, in the order of the morphology's fingers (θ_i order).
    pub fingers: Vec<FingerChain>,
    /// The wrist pose in the grasper frame g when the hand is at rest (§4.5: "a base wrist
    /// transform ... offset some distance from the origin of the grasper frame").
    pub wrist_offset: Pose,
    pub mesh: SkinnedMesh,
}

/// Joint rotations of a whole hand plus where its wrist is: the hand pose q of §4.5.
#[derive(Clone, Debug, PartialEq)]
pub struct HandPose {
    /// Wrist (root joint) pose in the world frame.
    pub wrist: Pose,
    /// Local rotation of each joint relative to its rest orientation; what forward kinematics
    /// and export use.
    pub rotations: Vec<DQuat>,
    /// The joint angles that produced `rotations` (see [`joint_rotation`]); kept because a
    /// quaternion cannot be turned back into bounded Euler angles unambiguously beyond ±90°
    /// of flexion, and IK warm-starts from them.
    pub angles: Vec<DVec3>,
}

impl HandPose {
    /// A pose from per-joint angles (rotations derived with [`joint_rotation`]).
    pub fn from_angles(wrist: Pose, angles: Vec<DVec3>) -> Self {
        let rotations = angles.iter().map(|&a| joint_rotation(a)).collect();
        Self {
            wrist,
            rotations,
            angles,
        }
    }
}

/// Converts a rigid pose to the f32 matrix glTF and the GPU use.
pub fn pose_to_mat4(p: &Pose) -> Mat4 {
    Mat4::from_rotation_translation(p.rotation.as_quat(), p.translation.as_vec3())
}

impl HandRig {
    /// World pose of every joint for `pose` into `out` (resized to the joint count; no
    /// allocation once `out` has the capacity). Joints missing from a short `pose` stay at rest.
    pub fn joint_world_poses(&self, pose: &HandPose, out: &mut Vec<Pose>) {
        out.clear();
        for (j, joint) in self.joints.iter().enumerate() {
            let q = pose.rotations.get(j).copied().unwrap_or(DQuat::IDENTITY);
            let local = Pose::new(joint.rest.rotation * q, joint.rest.translation);
            let parent = match joint.parent {
                Some(p) if p < j => out[p],
                _ => pose.wrist,
            };
            out.push(parent.mul_pose(&local));
        }
    }

    /// World pose of fingertip `finger` (pad centre, `grasp::shape` pad frame). Allocates a
    /// scratch vector; per-frame callers should use [`Self::joint_world_poses`] +
    /// [`Self::fingertip_from_worlds`]. An out-of-range finger yields the wrist pose.
    pub fn fingertip_world(&self, pose: &HandPose, finger: usize) -> Pose {
        let mut w = Vec::with_capacity(self.joints.len());
        self.joint_world_poses(pose, &mut w);
        self.fingertip_from_worlds(&w, finger).unwrap_or(pose.wrist)
    }

    /// Fingertip pose from already computed joint world poses.
    pub fn fingertip_from_worlds(&self, worlds: &[Pose], finger: usize) -> Option<Pose> {
        let chain = self.fingers.get(finger)?;
        let last = *chain.joints.last()?;
        let w = worlds.get(last)?;
        Some(w.mul_pose(&Pose::new(chain.tip_rotation, chain.tip_offset)))
    }

    /// The rest pose with the wrist at `grasper · wrist_offset` (§4.5's base wrist transform).
    pub fn rest_pose(&self, grasper: &Pose) -> HandPose {
        HandPose::from_angles(
            grasper.mul_pose(&self.wrist_offset),
            vec![DVec3::ZERO; self.joints.len()],
        )
    }

    /// Total degrees of freedom of the fingers (the wrist's 6 not counted).
    pub fn finger_dof(&self) -> usize {
        self.fingers
            .iter()
            .flat_map(|c| c.joints.iter())
            .map(|&j| self.joints[j].limits.dof())
            .sum()
    }

    /// World bind (rest) pose of every joint in mesh space (= wrist frame).
    pub fn bind_poses(&self) -> Vec<Pose> {
        let mut out = Vec::with_capacity(self.joints.len());
        self.joint_world_poses(&HandPose::from_angles(Pose::IDENTITY, Vec::new()), &mut out);
        out
    }

    /// Structural checks: root, parents before children, chains valid, skin valid for glTF
    /// export. Returns the first problem as one line.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.joints.len();
        if n == 0 || self.wrist >= n {
            return Err(format!("wrist index {} of {n} joints", self.wrist));
        }
        if self.joints[self.wrist].parent.is_some() {
            return Err("wrist has a parent".into());
        }
        for (j, joint) in self.joints.iter().enumerate() {
            match joint.parent {
                Some(p) if p >= j => {
                    return Err(format!("joint {} parent {p} not before it", joint.name));
                }
                None if j != self.wrist => return Err(format!("second root {}", joint.name)),
                _ => {}
            }
            if !joint.rest.is_finite() || !(joint.limits.min.cmple(joint.limits.max).all()) {
                return Err(format!("joint {} rest/limits invalid", joint.name));
            }
        }
        for c in &self.fingers {
            if c.joints.is_empty() || c.joints.iter().any(|&j| j >= n) {
                return Err(format!("finger {} has invalid joints", c.name));
            }
            for w in c.joints.windows(2) {
                if self.joints[w[1]].parent != Some(w[0]) {
                    return Err(format!("finger {} is not a parent chain", c.name));
                }
            }
        }
        let m = &self.mesh;
        let nv = m.positions.len();
        if m.normals.len() != nv || m.joints.len() != nv || m.weights.len() != nv {
            return Err("mesh attribute counts differ".into());
        }
        if m.inverse_bind.len() != n {
            return Err(format!(
                "{} inverse bind matrices for {n} joints",
                m.inverse_bind.len()
            ));
        }
        if !m.indices.len().is_multiple_of(3) || m.indices.iter().any(|&i| i as usize >= nv) {
            return Err("mesh indices invalid".into());
        }
        for (v, (js, ws)) in m.joints.iter().zip(&m.weights).enumerate() {
            let sum: f32 = ws.iter().sum();
            if (sum - 1.0).abs() > 1e-5 || ws.iter().any(|w| !(0.0..=1.0).contains(w)) {
                return Err(format!("vertex {v} weights {ws:?}"));
            }
            if js.iter().any(|&j| j as usize >= n) {
                return Err(format!("vertex {v} joints {js:?}"));
            }
        }
        Ok(())
    }
}
