//! Adaptive grasp shaping, §5 of the paper (eq 13–18).
//!
//! While the user holds an object, the shape the compliant fingertips actually take is
//! recorded as a sample θ_s paired with a context c_s (eq 13–15). Later, at every control
//! step, Gaussian-process regression over those samples (eq 16–18) moves the shaping
//! parameters θ away from the default grasp θ_d when the grasper is near places where samples
//! were taken, so the hand preshapes to the local surface instead of relying on finger
//! compliance alone.
//!
//! | eq | where |
//! |---|---|
//! | 13 sample set S | [`SampleSet`], file format in `docs/formats/shaping-samples.md` (pure encoding here, the file I/O in `take::samples_file`) |
//! | 14 context c = ᵒp | [`context_of`] |
//! | 15 shaping parameters of a compliant hand | [`sample_from_compliant`] |
//! | 16 squared-exponential kernel | [`Hyper`], [`Gpr`] |
//! | 17–18 GPR with prior mean θ_d | [`Gpr::predict`], [`Gpr::predict_with_variance`] |
//! | §7 "hyperparameters set manually" | [`fit_hyperparameters`] (run off the frame thread by `app::live::shaping`) |
//!
//! | §5.1 "only good grasps" | [`SampleGate`], [`best_sample`]: stable, quasi-static, settled, all-in-contact, stuck stretches → one quality-weighted sample |
//! | §5.1 "minimise the difference in grip forces" | [`balanced`]: each grasp's measured imbalance turns its sample's φ toward equal forces |
//! | eq 15's purpose, fingers meeting the surface together | [`onset_balanced`]: each grasp's first-touch gaps correct the preshape's ρ |
//! | §8 continuous self-sampling | [`SampleLibrary`]: merge near-duplicates, age/forget, per-target ML fit, [`Gpr::from_weighted`] |
//! | §5 preshaping | `PipelineConfig::preshape`: θ freezes at the first touch of the adapting object |
//!
//! # How a protocol uses it (Task 4, `graspxr study run --task 4`)
//! ```text
//! let lib = match samples_file {                       // --samples FILE
//!     Some(p) => app::demo::load_library(p, &object_name, hand, &scene)?,
//!     None => SampleLibrary::new(object_name, hand.name(), scene.task.shape_for(hand)),
//! };
//! let mut learner = Learner::new(lib, target_index)?;   // target = index in the records
//! for trial in trials {
//!     // Training grasps too: each is shaped by the grasps before it, so the corrections iterate.
//!     let model = if trial.adaptive || trial.learn { learner.model() } else { None };
//!     pipeline.set_model(target_index, model);           // adaptation on iff Some
//!     let records: Vec<TickRecord> = run(trial);         // the trial's ticks
//!     // Learn only from trials that are not measured (or measure only trials after the
//!     // last learn): the metric must come from grasps the model was not fitted on.
//!     if trial.learn { learner.learn(&records)?; }       // gate → balance → library → refit → model
//! }
//! learner.library.save(out.join("samples-<object>.json"))?;
//! ```
//! `app::demo::run_varied_trial` runs one offline trial (approach offset/yaw, model) and
//! returns its ticks and summary; `tests/adapt_heldout.rs` is this loop with a paired
//! held-out test. All of `learn`, `refit` and `model` are O(m³) and allocate: call them
//! between trials or on a worker, never on the RT thread. The pipeline freezes θ at the first
//! touch (`PipelineConfig::preshape`, default on), so the hold cannot feed back on θ.
//!
//! Real-time split: [`Gpr::predict`] is the only call meant for the haptic thread; it does
//! not allocate once the model is built. Adding a sample is O(m²) and may allocate; fitting
//! hyperparameters is O(m³) per iteration. This module is pure (no threads, I/O or clocks,
//! DESIGN §2): the live session's trainer thread (`app::live::shaping`) runs builds and fits
//! off the frame thread, and `take::samples_file` reads and writes sample files.

pub mod balance;
mod fit;
mod fit_targets;
pub mod gate;
mod gpr;
mod learner;
mod library;
pub mod onset;
mod sample;
mod samples;

pub use balance::{BalanceParams, balanced, phi_correction};
pub use fit::{
    fit_hyperparameters, log_marginal_likelihood, log_marginal_likelihood_with_gradient,
};
pub use fit_targets::fit_target_hyper;
pub use gate::{GateParams, GatedSample, Rejections, SampleGate, best_sample, cv};
pub use gpr::Gpr;
pub use gpr::{SimdPath, simd_path};
pub use learner::{Learned, Learner, corrected};
pub use library::{Inserted, LibraryEntry, LibraryParams, SampleLibrary};
pub use onset::{OnsetParams, onset_balanced, onset_gaps};
pub use sample::{FingerSample, FingerSamples, sample_from_compliant, take_sample};
pub(crate) use samples::file_error;
pub use samples::{FORMAT_NAME, FORMAT_VERSION, SampleSet, ShapingSample};

