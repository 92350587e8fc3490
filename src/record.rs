//! The tick record's old path: [`crate::types::record`] holds it now (a leaf every layer
//! may use); this re-export keeps `crate::record::TickRecord` naming the same type.

pub use crate::types::record::{MAX_OBJECTS, TickRecord};
