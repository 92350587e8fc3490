//! The servo callback: one asynchronous HDAPI callback serves both arms, every scheduler
//! tick (1 kHz), and exchanges with graspxr's real-time thread through two triple buffers
//! made before the scheduler starts (docs/architecture-notes.md, "Haptic arms"):
//!
//! 1. for each arm: make it current, begin its frame, read position (mm → m), velocity,
//!    transform and buttons; drain the error stack (at most 16 entries: `Copy` codes only);
//!    check the calibration; quarantine NaN and > 5 cm jumps;
//! 2. publish the sample (sequence number = servo tick) to the real-time thread;
//! 3. wait at most [`REPLY_BUDGET`] for the force that answers *this* sample (the loop's
//!    tick runs in between: the force then lags the reading by one tick's compute time); a
//!    late answer is used only if it answers the previous tick (≤ 1 frame old), else zero;
//! 4. for each arm: force × the ramp gain, capped at its nominal max continuous force, set,
//!    and end the frames (which commits the forces).
//!
//! Any fault, the quarantine, the clutch, a shutdown or an interrupt zero the force for the
//! frame and restart the ramp. The callback never allocates, locks, logs or does I/O; a
//! panic is caught by the trampoline ([`super::ffi`]) which calls [`ServoCallback::after_panic`]
//! (zero force) and ends the callback.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use glam::{DMat3, DVec3};

use super::ffi::{self, HdErrorInfo, HdLib, Hhd, ServoCallback};
use crate::device::arm::{FaultBoard, ForceRamp, Quarantine, cap_force};
use crate::types::fault::{ArmFault, DeviceFault};

/// How long a servo tick waits for the loop's answer to its own sample.
pub const REPLY_BUDGET: Duration = Duration::from_micros(250);

/// When a gap in the servo ticks, or in the loop's answers, counts as a stop after which the
/// force ramps in again over [`crate::device::arm::RAMP_S`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StallRules {
    /// A gap this long between two servo callbacks: the servo loop stalled.
    pub servo_gap: Duration,
    /// No answer from the loop for this long: the loop stopped.
    pub answer_gap: Duration,
}

impl Default for StallRules {
    /// The loop's own watchdog (`rt::safety::SafetyLimits::watchdog_s`, 5 ms) on both.
    fn default() -> Self {
        Self {
            servo_gap: Duration::from_millis(5),
            answer_gap: Duration::from_millis(5),
        }
    }
}

/// How fast a force may grow on the servo side, N/s: the loop's slew limit
/// (`rt::safety::SafetyLimits::max_rate_n_per_s`), so a force that returns after a missed
/// answer comes back at the slew rate, never as a step.
pub const SLEW_N_PER_S: f64 = 500.0;

/// A force answering the previous tick's sample is used only while that sample is at most
/// this old: a starved servo thread must not replay an old force.
const LATE_MAX: Duration = Duration::from_millis(2);

/// After a WARM_MOTORS error, force stays off this long.
const COOL_DOWN: Duration = Duration::from_secs(10);

/// One servo tick's readings, both arms (arm 1 unused with one arm).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ServoSample {
    /// Servo tick number (1, 2, …); 0 = nothing yet.
    pub seq: u64,
    /// Seconds since the scheduler started (the servo thread's clock).
    pub t_s: f64,
    pub position_m: [DVec3; 2],
    pub velocity_m_s: [DVec3; 2],
    /// The stylus/gimbal orientation (rotation part of CURRENT_TRANSFORM).
    pub rotation: [DMat3; 2],
    pub buttons: [i32; 2],
    /// A fault seen this tick, with the arm it came from.
    pub fault: Option<(usize, DeviceFault)>,
}

impl Default for ServoSample {
    fn default() -> Self {
        Self {
            seq: 0,
            t_s: 0.0,
            position_m: [DVec3::ZERO; 2],
            velocity_m_s: [DVec3::ZERO; 2],
            rotation: [DMat3::IDENTITY; 2],
            buttons: [0; 2],
            fault: None,
        }
    }
}

/// The loop's answer to sample `seq`: device-frame forces, N.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ForceCommand {
    pub seq: u64,
    pub forces: [DVec3; 2],
    /// Re-arms requested so far (clutch released, loop re-armed after a stall or fault): the
    /// servo restarts its ramp whenever this changes. A count, not a flag, because the servo
    /// reads only the newest command: a re-arm must survive the commands written after it
    /// that the servo never saw.
    pub rearms: u64,
}

