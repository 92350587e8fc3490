//! Eq 15: the shaping parameters that reproduce the compliant hand's current shape.

use super::{AdaptError, ShapingSample, context_of};
use crate::grasp::{HandShape, MAX_FINGERS};
use crate::math::Pose;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::f64::consts::{PI, TAU};

/// Cylindrical shaping coordinates (ρ, φ, z) of one fingertip in a sample. There is no σ:
/// the aperture scale is a property of the hand's control mapping, not of the object, so it
/// always comes from the prior θ_d.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FingerSample {
    /// Radius minus the mean radius over all fingers (eq 15), metres. Mean-free so the same
    /// sample applies at any aperture r.
    pub rho: f64,
    /// Angle in the grasp plane from e1, radians, unwrapped to within ±π of the prior's φ.
    pub phi: f64,
    /// Offset along e3, metres.
    pub z: f64,
}

impl FingerSample {
    pub fn is_finite(&self) -> bool {
        self.rho.is_finite() && self.phi.is_finite() && self.z.is_finite()
    }
}

/// ˢθ of eq 15 for a whole hand: `n` fingers, the rest unused (fixed size, like
/// [`HandShape`], so samples are `Copy` and never allocate).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FingerSamples {
    pub n: usize,
    pub fingers: [FingerSample; MAX_FINGERS],
}

impl FingerSamples {
    /// `None` unless 1..=MAX_FINGERS fingers are given.
    pub fn from_fingers(fingers: &[FingerSample]) -> Option<Self> {
        if fingers.is_empty() || fingers.len() > MAX_FINGERS {
            return None;
        }
        let mut out = [FingerSample::default(); MAX_FINGERS];
        out[..fingers.len()].copy_from_slice(fingers);
        Some(Self {
            n: fingers.len(),
            fingers: out,
        })
    }

    pub fn fingers(&self) -> &[FingerSample] {
        &self.fingers[..self.n.min(MAX_FINGERS)]
    }

    /// The sample with the prior's σ filled in, i.e. a full θ usable by eq 5.
    pub fn to_hand_shape(&self, prior: &HandShape) -> HandShape {
        let mut out = *prior;
        for (o, s) in out.fingers_mut().iter_mut().zip(self.fingers()) {
            o.rho = s.rho;
            o.phi = s.phi;
            o.z = s.z;
        }
        out
    }
}

/// Below this radius (metres) a fingertip's angle φ is numerically meaningless.
const MIN_RADIUS: f64 = 1e-9;

/// Shaping parameters ˢθ that match the compliant fingertips `compliant_tips` (world frame)
/// of a hand whose abstract grasper is at `grasper` (eq 15).
///
/// Each tip is expressed in the grasper frame g and converted to cylindrical coordinates
/// about e3; the mean radius is subtracted so the sample encodes shape, not aperture (the
/// user's aperture r is added back by eq 5). φ is unwrapped to within ±π of the prior's φ_i
/// because the GPR regresses the residual θ_s − θ_d, and a 2π jump there would read as a
/// huge shape change.
///
/// Errors: a tip count different from `prior.n`, non-finite input, or a tip on the grasp
/// axis (its φ would be arbitrary).
pub fn sample_from_compliant(
    grasper: &Pose,
    compliant_tips: &[DVec3],
    prior: &HandShape,
) -> Result<FingerSamples, AdaptError> {
    let n = prior.n;
    if n == 0 || n > MAX_FINGERS || compliant_tips.len() != n {
        return Err(AdaptError::FingerCount {
            expected: n,
            got: compliant_tips.len(),
        });
    }
    if !grasper.is_finite() {
        return Err(AdaptError::NonFinite {
            what: "grasper pose",
        });
    }
    if !prior.fingers().iter().all(|f| f.phi.is_finite()) {
        return Err(AdaptError::NonFinite {
            what: "prior grasp angle",
        });
    }
    let mut out = [FingerSample::default(); MAX_FINGERS];
    let mut sum_rho = 0.0;
    for (i, (tip, o)) in compliant_tips.iter().zip(out.iter_mut()).enumerate() {
        if !tip.is_finite() {
            return Err(AdaptError::NonFinite {
                what: "fingertip position",
            });
        }
        let p = grasper.inverse_transform_point(*tip);
        let rho = p.x.hypot(p.y);
        // `rho` is finite here (finite pose and tip), so this also covers rho == 0.
        if rho <= MIN_RADIUS {
            return Err(AdaptError::TipOnAxis { finger: i, rho });
        }
        let phi_ref = prior.fingers[i].phi;
        let phi = phi_ref + wrap_pi(p.y.atan2(p.x) - phi_ref);
        *o = FingerSample { rho, phi, z: p.z };
        sum_rho += rho;
    }
    let mean = sum_rho / n as f64;
    for o in &mut out[..n] {
        o.rho -= mean;
    }
    Ok(FingerSamples { n, fingers: out })
}

