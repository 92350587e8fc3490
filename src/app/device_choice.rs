//! Which display shows the live scene, where the fingertips come from, and which colocation
//! calibration places them: chosen here, once, for the desktop window and the headset, and
//! the chosen device opened here too ([`start_session`]). A new fingertip device (a haptic
//! arm's driver) is a [`DeviceArg`] value, a [`Fingertips`] value and an arm of
//! [`start_session`]; the displays only see the [`LiveSession`] it feeds.

use std::path::{Path, PathBuf};

use crate::app::arms::{ArmArgs, ArmConfigError, ArmSettings};
use crate::app::demo::DemoError;
use crate::app::headset::HeadsetDevice;
use crate::app::live::{ArmLink, LiveDevice, LiveOptions, LiveSession};
use crate::colocate::{CalibrateError, CalibratedArm};
use crate::device::HapticDevice;
use crate::device::calibrated::Calibrated;
use crate::device::waypoints::{WaypointDevice, WaypointScript};
use crate::device::xr::{XrFeed, XrFingertipDevice, XrGeometry, XrHand, XrSource};
use crate::math::Pose;
use crate::ui::DisplayMode;
use crate::xr::{XrError, XrSystem};

/// `--device`: where the fingertips come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum DeviceArg {
    /// Mouse and keyboard (desktop).
    Mouse,
    /// The scene's task played by the simulated operator, a stand-in for a haptic arm.
    Scripted,
    /// Tracked thumb and index tips (XR_EXT_hand_tracking).
    XrHands,
    /// The right controller; the trigger closes the pinch.
    XrControllers,
    /// Two Phantom/Touch arms (thumb, index) through OpenHaptics, or the default one alone.
    Phantom,
    /// A Force Dimension arm (omega, sigma, delta, Falcon) through libdhd.
    Dhd,
}

impl DeviceArg {
    /// The spelling on the command line.
    pub fn name(self) -> &'static str {
        match self {
            DeviceArg::Mouse => "mouse",
            DeviceArg::Scripted => "scripted",
            DeviceArg::XrHands => "xr-hands",
            DeviceArg::XrControllers => "xr-controllers",
            DeviceArg::Phantom => "phantom",
            DeviceArg::Dhd => "dhd",
        }
    }

    fn needs_headset(self) -> bool {
        matches!(self, DeviceArg::XrHands | DeviceArg::XrControllers)
    }
}

/// `--display`: how the desktop window presents the stereo pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, clap::ValueEnum)]
pub enum DisplayArg {
    #[default]
    Mono,
    /// Side-by-side stereo.
    #[value(name = "sbs", alias = "side-by-side")]
    Sbs,
    Anaglyph,
}

impl From<DisplayArg> for DisplayMode {
    fn from(d: DisplayArg) -> Self {
        match d {
            DisplayArg::Mono => DisplayMode::Mono,
            DisplayArg::Sbs => DisplayMode::SideBySide,
            DisplayArg::Anaglyph => DisplayMode::Anaglyph,
        }
    }
}

/// The chosen fingertip device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fingertips {
    Mouse,
    /// A haptic arm: today the scripted operator, placed by the colocation calibration.
    ScriptedArm,
    XrHands,
    XrControllers,
    /// OpenHaptics arms, opened by [`open_arm`].
    Phantom,
    /// One OpenHaptics arm as the thumb and the headset's tracked index fingertip
    /// (`--one-arm` in a headset with hand tracking).
    PhantomAndHand,
    /// A Force Dimension arm, opened by [`open_arm`].
    Dhd,
}

impl Fingertips {
    /// A real haptic arm (opened here, placed by the colocation calibration).
    pub fn is_real_arm(self) -> bool {
        matches!(
            self,
            Fingertips::Phantom | Fingertips::PhantomAndHand | Fingertips::Dhd
        )
    }

    /// The live session's own device kind (the `xr-*` devices are handed to it built).
    pub fn live_device(self) -> LiveDevice {
        match self {
            Fingertips::Mouse => LiveDevice::Mouse,
            _ => LiveDevice::Scripted,
        }
    }

