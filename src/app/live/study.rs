//! `graspxr run --study TASK`: the live session steps through the same [`Protocol`] as
//! `graspxr study run` (issue 11), performed by a person (mouse, tracked hands, a haptic
//! arm) or by the simulated participant (`--device scripted`).
//!
//! Each attempt runs on a fresh loop: the previous loop is stopped (device forces go to
//! zero), its tick comes back with the device still open, the world and the pipeline are
//! reset, the condition is set (haptics off = the tick zeroes the force to the device;
//! Task 4: adaptation on or off), and the loop starts again recording
//! `DIR/takes/<trial>-a<attempt>.gxtake`. The simulated participant gets a new tick per
//! attempt instead ([`study::attempt_tick`], the one `study run` builds), so its trial
//! variation and its senses under the condition are the study's.
//!
//! A person starts and ends each attempt with the panel's "Start trial" / "End trial" and
//! discards one with "Redo trial" (headset: the same buttons on the panel quad, pointed at
//! with the aim ray); an attempt also ends by
//! itself when the simulated participant's script ends, or after [`PERSON_TRIAL_S`]. Each
//! ended attempt is measured by the study's own [`metrics::evaluate`] on the take read back,
//! becomes a `trials.csv` row, and moves the [`Session`] on (a failed first attempt is
//! repeated once); after the last, `study.json` is written and [`report::report`] runs.
//!
//! The participant's panel shows the instructions, the object and "trial k of N" only,
//! never the condition. Trial boundaries wait on the disk (the take is finished and read
//! back, the row written): a few milliseconds between attempts, never during one.

use std::collections::BTreeMap;
use std::path::PathBuf;

use super::recording::Recording;
use super::{FINISH_TIMEOUT, LiveError, LiveSession};
use crate::app::demo::take_header;
use crate::app::study::{self, StudyError};
use crate::grasp::adapt::{Learner, SampleLibrary};
use crate::rt::runner::{self, RtConfig};
use crate::rt::tick::Tick;
use crate::sim::World;
use crate::study::metrics::{self, TrialContext};
use crate::study::participant::{Participant, ParticipantParams};
use crate::study::protocol::{Condition, Outcome, Protocol, Session, StudyTask, TrialSpec};
use crate::study::report::{self, META_FILE, Report, StudyMeta, TRIALS_FILE};
use crate::study::trial::{TrialRow, write_csv};
use crate::take::format::{Take, TakeWriter};
use crate::ui::StudyView;

/// A person's attempt ends by itself after this much loop time, seconds (the longest
/// simulated trial, lift and hold included, takes about 10 s).
pub const PERSON_TRIAL_S: f64 = 30.0;

/// What the session does with a study.
#[derive(Clone, Debug, PartialEq)]
pub enum StudyMode {
    /// `run --study TASK`: step through its protocol.
    Run(StudySetup),
    /// `run --study-results DIR`: show that study's report (its comparisons, with the
    /// numbers, and one line per trial) in the panel.
    Results(PathBuf),
}

/// What `run --study` asks for.
#[derive(Clone, Debug, PartialEq)]
pub struct StudySetup {
    pub task: StudyTask,
    /// `--study-out DIR` (default `out/study/live-task-N`).
    pub out: PathBuf,
    /// `--participant ID`: the `participant` column and the protocol's counterbalancing.
    pub participant: u32,
    /// `--study-trials N` (the study's default: two blocks of ten).
    pub trials: usize,
    /// `--study-seed S`: the protocol's order and, for the simulated participant, its
    /// trial-to-trial variation.
    pub seed: u64,
}

impl StudySetup {
    pub fn default_out(task: StudyTask) -> PathBuf {
        PathBuf::from("out/study").join(format!("live-task-{}", task.number()))
    }
}

enum State {
    /// Waiting for the person to start the current attempt.
    Ready,
    Running {
        take: String,
        ctx: Box<TrialContext>,
        started_s: f64,
    },
    Done,
}

