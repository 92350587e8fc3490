//! Adaptive shaping in a live session (§5, eq 13–18; §8 self-sampling): one sample library
//! per scene object ([`SampleLibrary`]: the samples the animator adds or loads and the ones
//! the session's continuous self-sampling learns, merged, aged and quality-weighted as in a
//! study), and the GPR models built from them, built and fitted on a trainer thread so the
//! O(m³) Cholesky of [`SampleLibrary::model`] and the per-target maximum-likelihood fit's
//! iterations never run on the display/XR frame thread (DESIGN §1, "trainer thread"). A
//! finished model comes back as a [`ShapingEvent::Model`], which the session moves to the
//! real-time loop through `Command::SetModel`, unchanged.
//!
//! Edits bump a per-object generation; a build answered for an older generation is dropped
//! (its fitted hyperparameters are kept), and the trainer skips builds superseded by a later
//! one in its queue (the later one inherits their fit), so dragging a hyperparameter slider
//! builds only as fast as the trainer can, never a backlog.
//!
//! Hyperparameters: the animator's slider sets the panel's single-σ values for every target
//! ([`TargetHyper::shared`]) and "Fit" fits them per target; a self-sampled grasp refits
//! them automatically as the offline learner does ([`SampleLibrary::refit`], from
//! `fit_from` samples on), while samples the animator adds keep the values the animator set.

use crate::grasp::adapt::{
    AdaptError, Gpr, Hyper, Inserted, SampleLibrary, SampleSet, ShapingSample, TargetHyper,
    fit_hyperparameters, fit_target_hyper, take_sample,
};
use crate::record::TickRecord;
use crate::ui::SampleRow;
use std::collections::VecDeque;
use std::path::PathBuf;
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Why a shaping request failed. One line each, naming the object or file.
#[derive(Debug, thiserror::Error)]
pub enum ShapingError {
    #[error("no object {0} in this scene; select one of the scene's objects")]
    NoObject(usize),
    #[error("a shaping sample needs a finger touching the object")]
    NotTouching,
    #[error("{object}: {source}")]
    Sample {
        object: String,
        #[source]
        source: AdaptError,
    },
    #[error("{object}: fitting needs at least 2 shaping samples; add some first")]
    TooFewToFit { object: String },
    #[error("{object}: {source}")]
    Build {
        object: String,
        #[source]
        source: AdaptError,
    },
    #[error("fit: {source}")]
    Fit {
        object: String,
        #[source]
        source: AdaptError,
    },
    #[error("{}: samples are for a {file}-finger hand, this is {hand}", path.display())]
    FingerCount {
        path: PathBuf,
        file: usize,
        hand: usize,
    },
    #[error("the shaping trainer thread has stopped; restart the session to build models")]
    TrainerStopped,
}

/// Whether a build refits the hyperparameters first (ordered: a skipped build hands the
/// strongest of its level and the next one's to the next).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Refit {
    /// Build with the library's hyperparameters.
    No,
    /// [`SampleLibrary::refit`]: per-target maximum likelihood once the library has
    /// `fit_from` samples (what the offline learner does after each grasp).
    Auto,
    /// The panel's "Fit": per-target maximum likelihood from 2 samples on.
    Force,
}

/// Work for the trainer thread.
pub enum TrainJob {
    /// Builds the model of `library` (none for an empty one), refitting first as asked.
    Build {
        object: usize,
        generation: u64,
        library: Box<SampleLibrary>,
        refit: Refit,
    },
    /// Fits single-σ hyperparameters to `set` by maximum marginal likelihood ([`FitJob`]).
    Fit { object: usize, set: Box<SampleSet> },
}

pub enum TrainResult {
    Built {
        object: usize,
        generation: u64,
        name: String,
        model: Result<Option<Box<Gpr>>, AdaptError>,
        /// The refit's result when the build refitted; `forced`: the panel asked for it.
        fitted: Option<Result<TargetHyper, AdaptError>>,
        forced: bool,
    },
    Fitted {
        object: usize,
        name: String,
        hyper: Result<Hyper, AdaptError>,
    },
}

/// The trainer thread: runs [`TrainJob`]s in order, skipping a build that a later build of
/// the same object in the queue supersedes. Dropping it lets the job at hand finish, drops
/// the rest, and joins the thread.
pub struct Trainer {
    jobs: Option<mpsc::Sender<TrainJob>>,
    results: mpsc::Receiver<TrainResult>,
    thread: Option<JoinHandle<()>>,
}