    /// What the headset reads it as; `None` for the mouse (desktop only).
    pub fn headset_device(self) -> Option<HeadsetDevice> {
        match self {
            Fingertips::Mouse => None,
            Fingertips::ScriptedArm | Fingertips::Phantom | Fingertips::Dhd => {
                Some(HeadsetDevice::Arm)
            }
            // The headset feeds the tracked hand's joints.
            Fingertips::XrHands | Fingertips::PhantomAndHand => Some(HeadsetDevice::Hands),
            Fingertips::XrControllers => Some(HeadsetDevice::Controllers),
        }
    }
}

impl From<LiveDevice> for Fingertips {
    fn from(d: LiveDevice) -> Self {
        match d {
            LiveDevice::Mouse => Fingertips::Mouse,
            LiveDevice::Scripted => Fingertips::ScriptedArm,
        }
    }
}

impl From<HeadsetDevice> for Fingertips {
    fn from(d: HeadsetDevice) -> Self {
        match d {
            HeadsetDevice::Arm => Fingertips::ScriptedArm,
            HeadsetDevice::Hands => Fingertips::XrHands,
            HeadsetDevice::Controllers => Fingertips::XrControllers,
        }
    }
}

/// What the headset probe tells the choice (an [`XrSystem`]; tests give a stand-in).
pub trait HeadsetProbe {
    fn hand_tracking(&self) -> bool;
    /// `system on runtime`, for the decision line.
    fn describe(&self) -> String;
}

impl HeadsetProbe for XrSystem {
    fn hand_tracking(&self) -> bool {
        self.hand_tracking
    }

    fn describe(&self) -> String {
        format!("{} on {}", self.system_name, self.runtime_name)
    }
}

/// What `graspxr run` was asked for.
#[derive(Clone, Debug, Default)]
pub struct Request {
    /// `--desktop`: the window even when a headset answers.
    pub desktop: bool,
    /// `--headset`: fail with the reason instead of falling back to the window.
    pub headset: bool,
    pub device: Option<DeviceArg>,
    pub display: DisplayArg,
    pub calibration: Option<PathBuf>,
    pub no_calibration: bool,
    /// Which arms and how (`--thumb-device`, `--gimbal`, …; devices.toml).
    pub arms: ArmArgs,
}

/// Where the scene is shown.
pub enum Place<S> {
    Desktop(DisplayMode),
    Headset(S),
}

/// The choice, with the lines that explain it to the user (in order).
pub struct Choice<S> {
    pub place: Place<S>,
    pub fingertips: Fingertips,
    /// The colocation calibration for a haptic arm (named, else the saved one).
    pub calibration: Option<PathBuf>,
    /// The arms' configuration, for `--device phantom` / `dhd`.
    pub arms: Option<ArmSettings>,
    pub notes: Vec<String>,
}

