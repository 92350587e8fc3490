//! The scenario script (`GRASPXR_XR_SCRIPT`, TOML): what the simulated HMD, hands and
//! controllers do over script time, session events, and which frames to capture.
//!
//! All coordinates are STAGE space (floor origin, +Y up, metres, -Z forward). Keyframes
//! interpolate linearly (positions, analog values) and by slerp (orientations); discrete
//! values (buttons, `tracked`) step; everything holds after the last keyframe. Unknown
//! keys are rejected so that a typo fails loudly instead of silently doing nothing.

use crate::pose::{Pose, look_at};
use glam::{DQuat, DVec2, DVec3};
use serde::Deserialize;
use std::collections::BTreeSet;
use toml::Spanned;

/// Left = 0, right = 1: index into per-hand arrays.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub(crate) enum Hand {
    Left = 0,
    Right = 1,
}

impl Hand {
    pub(crate) const BOTH: [Hand; 2] = [Hand::Left, Hand::Right];
    pub(crate) fn name(self) -> &'static str {
        match self {
            Hand::Left => "left",
            Hand::Right => "right",
        }
    }
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Pace {
    /// xrWaitFrame sleeps to the next display period boundary.
    #[default]
    Realtime,
    /// xrWaitFrame never sleeps; display time advances one period per frame.
    Free,
}

/// The simulated controllers' interaction profile.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize, Default)]
pub(crate) enum Profile {
    #[default]
    #[serde(rename = "/interaction_profiles/oculus/touch_controller")]
    OculusTouch,
    #[serde(rename = "/interaction_profiles/khr/simple_controller")]
    KhrSimple,
    #[serde(rename = "/interaction_profiles/valve/index_controller")]
    ValveIndex,
    #[serde(rename = "/interaction_profiles/htc/vive_controller")]
    HtcVive,
}

impl Profile {
    pub(crate) const ALL: [Profile; 4] = [
        Profile::OculusTouch,
        Profile::KhrSimple,
        Profile::ValveIndex,
        Profile::HtcVive,
    ];
    pub(crate) fn path(self) -> &'static str {
        match self {
            Profile::OculusTouch => "/interaction_profiles/oculus/touch_controller",
            Profile::KhrSimple => "/interaction_profiles/khr/simple_controller",
            Profile::ValveIndex => "/interaction_profiles/valve/index_controller",
            Profile::HtcVive => "/interaction_profiles/htc/vive_controller",
        }
    }
    pub(crate) fn localized(self) -> &'static str {
        match self {
            Profile::OculusTouch => "Oculus Touch Controller",
            Profile::KhrSimple => "Simple Controller",
            Profile::ValveIndex => "Valve Index Controller",
            Profile::HtcVive => "HTC Vive Controller",
        }
    }
}

/// Buttons a controller keyframe can hold pressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum Button {
    A,
    B,
    X,
    Y,
    Menu,
    Select,
    System,
    Trigger,
    Squeeze,
    Thumbstick,
}

impl Button {
    pub(crate) fn bit(self) -> u32 {
        1 << (self as u32)
    }
    pub(crate) fn from_name(s: &str) -> Option<Button> {
        Some(match s {
            "a" => Button::A,
            "b" => Button::B,
            "x" => Button::X,
            "y" => Button::Y,
            "menu" => Button::Menu,
            "select" => Button::Select,
            "system" => Button::System,
            "trigger" => Button::Trigger,
            "squeeze" => Button::Squeeze,
            "thumbstick" | "trackpad" => Button::Thumbstick,
            _ => return None,
        })
    }
}

// ---------------------------------------------------------------- TOML shape

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields)]
struct FileToml {
    #[serde(default)]
    display: Option<Spanned<DisplayToml>>,
    #[serde(default)]
    session: Option<Spanned<SessionToml>>,
    #[serde(default)]
    hmd: Vec<Spanned<HmdKeyToml>>,
    #[serde(default)]
    hands: HandsToml,
    #[serde(default)]
    controllers: ControllersToml,
    #[serde(default)]
    capture: CaptureToml,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields, default)]
