//! Contact-onset balancing of a sample's ρ (eq 15's purpose: a preshape whose fingertips meet
//! the surface together).
//!
//! Why not the hold's ρ: eq 15 reads ρ off the compliant hand in the hold, where every pad
//! already sits on the surface. On a solid of revolution that is a circle (ρ ≈ 0 after
//! [`super::SampleGate`]'s re-centring) whatever made the fingers arrive one after another,
//! so the hold cannot say what to change. What does arrive late is measured at the closing:
//! at the first touch of the object, finger i still has a radial gap g_i to close, which it
//! covers before its own first touch. Measured (Task 4, simulated participant, hourglass):
//! the participant's hand centre still sits ~0.15 mm off the object's axis when it closes
//! (the end of its reach), and the balanced φ spread the fingers all around the circle, where
//! such an offset reaches every finger; the thumb's learnt z (~2 mm below the others on the
//! concave waist, whose radius is 0.07 mm larger there) adds to it. Adapted trials then met
//! the surface 4.7 ms apart vs θ_d's 3.8 ms.
//!
//! The step, like φ's force balance ([`super::balance`]): θ at the first touch (the frozen
//! preshape, `PipelineConfig::preshape`) had ρ_i; the sample's ρ_i becomes
//! ρ_i − gain·(g_i − ḡ) (a late finger is moved in by its gap, mean-free), so over grasps ρ
//! converges to the shape that meets the surface together for the way this user approaches.

use super::ShapingSample;
use crate::grasp::{HandShape, MAX_FINGERS};
use crate::types::TickRecord;

/// Step parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OnsetParams {
    /// Fraction of the measured gap corrected per grasp (damping across grasps).
    pub gain: f64,
    /// Largest change of one finger's ρ per grasp, m (a first touch that was a graze of
    /// another part gives a nonsense gap).
    pub max_step_m: f64,
    /// First touches further apart than this are not one closing, s.
    pub max_spread_s: f64,
}

impl Default for OnsetParams {
    fn default() -> Self {
        Self {
            gain: 0.8,
            max_step_m: 0.002,
            max_spread_s: 0.5,
        }
    }
}

/// The first closing on `object` in `records`: θ at the first touch and each finger's radial
/// gap g_i (m) at that tick, i.e. how far its reference tip still travelled toward the grasp
/// axis before its own first touch. `None` when a finger never touched or the touches are
/// more than `max_spread_s` apart.
pub fn onset_gaps(
    records: &[TickRecord],
    object: usize,
    p: &OnsetParams,
) -> Option<(HandShape, [f64; MAX_FINGERS])> {
    let n = records.first()?.output.n.min(MAX_FINGERS);
    // Radial distance of finger i's reference tip from the grasp axis at record r.
    let radial = |r: &TickRecord, i: usize| {
        let q = r
            .output
            .grasper
            .pose
            .inverse_transform_point(r.output.reference[i].translation);
        q.x.hypot(q.y)
    };
    let mut first: [Option<usize>; MAX_FINGERS] = [None; MAX_FINGERS];
    for (t, r) in records.iter().enumerate() {
        for (i, f) in first[..n].iter_mut().enumerate() {
            if f.is_none() && r.output.contacts[i].is_some_and(|c| c.object == object) {
                *f = Some(t);
            }
        }
        if first[..n].iter().all(Option::is_some) {
            break;
        }
    }
    let ticks: Vec<usize> = first[..n].iter().copied().collect::<Option<_>>()?;
    let t0 = *ticks.iter().min()?;
    let t1 = *ticks.iter().max()?;
    if records[t1].time_s - records[t0].time_s > p.max_spread_s {
        return None;
    }
    let mut gaps = [0.0; MAX_FINGERS];
    for (i, (&t, g)) in ticks.iter().zip(gaps.iter_mut()).enumerate() {
        *g = (radial(&records[t0], i) - radial(&records[t], i)).max(0.0);
    }
    gaps[..n]
        .iter()
        .all(|g| g.is_finite())
        .then_some((records[t0].output.theta, gaps))
}

