//! What one real-time tick produced, as a fixed-size `Copy` value.
//!
//! The same record is published to the display thread (triple buffer), streamed to the
//! recorder (SPSC ring) and stored in takes, so it must cross threads without allocation:
//! fixed arrays, no `Vec`, no `String`. Object names and meshes live in the take header and
//! the scene, referenced here by index.

use super::input::FingertipInput;
use super::output::PipelineOutput;
use crate::math::Pose;
use glam::DVec3;

/// Most objects (dynamic and fixed) a scene may hold: bounds the record size.
pub const MAX_OBJECTS: usize = 16;

/// One tick of the loop: input u, the pipeline's outputs (grasper, θ, h, h̃, f, f_u, contacts),
/// the forces actually sent to the device after safety limiting, and every object's pose.
#[derive(Clone, Copy, Debug)]
pub struct TickRecord {
    /// Tick index since the loop started.
    pub tick: u64,
    /// Simulated time of this tick, seconds.
    pub time_s: f64,
    /// The device's task phase (scripted step index; 0 for hardware).
    pub phase: u16,
    pub input: FingertipInput,
    pub output: PipelineOutput,
    /// Device forces after clamping/rate limiting (what the fingers felt), [thumb, index].
    pub applied_forces: [DVec3; 2],
    pub object_count: usize,
    /// World poses of objects `0..object_count`, after this tick's physics step.
    pub objects: [Pose; MAX_OBJECTS],
}

impl TickRecord {
    pub fn objects(&self) -> &[Pose] {
        &self.objects[..self.object_count]
    }
}
