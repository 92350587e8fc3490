//! Haptic devices: where the two real fingertips come from and where their forces go.
//!
//! Every backend (the scripted operator now; Phantom/OpenHaptics, HID gimbal and OpenXR hands
//! later) implements [`HapticDevice`]. The real-time loop owns the device and calls it from
//! one thread; the trait is `Send` so the device can be handed to that thread.
//!
//! Safety is shared between the loop (clamping and rate-limiting in `rt::safety`) and the
//! device: a backend must zero its output when dropped and must never act on a force older
//! than its own watchdog, so a stalled loop cannot leave a finger pushed.

pub mod arm;
pub mod calibrated;
pub mod dhd;
pub mod follower;
pub mod gimbal;
pub mod hd;
pub mod listing;
pub mod lost_arm;
pub mod mouse;
pub mod pointing;
pub mod replay;
pub mod sim;
pub mod vendor_lib;
pub mod waypoints;
pub mod xr;

use crate::types::FingertipInput;
use glam::DVec3;

/// Fault kinds are `Copy` and live in the leaf [`crate::types::fault`]: the real-time thread
/// makes them without allocating.
pub use crate::types::fault::{DeviceFault, DeviceFaultError};

/// A two-fingertip haptic interface (eq 1's u, eq 12's f_u).
pub trait HapticDevice: Send {
    fn name(&self) -> &str;

    /// Advances the device by `dt` seconds (hardware: no-op; simulated operator: integrates
    /// its model) and reads both fingertips in the world frame (after calibration).
    fn read(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault>;

    /// Commands the forces on [thumb, index], newtons, world frame. Already clamped by the
    /// loop; a backend may clamp further to its hardware limits.
    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault>;

    /// Immediately removes all force (fault, stall, shutdown).
    fn zero_forces(&mut self);

    /// Whether the device's own script/recording has ended (simulated and replay devices);
    /// hardware never ends.
    fn finished(&self) -> bool {
        false
    }

    /// Index of the scripted step the device is in (simulated operator); 0 for hardware.
    /// Recorded in every tick so task phases (reach, close, hold, …) can be found in takes.
    fn phase(&self) -> u16 {
        0
    }

    /// Name of that step; allocation-free.
    fn phase_label(&self) -> &str {
        ""
    }

    /// Whether `read` waits for the device's own clock (a servo loop), so the real-time loop
    /// must not sleep on a timer of its own (`rt::runner::Pacing::Device`).
    fn paces_loop(&self) -> bool {
        false
    }

    /// What the user sees after each tick: the rendered hand, its contacts and the objects
    /// (world frame). Hardware ignores it; the simulated participant's vision-only model
    /// reacts to it when no force reaches its fingers. Called on the real-time thread: no
    /// allocation.
    fn observe(&mut self, _seen: &crate::types::TickRecord) {}
}

/// Reads `device`, turning a finite-but-nonsense or NaN reading into a fault instead of
/// letting it reach the grasper.
pub fn checked_read(device: &mut dyn HapticDevice, dt: f64) -> Result<FingertipInput, DeviceFault> {
    let u = device.read(dt)?;
    let dir_ok = u.index_dir.is_none_or(|d| d.is_finite());
    if u.thumb.is_finite() && u.index.is_finite() && dir_ok {
        Ok(u)
    } else {
        Err(DeviceFault::NonFinite)
    }
}