/// Lock-free histogram of microseconds (0..=1999 µs, last bin = more).
#[derive(Debug)]
pub struct MicrosHistogram {
    bins: Box<[AtomicU64]>,
}

impl Default for MicrosHistogram {
    fn default() -> Self {
        Self {
            bins: (0..2000).map(|_| AtomicU64::new(0)).collect(),
        }
    }
}

impl MicrosHistogram {
    pub fn record(&self, d: Duration) {
        let us = (d.as_nanos() / 1000).min(self.bins.len() as u128 - 1) as usize;
        self.bins[us].fetch_add(1, Ordering::Relaxed);
    }

    pub fn count(&self) -> u64 {
        self.bins.iter().map(|b| b.load(Ordering::Relaxed)).sum()
    }

    /// The `q` quantile (0..1) in µs (bin upper edge); `None` when empty.
    pub fn quantile_us(&self, q: f64) -> Option<f64> {
        let n = self.count();
        if n == 0 {
            return None;
        }
        let target = ((q.clamp(0.0, 1.0) * n as f64).ceil() as u64).max(1);
        let mut seen = 0;
        for (i, b) in self.bins.iter().enumerate() {
            seen += b.load(Ordering::Relaxed);
            if seen >= target {
                return Some(i as f64 + 1.0);
            }
        }
        Some(self.bins.len() as f64)
    }
}

/// What the servo thread and the rest of graspxr share (atomics only).
#[derive(Debug, Default)]
pub struct ServoShared {
    /// Set by shutdown: commit zero force and end the callback.
    pub stop: AtomicBool,
    /// Set by the callback once it has committed zero force on every arm and ended.
    pub stopped: AtomicBool,
    /// Servo ticks run.
    pub ticks: AtomicU64,
    /// Ticks whose answer came in time / came one tick late / did not come (zero force).
    pub answered: AtomicU64,
    pub late: AtomicU64,
    pub missed: AtomicU64,
    /// Callback work (excluding the wait for the answer), µs.
    pub work: MicrosHistogram,
    /// Sample published → answer received, µs (same-tick answers only).
    pub latency: MicrosHistogram,
    pub faults: Arc<FaultBoard>,
}

impl ServoShared {
    /// One line of the servo loop's figures (allocates: off the servo thread).
    pub fn summary(&self) -> String {
        let q = |h: &MicrosHistogram, p: f64| {
            h.quantile_us(p).map_or("-".into(), |v| format!("{v:.0}"))
        };
        format!(
            "servo loop: {} ticks; callback work p50 {} µs, p99 {} µs; force answered in the same tick {} (sample → force p50 {} µs, p99 {} µs), one tick late {}, missed (zero force) {}",
            self.ticks.load(Ordering::Relaxed),
            q(&self.work, 0.5),
            q(&self.work, 0.99),
            self.answered.load(Ordering::Relaxed),
            q(&self.latency, 0.5),
            q(&self.latency, 0.99),
            self.late.load(Ordering::Relaxed),
            self.missed.load(Ordering::Relaxed),
        )
    }
}

/// A process-wide "remove all force now": an interrupt (SIGINT/SIGTERM) sets it before the
/// session winds down; every servo tick after it commits zero.
pub static EMERGENCY_STOP: AtomicBool = AtomicBool::new(false);

/// The callback's own state (the scheduler thread alone touches it).
pub struct ServoState {
    pub lib: &'static HdLib,
    pub handles: [Hhd; 2],
    pub arms: usize,
    /// Nominal max continuous force per arm, N.
    pub continuous_n: [f64; 2],
    /// The calibration style each arm updates with (`HD_CALIBRATION_*`; 0 = none).
    pub calibration_style: [i32; 2],
    pub stall: StallRules,
    pub samples: triple_buffer::Input<ServoSample>,
    pub commands: triple_buffer::Output<ForceCommand>,
    pub shared: Arc<ServoShared>,
    pub start: Instant,
    seq: u64,
    last_call: Option<Instant>,
    last_command: ForceCommand,
    quarantine: [Quarantine; 2],
    ramp: ForceRamp,
    cool_until: Option<Instant>,
    open: [bool; 2],
    /// When the loop last answered (a tick's own sample or the one before).
    last_answer: Option<Instant>,
    /// When the previous tick's sample was published.
    prev_published: Option<Instant>,
    /// The force each arm was last given (device frame), for the servo-side slew limit.
    last_out: [DVec3; 2],
    /// The scheduler's nominal period, s: the device holds each commanded force for one such
    /// tick, so the slew step is bounded by it even when a late callback measures a longer gap
    /// on our clock (else a starved thread would hand the device a larger step per tick).
    pub servo_period_s: f64,
}

