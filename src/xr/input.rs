//! Actions (controllers) and hand tracking, read once per displayed frame.
//!
//! One action set with poses (grip, aim), trigger and squeeze values, three buttons (record,
//! add sample, menu) and a vibration output, all with left/right subaction paths, and
//! suggested bindings for the four common profiles (khr/simple, oculus/touch, valve/index,
//! htc/vive): the runtime binds whichever the user holds. Hand tracking (XR_EXT_hand_tracking)
//! gives the thumb-tip and index-tip joints: the two fingertips u of eq 1 for `xr-hands`.
//! Buttons are reported as press edges so a held button does one thing.

use super::views::pose_from_xr;
use super::{XrError, XrResultExt};
use crate::math::Pose;
use openxr as xr;

/// Left, right.
pub const HANDS: [&str; 2] = ["/user/hand/left", "/user/hand/right"];

/// What one hand gave this frame (stage frame).
#[derive(Clone, Copy, Debug, Default)]
pub struct HandInput {
    pub grip: Option<Pose>,
    pub aim: Option<Pose>,
    pub trigger: f32,
    pub squeeze: f32,
    /// Press edges this frame.
    pub record: bool,
    pub add_sample: bool,
    pub menu: bool,
    /// The trigger crossed 0.5 upwards this frame (a pointer click).
    pub trigger_click: bool,
    /// Thumbstick (trackpad on Vive) deflection, x right, y up, −1..1: scrolls the panel.
    pub scroll: [f32; 2],
    /// XR_EXT_hand_tracking: tip joints when the hand is tracked.
    pub thumb_tip: Option<Pose>,
    pub index_tip: Option<Pose>,
}

#[derive(Clone, Debug, Default)]
pub struct InputFrame {
    pub hands: [HandInput; 2],
}

pub struct XrInput {
    set: xr::ActionSet,
    // Kept alive with the action spaces made from them.
    _grip: xr::Action<xr::Posef>,
    _aim: xr::Action<xr::Posef>,
    trigger: xr::Action<f32>,
    squeeze: xr::Action<f32>,
    record: xr::Action<bool>,
    add_sample: xr::Action<bool>,
    menu: xr::Action<bool>,
    scroll: xr::Action<xr::Vector2f>,
    haptic: xr::Action<xr::Haptic>,
    grip_spaces: Vec<xr::Space>,
    aim_spaces: Vec<xr::Space>,
    trackers: Vec<xr::HandTracker>,
    paths: [xr::Path; 2],
    trigger_was: [f32; 2],
    /// Whether each hand's vibration is running (so a stop is sent once).
    vibrating: [bool; 2],
    /// Calls made, for reports and tests.
    pub vibrations_applied: u64,
    pub vibrations_stopped: u64,
}

/// (profile, [(action name, binding path)]). Action names: grip aim trigger squeeze record
/// add_sample menu scroll haptic.
fn bindings() -> Vec<(&'static str, Vec<(&'static str, String)>)> {
    let both = |a: &'static str, sub: &str| -> Vec<(&'static str, String)> {
        HANDS.iter().map(|h| (a, format!("{h}/{sub}"))).collect()
    };
    let common = |v: &mut Vec<(&'static str, String)>| {
        v.extend(both("grip", "input/grip/pose"));
        v.extend(both("aim", "input/aim/pose"));
        v.extend(both("haptic", "output/haptic"));
    };
    let mut simple = Vec::new();
    common(&mut simple);
    simple.extend(both("trigger", "input/select/click"));
    simple.extend(both("menu", "input/menu/click"));
    let mut touch = Vec::new();
    common(&mut touch);
    touch.extend(both("trigger", "input/trigger/value"));
    touch.extend(both("squeeze", "input/squeeze/value"));
    touch.push(("record", "/user/hand/right/input/a/click".into()));
    touch.push(("add_sample", "/user/hand/right/input/b/click".into()));
    touch.push(("record", "/user/hand/left/input/x/click".into()));
    touch.push(("add_sample", "/user/hand/left/input/y/click".into()));
    touch.push(("menu", "/user/hand/left/input/menu/click".into()));
    touch.extend(both("scroll", "input/thumbstick"));
    let mut index = Vec::new();
    common(&mut index);
    index.extend(both("trigger", "input/trigger/value"));
    index.extend(both("squeeze", "input/squeeze/value"));
    index.extend(both("record", "input/a/click"));
    index.extend(both("add_sample", "input/b/click"));
    index.extend(both("menu", "input/thumbstick/click"));
    index.extend(both("scroll", "input/thumbstick"));
    let mut vive = Vec::new();
    common(&mut vive);
    vive.extend(both("trigger", "input/trigger/value"));
    vive.extend(both("squeeze", "input/squeeze/click"));
    vive.extend(both("record", "input/trackpad/click"));
    vive.extend(both("menu", "input/menu/click"));
    vive.extend(both("scroll", "input/trackpad"));
    vec![
        ("/interaction_profiles/khr/simple_controller", simple),
        ("/interaction_profiles/oculus/touch_controller", touch),
        ("/interaction_profiles/valve/index_controller", index),
        ("/interaction_profiles/htc/vive_controller", vive),
    ]
}

