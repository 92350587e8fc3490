//! Where an imported hand's wrist sits relative to the grasper frame g (§4.5's "base wrist
//! transform … offset some distance from the origin of the grasper frame").
//!
//! A procedural rig is built around θ_d, so its wrist offset is known by construction. An
//! imported skin is not: its proportions, bind pose and axes are the artist's, and a guessed
//! offset leaves some θ_d reference tips out of reach of a fixed wrist (the WebXR generic hand
//! missed two tips by 30–36 mm with the procedural offset turned into its axes). So the offset
//! is *fitted*: first a rigid registration (Kabsch, [`crate::math::rigid_fit`]) of the rig's
//! half-curled fingertips onto the reference tips at a mid aperture, then a few rounds where
//! a free-wrist IK solve at each aperture of the working range says where the wrist would
//! rather be, and the offset moves to the mean of those wrists. The round with the smallest
//! worst-case fixed-wrist error wins, so the fit never ends worse than the registration.

use glam::DVec3;

use super::ik::{IkSolver, WristMode};
use super::rig::{HandPose, HandRig};
use crate::grasp::HandShape;
use crate::grasp::MAX_FINGERS;
use crate::grasp::grasper::Grasper;
use crate::grasp::shape::reference_tips;
use crate::math::{Pose, rigid_fit};

/// Apertures (m, ‖a − b‖ of the user's fingertips) the fit covers: pinch to wide grasp.
pub const FIT_APERTURES: [f64; 5] = [0.03, 0.045, 0.06, 0.075, 0.09];

/// Result of [`fit_wrist_offset`].
#[derive(Clone, Copy, Debug)]
pub struct WristFit {
    /// The fitted offset (wrist pose in the grasper frame).
    pub offset: Pose,
    /// RMS distance (m) of the rigid registration of half-curled tips onto θ_d tips.
    pub registration_rms_m: f64,
    /// Worst fixed-wrist fingertip error (m) over [`FIT_APERTURES`] with the fitted offset.
    pub worst_tip_error_m: f64,
}

/// θ_d's reference tips in the grasper frame (g = identity) at aperture `r`.
fn targets(shape: &HandShape, r: f64) -> [Pose; MAX_FINGERS] {
    let g = Grasper {
        pose: Pose::IDENTITY,
        aperture: r,
        pointing: DVec3::NEG_Z,
    };
    let mut out = [Pose::IDENTITY; MAX_FINGERS];
    reference_tips(&g, shape, &mut out);
    out
}

/// The rig with every joint at the middle of its limits: a relaxed, half-curled hand whose
/// fingertips are where a grasp of middling size would put them.
fn half_curled(rig: &HandRig) -> HandPose {
    let angles = rig
        .joints
        .iter()
        .map(|j| (j.limits.min + j.limits.max) * 0.5)
        .collect::<Vec<_>>();
    HandPose::from_angles(Pose::IDENTITY, angles)
}

/// Worst fixed-wrist tip error over the fit apertures, sweeping with one warm-started solver
/// as a closing hand would.
fn worst_fixed_error(rig: &HandRig, shape: &HandShape) -> f64 {
    let n = rig.fingers.len().min(shape.n);
    let mut ik = IkSolver::new(rig);
    let mut worst = 0.0f64;
    for &r in FIT_APERTURES.iter().rev() {
        let tips = targets(shape, r);
        let res = ik.solve(rig, &Pose::IDENTITY, &tips[..n], WristMode::Fixed);
        for e in &res.tip_error_m[..n] {
            worst = worst.max(*e);
        }
    }
    worst
}

/// Fits `rig.wrist_offset` for shape `shape` (module docs). `None` when the rig has fewer than
/// three fingers matching the shape (registration needs three points).
pub fn fit_wrist_offset(rig: &HandRig, shape: &HandShape) -> Option<WristFit> {
    let n = rig.fingers.len().min(shape.n);
    if n < 3 {
        return None;
    }
    let curled = half_curled(rig);
    let from: Vec<DVec3> = (0..n)
        .map(|f| rig.fingertip_world(&curled, f).translation)
        .collect();
    let mid = FIT_APERTURES[FIT_APERTURES.len() / 2];
    let to: Vec<DVec3> = targets(shape, mid)[..n]
        .iter()
        .map(|p| p.translation)
        .collect();
    let (registered, rms) = rigid_fit(&from, &to)?;

    let mut trial = rig.clone();
    trial.wrist_offset = registered;
    let mut best = (registered, worst_fixed_error(&trial, shape));
    for _round in 0..6 {
        if best.1 <= 1e-4 {
            break;
        }
        // Where would a free wrist go at each aperture? Average those wrists (translations
        // arithmetically, rotations by normalised quaternion sum: they are close together).
        let mut t = DVec3::ZERO;
        let mut q = glam::DQuat::from_xyzw(0.0, 0.0, 0.0, 0.0);
        let mut ik = IkSolver::new(&trial);
        for &r in FIT_APERTURES.iter().rev() {
            let tips = targets(shape, r);
            let mut res = ik.solve(&trial, &Pose::IDENTITY, &tips[..n], WristMode::Free);
            for _ in 0..4 {
                res = ik.solve(&trial, &Pose::IDENTITY, &tips[..n], WristMode::Free);
            }
            let w = res.pose.wrist;
            t += w.translation;
            let wq = if w.rotation.dot(trial.wrist_offset.rotation) < 0.0 {
                -w.rotation
            } else {
                w.rotation
            };
            q += wq;
        }
        let k = FIT_APERTURES.len() as f64;
        trial.wrist_offset = Pose::new(q.normalize(), t / k);
        let e = worst_fixed_error(&trial, shape);
        if e < best.1 {
            best = (trial.wrist_offset, e);
        }
    }
    Some(WristFit {
        offset: best.0,
        registration_rms_m: rms,
        worst_tip_error_m: best.1,
    })
}
