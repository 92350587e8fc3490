//! What every haptic arm backend (OpenHaptics [`super::hd`], Force Dimension [`super::dhd`])
//! does the same way between the vendor's reading and the grasper, and between the loop's
//! limited force and the motors: the device layer's half of the safety chain (the loop's
//! half is `rt::safety::ForceLimiter`: clamp, slew, zero on stall).
//!
//! - [`ForceRamp`]: a gain 0 → 1 over ~1 s after start, after the clutch is released and
//!   after every fault, so a force that the loop computed while the arm was off never lands
//!   at once. (The vendor's own FORCE_RAMPING stays on as well; it only ramps at enable.)
//! - [`Quarantine`]: a NaN reading or a jump larger than a hand moves in one servo tick is
//!   held back from the grasper, with the force at zero.
//! - [`cap_force`]: the device's nominal maximum *continuous* force, below the loop's clamp.
//! - [`Clutch`]: indexing (the paper's §7 workspace limitation): while held the grasper stays
//!   where it was and the arms move freely at zero force; on release the grasper continues
//!   from there, the difference kept as an offset.
//! - [`FaultBoard`]: the newest fault of each arm as atomics, written on the servo/real-time
//!   thread, read by the UI (one line naming the arm and the fix).
//!
//! Everything here is allocation-free after construction and safe to call on the real-time
//! thread.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};

use glam::DVec3;

use crate::types::fault::{ArmFault, DeviceFault};

/// A process-wide "remove all force now" for arms driven from the real-time thread (DHD):
/// set on SIGINT/SIGTERM before the session winds down (the Phantom's servo callback has its
/// own, `hd::servo::EMERGENCY_STOP`).
pub static EMERGENCY_STOP: AtomicBool = AtomicBool::new(false);

/// A jump larger than this between two servo ticks (1 ms) is not a hand: 5 cm/ms = 50 m/s.
pub const MAX_JUMP_M: f64 = 0.05;

/// Seconds over which force ramps back in.
pub const RAMP_S: f64 = 1.0;

/// Gain 0 → 1 over [`RAMP_S`] (smoothstep: no step in the force's rate at either end).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceRamp {
    elapsed_s: f64,
    duration_s: f64,
}

impl ForceRamp {
    pub fn new(duration_s: f64) -> Self {
        Self {
            elapsed_s: 0.0,
            duration_s: duration_s.max(1e-3),
        }
    }

    /// Starts again from zero (start, clutch release, any fault).
    pub fn restart(&mut self) {
        self.elapsed_s = 0.0;
    }

    /// Advances by `dt` and returns the gain for this tick.
    pub fn advance(&mut self, dt: f64) -> f64 {
        if dt.is_finite() && dt > 0.0 {
            self.elapsed_s = (self.elapsed_s + dt).min(self.duration_s);
        }
        self.gain()
    }

    pub fn gain(&self) -> f64 {
        let t = (self.elapsed_s / self.duration_s).clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    }
}

impl Default for ForceRamp {
    fn default() -> Self {
        Self::new(RAMP_S)
    }
}

/// Caps `f` at `max_n` (non-finite → zero).
pub fn cap_force(f: DVec3, max_n: f64) -> DVec3 {
    if !f.is_finite() || max_n.is_nan() || max_n <= 0.0 {
        return DVec3::ZERO;
    }
    f.clamp_length_max(max_n)
}

/// Tells a sane fingertip reading from one the grasper must never see.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Quarantine {
    last: Option<DVec3>,
}

impl Quarantine {
    /// Checks `p` (metres) against the previous reading (sane or not, so a real re-homing
    /// costs one quarantined tick, not forever). `Err` carries the reason.
    pub fn check(&mut self, p: DVec3) -> Result<(), &'static str> {
        if !p.is_finite() {
            self.last = None;
            return Err("non-finite position");
        }
        let prev = self.last.replace(p);
        match prev {
            Some(q) if (p - q).length() > MAX_JUMP_M => {
                Err("jump of more than 5 cm in one servo tick")
            }
            _ => Ok(()),
        }
    }

    /// Forgets the previous reading (after a gap in the servo ticks).
    pub fn reset(&mut self) {
        self.last = None;
    }
}

