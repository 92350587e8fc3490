//! `graspxr calibrate`: the wiring of colocation — which haptic device, and the live loop
//! that reads it beside a [`TrackedSource`] until enough pairs are in. The maths, the file
//! and the pair collection are [`crate::colocate`], re-exported here under their old paths.

use std::path::PathBuf;

use glam::DVec3;

use crate::app::arms::ArmArgs;
use crate::app::device_choice::{CalibrationDevice, open_for_calibration};
pub use crate::colocate::{
    CalibrateError, Calibration, Collected, MIN_PAIRS, MIN_SPAN_M, PAIRS_CSV_HEADER, PairCollector,
    PairRecord, PointPair, RigidTransform, TrackedFrame, TrackedSource, WARN_RMS_MM, default_path,
    default_stage_to_world, read_pairs_csv, rfc3339, rfc3339_now, solve,
};

/// How to calibrate.
#[derive(Clone, Debug, PartialEq)]
pub struct CalibrateOptions {
    /// Haptic device: `scripted` (a waypoint thimble playing `device_script`), `phantom` or
    /// `dhd` (opened as `graspxr run --device …` opens them, with `arms`).
    pub device: String,
    pub device_script: Option<PathBuf>,
    /// Which arms and how (devices.toml, `--thumb-device`, `--one-arm`, …).
    pub arms: ArmArgs,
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
            arms: ArmArgs::default(),
            points: 5,
            out: default_path().unwrap_or_else(|| PathBuf::from("calibration.json")),
            progress: false,
        }
    }
}

/// Opens the haptic device named in `opts`, through the one device-choice module
/// ([`open_for_calibration`]).
pub fn open_device(opts: &CalibrateOptions) -> Result<CalibrationDevice, CalibrateError> {
    open_for_calibration(&opts.device, &opts.arms, opts.device_script.as_deref())
}

/// How long the device may give no reading before the calibration stops with its error, s.
pub const DEVICE_SILENCE_S: f64 = 1.0;

/// Live calibration: each tracked frame reads the haptic device (forces zero throughout: the
/// arm is moved by hand; its time advanced by the frame interval), takes the midpoint of its
/// two fingertips as the device tip, feeds a [`PairCollector`], and solves once `opts.points`
/// pairs are in. Does not save.
///
/// Two arms are calibrated together, both roles in one calibration: the user pinches the
/// controller tip between the two thimbles, so the midpoint of the fingertips is the tracked
/// point and the fit places the arms' common frame (each arm's base offset from
/// devices.toml already in it) — the one transform `run` applies to the pair. One arm (or a
/// DHD) has its pinch centre as the midpoint.
pub fn run_live(
    opts: &CalibrateOptions,
    tracked: &mut dyn TrackedSource,
) -> Result<Calibration, CalibrateError> {
    let opened = open_device(opts)?;
    if opts.progress {
        for n in &opened.notes {
            eprintln!("{n}");
        }
    }
    let mut device = opened.device;
    device.zero_forces();
    let mut collector = PairCollector::new(opts.points);
    if opts.progress {
        eprintln!("{}", collector.status());
    }
    let mut last_t: Option<f64> = None;
    // Since when the device has given no reading (tracked time), for the bound below.
    let mut failing_since: Option<f64> = None;
    while !collector.done() {
        let Some(frame) = tracked.next().map_err(CalibrateError::Tracked)? else {
            return Err(CalibrateError::Ended {
                got: collector.pairs().len(),
                want: collector.wanted(),
            });
        };
        let dt = last_t.map_or(0.0, |t| (frame.time_s - t).max(0.0));
        last_t = Some(frame.time_s);
        let u = device.read(dt);
        device.zero_forces();
        // A missed reading (a servo tick late on a busy machine, a passing fault) is a dropped
        // frame, like a lost controller: the stillness window starts over. Forces are zero
        // throughout, so nothing is at stake but time; a device silent for
        // [`DEVICE_SILENCE_S`] ends the calibration with its error.
        let tip = match u {
            Ok(u) => {
                failing_since = None;
                0.5 * (u.thumb + u.index)
            }
            Err(e) => {
                let since = *failing_since.get_or_insert(frame.time_s);
                if frame.time_s - since >= DEVICE_SILENCE_S {
                    return Err(CalibrateError::Device {
                        device: device.name().into(),
                        why: e.to_string(),
                    });
                }
                DVec3::NAN
            }
        };
        if collector.feed(frame.time_s, tip, frame.tip, frame.trigger) != Collected::Nothing
            && opts.progress
        {
            eprintln!("{}", collector.status());
        }
    }
    let mut cal = solve(collector.pairs(), device.name())?;
    cal.device_kind = Some(opened.kind.to_string());
    cal.arms = opened.arms;
    Ok(cal)
}
