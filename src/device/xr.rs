//! OpenXR-tracked fingertips: hand tracking (`xr-hands`) or a controller (`xr-controllers`) as
//! the eq 1 input u, with controller vibration standing in for force feedback.
//!
//! Threads (DESIGN §1): the XR frame thread locates the hand joints / controller poses every
//! frame (60–90 Hz) and hands them over with [`XrFeed::publish`]; the real-time thread (1–4
//! kHz) owns [`XrFingertipDevice`] and reads the newest sample through a triple buffer
//! (lock-free, newest wins, no allocation), exactly as the mouse device does. The vibration
//! goes the other way through a second triple buffer, read by the XR thread every frame with
//! [`XrFeed::vibration`] to call `xrApplyHapticFeedback` / `xrStopHapticFeedback`.
//!
//! Upsampling: a frame-rate sample read at the loop rate is a staircase, and a step in u is a
//! step in the reference tips h (eq 5–7) and so a force step (eq 10) — worse, a velocity spike
//! through the damping term. The device therefore follows the newest sample with a critically
//! damped second-order [`Follower`] (time constant [`XrGeometry::follow_time_constant_s`],
//! 10 ms by default: at 60 Hz that keeps the per-millisecond motion within ~1.4× of the
//! hand's own speed while adding ~2τ = 20 ms of lag, less than one more frame of latency).
//! Interpolating between the last two samples would be continuous in position but not in
//! velocity, and would add a whole frame of delay.
//!
//! Tracking: when the runtime reports the hand/controller untracked, or the newest sample is
//! older than [`XrGeometry::stale_after_s`] (150 ms: the XR thread stalled, the headset went
//! to sleep), the device holds the last good pose and turns the feedback off ("tracking loss
//! holds the last pose with forces off"). Once tracking is back the follower glides to the new
//! pose and the vibration comes back when it is within 5 mm of it, so reacquiring a hand
//! somewhere else is never felt as a buzz while the rendered hand flies over.
//!
//! Frames: samples are in the OpenXR STAGE space; `stage_to_world` maps them into the scene's
//! world frame, so u is in world metres (DESIGN §3, eq 1). The grasper multiplies u by its
//! workspace scale s (eq 4): for the rendered hand to sit on the tracked fingers in a
//! headset, run the grasper with s = 1.

use std::sync::OnceLock;
use std::time::Instant;

use glam::{DQuat, DVec3};
use triple_buffer::{Input, Output, triple_buffer};

use super::follower::Follower;
use super::{DeviceFault, HapticDevice};
use crate::math::Pose;
use crate::types::FingertipInput;

/// Seconds since the process's XR epoch (the first call), from [`Instant`]: monotonic, never
/// jumps with the wall clock. The XR thread stamps [`XrSample::time_s`] with this (converting
/// the runtime's `XrTime` by subtracting a matching offset, or simply calling this when the
/// poses were located); the device compares against it to find stale samples.
pub fn monotonic_s() -> f64 {
    static EPOCH: OnceLock<Instant> = OnceLock::new();
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64()
}

/// Which tracked thing gives the fingertips.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum XrSource {
    /// XR_EXT_hand_tracking: thumb tip and index tip joints of one hand.
    Hands,
    /// One controller: grip pose plus the trigger as the pinch aperture.
    Controllers { hand: XrHand },
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum XrHand {
    Left,
    Right,
}

impl XrHand {
    /// Index into [`XrFeed::vibration`]'s array: left 0, right 1.
    pub fn index(self) -> usize {
        match self {
            XrHand::Left => 0,
            XrHand::Right => 1,
        }
    }
}

/// One located frame, all poses in the STAGE space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct XrSample {
    /// When the poses are valid, [`monotonic_s`] seconds (or the device's stepped clock).
    pub time_s: f64,
    /// The runtime reports the used poses as tracked (hands: `isActive` and both tip joints
    /// position-tracked; controllers: grip position-tracked).
    pub tracked: bool,
    /// `XR_HAND_JOINT_THUMB_TIP_EXT` (hands).
    pub thumb_tip: Pose,
    /// `XR_HAND_JOINT_INDEX_TIP_EXT` (hands).
    pub index_tip: Pose,
    /// The controller's grip pose (controllers).
    pub grip: Pose,
    /// Trigger value 0..1 (controllers).
    pub trigger: f32,
}