impl ServoState {
    // Everything the callback owns, handed over once at set-up.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        lib: &'static HdLib,
        handles: [Hhd; 2],
        arms: usize,
        continuous_n: [f64; 2],
        calibration_style: [i32; 2],
        stall: StallRules,
        samples: triple_buffer::Input<ServoSample>,
        commands: triple_buffer::Output<ForceCommand>,
        shared: Arc<ServoShared>,
    ) -> Self {
        Self {
            lib,
            handles,
            arms: arms.clamp(1, 2),
            continuous_n,
            calibration_style,
            stall,
            samples,
            commands,
            shared,
            start: Instant::now(),
            seq: 0,
            last_call: None,
            last_command: ForceCommand::default(),
            quarantine: [Quarantine::default(); 2],
            ramp: ForceRamp::default(),
            cool_until: None,
            open: [false; 2],
            last_answer: None,
            prev_published: None,
            last_out: [DVec3::ZERO; 2],
            servo_period_s: 1e-3,
        }
    }

    fn arm_of(&self, h: Hhd) -> usize {
        self.handles[..self.arms]
            .iter()
            .position(|&x| x == h)
            .unwrap_or(0)
    }

    /// Zero force on every arm whose frame is open, and end those frames.
    fn zero_and_close(&mut self) {
        for i in (0..self.arms).rev() {
            if self.open[i] {
                self.lib.make_current(self.handles[i]);
                self.lib.set_doubles3(ffi::HD_CURRENT_FORCE, [0.0; 3]);
                self.lib.end_frame(self.handles[i]);
                self.open[i] = false;
            }
        }
    }

    /// A frame on every arm that commits zero force.
    fn commit_zero(&mut self) {
        for i in 0..self.arms {
            self.lib.begin_frame(self.handles[i]);
            self.open[i] = true;
        }
        self.zero_and_close();
    }
}

/// An HD error code as the fault graspxr shows; `None` for codes that are not faults of the
/// arm (an invalid enum from a parameter the model lacks).
pub fn fault_of(e: HdErrorInfo) -> Option<DeviceFault> {
    use ffi::*;
    let arm = |a| Some(DeviceFault::Arm(a));
    match e.error_code {
        HD_SUCCESS | HD_INVALID_ENUM | HD_INVALID_VALUE | HD_INVALID_OPERATION => None,
        HD_COMM_ERROR => arm(ArmFault::CommError {
            code: "HD_COMM_ERROR",
        }),
        HD_COMM_CONFIG_ERROR => arm(ArmFault::CommError {
            code: "HD_COMM_CONFIG_ERROR",
        }),
        HD_EXCEEDED_MAX_FORCE => arm(ArmFault::ExceededMaxForce),
        HD_EXCEEDED_MAX_FORCE_IMPULSE => arm(ArmFault::ExceededImpulse),
        HD_EXCEEDED_MAX_VELOCITY => arm(ArmFault::ExceededVelocity),
        HD_WARM_MOTORS => arm(ArmFault::WarmMotors),
        HD_DEVICE_ALREADY_INITIATED => arm(ArmFault::AlreadyInitialised),
        HD_INVALID_LICENSE => arm(ArmFault::License),
        HD_BAD_HANDLE => arm(ArmFault::NotFound),
        HD_SCHEDULER_FULL => arm(ArmFault::Scheduler {
            code: "HD_SCHEDULER_FULL",
        }),
        HD_INVALID_PRIORITY => arm(ArmFault::Scheduler {
            code: "HD_INVALID_PRIORITY",
        }),
        HD_TIMER_ERROR => arm(ArmFault::Scheduler {
            code: "HD_TIMER_ERROR",
        }),
        HD_FORCE_ERROR => arm(ArmFault::Device {
            code: "HD_FORCE_ERROR",
        }),
        HD_ILLEGAL_BEGIN => arm(ArmFault::Device {
            code: "HD_ILLEGAL_BEGIN",
        }),
        HD_ILLEGAL_END => arm(ArmFault::Device {
            code: "HD_ILLEGAL_END",
        }),
        HD_FRAME_ERROR => arm(ArmFault::Device {
            code: "HD_FRAME_ERROR",
        }),
        HD_DEVICE_FAULT => arm(ArmFault::Device {
            code: "HD_DEVICE_FAULT",
        }),
        _ => arm(ArmFault::Device { code: "HD error" }),
    }
}

