//! What a haptic device reads each tick (u of eq 1).

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// User input `u` of eq 1, reduced to what eq 3–4 use. Positions are world-frame, after
/// calibration; the fingertip orientations of eq 1 are assumed identity (the paper's
/// "not encoded" case) except for the optional index pointing direction.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct FingertipInput {
    /// Thumb position `a_p`, metres.
    pub thumb: DVec3,
    /// Index fingertip position `b_p`, metres.
    pub index: DVec3,
    /// Encoded index pointing direction `b_e1` (any non-zero length; it is normalised).
    /// `None` when the end effector has no gimbal: the grasper's `index_hint`
    /// (`grasp::grasper::GrasperParams`) is used.
    pub index_dir: Option<DVec3>,
}
