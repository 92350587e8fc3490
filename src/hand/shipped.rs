//! The hands graspxr draws by default, compiled into the binary so a fresh clone, an
//! installed binary or a CI machine without `../shared` draws the same hand.
//!
//! An animator judges a grasp by looking at it (§1: the tool exists to make grasps that read
//! as a hand's), so the human hand is a real skinned hand: the WebXR generic right hand
//! (MIT, `assets/hands/README.md`), imported by [`HandRig::from_gltf_bytes`] (the flat WebXR
//! skeleton rebuilt into finger chains, its wrist offset fitted to θ_d, `wrist_fit`). The
//! robotic hands are the procedural rigs with their smooth skinned meshes
//! ([`super::procedural`]). Import and fit run once per process ([`std::sync::OnceLock`]).

use std::sync::OnceLock;

use super::rig::HandRig;
use crate::grasp::shape::Morphology;

/// `assets/hands/generic-hand-right.glb`, byte for byte.
pub const GENERIC_HAND_RIGHT_GLB: &[u8] =
    include_bytes!("../../assets/hands/generic-hand-right.glb");
/// The name the embedded skin carries in messages.
pub const GENERIC_HAND_RIGHT_NAME: &str = "assets/hands/generic-hand-right.glb (built in)";

/// The skinned human hand (the embedded WebXR generic right hand), imported once.
pub fn generic_human_hand() -> &'static HandRig {
    static RIG: OnceLock<HandRig> = OnceLock::new();
    RIG.get_or_init(|| {
        match HandRig::from_gltf_bytes(GENERIC_HAND_RIGHT_GLB, GENERIC_HAND_RIGHT_NAME, None) {
            Ok(rig) => rig,
            // The bytes are fixed at build time and a test imports them, so this is a
            // broken build; drawing the procedural hand beats drawing none.
            Err(e) => {
                log::error!("{e}; drawing the procedural hand instead");
                HandRig::procedural(Morphology::Human)
            }
        }
    })
}

impl HandRig {
    /// The hand drawn for morphology `m` by default (window, headset, `graspxr render`, the
    /// demo's frames): the skinned WebXR hand for [`Morphology::Human`], the procedural rig
    /// otherwise. Same joints-per-finger contract as [`HandRig::procedural`], so IK, the
    /// renderer and export take either.
    pub fn shipped(m: Morphology) -> HandRig {
        match m {
            Morphology::Human => generic_human_hand().clone(),
            _ => HandRig::procedural(m),
        }
    }
}
