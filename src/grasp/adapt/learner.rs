//! Self-sampling across grasps (§8): a trial's ticks → the gate's best stable stretch →
//! force-balance correction of φ → contact-onset correction of ρ → the object's library
//! (merge, age) → refit → a new model for the next grasp. What a protocol calls between
//! trials; see the module docs of `adapt`.

use super::{
    AdaptError, BalanceParams, GateParams, GatedSample, Gpr, Inserted, OnsetParams, SampleLibrary,
    ShapingSample, TargetHyper, balanced, best_sample, onset_balanced, onset_gaps,
};
use crate::types::TickRecord;

/// A gated grasp's sample with the learner's two corrections: φ toward balanced forces
/// ([`balanced`]) and ρ toward a together contact onset from the closing in `closing`
/// ([`onset_gaps`]: the ticks from the first touch of `object` on; without a whole closing
/// there, ρ stays the hold's). What [`Learner::learn`] inserts, and what the live session's
/// continuous self-sampling (`app::live::self_sampling`) inserts per grasp.
pub fn corrected(
    g: &GatedSample,
    closing: &[TickRecord],
    object: usize,
    balance: &BalanceParams,
    onset: &OnsetParams,
) -> ShapingSample {
    let s = balanced(g, balance);
    match onset_gaps(closing, object, onset) {
        Some((at_touch, gaps)) => onset_balanced(&s, &at_touch, &gaps, onset),
        None => s,
    }
}

/// What one trial taught the library.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Learned {
    /// The gated grasp (uncorrected) and its measured force CV.
    pub gated: GatedSample,
    pub cv: f64,
    pub inserted: Inserted,
    /// Library size after it.
    pub samples: usize,
    pub hyper: TargetHyper,
}

/// One object's learner: its library plus the current model.
#[derive(Clone, Debug)]
pub struct Learner {
    pub library: SampleLibrary,
    /// Index of the object in the records.
    pub object: usize,
    pub gate: GateParams,
    pub balance: BalanceParams,
    pub onset: OnsetParams,
    /// Correct samples toward balanced forces (φ) and a together contact onset (ρ); off:
    /// plain gated eq 15 samples.
    pub correct: bool,
    model: Option<Gpr>,
}

impl Learner {
    /// A learner for `library`'s object at record index `object`; builds its model now.
    pub fn new(library: SampleLibrary, object: usize) -> Result<Self, AdaptError> {
        let model = library.model()?;
        Ok(Self {
            library,
            object,
            gate: GateParams::default(),
            balance: BalanceParams::default(),
            onset: OnsetParams::default(),
            correct: true,
            model,
        })
    }

    /// The current 𝒜 for the object (a clone to install in a pipeline), None while empty.
    pub fn model(&self) -> Option<Gpr> {
        self.model.clone()
    }

    /// Learns from one trial's ticks. `Ok(None)`: the trial had no stable grasp, nothing
    /// changed. The model is rebuilt (O(m³)) before returning: call it off the RT thread.
    pub fn learn(&mut self, records: &[TickRecord]) -> Result<Option<Learned>, AdaptError> {
        let Some(g) = best_sample(records, self.object, &self.library.prior, self.gate)? else {
            return Ok(None);
        };
        let sample = if self.correct {
            corrected(&g, records, self.object, &self.balance, &self.onset)
        } else {
            g.sample
        };
        let inserted = self.library.insert(sample, g.quality)?;
        // A failed fit keeps the previous hyperparameters; a model is still built.
        let _ = self.library.refit();
        self.model = self.library.model()?;
        Ok(Some(Learned {
            gated: g,
            cv: g.force_cv(),
            inserted,
            samples: self.library.len(),
            hyper: self.library.hyper,
        }))
    }
}