/// The live study's state, kept by [`LiveSession`].
pub struct LiveStudy {
    setup: StudySetup,
    session: Session,
    person: Participant,
    contexts: BTreeMap<String, TrialContext>,
    rows: Vec<TrialRow>,
    state: State,
    /// The simulated participant performs the trials (a new tick per attempt).
    simulated: bool,
    rate_hz: f64,
    realtime_priority: bool,
    /// Task 4: per object, the model that shapes its adaptive trials (and, while learning,
    /// its training grasps): from `run --samples FILE` (as `study run --samples`), or
    /// learnt from the practice block.
    models: BTreeMap<String, crate::grasp::adapt::Gpr>,
    /// Task 4 without `--samples`: per object, the learner its training grasps (block 0)
    /// teach through the sample gate, as `study run` does; frozen at the first test trial.
    learners: BTreeMap<String, Learner>,
    /// Set at the first test trial: nothing is learnt after it.
    frozen: bool,
    /// Task 4: per training attempt, (object, whether its grasp gave a sample).
    trained: Vec<(String, bool)>,
    /// Task 4: per adaptive test attempt, (trial id, samples in the model that shaped it).
    test_models: Vec<(String, usize)>,
    /// The report, once the last trial is done.
    pub report: Option<Report>,
}

fn io(path: &std::path::Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.display().to_string(),
        why: e.to_string(),
    }
}

impl LiveStudy {
    /// The protocol for the session's scene; fails (one line) when the scene's task is not
    /// the study task's.
    pub fn new(
        setup: StudySetup,
        scene: &crate::sim::Scene,
        assets: &std::sync::Arc<crate::sim::SceneAssets>,
        hand: crate::grasp::shape::Morphology,
        simulated: bool,
        opts: &super::LiveOptions,
    ) -> Result<Self, StudyError> {
        let (rate_hz, realtime_priority) = (opts.rate_hz, opts.realtime_priority);
        let samples = opts.samples.as_deref();
        study::check_task(scene, setup.task)?;
        let objects: Vec<String> = match setup.task {
            StudyTask::Scratch => vec![scene.task.surface.clone().unwrap_or_default()],
            _ => scene.task.targets.clone(),
        };
        let protocol = Protocol::generate(
            setup.task,
            &objects,
            setup.trials,
            setup.seed,
            setup.participant,
        )?;
        let person = Participant::new(ParticipantParams::default(), setup.seed);
        let mut contexts = BTreeMap::new();
        for o in &objects {
            let mut ctx = study::context_for(scene, assets, setup.task, hand, o, &person)?;
            // A person's records carry no script steps: the metrics find contact, loading,
            // hold and release in the data (`metrics::lift_events`, docs/formats/trials-csv.md).
            if !simulated {
                ctx.phase_labels.clear();
            }
            contexts.insert(o.clone(), ctx);
        }
        let mut models = BTreeMap::new();
        let mut learners = BTreeMap::new();
        if let (StudyTask::Adapt, None) = (setup.task, samples) {
            for (name, ctx) in &contexts {
                let lib = SampleLibrary::new(name.clone(), hand.name(), scene.task.shape_for(hand));
                learners.insert(name.clone(), Learner::new(lib, ctx.target)?);
            }
        }
        if let (StudyTask::Adapt, Some(path)) = (setup.task, samples) {
            let lib = crate::grasp::adapt::SampleLibrary::load(path)?;
            if let Some(ctx) = contexts.get(&lib.object) {
                let name = lib.object.clone();
                let lib = crate::app::demo::load_library(path, &name, hand, scene)?;
                if let Some(m) = crate::grasp::adapt::Learner::new(lib, ctx.target)?.model() {
                    models.insert(name, m);
                }
            }
        }
        let takes = setup.out.join("takes");
        std::fs::create_dir_all(&takes).map_err(|e| io(&takes, e))?;
        Ok(Self {
            setup,
            session: Session::new(protocol),
            person,
            contexts,
            rows: Vec::new(),
            state: State::Ready,
            simulated,
            rate_hz,
            realtime_priority,
            models,
            learners,
            frozen: false,
            trained: Vec::new(),
            test_models: Vec::new(),
            report: None,
        })
    }

    pub fn out(&self) -> &std::path::Path {
        &self.setup.out
    }

    /// The rows written so far (one per ended attempt).
    pub fn rows(&self) -> &[TrialRow] {
        &self.rows
    }

    /// Task 4: samples in the library object `object`'s training grasps taught (None: not
    /// learning, e.g. with `--samples`).
    pub fn learned_samples(&self, object: &str) -> Option<usize> {
        self.learners.get(object).map(|l| l.library.len())
    }

    /// Task 4: per adaptive test attempt, its trial id and the samples in the model that
    /// shaped it (0: none, θ_d).
    pub fn test_models(&self) -> &[(String, usize)] {
        &self.test_models
    }

