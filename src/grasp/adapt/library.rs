//! One object's sample library for continuous self-sampling (§8): gated samples come in one
//! per grasp, near-duplicate contexts merge, old samples fade, and the library turns itself
//! into a fitted [`Gpr`] (per-target ML hyperparameters, quality as per-sample noise).
//!
//! Pure and synchronous: [`SampleLibrary::model`] and [`SampleLibrary::refit`] are O(m³),
//! so interactive code calls them on a worker (the live trainer, `app::live::shaping`), and
//! a study calls them between trials.

use super::{
    AdaptError, FingerSample, Gpr, Hyper, SampleSet, ShapingSample, TargetHyper, fit_target_hyper,
};
use crate::grasp::HandShape;

/// Merging and forgetting.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LibraryParams {
    /// Two samples whose contexts are closer than this are one grasp, m (a few mm: the
    /// scatter of a repeated grasp, well under the kernel width).
    pub merge_radius: f64,
    /// A sample's weight halves every this many later grasps (§8 "older samples").
    pub half_life_grasps: f64,
    /// Samples whose effective quality falls below this are forgotten.
    pub min_quality: f64,
    /// Most samples kept (the least effective go first); bounds the O(m³) rebuild.
    pub max_samples: usize,
    /// Refit hyperparameters from this many samples on (fewer: the defaults).
    pub fit_from: usize,
}

impl Default for LibraryParams {
    fn default() -> Self {
        Self {
            merge_radius: 0.004,
            half_life_grasps: 30.0,
            min_quality: 0.05,
            max_samples: 200,
            fit_from: 4,
        }
    }
}

/// One library entry: a (possibly merged) sample, its quality and when it was last updated.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LibraryEntry {
    pub sample: ShapingSample,
    /// In (0, 1] at the time it was stored.
    pub quality: f64,
    /// Grasp count ([`SampleLibrary::grasps`]) when it was added or last merged into.
    pub updated: u64,
    /// How many gated samples it stands for.
    pub merged: u32,
}

/// What [`SampleLibrary::insert`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Inserted {
    Added(usize),
    /// Merged into the entry with this index.
    Merged(usize),
}

/// See the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct SampleLibrary {
    pub object: String,
    pub morphology: String,
    pub prior: HandShape,
    pub hyper: TargetHyper,
    pub params: LibraryParams,
    entries: Vec<LibraryEntry>,
    grasps: u64,
}

impl SampleLibrary {
    pub fn new(object: impl Into<String>, morphology: impl Into<String>, prior: HandShape) -> Self {
        Self {
            object: object.into(),
            morphology: morphology.into(),
            prior,
            hyper: TargetHyper::default(),
            params: LibraryParams::default(),
            entries: Vec::new(),
            grasps: 0,
        }
    }

    /// A library holding a sample file's set (every sample quality 1, the file's hyper for
    /// every target unless the file carries per-target values).
    pub fn from_set(set: &SampleSet, targets: Option<TargetHyper>, quality: &[f64]) -> Self {
        let mut lib = Self::new(set.object.clone(), set.morphology.clone(), set.prior);
        lib.hyper = targets.unwrap_or_else(|| TargetHyper::shared(&set.hyper));
        lib.entries = set
            .samples
            .iter()
            .enumerate()
            .map(|(i, s)| LibraryEntry {
                sample: *s,
                quality: quality.get(i).copied().unwrap_or(1.0).clamp(1e-3, 1.0),
                updated: 0,
                merged: 1,
            })
            .collect();
        lib
    }

    /// The version-1 view (samples, prior, φ's hyperparameters) for the existing file format
    /// and panel, plus the effective qualities in sample order.
    pub fn to_set(&self) -> (SampleSet, Vec<f64>) {
        let mut set = SampleSet::new(
            self.object.clone(),
            self.morphology.clone(),
            self.prior,
            self.hyper.reference(),
        );
        set.samples = self.entries.iter().map(|e| e.sample).collect();
        (set, self.qualities())
    }

    pub fn entries(&self) -> &[LibraryEntry] {
        &self.entries
    }

