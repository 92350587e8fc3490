//! `graspxr calibrate`: colocation of a haptic device with the tracked space (DESIGN §3: eq 1's
//! u is read "in the world frame after the calibration transform").
//!
//! The user holds the haptic device's tip (thimble) and a tracked controller's tip together at
//! ≥ 4 physical points and pulls the trigger at each. Each press records a point pair (device
//! frame, STAGE frame) once both have been still; [`solve`] fits the rigid device → stage
//! transform (Kabsch, [`rigid_fit`]), reports the residuals, and the [`Calibration`] is saved
//! as JSON. `graspxr run` then wraps the device in [`crate::device::calibrated::Calibrated`]
//! with device → world = [`default_stage_to_world`] ∘ device → stage, so the rendered hand
//! sits on the animator's fingers.
//!
//! Why a rigid fit and not an affine one: the arm's kinematics are already metric; an affine
//! fit would absorb tracking noise as shear and scale, and 4–6 points cannot tell them apart
//! from the noise. Why ≥ 4 points when 3 determine the rotation: with a fourth the residual
//! measures something, so a slipped thimble shows up as a large RMS instead of a wrong
//! transform that looks perfect.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::device::HapticDevice;
use crate::device::waypoints::{WaypointDevice, WaypointScript};
use crate::math::{Pose, rigid_fit};

/// Fewest pairs [`solve`] accepts.
pub const MIN_PAIRS: usize = 4;
/// Smallest spread of the points across their second principal direction, m.
pub const MIN_SPAN_M: f64 = 0.01;
/// RMS residual above which the report warns (thimble slipped, controller tip offset wrong).
pub const WARN_RMS_MM: f64 = 3.0;

/// Where the scene's world frame sits in the OpenXR STAGE space: the scene's origin is on a
/// virtual table top 0.80 m above the stage floor and 0.35 m in front of the stage origin
/// (the user stands at the stage origin facing −Z), axes parallel (both +Y up, DESIGN §4).
/// So world = stage − (0, 0.80, −0.35), i.e. stage → world is the translation (0, −0.80,
/// +0.35): a scene object at the world origin appears on the table at arm's reach.
pub fn default_stage_to_world() -> Pose {
    Pose::from_translation(DVec3::new(0.0, -0.80, 0.35))
}

/// Default calibration file: `$XDG_CONFIG_HOME/graspxr/calibration.json`, else
/// `~/.config/graspxr/calibration.json`; `None` without either variable.
pub fn default_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|h| !h.is_empty())
                .map(|h| PathBuf::from(h).join(".config"))
        })?;
    Some(base.join("graspxr").join("calibration.json"))
}

/// Everything that can go wrong, one line each, naming the file and the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    #[error("{path}: no calibration file; run `graspxr calibrate` first")]
    Missing { path: String },
    #[error("{path}:{line}:{column}: {why}; fix the file or run `graspxr calibrate` again")]
    Malformed {
        path: String,
        line: usize,
        column: usize,
        why: String,
    },
    #[error("{path}: {why}; refused, run `graspxr calibrate` again")]
    Refused { path: String, why: String },
    #[error("{path}: {why}")]
    Io { path: String, why: String },
    #[error("{got} point pairs: a calibration needs at least {MIN_PAIRS}; record more points")]
    TooFewPairs { got: usize },
    #[error(
        "the points span less than 1 cm across ({span_mm:.1} mm); touch points that span a plane or a volume"
    )]
    Degenerate { span_mm: f64 },
    #[error("point pair {index}: non-finite coordinates; check the device and the tracking")]
    NonFinite { index: usize },
    #[error("{device}: {why}")]
    Device { device: String, why: String },
    #[error("tracked source: {0}")]
    Tracked(String),
    #[error(
        "the tracked source ended after {got} of {want} points; calibrate again and record every point"
    )]
    Ended { got: usize, want: usize },
}

/// One physical point seen in both frames, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointPair {
    /// Haptic device tip, device frame.
    pub device: DVec3,
    /// Tracked controller tip, STAGE frame.
    pub tracked: DVec3,
}

/// The rigid transform as stored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidTransform {
    pub rotation_xyzw: [f64; 4],
    pub translation_m: [f64; 3],
}