/// Eq 14 + eq 15 in one step: the sample to add to the set of the object at `object`.
pub fn take_sample(
    object: &Pose,
    grasper: &Pose,
    compliant_tips: &[DVec3],
    prior: &HandShape,
) -> Result<ShapingSample, AdaptError> {
    if !object.is_finite() {
        return Err(AdaptError::NonFinite {
            what: "object pose",
        });
    }
    let fingers = sample_from_compliant(grasper, compliant_tips, prior)?;
    let context = context_of(object, grasper);
    if !context.is_finite() {
        return Err(AdaptError::NonFinite { what: "context" });
    }
    Ok(ShapingSample { context, fingers })
}

/// Maps an angle to [−π, π).
#[inline]
fn wrap_pi(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::FingerShape;
    use glam::DQuat;
    use proptest::prelude::*;

    /// Reference fingertip positions of eq 5 + 7 for shape θ at aperture r.
    fn tips_from_theta(g: &Pose, theta: &HandShape, r: f64) -> Vec<DVec3> {
        theta
            .fingers()
            .iter()
            .map(|f| {
                let rad = f.sigma * r + f.rho;
                g.transform_point(DVec3::new(rad * f.phi.cos(), rad * f.phi.sin(), f.z))
            })
            .collect()
    }

    fn five_finger_prior() -> HandShape {
        let f = |sigma, rho, phi, z| FingerShape { sigma, rho, phi, z };
        HandShape::from_fingers(&[
            f(0.5, 0.01, 0.0, 0.0),
            f(0.5, 0.012, 2.6, 0.02),
            f(0.5, 0.011, 3.0, 0.0),
            f(0.5, 0.010, -3.0, -0.015),
            f(0.5, 0.008, -2.5, -0.03),
        ])
        .expect("5 fingers")
    }

    #[test]
    fn round_trips_eq5_tips() {
        let prior = five_finger_prior();
        let g = Pose::new(
            DQuat::from_euler(glam::EulerRot::ZYX, 0.4, -0.3, 1.2),
            DVec3::new(0.2, 0.1, -0.4),
        );
        let r = 0.06;
        let tips = tips_from_theta(&g, &prior, r);
        let s = sample_from_compliant(&g, &tips, &prior).expect("valid");
        let radii: Vec<f64> = prior
            .fingers()
            .iter()
            .map(|f| f.sigma * r + f.rho)
            .collect();
        let mean = radii.iter().sum::<f64>() / radii.len() as f64;
        for ((got, want), rad) in s.fingers().iter().zip(prior.fingers()).zip(&radii) {
            assert!((got.rho - (rad - mean)).abs() < 1e-12, "{got:?}");
            assert!((got.phi - want.phi).abs() < 1e-12, "{got:?} {want:?}");
            assert!((got.z - want.z).abs() < 1e-12);
        }
        let mean_rho: f64 = s.fingers().iter().map(|f| f.rho).sum::<f64>() / 5.0;
        assert!(mean_rho.abs() < 1e-15);
    }

    #[test]
    fn phi_unwraps_towards_prior() {
        // Prior says φ = 3.0; the tip at atan2 = -3.1 is really at 2π - 3.1 ≈ 3.18.
        let mut prior = five_finger_prior();
        prior.fingers[0].phi = 3.0;
        let g = Pose::IDENTITY;
        let mut tips = tips_from_theta(&g, &prior, 0.05);
        tips[0] = DVec3::new(0.03 * (-3.1f64).cos(), 0.03 * (-3.1f64).sin(), 0.0);
        let s = sample_from_compliant(&g, &tips, &prior).expect("valid");
        assert!((s.fingers[0].phi - (TAU - 3.1)).abs() < 1e-12);
        // A prior angle far outside [-π, π] still attracts the sample.
        prior.fingers[0].phi = 3.0 + 2.0 * TAU;
        let s = sample_from_compliant(&g, &tips, &prior).expect("valid");
        assert!((s.fingers[0].phi - (TAU - 3.1 + 2.0 * TAU)).abs() < 1e-9);
    }

    #[test]
    fn rejects_axis_tip_nan_and_wrong_count() {
        let prior = five_finger_prior();
        let g = Pose::IDENTITY;
        let mut tips = tips_from_theta(&g, &prior, 0.05);
        assert!(matches!(
            sample_from_compliant(&g, &tips[..4], &prior),
            Err(AdaptError::FingerCount {
                expected: 5,
                got: 4
            })
        ));
        tips[2] = DVec3::new(0.0, 0.0, 0.01);
        assert!(matches!(
            sample_from_compliant(&g, &tips, &prior),
            Err(AdaptError::TipOnAxis { finger: 2, .. })
        ));
        tips[2] = DVec3::new(f64::NAN, 0.01, 0.0);
        assert!(matches!(
            sample_from_compliant(&g, &tips, &prior),
            Err(AdaptError::NonFinite { .. })
        ));
        let bad_pose = Pose::from_translation(DVec3::splat(f64::INFINITY));
        let tips = tips_from_theta(&g, &prior, 0.05);
        assert!(sample_from_compliant(&bad_pose, &tips, &prior).is_err());
    }

    #[test]
    fn take_sample_pairs_context() {
        let prior = five_finger_prior();
        let object = Pose::new(DQuat::from_rotation_y(0.3), DVec3::new(0.5, 0.0, 0.0));
        let g = Pose::new(DQuat::from_rotation_z(0.2), DVec3::new(0.52, 0.01, 0.0));
        let tips = tips_from_theta(&g, &prior, 0.04);
        let s = take_sample(&object, &g, &tips, &prior).expect("valid");
        assert!((s.context - object.inverse_transform_point(g.translation)).length() < 1e-15);
        assert_eq!(s.fingers.n, 5);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn round_trip_random_theta(
            phis in proptest::collection::vec(-3.1f64..3.1, 3..=MAX_FINGERS),
            rho0 in 0.0f64..0.02,
            r in 0.02f64..0.1,
            zs in -0.03f64..0.03,
            yaw in -3.0f64..3.0,
        ) {
            let fingers: Vec<FingerShape> = phis.iter().enumerate().map(|(i, &phi)| FingerShape {
                sigma: 0.5, rho: rho0 + 0.001 * i as f64, phi, z: zs * i as f64 / 3.0,
            }).collect();
            let prior = HandShape::from_fingers(&fingers).expect("count in range");
            let g = Pose::new(DQuat::from_rotation_x(yaw), DVec3::new(0.1, 0.2, 0.3));
            let tips = tips_from_theta(&g, &prior, r);
            let s = sample_from_compliant(&g, &tips, &prior).expect("valid");
            let mean = prior.fingers().iter().map(|f| f.sigma * r + f.rho).sum::<f64>() / prior.n as f64;
            for (got, want) in s.fingers().iter().zip(prior.fingers()) {
                prop_assert!((got.rho - (want.sigma * r + want.rho - mean)).abs() < 1e-12);
                prop_assert!((got.phi - want.phi).abs() < 1e-9);
                prop_assert!((got.z - want.z).abs() < 1e-12);
            }
        }
    }
}
