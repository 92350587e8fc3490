//! What the panel shows and edits, and what it asks the app to do.

use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU64, Ordering};

use crate::grasp::adapt::Hyper;
use crate::grasp::shape::Morphology;
use crate::grasp::{HandShape, MAX_FINGERS};

/// Overlays the renderer draws on top of the hand and scene (each toggleable live).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Overlays {
    /// Reference fingertips h_i (eq 7) as ghosts.
    pub reference_ghosts: bool,
    /// The proxy spheres h̃_i (eq 9).
    pub proxies: bool,
    /// Contact force arrows, length ∝ newtons (eq 10).
    pub force_arrows: bool,
    /// The grasper frame g (eq 4).
    pub grasper_frame: bool,
    /// Friction cones at the contacts.
    pub friction_cones: bool,
    /// GPR confidence as a tint of the hand (eq 18's variance).
    pub confidence_tint: bool,
    /// While reviewing a take: a translucent second hand posed on the reference tips h
    /// (eq 5–7) beside the compliant one, where the fingers were commanded vs where they
    /// stopped.
    pub ghost_hand: bool,
}

impl Default for Overlays {
    fn default() -> Self {
        Self {
            reference_ghosts: true,
            proxies: false,
            force_arrows: true,
            grasper_frame: false,
            friction_cones: false,
            confidence_tint: false,
            ghost_hand: true,
        }
    }
}

/// How the desktop window presents the stereo pair.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum DisplayMode {
    #[default]
    Mono,
    SideBySide,
    Anaglyph,
}

impl DisplayMode {
    pub const ALL: [DisplayMode; 3] = [
        DisplayMode::Mono,
        DisplayMode::SideBySide,
        DisplayMode::Anaglyph,
    ];

    pub fn label(self) -> &'static str {
        match self {
            DisplayMode::Mono => "mono",
            DisplayMode::SideBySide => "side-by-side stereo",
            DisplayMode::Anaglyph => "anaglyph",
        }
    }
}

/// One shaping sample (eq 15) as listed in the panel.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleRow {
    /// Context c: grasper position in the object frame, metres.
    pub context: [f64; 3],
    /// Mean |θ − θ_d| over the fingers' φ, radians (how much this sample reshapes the hand).
    pub phi_change: f64,
}

/// Replay of a take: where the scrubber is.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ReplayState {
    pub duration_s: f64,
    pub position_s: f64,
    pub playing: bool,
}

/// Take B of an A/B comparison, as the panel shows it.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct CompareView {
    /// B's file name.
    pub name: String,
    /// B's recent per-finger normal forces, newtons (oldest first), like [`UiModel::forces`].
    pub forces: [VecDeque<f32>; MAX_FINGERS],
}

/// Appends one frame's per-finger forces to `history`, keeping `keep` samples per finger.
pub fn push_force_history(history: &mut [VecDeque<f32>; MAX_FINGERS], forces: &[f64], keep: usize) {
    for (hist, f) in history.iter_mut().zip(forces) {
        hist.push_back(if f.is_finite() { *f as f32 } else { 0.0 });
        while hist.len() > keep {
            hist.pop_front();
        }
    }
}

/// The loop's health, from its statistics snapshot.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct LoopStatus {
    pub rate_hz: f64,
    pub jitter_p99_us: f64,
    pub tick_p99_us: f64,
    pub contacts: usize,
    pub device: &'static str,
}