impl XrSample {
    /// An untracked sample at `time_s` (what the XR thread publishes while nothing is tracked).
    pub fn untracked(time_s: f64) -> Self {
        Self {
            time_s,
            tracked: false,
            thumb_tip: Pose::IDENTITY,
            index_tip: Pose::IDENTITY,
            grip: Pose::IDENTITY,
            trigger: 0.0,
        }
    }
}

/// One controller's haptic command for this XR frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct XrVibration {
    /// `XrHapticVibration::amplitude`, 0..1.
    pub amplitude: f32,
    /// Call `xrStopHapticFeedback` instead of applying.
    pub stop: bool,
}

impl XrVibration {
    pub const STOP: XrVibration = XrVibration {
        amplitude: 0.0,
        stop: true,
    };
}

/// Where the device reads its "now" from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum XrClock {
    /// [`monotonic_s`]: live use.
    Monotonic,
    /// `start_s` plus the sum of the `dt`s passed to `read`: tests and offline runs whose
    /// samples are stamped in simulated time.
    Stepped { start_s: f64 },
}

/// How samples become fingertips and forces become vibration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct XrGeometry {
    /// Controllers: the pinch centre sits this far ahead of the grip pose along its −Z.
    /// The grip origin is the middle of the closed fist; the index finger on the trigger and
    /// the thumb resting against it meet about 5 cm forward of it.
    pub grip_forward_m: f64,
    /// Controllers: aperture with the trigger released (0) …
    pub open_aperture_m: f64,
    /// … and fully pulled (1).
    pub closed_aperture_m: f64,
    /// Hands: whose hand is tracked, i.e. which controller vibrates (both fingers belong to
    /// it). Default: right.
    pub tracked_hand: XrHand,
    /// Contact force that gives full vibration amplitude, N.
    pub full_force_n: f64,
    /// Below this force the vibration is stopped, N (contact noise must not buzz).
    pub min_force_n: f64,
    /// A sample older than this counts as tracking loss, s.
    pub stale_after_s: f64,
    /// Time constant of the upsampling follower, s.
    pub follow_time_constant_s: f64,
    /// After a loss, feedback resumes once the followed tips are this close to the sample, m.
    pub resume_within_m: f64,
    pub clock: XrClock,
}

impl Default for XrGeometry {
    fn default() -> Self {
        Self {
            grip_forward_m: 0.05,
            open_aperture_m: 0.10,
            closed_aperture_m: 0.0,
            tracked_hand: XrHand::Right,
            full_force_n: 4.0,
            min_force_n: 0.05,
            stale_after_s: 0.150,
            follow_time_constant_s: 0.010,
            resume_within_m: 0.005,
            clock: XrClock::Monotonic,
        }
    }
}

/// The vibration pair with a sequence number, so the XR thread can tell a stalled loop.
#[derive(Clone, Copy, Debug)]
struct VibrationCmd {
    seq: u64,
    vib: [XrVibration; 2],
}

/// The XR-thread side: publishes samples, reads the vibration.
pub struct XrFeed {
    samples: Input<XrSample>,
    vibration: Output<VibrationCmd>,
    last_seq: u64,
    frames_without_update: u32,
    rejected: u64,
}

impl XrFeed {
    /// XR frames without a fresh vibration command after which the loop counts as stalled and
    /// the controllers are stopped (~100 ms at 60 Hz): a stalled loop must not leave a
    /// controller buzzing (DESIGN §1, watchdog).
    pub const STALL_FRAMES: u32 = 6;

    /// Hands `sample` to the loop. Returns false (and drops it) when a field the source uses
    /// is non-finite or a rotation is not a unit quaternion: such a sample never reaches the
    /// loop, which keeps following the previous one (and goes to "lost" if none follows).
    /// Untracked samples only need a finite time; their poses are ignored.
    pub fn publish(&mut self, sample: XrSample) -> bool {
        match sanitize(sample) {
            Some(s) => {
                self.samples.write(s);
                true
            }
            None => {
                self.rejected += 1;
                false
            }
        }
    }

    /// Samples refused by [`Self::publish`] so far.
    pub fn rejected(&self) -> u64 {
        self.rejected
    }

    /// [left, right] controller commands for this frame. Stops both when the loop has not
    /// written for [`Self::STALL_FRAMES`] frames.
    pub fn vibration(&mut self) -> [XrVibration; 2] {
        let cmd = *self.vibration.read();
        if cmd.seq == self.last_seq {
            self.frames_without_update = self.frames_without_update.saturating_add(1);
        } else {
            self.last_seq = cmd.seq;
            self.frames_without_update = 0;
        }
        if self.frames_without_update >= Self::STALL_FRAMES {
            [XrVibration::STOP; 2]
        } else {
            cmd.vib
        }
    }
}

