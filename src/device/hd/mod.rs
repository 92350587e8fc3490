//! Phantom / Touch arms through OpenHaptics HDAPI (libHD, opened at run time: [`ffi`]).
//!
//! Two arms by configured name — thumb and index — are initialised, each one's serial
//! checked against the configured one (swapped cables are caught at start), force output
//! enabled with the vendor's MAX_FORCE_CLAMPING, SOFTWARE_FORCE_LIMIT and FORCE_RAMPING on,
//! and one asynchronous servo callback ([`servo`]) serves both from the vendor's scheduler,
//! started once. Without the named arms, the default device alone is one arm: the pinch's
//! centre follows its tip, the thumb–index axis its stylus (the gimbal's X axis), and the
//! aperture is fixed ([`OneArm::aperture_m`]), closing while button 1 is held.
//!
//! [`HdArms`] is the loop's [`HapticDevice`]: its `read` waits (bounded, [`HdOptions::
//! read_timeout`]) for the servo tick's sample, so the real-time loop is paced by the device
//! (`rt::runner::Pacing::Device`), and its `write_forces` answers that same sample; the
//! servo callback waits ≤ 250 µs for the answer. Why this split and what it costs in
//! latency: docs/architecture-notes.md, "Haptic arms".

pub mod ffi;
pub mod servo;

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use glam::DVec3;

use self::ffi::{HdErrorInfo, HdLib, HdLoadError, Hhd};
use self::servo::{ForceCommand, ServoSample, ServoShared, ServoState};
use super::arm::{Clutch, ClutchKey, FaultBoard, FaultWatch};
use super::listing::DeviceEntry;
use super::lost_arm::LostArm;
use super::pointing::PointingSource;
use super::{DeviceFault, HapticDevice};
use crate::types::FingertipInput;
use crate::types::fault::ArmFault;

/// See [`super::lost_arm`]: one arm's comm errors for this long end the grasp.
pub use super::lost_arm::LOST_AFTER_S;

/// Names the vendor's dual-device configuration gives two arms (Touch_Setup).
pub const DEFAULT_THUMB: &str = "PHANToM 1";
pub const DEFAULT_INDEX: &str = "PHANToM 2";

/// One arm as configured: its Touch_Setup name (`None`: the default device), the serial it
/// must have, and where its base sits in the common arms frame (metres).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ArmSpec {
    pub name: Option<String>,
    pub serial: Option<String>,
    pub base_m: DVec3,
}

impl ArmSpec {
    pub fn named(name: &str) -> Self {
        Self {
            name: Some(name.to_string()),
            ..Self::default()
        }
    }

    fn label(&self) -> &str {
        self.name.as_deref().unwrap_or("default device")
    }
}

/// One arm driving both fingertips.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OneArm {
    /// Thumb–index distance with button 1 released, m.
    pub aperture_m: f64,
    /// … and held (closes at [`Self::close_speed_m_s`]).
    pub closed_aperture_m: f64,
    pub close_speed_m_s: f64,
}