/// Everything the panel displays and edits. The app refreshes the read-only parts
/// (status, forces, samples, takes) from snapshots each frame.
#[derive(Clone, Debug)]
pub struct UiModel {
    pub hand: Morphology,
    /// θ being edited; a change emits [`UiAction::SetShape`].
    pub shape: HandShape,
    pub adaptation: bool,
    pub hyper: Hyper,
    pub haptics: bool,
    pub overlays: Overlays,
    pub display: DisplayMode,
    /// Objects (by name) and their shaping samples.
    pub samples: Vec<(String, Vec<SampleRow>)>,
    /// Which object "add sample" and the sample list refer to.
    pub selected_object: usize,
    pub recording: bool,
    pub takes: Vec<PathBuf>,
    pub replay: Option<ReplayState>,
    /// File name of the take under review (take A), while reviewing.
    pub reviewed: Option<String>,
    /// Take B, while comparing it with the reviewed take A (both on the one scrubber).
    pub compare: Option<CompareView>,
    /// Recent per-finger normal force magnitudes, newtons (oldest first), for the plot.
    pub forces: [VecDeque<f32>; MAX_FINGERS],
    /// Samples of history kept per finger.
    pub force_history: usize,
    pub status: LoopStatus,
    /// Screen rectangles (points: min x, min y, max x, max y) of the last frame's labelled
    /// controls, by label: what a pointer (an XR aim ray, a test's injected click) needs to
    /// hit a control without knowing the layout.
    pub widget_rects: Vec<(String, [f32; 4])>,
    /// The "Study" section (issue 11), when a study protocol or a study's results are open.
    pub study: Option<StudyView>,
    /// The report's figures (`DIR/plots/*.png`) shown under a study's results, decoded
    /// once when the study was opened.
    pub study_plots: Vec<StudyPlot>,
    /// Which of [`Self::study_plots`] the panel shows (the picker's tab).
    pub study_plot: usize,
}

/// One of a study report's figures as the panel shows it.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyPlot {
    /// The file's name in `DIR/plots` ("grip_force.png").
    pub name: String,
    /// Its pixels, or why it cannot be shown (one line naming the file and the fix).
    pub image: Result<PlotPixels, String>,
}

/// A decoded figure and copies of it at half, quarter, … size (2×2 area averages): the
/// panel draws the smallest copy at least as wide as the pixels it covers, so a 900-pixel
/// figure shrunk into a 340-point column stays legible. The painter samples linearly
/// without mipmaps, and a single full-size texture would alias its text and thin lines.
#[derive(Clone, Debug, PartialEq)]
pub struct PlotPixels {
    /// Unique per decoded figure: names its textures in the egui context, so a figure is
    /// uploaded once and a re-decoded one is never confused with an older copy.
    pub key: u64,
    /// Full size first, each next one half as wide and high.
    pub levels: Vec<Arc<egui::ColorImage>>,
}

impl PlotPixels {
    /// Levels stop once a copy would be narrower than this (a panel is never that small).
    const MIN_WIDTH: usize = 160;

    pub fn new(image: egui::ColorImage) -> Self {
        static NEXT: AtomicU64 = AtomicU64::new(1);
        let mut levels = vec![Arc::new(image)];
        while let Some(last) = levels.last()
            && last.width() / 2 >= Self::MIN_WIDTH
            && last.height() >= 2
        {
            let half = halve(last);
            levels.push(Arc::new(half));
        }
        Self {
            key: NEXT.fetch_add(1, Ordering::Relaxed),
            levels,
        }
    }

    /// Width × height of the full-size figure, pixels.
    pub fn size(&self) -> [usize; 2] {
        self.levels[0].size
    }

    /// The level to draw `width_px` pixels wide: the smallest at least that wide (the full
    /// size when the figure is shown larger than it is).
    pub fn level_for(&self, width_px: f32) -> usize {
        self.levels
            .iter()
            .rposition(|l| l.width() as f32 >= width_px)
            .unwrap_or(0)
    }
}

/// Half the width and height (rounded down), each pixel the mean of a 2×2 block of
/// premultiplied colour.
fn halve(img: &egui::ColorImage) -> egui::ColorImage {
    let [w, h] = img.size;
    let (hw, hh) = (w / 2, h / 2);
    let mut pixels = Vec::with_capacity(hw * hh);
    for y in 0..hh {
        for x in 0..hw {
            let mut sum = [0u32; 4];
            for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
                let p = img.pixels[(2 * y + dy) * w + 2 * x + dx].to_array();
                for (s, v) in sum.iter_mut().zip(p) {
                    *s += u32::from(v);
                }
            }
            let [r, g, b, a] = sum.map(|s| ((s + 2) / 4) as u8);
            pixels.push(egui::Color32::from_rgba_premultiplied(r, g, b, a));
        }
    }
    egui::ColorImage::new([hw, hh], pixels)
}