/// Indexing. Positions pass through `raw + offset`; while engaged the output holds still
/// and force is zero; on release the offset absorbs the hand's motion, so the grasper
/// continues from where it was held.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Clutch {
    offset: DVec3,
    /// The output centre held while engaged, and the raw centre at the press.
    held: Option<(DVec3, DVec3)>,
}

impl Clutch {
    /// Feeds this tick's raw centre (both fingertips share one offset, so the aperture is
    /// untouched) and whether the clutch is held; returns the offset to add to both tips,
    /// and whether force must be zero (engaged) — `released` is true on the tick it opens.
    pub fn update(&mut self, raw_centre: DVec3, engaged: bool) -> ClutchState {
        match (self.held, engaged) {
            (None, false) => ClutchState {
                offset: self.offset,
                engaged: false,
                released: false,
            },
            (None, true) => {
                let out = raw_centre + self.offset;
                self.held = Some((out, raw_centre));
                ClutchState {
                    offset: self.offset,
                    engaged: true,
                    released: false,
                }
            }
            (Some((out, _)), true) => ClutchState {
                // Held still: the offset that maps today's raw centre onto the held output.
                offset: out - raw_centre,
                engaged: true,
                released: false,
            },
            (Some((out, _)), false) => {
                self.held = None;
                self.offset = out - raw_centre;
                ClutchState {
                    offset: self.offset,
                    engaged: false,
                    released: true,
                }
            }
        }
    }

