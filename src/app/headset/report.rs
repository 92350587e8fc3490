//! What a headset run reports (`graspxr run --report`): the fields are a contract for tests
//! and tools, which judge a run by them together with the runtime's own log.

use crate::gpu::ValidationCounts;
use crate::math::Pose;
use crate::xr::system::XrMessages;

/// What a headset run did (the report file's fields are a contract for tests and tools).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct HeadsetReport {
    pub runtime: String,
    pub system: String,
    pub gpu: String,
    pub device: String,
    pub eye_px: [u32; 2],
    pub depth_layer: bool,
    pub hand_tracking: bool,
    pub frames: u64,
    pub rendered_frames: u64,
    /// Session states in the order they arrived.
    pub states: Vec<String>,
    pub exit: String,
    pub validation: Option<ValidationCounts>,
    pub xr_messages: XrMessages,
    pub profiles: [Option<String>; 2],
    /// Frame indices (counted like the runtime counts xrEndFrame) with any finger in
    /// contact, and with a vibration applied.
    pub contact_frames: Vec<u64>,
    pub vibration_frames: Vec<u64>,
    pub vibrations_applied: u64,
    pub vibrations_stopped: u64,
    /// Highest rise of each object above its start, metres (the lift test).
    pub object_rise_m: Vec<(String, f64)>,
    /// Panel actions carried out, in order (Debug form).
    pub ui_actions: Vec<String>,
    /// Where the panel's labelled controls are, panel pixels [min x, min y, max x, max y].
    pub widgets: Vec<(String, [f32; 4])>,
    pub panel_px: [u32; 2],
    /// The last frame's eyes in the stage (position xyz, orientation xyzw) and fovs
    /// (left, right, up, down, radians), and the world placement: what tests project with.
    pub eyes: Vec<EyeReport>,
    pub world_from_stage: [f64; 7],
    /// Newest fingertip u (world) and compliant tips h̃ (world).
    pub thumb_m: [f64; 3],
    pub index_m: [f64; 3],
    pub compliant_m: Vec<[f64; 3]>,
    /// σ of each finger in the newest snapshot (θ as the loop uses it).
    pub theta_sigma: Vec<f64>,
    pub recording: bool,
    pub loop_rate_hz: f64,
    pub seconds: f64,
    pub last_error: Option<String>,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EyeReport {
    pub position: [f32; 3],
    pub orientation: [f32; 4],
    pub fov: [f32; 4],
}

/// A pose as [x, y, z, qx, qy, qz, qw].
pub(super) fn pose_array(p: &Pose) -> [f64; 7] {
    let (q, t) = (p.rotation, p.translation);
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w]
}