impl From<Pose> for RigidTransform {
    fn from(p: Pose) -> Self {
        let q = p.rotation.normalize();
        Self {
            rotation_xyzw: [q.x, q.y, q.z, q.w],
            translation_m: p.translation.to_array(),
        }
    }
}

/// One recorded pair with its residual after the fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairRecord {
    pub device_m: [f64; 3],
    pub tracked_m: [f64; 3],
    pub residual_mm: f64,
}

/// The calibration file (`version` 1).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub version: u32,
    /// Which device was calibrated (its `HapticDevice::name`).
    pub device: String,
    pub device_to_stage: RigidTransform,
    pub rms_mm: f64,
    pub max_mm: f64,
    pub pairs: Vec<PairRecord>,
    /// RFC 3339, UTC.
    pub created: String,
}

impl Calibration {
    pub const VERSION: u32 = 1;

    /// The device → stage transform.
    pub fn device_to_stage(&self) -> Pose {
        let [x, y, z, w] = self.device_to_stage.rotation_xyzw;
        Pose::new(
            DQuat::from_xyzw(x, y, z, w).normalize(),
            DVec3::from_array(self.device_to_stage.translation_m),
        )
    }

    /// Device → world for `run`: `stage_to_world ∘ device_to_stage`.
    pub fn device_to_world(&self, stage_to_world: &Pose) -> Pose {
        stage_to_world.mul_pose(&self.device_to_stage())
    }

    /// A warning line when the fit is poor (RMS above [`WARN_RMS_MM`]); not a failure.
    pub fn warning(&self) -> Option<String> {
        (self.rms_mm > WARN_RMS_MM).then(|| {
            format!(
                "warning: RMS residual {:.2} mm is above {WARN_RMS_MM} mm; check that the thimble \
                 and the controller tip touched the same spots, and calibrate again",
                self.rms_mm
            )
        })
    }

    /// `calibration: 5 pairs, RMS 0.31 mm, max 0.52 mm → FILE`.
    pub fn report_line(&self, path: &Path) -> String {
        format!(
            "calibration: {} pairs, RMS {:.2} mm, max {:.2} mm → {}",
            self.pairs.len(),
            self.rms_mm,
            self.max_mm,
            path.display()
        )
    }