struct DisplayToml {
    width: u32,
    height: u32,
    rate_hz: f64,
    fov_deg: f64,
    ipd_m: f64,
    pace: Pace,
}

impl Default for DisplayToml {
    fn default() -> Self {
        DisplayToml {
            width: 640,
            height: 640,
            rate_hz: 90.0,
            fov_deg: 90.0,
            ipd_m: 0.063,
            pace: Pace::Realtime,
        }
    }
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct SessionToml {
    exit_request_at: Option<f64>,
    focus_lost: Vec<[f64; 2]>,
    loss_pending_at: Option<f64>,
    instance_loss_at: Option<f64>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct HmdKeyToml {
    t: f64,
    position: [f64; 3],
    look_at: Option<[f64; 3]>,
    orientation: Option<[f64; 4]>,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct HandsToml {
    left: Vec<Spanned<HandKeyToml>>,
    right: Vec<Spanned<HandKeyToml>>,
}

fn yes() -> bool {
    true
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct HandKeyToml {
    t: f64,
    wrist: [f64; 3],
    wrist_orientation: Option<[f64; 4]>,
    thumb_tip: Option<[f64; 3]>,
    index_tip: Option<[f64; 3]>,
    #[serde(default = "yes")]
    tracked: bool,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct ControllersToml {
    profile: Profile,
    left: Vec<Spanned<ControllerKeyToml>>,
    right: Vec<Spanned<ControllerKeyToml>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerKeyToml {
    t: f64,
    grip: [f64; 3],
    grip_orientation: Option<[f64; 4]>,
    aim: Option<[f64; 3]>,
    aim_orientation: Option<[f64; 4]>,
    #[serde(default)]
    trigger: f64,
    #[serde(default)]
    squeeze: f64,
    #[serde(default)]
    thumbstick: [f64; 2],
    #[serde(default)]
    buttons: Vec<Button>,
    #[serde(default = "yes")]
    tracked: bool,
}

#[derive(Deserialize, Default)]
#[serde(deny_unknown_fields, default)]
struct CaptureToml {
    frames: Vec<u64>,
    every: u64,
}

// ---------------------------------------------------------------- compiled script

#[derive(Clone, Debug)]
pub(crate) struct Display {
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) rate_hz: f64,
    pub(crate) fov_rad: f64,
    pub(crate) ipd_m: f64,
    pub(crate) pace: Pace,
}

impl Display {
    pub(crate) fn period_ns(&self) -> i64 {
        (1e9 / self.rate_hz).round() as i64
    }
}

#[derive(Clone, Debug, Default)]
pub(crate) struct SessionEvents {
    pub(crate) exit_request_at: Option<f64>,
    pub(crate) focus_lost: Vec<(f64, f64)>,
    pub(crate) loss_pending_at: Option<f64>,
    pub(crate) instance_loss_at: Option<f64>,
}

#[derive(Clone, Debug)]
struct HmdKey {
    t: f64,
    pose: Pose,
}

#[derive(Clone, Debug)]
struct HandKey {
    t: f64,
    wrist: Pose,
    thumb_tip: Option<DVec3>,
    index_tip: Option<DVec3>,
    tracked: bool,
}

#[derive(Clone, Debug)]
struct ControllerKey {
    t: f64,
    grip: Pose,
    aim: Pose,
    trigger: f64,
    squeeze: f64,
    thumbstick: DVec2,
    buttons: u32,
    tracked: bool,
}

/// A hand at one instant, before joint synthesis.
#[derive(Clone, Copy, Debug)]
pub(crate) struct HandSample {
    pub(crate) wrist: Pose,
    pub(crate) thumb_tip: Option<DVec3>,
    pub(crate) index_tip: Option<DVec3>,
    pub(crate) tracked: bool,
}

/// A controller at one instant.
#[derive(Clone, Copy, Debug)]
pub(crate) struct ControllerSample {
    pub(crate) grip: Pose,
    pub(crate) aim: Pose,
    pub(crate) trigger: f64,
    pub(crate) squeeze: f64,
    pub(crate) thumbstick: DVec2,
    pub(crate) buttons: u32,
    pub(crate) tracked: bool,
}

impl ControllerSample {
    pub(crate) fn pressed(&self, b: Button) -> bool {
        self.buttons & b.bit() != 0
    }
}

#[derive(Clone, Debug)]
pub(crate) struct Script {
    pub(crate) display: Display,
    pub(crate) session: SessionEvents,
    pub(crate) profile: Profile,
    pub(crate) capture_frames: BTreeSet<u64>,
    pub(crate) capture_every: u64,
    hmd: Vec<HmdKey>,
    hands: [Vec<HandKey>; 2],
    controllers: [Vec<ControllerKey>; 2],
}

/// Where a script is wrong (1-based line and column) and what.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct ScriptError {
    pub(crate) line: usize,
    pub(crate) col: usize,
    pub(crate) msg: String,
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// The default wrist orientation: palm facing the body's midline (-X for the right hand,
/// +X for the left), fingers pointing -Z. In OpenXR joint frames +Y is the back of the
/// hand and -Z points towards the fingertips.
pub(crate) fn default_wrist_orientation(hand: Hand) -> DQuat {
    match hand {
        Hand::Right => DQuat::from_rotation_z(-std::f64::consts::FRAC_PI_2),
        Hand::Left => DQuat::from_rotation_z(std::f64::consts::FRAC_PI_2),
    }
}

fn v3(a: [f64; 3]) -> DVec3 {
    DVec3::from_array(a)
}

fn quat(a: [f64; 4]) -> Option<DQuat> {
    let q = DQuat::from_xyzw(a[0], a[1], a[2], a[3]);
    let n = q.length();
    (n.is_finite() && n > 1e-9).then(|| q / n)
}

/// Keyframe segment at `t`: (index before, index after, blend).
fn segment(ts: impl Iterator<Item = f64> + Clone, t: f64) -> (usize, usize, f64) {
    let n = ts.clone().count();
    let ts: Vec<f64> = ts.collect();
    if n == 0 || t <= ts[0] {
        return (0, 0, 0.0);
    }
    if t >= ts[n - 1] {
        return (n - 1, n - 1, 0.0);
    }
    let i = ts.iter().rposition(|&k| k <= t).unwrap_or(0);
    let j = (i + 1).min(n - 1);
    let span = ts[j] - ts[i];
    let a = if span > 0.0 { (t - ts[i]) / span } else { 0.0 };
    (i, j, a)
}

impl Script {
    /// The script used when `GRASPXR_XR_SCRIPT` is unset.
    pub(crate) fn default_script() -> Script {
        Script::parse("").expect("the empty script is valid")
    }

    /// Parses and checks a script's text.
    pub(crate) fn parse(text: &str) -> Result<Script, ScriptError> {
        let file: FileToml = toml::from_str(text).map_err(|e| {
            let (line, col) = e.span().map_or((1, 1), |s| line_col(text, s.start));
            ScriptError {
                line,
                col,
                msg: e.message().trim().replace('\n', " "),
            }
        })?;
        let err = |span: std::ops::Range<usize>, msg: String| {
            let (line, col) = line_col(text, span.start);
            ScriptError { line, col, msg }
        };

        let d = file.display.map(|s| (s.span(), s.into_inner()));
        let (dspan, d) = d.unwrap_or((0..0, DisplayToml::default()));
        if d.width == 0 || d.height == 0 || d.width > 4096 || d.height > 4096 {
            return Err(err(dspan, "display width/height must be 1..=4096".into()));
        }
        if !(d.rate_hz.is_finite() && d.rate_hz > 0.0 && d.rate_hz <= 1000.0) {
            return Err(err(dspan, "display.rate_hz must be in (0, 1000]".into()));
        }
        if !(d.fov_deg > 1.0 && d.fov_deg < 179.0) {
            return Err(err(dspan, "display.fov_deg must be in (1, 179)".into()));
        }
        if !(d.ipd_m.is_finite() && (0.0..0.2).contains(&d.ipd_m)) {
            return Err(err(dspan, "display.ipd_m must be in [0, 0.2)".into()));
        }
        let display = Display {
            width: d.width,
            height: d.height,
            rate_hz: d.rate_hz,
            fov_rad: d.fov_deg.to_radians(),
            ipd_m: d.ipd_m,
            pace: d.pace,
        };

        let (sspan, s) = file
            .session
            .map(|s| (s.span(), s.into_inner()))
            .unwrap_or_default();
        for &[a, b] in &s.focus_lost {
            if !(a.is_finite() && b.is_finite() && a < b) {
                return Err(err(
                    sspan.clone(),
                    format!("session.focus_lost [{a}, {b}]: need start < end"),
                ));
            }
        }
        let session = SessionEvents {
            exit_request_at: s.exit_request_at,
            focus_lost: s.focus_lost.iter().map(|&[a, b]| (a, b)).collect(),
            loss_pending_at: s.loss_pending_at,
            instance_loss_at: s.instance_loss_at,
        };

        fn check_times<T>(
            keys: &[Spanned<T>],
            t: impl Fn(&T) -> f64,
            what: &str,
        ) -> Result<(), (std::ops::Range<usize>, String)> {
            let mut last = f64::NEG_INFINITY;
            for k in keys {
                let tk = t(k.get_ref());
                if !tk.is_finite() || tk < last {
                    return Err((
                        k.span(),
                        format!(
                            "{what} keyframe t = {tk}: times must be finite and non-decreasing"
                        ),
                    ));
                }
                last = tk;
            }
            Ok(())
        }

        check_times(&file.hmd, |k| k.t, "hmd").map_err(|(s, m)| err(s, m))?;
        let mut hmd = Vec::new();
        for k in &file.hmd {
            let span = k.span();
            let k = k.get_ref();
            let p = v3(k.position);
            let q = match (k.look_at, k.orientation) {
                (Some(_), Some(_)) => {
                    return Err(err(
                        span,
                        "hmd keyframe: give look_at or orientation, not both".into(),
                    ));
                }
                (Some(target), None) => look_at(p, v3(target)),
                (None, Some(o)) => quat(o).ok_or_else(|| {
                    err(span.clone(), "hmd orientation is not a quaternion".into())
                })?,
                (None, None) => DQuat::IDENTITY,
            };
            hmd.push(HmdKey {
                t: k.t,
                pose: Pose::new(p, q),
            });
        }
        if hmd.is_empty() {
            let p = DVec3::new(0.0, 1.6, 0.5);
            hmd.push(HmdKey {
                t: 0.0,
                pose: Pose::new(p, look_at(p, DVec3::new(0.0, 0.9, -0.2))),
            });
        }

        let mut hands: [Vec<HandKey>; 2] = [Vec::new(), Vec::new()];
        for hand in Hand::BOTH {
            let src = if hand == Hand::Left {
                &file.hands.left
            } else {
                &file.hands.right
            };
            check_times(src, |k| k.t, &format!("hands.{}", hand.name()))
                .map_err(|(s, m)| err(s, m))?;
            for k in src {
                let span = k.span();
                let k = k.get_ref();
                let q = match k.wrist_orientation {
                    Some(o) => quat(o)
                        .ok_or_else(|| err(span, "wrist_orientation is not a quaternion".into()))?,
                    None => default_wrist_orientation(hand),
                };
                hands[hand as usize].push(HandKey {
                    t: k.t,
                    wrist: Pose::new(v3(k.wrist), q),
                    thumb_tip: k.thumb_tip.map(v3),
                    index_tip: k.index_tip.map(v3),
                    tracked: k.tracked,
                });
            }
            if hands[hand as usize].is_empty() {
                let x = if hand == Hand::Left { -0.1 } else { 0.1 };
                hands[hand as usize].push(HandKey {
                    t: 0.0,
                    wrist: Pose::new(DVec3::new(x, 1.0, -0.1), default_wrist_orientation(hand)),
                    thumb_tip: None,
                    index_tip: None,
                    tracked: true,
                });
            }
        }

        let mut controllers: [Vec<ControllerKey>; 2] = [Vec::new(), Vec::new()];
        for hand in Hand::BOTH {
            let src = if hand == Hand::Left {
                &file.controllers.left
            } else {
                &file.controllers.right
            };
            check_times(src, |k| k.t, &format!("controllers.{}", hand.name()))
                .map_err(|(s, m)| err(s, m))?;
            for k in src {
                let span = k.span();
                let k = k.get_ref();
                let gq = match k.grip_orientation {
                    Some(o) => quat(o).ok_or_else(|| {
                        err(span.clone(), "grip_orientation is not a quaternion".into())
                    })?,
                    None => DQuat::IDENTITY,
                };
                let grip = Pose::new(v3(k.grip), gq);
                let aq = match k.aim_orientation {
                    Some(o) => quat(o).ok_or_else(|| {
                        err(span.clone(), "aim_orientation is not a quaternion".into())
                    })?,
                    None => gq,
                };
                let aim = match k.aim {
                    Some(a) => Pose::new(v3(a), aq),
                    None => Pose::new(grip.transform_point(DVec3::new(0.0, 0.0, -0.05)), aq),
                };
                controllers[hand as usize].push(ControllerKey {
                    t: k.t,
                    grip,
                    aim,
                    trigger: k.trigger.clamp(0.0, 1.0),
                    squeeze: k.squeeze.clamp(0.0, 1.0),
                    thumbstick: DVec2::from_array(k.thumbstick)
                        .clamp(DVec2::splat(-1.0), DVec2::splat(1.0)),
                    buttons: k.buttons.iter().fold(0, |m, b| m | b.bit()),
                    tracked: k.tracked,
                });
            }
            if controllers[hand as usize].is_empty() {
                let x = if hand == Hand::Left { -0.2 } else { 0.2 };
                let grip = Pose::new(DVec3::new(x, 1.0, -0.1), DQuat::IDENTITY);
                controllers[hand as usize].push(ControllerKey {
                    t: 0.0,
                    grip,
                    aim: Pose::new(
                        grip.transform_point(DVec3::new(0.0, 0.0, -0.05)),
                        DQuat::IDENTITY,
                    ),
                    trigger: 0.0,
                    squeeze: 0.0,
                    thumbstick: DVec2::ZERO,
                    buttons: 0,
                    tracked: true,
                });
            }
        }

        Ok(Script {
            display,
            session,
            profile: file.controllers.profile,
            capture_frames: file.capture.frames.into_iter().collect(),
            capture_every: file.capture.every,
            hmd,
            hands,
            controllers,
        })
    }

    /// Loads the script named by `GRASPXR_XR_SCRIPT` (defaults when unset). The error is
    /// the one line printed to stderr: `graspxr-xr-runtime: FILE:LINE:COL: what is wrong`.
    pub(crate) fn from_env() -> Result<Script, String> {
        let Some(path) = std::env::var_os("GRASPXR_XR_SCRIPT").filter(|p| !p.is_empty()) else {
            return Ok(Script::default_script());
        };
        let name = std::path::Path::new(&path).display().to_string();
        let text = std::fs::read_to_string(&path)
            .map_err(|e| format!("graspxr-xr-runtime: {name}:1:1: cannot read the script: {e}"))?;
        Script::parse(&text)
            .map_err(|e| format!("graspxr-xr-runtime: {name}:{}:{}: {}", e.line, e.col, e.msg))
    }

    pub(crate) fn capture_frame(&self, frame: u64) -> bool {
        self.capture_frames.contains(&frame)
            || (self.capture_every > 0 && frame.is_multiple_of(self.capture_every))
    }

    /// The HMD (head, between the eyes) in STAGE at script time `t`.
    pub(crate) fn hmd(&self, t: f64) -> Pose {
        let (i, j, a) = segment(self.hmd.iter().map(|k| k.t), t);
        self.hmd[i].pose.lerp(&self.hmd[j].pose, a)
    }

    pub(crate) fn hand(&self, hand: Hand, t: f64) -> HandSample {
        let keys = &self.hands[hand as usize];
        let (i, j, a) = segment(keys.iter().map(|k| k.t), t);
        let (ka, kb) = (&keys[i], &keys[j]);
        let wrist = ka.wrist.lerp(&kb.wrist, a);
        let tip = |f: crate::hands::Finger, ta: Option<DVec3>, tb: Option<DVec3>| {
            if ta.is_none() && tb.is_none() {
                return None;
            }
            let pa = ta.unwrap_or_else(|| crate::hands::nominal_tip(hand, f, &ka.wrist));
            let pb = tb.unwrap_or_else(|| crate::hands::nominal_tip(hand, f, &kb.wrist));
            Some(pa.lerp(pb, a))
        };
        HandSample {
            wrist,
            thumb_tip: tip(crate::hands::Finger::Thumb, ka.thumb_tip, kb.thumb_tip),
            index_tip: tip(crate::hands::Finger::Index, ka.index_tip, kb.index_tip),
            tracked: ka.tracked,
        }
    }

    pub(crate) fn controller(&self, hand: Hand, t: f64) -> ControllerSample {
        let keys = &self.controllers[hand as usize];
        let (i, j, a) = segment(keys.iter().map(|k| k.t), t);
        let (ka, kb) = (&keys[i], &keys[j]);
        ControllerSample {
            grip: ka.grip.lerp(&kb.grip, a),
            aim: ka.aim.lerp(&kb.aim, a),
            trigger: ka.trigger + (kb.trigger - ka.trigger) * a,
            squeeze: ka.squeeze + (kb.squeeze - ka.squeeze) * a,
            thumbstick: ka.thumbstick.lerp(kb.thumbstick, a),
            buttons: ka.buttons,
            tracked: ka.tracked,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_script_has_the_documented_defaults() {
        let s = Script::default_script();
        assert_eq!((s.display.width, s.display.height), (640, 640));
        assert_eq!(s.display.pace, Pace::Realtime);
        assert_eq!(s.hmd(0.0).p, DVec3::new(0.0, 1.6, 0.5));
        assert_eq!(s.profile, Profile::OculusTouch);
        assert!(s.hand(Hand::Right, 3.0).tracked);
    }

    #[test]
    fn unknown_key_is_rejected_with_its_position() {
        let e = Script::parse("[display]\nwidht = 3\n").unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.msg.contains("widht"), "{e:?}");
        assert!(!e.msg.contains('\n'));
    }

    #[test]
    fn bad_button_and_decreasing_times_are_rejected() {
        let e =
            Script::parse("[[controllers.right]]\nt = 0.0\ngrip = [0,1,0]\nbuttons = [\"q\"]\n")
                .unwrap_err();
        assert_eq!(e.line, 4, "{e:?}");
        let e = Script::parse(
            "[[hmd]]\nt = 1.0\nposition = [0,1,0]\n[[hmd]]\nt = 0.5\nposition = [0,1,0]\n",
        )
        .unwrap_err();
        assert!(e.msg.contains("non-decreasing"), "{e:?}");
        assert!(e.line >= 4, "{e:?}");
    }

    #[test]
    fn keyframes_interpolate_and_hold() {
        let s = Script::parse(
            "[[controllers.right]]\nt = 0.0\ngrip = [0,1,0]\ntrigger = 0.0\n\
             [[controllers.right]]\nt = 1.0\ngrip = [1,1,0]\ntrigger = 1.0\nbuttons = [\"a\"]\n",
        )
        .unwrap();
        let c = s.controller(Hand::Right, 0.5);
        assert!((c.trigger - 0.5).abs() < 1e-12);
        assert!((c.grip.p.x - 0.5).abs() < 1e-12);
        assert!(!c.pressed(Button::A), "buttons step, not interpolate");
        let c = s.controller(Hand::Right, 7.0);
        assert!(c.pressed(Button::A) && c.trigger == 1.0);
    }
}