use crate::grasp::HandShape;
use crate::math::Pose;
use glam::DVec3;
use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// Hyperparameters of the squared-exponential kernel of eq 16 plus observation noise.
///
/// The paper (§7) names hand-set values as a limitation; [`fit_hyperparameters`] picks them
/// by maximum marginal likelihood instead, but a set still carries its current values so a
/// model can be built without waiting for a fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Hyper {
    /// Kernel width l in metres of context space: how far from a sample its shape still
    /// pulls the hand. Roughly the size of the object features being adapted to.
    pub length_scale: f64,
    /// Signal standard deviation σ_f: the largest expected departure of θ from θ_d, in
    /// the mixed units of θ (metres for ρ and z, radians for φ).
    pub sigma_f: f64,
    /// Observation noise σ_n added to K's diagonal. Non-zero noise keeps K positive definite
    /// when two samples are taken at almost the same context.
    pub sigma_n: f64,
}

impl Default for Hyper {
    /// Hand-scale defaults: 3 cm features, departures of a few cm / a tenth of a radian.
    fn default() -> Self {
        Self {
            length_scale: 0.03,
            sigma_f: 0.1,
            sigma_n: 1e-3,
        }
    }
}

impl Hyper {
    /// Bounds used by the fit (and by validation of a file): l in [1 mm, 1 m] covers fingertip
    /// to whole-object features; σ_n ≥ 1e-6 keeps K's condition number representable.
    pub const LENGTH_SCALE_MIN: f64 = 1e-3;
    pub const LENGTH_SCALE_MAX: f64 = 1.0;
    pub const SIGMA_F_MIN: f64 = 1e-6;
    pub const SIGMA_F_MAX: f64 = 1e2;
    pub const SIGMA_N_MIN: f64 = 1e-6;
    pub const SIGMA_N_MAX: f64 = 1e2;

    /// `Err(reason)` when these values cannot define a kernel (non-finite, l ≤ 0, σ_f ≤ 0,
    /// σ_n < 0). Deliberately looser than the fit bounds so hand-set values still work.
    pub fn check(&self) -> Result<(), &'static str> {
        if !(self.length_scale.is_finite() && self.length_scale > 0.0) {
            return Err("length_scale must be finite and > 0");
        }
        if !(self.sigma_f.is_finite() && self.sigma_f > 0.0) {
            return Err("sigma_f must be finite and > 0");
        }
        if !(self.sigma_n.is_finite() && self.sigma_n >= 0.0) {
            return Err("sigma_n must be finite and >= 0");
        }
        Ok(())
    }

    /// The same hyperparameters pushed inside the fit bounds.
    pub fn clamped(&self) -> Hyper {
        let c = |v: f64, lo: f64, hi: f64| if v.is_finite() { v.clamp(lo, hi) } else { lo };
        Hyper {
            length_scale: c(
                self.length_scale,
                Self::LENGTH_SCALE_MIN,
                Self::LENGTH_SCALE_MAX,
            ),
            sigma_f: c(self.sigma_f, Self::SIGMA_F_MIN, Self::SIGMA_F_MAX),
            sigma_n: c(self.sigma_n, Self::SIGMA_N_MIN, Self::SIGMA_N_MAX),
        }
    }
}

/// Signal and noise scale of one regressed target, in that target's own units.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scale {
    pub sigma_f: f64,
    pub sigma_n: f64,
}

/// Per-target hyperparameters: one kernel width l over context space (so a prediction is
/// still one kernel row, DESIGN: the haptic-rate budget), and σ_f/σ_n for ρ and z (metres) and
/// φ (radians) separately. One σ_f for all three, as in the paper, forces a millimetre and
/// a radian to be the same size of change.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TargetHyper {
    pub length_scale: f64,
    pub rho: Scale,
    pub phi: Scale,
    pub z: Scale,
}

impl Default for TargetHyper {
    /// Before any fit: 3 cm features; ρ/z departures of ~1 cm seen through 2 mm of noise,
    /// φ departures of ~0.3 rad through 0.06 rad. σ_n/σ_f = 0.2 smooths inconsistent
    /// samples instead of interpolating them (the old 1e-4 variance ratio did not).
    fn default() -> Self {
        Self {
            length_scale: 0.03,
            rho: Scale {
                sigma_f: 0.01,
                sigma_n: 0.002,
            },
            phi: Scale {
                sigma_f: 0.3,
                sigma_n: 0.06,
            },
            z: Scale {
                sigma_f: 0.01,
                sigma_n: 0.002,
            },
        }
    }
}