impl Default for OneArm {
    fn default() -> Self {
        Self {
            aperture_m: 0.08,
            closed_aperture_m: 0.0,
            close_speed_m_s: 0.10,
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct HdOptions {
    pub thumb: ArmSpec,
    /// `None`: the thumb's arm alone drives both fingertips ([`OneArm`]).
    pub index: Option<ArmSpec>,
    /// When the named arms do not exist, open the default device alone (the contract of
    /// `--device phantom` without a configuration).
    pub fallback_to_default: bool,
    /// Servo rate asked of the scheduler, Hz (the paper ran 1.5 kHz; drivers often keep
    /// 1 kHz — the rate got is read back, [`HdArms::servo_rate_hz`]).
    pub rate_hz: u32,
    /// Buttons (HD_DEVICE_BUTTON_* mask) on either arm that hold the clutch.
    pub clutch_buttons: i32,
    pub one_arm: OneArm,
    /// How long `read` waits for a servo sample before reporting the servo loop stopped.
    pub read_timeout: Duration,
    /// What counts as a stall of the servo loop or of our loop (then the force ramps in).
    pub stall: servo::StallRules,
}

impl Default for HdOptions {
    fn default() -> Self {
        Self {
            thumb: ArmSpec::named(DEFAULT_THUMB),
            index: Some(ArmSpec::named(DEFAULT_INDEX)),
            fallback_to_default: true,
            rate_hz: 1500,
            clutch_buttons: ffi::HD_DEVICE_BUTTON_2,
            one_arm: OneArm::default(),
            read_timeout: Duration::from_millis(4),
            stall: servo::StallRules::default(),
        }
    }
}

/// What an arm says about itself after init.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ArmInfo {
    /// The configured name (`"Default Device"` for the default device).
    pub name: String,
    pub model: String,
    pub vendor: String,
    pub serial: String,
    /// Usable workspace, mm: min x, y, z, max x, y, z.
    pub workspace_mm: [f64; 6],
    pub max_force_n: f64,
    pub continuous_force_n: f64,
    /// `"ok"`, `"updated"` (auto-updated at start), `"needs manual input …"`.
    pub calibration: String,
    /// The style its calibration updates with (`HD_CALIBRATION_*`).
    #[serde(skip)]
    pub calibration_style: i32,
}

impl ArmInfo {
    pub fn entry(&self) -> DeviceEntry {
        let mut e = DeviceEntry::ok("phantom", self.name.clone());
        e.model = self.model.clone();
        e.serial = self.serial.clone();
        e.with("vendor", &self.vendor)
            .with("workspace_mm", self.workspace_mm)
            .with("max_force_n", self.max_force_n)
            .with("continuous_force_n", self.continuous_force_n)
            .with("calibration", &self.calibration)
    }
}

/// Why the arms could not be opened: one line naming the arm and the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HdOpenError {
    #[error(transparent)]
    Library(#[from] HdLoadError),
    #[error("{name}: {fault}")]
    Init { name: String, fault: ArmFault },
    #[error(
        "{role} arm {name} has serial {got} but the configuration says {expected}{hint}; fix devices.toml (or --{role}-serial) or swap the cables"
    )]
    Serial {
        role: &'static str,
        name: String,
        got: String,
        expected: String,
        /// ", which is the other arm's: the cables are swapped" when that is the case.
        hint: String,
    },
    #[error("{0}: the servo loop did not start (no sample within 1 s); restart the Touch driver")]
    NoServo(String),
}

fn init_fault(e: HdErrorInfo) -> ArmFault {
    match e.error_code {
        ffi::HD_DEVICE_ALREADY_INITIATED => ArmFault::AlreadyInitialised,
        ffi::HD_INVALID_LICENSE => ArmFault::License,
        ffi::HD_COMM_ERROR | ffi::HD_COMM_CONFIG_ERROR => ArmFault::CommError {
            code: "HD_COMM_ERROR",
        },
        _ => ArmFault::NotFound,
    }
}

/// The style the current arm updates its calibration with: auto, else encoder reset, else
/// inkwell (the vendor's order of preference); 0 when it reports none.
fn calibration_style(lib: &HdLib) -> i32 {
    let styles = lib.get_integers(ffi::HD_CALIBRATION_STYLE)[0];
    lib.drain_errors();
    [
        ffi::HD_CALIBRATION_AUTO,
        ffi::HD_CALIBRATION_ENCODER_RESET,
        ffi::HD_CALIBRATION_INKWELL,
    ]
    .into_iter()
    .find(|s| styles & s != 0)
    .unwrap_or(0)
}

/// Checks the current arm's calibration, updating it where its style allows.
fn calibration_label(lib: &HdLib) -> String {
    match lib.check_calibration() {
        ffi::HD_CALIBRATION_OK => "ok".into(),
        ffi::HD_CALIBRATION_NEEDS_UPDATE => {
            let style = calibration_style(lib);
            if style != 0 {
                lib.update_calibration(style);
                lib.drain_errors();
                if lib.check_calibration() == ffi::HD_CALIBRATION_OK {
                    return "updated".into();
                }
            }
            "needs update: put the stylus in the inkwell".into()
        }
        ffi::HD_CALIBRATION_NEEDS_MANUAL_INPUT => {
            "needs manual input: put the stylus in the inkwell or run Touch_Diagnostic".into()
        }
        other => format!("unknown ({other:#x})"),
    }
}