fn is_scheduler_error(f: DeviceFault) -> bool {
    matches!(f, DeviceFault::Arm(ArmFault::Scheduler { .. }))
}

impl ServoCallback for ServoState {
    fn frame(&mut self) -> bool {
        let t0 = Instant::now();
        if self.shared.stop.load(Ordering::Acquire) {
            self.commit_zero();
            self.shared.stopped.store(true, Ordering::Release);
            return false;
        }
        let gap = self
            .last_call
            .is_some_and(|p| t0 - p > self.stall.servo_gap);
        let dt = self
            .last_call
            .map_or(0.0, |p| (t0 - p).as_secs_f64().min(0.002));
        self.last_call = Some(t0);
        if gap {
            self.ramp.restart();
            self.quarantine = [Quarantine::default(); 2];
        }
        self.seq += 1;
        let lib = self.lib;

        // 1. Read every arm inside its frame.
        let mut s = ServoSample {
            seq: self.seq,
            t_s: (t0 - self.start).as_secs_f64(),
            ..ServoSample::default()
        };
        let mut fault: Option<(usize, DeviceFault)> = None;
        for i in 0..self.arms {
            let h = self.handles[i];
            lib.begin_frame(h);
            self.open[i] = true;
            lib.make_current(h);
            let p = lib.get_doubles(ffi::HD_CURRENT_POSITION);
            let v = lib.get_doubles(ffi::HD_CURRENT_VELOCITY);
            let m = lib.get_doubles(ffi::HD_CURRENT_TRANSFORM);
            s.position_m[i] = DVec3::new(p[0], p[1], p[2]) * 1e-3;
            s.velocity_m_s[i] = DVec3::new(v[0], v[1], v[2]) * 1e-3;
            // Column-major 4×4: the rotation is columns 0..3, rows 0..3.
            s.rotation[i] = DMat3::from_cols(
                DVec3::new(m[0], m[1], m[2]),
                DVec3::new(m[4], m[5], m[6]),
                DVec3::new(m[8], m[9], m[10]),
            );
            s.buttons[i] = lib.get_integers(ffi::HD_CURRENT_BUTTONS)[0];
            match lib.check_calibration() {
                ffi::HD_CALIBRATION_OK => {}
                ffi::HD_CALIBRATION_NEEDS_UPDATE if self.calibration_style[i] != 0 => {
                    // The vendor's procedure: update with the arm's own style (auto,
                    // encoder reset or inkwell); the force is off for the tick it happens in.
                    lib.update_calibration(self.calibration_style[i]);
                    fault.get_or_insert((i, DeviceFault::Arm(ArmFault::CalibrationNeeded)));
                }
                _ => {
                    fault.get_or_insert((i, DeviceFault::Arm(ArmFault::CalibrationNeeded)));
                }
            }
            if let Err(why) = self.quarantine[i].check(s.position_m[i]) {
                fault.get_or_insert((i, DeviceFault::Quarantined { why }));
            }
        }
        // The error stack, newest first; the first fault of the tick is the one shown.
        for _ in 0..16 {
            let e = lib.get_error();
            if e.error_code == ffi::HD_SUCCESS {
                break;
            }
            if let Some(f) = fault_of(e) {
                let arm = self.arm_of(e.hhd);
                // A real fault outranks a quarantine of the same tick.
                match fault {
                    Some((_, DeviceFault::Quarantined { .. })) | None => fault = Some((arm, f)),
                    _ => {}
                }
            }
        }
        if let Some((arm, f)) = fault {
            self.shared.faults.report(arm, f);
            if f == DeviceFault::Arm(ArmFault::WarmMotors) {
                self.cool_until = Some(t0 + COOL_DOWN);
            }
        }
        s.fault = fault;

        // 2. Publish.
        self.samples.write(s);
        let published = Instant::now();

        // 3. The answer to this tick, within the budget.
        let mut cmd = *self.commands.read();
        while cmd.seq < self.seq && published.elapsed() < REPLY_BUDGET {
            std::hint::spin_loop();
            if self.commands.update() {
                cmd = *self.commands.read();
            }
        }
        let got = Instant::now();
        let prev_published = self.prev_published.replace(published);
        let answered = cmd.seq.wrapping_add(1) >= self.seq;
        if answered {
            if self
                .last_answer
                .is_none_or(|a| got - a > self.stall.answer_gap)
            {
                self.ramp.restart();
            }
            self.last_answer = Some(got);
        }
        let forces = if cmd.seq == self.seq {
            self.shared.answered.fetch_add(1, Ordering::Relaxed);
            self.shared.latency.record(got - published);
            cmd.forces
        } else if cmd.seq.wrapping_add(1) == self.seq
            && prev_published.is_some_and(|p| got - p <= LATE_MAX)
        {
            self.shared.late.fetch_add(1, Ordering::Relaxed);
            cmd.forces
        } else {
            // No answer for two ticks: zero. A few in a row: the loop stopped or stalled,
            // and the force ramps in again when it is back (above).
            self.shared.missed.fetch_add(1, Ordering::Relaxed);
            [DVec3::ZERO; 2]
        };
        if cmd.rearms != self.last_command.rearms {
            self.ramp.restart();
        }
        self.last_command = cmd;

        // 4. Forces out: zero on any fault, cooling, interrupt; else ramped and capped.
        let cooling = self.cool_until.is_some_and(|t| t0 < t);
        let zero = fault.is_some() || cooling || EMERGENCY_STOP.load(Ordering::Relaxed);
        if zero {
            self.ramp.restart();
        }
        let gain = if zero { 0.0 } else { self.ramp.advance(dt) };
        let max_step = SLEW_N_PER_S * dt.max(1e-4).min(self.servo_period_s);
        for (i, &force) in forces.iter().enumerate().take(self.arms) {
            let target = cap_force(force * gain, self.continuous_n[i]);
            // Removing force is immediate; adding it is slew-limited.
            let f = if target == DVec3::ZERO {
                DVec3::ZERO
            } else {
                self.last_out[i] + (target - self.last_out[i]).clamp_length_max(max_step)
            };
            self.last_out[i] = f;
            lib.make_current(self.handles[i]);
            lib.set_doubles3(ffi::HD_CURRENT_FORCE, f.to_array());
        }
        for i in (0..self.arms).rev() {
            lib.end_frame(self.handles[i]);
            self.open[i] = false;
        }
        self.shared.ticks.fetch_add(1, Ordering::Relaxed);
        self.shared.work.record((published - t0) + got.elapsed());
        // A scheduler error ends the callback (the vendor's advice): the loop then times out
        // on its next read and reports the servo loop stopped.
        !fault.is_some_and(|(_, f)| is_scheduler_error(f))
    }

