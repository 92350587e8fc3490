//! Adaptive shaping in a live session (§5, eq 13–18): the per-object sample sets S the
//! animator edits, and the GPR models built from them, built and fitted on a trainer thread
//! so the O(m³) Cholesky of [`Gpr::from_set`] and the hyperparameter fit's iterations never
//! run on the display/XR frame thread (DESIGN §1, "trainer thread"). A finished model comes
//! back as a [`ShapingEvent::Model`], which the session moves to the real-time loop through
//! `Command::SetModel`, unchanged.
//!
//! Edits bump a per-object generation; a build answered for an older generation is dropped,
//! and the trainer skips builds superseded by a later one in its queue, so dragging a
//! hyperparameter slider builds only as fast as the trainer can, never a backlog.

use crate::grasp::adapt::{AdaptError, Gpr, Hyper, SampleSet, fit_hyperparameters, take_sample};
use crate::record::TickRecord;
use crate::ui::SampleRow;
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

/// Work for the trainer thread.
pub enum TrainJob {
    /// Builds the model of `set` (none for an empty set).
    Build {
        object: usize,
        generation: u64,
        set: Box<SampleSet>,
    },
    /// Fits hyperparameters to `set` by maximum marginal likelihood.
    Fit { object: usize, set: Box<SampleSet> },
}

