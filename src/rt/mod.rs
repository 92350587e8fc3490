//! The only kHz code path: [`tick::Tick`] (READ → COMPUTE → APPLY → PUBLISH), run offline
//! ([`runner::run_offline`]) or on a dedicated real-time thread ([`runner::spawn`]), with the
//! force [`safety`] layer and allocation-free [`stats`]; [`alloc_count`] proves the
//! real-time thread never touches the heap.

pub mod alloc_count;
pub mod runner;
pub mod safety;
pub mod stats;
pub mod tick;
