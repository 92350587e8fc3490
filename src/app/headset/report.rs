//! What a headset run reports (`graspxr run --report`): the fields are a contract for tests
//! and tools, which judge a run by them together with the runtime's own log.
//!
//! While the session runs, an [`Observer`] watches each frame at a fixed cost: it counts,
//! keeps frame indices and panel actions in lists reserved once and capped
//! ([`LIST_CAP`], [`ACTION_CAP`]), and keeps the newest eye views as they came; names, Debug strings and eye
//! records are made once, when the report is written. An hour in the headset costs the
//! frame loop no more than a test's two seconds.

use openxr as xr;

use crate::gpu::ValidationCounts;
use crate::math::Pose;
use crate::ui::UiAction;
use crate::xr::Phase;
use crate::xr::system::XrMessages;

/// Most frame indices each frame list of the report keeps (contact, vibration): minutes of
/// frames, far more than any scripted test; the counts go on past it.
pub const LIST_CAP: usize = 4096;
/// Most panel actions the report lists (a slider drag is one per frame while it moves).
pub const ACTION_CAP: usize = 512;

/// What a headset run did (the report file's fields are a contract for tests and tools).
#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct HeadsetReport {
    pub runtime: String,
    pub system: String,
    pub gpu: String,
    pub device: String,
    pub eye_px: [u32; 2],
    pub depth_layer: bool,
    pub hand_tracking: bool,
    pub frames: u64,
    pub rendered_frames: u64,
    /// Session states in the order they arrived.
    pub states: Vec<String>,
    pub exit: String,
    pub validation: Option<ValidationCounts>,
    pub xr_messages: XrMessages,
    pub profiles: [Option<String>; 2],
    /// Frame indices (counted like the runtime counts xrEndFrame) with any finger in
    /// contact, and with a vibration applied: the first [`LIST_CAP`] of each, and how many
    /// there were in all.
    pub contact_frames: Vec<u64>,
    pub contact_frame_count: u64,
    pub vibration_frames: Vec<u64>,
    pub vibration_frame_count: u64,
    pub vibrations_applied: u64,
    pub vibrations_stopped: u64,
    /// Highest rise of each object above its start, metres (the lift test).
    pub object_rise_m: Vec<(String, f64)>,
    /// Panel actions carried out, in order (Debug form): the first [`ACTION_CAP`], and how
    /// many there were in all.
    pub ui_actions: Vec<String>,
    pub ui_action_count: u64,
    /// Where the panel's labelled controls are, panel pixels [min x, min y, max x, max y].
    pub widgets: Vec<(String, [f32; 4])>,
    pub panel_px: [u32; 2],
    /// The last frame's eyes in the stage (position xyz, orientation xyzw) and fovs
    /// (left, right, up, down, radians), and the world placement: what tests project with.
    pub eyes: Vec<EyeReport>,
    pub world_from_stage: [f64; 7],
    /// Newest fingertip u (world) and compliant tips h̃ (world).
    pub thumb_m: [f64; 3],
    pub index_m: [f64; 3],
    pub compliant_m: Vec<[f64; 3]>,
    /// σ of each finger in the newest snapshot (θ as the loop uses it).
    pub theta_sigma: Vec<f64>,
    pub recording: bool,
    pub loop_rate_hz: f64,
    pub seconds: f64,
    pub last_error: Option<String>,
    /// Every haptic-arm fault line shown, in order (one per fault: a fault that persists,
    /// such as an unplugged arm, is one line).
    pub arm_faults: Vec<String>,
    /// `run --study`: each text the participant's study panel showed, in order, once per
    /// change ("counter | [repeat note |] instructions"; the first [`ACTION_CAP`]).
    pub study_panel: Vec<String>,
}

#[derive(Clone, Debug, Default, serde::Serialize)]
pub struct EyeReport {
    pub position: [f32; 3],
    pub orientation: [f32; 4],
    pub fov: [f32; 4],
}

/// A pose as [x, y, z, qx, qy, qz, qw].
pub(super) fn pose_array(p: &Pose) -> [f64; 7] {
    let (q, t) = (p.rotation, p.translation);
    [t.x, t.y, t.z, q.x, q.y, q.z, q.w]
}

impl EyeReport {
    pub(super) fn from_view(v: &xr::View) -> Self {
        Self {
            position: [v.pose.position.x, v.pose.position.y, v.pose.position.z],
            orientation: [
                v.pose.orientation.x,
                v.pose.orientation.y,
                v.pose.orientation.z,
                v.pose.orientation.w,
            ],
            fov: [
                v.fov.angle_left,
                v.fov.angle_right,
                v.fov.angle_up,
                v.fov.angle_down,
            ],
        }
    }
}

/// Up to `cap` items, reserved up front (pushing never allocates), and the count of all
/// pushed.
#[derive(Clone, Debug)]
pub(super) struct Capped<T> {
    items: Vec<T>,
    cap: usize,
    total: u64,
}

impl<T> Capped<T> {
    pub(super) fn new(cap: usize) -> Self {
        Self {
            items: Vec::with_capacity(cap),
            cap,
            total: 0,
        }
    }

    pub(super) fn push(&mut self, item: T) {
        if self.items.len() < self.cap {
            self.items.push(item);
        }
        self.total += 1;
    }

    pub(super) fn items(&self) -> &[T] {
        &self.items
    }

    pub(super) fn total(&self) -> u64 {
        self.total
    }
}

/// Frame indices, each at most once (a frame may vibrate both hands).
#[derive(Clone, Debug)]
pub(super) struct FrameList {
    frames: Capped<u64>,
    last: Option<u64>,
}

