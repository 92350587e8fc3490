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

use std::f64::consts::{PI, TAU};
use std::str::FromStr;

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::grasper::Grasper;
use super::{FingerShape, HandShape, MAX_FINGERS};
use crate::math::Pose;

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

impl HandShape {
    /// Default circular grasp θ_d (§4.1) with `n` fingers, `2 ≤ n ≤ MAX_FINGERS`: thumb at
    /// `φ = 0`, the others evenly spaced at `φ_k = 2π − 2πk/n` (index first, see the module docs
    /// for the order), `σ = ½` so the fingertip circle's diameter equals the input aperture and
    /// the thumb and opposing tips sit where the user's fingers are; `ρ = z = 0`. `None` otherwise.
    pub fn circular(n: usize) -> Option<Self> {
        if !(2..=MAX_FINGERS).contains(&n) {
            return None;
        }
        let mut fingers = [FingerShape::default(); MAX_FINGERS];
        for (k, f) in fingers.iter_mut().take(n).enumerate() {
            *f = FingerShape {
                sigma: 0.5,
                rho: 0.0,
                phi: if k == 0 {
                    0.0
                } else {
                    TAU - TAU * k as f64 / n as f64
                },
                z: 0.0,
            };
        }
        Some(Self { n, fingers })
    }
}

/// Animated hand morphologies with a default grasp shape each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Morphology {
    /// Five-fingered anthropomorphic (right) hand.
    Human,
    /// Three evenly spaced fingers.
    Tripod,
    /// One thumb opposing two close fingers.
    Claw,
    /// Two opposing fingers, a plain pinch.
    Pinch,
}

/// Half-spread of the human four-finger arc around `φ = π`, inner and outer pairs (radians).
/// ≈0.5 rad between neighbouring fingertips: about a fingertip width apart on a 4–8 cm grasp.
const HUMAN_INNER: f64 = 0.25;
const HUMAN_OUTER: f64 = 0.75;
/// Half-spread of the claw's two opposing fingers around `φ = π`.
const CLAW_SPREAD: f64 = 0.5;

impl Morphology {
    pub const ALL: [Morphology; 4] = [
        Morphology::Human,
        Morphology::Tripod,
        Morphology::Claw,
        Morphology::Pinch,
    ];

    pub fn fingers(self) -> usize {
        self.finger_names().len()
    }

    pub fn name(self) -> &'static str {
        match self {
            Morphology::Human => "human",
            Morphology::Tripod => "tripod",
            Morphology::Claw => "claw",
            Morphology::Pinch => "pinch",
        }
    }

    /// Finger names in shape order (index `i` here is finger `i` of [`Self::default_shape`]).
    pub fn finger_names(self) -> &'static [&'static str] {
        match self {
            Morphology::Human => &["thumb", "index", "middle", "ring", "little"],
            Morphology::Tripod | Morphology::Claw => &["thumb", "index", "middle"],
            Morphology::Pinch => &["thumb", "index"],
        }
    }

    /// Default θ_d for the morphology (σ = ½, ρ = z = 0 throughout, thumb at φ = 0):
    /// * human: index, middle, ring, little at `π + 0.75, π + 0.25, π − 0.25, π − 0.75`: an
    ///   arc opposite the thumb, centred on the index input (φ = π), ≈0.5 rad apart;
    /// * tripod: `0, 4π/3, 2π/3` (= [`HandShape::circular`]`(3)`);
    /// * claw: `0, π + 0.5, π − 0.5`, one opposing two;
    /// * pinch: `0, π` (= `circular(2)`), the two tips exactly on the user's fingertips.
    pub fn default_shape(self) -> HandShape {
        let phis: &[f64] = match self {
            Morphology::Human => &[
                0.0,
                PI + HUMAN_OUTER,
                PI + HUMAN_INNER,
                PI - HUMAN_INNER,
                PI - HUMAN_OUTER,
            ],
            // Same arithmetic as `circular(3)`, so the two agree bit for bit.
            Morphology::Tripod => &[0.0, TAU - TAU / 3.0, TAU - TAU * 2.0 / 3.0],
            Morphology::Claw => &[0.0, PI + CLAW_SPREAD, PI - CLAW_SPREAD],
            Morphology::Pinch => &[0.0, PI],
        };
        let mut fingers = [FingerShape::default(); MAX_FINGERS];
        for (f, &phi) in fingers.iter_mut().zip(phis) {
            *f = FingerShape {
                sigma: 0.5,
                rho: 0.0,
                phi,
                z: 0.0,
            };
        }
        HandShape {
            n: phis.len(),
            fingers,
        }
    }
}

impl std::fmt::Display for Morphology {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A morphology name that is none of human, tripod, claw, pinch.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown morphology {0:?} (expected human, tripod, claw or pinch)")]
pub struct UnknownMorphology(pub String);

impl FromStr for Morphology {
    type Err = UnknownMorphology;

    /// Case-insensitive, surrounding whitespace ignored.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(t))
            .ok_or_else(|| UnknownMorphology(s.to_owned()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DMat3;
    use proptest::prelude::*;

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
            assert_eq!(m.finger_names()[0], "thumb");
            assert_eq!(s.fingers()[0].phi, 0.0);
            assert_eq!(m.name().parse::<Morphology>(), Ok(m));
            assert_eq!(m.name().to_uppercase().parse::<Morphology>(), Ok(m));
            assert_eq!(m.to_string(), m.name());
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