fn unit(q: DQuat) -> Option<DQuat> {
    (q.is_finite() && (q.length() - 1.0).abs() < 1e-3).then(|| q.normalize())
}

fn pose_ok(p: Pose) -> Option<Pose> {
    Some(Pose::new(
        unit(p.rotation)?,
        p.translation.is_finite().then_some(p.translation)?,
    ))
}

/// The sample with unit rotations, or None if a field is unusable (see [`XrFeed::publish`]).
/// All three poses are checked: the XR thread fills the ones its source does not use with
/// identity, so a non-finite one is a bug upstream, not a normal state.
fn sanitize(s: XrSample) -> Option<XrSample> {
    if !s.time_s.is_finite() {
        return None;
    }
    if !s.tracked {
        return Some(XrSample::untracked(s.time_s));
    }
    Some(XrSample {
        time_s: s.time_s,
        tracked: true,
        thumb_tip: pose_ok(s.thumb_tip)?,
        index_tip: pose_ok(s.index_tip)?,
        grip: pose_ok(s.grip)?,
        trigger: s.trigger.is_finite().then_some(s.trigger.clamp(0.0, 1.0))?,
    })
}

/// The real-time side.
pub struct XrFingertipDevice {
    source: XrSource,
    stage_to_world: Pose,
    geometry: XrGeometry,
    samples: Output<XrSample>,
    vibration: Input<VibrationCmd>,
    seq: u64,
    /// thumb xyz, index xyz, pointing xyz — world frame.
    follower: Follower<9>,
    /// A tracked sample has been seen (until then u is a rest pose and feedback is off).
    initialised: bool,
    /// Tracking is lost or stale now.
    lost: bool,
    /// Lost earlier and not yet back within `resume_within_m`.
    resuming: bool,
    now_s: f64,
    last_vibration: [XrVibration; 2],
}

impl XrFingertipDevice {
    /// The device and the feed the XR thread keeps. Until the first tracked sample arrives the
    /// device reports a rest pose (an open pinch 1 m above the stage origin, 30 cm ahead) with
    /// feedback off.
    pub fn new(source: XrSource, stage_to_world: Pose, geometry: XrGeometry) -> (Self, XrFeed) {
        let (s_in, s_out) = triple_buffer(&XrSample::untracked(f64::NEG_INFINITY));
        let (v_in, v_out) = triple_buffer(&VibrationCmd {
            seq: 0,
            vib: [XrVibration::STOP; 2],
        });
        let rest_c = DVec3::new(0.0, 1.0, -0.3);
        let half = DVec3::X * (0.5 * geometry.open_aperture_m);
        let rest = to_state(
            stage_to_world.transform_point(rest_c - half),
            stage_to_world.transform_point(rest_c + half),
            stage_to_world.transform_vector(DVec3::NEG_Z),
        );
        let now_s = match geometry.clock {
            XrClock::Monotonic => monotonic_s(),
            XrClock::Stepped { start_s } => start_s,
        };
        (
            Self {
                source,
                stage_to_world,
                geometry,
                samples: s_out,
                vibration: v_in,
                seq: 0,
                follower: Follower::new(rest, geometry.follow_time_constant_s),
                initialised: false,
                lost: true,
                resuming: false,
                now_s,
                last_vibration: [XrVibration::STOP; 2],
            },
            XrFeed {
                samples: s_in,
                vibration: v_out,
                last_seq: 0,
                frames_without_update: 0,
                rejected: 0,
            },
        )
    }

    /// Whether force feedback is on (tracked, fresh, and settled after a loss).
    pub fn feedback_on(&self) -> bool {
        self.initialised && !self.lost && !self.resuming
    }

    /// Whether tracking is lost or stale at the last read.
    pub fn tracking_lost(&self) -> bool {
        self.lost
    }

    /// The last vibration commanded, [left, right].
    pub fn last_vibration(&self) -> [XrVibration; 2] {
        self.last_vibration
    }

