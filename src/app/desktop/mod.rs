//! `graspxr run --desktop`: the live scene in a window, driven by the real-time loop.

pub mod orbit;
pub mod window;