/// What the panel's "Study" section shows. Plain text made by the app: from a live protocol
/// for the participant (instructions and the trial counter, never the condition), or from a
/// study directory's `trials.csv` and comparisons for review.
#[derive(Clone, Debug, PartialEq)]
pub enum StudyView {
    Participant {
        instructions: String,
        counter: String,
        /// This attempt repeats a failed one.
        repeat: bool,
        /// A trial is being performed (the button ends it) or waits to start (the button
        /// starts it); `None`: nothing to start (the session is over, or the simulated
        /// operator runs the trials by itself).
        running: Option<bool>,
    },
    Results {
        title: String,
        /// One line per compared metric ("tap_response_ms: haptics 40 ms vs …, p 0.001").
        comparisons: Vec<String>,
        /// One line per `trials.csv` row.
        trials: Vec<String>,
    },
}

impl UiModel {
    pub fn new(hand: Morphology, shape: HandShape) -> Self {
        Self {
            hand,
            shape,
            adaptation: false,
            hyper: Hyper::default(),
            haptics: true,
            overlays: Overlays::default(),
            display: DisplayMode::Mono,
            samples: Vec::new(),
            selected_object: 0,
            recording: false,
            takes: Vec::new(),
            replay: None,
            reviewed: None,
            compare: None,
            forces: Default::default(),
            force_history: 600,
            status: LoopStatus::default(),
            widget_rects: Vec::new(),
            study: None,
            study_plots: Vec::new(),
            study_plot: 0,
        }
    }

    /// Where the control labelled `label` was drawn last frame.
    pub fn widget_rect(&self, label: &str) -> Option<[f32; 4]> {
        self.widget_rects
            .iter()
            .find(|(l, _)| l == label)
            .map(|(_, r)| *r)
    }

    /// Appends one frame's per-finger normal forces to the plot history.
    pub fn push_forces(&mut self, forces: &[f64]) {
        push_force_history(&mut self.forces, forces, self.force_history);
    }

    /// Appends one frame's per-finger forces of take B (nothing while not comparing).
    pub fn push_compare_forces(&mut self, forces: &[f64]) {
        let keep = self.force_history;
        if let Some(c) = &mut self.compare {
            push_force_history(&mut c.forces, forces, keep);
        }
    }
}

/// What the panel asks the app to do.
#[derive(Clone, Debug, PartialEq)]
pub enum UiAction {
    SetShape(HandShape),
    /// Back to the morphology's θ_d.
    ResetShape,
    SetAdaptation(bool),
    SetHyper(Hyper),
    /// Fit the hyperparameters by marginal likelihood (off the real-time thread).
    FitHyper,
    /// Record a shaping sample (eq 15) from the current compliant tips on the selected object.
    AddSample {
        object: usize,
    },
    DeleteSample {
        object: usize,
        index: usize,
    },
    SaveSamples {
        object: usize,
    },
    LoadSamples {
        object: usize,
    },
    StartRecording,
    StopRecording,
    OpenTake(usize),
    /// Compare take `k` of [`UiModel::takes`] (B) with the reviewed take (A): both play on
    /// the one scrubber, B drawn beside A.
    CompareTake(usize),
    /// Back to reviewing take A alone.
    StopCompare,
    PlayPause,
    Seek(f64),
    SetHaptics(bool),
    SetOverlays(Overlays),
    SetDisplay(DisplayMode),
    /// Study: start the next trial, or end the one being performed.
    StudyNext,
    /// Study: the attempt being performed (or the last one) is done again, not counted.
    StudyRedo,
}
