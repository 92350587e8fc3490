//! Composition root: builds scenes, hands, devices, loops and recorders into the commands
//! (`demo`, `export`, `retarget`, `replay`, `bench --loop`).

pub mod script;
pub mod summary;
