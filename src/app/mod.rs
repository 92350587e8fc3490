//! Composition root: builds scenes, hands, devices, loops and recorders into the commands
//! (`demo`, `export`, `bench --loop`).

pub mod calibrate;
pub mod demo;
pub mod desktop;
pub mod export;
pub mod headset;
pub mod live;
pub mod loop_bench;
pub mod panel_gpu;
pub mod render_bench;
pub mod render_take;
pub mod retarget;

// Task planning and summaries live in `study` (the study tool builds on them); the old
// paths stay for callers and tests.
pub use crate::study::plan as script;
pub use crate::study::summary;
