//! A haptic arm lost mid-session (unplugged, its driver dead) ends the grasp instead of
//! freezing it: without this the loop holds the last reading of a faulting arm (right for a
//! glitch of a tick or two), so an unplugged arm would hold whatever it grasped in the air,
//! in a hand nobody moves, until the session ends.
//!
//! [`LostArm`] is what the Phantom ([`super::hd`]) and Force Dimension ([`super::dhd`])
//! backends share: it tells a lost arm from a glitch (communication errors for
//! [`LOST_AFTER_S`] without a good reading between), then stands in for the reading: the
//! fingertips frozen at the last good one, opening [`RELEASE_OPEN_M`] each at
//! [`RELEASE_SPEED_M_S`] along the thumb → index axis, so the hand lets go and the object
//! falls to rest. Latched for the session: a replugged arm needs the vendor's init/open
//! again, so the fault's message says restart. The forces are the backend's to keep at zero.
//!
//! `Copy`, no heap: called on the real-time (or servo) thread every tick.

use glam::DVec3;

use super::DeviceFault;
use crate::types::FingertipInput;
use crate::types::fault::ArmFault;

/// Communication errors on one arm for this long, without a good reading between: the arm
/// is gone, not glitching (a transient error lasts a tick or a few).
pub const LOST_AFTER_S: f64 = 0.1;
/// How fast each fingertip moves away from the other once the arm is lost, m/s.
pub const RELEASE_SPEED_M_S: f64 = 0.1;
/// How far each fingertip opens, m (8 cm more aperture: past any object a pinch holds).
pub const RELEASE_OPEN_M: f64 = 0.04;

/// The opening hand: from the last good reading along its thumb → index axis.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Release {
    from: FingertipInput,
    axis: DVec3,
    opened_m: f64,
}

impl Release {
    fn new(from: FingertipInput) -> Self {
        let axis = (from.index - from.thumb)
            .try_normalize()
            .unwrap_or(DVec3::X);
        Self {
            from,
            axis,
            opened_m: 0.0,
        }
    }

    fn step(&mut self, dt: f64) -> FingertipInput {
        self.opened_m = (self.opened_m + RELEASE_SPEED_M_S * dt.max(0.0)).min(RELEASE_OPEN_M);
        let d = self.opened_m * self.axis;
        FingertipInput {
            thumb: self.from.thumb - d,
            index: self.from.index + d,
            index_dir: self.from.index_dir,
        }
    }
}

/// Lost-arm detection and the release after it, for up to two arms read as one hand.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LostArm {
    /// Per arm: the time of the first of an unbroken run of communication errors.
    comm_since: [Option<f64>; 2],
    /// The last reading given to the loop (where a release starts from).
    last_input: Option<FingertipInput>,
    release: Option<Release>,
}

impl LostArm {
    /// A tick on which `arm` faulted with `fault` at `t_s` (the backend's clock: the servo's
    /// for the Phantom, the loop's for DHD). Once lost, the released fingertips (advanced by
    /// `dt`) stand in for the reading; before that the fault goes to the loop, which holds
    /// the last reading.
    pub fn fault(
        &mut self,
        arm: usize,
        fault: DeviceFault,
        t_s: f64,
        dt: f64,
    ) -> Result<FingertipInput, DeviceFault> {
        if matches!(fault, DeviceFault::Arm(ArmFault::CommError { .. })) {
            let since = *self.comm_since[arm.min(1)].get_or_insert(t_s);
            if self.release.is_none()
                && t_s - since >= LOST_AFTER_S
                && let Some(u) = self.last_input
            {
                self.release = Some(Release::new(u));
            }
        }
        self.released(dt).ok_or(fault)
    }

    /// A tick on which every arm answered: a run of errors was a glitch. Once lost, the
    /// released fingertips still stand in for the reading (latched: `Some`); otherwise the
    /// backend makes the reading and hands it to [`Self::read`].
    pub fn answered(&mut self, dt: f64) -> Option<FingertipInput> {
        self.comm_since = [None; 2];
        self.released(dt)
    }

    /// The reading given to the loop on a good tick (a release would start from it).
    pub fn read(&mut self, u: FingertipInput) -> FingertipInput {
        self.last_input = Some(u);
        u
    }

    /// Whether an arm was lost this session (its forces must stay at zero).
    pub fn lost(&self) -> bool {
        self.release.is_some()
    }