    /// The model that shapes an attempt at `spec`: adaptive trials, and training grasps
    /// while learning (each shaped by the grasps before it, §8, as in `study run`).
    fn model_for(&self, spec: &TrialSpec) -> Option<&crate::grasp::adapt::Gpr> {
        let learning = spec.condition == Condition::Training && !self.frozen;
        (spec.condition.adaptive() || learning)
            .then(|| self.models.get(&spec.object))
            .flatten()
    }

    /// After a Task 4 training attempt: its take's ticks go through the learner (gate →
    /// balance → onset → library → refit → model), and the next grasps use the new model.
    /// O(m³) with m ≤ the practice block's grasps, at a trial boundary on the frame thread.
    fn learn(
        &mut self,
        object: &str,
        frames: &[crate::record::TickRecord],
    ) -> Result<(), StudyError> {
        let Some(learner) = self.learners.get_mut(object) else {
            return Ok(());
        };
        let got = learner.learn(frames)?.is_some();
        self.trained.push((object.to_string(), got));
        match learner.model() {
            Some(m) => {
                self.models.insert(object.to_string(), m);
            }
            None => {
                self.models.remove(object);
            }
        }
        Ok(())
    }

    /// study.json's `adaptation` note for Task 4 (what `report.md` prints), and the learnt
    /// libraries written to `DIR/samples-<object>.json`.
    fn adaptation_note(&self) -> Result<Option<String>, StudyError> {
        if self.setup.task != StudyTask::Adapt {
            return Ok(None);
        }
        let mut notes = Vec::new();
        for (object, learner) in &self.learners {
            let grasps = self.trained.iter().filter(|(o, _)| o == object).count();
            let sampled = self
                .trained
                .iter()
                .filter(|(o, g)| o == object && *g)
                .count();
            let path = self.setup.out.join(format!("samples-{object}.json"));
            learner.library.save(&path)?;
            notes.push(format!(
                "{} samples of `{object}` learnt live from {sampled} of {grasps} training grasps (block 0, the `training` rows of trials.csv) → {}",
                learner.library.len(),
                path.display()
            ));
        }
        if self.learners.is_empty() {
            notes.push(
                "the model came from --samples; no grasp of this session was learnt from".into(),
            );
        }
        let sizes: Vec<String> = self
            .test_models
            .iter()
            .map(|(_, m)| m.to_string())
            .collect::<std::collections::BTreeSet<_>>()
            .into_iter()
            .collect();
        notes.push(format!(
            "the model was frozen before the first test trial; no test trial was learnt from (held out); {} adaptive test attempts ran on a model of {} samples",
            self.test_models.len(),
            if sizes.is_empty() { "0".to_string() } else { sizes.join("/") }
        ));
        Ok(Some(notes.join("; ")))
    }

    pub fn finished(&self) -> bool {
        matches!(self.state, State::Done)
    }

    pub fn running(&self) -> bool {
        matches!(self.state, State::Running { .. })
    }

    /// What the participant sees: instructions, object, counter; never the condition.
    pub fn view(&self) -> StudyView {
        let StudyView::Participant {
            mut instructions,
            counter,
            repeat,
            ..
        } = study::participant_view(&self.session)
        else {
            unreachable!("participant_view makes a participant view")
        };
        if let Some((spec, _)) = self.session.current()
            && self.contexts.len() > 1
        {
            instructions = format!("{instructions} Object: {}.", spec.object);
        }
        let running = match self.state {
            State::Done => None,
            _ if self.simulated => None,
            State::Running { .. } => Some(true),
            State::Ready => Some(false),
        };
        StudyView::Participant {
            instructions,
            counter,
            repeat,
            running,
        }
    }
}

impl LiveSession {
    /// The live study, when `run --study` started one.
    pub fn study(&self) -> Option<&LiveStudy> {
        self.study.as_ref()
    }

    /// "Start trial" / "End trial".
    pub(super) fn study_next(&mut self) -> Result<(), LiveError> {
        let running = match &self.study {
            Some(s) if s.finished() => return Ok(()),
            Some(s) => s.running(),
            None => return Ok(()),
        };
        if running {
            self.study_end(false)
        } else {
            self.study_begin()
        }
    }

    /// "Redo trial": the attempt being performed is discarded and waits to start again.
    pub(super) fn study_redo(&mut self) -> Result<(), LiveError> {
        if self.study.as_ref().is_some_and(LiveStudy::running) {
            self.study_end(true)?;
        }
        Ok(())
    }

