//! The pipeline's outputs as plain data (eq 3–4, 8–12): what one update hands the
//! physics, the device, the recorder and the renderer. Produced by `grasp::pipeline`,
//! stored in every [`super::TickRecord`].

use glam::DVec3;
use serde::{Deserialize, Serialize};

use super::shape::{HandShape, MAX_FINGERS};
use crate::math::Pose;

/// The abstract grasper state: pose `wE_g` of eq 4 and aperture `r` of eq 3.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Grasper {
    /// Rotation columns `[e1 e2 e3]`, translation `g_p = s/2 (a_p + b_p)`.
    pub pose: Pose,
    /// Aperture `r = |a_p − b_p|` (eq 3), metres, unscaled.
    pub aperture: f64,
    /// Unit pointing direction that produced `e2` (gimbal or hint). When the rotation is held
    /// this is the direction of the frame being held, so `pose` and `pointing` always agree.
    pub pointing: DVec3,
}

/// Why an update held (part of) the previous grasper instead of evaluating eq 4.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Degeneracy {
    /// Some input coordinate (or a derived quantity) was NaN or infinite: the whole previous
    /// grasper is kept, position and aperture included.
    NonFinite,
    /// `r < min_aperture`: `e1` is undefined, so the rotation is kept, but position and aperture
    /// still follow the input (pinching the fingers together is a legitimate, closed grasp).
    CoincidentTips,
    /// The pointing direction is (nearly) parallel to the grasp axis, or the gimbal reported a
    /// zero vector: `e2` is undefined, so the rotation is kept; position and aperture follow.
    PointingAlongAxis,
}

/// What a proxy touches after an update.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ProxyContact {
    /// Index into the objects slice.
    pub object: usize,
    /// Outward surface normal at the contact, world frame.
    pub normal: DVec3,
    /// Contact point on the object's surface, world frame (where −f is applied, eq 10).
    pub point: DVec3,
    /// Depth of the reference below the proxy's tangent plane, metres (≥ 0).
    pub depth: f64,
    /// Whether the proxy slid this tick (dynamic friction) rather than stuck.
    pub sliding: bool,
    /// Whether the twist about the normal slipped this tick.
    pub twisting: bool,
}

/// The reaction a fingertip applies to the object it touches (−f of eq 10).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ObjectLoad {
    pub object: usize,
    pub force: DVec3,
    pub torque: DVec3,
    /// World point where `force` acts (the contact point on the surface).
    pub point: DVec3,
}

impl ObjectLoad {
    /// Torque about `centre` (e.g. the body's centre of mass) of this load.
    pub fn torque_about(&self, centre: DVec3) -> DVec3 {
        self.torque + (self.point - centre).cross(self.force)
    }
}

/// Force and torque on one animated fingertip, world frame (eq 10). The object it touches
/// receives the negation at `point`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    pub force: DVec3,
    pub torque: DVec3,
}

/// What one update produced. Arrays are indexed by finger; entries past `n` are unused.
#[derive(Clone, Copy, Debug)]
pub struct PipelineOutput {
    pub n: usize,
    pub grasper: Grasper,
    pub held: Option<Degeneracy>,
    /// θ used this update (eq 18, or θ_d).
    pub theta: HandShape,
    /// Object whose samples shaped θ, if any.
    pub adapted_object: Option<usize>,
    /// GPR confidence in [0, 1] (1 − variance/σ_f²) when computed; 0 without a model.
    pub confidence: f64,
    /// Reference fingertips h_i (eq 7).
    pub reference: [Pose; MAX_FINGERS],
    /// Compliant fingertips h̃_i (eq 9).
    pub compliant: [Pose; MAX_FINGERS],
    pub contacts: [Option<ProxyContact>; MAX_FINGERS],
    /// Fingertip wrenches f_i (eq 10).
    pub wrenches: [Wrench; MAX_FINGERS],
    /// −f_i on the touched objects, at the contact points.
    pub loads: [Option<ObjectLoad>; MAX_FINGERS],
    /// f_u = Jᵀf (eq 12): [thumb, index], world frame, unclamped (the device layer clamps).
    pub device_forces: [DVec3; 2],
}

impl PipelineOutput {
    /// The output before any update: θ = `shape`, every fingertip at the origin, no contact.
    pub fn empty(shape: HandShape) -> Self {
        Self {
            n: shape.n,
            grasper: Grasper {
                pose: Pose::IDENTITY,
                aperture: 0.0,
                pointing: DVec3::NEG_Z,
            },
            held: None,
            theta: shape,
            adapted_object: None,
            confidence: 0.0,
            reference: [Pose::IDENTITY; MAX_FINGERS],
            compliant: [Pose::IDENTITY; MAX_FINGERS],
            contacts: [None; MAX_FINGERS],
            wrenches: [Wrench::default(); MAX_FINGERS],
            loads: [None; MAX_FINGERS],
            device_forces: [DVec3::ZERO; 2],
        }
    }

    pub fn fingers_in_contact(&self) -> usize {
        self.contacts[..self.n]
            .iter()
            .filter(|c| c.is_some())
            .count()
    }
}
