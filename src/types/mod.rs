//! Types every layer shares (leaf module: it imports nothing from the crate above it).

pub mod fault;