    /// Reads and checks a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibrateError> {
        let name = path.display().to_string();
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(CalibrateError::Missing { path: name });
            }
            Err(e) => {
                return Err(CalibrateError::Io {
                    path: name,
                    why: e.to_string(),
                });
            }
        };
        let cal: Calibration =
            serde_json::from_str(&text).map_err(|e| CalibrateError::Malformed {
                path: name.clone(),
                line: e.line(),
                column: e.column(),
                why: one_line(&e.to_string()),
            })?;
        cal.check()
            .map_err(|why| CalibrateError::Refused { path: name, why })?;
        Ok(cal)
    }

    fn check(&self) -> Result<(), String> {
        if self.version != Self::VERSION {
            return Err(format!(
                "version {} (this build reads version {})",
                self.version,
                Self::VERSION
            ));
        }
        let q = self.device_to_stage.rotation_xyzw;
        let t = self.device_to_stage.translation_m;
        if !q.iter().chain(&t).all(|v| v.is_finite()) {
            return Err("device_to_stage has non-finite numbers".into());
        }
        let len = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (len - 1.0).abs() > 1e-6 {
            return Err(format!(
                "rotation_xyzw is not a unit quaternion (length {len:.6})"
            ));
        }
        Ok(())
    }

    /// Writes the file atomically (a temporary file beside it, then rename), creating the
    /// folder, so a crash never leaves a half-written calibration for `run` to load.
    pub fn save(&self, path: &Path) -> Result<(), CalibrateError> {
        let io = |e: std::io::Error| CalibrateError::Io {
            path: path.display().to_string(),
            why: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let text = serde_json::to_string_pretty(self).map_err(|e| CalibrateError::Io {
            path: path.display().to_string(),
            why: e.to_string(),
        })?;
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        std::fs::write(&tmp, text + "\n").map_err(io)?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// RMS spread of the centred points along their second principal direction, metres: ~0 when
/// they are collinear or coincident (the rotation about their line is then undetermined).
fn second_span(points: &[DVec3]) -> f64 {
    let n = points.len().max(1) as f64;
    let c = points.iter().copied().sum::<DVec3>() / n;
    let mut m = nalgebra::Matrix3::<f64>::zeros();
    for p in points {
        let d = *p - c;
        let v = nalgebra::Vector3::new(d.x, d.y, d.z);
        m += v * v.transpose();
    }
    let mut ev: Vec<f64> = m.symmetric_eigenvalues().iter().copied().collect();
    ev.sort_by(|a, b| b.total_cmp(a));
    (ev[1].max(0.0) / n).sqrt()
}

/// Fits device → stage to `pairs` for `device`. Refuses fewer than [`MIN_PAIRS`] pairs,
/// non-finite points, and point sets whose second principal span (2 × RMS spread across
/// their main line) is under [`MIN_SPAN_M`]. Residuals are reported per pair, RMS and max.
pub fn solve(pairs: &[PointPair], device: &str) -> Result<Calibration, CalibrateError> {
    if pairs.len() < MIN_PAIRS {
        return Err(CalibrateError::TooFewPairs { got: pairs.len() });
    }
    if let Some(i) = pairs
        .iter()
        .position(|p| !(p.device.is_finite() && p.tracked.is_finite()))
    {
        return Err(CalibrateError::NonFinite { index: i + 1 });
    }
    let from: Vec<DVec3> = pairs.iter().map(|p| p.device).collect();
    let to: Vec<DVec3> = pairs.iter().map(|p| p.tracked).collect();
    let span = 2.0 * second_span(&from).min(second_span(&to));
    if span < MIN_SPAN_M {
        return Err(CalibrateError::Degenerate {
            span_mm: span * 1e3,
        });
    }
    let (pose, rms) = rigid_fit(&from, &to).ok_or(CalibrateError::Degenerate {
        span_mm: span * 1e3,
    })?;
    let records: Vec<PairRecord> = pairs
        .iter()
        .map(|p| PairRecord {
            device_m: p.device.to_array(),
            tracked_m: p.tracked.to_array(),
            residual_mm: (pose.transform_point(p.device) - p.tracked).length() * 1e3,
        })
        .collect();
    let max_mm = records.iter().map(|r| r.residual_mm).fold(0.0, f64::max);
    Ok(Calibration {
        version: Calibration::VERSION,
        device: device.to_string(),
        device_to_stage: pose.into(),
        rms_mm: rms * 1e3,
        max_mm,
        pairs: records,
        created: rfc3339_now(),
    })
}

/// Reads point pairs from CSV with the header
/// `device_x,device_y,device_z,tracked_x,tracked_y,tracked_z` (metres).
pub fn read_pairs_csv(path: &Path) -> Result<Vec<PointPair>, CalibrateError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CalibrateError::Io {
        path: name.clone(),
        why: e.to_string(),
    })?;
    parse_pairs_csv(&text).map_err(|(line, column, why)| CalibrateError::Malformed {
        path: name,
        line,
        column,
        why,
    })
}

/// The CSV header [`read_pairs_csv`] expects.
pub const PAIRS_CSV_HEADER: &str = "device_x,device_y,device_z,tracked_x,tracked_y,tracked_z";

fn parse_pairs_csv(text: &str) -> Result<Vec<PointPair>, (usize, usize, String)> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let header_ok = lines
        .next()
        .is_some_and(|(_, h)| h.split(',').map(str::trim).eq(PAIRS_CSV_HEADER.split(',')));
    if !header_ok {
        return Err((1, 1, format!("expected the header `{PAIRS_CSV_HEADER}`")));
    }
    let mut pairs = Vec::new();
    for (line, l) in lines {
        let mut v = [0.0f64; 6];
        let mut fields = l.split(',');
        let mut column = 1;
        for (k, slot) in v.iter_mut().enumerate() {
            let f = fields.next().ok_or((
                line,
                l.len() + 1,
                format!("expected 6 numbers, found {k}"),
            ))?;
            *slot = f
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or((
                    line,
                    column,
                    format!("`{}` is not a finite number", f.trim()),
                ))?;
            column += f.len() + 1;
        }
        if fields.next().is_some() {
            return Err((line, column, "more than 6 fields".into()));
        }
        pairs.push(PointPair {
            device: DVec3::new(v[0], v[1], v[2]),
            tracked: DVec3::new(v[3], v[4], v[5]),
        });
    }
    Ok(pairs)
}