/// A choice that cannot be made; one line naming the fix.
#[derive(Debug, thiserror::Error)]
pub enum ChoiceError {
    #[error("--device {} needs the headset; drop --desktop", .0.name())]
    NeedsHeadset(DeviceArg),
    #[error("--device mouse is for the desktop window; add --desktop")]
    MouseInHeadset,
    #[error("no headset: {0}")]
    NoHeadset(XrError),
    #[error(transparent)]
    Arms(#[from] ArmConfigError),
}

/// Chooses display, device and calibration. `probe` opens the headset (not called with
/// `--desktop`); `saved_calibration` is the saved calibration file when one exists.
pub fn choose<S: HeadsetProbe>(
    req: &Request,
    probe: impl FnOnce() -> Result<S, XrError>,
    saved_calibration: Option<PathBuf>,
) -> Result<Choice<S>, ChoiceError> {
    let mut notes = Vec::new();
    let wants_headset = req.device.is_some_and(DeviceArg::needs_headset);
    let system = if req.desktop {
        if let Some(d) = req.device.filter(|d| d.needs_headset()) {
            return Err(ChoiceError::NeedsHeadset(d));
        }
        notes.push("graspxr run: desktop window (--desktop)".to_string());
        None
    } else {
        match probe() {
            Ok(system) => {
                notes.push(format!("graspxr run: headset ({})", system.describe()));
                Some(system)
            }
            Err(e) if req.headset || wants_headset => return Err(ChoiceError::NoHeadset(e)),
            Err(e) => {
                notes.push(format!("graspxr run: desktop window, because {e}"));
                None
            }
        }
    };
    let fingertips = match (req.device, &system) {
        (None | Some(DeviceArg::Mouse), None) => Fingertips::Mouse,
        (Some(DeviceArg::Mouse), Some(_)) => return Err(ChoiceError::MouseInHeadset),
        (Some(DeviceArg::Scripted), _) => Fingertips::ScriptedArm,
        (Some(DeviceArg::XrHands), _) => Fingertips::XrHands,
        (Some(DeviceArg::XrControllers), _) => Fingertips::XrControllers,
        (Some(DeviceArg::Phantom), _) => Fingertips::Phantom,
        (Some(DeviceArg::Dhd), _) => Fingertips::Dhd,
        (None, Some(s)) if s.hand_tracking() => Fingertips::XrHands,
        (None, Some(_)) => Fingertips::XrControllers,
    };
    // A haptic arm (the scripted operator stands in for one) is placed by the colocation
    // calibration: the one named, else the saved one. Tracked hands and controllers are
    // in the stage already; the mouse has no physical frame.
    let calibration = match (&req.calibration, req.no_calibration, fingertips) {
        (Some(path), _, _) => Some(path.clone()),
        (None, false, Fingertips::ScriptedArm | Fingertips::Phantom | Fingertips::Dhd) => {
            saved_calibration.inspect(|p| {
                notes.push(format!(
                    "graspxr run: applying the calibration {} (--no-calibration to skip)",
                    p.display()
                ))
            })
        }
        _ => None,
    };
    let hands = system.as_ref().is_some_and(|s| s.hand_tracking());
    let place = match system {
        Some(s) => Place::Headset(s),
        None => Place::Desktop(req.display.into()),
    };
    let mut fingertips = fingertips;
    let arms = if fingertips.is_real_arm() {
        let settings = ArmSettings::resolve(&req.arms)?;
        if let Some(src) = &settings.source {
            notes.push(format!("graspxr run: arms configured by {}", src.display()));
        }
        // One Phantom in a headset that tracks hands: the second finger is the tracked one.
        if fingertips == Fingertips::Phantom && settings.hd.index.is_none() && hands {
            fingertips = Fingertips::PhantomAndHand;
            notes.push(
                "graspxr run: one arm is the thumb; the index fingertip is the tracked right hand's (XR_EXT_hand_tracking), with no force"
                    .to_string(),
            );
        }
        Some(settings)
    } else {
        None
    };
    Ok(Choice {
        place,
        fingertips,
        calibration,
        arms,
        notes,
    })
}

/// A haptic arm, opened, with what the session shows of it.
pub struct OpenedArm {
    pub device: Box<dyn HapticDevice>,
    pub link: ArmLink,
    /// Lines for stderr: which arms, serials, servo rate, calibration.
    pub notes: Vec<String>,
    /// `"phantom"` / `"dhd"` for the status line and reports.
    pub label: &'static str,
    /// Which arm plays which role, as a calibration records it (`role` "both" for one arm).
    pub arms: Vec<CalibratedArm>,
}

fn arm_error(what: &str, e: impl std::fmt::Display) -> DemoError {
    DemoError::Io {
        path: format!("--device {what}"),
        why: e.to_string(),
    }
}

/// Opens the haptic arm(s) for `fingertips` (Phantom or DHD) with `settings`; the index
/// direction comes from the HID gimbal when `settings.gimbal` names one. The only place
/// haptic arms are opened.
pub fn open_arm(fingertips: Fingertips, settings: &ArmSettings) -> Result<OpenedArm, DemoError> {
    let what = match fingertips {
        Fingertips::Dhd => "dhd",
        _ => "phantom",
    };
    let pointing = match &settings.gimbal {
        Some(path) => Some(crate::app::arms::open_gimbal(path).map_err(|e| arm_error(what, e))?),
        None => None,
    };
    match fingertips {
        Fingertips::Dhd => {
            let arm = crate::device::dhd::DhdArm::open(&settings.dhd, pointing)
                .map_err(|e| arm_error(what, e))?;
            let i = arm.info();
            let notes = vec![format!(
                "graspxr run: {} (serial {}, {}{}), force capped at {} N, clutch: button {}",
                i.name,
                if i.serial.is_empty() { "?" } else { &i.serial },
                if i.gripper {
                    "gripper = aperture"
                } else {
                    "fixed aperture"
                },
                if i.wrist { ", wrist" } else { "" },
                settings.dhd.max_force_n,
                settings.dhd.clutch_button
            )];
            let link = ArmLink {
                faults: arm.fault_watch(),
                clutch: arm.clutch_key(),
                servo: None,
            };
            let arms = vec![CalibratedArm {
                role: "both".into(),
                name: i.name.clone(),
                serial: i.serial.clone(),
            }];
            Ok(OpenedArm {
                device: Box::new(arm),
                link,
                notes,
                label: "dhd",
                arms,
            })
        }
        _ => {
            let arm = crate::device::hd::HdArms::open(&settings.hd, pointing)
                .map_err(|e| arm_error(what, e))?;
            let roles = ["thumb", "index"];
            let mut notes: Vec<String> = arm
                .info()
                .iter()
                .zip(roles)
                .map(|(i, role)| {
                    format!(
                        "graspxr run: {role} arm {} ({}, serial {}), max {} N, continuous {} N, calibration {}",
                        i.name, i.model, i.serial, i.max_force_n, i.continuous_force_n, i.calibration
                    )
                })
                .collect();
            if arm.arms() == 1 {
                notes.push(format!(
                    "graspxr run: one arm drives both fingertips (aperture {} m, button 1 closes)",
                    settings.hd.one_arm.aperture_m
                ));
            }
            notes.push(format!(
                "graspxr run: servo loop {} Hz asked, {} Hz got",
                settings.hd.rate_hz,
                arm.servo_rate_hz()
            ));
            let link = ArmLink {
                faults: arm.fault_watch(),
                clutch: arm.clutch_key(),
                servo: Some(arm.servo_stats()),
            };
            let one = arm.arms() == 1;
            let arms = arm
                .info()
                .iter()
                .zip(roles)
                .map(|(i, role)| CalibratedArm {
                    role: if one { "both" } else { role }.into(),
                    name: i.name.clone(),
                    serial: i.serial.clone(),
                })
                .collect();
            Ok(OpenedArm {
                device: Box::new(arm),
                link,
                notes,
                label: "phantom",
                arms,
            })
        }
    }
}

/// A haptic device opened for `graspxr calibrate`, exactly as `run` opens it.
pub struct CalibrationDevice {
    pub device: Box<dyn HapticDevice>,
    /// `--device` spelling: `"scripted"`, `"phantom"`, `"dhd"`.
    pub kind: &'static str,
    /// The arms and their roles (empty for the scripted thimble).
    pub arms: Vec<CalibratedArm>,
    /// Lines for stderr: which arms, serials, servo rate.
    pub notes: Vec<String>,
}

/// `graspxr calibrate --device NAME`: `scripted`, `phantom` or `dhd`; anything else is one
/// line naming the choices (checked before the headset is opened).
pub fn calibration_device(device: &str) -> Result<DeviceArg, CalibrateError> {
    use clap::ValueEnum;
    match DeviceArg::from_str(device, false) {
        Ok(d @ (DeviceArg::Scripted | DeviceArg::Phantom | DeviceArg::Dhd)) => Ok(d),
        _ => Err(CalibrateError::Device {
            device: device.to_string(),
            why: "not a haptic device to calibrate; use scripted, phantom or dhd".into(),
        }),
    }
}

/// Opens the device `graspxr calibrate --device NAME` names: `scripted` (a waypoint thimble
/// playing `script`), `phantom` or `dhd` through [`ArmSettings::resolve`] and [`open_arm`],
/// the same configuration, names, serials and one-arm rules as `graspxr run --device …`.
pub fn open_for_calibration(
    device: &str,
    arms: &ArmArgs,
    script: Option<&Path>,
) -> Result<CalibrationDevice, CalibrateError> {
    let err = |why: String| CalibrateError::Device {
        device: device.to_string(),
        why,
    };
    let fingertips = match calibration_device(device)? {
        DeviceArg::Scripted => {
            let path = script
                .ok_or_else(|| err("needs --device-script FILE (a [[point]] TOML list)".into()))?;
            let script = WaypointScript::load(path).map_err(|e| err(e.to_string()))?;
            return Ok(CalibrationDevice {
                device: Box::new(WaypointDevice::new(script)),
                kind: "scripted",
                arms: Vec::new(),
                notes: Vec::new(),
            });
        }
        DeviceArg::Phantom => Fingertips::Phantom,
        _ => Fingertips::Dhd,
    };
    let settings = ArmSettings::resolve(arms).map_err(|e| err(e.to_string()))?;
    let mut notes = Vec::new();
    if let Some(src) = &settings.source {
        notes.push(format!(
            "graspxr calibrate: arms configured by {}",
            src.display()
        ));
    }
    let opened = open_arm(fingertips, &settings).map_err(|e| err(e.to_string()))?;
    notes.extend(
        opened
            .notes
            .iter()
            .map(|n| n.replacen("graspxr run:", "graspxr calibrate:", 1)),
    );
    Ok(CalibrationDevice {
        device: opened.device,
        kind: opened.label,
        arms: opened.arms,
        notes,
    })
}

/// Opens the chosen device and starts the live session on it. The `xr-*` devices are fed
/// by the headset's frame loop through the returned [`XrFeed`]; `world_from_stage` places
/// their stage samples in the scene. A haptic arm is read through the colocation
/// calibration `live.calibration` (identity without one) at the workspace scale
/// `live.workspace_scale`, else the configured one, else the paper's.
pub fn start_session(
    live: &LiveOptions,
    fingertips: Fingertips,
    world_from_stage: Pose,
    arms: Option<&ArmSettings>,
) -> Result<(LiveSession, Option<XrFeed>), DemoError> {
    let (source, label) = match fingertips {
        Fingertips::Mouse | Fingertips::ScriptedArm => {
            let opts = LiveOptions {
                device: fingertips.live_device(),
                ..live.clone()
            };
            return Ok((LiveSession::start(&opts)?, None));
        }
        Fingertips::Phantom | Fingertips::Dhd => {
            return start_arm_session(live, fingertips, arms, None);
        }
        Fingertips::PhantomAndHand => {
            let (hand, feed) =
                XrFingertipDevice::new(XrSource::Hands, world_from_stage, XrGeometry::default());
            return start_arm_session(live, Fingertips::Phantom, arms, Some((hand, feed)));
        }
        Fingertips::XrHands => (XrSource::Hands, "xr-hands"),
        Fingertips::XrControllers => (
            XrSource::Controllers {
                hand: XrHand::Right,
            },
            "xr-controllers",
        ),
    };
    let (device, feed) = XrFingertipDevice::new(source, world_from_stage, XrGeometry::default());
    let session =
        LiveSession::start_colocated(live, Box::new(device) as Box<dyn HapticDevice>, label)?;
    Ok((session, Some(feed)))
}

/// [`start_session`] for a real haptic arm: opened, calibrated, scaled; with `hand`, the
/// tracked hand gives the index fingertip (in the world already) and the arm the thumb.
fn start_arm_session(
    live: &LiveOptions,
    fingertips: Fingertips,
    arms: Option<&ArmSettings>,
    hand: Option<(XrFingertipDevice, XrFeed)>,
) -> Result<(LiveSession, Option<XrFeed>), DemoError> {
    let defaults;
    let settings = match arms {
        Some(s) => s,
        None => {
            defaults =
                ArmSettings::resolve(&ArmArgs::default()).map_err(|e| arm_error("phantom", e))?;
            &defaults
        }
    };
    let opened = open_arm(fingertips, settings)?;
    for n in &opened.notes {
        eprintln!("{n}");
    }
    let to_world = match &live.calibration {
        Some(path) => {
            let cal =
                crate::app::calibrate::Calibration::load(path).map_err(|e| DemoError::Io {
                    path: "--calibration".into(),
                    why: e.to_string(),
                })?;
            // One calibration places the arms' common frame (both roles); made with other
            // arms it would put the hand in the wrong place: say so.
            if let Some(w) = cal.mismatch(opened.label, &opened.arms) {
                eprintln!("{}: {w}", path.display());
            }
            cal.device_to_world(&crate::app::calibrate::default_stage_to_world())
        }
        None => Pose::IDENTITY,
    };
    let mut device = Box::new(Calibrated::new(opened.device, to_world)) as Box<dyn HapticDevice>;
    let mut feed = None;
    if let Some((hand, f)) = hand {
        device = Box::new(crate::device::arm::ArmWithTrackedIndex::new(
            device,
            Box::new(hand),
        ));
        feed = Some(f);
    }
    let scale = live.workspace_scale.or(settings.workspace_scale);
    let session = LiveSession::start_arm(live, device, opened.label, scale, opened.link)?;
    Ok((session, feed))
}

#[cfg(test)]
mod tests {
    use super::*;