impl XrInput {
    /// Creates the actions, suggests bindings for every profile, attaches the set, and
    /// creates the hand trackers when `hand_tracking`.
    pub fn new(
        instance: &xr::Instance,
        session: &xr::Session<xr::Vulkan>,
        hand_tracking: bool,
    ) -> Result<Self, XrError> {
        let paths = [
            instance.string_to_path(HANDS[0]).call("xrStringToPath")?,
            instance.string_to_path(HANDS[1]).call("xrStringToPath")?,
        ];
        let set = instance
            .create_action_set("graspxr", "graspxr", 0)
            .call("xrCreateActionSet")?;
        let grip = set
            .create_action::<xr::Posef>("grip", "Grip pose", &paths)
            .call("xrCreateAction")?;
        let aim = set
            .create_action::<xr::Posef>("aim", "Aim pose", &paths)
            .call("xrCreateAction")?;
        let trigger = set
            .create_action::<f32>("trigger", "Trigger (aperture, click)", &paths)
            .call("xrCreateAction")?;
        let squeeze = set
            .create_action::<f32>("squeeze", "Squeeze", &paths)
            .call("xrCreateAction")?;
        let record = set
            .create_action::<bool>("record", "Record / stop", &paths)
            .call("xrCreateAction")?;
        let add_sample = set
            .create_action::<bool>("add_sample", "Add shaping sample", &paths)
            .call("xrCreateAction")?;
        let menu = set
            .create_action::<bool>("menu", "Show / hide panel", &paths)
            .call("xrCreateAction")?;
        let scroll = set
            .create_action::<xr::Vector2f>("scroll", "Scroll the panel", &paths)
            .call("xrCreateAction")?;
        let haptic = set
            .create_action::<xr::Haptic>("haptic", "Contact vibration", &paths)
            .call("xrCreateAction")?;
        for (profile, list) in bindings() {
            let profile_path = instance.string_to_path(profile).call("xrStringToPath")?;
            let mut owned = Vec::with_capacity(list.len());
            for (action, path) in &list {
                owned.push((
                    *action,
                    instance.string_to_path(path).call("xrStringToPath")?,
                ));
            }
            let b: Vec<xr::Binding<'_>> = owned
                .iter()
                .map(|(action, path)| match *action {
                    "grip" => xr::Binding::new(&grip, *path),
                    "aim" => xr::Binding::new(&aim, *path),
                    "trigger" => xr::Binding::new(&trigger, *path),
                    "squeeze" => xr::Binding::new(&squeeze, *path),
                    "record" => xr::Binding::new(&record, *path),
                    "add_sample" => xr::Binding::new(&add_sample, *path),
                    "menu" => xr::Binding::new(&menu, *path),
                    "scroll" => xr::Binding::new(&scroll, *path),
                    _ => xr::Binding::new(&haptic, *path),
                })
                .collect();
            instance
                .suggest_interaction_profile_bindings(profile_path, &b)
                .map_err(|e| XrError::Call {
                    call: "xrSuggestInteractionProfileBindings",
                    result: e,
                })?;
        }
        session
            .attach_action_sets(&[&set])
            .call("xrAttachSessionActionSets")?;
        let mut grip_spaces = Vec::new();
        let mut aim_spaces = Vec::new();
        for p in paths {
            grip_spaces.push(
                grip.create_space(session, p, xr::Posef::IDENTITY)
                    .call("xrCreateActionSpace")?,
            );
            aim_spaces.push(
                aim.create_space(session, p, xr::Posef::IDENTITY)
                    .call("xrCreateActionSpace")?,
            );
        }
        let trackers = if hand_tracking {
            vec![
                session
                    .create_hand_tracker(xr::Hand::LEFT)
                    .call("xrCreateHandTrackerEXT")?,
                session
                    .create_hand_tracker(xr::Hand::RIGHT)
                    .call("xrCreateHandTrackerEXT")?,
            ]
        } else {
            Vec::new()
        };
        Ok(Self {
            set,
            _grip: grip,
            _aim: aim,
            trigger,
            squeeze,
            record,
            add_sample,
            menu,
            scroll,
            haptic,
            grip_spaces,
            aim_spaces,
            trackers,
            paths,
            trigger_was: [0.0; 2],
            vibrating: [false; 2],
            vibrations_applied: 0,
            vibrations_stopped: 0,
        })
    }

    pub fn hand_tracking(&self) -> bool {
        !self.trackers.is_empty()
    }

