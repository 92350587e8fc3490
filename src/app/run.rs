//! `graspxr run`: display, device and calibration chosen once ([`device_choice::choose`]),
//! then the headset or the desktop window until it closes, and one line saying what ran.

use std::path::PathBuf;

use crate::app::desktop::window::{self, DesktopError, DesktopOptions};
use crate::app::device_choice::{self, ChoiceError, Place, Request};
use crate::app::headset::{self, HeadsetError, HeadsetOptions};
use crate::app::live::LiveOptions;
use crate::grasp::shape::Morphology;

/// `graspxr run`, its arguments parsed.
#[derive(Clone, Debug)]
pub struct RunOptions {
    pub request: Request,
    pub scene: PathBuf,
    pub hand: Option<Morphology>,
    pub rate_hz: f64,
    pub takes_dir: PathBuf,
    /// Headset: per-eye pixels (default: the runtime's recommendation).
    pub eye_size: Option<(u32, u32)>,
    /// Desktop window.
    pub fullscreen: bool,
    pub size: (u32, u32),
    pub capture: Option<PathBuf>,
    pub capture_frame: u64,
    pub exit_after_frames: Option<u64>,
    pub report: Option<PathBuf>,
    /// `--samples FILE`: the shaping samples of one of the scene's objects, loaded at start.
    pub samples: Option<PathBuf>,
    /// `--record`: record a take from the first tick (a haptic arm's session runs from the
    /// moment the arms are opened, before the headset or window shows it).
    pub record: bool,
    /// `--study TASK` (with `--study-out`, `--participant`, `--study-trials`, `--study-seed`):
    /// step through that task's protocol; `--study-results DIR`: show a study directory's
    /// report in the panel and list its takes for review (src/app/live/study.rs).
    pub study: Option<crate::app::live::study::StudyMode>,
    /// Continuous self-sampling (on unless `--no-self-sampling`; [`LiveOptions::self_sampling`]).
    pub self_sampling: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum RunError {
    #[error(transparent)]
    Choice(#[from] ChoiceError),
    #[error(transparent)]
    Desktop(#[from] DesktopError),
    #[error(transparent)]
    Headset(#[from] HeadsetError),
}

/// Runs the live scene where it was chosen to run (the decision goes to stderr first);
/// returns the run's one-line summary.
pub fn run(opts: RunOptions) -> Result<String, RunError> {
    let saved = crate::app::calibrate::default_path().filter(|p| p.is_file());
    let choice = device_choice::choose(&opts.request, || headset::probe(&[]), saved)?;
    for note in &choice.notes {
        eprintln!("{note}");
    }
    let headset_here = matches!(choice.place, Place::Headset(_));
    let live = LiveOptions {
        scene: opts.scene,
        hand: opts.hand,
        device: choice.fingertips.live_device(),
        rate_hz: opts.rate_hz,
        // Reviewing a study: its takes are the ones listed.
        takes_dir: match &opts.study {
            Some(crate::app::live::study::StudyMode::Results(dir)) => dir.join("takes"),
            _ => opts.takes_dir,
        },
        realtime_priority: true,
        calibration: choice.calibration,
        // Colocated in the headset (the drawn hand on the fingers), magnified on a desk.
        workspace_scale: headset_here.then_some(1.0),
        samples: opts.samples,
        study: opts.study.clone(),
        self_sampling: opts.self_sampling,
    };
    match choice.place {
        Place::Headset(system) => {
            let device = choice
                .fingertips
                .headset_device()
                .ok_or(ChoiceError::MouseInHeadset)?;
            let r = headset::run(
                system,
                HeadsetOptions {
                    live,
                    device,
                    world_from_stage: crate::app::calibrate::default_stage_to_world(),
                    panel: Default::default(),
                    eye_size: opts.eye_size,
                    exit_after_frames: opts.exit_after_frames,
                    report: opts.report,
                    api_layers: Vec::new(),
                    fingertips: Some(choice.fingertips),
                    arms: choice.arms,
                    record: opts.record,
                },
            )?;
            let v = r
                .validation
                .as_ref()
                .map(|v| {
                    if v.layer_enabled {
                        format!(
                            ", Vulkan validation {} errors / {} warnings",
                            v.errors, v.warnings
                        )
                    } else {
                        ", Vulkan validation off".to_string()
                    }
                })
                .unwrap_or_default();
            Ok(format!(
                "{} frames ({} shown) in {:.1} s on {} with {}; session ended by the {}{v}, OpenXR messages {} errors / {} warnings",
                r.frames,
                r.rendered_frames,
                r.seconds,
                r.gpu,
                r.device,
                r.exit,
                r.xr_messages.errors,
                r.xr_messages.warnings
            ))
        }
        Place::Desktop(display) => {
            let r = window::run(DesktopOptions {
                live,
                display,
                fullscreen: opts.fullscreen,
                size: opts.size,
                capture: opts.capture,
                capture_frame: opts.capture_frame,
                exit_after_frames: opts.exit_after_frames,
                report: opts.report,
                fingertips: Some(choice.fingertips),
                arms: choice.arms,
                record: opts.record,
            })?;
            let v = r
                .validation
                .as_ref()
                .map(|v| format!(", validation {} errors / {} warnings", v.errors, v.warnings))
                .unwrap_or_default();
            Ok(format!(
                "{} frames in {:.1} s on {}{v}",
                r.frames, r.seconds, r.device
            ))
        }
    }
}