    struct FakeHmd {
        hands: bool,
    }

    impl HeadsetProbe for FakeHmd {
        fn hand_tracking(&self) -> bool {
            self.hands
        }
        fn describe(&self) -> String {
            "Fake HMD on test".into()
        }
    }

    fn hmd(hands: bool) -> impl FnOnce() -> Result<FakeHmd, XrError> {
        move || Ok(FakeHmd { hands })
    }

    fn none() -> Result<FakeHmd, XrError> {
        Err(XrError::NoRuntime("no manifest".into()))
    }

    fn req(device: Option<DeviceArg>) -> Request {
        Request {
            device,
            ..Request::default()
        }
    }

    #[test]
    fn without_a_headset_the_window_opens_with_the_mouse_and_says_why() {
        let c = choose(&req(None), none, None).unwrap();
        assert!(matches!(c.place, Place::Desktop(DisplayMode::Mono)));
        assert_eq!(c.fingertips, Fingertips::Mouse);
        assert_eq!(c.notes.len(), 1);
        assert!(
            c.notes[0].starts_with("graspxr run: desktop window, because no OpenXR runtime"),
            "{:?}",
            c.notes
        );
        // --headset (or an xr device) insists instead.
        let insist = Request {
            headset: true,
            ..req(None)
        };
        let e = choose(&insist, none, None).err().unwrap().to_string();
        assert!(
            e.starts_with("no headset: no OpenXR runtime answered"),
            "{e}"
        );
        let e = choose(&req(Some(DeviceArg::XrHands)), none, None)
            .err()
            .unwrap();
        assert!(matches!(e, ChoiceError::NoHeadset(_)));
    }

