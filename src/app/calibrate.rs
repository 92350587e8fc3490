//! `graspxr calibrate`: the wiring of colocation — which haptic device, and the live loop
//! that reads it beside a [`TrackedSource`] until enough pairs are in. The maths, the file
//! and the pair collection are [`crate::colocate`], re-exported here under their old paths.

use std::path::PathBuf;

pub use crate::colocate::{
    CalibrateError, Calibration, Collected, MIN_PAIRS, MIN_SPAN_M, PAIRS_CSV_HEADER, PairCollector,
    PairRecord, PointPair, RigidTransform, TrackedFrame, TrackedSource, WARN_RMS_MM, default_path,
    default_stage_to_world, read_pairs_csv, rfc3339, rfc3339_now, solve,
};
use crate::device::HapticDevice;
use crate::device::waypoints::{WaypointDevice, WaypointScript};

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
