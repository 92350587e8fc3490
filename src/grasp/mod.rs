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

use glam::DVec3;
use serde::{Deserialize, Serialize};

/// Most fingers any morphology has. Fixed so per-tick state lives in arrays, not `Vec`s,
/// and the real-time update never allocates.
pub const MAX_FINGERS: usize = 6;

/// Shaping parameters θ_i = (σ_i, ρ_i, φ_i, z_i) of one fingertip (eq 6).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FingerShape {
    /// Aperture scale σ_i: how far the fingertip's radius follows the input aperture r.
    pub sigma: f64,
    /// Radial offset ρ_i in metres, added to σ_i r.
    pub rho: f64,
    /// Angle φ_i in the grasp plane, radians, measured from the grasp axis e1 (thumb side).
    pub phi: f64,
    /// Offset z_i along e3 (out of the grasp plane), metres.
    pub z: f64,
}

/// θ for a whole hand: `n` fingers, the rest of the array unused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandShape {
    pub n: usize,
    pub fingers: [FingerShape; MAX_FINGERS],
}

impl HandShape {
    /// Builds a shape from a slice of 1..=MAX_FINGERS fingers; `None` when out of range.
    pub fn from_fingers(fingers: &[FingerShape]) -> Option<Self> {
        if fingers.is_empty() || fingers.len() > MAX_FINGERS {
            return None;
        }
        let mut out = [FingerShape::default(); MAX_FINGERS];
        out[..fingers.len()].copy_from_slice(fingers);
        Some(Self {
            n: fingers.len(),
            fingers: out,
        })
    }

    pub fn fingers(&self) -> &[FingerShape] {
        &self.fingers[..self.n]
    }

    pub fn fingers_mut(&mut self) -> &mut [FingerShape] {
        &mut self.fingers[..self.n]
    }
}

/// Force and torque on one animated fingertip, world frame (eq 10). The object it touches
/// receives the negation at `point`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    pub force: DVec3,
    pub torque: DVec3,
}
