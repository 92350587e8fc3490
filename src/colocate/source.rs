//! Where the tracked tip comes from: the OpenXR controller (`xr::tracked`), a fake in
//! tests.

use glam::DVec3;

/// One frame of the tracked controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackedFrame {
    /// Seconds, increasing (any epoch; the haptic device is advanced by the differences).
    pub time_s: f64,
    /// Controller tip, STAGE frame, metres (non-finite = not tracked this frame).
    pub tip: DVec3,
    /// Trigger held.
    pub trigger: bool,
}

/// Where the tracked tip comes from (the lead's OpenXR controller; a fake in tests).
pub trait TrackedSource {
    /// The next frame (blocking until it is due), or `None` when the source has ended.
    fn next(&mut self) -> Result<Option<TrackedFrame>, String>;
}
