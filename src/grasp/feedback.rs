//! Jacobian-transpose haptic feedback (§4.4, eq 11–12): the wrenches on `n` animated
//! fingertips are mapped down to forces on the user's thumb and index by virtual work,
//! `f_u = Jᵀ f`, with `J = [∂h/∂a_p  ∂h/∂b_p]` the Jacobian of the reference mapping `h`
//! (eq 2–7).
//!
//! Why analytic rather than finite differences: this runs every haptic tick (~1 kHz) and must
//! stay well under a microsecond, and finite differences of a frame that can sit near its
//! singularities are noisy exactly where the feedback matters.
//!
//! Input coordinates are `u = (a_x, a_y, a_z, b_x, b_y, b_z)`. For a unit input motion
//! `(∂a, ∂b)`, with `r = |a − b|`, pointing `d` held fixed (it comes from a gimbal or a
//! constant hint, not from the positions):
//! * `∂e1 = (I − e1e1ᵀ)(∂a − ∂b)/r`, `∂e2 = (I − e2e2ᵀ)(∂e1 × d)/|e1 × d|`,
//!   `∂e3 = ∂e1 × e2 + e1 × ∂e2`, and the frame's angular velocity is
//!   `ω = ½ Σ_k e_k × ∂e_k` (exact for an orthonormal frame, since `∂e_k = ω × e_k`).
//!   In closed form `ω = (e1 × δ − cot α · e1 (e2·δ))/r`, `δ = ∂a − ∂b`, `α = ∠(e1, d)`:
//!   the twist about the grasp axis blows up like `cot α` near the singularity, which is why
//!   the tracker holds the frame below `min_axis_angle`.
//! * Every fingertip orientation is `R_g · const` (eq 5 depends on `φ_i` only), so each
//!   fingertip's angular Jacobian is the frame's `ω`.
//! * `∂p_i = (s/2)(∂a + ∂b) + ω × (R_g ℓ_i) + R_g (σ_i ∂r cos φ_i, σ_i ∂r sin φ_i, 0)`, with
//!   `ℓ_i` the eq 5 position and `∂r = ê·(∂a − ∂b)`, `ê = (a − b)/r`.
//!
//! # Held (degenerate) updates
//! `J` is always the derivative of the mapping the tracker *actually applied*:
//! * [`Degeneracy::CoincidentTips`] and [`Degeneracy::PointingAlongAxis`]: the rotation is held,
//!   so it does not respond to the input and `ω = 0`; the translation (`s/2`) and aperture
//!   (`σ_i ∂r`) terms remain, the fingers still open, close and move. When the tips coincide
//!   exactly, `ê` is taken as the held `e1` (the one-sided derivative along the held axis).
//! * [`Degeneracy::NonFinite`]: the whole grasper is frozen, so `J = 0` and no device force is
//!   rendered, which is also the safe response to a faulting device.
//!
//! # One finger (`n = 1`)
//! A one-finger hand's tip is `h = s·b + R(d)·ℓ` ([`super::grasper::GrasperTracker::update_single`],
//! `grasp::shape` "One finger"): `ℓ` is eq 5 at `r = 0` (constant), `R` depends on the pointing
//! `d` only, never on the positions. So `∂h/∂a = 0`, `∂h/∂b = s·I` and `ω = 0`: eq 12 gives
//! `f_a = 0` exactly and `f_b = s·f` (virtual work at workspace scale `s`, as the pinch's net
//! force; `f_b = f` at `s = 1`). A fingertip torque has no lever on a point device and is not
//! rendered.

use glam::{DMat3, DVec3};

use super::grasper::{Degeneracy, FingertipInput, GrasperUpdate};
use super::shape::local_tip;
use super::{HandShape, MAX_FINGERS, Wrench};

/// Number of input coordinates: thumb xyz then index xyz.
pub const INPUT_DIM: usize = 6;

/// `J` of eq 11, stored by columns: column `c` is the derivative with respect to `u_c`,
/// `u = (a_x, a_y, a_z, b_x, b_y, b_z)`. Fixed-size and `Copy`, so the haptic thread never
/// allocates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GraspJacobian {
    /// Fingers in use; `linear[n..]` are zero.
    pub n: usize,
    /// `linear[i][c] = ∂p_i/∂u_c`, world frame (a 3×6 block per finger).
    pub linear: [[DVec3; INPUT_DIM]; MAX_FINGERS],
    /// `angular[c] = ∂ω/∂u_c`: the grasper frame's angular velocity per unit input motion,
    /// shared by every fingertip (a 3×6 block).
    pub angular: [DVec3; INPUT_DIM],
}

