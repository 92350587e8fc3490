//! The paper's §4–5 as pure code: two fingertip inputs in, fingertip poses, contact forces
//! and device forces out. No threads, no I/O, no clocks: `dt` is passed in, so the same code
//! runs on the real-time thread, offline and in tests.
//!
//! | eq | module |
//! |---|---|
//! | 1–4 grasper pose and aperture | [`grasper`] |
//! | 5–7 reference fingertips | [`shape`] |
//! | 8–9 compliant fingertips (soft-finger proxy) | [`proxy`] |
//! | 10 spring-damper forces | [`force`] |
//! | 11–12 Jacobian-transpose feedback | [`feedback`] |
//! | 13–18 adaptive shaping (GPR) | [`adapt`] |
//! | all of the above, one update | [`pipeline`] |

pub mod adapt;
pub mod feedback;
pub mod force;
pub mod grasper;
pub mod pipeline;
pub mod proxy;
pub mod shape;

pub use crate::types::{FingerShape, HandShape, MAX_FINGERS, Wrench};
