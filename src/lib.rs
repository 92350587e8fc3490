//! graspxr: animate and perform precision hand manipulations with force feedback.
//!
//! The crate follows the pipeline of Humberston & Pai, *Interactive Animation of Precision
//! Manipulations with Force Feedback* (equations 1–18): two fingertip inputs become an
//! abstract grasper, the grasper arrays the fingertips of an animated hand, soft-finger
//! proxies make those fingertips comply with the scene, and the contact forces flow back to
//! the scene and to the two real fingertips.
//!
//! `geom` and `grasp` are pure, allocation-aware library code usable without any GPU,
//! window or device.

pub mod app;
pub mod audio;
pub mod bench;
pub mod clock;
pub mod colocate;
pub mod device;
pub mod geom;
pub mod gpu;
pub mod grasp;
pub mod hand;
pub mod math;
pub mod record;
pub mod render;
pub mod rt;
pub mod sim;
pub mod study;
pub mod take;
pub mod types;
pub mod ui;
pub mod xr;