    pub fn len(&self) -> usize {
        self.entries.len()
    }

    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Grasps seen so far (the library's clock for aging).
    pub fn grasps(&self) -> u64 {
        self.grasps
    }

    /// Quality after aging: q · 2^(−age / half-life).
    pub fn effective_quality(&self, e: &LibraryEntry) -> f64 {
        let age = self.grasps.saturating_sub(e.updated) as f64;
        e.quality * (-age / self.params.half_life_grasps.max(1e-9)).exp2()
    }

    pub fn qualities(&self) -> Vec<f64> {
        self.entries
            .iter()
            .map(|e| self.effective_quality(e).max(1e-3))
            .collect()
    }

    /// Adds one grasp's sample (quality in (0, 1]): merged into the nearest entry within
    /// `merge_radius` (quality-weighted mean of context and θ), else appended; then forgets
    /// what aged out. Advances the grasp clock.
    pub fn insert(&mut self, sample: ShapingSample, quality: f64) -> Result<Inserted, AdaptError> {
        if sample.fingers.n != self.prior.n {
            return Err(AdaptError::FingerCount {
                expected: self.prior.n,
                got: sample.fingers.n,
            });
        }
        if !sample.context.is_finite()
            || !sample.fingers.fingers().iter().all(FingerSample::is_finite)
        {
            return Err(AdaptError::NonFinite {
                what: "library sample",
            });
        }
        // At least `min_quality`, so a new sample survives the forgetting below.
        let floor = self.params.min_quality.clamp(1e-3, 1.0);
        let q = if quality.is_finite() {
            quality.clamp(floor, 1.0)
        } else {
            floor
        };
        self.grasps += 1;
        let nearest = self
            .entries
            .iter()
            .enumerate()
            .map(|(i, e)| (i, e.sample.context.distance(sample.context)))
            .filter(|(_, d)| *d <= self.params.merge_radius)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i);
        let result = match nearest {
            Some(i) => {
                let we = self.effective_quality(&self.entries[i]);
                let e = &mut self.entries[i];
                let (a, b) = (we / (we + q), q / (we + q));
                e.sample.context = e.sample.context * a + sample.context * b;
                for (f, g) in e.sample.fingers.fingers[..sample.fingers.n]
                    .iter_mut()
                    .zip(sample.fingers.fingers())
                {
                    f.rho = f.rho * a + g.rho * b;
                    f.phi = f.phi * a + g.phi * b;
                    f.z = f.z * a + g.z * b;
                }
                // Two agreeing observations are worth more than one, up to a full sample.
                e.quality = (we + q).min(1.0);
                e.updated = self.grasps;
                e.merged += 1;
                Inserted::Merged(i)
            }
            None => {
                self.entries.push(LibraryEntry {
                    sample,
                    quality: q,
                    updated: self.grasps,
                    merged: 1,
                });
                Inserted::Added(self.entries.len() - 1)
            }
        };
        self.forget();
        // Indices may have shifted; the entry just touched is the one updated now.
        let at = self
            .entries
            .iter()
            .position(|e| e.updated == self.grasps)
            .unwrap_or(0);
        Ok(match result {
            Inserted::Added(_) => Inserted::Added(at),
            Inserted::Merged(_) => Inserted::Merged(at),
        })
    }

    /// Drops aged-out entries and, past `max_samples`, the least effective; returns the new
    /// length. The newest entry (last) is never dropped by the cap.
    pub fn forget(&mut self) -> usize {
        let min = self.params.min_quality;
        let keep: Vec<bool> = self
            .entries
            .iter()
            .map(|e| self.effective_quality(e) >= min)
            .collect();
        let mut i = 0;
        self.entries.retain(|_| {
            i += 1;
            keep[i - 1]
        });
        while self.entries.len() > self.params.max_samples.max(1) {
            let last = self.entries.len() - 1;
            let worst = (0..last)
                .min_by(|&a, &b| {
                    self.effective_quality(&self.entries[a])
                        .total_cmp(&self.effective_quality(&self.entries[b]))
                })
                .unwrap_or(0);
            self.entries.remove(worst);
        }
        self.entries.len()
    }

    /// Drops entry `index` (an animator's delete); an index past the end changes nothing.
    /// Returns whether one was dropped.
    pub fn remove(&mut self, index: usize) -> bool {
        if index < self.entries.len() {
            self.entries.remove(index);
            true
        } else {
            false
        }
    }

    /// Refits the per-target hyperparameters by maximum likelihood when there are at least
    /// `fit_from` samples (else keeps them). Returns whether they changed.
    pub fn refit(&mut self) -> Result<bool, AdaptError> {
        if self.entries.len() < self.params.fit_from.max(2) {
            return Ok(false);
        }
        let samples: Vec<ShapingSample> = self.entries.iter().map(|e| e.sample).collect();
        let h = fit_target_hyper(&self.prior, &samples, &self.qualities(), Some(self.hyper))?;
        let changed = h != self.hyper;
        self.hyper = h;
        Ok(changed)
    }

    /// The shaping model 𝒜 of these samples (None when empty).
    pub fn model(&self) -> Result<Option<Gpr>, AdaptError> {
        if self.entries.is_empty() {
            return Ok(None);
        }
        let samples: Vec<ShapingSample> = self.entries.iter().map(|e| e.sample).collect();
        Gpr::from_weighted(self.prior, self.hyper, &samples, &self.qualities()).map(Some)
    }

    /// The single-σ hyperparameters the panel shows.
    pub fn reference_hyper(&self) -> Hyper {
        self.hyper.reference()
    }

    /// Restores the grasp clock and entries' ages (file loading).
    pub(crate) fn restore(&mut self, entries: Vec<LibraryEntry>, grasps: u64) {
        self.entries = entries;
        self.grasps = grasps;
    }
}
