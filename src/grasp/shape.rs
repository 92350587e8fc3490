//! Reference fingertips (§4.1, eq 5–7): the fingers are arrayed inside the grasper frame `g`
//! by the shaping parameters θ, so the user steers one frame and one aperture while the hand
//! keeps a plausible shape.
//!
//! # Fingertip local frame (other modules rely on this)
//! For finger `i` at angle `φ_i` in the grasp plane, expressed in `g`:
//! * local **+Z** = pad normal, pointing from the fingertip toward the grasp axis:
//!   `−(cos φ_i, sin φ_i, 0)`. With `z_i = 0` it points at the grasp centre; with `z_i ≠ 0` it
//!   points at the `e3` line through the centre (eq 5 gives no tilt). It follows `φ_i`, not the
//!   sign of the radius, so a fingertip pushed through the centre (`σ_i r + ρ_i < 0`) keeps its
//!   orientation continuous and faces outward.
//! * local **+Y** = toward the knuckles = `+e3` of `g` (against the pointing direction).
//! * local **X** = Y × Z.
//!
//! The rotation is `R_z(φ_i) · M` with `M = [X Y Z] = [(0,−1,0) (0,0,1) (−1,0,0)]`, so eq 5's
//! `gR` depends on `φ_i` only and every fingertip turns rigidly with the grasper: that is why
//! the feedback Jacobian can share one angular block across fingers.
//!
//! # Finger order and handedness
//! Finger 0 is always the thumb at `φ = 0`, i.e. on the `+e1` (thumb input) side. The remaining
//! fingers run from index to little finger in the direction of *decreasing* `φ` (from `−e2`
//! toward `+e2` through `φ = π`), which is the right-hand arrangement: e.g. grasping from above
//! with fingers down (`d = −Y`) and the thumb toward the user (`e1 = +Z`), `e2 = +X` is the
//! little-finger side of a right hand. Mirror to a left hand by negating every `φ`.
//!
//! # One finger (`n = 1`, [`Morphology::Finger`])
//! Eq 4–5 need two fingertips: `e1 = (a − b)/r` is the line between them and `r` their distance.
//! With one animated finger (§6.2 Task 2: "using a single animated fingertip") both lose their
//! meaning, and the frame degenerates as follows
//! ([`super::grasper::GrasperTracker::update_single`]):
//! * origin `s·b` (the scaled index), not eq 4's scaled midpoint `s(a + b)/2`: a tip on the
//!   midpoint would move with the thumb too, so by eq 12 the thumb would feel half of every
//!   contact the index makes (`∂h/∂a = s/2`), while a person touches with the index alone.
//!   On the index, `∂h/∂a = 0` and the thumb device renders exactly nothing
//!   ([`super::feedback`], "One finger"). The index, not the thumb, because it carries the
//!   gimbal that reports the pointing `d` (eq 4's `b e1`), and it is the finger people touch with;
//! * `e1` fixed to world down ([`super::grasper::SINGLE_FINGER_AXIS`]) in place of the missing
//!   grasp axis, so the pad of the finger at `φ = π` faces down, as when pressing a surface;
//!   `e2`, `e3` follow from `d` as in eq 4;
//! * `r = 0`: no aperture, so eq 5 leaves `(ρ cos φ, ρ sin φ, z)`, a fixed offset from the index
//!   (θ_d has `σ = ρ = z = 0`, the tip on the index itself). Nothing depends on the thumb.

use glam::{DQuat, DVec3};

use super::FingerShape;
use super::HandShape;
use super::grasper::Grasper;
use crate::math::Pose;
pub use crate::types::{Morphology, UnknownMorphology};

/// `M` of the module docs as a quaternion: 120° about (1, −1, −1)/√3.
const PAD_FRAME: DQuat = DQuat::from_xyzw(0.5, -0.5, -0.5, 0.5);

/// Eq 5: fingertip pose `gE_i` in the grasper frame for aperture `r`. The radius `σ_i r + ρ_i`
/// lets all fingers open and close together with the user's pinch (σ_i) around a fixed size
/// (ρ_i); the orientation (module docs) turns the pad toward the grasp.
#[inline]
pub fn local_tip(aperture: f64, f: &FingerShape) -> Pose {
    let radius = f.sigma * aperture + f.rho;
    let (s, c) = f.phi.sin_cos();
    Pose {
        rotation: DQuat::from_rotation_z(f.phi) * PAD_FRAME,
        translation: DVec3::new(radius * c, radius * s, f.z),
    }
}