    /// Once per pump: an attempt ends by itself when the simulated participant's script
    /// ends or a person's attempt runs past [`PERSON_TRIAL_S`]; the simulated participant
    /// then starts the next.
    pub(super) fn study_poll(&mut self) {
        let Some(s) = &self.study else {
            return;
        };
        let ended = match &s.state {
            State::Running { started_s, .. } => {
                if s.simulated {
                    self.rt.ended()
                } else {
                    self.rt.latest().time_s - started_s > PERSON_TRIAL_S
                }
            }
            _ => false,
        };
        let start = s.simulated && matches!(s.state, State::Ready);
        let r = if ended {
            self.study_end(false)
        } else if start {
            self.study_begin()
        } else {
            Ok(())
        };
        if let Err(e) = r {
            self.fail(e);
        }
    }

    fn show_study(&mut self) {
        self.model.study = self.study.as_ref().map(LiveStudy::view);
    }

    /// Starts the current attempt under its condition, recording its take.
    fn study_begin(&mut self) -> Result<(), LiveError> {
        let Some(s) = &self.study else {
            return Ok(());
        };
        let Some((spec, attempt)) = s.session.current() else {
            return Ok(());
        };
        let spec = spec.clone();
        let task = s.setup.task;
        let model = s.model_for(&spec).cloned();
        let base = s.contexts[&spec.object].clone();
        let scene = study::scene_for(&self.scene, task, &spec.object);
        let (tick, ctx): (Tick<World>, TrialContext) = if s.simulated {
            let (tick, ctx, _) = study::attempt_tick(
                &self.scene,
                &self.assets,
                self.hand,
                task,
                &s.person,
                model.as_ref(),
                &base,
                &spec,
                attempt,
            )?;
            (tick, ctx)
        } else {
            let mut tick = self.rt.stop_tick()?.ok_or(LiveError::StudyLoop)?;
            tick.physics.reset();
            tick.pipeline.reset();
            tick.config.haptics = spec.condition.haptics();
            if task == StudyTask::Adapt {
                // The person's hand as the simulated one's: shaped by the model in adaptive
                // trials and in learning training grasps, θ_d otherwise.
                tick.pipeline.set_adaptation(model.is_some());
                if model.is_some() || spec.condition == Condition::Training {
                    // The model it replaces is dropped here, off the loop.
                    drop(tick.pipeline.set_model(base.target, model.clone()));
                }
            }
            (tick, base)
        };
        let mut header = take_header(&scene, self.hand, &tick.physics, self.rate_hz);
        header.notes = format!(
            "live study task {} participant {} block {} trial {} attempt {attempt} condition {} object {}",
            task.number(),
            s.setup.participant,
            spec.block,
            spec.trial,
            spec.condition.name(),
            spec.object
        );
        let take = format!("takes/{}-a{attempt}.gxtake", spec.id());
        let path = s.setup.out.join(&take);
        let (simulated, realtime_priority, rate_hz) = (s.simulated, s.realtime_priority, s.rate_hz);
        let config = RtConfig {
            rate_hz,
            realtime_priority,
            // The simulated participant's attempt ends with its script.
            stop_when_device_finishes: simulated,
            pacing: if tick.device().paces_loop() {
                runner::Pacing::Device
            } else {
                runner::Pacing::Timer
            },
            ..RtConfig::default()
        };
        let started_s = tick.record().time_s;
        // The old loop (if still running) stops here: its device forces go to zero.
        self.rt.stop()?;
        let (rt, records) = super::loop_client::LoopClient::connect(
            runner::spawn(tick, config).map_err(super::loop_client::LoopError::from)?,
        );
        self.rt = rt;
        self.recording = Recording::spawn(records, self.takes_dir.clone(), header)
            .map_err(|e| LiveError::StudyIo(e.to_string()))?;
        self.recording.start_at(path)?;
        self.model.recording = true;
        if let Some(s) = &mut self.study {
            if task == StudyTask::Adapt && spec.condition != Condition::Training {
                s.frozen = true;
                if spec.condition.adaptive() {
                    s.test_models
                        .push((spec.id(), model.as_ref().map_or(0, |m| m.len())));
                }
            }
            s.state = State::Running {
                take,
                ctx: Box::new(ctx),
                started_s,
            };
        }
        self.show_study();
        Ok(())
    }