/// `sample` with its ρ replaced by the first-touch θ's ρ corrected by the onset gaps
/// ([`onset_gaps`]), mean-free like eq 15's ρ.
pub fn onset_balanced(
    sample: &ShapingSample,
    at_touch: &HandShape,
    gaps: &[f64; MAX_FINGERS],
    p: &OnsetParams,
) -> ShapingSample {
    let mut s = *sample;
    let n = s.fingers.n.min(at_touch.n);
    if n < 2 {
        return s;
    }
    let mean_gap = gaps[..n].iter().sum::<f64>() / n as f64;
    let mut rho = [0.0; MAX_FINGERS];
    for i in 0..n {
        let step = (p.gain * (gaps[i] - mean_gap)).clamp(-p.max_step_m, p.max_step_m);
        rho[i] = at_touch.fingers[i].rho - step;
    }
    let mean = rho[..n].iter().sum::<f64>() / n as f64;
    for (f, r) in s.fingers.fingers[..n].iter_mut().zip(rho) {
        f.rho = r - mean;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::adapt::{FingerSample, FingerSamples};
    use glam::DVec3;

    fn sample(n: usize) -> ShapingSample {
        ShapingSample {
            context: DVec3::ZERO,
            fingers: FingerSamples {
                n,
                fingers: [FingerSample {
                    rho: 0.0,
                    phi: 0.0,
                    z: 0.0,
                }; MAX_FINGERS],
            },
        }
    }

    /// A closing at unit speed onto a circle from a centre offset by `d` along x: finger i at
    /// angle φ_i with ρ_i touches when its tip radius meets R − d·cos φ_i. Iterating the step
    /// from θ's ρ drives the onset gaps to zero.
    #[test]
    fn repeated_steps_make_the_fingers_meet_together() {
        let mut shape = crate::types::Morphology::Human.default_shape();
        let n = shape.n;
        let d = 0.0002;
        let gaps_of = |s: &HandShape| {
            // Touch when σ r + ρ_i = R − d cos φ_i: the gap from the first touch is
            // (R_i-difference) in radial travel; σ is common to the comparison.
            let reach: Vec<f64> = s
                .fingers()
                .iter()
                .map(|f| f.rho + d * f.phi.cos())
                .collect();
            let lo = reach.iter().copied().fold(f64::INFINITY, f64::min);
            let mut g = [0.0; MAX_FINGERS];
            for (g, r) in g.iter_mut().zip(&reach) {
                *g = r - lo;
            }
            g
        };
        let spread = |g: &[f64; MAX_FINGERS]| g[..n].iter().copied().fold(0.0, f64::max);
        let g0 = gaps_of(&shape);
        assert!(spread(&g0) > 1e-4, "{g0:?}");
        for _ in 0..10 {
            let g = gaps_of(&shape);
            let s = onset_balanced(&sample(n), &shape, &g, &OnsetParams::default());
            for (f, sf) in shape.fingers[..n].iter_mut().zip(s.fingers.fingers()) {
                f.rho = sf.rho;
            }
        }
        let g = gaps_of(&shape);
        assert!(spread(&g) < 0.01 * spread(&g0), "{g0:?} → {g:?}");
        // ρ stays mean-free.
        assert!(shape.fingers().iter().map(|f| f.rho).sum::<f64>().abs() < 1e-12);
    }

    #[test]
    fn equal_gaps_keep_the_touch_shape() {
        let mut shape = crate::types::Morphology::Human.default_shape();
        for (i, f) in shape.fingers[..shape.n].iter_mut().enumerate() {
            f.rho = 1e-4 * (i as f64 - 2.0);
        }
        let g = [3e-4; MAX_FINGERS];
        let s = onset_balanced(&sample(shape.n), &shape, &g, &OnsetParams::default());
        for (a, b) in s.fingers.fingers().iter().zip(shape.fingers()) {
            assert!((a.rho - b.rho).abs() < 1e-15);
        }
    }
}