impl FrameList {
    pub(super) fn new() -> Self {
        Self {
            frames: Capped::new(LIST_CAP),
            last: None,
        }
    }

    pub(super) fn mark(&mut self, frame: u64) {
        if self.last != Some(frame) {
            self.last = Some(frame);
            self.frames.push(frame);
        }
    }
}

/// What the frame loop tells the report, at a fixed cost per frame.
#[derive(Clone)]
pub(super) struct Observer {
    pub(super) states: Vec<Phase>,
    pub(super) contact: FrameList,
    pub(super) vibration: FrameList,
    pub(super) actions: Capped<UiAction>,
    /// Start height of each object, and its highest rise above it.
    start_heights: Vec<f64>,
    rise_m: Vec<f64>,
    /// The newest located eyes (copied, two small structs).
    pub(super) eyes: Option<[xr::View; 2]>,
    pub(super) rendered_frames: u64,
    /// The participant's study panel texts, once per change.
    study_panel: Capped<String>,
}

impl Observer {
    pub(super) fn new(start_heights: Vec<f64>) -> Self {
        Self {
            states: Vec::new(),
            contact: FrameList::new(),
            vibration: FrameList::new(),
            actions: Capped::new(ACTION_CAP),
            rise_m: vec![0.0; start_heights.len()],
            start_heights,
            eyes: None,
            rendered_frames: 0,
            study_panel: Capped::new(ACTION_CAP),
        }
    }

    /// The participant's study panel as shown now (a string is made only when it changed).
    pub(super) fn study(&mut self, view: Option<&crate::ui::StudyView>) {
        let Some(crate::ui::StudyView::Participant {
            instructions,
            counter,
            repeat,
            ..
        }) = view
        else {
            return;
        };
        let note = if *repeat {
            "Once more: this trial is repeated. | "
        } else {
            ""
        };
        let same = self.study_panel.items().last().is_some_and(|l| {
            l.strip_prefix(counter.as_str())
                .and_then(|l| l.strip_prefix(" | "))
                .and_then(|l| l.strip_prefix(note))
                .is_some_and(|l| l == instructions)
        });
        if !same {
            self.study_panel
                .push(format!("{counter} | {note}{instructions}"));
        }
    }

    /// The objects' heights in the newest snapshot (the lift test's highest rise).
    pub(super) fn heights(&mut self, poses: &[Pose]) {
        for ((r, h0), p) in self.rise_m.iter_mut().zip(&self.start_heights).zip(poses) {
            *r = r.max(p.translation.y - h0);
        }
    }

    /// Moves what was observed into `report` (names and Debug strings made here, once).
    pub(super) fn fill(&self, report: &mut HeadsetReport, object_names: &[String]) {
        report.states = self.states.iter().map(|p| p.name().to_string()).collect();
        report.contact_frames = self.contact.frames.items().to_vec();
        report.contact_frame_count = self.contact.frames.total();
        report.vibration_frames = self.vibration.frames.items().to_vec();
        report.vibration_frame_count = self.vibration.frames.total();
        report.ui_actions = self
            .actions
            .items()
            .iter()
            .map(|a| format!("{a:?}"))
            .collect();
        report.ui_action_count = self.actions.total();
        report.object_rise_m = object_names
            .iter()
            .cloned()
            .zip(self.rise_m.iter().copied().chain(std::iter::repeat(0.0)))
            .collect();
        report.eyes = self
            .eyes
            .iter()
            .flatten()
            .map(EyeReport::from_view)
            .collect();
        report.rendered_frames = self.rendered_frames;
        report.study_panel = self.study_panel.items().to_vec();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_stop_at_the_cap_and_counts_go_on_without_allocating() {
        let mut l = FrameList::new();
        let cap = l.frames.items.capacity();
        for f in 0..(LIST_CAP as u64 + 1000) {
            l.mark(f);
            l.mark(f); // twice in one frame counts once
        }
        assert_eq!(l.frames.items().len(), LIST_CAP);
        assert_eq!(l.frames.total(), LIST_CAP as u64 + 1000);
        assert_eq!(l.frames.items()[LIST_CAP - 1], LIST_CAP as u64 - 1);
        // Never grew past what was reserved at the start.
        assert_eq!(l.frames.items.capacity(), cap);
    }

    #[test]
    fn the_report_gets_names_debug_strings_and_the_highest_rise() {
        let mut o = Observer::new(vec![0.0, 0.025]);
        o.states.extend([Phase::Idle, Phase::Ready]);
        o.contact.mark(3);
        o.actions.push(UiAction::StartRecording);
        o.heights(&[
            Pose::from_translation(glam::DVec3::new(0.0, 0.0, 0.0)),
            Pose::from_translation(glam::DVec3::new(0.0, 0.125, 0.0)),
        ]);
        o.heights(&[
            Pose::from_translation(glam::DVec3::new(0.0, 0.0, 0.0)),
            Pose::from_translation(glam::DVec3::new(0.0, 0.05, 0.0)),
        ]);
        let mut r = HeadsetReport::default();
        o.fill(&mut r, &["ground".into(), "block".into()]);
        assert_eq!(r.states, ["IDLE", "READY"]);
        assert_eq!(r.contact_frames, [3]);
        assert_eq!(r.ui_actions, ["StartRecording"]);
        assert_eq!(r.ui_action_count, 1);
        assert_eq!(r.object_rise_m[0], ("ground".to_string(), 0.0));
        assert!((r.object_rise_m[1].1 - 0.1).abs() < 1e-12);
        assert!(r.eyes.is_empty());
    }
}