impl GraspJacobian {
    /// The Jacobian of a frozen mapping: no input motion moves any fingertip.
    pub fn zero(n: usize) -> Self {
        Self {
            n: n.min(MAX_FINGERS),
            linear: [[DVec3::ZERO; INPUT_DIM]; MAX_FINGERS],
            angular: [DVec3::ZERO; INPUT_DIM],
        }
    }

    fn is_finite(&self) -> bool {
        self.angular.iter().all(|v| v.is_finite())
            && self.linear[..self.n]
                .iter()
                .all(|cols| cols.iter().all(|v| v.is_finite()))
    }
}

/// Eq 11: analytic `J` at the current input. `update` must be what
/// [`super::grasper::GrasperTracker::update`] returned for `input`; its held flag selects the
/// degenerate forms described in the module docs. Allocation-free; any non-finite input or
/// intermediate yields [`GraspJacobian::zero`] rather than NaN.
pub fn jacobian(
    input: &FingertipInput,
    update: &GrasperUpdate,
    shape: &HandShape,
) -> GraspJacobian {
    let n = shape.n.min(MAX_FINGERS);
    let mut j = GraspJacobian::zero(n);
    if update.held == Some(Degeneracy::NonFinite)
        || !input.thumb.is_finite()
        || !input.index.is_finite()
    {
        return j;
    }
    if n == 1 {
        // One finger (module docs): only the index columns move the tip, by s.
        for (k, col) in j.linear[0][3..].iter_mut().enumerate() {
            *col = update.scale * DVec3::AXES[k];
        }
        return if j.is_finite() {
            j
        } else {
            GraspJacobian::zero(n)
        };
    }
    let g = &update.grasper;
    let rot = DMat3::from_quat(g.pose.rotation);
    let (e1, e2, e3) = (rot.x_axis, rot.y_axis, rot.z_axis);
    let half_s = 0.5 * update.scale;

    let diff = input.thumb - input.index;
    let len = diff.length();
    let e_hat = if len > 1e-12 { diff / len } else { e1 };

    // ω per unit motion of a_x, a_y, a_z; the index columns are the negation (δ = ∂a − ∂b).
    let mut omega = [DVec3::ZERO; 3];
    if update.held.is_none() {
        let r = g.aperture;
        let d = g.pointing;
        let c = e1.cross(d).length();
        if r > 0.0 && c > 0.0 {
            for (k, w) in omega.iter_mut().enumerate() {
                let delta = DVec3::AXES[k];
                let de1 = (delta - e1 * e1.dot(delta)) / r;
                let v = de1.cross(d);
                let de2 = (v - e2 * e2.dot(v)) / c;
                let de3 = de1.cross(e2) + e1.cross(de2);
                *w = 0.5 * (e1.cross(de1) + e2.cross(de2) + e3.cross(de3));
            }
        }
    }
    j.angular[..3].copy_from_slice(&omega);
    for (neg, w) in j.angular[3..].iter_mut().zip(&omega) {
        *neg = -*w;
    }

    for (i, f) in shape.fingers().iter().take(n).enumerate() {
        let lever = rot * local_tip(g.aperture, f).translation;
        let (s, c) = f.phi.sin_cos();
        let radial = f.sigma * (c * e1 + s * e2);
        let cols = &mut j.linear[i];
        for k in 0..3 {
            let translate = half_s * DVec3::AXES[k];
            let turn_and_open = omega[k].cross(lever) + e_hat[k] * radial;
            cols[k] = translate + turn_and_open;
            cols[3 + k] = translate - turn_and_open;
        }
    }

    if j.is_finite() {
        j
    } else {
        GraspJacobian::zero(n)
    }
}