    #[test]
    fn the_headset_defaults_to_hands_when_tracked_else_the_controller() {
        let c = choose(&req(None), hmd(true), None).unwrap();
        assert!(matches!(c.place, Place::Headset(_)));
        assert_eq!(c.fingertips, Fingertips::XrHands);
        assert_eq!(c.notes, ["graspxr run: headset (Fake HMD on test)"]);
        let c = choose(&req(None), hmd(false), None).unwrap();
        assert_eq!(c.fingertips, Fingertips::XrControllers);
        assert_eq!(
            c.fingertips.headset_device(),
            Some(HeadsetDevice::Controllers)
        );
    }

    #[test]
    fn impossible_combinations_are_one_line_naming_the_fix() {
        let e = choose(&req(Some(DeviceArg::Mouse)), hmd(true), None)
            .err()
            .unwrap()
            .to_string();
        assert_eq!(e, "--device mouse is for the desktop window; add --desktop");
        let desk = Request {
            desktop: true,
            ..req(Some(DeviceArg::XrControllers))
        };
        let mut probed = false;
        let e = choose(
            &desk,
            || {
                probed = true;
                none()
            },
            None,
        )
        .err()
        .unwrap()
        .to_string();
        assert_eq!(
            e,
            "--device xr-controllers needs the headset; drop --desktop"
        );
        assert!(!probed, "--desktop must not open the headset");
    }