    fn after_panic(&mut self) {
        self.zero_and_close();
        self.shared.faults.report(
            0,
            DeviceFault::Other {
                why: "servo callback panicked",
            },
        );
        self.shared.stopped.store(true, Ordering::Release);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hd_codes_map_to_named_faults() {
        let e = |code| HdErrorInfo {
            error_code: code,
            internal_error_code: -28,
            hhd: 0,
        };
        assert_eq!(
            fault_of(e(ffi::HD_COMM_ERROR)),
            Some(DeviceFault::Arm(ArmFault::CommError {
                code: "HD_COMM_ERROR"
            }))
        );
        assert_eq!(
            fault_of(e(0x0202)),
            Some(DeviceFault::Arm(ArmFault::ExceededImpulse))
        );
        assert_eq!(
            fault_of(e(0x0200)),
            Some(DeviceFault::Arm(ArmFault::WarmMotors))
        );
        assert_eq!(
            fault_of(e(0x0600)),
            Some(DeviceFault::Arm(ArmFault::License))
        );
        assert_eq!(
            fault_of(e(0x0301)),
            Some(DeviceFault::Arm(ArmFault::AlreadyInitialised))
        );
        assert!(is_scheduler_error(fault_of(e(0x0501)).unwrap()));
        assert_eq!(fault_of(e(0x0100)), None);
    }

    #[test]
    fn the_histogram_reads_quantiles() {
        let h = MicrosHistogram::default();
        assert_eq!(h.quantile_us(0.5), None);
        for us in 1..=100 {
            h.record(Duration::from_micros(us));
        }
        assert_eq!(h.quantile_us(0.5), Some(51.0));
        assert_eq!(h.quantile_us(0.99), Some(100.0));
        h.record(Duration::from_secs(1));
        assert_eq!(h.quantile_us(1.0), Some(2000.0));
    }
}
