//! The only kHz code path: [`tick::Tick`] (READ → COMPUTE → APPLY → PUBLISH), run offline
//! ([`runner::run_offline`]) or on a dedicated real-time thread ([`runner::RtLoop`]), with the
//! force [`safety`] layer and allocation-free [`stats`].

pub mod runner;
pub mod safety;
pub mod stats;
pub mod tick;