    #[test]
    fn only_a_haptic_arm_takes_the_saved_calibration() {
        let saved = Some(PathBuf::from("/cfg/graspxr/calibration.json"));
        let arm = Request {
            desktop: true,
            ..req(Some(DeviceArg::Scripted))
        };
        let c = choose(&arm, none, saved.clone()).unwrap();
        assert_eq!(c.fingertips, Fingertips::ScriptedArm);
        assert_eq!(c.calibration, saved);
        assert_eq!(
            c.notes[1],
            "graspxr run: applying the calibration /cfg/graspxr/calibration.json (--no-calibration to skip)"
        );
        let skip = Request {
            no_calibration: true,
            ..arm.clone()
        };
        assert_eq!(
            choose(&skip, none, saved.clone()).unwrap().calibration,
            None
        );
        // The mouse and tracked hands ignore the saved file; a named one is always passed.
        assert_eq!(
            choose(&req(None), none, saved.clone()).unwrap().calibration,
            None
        );
        assert_eq!(
            choose(&req(None), hmd(true), saved.clone())
                .unwrap()
                .calibration,
            None
        );
        let named = Request {
            calibration: Some(PathBuf::from("cal.json")),
            ..req(None)
        };
        assert_eq!(
            choose(&named, none, None).unwrap().calibration,
            Some(PathBuf::from("cal.json"))
        );
    }