    /// Ends the attempt: its take is finished and measured; unless `redo`, it becomes a row
    /// and the protocol moves on (after the last trial: `study.json` and the report).
    fn study_end(&mut self, redo: bool) -> Result<(), LiveError> {
        // A loop that ended by itself (the simulated participant's script) let go of its
        // record ring, and the recorder then finished the take and ended: there is nothing
        // left to ask it, the take on disk is whole.
        let ended = self.rt.ended();
        let finished = match self.recording.finish(FINISH_TIMEOUT) {
            Ok(f) => f.is_some() || ended,
            Err(_) if ended => true,
            Err(e) => return Err(e.into()),
        };
        self.model.recording = false;
        let Some(s) = &mut self.study else {
            return Ok(());
        };
        let State::Running { take, ctx, .. } = std::mem::replace(&mut s.state, State::Ready) else {
            return Ok(());
        };
        if redo {
            self.show_study();
            return Ok(());
        }
        let path = s.setup.out.join(&take);
        let learn = s
            .session
            .current()
            .filter(|(spec, _)| spec.condition == Condition::Training && !s.frozen)
            .map(|(spec, _)| spec.object.clone());
        // Measured on the loop's full-rate ticks, then logged at 100 Hz, as `study run` does.
        let (outcome, metrics) = match (finished, Take::open(&path)) {
            (true, Ok(t)) => {
                let (outcome, metrics) = metrics::evaluate(&t.frames, &ctx);
                // A training grasp teaches only when it succeeded (as in `study run`).
                if let Some(object) = learn.filter(|_| outcome.is_ok()) {
                    s.learn(&object, &t.frames)?;
                }
                log_at_study_rate(&path, &t).map_err(StudyError::from)?;
                (outcome, metrics)
            }
            (_, Err(e)) => (
                Outcome::Failed(format!("take not readable: {e}")),
                Default::default(),
            ),
            (false, Ok(_)) => (
                Outcome::Failed("no take recorded".into()),
                Default::default(),
            ),
        };
        let (spec, attempt) = s.session.current().ok_or(LiveError::StudyLoop)?;
        s.rows.push(TrialRow::of_attempt(
            s.setup.participant,
            spec,
            attempt,
            outcome.clone(),
            take,
            metrics,
        ));
        s.session.finish(outcome);
        let out = s.setup.out.clone();
        write_csv(&out.join(TRIALS_FILE), &s.rows).map_err(StudyError::from)?;
        if s.session.current().is_none() {
            s.state = State::Done;
            let meta = StudyMeta {
                task: s.setup.task,
                scene: self.scene.name.clone(),
                hand: self.hand.name().to_string(),
                participant: if s.simulated {
                    format!("simulated (seed {}), live", s.setup.seed)
                } else {
                    format!("live participant {}", s.setup.participant)
                },
                rate_hz: s.rate_hz,
                log_rate_hz: study::LOG_RATE_HZ,
                protocol: s.session.protocol.clone(),
                contexts: s.contexts.clone(),
                adaptation: s.adaptation_note()?,
            };
            let meta_path = out.join(META_FILE);
            let json = serde_json::to_string_pretty(&meta).map_err(|e| io(&meta_path, e))?;
            std::fs::write(&meta_path, json).map_err(|e| io(&meta_path, e))?;
            s.report = Some(report::report(&out).map_err(StudyError::from)?);
        }
        self.show_study();
        Ok(())
    }
}

/// Rewrites the full-rate take at `path` as the study's 100 Hz log ([`study::LOG_RATE_HZ`]):
/// the ticks `study run` would have kept (every [`study::log_stride`]-th loop tick), written
/// beside it and renamed over it, so the take on disk is always whole.
fn log_at_study_rate(path: &std::path::Path, full: &Take) -> Result<(), crate::take::TakeError> {
    let every = study::log_stride(full.header.rate_hz);
    let mut header = full.header.clone();
    header.rate_hz = full.header.rate_hz / every as f64;
    let part = path.with_extension("gxtake.part");
    let write = |source| crate::take::TakeError::Write {
        path: part.clone(),
        source,
    };
    if part.exists() {
        std::fs::remove_file(&part).map_err(write)?;
    }
    let mut w = TakeWriter::create(&part, &header)?;
    for r in full.frames.iter().filter(|r| r.tick % every == 0) {
        w.append(r)?;
    }
    w.finish()?;
    std::fs::rename(&part, path).map_err(write)
}