impl TargetHyper {
    /// The same values for every target (what a version-1 file's `hyper` means).
    pub fn shared(h: &Hyper) -> Self {
        let s = Scale {
            sigma_f: h.sigma_f,
            sigma_n: h.sigma_n,
        };
        Self {
            length_scale: h.length_scale,
            rho: s,
            phi: s,
            z: s,
        }
    }

    /// The single-σ view: l and φ's scales (what the panel shows and the variance uses).
    pub fn reference(&self) -> Hyper {
        Hyper {
            length_scale: self.length_scale,
            sigma_f: self.phi.sigma_f,
            sigma_n: self.phi.sigma_n,
        }
    }

    pub fn check(&self) -> Result<(), &'static str> {
        for s in [self.rho, self.phi, self.z] {
            Hyper {
                length_scale: self.length_scale,
                sigma_f: s.sigma_f,
                sigma_n: s.sigma_n,
            }
            .check()?;
        }
        Ok(())
    }
}

/// Mean ρ of θ_d: what a mean-free sample ρ (eq 15) is measured relative to.
pub(crate) fn prior_mean_rho(prior: &HandShape) -> f64 {
    let n = prior.n.max(1);
    prior.fingers().iter().map(|f| f.rho).sum::<f64>() / n as f64
}

/// Every way adaptation can fail. Each message is one line and says what to do about it,
/// because these surface in a UI status bar.
#[derive(Debug, thiserror::Error)]
pub enum AdaptError {
    #[error(
        "got {got} fingertips but the prior grasp has {expected} fingers; sample with the same hand morphology as the prior"
    )]
    FingerCount { expected: usize, got: usize },
    #[error("non-finite {what}; check the tracking input before sampling")]
    NonFinite { what: &'static str },
    #[error(
        "fingertip {finger} lies on the grasp axis (radius {rho:.2e} m), so its angle is undefined; sample with the hand closed around the object"
    )]
    TipOnAxis { finger: usize, rho: f64 },
    #[error("invalid hyperparameters: {why}")]
    BadHyper { why: &'static str },
    #[error(
        "the sample at context ({x:.4}, {y:.4}, {z:.4}) makes the covariance matrix not positive definite (it repeats an existing context); drop it or raise sigma_n"
    )]
    NotPositiveDefinite { x: f64, y: f64, z: f64 },
    #[error("{}: {problem}; {fix}", path.display())]
    File {
        path: PathBuf,
        problem: String,
        fix: &'static str,
    },
    #[error("invalid sample set: {0}")]
    InvalidSet(String),
    #[error("hyperparameter fit needs at least 2 samples, the set has {0}; add samples first")]
    TooFewSamples(usize),
    #[error("hyperparameter fit failed: {0}; keep the current hyperparameters")]
    Fit(String),
    #[error("hyperparameter fit thread ended without a result; keep the current hyperparameters")]
    FitThreadLost,
}

/// Grasp context of eq 14: the grasper position in the object's frame. Position only,
/// because the paper found it sufficient and a 3-D input keeps the kernel cheap.
#[inline]
pub fn context_of(object: &Pose, grasper: &Pose) -> DVec3 {
    object.inverse_transform_point(grasper.translation)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    #[test]
    fn context_is_grasper_position_in_object_frame() {
        let object = Pose::new(DQuat::from_rotation_z(0.5), DVec3::new(1.0, 2.0, 3.0));
        let local = DVec3::new(0.01, -0.02, 0.03);
        let grasper = Pose::new(DQuat::from_rotation_x(1.0), object.transform_point(local));
        assert!((context_of(&object, &grasper) - local).length() < 1e-14);
    }

    #[test]
    fn hyper_check_and_clamp() {
        assert!(Hyper::default().check().is_ok());
        let bad = Hyper {
            length_scale: f64::NAN,
            sigma_f: -1.0,
            sigma_n: 0.0,
        };
        assert!(bad.check().is_err());
        let c = bad.clamped();
        assert!(c.check().is_ok());
        assert_eq!(c.length_scale, Hyper::LENGTH_SCALE_MIN);
        assert_eq!(c.sigma_n, Hyper::SIGMA_N_MIN);
    }

    #[test]
    fn errors_are_one_line() {
        let e = AdaptError::File {
            path: "a/b.json".into(),
            problem: "version 2 is not supported".into(),
            fix: "re-export it",
        };
        let s = e.to_string();
        assert!(s.starts_with("a/b.json: "), "{s}");
        assert!(!s.contains('\n'));
    }
}