    #[test]
    fn one_phantom_in_a_hand_tracking_headset_takes_the_index_from_the_hand() {
        let one = Request {
            device: Some(DeviceArg::Phantom),
            arms: ArmArgs {
                one_arm: true,
                ..ArmArgs::default()
            },
            ..Request::default()
        };
        let c = choose(&one, hmd(true), None).unwrap();
        assert_eq!(c.fingertips, Fingertips::PhantomAndHand);
        assert_eq!(c.fingertips.headset_device(), Some(HeadsetDevice::Hands));
        assert!(c.fingertips.is_real_arm());
        assert!(
            c.notes
                .iter()
                .any(|n| n.contains("index fingertip is the tracked right hand's")),
            "{:?}",
            c.notes
        );
        // Without hand tracking, or with two arms, the arm does it all.
        assert_eq!(
            choose(&one, hmd(false), None).unwrap().fingertips,
            Fingertips::Phantom
        );
        let two = Request {
            arms: ArmArgs::default(),
            ..one.clone()
        };
        assert_eq!(
            choose(&two, hmd(true), None).unwrap().fingertips,
            Fingertips::Phantom
        );
    }

    #[test]
    fn display_spellings_are_todays() {
        use clap::ValueEnum;
        let names: Vec<String> = DisplayArg::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value())
            .map(|p| p.get_name().to_string())
            .collect();
        assert_eq!(names, ["mono", "sbs", "anaglyph"]);
        assert_eq!(
            DisplayArg::from_str("side-by-side", false),
            Ok(DisplayArg::Sbs)
        );
        assert_eq!(DisplayMode::from(DisplayArg::Sbs), DisplayMode::SideBySide);
        let devices: Vec<&str> = DeviceArg::value_variants()
            .iter()
            .map(|d| d.name())
            .collect();
        for d in DeviceArg::value_variants() {
            assert_eq!(
                d.to_possible_value().unwrap().get_name(),
                d.name(),
                "clap spells {d:?} as the help does"
            );
        }
        assert_eq!(
            devices,
            [
                "mouse",
                "scripted",
                "xr-hands",
                "xr-controllers",
                "phantom",
                "dhd"
            ]
        );
    }
}