pub enum TrainResult {
    Built {
        object: usize,
        generation: u64,
        name: String,
        model: Result<Option<Box<Gpr>>, AdaptError>,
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

fn train(rx: &mpsc::Receiver<TrainJob>, tx: &mpsc::Sender<TrainResult>) {
    while let Ok(first) = rx.recv() {
        let mut batch = vec![first];
        batch.extend(rx.try_iter());
        for (i, job) in batch.iter().enumerate() {
            let result = match job {
                TrainJob::Build {
                    object,
                    generation,
                    set,
                } => {
                    let superseded = batch[i + 1..]
                        .iter()
                        .any(|j| matches!(j, TrainJob::Build { object: o, .. } if o == object));
                    if superseded {
                        continue;
                    }
                    let model = if set.samples.is_empty() {
                        Ok(None)
                    } else {
                        Gpr::from_set(set).map(|m| Some(Box::new(m)))
                    };
                    TrainResult::Built {
                        object: *object,
                        generation: *generation,
                        name: set.object.clone(),
                        model,
                    }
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
    /// A fit finished; the set's hyperparameters are already updated (and a rebuild queued).
    Hyper { object: usize, hyper: Hyper },
}

/// The sample sets and the trainer that turns them into models.
pub struct Shaping {
    sets: Vec<SampleSet>,
    trainer: Trainer,
    /// Per object: the newest generation asked for and the newest delivered.
    wanted: Vec<u64>,
    delivered: Vec<u64>,
    fits: usize,
}

impl Shaping {
    pub fn new(sets: Vec<SampleSet>) -> Result<Self, ShapingError> {
        let n = sets.len();
        Ok(Self {
            sets,
            trainer: Trainer::spawn()?,
            wanted: vec![0; n],
            delivered: vec![0; n],
            fits: 0,
        })
    }

    pub fn sets(&self) -> &[SampleSet] {
        &self.sets
    }

    pub fn set(&self, object: usize) -> Result<&SampleSet, ShapingError> {
        self.sets.get(object).ok_or(ShapingError::NoObject(object))
    }

    fn set_mut(&mut self, object: usize) -> Result<&mut SampleSet, ShapingError> {
        self.sets
            .get_mut(object)
            .ok_or(ShapingError::NoObject(object))
    }

    /// The panel's rows for an object's samples: context and mean |Δφ| from the prior.
    pub fn rows(&self, object: usize) -> Vec<SampleRow> {
        let Some(set) = self.sets.get(object) else {
            return Vec::new();
        };
        set.samples
            .iter()
            .map(|s| SampleRow {
                context: s.context.to_array(),
                phi_change: {
                    let shape = s.fingers.to_hand_shape(&set.prior);
                    let n = shape.n.max(1);
                    shape.fingers[..shape.n]
                        .iter()
                        .zip(&set.prior.fingers)
                        .map(|(a, b)| (a.phi - b.phi).abs())
                        .sum::<f64>()
                        / n as f64
                },
            })
            .collect()
    }

    /// Queues a build of the object's model from its current set.
    pub fn rebuild(&mut self, object: usize) -> Result<(), ShapingError> {
        let set = Box::new(self.set(object)?.clone());
        self.wanted[object] += 1;
        self.trainer.submit(TrainJob::Build {
            object,
            generation: self.wanted[object],
            set,
        })
    }

    /// A sample θ_s at context c_s (eq 13–15) from the compliant tips of `record`, which
    /// must have a finger on the object; queues the rebuild.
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
        let set = self.set_mut(object)?;
        let sample =
            take_sample(&pose, &out.grasper.pose, &tips, &set.prior).map_err(|source| {
                ShapingError::Sample {
                    object: set.object.clone(),
                    source,
                }
            })?;
        set.samples.push(sample);
        self.rebuild(object)
    }

    /// Drops sample `index` (an index past the end changes nothing) and rebuilds.
    pub fn delete_sample(&mut self, object: usize, index: usize) -> Result<(), ShapingError> {
        let set = self.set_mut(object)?;
        if index < set.samples.len() {
            set.samples.remove(index);
        }
        self.rebuild(object)
    }

    pub fn set_hyper(&mut self, object: usize, hyper: Hyper) -> Result<(), ShapingError> {
        self.set_mut(object)?.hyper = hyper;
        self.rebuild(object)
    }

    /// Starts a hyperparameter fit of the object's set on the trainer.
    pub fn fit(&mut self, object: usize) -> Result<(), ShapingError> {
        let set = self.set(object)?;
        if set.samples.len() < 2 {
            return Err(ShapingError::TooFewToFit {
                object: set.object.clone(),
            });
        }
        let set = Box::new(set.clone());
        self.trainer.submit(TrainJob::Fit { object, set })?;
        self.fits += 1;
        Ok(())
    }

    /// Replaces the object's set with one loaded from `path`, which must be for a hand of
    /// `fingers` fingers, and rebuilds.
    pub fn replace(
        &mut self,
        object: usize,
        set: SampleSet,
        fingers: usize,
        path: PathBuf,
    ) -> Result<(), ShapingError> {
        if set.prior.n != fingers {
            return Err(ShapingError::FingerCount {
                path,
                file: set.prior.n,
                hand: fingers,
            });
        }
        *self.set_mut(object)? = set;
        self.rebuild(object)
    }

    /// A build or fit still running.
    pub fn busy(&self) -> bool {
        self.fits > 0 || self.wanted != self.delivered
    }

    /// The next thing the trainer finished (never blocks). Stale builds are skipped.
    pub fn poll(&mut self) -> Option<Result<ShapingEvent, ShapingError>> {
        while let Some(r) = self.trainer.try_result() {
            if let Some(e) = self.accept(r) {
                return Some(e);
            }
        }
        None
    }

    /// Like [`Self::poll`], waiting up to `timeout` (tests, teardown).
    pub fn wait(&mut self, timeout: Duration) -> Option<Result<ShapingEvent, ShapingError>> {
        let until = std::time::Instant::now() + timeout;
        loop {
            let left = until.saturating_duration_since(std::time::Instant::now());
            let r = self.trainer.wait_result(left)?;
            if let Some(e) = self.accept(r) {
                return Some(e);
            }
        }
    }

    fn accept(&mut self, r: TrainResult) -> Option<Result<ShapingEvent, ShapingError>> {
        match r {
            TrainResult::Built {
                object,
                generation,
                name,
                model,
            } => {
                if generation < self.wanted[object] {
                    return None;
                }
                self.delivered[object] = generation;
                Some(match model {
                    Ok(model) => Ok(ShapingEvent::Model { object, model }),
                    Err(source) => Err(ShapingError::Build {
                        object: name,
                        source,
                    }),
                })
            }
            TrainResult::Fitted {
                object,
                name,
                hyper,
            } => {
                self.fits -= 1;
                Some(match hyper {
                    Ok(hyper) => {
                        self.sets[object].hyper = hyper;
                        match self.rebuild(object) {
                            Ok(()) => Ok(ShapingEvent::Hyper { object, hyper }),
                            Err(e) => Err(e),
                        }
                    }
                    Err(source) => Err(ShapingError::Fit {
                        object: name,
                        source,
                    }),
                })
            }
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