    fn released(&mut self, dt: f64) -> Option<FingertipInput> {
        self.release.as_mut().map(|r| r.step(dt))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const COMM: DeviceFault = DeviceFault::Arm(ArmFault::CommError {
        code: "DHD_ERROR_COM",
    });
    const DT: f64 = 1e-3;

    fn pinch() -> FingertipInput {
        FingertipInput {
            thumb: DVec3::new(-0.098, 0.05, 0.0),
            index: DVec3::new(-0.062, 0.05, 0.0),
            index_dir: Some(DVec3::NEG_Z),
        }
    }

    /// Feeds `n` comm-error ticks of `dt` on `arm` from `t0`; the last result.
    fn errors(
        l: &mut LostArm,
        arm: usize,
        t0: f64,
        n: usize,
    ) -> Result<FingertipInput, DeviceFault> {
        let mut r = Err(COMM);
        for k in 0..n {
            r = l.fault(arm, COMM, t0 + k as f64 * DT, DT);
        }
        r
    }

    #[test]
    fn a_glitch_is_a_fault_and_an_unbroken_run_of_100_ms_releases_the_hand() {
        let mut l = LostArm::default();
        assert_eq!(l.read(pinch()), pinch());
        // 100 ticks at 1 ms span 99 ms: still a glitch, the loop holds the reading.
        assert_eq!(errors(&mut l, 1, 1.0, 100), Err(COMM));
        assert!(!l.lost());
        // A good tick between breaks the run: another 100 are again not enough.
        assert_eq!(l.answered(DT), None);
        l.read(pinch());
        assert_eq!(errors(&mut l, 1, 1.2, 100), Err(COMM));
        assert!(!l.lost());
        // The 101st, at 100 ms of errors: lost, the hand opens from the last good reading.
        let u = l.fault(1, COMM, 1.2 + 0.1, DT).expect("released");
        assert!(l.lost());
        let gap0 = pinch().index.distance(pinch().thumb);
        assert!((u.index.distance(u.thumb) - (gap0 + 2.0 * RELEASE_SPEED_M_S * DT)).abs() < 1e-12);
        assert_eq!(u.index_dir, pinch().index_dir);
    }

    #[test]
    fn the_release_opens_4_cm_each_along_the_pinch_axis_at_10_cm_s_and_latches() {
        let mut l = LostArm::default();
        l.read(pinch());
        errors(&mut l, 0, 0.0, 101).expect("lost");
        let start = pinch();
        // 0.2 s of errors: 2 cm each side, along ±X (the pinch's thumb → index axis).
        let u = errors(&mut l, 0, 0.101, 199).unwrap();
        let opened = 0.2 * RELEASE_SPEED_M_S;
        assert!(
            (u.thumb - (start.thumb - DVec3::X * opened)).length() < 1e-9,
            "{u:?}"
        );
        assert!(
            (u.index - (start.index + DVec3::X * opened)).length() < 1e-9,
            "{u:?}"
        );
        // Latched: a good tick (a replugged arm) does not bring the hand back; it keeps
        // opening and stops at 4 cm each.
        for _ in 0..1000 {
            assert!(l.answered(DT).is_some());
        }
        let u = l.answered(DT).unwrap();
        assert!((u.thumb - (start.thumb - DVec3::X * RELEASE_OPEN_M)).length() < 1e-12);
        assert!((u.index - (start.index + DVec3::X * RELEASE_OPEN_M)).length() < 1e-12);
        assert!(l.lost());
    }

    #[test]
    fn other_faults_never_make_a_lost_arm_nor_does_an_arm_that_never_read() {
        // Max-velocity for 1 s: transient every tick, never a release.
        let mut l = LostArm::default();
        l.read(pinch());
        let fast = DeviceFault::Arm(ArmFault::ExceededVelocity);
        for k in 0..1000 {
            assert_eq!(l.fault(0, fast, k as f64 * DT, DT), Err(fast));
        }
        assert!(!l.lost());
        // Comm errors from the first tick: no reading to freeze, so the loop gets the fault
        // (and, with no reading ever, holds nothing).
        let mut fresh = LostArm::default();
        assert_eq!(errors(&mut fresh, 0, 0.0, 500), Err(COMM));
        assert!(!fresh.lost());
    }

    #[test]
    fn each_arm_counts_its_own_run_and_coincident_fingertips_open_along_x() {
        let mut l = LostArm::default();
        let same = DVec3::new(0.0, 0.1, 0.0);
        l.read(FingertipInput {
            thumb: same,
            index: same,
            index_dir: None,
        });
        // Errors alternating between the arms, each 60 ms: neither arm's run reaches 100 ms
        // of its own... until the thumb's does.
        errors(&mut l, 0, 0.0, 60).unwrap_err();
        errors(&mut l, 1, 0.06, 60).unwrap_err();
        assert!(!l.lost(), "runs are per arm; the index's is 59 ms");
        let u = errors(&mut l, 0, 0.12, 1).unwrap();
        assert!(l.lost(), "the thumb's run is 120 ms");
        assert!((u.index - u.thumb).normalize().abs_diff_eq(DVec3::X, 1e-12));
    }
}