/// Reads what an initialised, current arm says about itself (set-up only: allocates).
fn read_info(lib: &HdLib, name: &str) -> ArmInfo {
    let ws = lib.get_doubles(ffi::HD_USABLE_WORKSPACE_DIMENSIONS);
    let max = lib.get_doubles(ffi::HD_NOMINAL_MAX_FORCE)[0];
    let cont = lib.get_doubles(ffi::HD_NOMINAL_MAX_CONTINUOUS_FORCE)[0];
    let info = ArmInfo {
        name: name.to_string(),
        model: lib.get_string(ffi::HD_DEVICE_MODEL_TYPE),
        vendor: lib.get_string(ffi::HD_DEVICE_VENDOR),
        serial: lib.get_string(ffi::HD_DEVICE_SERIAL_NUMBER),
        workspace_mm: [ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]],
        max_force_n: if max.is_finite() { max } else { 0.0 },
        continuous_force_n: if cont.is_finite() { cont } else { 0.0 },
        calibration: calibration_label(lib),
        calibration_style: calibration_style(lib),
    };
    lib.drain_errors();
    info
}

/// Inits one arm by name (`None`: the default device).
fn init(lib: &HdLib, spec: &ArmSpec) -> Result<(Hhd, ArmInfo), HdOpenError> {
    let h = lib
        .init_device(spec.name.as_deref())
        .map_err(|e| HdOpenError::Init {
            name: spec.label().to_string(),
            fault: init_fault(e),
        })?;
    lib.make_current(h);
    let info = read_info(lib, spec.name.as_deref().unwrap_or("Default Device"));
    Ok((h, info))
}

/// Lists the arms `specs` name (each initialised, read and released), or why none can be:
/// the `graspxr devices` entries for kind `phantom`. With `fallback`, the default device is
/// tried when none of the names exists.
pub fn list(specs: &[ArmSpec], fallback: bool) -> Vec<DeviceEntry> {
    let lib = match ffi::library() {
        Ok(lib) => lib,
        Err(e) => return vec![DeviceEntry::error("phantom", "libHD", e)],
    };
    let mut out = Vec::new();
    let mut found = 0;
    for spec in specs {
        match init(lib, spec) {
            Ok((h, info)) => {
                found += 1;
                lib.disable_device(h);
                lib.drain_errors();
                out.push(info.entry().with("library", &lib.path));
            }
            Err(e) => out.push(DeviceEntry::error("phantom", spec.label(), e)),
        }
    }
    if found == 0
        && fallback
        && let Ok((h, info)) = init(lib, &ArmSpec::default())
    {
        lib.disable_device(h);
        lib.drain_errors();
        out.push(info.entry().with("library", &lib.path));
    }
    out
}

/// The arms as the real-time loop's device. See the module docs.
pub struct HdArms {
    name: String,
    info: Vec<ArmInfo>,
    lib: &'static HdLib,
    handles: [Hhd; 2],
    arms: usize,
    sched: ffi::HdSchedulerHandle,
    samples: triple_buffer::Output<ServoSample>,
    commands: triple_buffer::Input<ForceCommand>,
    shared: Arc<ServoShared>,
    rate_hz: f64,
    base: [DVec3; 2],
    one_arm: OneArm,
    aperture_m: f64,
    clutch_buttons: i32,
    clutch: Clutch,
    clutch_key: ClutchKey,
    clutched: bool,
    rearm: bool,
    /// Re-arms sent to the servo so far ([`ForceCommand::rearms`]).
    rearms: u64,
    last_seq: u64,
    last_t_s: f64,
    last_arrival: Option<Instant>,
    timeout: Duration,
    stall_s: f64,
    pointing: Option<Box<dyn PointingSource>>,
    closed: bool,
    /// An arm lost (unplugged) ends the grasp: the hand opens from the last good reading
    /// (the forces are already zero: every servo tick of a lost arm faults).
    lost: LostArm,
}