/// Now as RFC 3339 UTC (`2025-01-31T12:00:00Z`).
pub fn rfc3339_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    rfc3339(secs)
}

/// Unix seconds → RFC 3339 UTC (days → civil date after H. Hinnant's algorithm).
pub fn rfc3339(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let rem = unix_s % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}

/// What one [`PairCollector::feed`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Collected {
    /// No trigger press this frame.
    Nothing,
    /// The press recorded pair number `n` (1-based).
    Recorded(usize),
    /// The press was refused; [`PairCollector::status`] says why.
    Refused,
}

/// Turns a per-frame stream of (device tip, tracked tip, trigger) into point pairs. Pure: no
/// device, clock or OpenXR, so the whole interaction is unit-testable.
///
/// A pair is recorded on a trigger press edge when both tips have been still over the last
/// [`Self::WINDOW_S`] (every sample within [`Self::STILL_M`] of the window's mean); the pair is
/// that window's mean in each frame, which averages the tracking noise of ~20 frames. A press
/// while moving, or at a spot closer than [`Self::MIN_SEPARATION_M`] to an earlier point, is
/// refused with the reason in [`Self::status`].
pub struct PairCollector {
    want: usize,
    window: VecDeque<(f64, DVec3, DVec3)>,
    pairs: Vec<PointPair>,
    was_pressed: bool,
    status: String,
}

impl PairCollector {
    pub const WINDOW_S: f64 = 0.25;
    pub const STILL_M: f64 = 0.002;
    pub const MIN_SEPARATION_M: f64 = 0.02;

    /// Collects `points` pairs (at least [`MIN_PAIRS`]).
    pub fn new(points: usize) -> Self {
        let want = points.max(MIN_PAIRS);
        let mut c = Self {
            want,
            window: VecDeque::new(),
            pairs: Vec::with_capacity(want),
            was_pressed: false,
            status: String::new(),
        };
        c.status = c.prompt();
        c
    }

    fn prompt(&self) -> String {
        format!(
            "point {}/{}: hold the thimble and the controller together at a new spot and pull the trigger",
            self.pairs.len() + 1,
            self.want
        )
    }

    /// One frame: `time_s` increasing, tips in the device and STAGE frames.
    pub fn feed(
        &mut self,
        time_s: f64,
        device_tip: DVec3,
        tracked_tip: DVec3,
        trigger_pressed: bool,
    ) -> Collected {
        let press = trigger_pressed && !self.was_pressed;
        self.was_pressed = trigger_pressed;
        if !(time_s.is_finite() && device_tip.is_finite() && tracked_tip.is_finite()) {
            // A dropped frame of tracking: start the stillness window over.
            self.window.clear();
            if press && !self.done() {
                self.status = format!(
                    "point {}/{} refused: the controller is not tracked; keep it in view and pull the trigger again",
                    self.pairs.len() + 1,
                    self.want
                );
                return Collected::Refused;
            }
            return Collected::Nothing;
        }
        self.window.push_back((time_s, device_tip, tracked_tip));
        while self
            .window
            .front()
            .is_some_and(|(t, _, _)| *t < time_s - Self::WINDOW_S)
        {
            self.window.pop_front();
        }
        if !press || self.done() {
            return Collected::Nothing;
        }
        let k = self.pairs.len() + 1;
        let span =
            self.window.back().map_or(0.0, |b| b.0) - self.window.front().map_or(0.0, |f| f.0);
        if self.window.len() < 3 || span < 0.8 * Self::WINDOW_S {
            self.status = format!(
                "point {k}/{} refused: hold both still for a quarter second before pulling the trigger",
                self.want
            );
            return Collected::Refused;
        }
        let n = self.window.len() as f64;
        let md = self.window.iter().map(|w| w.1).sum::<DVec3>() / n;
        let mt = self.window.iter().map(|w| w.2).sum::<DVec3>() / n;
        let sd = self
            .window
            .iter()
            .map(|w| (w.1 - md).length())
            .fold(0.0, f64::max);
        let st = self
            .window
            .iter()
            .map(|w| (w.2 - mt).length())
            .fold(0.0, f64::max);
        if sd > Self::STILL_M || st > Self::STILL_M {
            let (what, s) = if st >= sd {
                ("controller", st)
            } else {
                ("thimble", sd)
            };
            self.status = format!(
                "point {k}/{} refused: the {what} moved {:.1} mm in the last 0.25 s; hold both still and pull the trigger again",
                self.want,
                s * 1e3
            );
            return Collected::Refused;
        }
        if let Some((i, d)) = self
            .pairs
            .iter()
            .map(|p| (p.device - md).length())
            .enumerate()
            .find(|(_, d)| *d < Self::MIN_SEPARATION_M)
        {
            self.status = format!(
                "point {k}/{} refused: {:.1} cm from point {}; move at least 2 cm away",
                self.want,
                d * 100.0,
                i + 1
            );
            return Collected::Refused;
        }
        self.pairs.push(PointPair {
            device: md,
            tracked: mt,
        });
        self.status = if self.done() {
            format!("all {} points recorded", self.want)
        } else {
            self.prompt()
        };
        Collected::Recorded(self.pairs.len())
    }

