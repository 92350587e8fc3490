//! Hand rigs: a joint hierarchy with rest pose and limits, finger chains ending at the
//! fingertip (where the compliant fingertip h̃_i must land, §4.5), and a skinned mesh.
//!
//! One type serves procedural rigs (built per morphology) and imported glTF skins, so IK,
//! export and the renderer never care where a rig came from.

use crate::grasp::shape::Morphology;
use crate::math::Pose;
use glam::{DVec3, Mat4};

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
}

/// The chain of joints driving one fingertip, root (knuckle/carpometacarpal) to last phalanx.
#[derive(Clone, Debug)]
pub struct FingerChain {
    pub name: String,
    pub joints: Vec<usize>,
    /// The fingertip pad centre in the last joint's frame.
    pub tip_offset: DVec3,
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
    /// Local rotation of each joint relative to its rest orientation.
    pub rotations: Vec<glam::DQuat>,
}