impl HdArms {
    /// Opens the arms (see [`HdOptions`]), starts the servo loop and waits for its first
    /// sample. `pointing` gives the index direction (eq 4) when the arm has no encoder of its
    /// own for it (the HID gimbal).
    pub fn open(
        opts: &HdOptions,
        pointing: Option<Box<dyn PointingSource>>,
    ) -> Result<Self, HdOpenError> {
        let lib = ffi::library()?;
        lib.drain_errors();
        let mut opened: Vec<(Hhd, ArmInfo, &ArmSpec)> = Vec::new();
        let close_all = |opened: &[(Hhd, ArmInfo, &ArmSpec)]| {
            for (h, _, _) in opened {
                lib.disable_device(*h);
            }
            lib.drain_errors();
        };
        let default = ArmSpec::default();
        match init(lib, &opts.thumb) {
            Ok((h, info)) => opened.push((h, info, &opts.thumb)),
            Err(HdOpenError::Init {
                fault: ArmFault::NotFound,
                ..
            }) if opts.fallback_to_default && opts.thumb.name.is_some() => {
                let (h, info) = init(lib, &default)?;
                opened.push((h, info, &default));
            }
            Err(e) => return Err(e),
        }
        let one_arm = opened[0].2.name.is_none();
        if let (Some(index), false) = (&opts.index, one_arm) {
            match init(lib, index) {
                Ok((h, info)) => opened.push((h, info, index)),
                Err(e) => {
                    close_all(&opened);
                    return Err(e);
                }
            }
        }
        // Serials: each arm has the one configured for it; a serial that belongs to the
        // other arm means the cables (or names) are swapped.
        let roles = ["thumb", "index"];
        for (k, (_, info, spec)) in opened.iter().enumerate() {
            if let Some(expected) = spec.serial.as_deref().filter(|s| !s.is_empty())
                && info.serial != expected
            {
                let other = opened
                    .iter()
                    .enumerate()
                    .find(|(j, (_, _, s))| *j != k && s.serial.as_deref() == Some(&*info.serial));
                let hint = if other.is_some() {
                    ", which is the other arm's: the cables are swapped".to_string()
                } else {
                    String::new()
                };
                let e = HdOpenError::Serial {
                    role: roles[k],
                    name: info.name.clone(),
                    got: info.serial.clone(),
                    expected: expected.to_string(),
                    hint,
                };
                close_all(&opened);
                return Err(e);
            }
        }
        // Force output with the vendor's own limits on.
        for (h, _, _) in &opened {
            lib.make_current(*h);
            for cap in [
                ffi::HD_MAX_FORCE_CLAMPING,
                ffi::HD_SOFTWARE_FORCE_LIMIT,
                ffi::HD_FORCE_RAMPING,
                ffi::HD_FORCE_OUTPUT,
            ] {
                lib.enable(cap);
            }
        }
        lib.drain_errors();
        let arms = opened.len();
        let mut handles = [opened[0].0; 2];
        let mut base = [DVec3::ZERO; 2];
        let mut continuous = [0.0; 2];
        let mut styles = [0; 2];
        for (k, (h, info, spec)) in opened.iter().enumerate() {
            handles[k] = *h;
            styles[k] = info.calibration_style;
            base[k] = spec.base_m;
            continuous[k] = if info.continuous_force_n > 0.0 {
                info.continuous_force_n
            } else {
                info.max_force_n
            };
        }
        let info: Vec<ArmInfo> = opened.into_iter().map(|(_, i, _)| i).collect();
        let name = info
            .iter()
            .map(|i| i.name.as_str())
            .collect::<Vec<_>>()
            .join(" + ");

        // The exchange, made before the scheduler starts.
        let (sample_in, samples) =
            triple_buffer::TripleBuffer::new(&ServoSample::default()).split();
        let (commands, command_out) =
            triple_buffer::TripleBuffer::new(&ForceCommand::default()).split();
        let shared = Arc::new(ServoShared {
            faults: Arc::new(FaultBoard::default()),
            ..ServoShared::default()
        });
        lib.set_scheduler_rate(opts.rate_hz);
        let mut rate_hz = opts.rate_hz;
        if lib.drain_errors() > 0 {
            lib.set_scheduler_rate(1000);
            lib.drain_errors();
            rate_hz = 1000;
        }
        let mut state = ServoState::new(
            lib,
            handles,
            arms,
            continuous,
            styles,
            opts.stall,
            sample_in,
            command_out,
            shared.clone(),
        );
        state.servo_period_s = 1.0 / f64::from(rate_hz.max(1));
        let sched = lib.schedule_servo(state);
        lib.start_scheduler();
        lib.make_current(handles[0]);
        let rate = lib.get_doubles(ffi::HD_UPDATE_RATE)[0];
        lib.drain_errors();
        let mut me = Self {
            name,
            info,
            lib,
            handles,
            arms,
            sched,
            samples,
            commands,
            shared,
            rate_hz: if rate.is_finite() && rate > 0.0 {
                rate
            } else {
                opts.rate_hz as f64
            },
            base,
            one_arm: opts.one_arm,
            aperture_m: opts.one_arm.aperture_m,
            clutch_buttons: opts.clutch_buttons,
            clutch: Clutch::default(),
            clutch_key: ClutchKey::default(),
            clutched: false,
            rearm: true,
            rearms: 0,
            last_seq: 0,
            last_t_s: 0.0,
            last_arrival: None,
            timeout: opts.read_timeout,
            stall_s: opts.stall.servo_gap.as_secs_f64(),
            pointing,
            closed: false,
            lost: LostArm::default(),
        };
        let t0 = Instant::now();
        while !me.samples.update() || me.samples.read().seq == 0 {
            if t0.elapsed() > Duration::from_secs(1) {
                let e = HdOpenError::NoServo(me.name.clone());
                me.close();
                return Err(e);
            }
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(me)
    }

    pub fn info(&self) -> &[ArmInfo] {
        &self.info
    }

    /// The servo rate the scheduler reports, Hz.
    pub fn servo_rate_hz(&self) -> f64 {
        self.rate_hz
    }

    pub fn arms(&self) -> usize {
        self.arms
    }

    /// The clutch's key, for a window to hold (shared with the device).
    pub fn clutch_key(&self) -> ClutchKey {
        self.clutch_key.clone()
    }

    /// What the UI reads to show the arms' faults.
    pub fn fault_watch(&self) -> FaultWatch {
        let n = |k: usize| {
            self.info
                .get(k)
                .or(self.info.first())
                .map_or(String::new(), |i| i.name.clone())
        };
        FaultWatch::new(self.shared.faults.clone(), [n(0), n(1)])
    }

    /// The servo loop's counters and timing (shared; read from any thread).
    pub fn servo_stats(&self) -> Arc<ServoShared> {
        self.shared.clone()
    }

    /// Zero force on both, the callback ended, the scheduler stopped, the arms disabled.
    /// Bounded: if the servo thread does not answer within 100 ms (it died), the scheduler is
    /// stopped anyway; if stopping hangs in the driver, the rest happens on a helper thread
    /// and this returns after 2 s.
    fn close(&mut self) {
        if self.closed {
            return;
        }
        self.closed = true;
        self.rearms += 1;
        self.commands.write(ForceCommand {
            seq: self.last_seq,
            forces: [DVec3::ZERO; 2],
            rearms: self.rearms,
        });
        self.shared.stop.store(true, Ordering::Release);
        let t0 = Instant::now();
        while !self.shared.stopped.load(Ordering::Acquire)
            && t0.elapsed() < Duration::from_millis(100)
        {
            std::thread::sleep(Duration::from_micros(200));
        }
        let (lib, handles, arms, sched) = (self.lib, self.handles, self.arms, self.sched);
        let (tx, rx) = std::sync::mpsc::channel();
        let stopper = std::thread::Builder::new()
            .name("graspxr-hd-stop".into())
            .spawn(move || {
                lib.stop_scheduler();
                lib.unschedule(sched);
                for &h in &handles[..arms] {
                    lib.make_current(h);
                    lib.disable(ffi::HD_FORCE_OUTPUT);
                    lib.disable_device(h);
                }
                lib.drain_errors();
                let _ = tx.send(());
            });
        if stopper.is_ok() {
            let _ = rx.recv_timeout(Duration::from_secs(2));
        }
    }

    fn wait_sample(&mut self) -> Result<ServoSample, DeviceFault> {
        let t0 = Instant::now();
        let period = Duration::from_secs_f64(1.0 / self.rate_hz.clamp(100.0, 4000.0));
        // The next sample is due a servo period after the last one arrived: sleep through
        // most of that in one go, then check in short steps. A real-time-priority thread
        // that spun, yielded or woke every few microseconds here would starve the rest of
        // the machine (the renderer, the servo thread itself).
        let due = self.last_arrival.map(|a| a + period);
        loop {
            if self.samples.update() || self.samples.read().seq > self.last_seq {
                let s = *self.samples.read();
                if s.seq > self.last_seq {
                    self.last_arrival = Some(Instant::now());
                    return Ok(s);
                }
            }
            let now = Instant::now();
            if now - t0 > self.timeout {
                return Err(DeviceFault::ServoStopped {
                    ms: self.timeout.as_millis() as u32,
                });
            }
            match due {
                Some(d) if d > now + Duration::from_micros(150) => {
                    std::thread::sleep(d - now - Duration::from_micros(100));
                }
                _ => std::thread::sleep(Duration::from_micros(50)),
            }
        }
    }
}

impl HapticDevice for HdArms {
    fn name(&self) -> &str {
        &self.name
    }