    /// One line for the user: what to do next, or why the last press was refused.
    pub fn status(&self) -> &str {
        &self.status
    }

    pub fn pairs(&self) -> &[PointPair] {
        &self.pairs
    }

    pub fn wanted(&self) -> usize {
        self.want
    }

    pub fn done(&self) -> bool {
        self.pairs.len() >= self.want
    }
}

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

/// How to calibrate.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrateOptions {
    /// Haptic device: `scripted` (a [`WaypointDevice`] playing `device_script`).
    pub device: String,
    pub device_script: Option<PathBuf>,
    /// Pairs to record (≥ [`MIN_PAIRS`]).
    pub points: usize,
    /// Where the calibration is saved (by the caller, after [`run_live`]).
    pub out: PathBuf,
    /// Print each new status line on stderr.
    pub progress: bool,
}

impl Default for CalibrateOptions {
    fn default() -> Self {
        Self {
            device: "scripted".into(),
            device_script: None,
            points: 5,
            out: default_path().unwrap_or_else(|| PathBuf::from("calibration.json")),
            progress: false,
        }
    }
}

/// Opens the haptic device named in `opts`.
pub fn open_device(opts: &CalibrateOptions) -> Result<Box<dyn HapticDevice>, CalibrateError> {
    match opts.device.as_str() {
        "scripted" => {
            let path = opts.device_script.as_ref().ok_or(CalibrateError::Device {
                device: "scripted".into(),
                why: "needs --device-script FILE (a [[point]] TOML list)".into(),
            })?;
            let script = WaypointScript::load(path).map_err(|e| CalibrateError::Device {
                device: "scripted".into(),
                why: e.to_string(),
            })?;
            Ok(Box::new(WaypointDevice::new(script)))
        }
        other => Err(CalibrateError::Device {
            device: other.into(),
            why: "unknown calibration device; use `scripted`".into(),
        }),
    }
}

