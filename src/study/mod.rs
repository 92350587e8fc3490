//! The study side of graspxr (§6): planning a scene's task the way an animator would, the
//! numbers a trial is judged by, and the paper's Tasks 1–4 as protocols with statistics,
//! figures and reports (`graspxr study run` / `study report`).
//!
//! Nothing here runs on the real-time thread: plans and protocols are made before a trial
//! starts, and measures are computed from recorded ticks.

pub mod metrics;
pub mod participant;
pub mod phases;
pub mod plan;
pub mod plots;
pub mod protocol;
pub mod report;
pub mod stats;
pub mod summary;
pub mod trial;

pub use participant::{Condition, Participant, ParticipantParams, TrialVariation};
pub use plan::{Plan, PlanError, plan, plan_trial};
pub use summary::{Summary, SummaryContext, summarize};