/// Eq 7: world-frame reference fingertips `wE_i = wE_g · gE_i` for the first
/// `min(shape.n, out.len())` fingers; the rest of `out` is left untouched. Allocation-free.
pub fn reference_tips(grasper: &Grasper, shape: &HandShape, out: &mut [Pose]) {
    for (o, f) in out.iter_mut().zip(shape.fingers().iter()) {
        *o = grasper.pose.mul_pose(&local_tip(grasper.aperture, f));
    }
}

#[cfg(test)]
mod tests {
    use super::super::MAX_FINGERS;
    use super::*;
    use glam::DMat3;
    use proptest::prelude::*;
    use std::f64::consts::{PI, TAU};

    #[test]
    fn pad_frame_constant_matches_its_matrix() {
        let m = DMat3::from_cols(
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
            DVec3::new(-1.0, 0.0, 0.0),
        );
        let q = DQuat::from_mat3(&m);
        assert!(q.angle_between(PAD_FRAME) < 1e-12, "{q:?}");
        assert!((PAD_FRAME.length() - 1.0).abs() < 1e-15);
    }

    proptest! {
        /// Eq 5 position and the documented pad frame, for any θ_i and aperture.
        #[test]
        fn local_tip_matches_eq5_and_pad_convention(
            r in 0.0..0.2f64, sigma in -1.0..2.0f64, rho in -0.05..0.05f64,
            phi in -7.0..7.0f64, z in -0.05..0.05f64,
        ) {
            let f = FingerShape { sigma, rho, phi, z };
            let t = local_tip(r, &f);
            let rad = sigma * r + rho;
            let want = DVec3::new(rad * phi.cos(), rad * phi.sin(), z);
            prop_assert!((t.translation - want).length() < 1e-15);
            let inward = -DVec3::new(phi.cos(), phi.sin(), 0.0);
            let zl = t.rotation * DVec3::Z;
            let yl = t.rotation * DVec3::Y;
            let xl = t.rotation * DVec3::X;
            prop_assert!((zl - inward).length() < 1e-14, "pad normal {zl:?} vs {inward:?}");
            prop_assert!((zl.dot(inward).abs() - 1.0).abs() < 1e-14);
            prop_assert!((yl - DVec3::Z).length() < 1e-14, "knuckles {yl:?}");
            prop_assert!((xl - yl.cross(zl)).length() < 1e-14);
            // The pad normal points from the tip toward the grasp axis (the e3 line).
            if rad > 1e-6 {
                let to_axis = DVec3::new(-t.translation.x, -t.translation.y, 0.0).normalize();
                prop_assert!(zl.dot(to_axis) > 1.0 - 1e-12);
            }
        }
    }

    /// Eq 7 in the world: tips on the circle of radius r/2 around g_p in the grasp plane,
    /// pads facing g_p, and a short `out` only fills what fits.
    #[test]
    fn reference_tips_compose_grasper_and_local_frames() {
        use crate::grasp::grasper::{FingertipInput, GrasperParams, GrasperTracker};
        let up = GrasperTracker::new(GrasperParams::default()).update(&FingertipInput {
            thumb: DVec3::new(0.03, -0.01, 0.02),
            index: DVec3::new(-0.02, 0.015, -0.01),
            index_dir: Some(DVec3::new(0.3, -0.4, -1.0)),
        });
        let g = up.grasper;
        let shape = Morphology::Human.default_shape();
        let mut out = [Pose::IDENTITY; MAX_FINGERS];
        reference_tips(&g, &shape, &mut out);
        let e3 = g.pose.rotation * DVec3::Z;
        for (k, tip) in out.iter().take(shape.n).enumerate() {
            let rel = tip.translation - g.pose.translation;
            assert!(
                (rel.length() - 0.5 * g.aperture).abs() < 1e-15,
                "finger {k}"
            );
            assert!(rel.dot(e3).abs() < 1e-15);
            let pad = tip.rotation * DVec3::Z;
            assert!((pad + rel.normalize()).length() < 1e-12, "finger {k}");
            assert!((tip.rotation * DVec3::Y - e3).length() < 1e-12);
        }
        // The thumb sits on the +e1 (thumb input) side of the grasp centre.
        let thumb_dir = g.pose.rotation * DVec3::X;
        assert!(
            ((out[0].translation - g.pose.translation).normalize() - thumb_dir).length() < 1e-12
        );
        let mut short = [Pose::IDENTITY; 2];
        reference_tips(&g, &shape, &mut short);
        assert_eq!(short[..], out[..2]);
        let mut untouched = [Pose::IDENTITY; MAX_FINGERS];
        reference_tips(&g, &Morphology::Pinch.default_shape(), &mut untouched);
        assert!(untouched[2..].iter().all(|p| *p == Pose::IDENTITY));
    }

