//! The control panel (egui): per-finger shaping (eq 5–7's σ, ρ, φ, z), adaptation and its
//! GPR hyperparameters, shaping samples per object, recording, the take list and replay with
//! a per-finger force plot (and an A/B comparison of two takes, a force plot each), haptics,
//! overlays and display mode, and the loop's status.
//!
//! Why a model + actions split: the panel draws into whatever egui context it is given — the
//! desktop window now, a quad layer in the headset next — and never touches the loop. It
//! edits a [`UiModel`] (a copy of what the app shows) and returns [`UiAction`]s, which the
//! composition root turns into real-time commands, file operations or renderer settings. So
//! the same code runs in both places, and tests drive it headlessly (egui_kittest) and check
//! the actions.

pub mod model;
pub mod panel;
pub mod plot;

pub use model::{
    CompareView, DisplayMode, LoopStatus, Overlays, PlotPixels, ReplayState, SampleRow, StudyPlot,
    StudyView, UiAction, UiModel,
};
pub use panel::panel;