/// Eq 12: `f_u = Jᵀ f`, returned as `[f_a (thumb), f_b (index)]`, world frame. `wrenches[i]` is
/// the wrench on animated fingertip `i` (eq 10); torques contribute through the angular block,
/// so twisting a held object is felt as a force couple on the two fingers. Only the first
/// `min(j.n, wrenches.len())` wrenches are used; a non-finite wrench is skipped (one bad
/// contact must not silence or poison the whole feedback), and a non-finite total yields zero.
/// Allocation-free.
pub fn device_forces(j: &GraspJacobian, wrenches: &[Wrench]) -> [DVec3; 2] {
    let mut fu = [0.0; INPUT_DIM];
    let mut torque = DVec3::ZERO;
    for (w, cols) in wrenches.iter().zip(j.linear[..j.n].iter()) {
        if !(w.force.is_finite() && w.torque.is_finite()) {
            continue;
        }
        torque += w.torque;
        for (acc, col) in fu.iter_mut().zip(cols) {
            *acc += w.force.dot(*col);
        }
    }
    for (acc, col) in fu.iter_mut().zip(&j.angular) {
        *acc += torque.dot(*col);
    }
    let out = [
        DVec3::new(fu[0], fu[1], fu[2]),
        DVec3::new(fu[3], fu[4], fu[5]),
    ];
    if out[0].is_finite() && out[1].is_finite() {
        out
    } else {
        [DVec3::ZERO; 2]
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::grasper::{GrasperParams, GrasperTracker};

    /// The ½Σ e_k × ∂e_k evaluation agrees with the closed form in the module docs.
    #[test]
    fn omega_matches_closed_form() {
        let input = FingertipInput {
            thumb: DVec3::new(0.03, -0.01, 0.02),
            index: DVec3::new(-0.02, 0.015, -0.01),
            index_dir: Some(DVec3::new(0.3, -0.4, -1.0)),
        };
        let up = GrasperTracker::new(GrasperParams::default()).update(&input);
        assert_eq!(up.held, None);
        let shape = HandShape::circular(3).unwrap();
        let jac = jacobian(&input, &up, &shape);
        let rot = DMat3::from_quat(up.grasper.pose.rotation);
        let (e1, e2) = (rot.x_axis, rot.y_axis);
        let d = up.grasper.pointing;
        let cot = e1.dot(d) / e1.cross(d).length();
        let r = up.grasper.aperture;
        for k in 0..3 {
            let delta = DVec3::AXES[k];
            let want = (e1.cross(delta) - cot * e1 * e2.dot(delta)) / r;
            assert!((jac.angular[k] - want).length() < 1e-12 * want.length().max(1.0));
            assert_eq!(jac.angular[3 + k], -jac.angular[k]);
        }
    }

    /// One finger: its contact force goes to the index device alone, `f_b = s·f` (`= f` at
    /// unit workspace scale) and the thumb's force is exactly zero, torque or not.
    #[test]
    fn one_finger_force_goes_to_the_index_only() {
        use crate::types::Morphology;
        let shape = Morphology::Finger.default_shape();
        let f = Wrench {
            force: DVec3::new(0.13, 0.71, -0.29),
            torque: DVec3::new(0.01, -0.02, 0.03),
        };
        for (scale, dir) in [(1.0, None), (2.5, Some(DVec3::new(0.2, -0.3, -1.0)))] {
            let mut t = GrasperTracker::new(GrasperParams {
                scale,
                ..Default::default()
            });
            let input = FingertipInput {
                thumb: DVec3::new(0.04, -0.03, 0.01),
                index: DVec3::new(-0.01, 0.02, -0.015),
                index_dir: dir,
            };
            let up = t.update_single(&input);
            let jac = jacobian(&input, &up, &shape);
            let [fa, fb] = device_forces(&jac, &[f]);
            assert_eq!(fa, DVec3::ZERO, "thumb");
            assert!((fb - scale * f.force).length() < 1e-9, "index {fb:?}");
            if scale == 1.0 {
                assert!((fb - f.force).length() < 1e-9);
            }
            // J is the derivative of the tip the pipeline places: a finite difference of
            // s·b + R ℓ agrees, and moving the thumb does not move the tip.
            let tip = |input: &FingertipInput| {
                let mut t = GrasperTracker::new(GrasperParams {
                    scale,
                    ..Default::default()
                });
                let g = t.update_single(input).grasper;
                g.pose
                    .mul_pose(&local_tip(g.aperture, &shape.fingers()[0]))
                    .translation
            };
            let h = 1e-6;
            for k in 0..3 {
                let mut moved = input;
                moved.thumb[k] += h;
                assert_eq!(tip(&moved), tip(&input));
                let mut moved = input;
                moved.index[k] += h;
                let d = (tip(&moved) - tip(&input)) / h;
                assert!((d - jac.linear[0][3 + k]).length() < 1e-6, "{d:?}");
            }
        }
    }

    #[test]
    fn non_finite_gives_zero() {
        let mut t = GrasperTracker::new(GrasperParams::default());
        let input = FingertipInput {
            thumb: DVec3::new(f64::NAN, 0.0, 0.0),
            index: DVec3::ZERO,
            index_dir: None,
        };
        let up = t.update(&input);
        let shape = HandShape::circular(5).unwrap();
        let jac = jacobian(&input, &up, &shape);
        assert_eq!(jac, GraspJacobian::zero(5));
        let w = [Wrench {
            force: DVec3::new(f64::INFINITY, 0.0, 0.0),
            torque: DVec3::ONE,
        }; 5];
        assert_eq!(device_forces(&jac, &w), [DVec3::ZERO; 2]);
    }
}