impl Trainer {
    pub fn spawn() -> Result<Self, ShapingError> {
        let (jobs, rx) = mpsc::channel::<TrainJob>();
        let (tx, results) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("graspxr-trainer".into())
            .spawn(move || train(&rx, &tx))
            .map_err(|_| ShapingError::TrainerStopped)?;
        Ok(Self {
            jobs: Some(jobs),
            results,
            thread: Some(thread),
        })
    }

    pub fn submit(&self, job: TrainJob) -> Result<(), ShapingError> {
        self.jobs
            .as_ref()
            .and_then(|j| j.send(job).ok())
            .ok_or(ShapingError::TrainerStopped)
    }

    pub fn try_result(&self) -> Option<TrainResult> {
        self.results.try_recv().ok()
    }

    pub fn wait_result(&self, timeout: Duration) -> Option<TrainResult> {
        self.results.recv_timeout(timeout).ok()
    }
}

impl Drop for Trainer {
    /// Ends the thread after the job at hand: with the result channel gone, its next send
    /// fails and it returns without running what is still queued.
    fn drop(&mut self) {
        self.jobs = None;
        self.results = mpsc::channel().1;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// One build: refit (as asked), then the model of the library with the hyperparameters
/// it ends with. An automatic refit that fails keeps the previous values (as the offline
/// learner does); a forced one reports its error.
fn build(object: usize, generation: u64, library: &SampleLibrary, refit: Refit) -> TrainResult {
    let mut lib = library.clone();
    let fitted = match refit {
        Refit::No => None,
        Refit::Auto => lib.refit().ok().map(|_| Ok(lib.hyper)),
        Refit::Force => {
            let samples: Vec<ShapingSample> = lib.entries().iter().map(|e| e.sample).collect();
            let r = fit_target_hyper(&lib.prior, &samples, &lib.qualities(), Some(lib.hyper));
            if let Ok(h) = r {
                lib.hyper = h;
            }
            Some(r)
        }
    };
    TrainResult::Built {
        object,
        generation,
        name: lib.object.clone(),
        model: lib.model().map(|m| m.map(Box::new)),
        fitted,
        forced: refit == Refit::Force,
    }
}

fn train(rx: &mpsc::Receiver<TrainJob>, tx: &mpsc::Sender<TrainResult>) {
    while let Ok(first) = rx.recv() {
        let mut batch = vec![first];
        batch.extend(rx.try_iter());
        // Refit levels of skipped builds, handed to the object's next build.
        let mut owed: Vec<(usize, Refit)> = Vec::new();
        for (i, job) in batch.iter().enumerate() {
            let result = match job {
                TrainJob::Build {
                    object,
                    generation,
                    library,
                    refit,
                } => {
                    let superseded = batch[i + 1..]
                        .iter()
                        .any(|j| matches!(j, TrainJob::Build { object: o, .. } if o == object));
                    let inherited = owed
                        .iter()
                        .position(|(o, _)| o == object)
                        .map(|k| owed.swap_remove(k).1);
                    let refit = inherited.map_or(*refit, |r| r.max(*refit));
                    if superseded {
                        owed.push((*object, refit));
                        continue;
                    }
                    build(*object, *generation, library, refit)
                }
                TrainJob::Fit { object, set } => TrainResult::Fitted {
                    object: *object,
                    name: set.object.clone(),
                    hyper: fit_hyperparameters(set),
                },
            };
            if tx.send(result).is_err() {
                return;
            }
        }
    }
}

/// What the trainer delivered, for the session to act on.
#[derive(Debug)]
pub enum ShapingEvent {
    /// The object's model for its newest samples and hyperparameters: send it to the loop.
    Model {
        object: usize,
        model: Option<Box<Gpr>>,
    },
    /// The panel's fit finished; the library's hyperparameters are updated (this is their
    /// single-σ view).
    Hyper { object: usize, hyper: Hyper },
}

/// The sample libraries and the trainer that turns them into models.
pub struct Shaping {
    libs: Vec<SampleLibrary>,
    trainer: Trainer,
    /// Per object: the newest generation asked for and the newest delivered.
    wanted: Vec<u64>,
    delivered: Vec<u64>,
    /// Events taken from one result and not yet handed out.
    pending: VecDeque<Result<ShapingEvent, ShapingError>>,
}

impl Shaping {
    /// One library per object, each holding that object's set (qualities 1).
    pub fn new(sets: Vec<SampleSet>) -> Result<Self, ShapingError> {
        Self::from_libraries(
            sets.iter()
                .map(|s| SampleLibrary::from_set(s, None, &[]))
                .collect(),
        )
    }

    pub fn from_libraries(libs: Vec<SampleLibrary>) -> Result<Self, ShapingError> {
        let n = libs.len();
        Ok(Self {
            libs,
            trainer: Trainer::spawn()?,
            wanted: vec![0; n],
            delivered: vec![0; n],
            pending: VecDeque::new(),
        })
    }

    pub fn libraries(&self) -> &[SampleLibrary] {
        &self.libs
    }

    pub fn library(&self, object: usize) -> Result<&SampleLibrary, ShapingError> {
        self.libs.get(object).ok_or(ShapingError::NoObject(object))
    }

    /// The object's samples as a plain (version-1) set: what the panel saves.
    pub fn set(&self, object: usize) -> Result<SampleSet, ShapingError> {
        self.library(object).map(|l| l.to_set().0)
    }

    fn lib_mut(&mut self, object: usize) -> Result<&mut SampleLibrary, ShapingError> {
        self.libs
            .get_mut(object)
            .ok_or(ShapingError::NoObject(object))
    }

    /// The panel's rows for an object's samples: context and mean |Δφ| from the prior.
    pub fn rows(&self, object: usize) -> Vec<SampleRow> {
        let Some(lib) = self.libs.get(object) else {
            return Vec::new();
        };
        lib.entries()
            .iter()
            .map(|e| SampleRow {
                context: e.sample.context.to_array(),
                phi_change: {
                    let shape = e.sample.fingers.to_hand_shape(&lib.prior);
                    let n = shape.n.max(1);
                    shape.fingers[..shape.n]
                        .iter()
                        .zip(&lib.prior.fingers)
                        .map(|(a, b)| (a.phi - b.phi).abs())
                        .sum::<f64>()
                        / n as f64
                },
            })
            .collect()
    }

    /// Queues a build of the object's model from its current library.
    pub fn rebuild(&mut self, object: usize) -> Result<(), ShapingError> {
        self.submit_build(object, Refit::No)
    }

    fn submit_build(&mut self, object: usize, refit: Refit) -> Result<(), ShapingError> {
        let library = Box::new(self.library(object)?.clone());
        self.wanted[object] += 1;
        self.trainer.submit(TrainJob::Build {
            object,
            generation: self.wanted[object],
            library,
            refit,
        })
    }

    /// A sample θ_s at context c_s (eq 13–15) from the compliant tips of `record`, which
    /// must have a finger on the object; stored at quality 1 and the rebuild queued.
    pub fn add_sample(&mut self, object: usize, record: &TickRecord) -> Result<(), ShapingError> {
        let out = &record.output;
        let pose = record
            .objects()
            .get(object)
            .copied()
            .ok_or(ShapingError::NoObject(object))?;
        if !out.contacts[..out.n]
            .iter()
            .flatten()
            .any(|c| c.object == object)
        {
            return Err(ShapingError::NotTouching);
        }
        let tips: Vec<glam::DVec3> = out.compliant[..out.n]
            .iter()
            .map(|p| p.translation)
            .collect();
        let lib = self.lib_mut(object)?;
        let sample =
            take_sample(&pose, &out.grasper.pose, &tips, &lib.prior).map_err(|source| {
                ShapingError::Sample {
                    object: lib.object.clone(),
                    source,
                }
            })?;
        lib.insert(sample, 1.0)
            .map_err(|source| ShapingError::Sample {
                object: lib.object.clone(),
                source,
            })?;
        self.rebuild(object)
    }

    /// One self-sampled grasp's (corrected) sample at its gate quality: merged or added and
    /// the library aged as in a study ([`SampleLibrary::insert`]), then a refit and rebuild
    /// queued on the trainer ([`Refit::Auto`]).
    pub fn learn(
        &mut self,
        object: usize,
        sample: ShapingSample,
        quality: f64,
    ) -> Result<Inserted, ShapingError> {
        let lib = self.lib_mut(object)?;
        let inserted = lib
            .insert(sample, quality)
            .map_err(|source| ShapingError::Sample {
                object: lib.object.clone(),
                source,
            })?;
        self.submit_build(object, Refit::Auto)?;
        Ok(inserted)
    }

    /// Drops sample `index` (an index past the end changes nothing) and rebuilds.
    pub fn delete_sample(&mut self, object: usize, index: usize) -> Result<(), ShapingError> {
        self.lib_mut(object)?.remove(index);
        self.rebuild(object)
    }

    /// The panel's single-σ hyperparameters, for every target.
    pub fn set_hyper(&mut self, object: usize, hyper: Hyper) -> Result<(), ShapingError> {
        self.lib_mut(object)?.hyper = TargetHyper::shared(&hyper);
        self.rebuild(object)
    }

    /// Starts a per-target hyperparameter fit of the object's library on the trainer (its
    /// rebuild follows in the same job).
    pub fn fit(&mut self, object: usize) -> Result<(), ShapingError> {
        let lib = self.library(object)?;
        if lib.len() < 2 {
            return Err(ShapingError::TooFewToFit {
                object: lib.object.clone(),
            });
        }
        self.submit_build(object, Refit::Force)
    }

    /// Replaces the object's library with one loaded from `path` (a plain sample set),
    /// which must be for a hand of `fingers` fingers, and rebuilds.
    pub fn replace(
        &mut self,
        object: usize,
        set: SampleSet,
        fingers: usize,
        path: PathBuf,
    ) -> Result<(), ShapingError> {
        self.replace_library(
            object,
            SampleLibrary::from_set(&set, None, &[]),
            fingers,
            path,
        )
    }

    /// [`Self::replace`] with a whole library (its qualities, ages and per-target fit kept).
    pub fn replace_library(
        &mut self,
        object: usize,
        library: SampleLibrary,
        fingers: usize,
        path: PathBuf,
    ) -> Result<(), ShapingError> {
        if library.prior.n != fingers {
            return Err(ShapingError::FingerCount {
                path,
                file: library.prior.n,
                hand: fingers,
            });
        }
        *self.lib_mut(object)? = library;
        self.rebuild(object)
    }

    /// A build or fit still running.
    pub fn busy(&self) -> bool {
        self.wanted != self.delivered || !self.pending.is_empty()
    }

    /// The next thing the trainer finished (never blocks). Stale builds are skipped.
    pub fn poll(&mut self) -> Option<Result<ShapingEvent, ShapingError>> {
        if let Some(e) = self.pending.pop_front() {
            return Some(e);
        }
        while let Some(r) = self.trainer.try_result() {
            self.accept(r);
            if let Some(e) = self.pending.pop_front() {
                return Some(e);
            }
        }
        None
    }

    /// Like [`Self::poll`], waiting up to `timeout` (tests, teardown).
    pub fn wait(&mut self, timeout: Duration) -> Option<Result<ShapingEvent, ShapingError>> {
        if let Some(e) = self.pending.pop_front() {
            return Some(e);
        }
        let until = std::time::Instant::now() + timeout;
        loop {
            let left = until.saturating_duration_since(std::time::Instant::now());
            let r = self.trainer.wait_result(left)?;
            self.accept(r);
            if let Some(e) = self.pending.pop_front() {
                return Some(e);
            }
        }
    }

    fn accept(&mut self, r: TrainResult) {
        match r {
            TrainResult::Built {
                object,
                generation,
                name,
                model,
                fitted,
                forced,
            } => {
                // Fitted values hold for the library whether or not a newer build exists.
                match fitted {
                    Some(Ok(h)) => {
                        self.libs[object].hyper = h;
                        if forced {
                            self.pending.push_back(Ok(ShapingEvent::Hyper {
                                object,
                                hyper: h.reference(),
                            }));
                        }
                    }
                    Some(Err(source)) if forced => {
                        self.pending.push_back(Err(ShapingError::Fit {
                            object: name.clone(),
                            source,
                        }));
                    }
                    _ => {}
                }
                if generation < self.wanted[object] {
                    return;
                }
                self.delivered[object] = generation;
                self.pending.push_back(match model {
                    Ok(model) => Ok(ShapingEvent::Model { object, model }),
                    Err(source) => Err(ShapingError::Build {
                        object: name,
                        source,
                    }),
                });
            }
            // Only a [`FitJob`]'s trainer runs single-σ fits.
            TrainResult::Fitted { .. } => {}
        }
    }
}

/// A single hyperparameter fit on its own trainer, polled or joined: the interface
/// `grasp::adapt::spawn_fit` had before `grasp` became thread-free.
pub struct FitJob {
    trainer: Option<Trainer>,
    /// Set when the thread could not even be started.
    failed: Option<AdaptError>,
}

/// Starts [`fit_hyperparameters`] for `set` on a new trainer thread.
pub fn spawn_fit(set: SampleSet) -> FitJob {
    match Trainer::spawn() {
        Ok(trainer) => {
            let submitted = trainer.submit(TrainJob::Fit {
                object: 0,
                set: Box::new(set),
            });
            FitJob {
                trainer: Some(trainer),
                failed: submitted.err().map(|_| AdaptError::FitThreadLost),
            }
        }
        Err(e) => FitJob {
            trainer: None,
            failed: Some(AdaptError::Fit(format!("cannot start fit thread: {e}"))),
        },
    }
}

impl FitJob {
    /// The result once the fit is done, exactly once; `None` while it is still running and
    /// after the result has been taken.
    pub fn try_take(&mut self) -> Option<Result<Hyper, AdaptError>> {
        if let Some(e) = self.failed.take() {
            self.trainer = None;
            return Some(Err(e));
        }
        let r = self.trainer.as_ref()?.try_result()?;
        self.trainer = None;
        Some(Self::hyper(r))
    }

    /// Blocks until the fit is done. After [`FitJob::try_take`] already returned the result
    /// this reports [`AdaptError::FitThreadLost`].
    pub fn join(mut self) -> Result<Hyper, AdaptError> {
        if let Some(e) = self.failed.take() {
            return Err(e);
        }
        let trainer = self.trainer.take().ok_or(AdaptError::FitThreadLost)?;
        // The fit is bounded (L-BFGS iterations), so waiting without a limit ends.
        match trainer.results.recv() {
            Ok(r) => Self::hyper(r),
            Err(_) => Err(AdaptError::FitThreadLost),
        }
    }

    fn hyper(r: TrainResult) -> Result<Hyper, AdaptError> {
        match r {
            TrainResult::Fitted { hyper, .. } => hyper,
            TrainResult::Built { .. } => Err(AdaptError::FitThreadLost),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::live::test_support::{contact_record, prior};

    fn wait(s: &mut Shaping) -> Result<ShapingEvent, ShapingError> {
        s.wait(Duration::from_secs(30))
            .expect("the trainer answers within 30 s")
    }

    #[test]
    fn a_sample_builds_a_model_off_thread_and_delivers_it() {
        let sets = vec![
            SampleSet::new("table", "tripod", prior(), Hyper::default()),
            SampleSet::new("block", "tripod", prior(), Hyper::default()),
        ];
        let mut s = Shaping::new(sets).unwrap();
        assert!(!s.busy());
        // No finger on object 0: refused, nothing queued.
        let r = contact_record(1);
        assert!(matches!(
            s.add_sample(0, &r),
            Err(ShapingError::NotTouching)
        ));
        assert!(matches!(
            s.add_sample(9, &r),
            Err(ShapingError::NoObject(9))
        ));
        s.add_sample(1, &r).unwrap();
        assert!(s.busy());
        assert_eq!(s.rows(1).len(), 1);
        match wait(&mut s).unwrap() {
            ShapingEvent::Model { object, model } => {
                assert_eq!(object, 1);
                let model = model.expect("a model for one sample");
                assert_eq!(model.len(), 1);
                // The model reproduces its sample at the sample's context (eq 18, σ_n ≪ σ_f).
                let c = s.set(1).unwrap().samples[0].context;
                assert_eq!(model.sample_context(0), Some(c));
            }
            other => panic!("{other:?}"),
        }
        assert!(!s.busy());
        // Deleting it delivers "no model".
        s.delete_sample(1, 0).unwrap();
        match wait(&mut s).unwrap() {
            ShapingEvent::Model { object: 1, model } => assert!(model.is_none()),
            other => panic!("{other:?}"),
        }
        // A fit needs two samples.
        let e = s.fit(1).unwrap_err().to_string();
        assert!(e.contains("at least 2") && e.starts_with("block"), "{e}");
    }

    #[test]
    fn only_the_newest_build_is_delivered() {
        let mut s = Shaping::new(vec![SampleSet::new(
            "block",
            "tripod",
            prior(),
            Hyper::default(),
        )])
        .unwrap();
        s.add_sample(0, &contact_record(0)).unwrap();
        for k in 1..=20 {
            let h = Hyper {
                length_scale: 0.01 * k as f64,
                ..Hyper::default()
            };
            s.set_hyper(0, h).unwrap();
        }
        let mut models = Vec::new();
        while s.busy() {
            match wait(&mut s).unwrap() {
                ShapingEvent::Model { model, .. } => models.push(model.unwrap()),
                other => panic!("{other:?}"),
            }
        }
        // All 21 builds were asked for before the first answer was taken: only the newest
        // is delivered, with the last setting.
        assert_eq!(models.len(), 1);
        assert!((models[0].hyper().length_scale - 0.2).abs() < 1e-12);
    }

    #[test]
    fn a_fit_job_reports_once() {
        let set = SampleSet::new("o", "m", prior(), Hyper::default());
        let mut job = spawn_fit(set);
        let t0 = std::time::Instant::now();
        let got = loop {
            if let Some(r) = job.try_take() {
                break r;
            }
            assert!(t0.elapsed() < Duration::from_secs(30), "no fit result");
            std::thread::yield_now();
        };
        assert!(matches!(got, Err(AdaptError::TooFewSamples(0))));
        assert!(job.try_take().is_none());
    }
}