    /// Syncs the actions and reads both hands at `time` in `base` (the stage). Only while
    /// focused does the runtime give us input; otherwise every hand reads as absent.
    pub fn read(
        &mut self,
        session: &xr::Session<xr::Vulkan>,
        base: &xr::Space,
        time: xr::Time,
        focused: bool,
    ) -> Result<InputFrame, XrError> {
        let mut frame = InputFrame::default();
        if !focused {
            self.trigger_was = [0.0; 2];
            return Ok(frame);
        }
        session
            .sync_actions(&[xr::ActiveActionSet::new(&self.set)])
            .call("xrSyncActions")?;
        let located = |space: &xr::Space| -> Result<Option<Pose>, XrError> {
            let l = space.locate(base, time).call("xrLocateSpace")?;
            let ok = l.location_flags.contains(
                xr::SpaceLocationFlags::POSITION_VALID | xr::SpaceLocationFlags::ORIENTATION_VALID,
            );
            Ok(ok.then(|| pose_from_xr(&l.pose)))
        };
        for (i, &path) in self.paths.iter().enumerate() {
            let h = &mut frame.hands[i];
            h.grip = located(&self.grip_spaces[i])?;
            h.aim = located(&self.aim_spaces[i])?;
            let t = self
                .trigger
                .state(session, path)
                .call("xrGetActionStateFloat")?;
            h.trigger = if t.is_active { t.current_state } else { 0.0 };
            let s = self
                .squeeze
                .state(session, path)
                .call("xrGetActionStateFloat")?;
            h.squeeze = if s.is_active { s.current_state } else { 0.0 };
            let edge = |a: &xr::Action<bool>| -> Result<bool, XrError> {
                let s = a.state(session, path).call("xrGetActionStateBoolean")?;
                Ok(s.is_active && s.changed_since_last_sync && s.current_state)
            };
            h.record = edge(&self.record)?;
            h.add_sample = edge(&self.add_sample)?;
            h.menu = edge(&self.menu)?;
            let st = self
                .scroll
                .state(session, path)
                .call("xrGetActionStateVector2f")?;
            if st.is_active {
                h.scroll = [st.current_state.x, st.current_state.y];
            }
            h.trigger_click = self.trigger_was[i] < 0.5 && h.trigger >= 0.5;
            self.trigger_was[i] = h.trigger;
            if let Some(tracker) = self.trackers.get(i)
                && let Some(joints) = base
                    .locate_hand_joints(tracker, time)
                    .call("xrLocateHandJointsEXT")?
            {
                let valid = |j: &xr::HandJointLocation| {
                    j.location_flags.contains(
                        xr::SpaceLocationFlags::POSITION_VALID
                            | xr::SpaceLocationFlags::ORIENTATION_VALID,
                    )
                };
                let thumb = &joints[xr::HandJoint::THUMB_TIP];
                let index = &joints[xr::HandJoint::INDEX_TIP];
                if valid(thumb) && valid(index) {
                    h.thumb_tip = Some(pose_from_xr(&thumb.pose));
                    h.index_tip = Some(pose_from_xr(&index.pose));
                }
            }
        }
        Ok(frame)
    }

    /// Vibrates hand `i` (0 left, 1 right) at `amplitude` ∈ (0, 1] for about one frame
    /// (`duration`), or stops it when `amplitude` is 0. Contact force sets the amplitude.
    pub fn vibrate(
        &mut self,
        session: &xr::Session<xr::Vulkan>,
        i: usize,
        amplitude: f32,
        duration: xr::Duration,
    ) -> Result<(), XrError> {
        let path = self.paths[i];
        if amplitude > 0.0 {
            let event = xr::HapticVibration::new()
                .amplitude(amplitude.clamp(0.0, 1.0))
                .frequency(xr::FREQUENCY_UNSPECIFIED)
                .duration(duration);
            self.haptic
                .apply_feedback(session, path, &event)
                .call("xrApplyHapticFeedback")?;
            self.vibrating[i] = true;
            self.vibrations_applied += 1;
        } else if self.vibrating[i] {
            self.haptic
                .stop_feedback(session, path)
                .call("xrStopHapticFeedback")?;
            self.vibrating[i] = false;
            self.vibrations_stopped += 1;
        }
        Ok(())
    }

    /// The profile the runtime bound for each hand (reports), e.g. oculus/touch_controller.
    pub fn profiles(
        &self,
        instance: &xr::Instance,
        session: &xr::Session<xr::Vulkan>,
    ) -> [Option<String>; 2] {
        let one = |p: xr::Path| {
            session
                .current_interaction_profile(p)
                .ok()
                .filter(|p| *p != xr::Path::NULL)
                .and_then(|p| instance.path_to_string(p).ok())
        };
        [one(self.paths[0]), one(self.paths[1])]
    }
}