    /// The fingertip target a tracked sample asks for, world frame (eq 1's a, b and the
    /// index pointing direction).
    fn target(&self, s: &XrSample) -> [f64; 9] {
        let w = &self.stage_to_world;
        match self.source {
            // OpenXR hand joints: −Z points along the bone toward the tip, so the index tip's
            // −Z is the pointing direction of the gimbal-less eq 4 frame.
            XrSource::Hands => to_state(
                w.transform_point(s.thumb_tip.translation),
                w.transform_point(s.index_tip.translation),
                w.transform_vector(s.index_tip.rotation * DVec3::NEG_Z),
            ),
            // Grip: −Z forward through the fist, +X across it. The pinch sits ahead of the
            // grip, thumb and index separated along X by the trigger-controlled aperture.
            XrSource::Controllers { .. } => {
                let g = &s.grip;
                let forward = g.rotation * DVec3::NEG_Z;
                let centre = g.translation + forward * self.geometry.grip_forward_m;
                let t = f64::from(s.trigger).clamp(0.0, 1.0);
                let aperture = self.geometry.open_aperture_m
                    + (self.geometry.closed_aperture_m - self.geometry.open_aperture_m) * t;
                let half = g.rotation * DVec3::X * (0.5 * aperture);
                to_state(
                    w.transform_point(centre - half),
                    w.transform_point(centre + half),
                    w.transform_vector(forward),
                )
            }
        }
    }

    fn publish_vibration(&mut self, vib: [XrVibration; 2]) {
        self.seq = self.seq.wrapping_add(1);
        self.last_vibration = vib;
        self.vibration.write(VibrationCmd { seq: self.seq, vib });
    }

    /// Vibration for a contact force magnitude: amplitude |f|/f_full clamped to 0..1, stopped
    /// below the threshold or for non-finite input.
    fn amplitude(&self, force_n: f64) -> XrVibration {
        let g = &self.geometry;
        if !force_n.is_finite() || force_n < g.min_force_n {
            return XrVibration::STOP;
        }
        let full = if g.full_force_n.is_finite() && g.full_force_n > 0.0 {
            g.full_force_n
        } else {
            4.0
        };
        XrVibration {
            amplitude: (force_n / full).clamp(0.0, 1.0) as f32,
            stop: false,
        }
    }
}

fn to_state(a: DVec3, b: DVec3, dir: DVec3) -> [f64; 9] {
    [a.x, a.y, a.z, b.x, b.y, b.z, dir.x, dir.y, dir.z]
}

impl HapticDevice for XrFingertipDevice {
    fn name(&self) -> &str {
        match self.source {
            XrSource::Hands => "xr-hands",
            XrSource::Controllers { .. } => "xr-controllers",
        }
    }

    fn read(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault> {
        self.now_s = match self.geometry.clock {
            XrClock::Monotonic => monotonic_s(),
            XrClock::Stepped { .. } if dt.is_finite() && dt > 0.0 => self.now_s + dt,
            XrClock::Stepped { .. } => self.now_s,
        };
        let s = *self.samples.read();
        let fresh = s.tracked && self.now_s - s.time_s <= self.geometry.stale_after_s;
        if fresh {
            let goal = self.target(&s);
            if !self.initialised {
                self.follower.snap(goal);
                self.initialised = true;
            } else {
                self.follower.step(goal, dt);
            }
            self.lost = false;
            if self.resuming && self.follower.distance_to(&goal) <= self.geometry.resume_within_m {
                self.resuming = false;
            }
        } else {
            if !self.lost && self.initialised {
                self.resuming = true;
            }
            self.lost = true;
            self.follower.halt();
        }
        let x = self.follower.x;
        let dir = DVec3::new(x[6], x[7], x[8]).normalize_or(DVec3::NEG_Z);
        Ok(FingertipInput {
            thumb: DVec3::new(x[0], x[1], x[2]),
            index: DVec3::new(x[3], x[4], x[5]),
            index_dir: Some(dir),
        })
    }

    /// These devices cannot push: the contact force becomes vibration of the controller in the
    /// hand that feels it. Hands: both fingers are the tracked hand's, so its controller gets
    /// max(|f_thumb|, |f_index|); controllers: the held controller gets the same max. Off while
    /// tracking is lost (the hand the user sees is not where they are).
    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        let mut vib = [XrVibration::STOP; 2];
        if self.feedback_on() {
            let f = forces[0].length().max(forces[1].length());
            let hand = match self.source {
                XrSource::Hands => self.geometry.tracked_hand,
                XrSource::Controllers { hand } => hand,
            };
            vib[hand.index()] = self.amplitude(f);
        }
        self.publish_vibration(vib);
        Ok(())
    }

    fn zero_forces(&mut self) {
        self.publish_vibration([XrVibration::STOP; 2]);
    }
}

impl Drop for XrFingertipDevice {
    fn drop(&mut self) {
        self.zero_forces();
    }
}