/// Live calibration: each tracked frame reads the haptic device (forces zero; its time
/// advanced by the frame interval), takes the midpoint of its two fingertips as the device tip,
/// feeds a [`PairCollector`], and solves once `opts.points` pairs are in. Does not save.
pub fn run_live(
    opts: &CalibrateOptions,
    tracked: &mut dyn TrackedSource,
) -> Result<Calibration, CalibrateError> {
    let mut device = open_device(opts)?;
    device.zero_forces();
    let mut collector = PairCollector::new(opts.points);
    if opts.progress {
        eprintln!("{}", collector.status());
    }
    let mut last_t: Option<f64> = None;
    while !collector.done() {
        let Some(frame) = tracked.next().map_err(CalibrateError::Tracked)? else {
            return Err(CalibrateError::Ended {
                got: collector.pairs().len(),
                want: collector.wanted(),
            });
        };
        let dt = last_t.map_or(0.0, |t| (frame.time_s - t).max(0.0));
        last_t = Some(frame.time_s);
        let u = device.read(dt).map_err(|e| CalibrateError::Device {
            device: device.name().into(),
            why: e.to_string(),
        })?;
        device.zero_forces();
        let tip = 0.5 * (u.thumb + u.index);
        if collector.feed(frame.time_s, tip, frame.tip, frame.trigger) != Collected::Nothing
            && opts.progress
        {
            eprintln!("{}", collector.status());
        }
    }
    solve(collector.pairs(), device.name())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rfc3339_formats_known_dates() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339(1_700_000_000), "2023-11-14T22:13:20Z");
    }

    #[test]
    fn stage_to_world_puts_the_table_top_at_the_origin() {
        let w = default_stage_to_world();
        let p = w.transform_point(DVec3::new(0.0, 0.80, -0.35));
        assert!(p.length() < 1e-15, "{p}");
    }

    fn still(c: &mut PairCollector, t0: f64, d: DVec3, s: DVec3) -> f64 {
        let mut t = t0;
        for _ in 0..30 {
            assert_eq!(c.feed(t, d, s, false), Collected::Nothing);
            t += 1.0 / 90.0;
        }
        t
    }

    #[test]
    fn collector_records_still_presses_and_refuses_moving_or_repeated_ones() {
        let mut c = PairCollector::new(4);
        assert!(c.status().starts_with("point 1/4"), "{}", c.status());
        // Pressing right away: not a quarter second of data yet.
        assert_eq!(
            c.feed(0.0, DVec3::ZERO, DVec3::ONE, true),
            Collected::Refused
        );
        assert!(c.status().contains("quarter second"), "{}", c.status());
        let t = still(&mut c, 0.01, DVec3::ZERO, DVec3::ONE);
        assert_eq!(
            c.feed(t, DVec3::ZERO, DVec3::ONE, true),
            Collected::Recorded(1)
        );
        // Holding the trigger is not a new press.
        assert_eq!(
            c.feed(t + 0.01, DVec3::ZERO, DVec3::ONE, true),
            Collected::Nothing
        );
        assert!(c.status().starts_with("point 2/4"));
        // A moving controller: refused with the motion in mm.
        let mut t = t + 0.02;
        for i in 0..30 {
            let s = DVec3::ONE + DVec3::X * (0.001 * i as f64);
            c.feed(t, DVec3::X * 0.1, s, false);
            t += 1.0 / 90.0;
        }
        assert_eq!(
            c.feed(t, DVec3::X * 0.1, DVec3::ONE, true),
            Collected::Refused
        );
        assert!(c.status().contains("controller moved"), "{}", c.status());
        // Too close to point 1.
        let t = still(&mut c, t + 0.01, DVec3::X * 0.01, DVec3::ONE);
        assert_eq!(
            c.feed(t, DVec3::X * 0.01, DVec3::ONE, true),
            Collected::Refused
        );
        assert!(c.status().contains("from point 1"), "{}", c.status());
        let mut t = t + 0.01;
        for k in 1..4 {
            let d = DVec3::new(0.05 * k as f64, 0.03 * (k % 2) as f64, 0.0);
            t = still(&mut c, t, d, d + DVec3::ONE);
            c.feed(t, d, d + DVec3::ONE, false);
            assert_eq!(
                c.feed(t + 0.001, d, d + DVec3::ONE, true),
                Collected::Recorded(k + 1)
            );
            t += 0.01;
        }
        assert!(c.done());
        assert_eq!(c.status(), "all 4 points recorded");
        assert_eq!(c.pairs().len(), 4);
        assert!((c.pairs()[2].device - DVec3::new(0.1, 0.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn csv_parses_and_bad_rows_name_line_and_column() {
        let ok = format!("{PAIRS_CSV_HEADER}\n0,0,0,1,1,1\n# note\n0.1,0,0,1.1,1,1\n");
        let p = parse_pairs_csv(&ok).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[1].tracked, DVec3::new(1.1, 1.0, 1.0));
        let e = parse_pairs_csv(&format!("{PAIRS_CSV_HEADER}\n0,0,x,1,1,1\n")).unwrap_err();
        assert_eq!((e.0, e.1), (2, 5), "{e:?}");
        assert!(parse_pairs_csv("a,b\n").unwrap_err().2.contains("header"));
        let e = parse_pairs_csv(&format!("{PAIRS_CSV_HEADER}\n0,0,0,1,1\n")).unwrap_err();
        assert!(e.2.contains("found 5"), "{e:?}");
    }
}