    fn read(&mut self, _dt: f64) -> Result<FingertipInput, DeviceFault> {
        let s = match self.wait_sample() {
            Ok(s) => s,
            Err(f) => {
                self.shared.faults.report(0, f);
                self.rearm = true;
                return Err(f);
            }
        };
        let gap = s.t_s - self.last_t_s;
        // This loop was away (stalled, or its thread starved) longer than a stall: re-arm.
        if self.last_seq > 0 && gap > self.stall_s {
            self.rearm = true;
        }
        let dt = gap.clamp(0.0, 0.01);
        self.last_seq = s.seq;
        self.last_t_s = s.t_s;
        if let Some((arm, f)) = s.fault {
            self.rearm = true;
            return self.lost.fault(arm, f, s.t_s, dt);
        }
        if let Some(u) = self.lost.answered(dt) {
            return Ok(u);
        }
        let n = self.arms;
        let held =
            self.clutch_key.held() || s.buttons[..n].iter().any(|b| b & self.clutch_buttons != 0);
        let raw_centre = if n == 2 {
            0.5 * (s.position_m[0] + self.base[0] + s.position_m[1] + self.base[1])
        } else {
            s.position_m[0] + self.base[0]
        };
        let c = self.clutch.update(raw_centre, held);
        self.clutched = c.engaged;
        self.rearm |= c.released;
        let dir = self.pointing.as_mut().and_then(|p| p.direction());
        let u = if n == 2 {
            FingertipInput {
                thumb: s.position_m[0] + self.base[0] + c.offset,
                index: s.position_m[1] + self.base[1] + c.offset,
                index_dir: dir,
            }
        } else {
            // One arm: the stylus's X axis is thumb → index; button 1 closes the pinch.
            let closing = s.buttons[0] & ffi::HD_DEVICE_BUTTON_1 != 0;
            let a = &self.one_arm;
            let step = a.close_speed_m_s * dt;
            self.aperture_m = if closing {
                (self.aperture_m - step).max(a.closed_aperture_m)
            } else {
                (self.aperture_m + step).min(a.aperture_m)
            };
            let axis = (s.rotation[0] * DVec3::X)
                .try_normalize()
                .unwrap_or(DVec3::X);
            let centre = raw_centre + c.offset;
            let half = 0.5 * self.aperture_m * axis;
            FingertipInput {
                thumb: centre - half,
                index: centre + half,
                index_dir: dir,
            }
        };
        Ok(self.lost.read(u))
    }

    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        let forces = if self.clutched {
            [DVec3::ZERO; 2]
        } else if self.arms == 1 {
            [forces[0] + forces[1], DVec3::ZERO]
        } else {
            forces
        };
        if std::mem::take(&mut self.rearm) {
            self.rearms += 1;
        }
        self.commands.write(ForceCommand {
            seq: self.last_seq,
            forces,
            rearms: self.rearms,
        });
        Ok(())
    }

    fn paces_loop(&self) -> bool {
        true
    }

    fn zero_forces(&mut self) {
        if self.closed {
            return;
        }
        self.rearm = false;
        self.rearms += 1;
        self.commands.write(ForceCommand {
            seq: self.last_seq,
            forces: [DVec3::ZERO; 2],
            rearms: self.rearms,
        });
    }
}

impl Drop for HdArms {
    fn drop(&mut self) {
        self.close();
    }
}