    pub fn offset(&self) -> DVec3 {
        self.offset
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClutchState {
    pub offset: DVec3,
    pub engaged: bool,
    pub released: bool,
}

/// The clutch key of a window (or any thread): shared with the device, read every tick.
#[derive(Clone, Debug, Default)]
pub struct ClutchKey(Arc<AtomicBool>);

impl ClutchKey {
    pub fn set(&self, held: bool) {
        self.0.store(held, Ordering::Relaxed);
    }
    pub fn held(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// A fault as a number, so it travels through one atomic (0 = none).
pub fn fault_code(f: DeviceFault) -> u32 {
    use ArmFault as A;
    match f {
        DeviceFault::Disconnected { .. } => 1,
        DeviceFault::NonFinite => 2,
        DeviceFault::ServoStopped { .. } => 3,
        DeviceFault::Quarantined { .. } => 4,
        DeviceFault::Other { .. } => 5,
        DeviceFault::Arm(a) => match a {
            A::CommError { .. } => 10,
            A::ExceededMaxForce => 11,
            A::ExceededImpulse => 12,
            A::ExceededVelocity => 13,
            A::WarmMotors => 14,
            A::CalibrationNeeded => 15,
            A::License => 16,
            A::NotFound => 17,
            A::AlreadyInitialised => 18,
            A::Scheduler { .. } => 19,
            A::Device { .. } => 20,
        },
    }
}

/// The newest fault of each of (up to) two arms, as atomics: written where the fault is seen
/// (servo callback, real-time thread), read by the UI; `Copy` faults are stored whole in a
/// small table indexed by [`fault_code`] plus the detail the code cannot carry.
#[derive(Debug, Default)]
pub struct FaultBoard {
    /// Per arm: (count of faults so far, newest fault's code).
    arms: [(AtomicU64, AtomicU32); 2],
    /// Per arm: the newest fault, packed ([`pack`]).
    detail: [AtomicU64; 2],
}

/// The `&'static str` details faults carry, by index, so a fault packs into 64 bits.
const DETAILS: &[&str] = &[
    "",
    "HD_COMM_ERROR",
    "HD_COMM_CONFIG_ERROR",
    "HD_DEVICE_FAULT",
    "HD_TIMER_ERROR",
    "HD_SCHEDULER_FULL",
    "HD_INVALID_PRIORITY",
    "non-finite position",
    "jump of more than 5 cm in one servo tick",
    "device unplugged",
    "DHD_ERROR_COM",
    "DHD_ERROR",
    "HD_FORCE_ERROR",
    "HD_ILLEGAL_BEGIN",
    "HD_ILLEGAL_END",
    "HD_FRAME_ERROR",
    "servo callback panicked",
    "HD error",
    "DHD_ERROR_NO_DEVICE_FOUND",
    "DHD_ERROR_TIMEOUT",
];

fn detail_index(s: &str) -> u64 {
    DETAILS.iter().position(|d| *d == s).unwrap_or(0) as u64
}

fn pack(f: DeviceFault) -> u64 {
    let (detail, ms) = match f {
        DeviceFault::Disconnected { why }
        | DeviceFault::Quarantined { why }
        | DeviceFault::Other { why } => (detail_index(why), 0),
        DeviceFault::ServoStopped { ms } => (0, ms as u64),
        DeviceFault::Arm(ArmFault::CommError { code })
        | DeviceFault::Arm(ArmFault::Scheduler { code })
        | DeviceFault::Arm(ArmFault::Device { code }) => (detail_index(code), 0),
        _ => (0, 0),
    };
    fault_code(f) as u64 | (detail << 8) | (ms << 32)
}

fn unpack(v: u64) -> Option<DeviceFault> {
    use ArmFault as A;
    let code = (v & 0xff) as u32;
    let detail = DETAILS[((v >> 8) & 0xff) as usize % DETAILS.len()];
    let ms = (v >> 32) as u32;
    Some(match code {
        0 => return None,
        1 => DeviceFault::Disconnected { why: detail },
        2 => DeviceFault::NonFinite,
        3 => DeviceFault::ServoStopped { ms },
        4 => DeviceFault::Quarantined { why: detail },
        5 => DeviceFault::Other { why: detail },
        10 => DeviceFault::Arm(A::CommError { code: detail }),
        11 => DeviceFault::Arm(A::ExceededMaxForce),
        12 => DeviceFault::Arm(A::ExceededImpulse),
        13 => DeviceFault::Arm(A::ExceededVelocity),
        14 => DeviceFault::Arm(A::WarmMotors),
        15 => DeviceFault::Arm(A::CalibrationNeeded),
        16 => DeviceFault::Arm(A::License),
        17 => DeviceFault::Arm(A::NotFound),
        18 => DeviceFault::Arm(A::AlreadyInitialised),
        19 => DeviceFault::Arm(A::Scheduler { code: detail }),
        _ => DeviceFault::Arm(A::Device { code: detail }),
    })
}

impl FaultBoard {
    /// Records `fault` on arm `arm` (0 thumb, 1 index). Allocation- and lock-free.
    pub fn report(&self, arm: usize, fault: DeviceFault) {
        let a = arm.min(1);
        self.detail[a].store(pack(fault), Ordering::Relaxed);
        self.arms[a].1.store(fault_code(fault), Ordering::Relaxed);
        self.arms[a].0.fetch_add(1, Ordering::Release);
    }

    /// Faults so far on `arm`.
    pub fn count(&self, arm: usize) -> u64 {
        self.arms[arm.min(1)].0.load(Ordering::Acquire)
    }

    /// The newest fault on `arm`, if any.
    pub fn latest(&self, arm: usize) -> Option<DeviceFault> {
        unpack(self.detail[arm.min(1)].load(Ordering::Relaxed))
    }
}

/// What the app reads to show an arm's faults: the board and the arms' names.
#[derive(Clone, Debug)]
pub struct FaultWatch {
    pub board: Arc<FaultBoard>,
    pub names: [String; 2],
    seen: [u64; 2],
}

impl FaultWatch {
    pub fn new(board: Arc<FaultBoard>, names: [String; 2]) -> Self {
        Self {
            board,
            names,
            seen: [0; 2],
        }
    }

    /// A one-line message for each arm with a fault since the last call (allocates: UI thread).
    pub fn new_faults(&mut self) -> Vec<String> {
        let mut out = Vec::new();
        for arm in 0..2 {
            let n = self.board.count(arm);
            if n != self.seen[arm] {
                self.seen[arm] = n;
                if let Some(f) = self.board.latest(arm) {
                    out.push(f.describe(&self.names[arm]).to_string());
                }
            }
        }
        out
    }
}

/// One haptic arm for the thumb and a tracked hand for the index finger (one-arm mode in a
/// headset with hand tracking): the thumb is the arm's tip (its pinch centre, calibrated into
/// the world), the index fingertip the tracked hand's index tip (already in the world), the
/// pointing direction the arm's (gimbal) else the hand's. Force goes to the arm alone, as the
/// thumb's; the tracked finger gets none (no vibration either: the hand holds no controller).
/// The arm paces the loop; the hand is read without waiting.
pub struct ArmWithTrackedIndex {
    arm: Box<dyn super::HapticDevice>,
    hand: Box<dyn super::HapticDevice>,
}

impl ArmWithTrackedIndex {
    pub fn new(arm: Box<dyn super::HapticDevice>, hand: Box<dyn super::HapticDevice>) -> Self {
        Self { arm, hand }
    }
}

impl super::HapticDevice for ArmWithTrackedIndex {
    fn name(&self) -> &str {
        self.arm.name()
    }

    fn read(&mut self, dt: f64) -> Result<crate::types::FingertipInput, DeviceFault> {
        let a = self.arm.read(dt)?;
        let h = self.hand.read(dt)?;
        Ok(crate::types::FingertipInput {
            thumb: 0.5 * (a.thumb + a.index),
            index: h.index,
            index_dir: a.index_dir.or(h.index_dir),
        })
    }

    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        self.hand.zero_forces();
        self.arm.write_forces([forces[0], DVec3::ZERO])
    }

    fn zero_forces(&mut self) {
        self.hand.zero_forces();
        self.arm.zero_forces();
    }

    fn paces_loop(&self) -> bool {
        self.arm.paces_loop()
    }

    fn observe(&mut self, seen: &crate::types::TickRecord) {
        self.arm.observe(seen);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ramp_goes_from_zero_to_one_in_a_second_and_restarts() {
        let mut r = ForceRamp::default();
        assert_eq!(r.gain(), 0.0);
        let mut prev = 0.0;
        for _ in 0..1000 {
            let g = r.advance(1e-3);
            assert!(g >= prev && g <= 1.0);
            // Smoothstep's largest slope is 1.5 per ramp: 1.5e-3 per ms.
            assert!(g - prev <= 1.5e-3 + 1e-12, "{}", g - prev);
            prev = g;
        }
        assert!((r.gain() - 1.0).abs() < 1e-9);
        r.restart();
        assert_eq!(r.gain(), 0.0);
        assert!(r.advance(0.5) > 0.49 && r.gain() < 0.51);
    }

    #[test]
    fn nan_and_jumps_are_quarantined_and_motion_is_not() {
        let mut q = Quarantine::default();
        assert!(q.check(DVec3::ZERO).is_ok());
        assert!(q.check(DVec3::new(0.001, 0.0, 0.0)).is_ok());
        assert_eq!(q.check(DVec3::NAN), Err("non-finite position"));
        assert!(
            q.check(DVec3::new(0.2, 0.0, 0.0)).is_ok(),
            "after NaN, restart"
        );
        assert!(
            q.check(DVec3::new(0.26, 0.0, 0.0)).is_err(),
            "6 cm in a tick"
        );
        assert!(q.check(DVec3::new(0.27, 0.0, 0.0)).is_ok(), "one tick only");
    }

    #[test]
    fn the_clutch_holds_the_grasper_and_continues_without_a_jump() {
        let mut c = Clutch::default();
        let s = c.update(DVec3::new(0.0, 0.0, 0.0), false);
        assert_eq!(s.offset, DVec3::ZERO);
        c.update(DVec3::new(0.01, 0.0, 0.0), false);
        // Press at x = 0.02: output holds at 0.02 while the hand moves back to −0.05.
        let s = c.update(DVec3::new(0.02, 0.0, 0.0), true);
        assert!(s.engaged);
        let s = c.update(DVec3::new(-0.05, 0.0, 0.0), true);
        assert!(((DVec3::new(-0.05, 0.0, 0.0) + s.offset).x - 0.02).abs() < 1e-12);
        let s = c.update(DVec3::new(-0.05, 0.0, 0.0), false);
        assert!(s.released && !s.engaged);
        let out = DVec3::new(-0.05, 0.0, 0.0) + s.offset;
        assert!((out.x - 0.02).abs() < 1e-12, "no jump at release");
        let s = c.update(DVec3::new(-0.04, 0.0, 0.0), false);
        assert!(((DVec3::new(-0.04, 0.0, 0.0) + s.offset).x - 0.03).abs() < 1e-12);
    }

    #[test]
    fn faults_travel_through_the_board_whole() {
        let b = FaultBoard::default();
        assert_eq!(b.latest(1), None);
        let f = DeviceFault::Arm(ArmFault::CommError {
            code: "HD_COMM_ERROR",
        });
        b.report(1, f);
        assert_eq!(b.latest(1), Some(f));
        assert_eq!(b.count(1), 1);
        b.report(0, DeviceFault::ServoStopped { ms: 4 });
        assert_eq!(b.latest(0), Some(DeviceFault::ServoStopped { ms: 4 }));
        let q = DeviceFault::Quarantined {
            why: "jump of more than 5 cm in one servo tick",
        };
        b.report(0, q);
        assert_eq!(b.latest(0), Some(q));
        let mut w = FaultWatch::new(Arc::new(b), ["PHANToM 1".into(), "PHANToM 2".into()]);
        let lines = w.new_faults();
        assert_eq!(lines.len(), 2);
        assert!(lines[0].starts_with("PHANToM 1: reading quarantined"));
        assert!(lines[1].starts_with("PHANToM 2: communication error"));
        assert!(w.new_faults().is_empty(), "each fault is shown once");
        assert_eq!(cap_force(DVec3::X * 5.0, 3.3), DVec3::X * 3.3);
        assert_eq!(cap_force(DVec3::NAN, 3.3), DVec3::ZERO);
    }

    /// A device at fixed fingertips that keeps what it was told.
    struct Stub {
        u: crate::types::FingertipInput,
        got: std::sync::Arc<std::sync::Mutex<Vec<[DVec3; 2]>>>,
        zeroed: std::sync::Arc<AtomicU32>,
    }

    impl crate::device::HapticDevice for Stub {
        fn name(&self) -> &str {
            "stub"
        }
        fn read(&mut self, _dt: f64) -> Result<crate::types::FingertipInput, DeviceFault> {
            Ok(self.u)
        }
        fn write_forces(&mut self, f: [DVec3; 2]) -> Result<(), DeviceFault> {
            self.got.lock().unwrap().push(f);
            Ok(())
        }
        fn zero_forces(&mut self) {
            self.zeroed.fetch_add(1, Ordering::Relaxed);
        }
    }

    #[test]
    fn the_arm_is_the_thumb_the_hand_the_index_and_only_the_arm_is_pushed() {
        use crate::device::HapticDevice;
        let stub = |thumb: DVec3, index: DVec3, dir: Option<DVec3>| {
            let got = Arc::new(std::sync::Mutex::new(Vec::new()));
            let zeroed = Arc::new(AtomicU32::new(0));
            let s = Stub {
                u: crate::types::FingertipInput {
                    thumb,
                    index,
                    index_dir: dir,
                },
                got: got.clone(),
                zeroed: zeroed.clone(),
            };
            (Box::new(s), got, zeroed)
        };
        // One arm: its fingertips straddle its tip (0.1, 0.2, 0) by the fixed aperture.
        let (arm, arm_got, _) = stub(DVec3::new(0.06, 0.2, 0.0), DVec3::new(0.14, 0.2, 0.0), None);
        let (hand, hand_got, hand_zeroed) = stub(
            DVec3::new(9.0, 9.0, 9.0),
            DVec3::new(0.15, 0.25, 0.05),
            Some(DVec3::NEG_Z),
        );
        let mut d = ArmWithTrackedIndex::new(arm, hand);
        let u = d.read(1e-3).unwrap();
        assert_eq!(u.thumb, DVec3::new(0.1, 0.2, 0.0));
        assert_eq!(u.index, DVec3::new(0.15, 0.25, 0.05));
        assert_eq!(u.index_dir, Some(DVec3::NEG_Z));
        d.write_forces([DVec3::new(0.0, 1.0, 0.0), DVec3::new(0.0, 2.0, 0.0)])
            .unwrap();
        assert_eq!(
            arm_got.lock().unwrap().as_slice(),
            [[DVec3::new(0.0, 1.0, 0.0), DVec3::ZERO]],
            "the arm gets the thumb's force alone"
        );
        assert!(
            hand_got.lock().unwrap().is_empty(),
            "no force for the tracked finger"
        );
        assert_eq!(hand_zeroed.load(Ordering::Relaxed), 1);
    }
}
