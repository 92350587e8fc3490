//! Animated hands: morphologies, rigs (procedural or glTF skins), and IK from the compliant
//! fingertips (§4.5). IK runs on snapshot consumers (render, recorder), never on the RT thread.

pub mod gltf_skin;
pub mod ik;
pub mod procedural;
pub mod rig;
pub mod shipped;
mod smooth_skin;
pub mod wrist_fit;

pub use gltf_skin::HandError;
pub use ik::{IkResult, IkSolver, WristMode};
pub use rig::{FingerChain, HandPose, HandRig, Joint, JointLimits, SkinnedMesh};
pub use wrist_fit::{WristFit, fit_wrist_offset};