    #[test]
    fn circular_shapes_lie_on_the_aperture_circle() {
        let r = 0.07;
        for n in 2..=MAX_FINGERS {
            let s = HandShape::circular(n).expect("n in range");
            assert_eq!(s.n, n);
            assert_eq!(s.fingers()[0].phi, 0.0);
            let mut phis: Vec<f64> = Vec::new();
            for f in s.fingers() {
                let p = local_tip(r, f).translation;
                assert!((p.length() - 0.5 * r).abs() < 1e-15, "n={n} {p:?}");
                assert_eq!(p.z, 0.0);
                phis.push(f.phi);
            }
            // Thumb on the +e1 side, evenly spaced by 2π/n.
            assert!(
                (local_tip(r, &s.fingers()[0]).translation - DVec3::new(0.5 * r, 0.0, 0.0))
                    .length()
                    < 1e-15
            );
            phis.sort_by(f64::total_cmp);
            for w in phis.windows(2) {
                assert!(
                    (w[1] - w[0] - TAU / n as f64).abs() < 1e-12,
                    "n={n} {phis:?}"
                );
            }
            // Diameter equals the aperture for every opposing pair (even n).
            if n % 2 == 0 {
                let a = local_tip(r, &s.fingers()[0]).translation;
                let b = local_tip(r, &s.fingers()[n / 2]).translation;
                assert!(((a - b).length() - r).abs() < 1e-15);
            }
        }
        for n in [0, 1, 7, 100] {
            assert!(HandShape::circular(n).is_none());
        }
    }

    #[test]
    fn morphologies_have_documented_shapes() {
        for m in Morphology::ALL {
            let s = m.default_shape();
            assert_eq!(s.n, m.fingers());
            assert_eq!(m.finger_names().len(), s.n);
            assert_eq!(m.name().parse::<Morphology>(), Ok(m));
            assert_eq!(m.name().to_uppercase().parse::<Morphology>(), Ok(m));
            assert_eq!(m.to_string(), m.name());
            if m == Morphology::Finger {
                // The pinch's index alone, with no aperture to follow.
                assert_eq!(m.finger_names(), ["index"]);
                let f = s.fingers()[0];
                assert_eq!((s.n, f.sigma, f.rho, f.phi, f.z), (1, 0.0, 0.0, PI, 0.0));
                assert_eq!(f.phi, Morphology::Pinch.default_shape().fingers()[1].phi);
                continue;
            }
            assert_eq!(m.finger_names()[0], "thumb");
            assert_eq!(s.fingers()[0].phi, 0.0);
            for f in s.fingers() {
                assert_eq!((f.sigma, f.rho, f.z), (0.5, 0.0, 0.0));
            }
            // Index on the −e2 side, per the module's right-hand convention (a pinch's index
            // sits exactly opposite the thumb, on neither side).
            if s.n > 2 {
                assert!(s.fingers()[1].phi.sin() < 0.0, "{m}");
            }
        }
        assert_eq!(
            Morphology::Tripod.default_shape(),
            HandShape::circular(3).unwrap()
        );
        assert_eq!(
            Morphology::Pinch.default_shape(),
            HandShape::circular(2).unwrap()
        );
        assert_eq!(Morphology::Human.fingers(), 5);
        assert!("hand".parse::<Morphology>().is_err());
    }
}
