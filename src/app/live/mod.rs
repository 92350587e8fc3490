//! A live session: the real-time loop running a scene with a live device (the mouse, the
//! scripted operator as a demo, or a tracked headset device), the panel's model, shaping
//! samples and their GPR models, recording, and review of takes. Window-agnostic: the
//! desktop window and the headset call [`LiveSession::pump`] once per displayed frame, hand
//! the panel's actions to [`LiveSession::apply`], and fill their frame with
//! [`LiveSession::build_frame`]: the live snapshot, or the reviewed take A with its ghost
//! reference hand, or A and B side by side.
//!
//! The session is wiring between parts with one job each (DESIGN §1 threads):
//!
//! | part | job | thread |
//! |---|---|---|
//! | [`setup`] | builds the tick: world, pipeline, device | caller, once |
//! | [`loop_client`] | commands to the loop, snapshot and statistics back, retired models dropped | frame |
//! | [`recording`] | takes through the one recorder thread ([`crate::take::SessionRecorder`]) | recorder |
//! | [`review`] | take A under review, take B compared in lockstep | frame |
//! | [`shaping`] | sample libraries; GPR builds and hyperparameter fits | trainer |
//! | [`self_sampling`] | each grasp's gated sample from the snapshots (§8) | frame |
//! | [`files`] | opening takes, listing them, sample files | file worker |
//!
//! The frame thread never waits on the disk or on an O(m³) build: it queues jobs and, in
//! [`LiveSession::pump`], takes whatever the threads have finished. A model the trainer
//! built reaches the real-time loop through `Command::SetModel` (moved, prebuilt); the
//! model it replaces comes back on the retire ring and is dropped here.

mod arm_faults;
pub mod files;
pub mod loop_client;
pub mod recording;
pub mod review;
pub mod review_plots;
pub mod self_sampling;
pub mod setup;
pub mod shaping;
pub mod study;
#[cfg(test)]
pub(crate) mod test_support;

pub use shaping::{FitJob, spawn_fit};

use std::path::{Path, PathBuf};
use std::time::Duration;

use self::arm_faults::ArmFaultWatcher;
use self::files::{FileError, FileJob, FileResult, FileWorker, TakeRole};
use self::loop_client::{LoopClient, LoopError};
use self::recording::{Recording, RecordingError, RecordingEvent};
use self::review::{Review, ReviewError, is_review_action};
use self::setup::MouseLink;
use self::shaping::{Shaping, ShapingError, ShapingEvent};
use super::demo::{self, DemoError};
use crate::device::HapticDevice;
use crate::device::mouse::MouseMapper;
use crate::grasp::adapt::{SampleLibrary, SampleSet};
use crate::grasp::shape::Morphology;
use crate::hand::{HandPose, HandRig, IkSolver, WristMode};
use crate::record::TickRecord;
use crate::render::frame::HandPosers;
use crate::render::{FrameDesc, Layers, SceneBinding};
use crate::rt::runner::{self, Command, RtConfig};
use crate::rt::stats::LoopSummary;
use crate::rt::tick::Tick;
use crate::sim::{Scene, SceneAssets, World};
use crate::ui::{UiAction, UiModel};
use std::sync::Arc;

/// Where the live fingertips come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LiveDevice {
    /// Mouse and keyboard ([`crate::device::mouse`]).
    Mouse,
    /// The scene's task played by the scripted operator (a self-running demo).
    Scripted,
}

#[derive(Clone, Debug)]
pub struct LiveOptions {
    pub scene: PathBuf,
    pub hand: Option<Morphology>,
    pub device: LiveDevice,
    pub rate_hz: f64,
    /// Takes and sample files are written here and the take list is read from here.
    pub takes_dir: PathBuf,
    /// Ask for real-time scheduling (falls back cleanly).
    pub realtime_priority: bool,
    /// A `graspxr calibrate` file: haptic-arm devices (today the scripted operator) are read
    /// through [`crate::device::calibrated::Calibrated`] with device → world =
    /// [`crate::app::calibrate::default_stage_to_world`] ∘ device → stage, so the rendered
    /// hand sits on the animator's fingers. `None`: device frame = world frame, as before.
    /// The mouse ignores it (it has no physical frame).
    pub calibration: Option<PathBuf>,
    /// Workspace scale s of eq 4 for a haptic arm (`None`: the paper's 2.5, a small desk
    /// workspace magnified over the scene). The headset sets 1: colocated, the drawn hand
    /// sits on the fingers in the thimbles.
    pub workspace_scale: Option<f64>,
    /// `run --samples FILE`: a sample library (or sample file) loaded at start for the scene
    /// object it names; its model is built on the trainer and shapes the hand from the start.
    pub samples: Option<PathBuf>,
    /// `run --study TASK`: the live session steps through that task's protocol; or
    /// `run --study-results DIR`: the panel shows that study's report ([`study`]).
    pub study: Option<study::StudyMode>,
    /// Continuous self-sampling (§8, [`self_sampling`]; `run --no-self-sampling` turns it
    /// off): each grasp of a movable object teaches its library and the model is refitted
    /// and swapped in between grasps; the session then starts with adaptation on, and
    /// [`LiveSession::stop`] writes each taught library to
    /// [`LiveSession::learned_samples_path`] (never over the `--samples` file). Off in a
    /// `--study` (Task 4 learns from its practice block only).
    pub self_sampling: bool,
}

/// What the session keeps of a real haptic arm: its faults (shown as one line each in the
/// status, [`LiveSession::last_error`], and on stderr), its clutch key (held by a window key)
/// and, for a servo-loop arm, the servo loop's figures (printed when the session stops).
#[derive(Clone, Debug)]
pub struct ArmLink {
    pub faults: crate::device::arm::FaultWatch,
    pub clutch: crate::device::arm::ClutchKey,
    pub servo: Option<Arc<crate::device::hd::servo::ServoShared>>,
}

/// Why a panel action failed: the part's own error. The panel shows it as one line
/// ([`LiveSession::last_error`]).
#[derive(Debug, thiserror::Error)]
pub enum LiveError {
    #[error(transparent)]
    Loop(#[from] LoopError),
    #[error(transparent)]
    Recording(#[from] RecordingError),
    #[error(transparent)]
    Review(#[from] ReviewError),
    #[error(transparent)]
    Shaping(#[from] ShapingError),
    #[error(transparent)]
    Files(#[from] FileError),
    #[error(transparent)]
    Study(#[from] crate::app::study::StudyError),
    #[error("the study's loop is gone; restart `graspxr run --study`")]
    StudyLoop,
    #[error("study recorder: {0}")]
    StudyIo(String),
}

/// How long [`LiveSession::stop`] waits for the recorder to finish a take.
const FINISH_TIMEOUT: Duration = Duration::from_secs(10);

/// Per-finger normal force magnitudes |f_i · n_i| of a record, newtons (0 out of contact).
fn normal_forces(record: &TickRecord) -> Vec<f64> {
    (0..record.output.n)
        .map(|i| match record.output.contacts[i] {
            Some(c) => record.output.wrenches[i].force.dot(c.normal).abs(),
            None => 0.0,
        })
        .collect()
}

pub struct LiveSession {
    pub model: UiModel,
    pub scene: Scene,
    /// The scene's meshes, BVHs and colliders, built once at start and shared by the loop's
    /// world and pipeline; the window and the headset draw from them (`bind_scene`).
    pub assets: Arc<SceneAssets>,
    /// The pipeline's fingertip proxy radius, metres, for drawing the proxies.
    pub proxy_radius: f64,
    pub hand: Morphology,
    pub rig: HandRig,
    rt: LoopClient,
    recording: Recording,
    review: Review,
    shaping: Shaping,
    files: FileWorker,
    mouse: Option<MouseLink>,
    ik: IkSolver,
    /// IK for the hands [`Self::build_frame`] draws (A, A's ghost, B, B's ghost).
    posers: HandPosers,
    takes_dir: PathBuf,
    /// Last thing that went wrong (shown by the window's status line), one line.
    pub last_error: Option<String>,
    arm: Option<ArmLink>,
    /// Shows the arm's faults as they happen (not once per frame) and flushes the take.
    arm_watch: Option<ArmFaultWatcher>,
    /// Every arm fault line shown so far, in order (reports, tests).
    pub arm_faults: Vec<String>,
    /// `run --study`: the protocol being stepped through.
    study: Option<study::LiveStudy>,
    /// Loop rate, Hz (a study restarts the loop at each attempt).
    rate_hz: f64,
    /// Continuous self-sampling, when on.
    sampler: Option<self_sampling::SelfSampler>,
    /// Per object: samples self-sampling inserted this session, and the size of the last
    /// model sent to the loop.
    learned: Vec<u64>,
    model_len: Vec<usize>,
}

impl LiveSession {
    pub fn start(opts: &LiveOptions) -> Result<Self, DemoError> {
        let scene = Scene::load(&opts.scene)?;
        let hand = opts.hand.unwrap_or_else(|| scene.default_hand());
        let (tick, mouse) = setup::live_tick(opts, &scene, hand)?;
        Self::from_tick(opts, scene, hand, tick, mouse)?
            .attach_study(opts, opts.device == LiveDevice::Scripted)
    }

    /// A session whose fingertips come from `device`, placed in the world already and
    /// colocated with what is displayed: the grasper's workspace scale is 1 (eq 4), so the
    /// drawn hand sits on the tracked fingers (the headset's `xr-hands`/`xr-controllers`).
    pub fn start_colocated(
        opts: &LiveOptions,
        device: Box<dyn HapticDevice>,
        label: &'static str,
    ) -> Result<Self, DemoError> {
        let scene = Scene::load(&opts.scene)?;
        let hand = opts.hand.unwrap_or_else(|| scene.default_hand());
        let tick = setup::colocated_tick(&scene, hand, device)?;
        let mut session =
            Self::from_tick(opts, scene, hand, tick, None)?.attach_study(opts, false)?;
        session.model.status.device = label;
        Ok(session)
    }

    /// A session on a real haptic arm (`device` already calibrated into the world) at the
    /// workspace scale `scale` (`None`: the paper's 2.5; the headset passes 1, colocated).
    pub fn start_arm(
        opts: &LiveOptions,
        device: Box<dyn HapticDevice>,
        label: &'static str,
        scale: Option<f64>,
        link: ArmLink,
    ) -> Result<Self, DemoError> {
        let scene = Scene::load(&opts.scene)?;
        let hand = opts.hand.unwrap_or_else(|| scene.default_hand());
        let tick = setup::arm_tick(&scene, hand, device, scale)?;
        let mut session =
            Self::from_tick(opts, scene, hand, tick, None)?.attach_study(opts, false)?;
        session.model.status.device = label;
        let watch = ArmFaultWatcher::spawn(link.faults.clone(), session.recording.flusher())
            .map_err(|e| DemoError::Io {
                path: "arm fault thread".into(),
                why: e.to_string(),
            })?;
        session.arm_watch = Some(watch);
        session.arm = Some(link);
        Ok(session)
    }

    /// The clutch key of a real haptic arm (a window key holds it), if there is one.
    pub fn clutch_key(&self) -> Option<crate::device::arm::ClutchKey> {
        self.arm.as_ref().map(|a| a.clutch.clone())
    }

    fn from_tick(
        opts: &LiveOptions,
        scene: Scene,
        hand: Morphology,
        tick: Tick<World>,
        mouse: Option<MouseLink>,
    ) -> Result<Self, DemoError> {
        let shape = scene.task.shape_for(hand);
        let header = demo::take_header(&scene, hand, &tick.physics, opts.rate_hz);
        let (assets, proxy_radius) = (
            tick.physics.assets().clone(),
            tick.pipeline.config().proxy.radius,
        );
        let sets: Vec<SampleSet> = tick
            .physics
            .objects()
            .iter()
            .map(|o| SampleSet::new(o.name.clone(), hand.name(), shape, Default::default()))
            .collect();
        let part = |what: &str, e: &dyn std::fmt::Display| DemoError::Io {
            path: what.into(),
            why: e.to_string(),
        };
        let mut libs: Vec<SampleLibrary> = sets
            .iter()
            .map(|s| SampleLibrary::from_set(s, None, &[]))
            .collect();
        let mut preloaded = None;
        if let Some(path) = &opts.samples {
            let lib = crate::grasp::adapt::SampleLibrary::load(path)?;
            let bad = |why: String| DemoError::Io {
                path: path.display().to_string(),
                why,
            };
            let Some(k) = libs.iter().position(|s| s.object == lib.object) else {
                return Err(bad(format!(
                    "samples are for object `{}`, which {} does not have; pass the sample file of one of its objects",
                    lib.object, scene.name
                )));
            };
            if lib.prior.n != shape.n {
                return Err(bad(format!(
                    "samples are for a {}-finger hand, {} has {}; pass samples recorded with that hand",
                    lib.prior.n,
                    hand.name(),
                    shape.n
                )));
            }
            // The whole library: its qualities, ages and per-target fit shape the model.
            libs[k] = lib;
            preloaded = Some(k);
        }
        let n_objects = libs.len();
        let sampler = (opts.self_sampling && opts.study.is_none()).then(|| {
            let watched = scene
                .objects
                .iter()
                .enumerate()
                .filter(|(_, o)| o.body != crate::sim::BodyKind::Fixed)
                .filter_map(|(k, _)| libs.get(k).map(|l| (k, l.prior)))
                .collect();
            self_sampling::SelfSampler::new(watched, Default::default())
        });
        let mut shaping = Shaping::from_libraries(libs).map_err(|e| part("trainer thread", &e))?;
        if let Some(k) = preloaded {
            shaping.rebuild(k).map_err(|e| part("trainer thread", &e))?;
        }
        let files = FileWorker::spawn().map_err(|e| part("file thread", &e))?;
        let config = RtConfig {
            rate_hz: opts.rate_hz,
            realtime_priority: opts.realtime_priority,
            stop_when_device_finishes: false,
            // A haptic arm's servo loop paces the tick (docs/architecture-notes.md).
            pacing: if tick.device().paces_loop() {
                runner::Pacing::Device
            } else {
                runner::Pacing::Timer
            },
            ..RtConfig::default()
        };
        let (mut rt, records) = LoopClient::connect(runner::spawn(tick, config)?);
        if sampler.is_some() {
            rt.send(Command::SetAdaptation(true))
                .map_err(|e| part("real-time loop", &e))?;
        }
        let recording = Recording::spawn(records, opts.takes_dir.clone(), header.clone())
            .map_err(|e| part("recorder thread", &e))?;
        let rig = HandRig::shipped(hand);
        let ik = IkSolver::new(&rig);
        let mut model = UiModel::new(hand, shape);
        model.samples = header
            .objects
            .iter()
            .map(|o| (o.name.clone(), Vec::new()))
            .collect();
        model.selected_object = 1.min(model.samples.len().saturating_sub(1));
        if let Some(k) = preloaded
            && let Some(row) = model.samples.get_mut(k)
        {
            row.1 = shaping.rows(k);
            model.hyper = shaping
                .library(k)
                .map_or(model.hyper, SampleLibrary::reference_hyper);
            model.selected_object = k;
        }
        model.adaptation = sampler.is_some();
        model.status.device = match opts.device {
            LiveDevice::Mouse => "mouse",
            LiveDevice::Scripted => "scripted operator",
        };
        // Set-up, not a frame: the first listing may read the folder here.
        model.takes = files::list_takes(&opts.takes_dir);
        Ok(Self {
            model,
            scene,
            assets,
            proxy_radius,
            hand,
            rig,
            rt,
            recording,
            review: Review::default(),
            shaping,
            files,
            mouse,
            ik,
            posers: HandPosers::default(),
            takes_dir: opts.takes_dir.clone(),
            last_error: None,
            arm: None,
            arm_watch: None,
            arm_faults: Vec::new(),
            study: None,
            rate_hz: opts.rate_hz,
            sampler,
            learned: vec![0; n_objects],
            model_len: vec![0; n_objects],
        })
    }

    /// `run --study`: the protocol this session steps through; `simulated`: the scripted
    /// operator is the simulated participant (a new tick per attempt).
    fn attach_study(mut self, opts: &LiveOptions, simulated: bool) -> Result<Self, DemoError> {
        match &opts.study {
            Some(study::StudyMode::Run(setup)) => {
                let s = study::LiveStudy::new(
                    setup.clone(),
                    &self.scene,
                    &self.assets,
                    self.hand,
                    simulated,
                    opts,
                )
                .map_err(|e| DemoError::Io {
                    path: "--study".into(),
                    why: one_line(&e.to_string()),
                })?;
                self.study = Some(s);
                self.model.study = self.study.as_ref().map(study::LiveStudy::view);
            }
            Some(study::StudyMode::Results(dir)) => {
                let view = crate::app::study::results_view(dir).map_err(|e| DemoError::Io {
                    path: "--study-results".into(),
                    why: one_line(&e.to_string()),
                })?;
                self.model.study = Some(view);
                self.model.study_plots = review_plots::load_study_plots(dir);
            }
            None => {}
        }
        Ok(self)
    }

    /// Contact sounds on the sound card (silent after one warning without one), knowing
    /// each object's mass for the impact clicks; fixed bodies count as immovable.
    pub fn contact_audio(&self) -> crate::audio::ContactAudio {
        let mut audio = crate::audio::ContactAudio::live(crate::audio::AudioParams::default());
        let masses: Vec<f64> = self
            .scene
            .objects
            .iter()
            .map(|o| {
                if o.body == crate::sim::BodyKind::Fixed {
                    0.0
                } else {
                    o.mass_kg
                }
            })
            .collect();
        audio.set_object_masses(&masses);
        audio
    }

    /// The mouse mapper (mouse device only): feed it events, then [`Self::send_mouse`].
    pub fn mouse(&mut self) -> Option<&mut MouseMapper> {
        self.mouse.as_mut().map(|(m, _)| m)
    }

    /// Publishes the mapper's intent to the loop.
    pub fn send_mouse(&mut self) {
        if let Some((m, tx)) = &mut self.mouse {
            tx.send(m.intent());
        }
    }

    /// Once per displayed frame (`dt` = frame time): reads the loop's newest snapshot and
    /// statistics, drops retired models, advances a review, and takes what the recorder,
    /// the trainer and the file thread have finished (never waiting for them).
    pub fn pump(&mut self, dt: f64) {
        self.rt.pump();
        self.self_sample();
        self.model.status = self.rt.status(self.model.status.device);
        self.review.advance(dt, &mut self.model);
        let forces = normal_forces(self.display_record());
        self.model.push_forces(&forces);
        if let Some(b) = self.compare_record() {
            let forces = normal_forces(b);
            self.model.push_compare_forces(&forces);
        }
        // What the threads finished lands after this frame's review step, so the frame
        // that receives a take starts showing it on the next pump, as any other change.
        self.poll_recording();
        self.poll_shaping();
        self.poll_files();
        self.poll_arm();
        self.study_poll();
    }

    /// Feeds the newest snapshot to self-sampling; a grasp that ended with a stable stretch
    /// goes into its object's library and the trainer refits and rebuilds the model.
    fn self_sample(&mut self) {
        let Some(sampler) = &mut self.sampler else {
            return;
        };
        let mut done = Vec::new();
        sampler.observe(self.rt.latest(), &mut done);
        for g in done {
            match self.shaping.learn(g.object, g.sample, g.gated.quality) {
                Ok(_) => {
                    self.learned[g.object] += 1;
                    self.model.samples[g.object].1 = self.shaping.rows(g.object);
                }
                Err(e) => self.fail(e),
            }
        }
    }

    /// Continuous self-sampling's counts (None: off).
    pub fn self_sampling(&self) -> Option<&self_sampling::SelfSampler> {
        self.sampler.as_ref()
    }

    /// Samples self-sampling inserted into `object`'s library this session.
    pub fn learned(&self, object: usize) -> u64 {
        self.learned.get(object).copied().unwrap_or(0)
    }

    /// The object's sample library as it stands.
    pub fn library(&self, object: usize) -> Option<&SampleLibrary> {
        self.shaping.library(object).ok()
    }

    /// Samples in the last model of `object` sent to the loop (0: none).
    pub fn model_len(&self, object: usize) -> usize {
        self.model_len.get(object).copied().unwrap_or(0)
    }

    /// Where [`Self::stop`] writes the library self-sampling taught `object`:
    /// `<takes dir>/samples-<scene>-<hand>-<object>.learned.json`, beside the panel's
    /// "Save samples" file and never the `--samples` file.
    pub fn learned_samples_path(&self, object: usize) -> PathBuf {
        self.samples_path(object).with_extension("learned.json")
    }

    /// Writes every library self-sampling taught this session (after the trainer's last
    /// refits), one stderr line each; returns the files.
    fn save_learned(&mut self) -> Result<Vec<PathBuf>, DemoError> {
        let t0 = std::time::Instant::now();
        while self.shaping.busy() && t0.elapsed() < FINISH_TIMEOUT {
            if self.shaping.wait(FINISH_TIMEOUT).is_none() {
                break;
            }
        }
        let mut saved = Vec::new();
        for object in 0..self.learned.len() {
            let n = self.learned[object];
            let Ok(lib) = self.shaping.library(object) else {
                continue;
            };
            if n == 0 {
                continue;
            }
            let path = self.learned_samples_path(object);
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|e| DemoError::Io {
                    path: dir.display().to_string(),
                    why: e.to_string(),
                })?;
            }
            lib.save(&path).map_err(|e| DemoError::Io {
                path: path.display().to_string(),
                why: one_line(&e.to_string()),
            })?;
            eprintln!(
                "graspxr run: self-sampling learnt {n} grasp samples of `{}` ({} in its library) → {}",
                lib.object,
                lib.len(),
                path.display()
            );
            saved.push(path);
        }
        Ok(saved)
    }

    /// A haptic arm's faults, shown on stderr as they happened ([`arm_faults`]: which also
    /// put the take on disk at each), become the status line.
    fn poll_arm(&mut self) {
        let Some(watch) = &self.arm_watch else {
            return;
        };
        for line in watch.take_new() {
            self.last_error = Some(line.clone());
            self.arm_faults.push(line);
        }
    }

    /// Whether a take is being opened or finished, a model built or fitted, or a file read
    /// or written: results [`Self::pump`] has yet to take.
    pub fn busy(&self) -> bool {
        self.recording.busy()
            || self.shaping.busy()
            || self.files.in_flight() > 0
            || self.review.waiting()
    }

    fn fail(&mut self, e: impl Into<LiveError>) {
        self.last_error = Some(one_line(&e.into().to_string()));
    }

    fn poll_recording(&mut self) {
        while let Some(event) = self.recording.poll() {
            match event {
                Ok(RecordingEvent::Started(_)) => {}
                Ok(RecordingEvent::Finished { .. }) => {
                    let dir = self.takes_dir.clone();
                    if let Err(e) = self.files.submit(FileJob::ListTakes { dir }) {
                        self.fail(e);
                    }
                }
                Err(e) => {
                    // A take that could not start is not being recorded; one that broke
                    // holds what was written before, so list it.
                    self.model.recording = self.recording.is_open();
                    self.fail(e);
                    let dir = self.takes_dir.clone();
                    let _ = self.files.submit(FileJob::ListTakes { dir });
                }
            }
        }
    }

    fn poll_shaping(&mut self) {
        while let Some(event) = self.shaping.poll() {
            match event {
                Ok(ShapingEvent::Model { object, model }) => {
                    let model = model.map(|m| *m);
                    if let Some(len) = self.model_len.get_mut(object) {
                        *len = model.as_ref().map_or(0, |m| m.len());
                    }
                    if let Err(e) = self.rt.send(Command::SetModel { object, model }) {
                        self.fail(e);
                    }
                }
                Ok(ShapingEvent::Hyper { object, hyper }) => {
                    self.model.hyper = hyper;
                    self.model.samples[object].1 = self.shaping.rows(object);
                }
                Err(e) => self.fail(e),
            }
        }
    }

    fn poll_files(&mut self) {
        while let Some(result) = self.files.try_result() {
            let outcome: Result<(), LiveError> = match result {
                FileResult::Takes(takes) => {
                    self.model.takes = takes;
                    Ok(())
                }
                FileResult::Opened {
                    path,
                    role,
                    ticket,
                    take,
                } => self
                    .review
                    .opened(role, ticket, &path, take, &mut self.model)
                    .map(|_| ())
                    .map_err(LiveError::from),
                FileResult::Saved { result, .. } => result.map_err(LiveError::from),
                FileResult::Loaded { object, path, set } => self.loaded(object, path, set),
            };
            if let Err(e) = outcome {
                self.fail(e);
            }
            // Review actions that waited for a take run now, in order.
            while let Some(a) = self.review.next_queued() {
                if let Err(e) = self.apply_one(a) {
                    self.fail(e);
                }
            }
        }
    }

    fn loaded(
        &mut self,
        object: usize,
        path: PathBuf,
        set: Result<Box<SampleSet>, FileError>,
    ) -> Result<(), LiveError> {
        let set = *set?;
        let hyper = set.hyper;
        // What self-sampling learnt before is replaced with the rest of the library.
        if let Some(n) = self.learned.get_mut(object) {
            *n = 0;
        }
        self.shaping
            .replace(object, set, self.model.shape.n, path)?;
        self.model.hyper = hyper;
        self.model.samples[object].1 = self.shaping.rows(object);
        Ok(())
    }

    /// The record to draw: the live snapshot, or the reviewed take's frame.
    pub fn display_record(&self) -> &TickRecord {
        self.review.record().unwrap_or(self.rt.latest())
    }

    /// Take B's record shown beside A (same time since its start), while comparing.
    pub fn compare_record(&self) -> Option<&TickRecord> {
        self.review.compare_record()
    }

    /// Whether a take is under review (A), so [`Self::build_frame`] draws it.
    pub fn reviewing(&self) -> bool {
        self.review.reviewing()
    }

    /// The renderer layers the panel's overlay toggles ask for (scene, hand and shadows on).
    pub fn layers(&self) -> Layers {
        let o = self.model.overlays;
        Layers {
            ghosts: o.reference_ghosts,
            proxies: o.proxies,
            force_arrows: o.force_arrows,
            grasper_frame: o.grasper_frame,
            friction_cones: o.friction_cones,
            confidence_tint: o.confidence_tint,
            ghost_hand: o.ghost_hand,
            ..Layers::default()
        }
    }

    /// Fills `frame` with what is displayed now, IK for every hand included: the live
    /// snapshot (its hand on the compliant tips h̃); or, in review, take A's frame with, when
    /// `layers.ghost_hand`, the translucent ghost hand on the reference tips h; and, while
    /// comparing, take B beside it ([`crate::render::frame::COMPARE_OFFSET_M`] along +X,
    /// tinted). `binding` is the scene's (its `rig` the one IK poses and the renderer
    /// skins); `layers` usually [`Self::layers`]. The ghost hand is drawn in review only.
    /// Call after [`Self::pump`], once per displayed frame.
    pub fn build_frame(&mut self, frame: &mut FrameDesc, binding: &SceneBinding, layers: &Layers) {
        let mut layers = *layers;
        layers.ghost_hand &= self.reviewing();
        let a = *self.display_record();
        let b = self.compare_record().copied();
        frame.build_takes(binding, &mut self.posers, &a, b.as_ref(), &layers);
    }

    /// The newest live snapshot.
    pub fn latest(&self) -> &TickRecord {
        self.rt.latest()
    }

    pub fn stats(&self) -> &LoopSummary {
        self.rt.stats()
    }

    /// The hand pose q (§4.5) for the displayed record (IK here, on the consumer side).
    pub fn hand_pose(&mut self) -> HandPose {
        let r = *self.display_record();
        let out = &r.output;
        self.ik
            .solve(
                &self.rig,
                &out.grasper.pose,
                &out.compliant[..out.n],
                WristMode::Fixed,
            )
            .pose
    }

    fn samples_path(&self, object: usize) -> PathBuf {
        let name = self
            .shaping
            .libraries()
            .get(object)
            .map_or("object", |s| s.object.as_str());
        self.takes_dir.join(format!(
            "samples-{}-{}-{name}.json",
            self.scene.name,
            self.hand.name()
        ))
    }

    /// Carries out the panel's actions. Failures are kept in [`Self::last_error`] (one line)
    /// rather than returned: a bad click must never end the session. Actions that need a
    /// file or a model finish later, in [`Self::pump`] (their failures land there too).
    pub fn apply(&mut self, actions: Vec<UiAction>) {
        for a in actions {
            if let Err(e) = self.apply_one(a) {
                self.fail(e);
            }
        }
    }

    /// One action, dispatched to the part whose job it is.
    fn apply_one(&mut self, action: UiAction) -> Result<(), LiveError> {
        if is_review_action(&action) && self.review.waiting() {
            self.review.queue(action);
            return Ok(());
        }
        let object = self.model.selected_object;
        match action {
            UiAction::SetShape(shape) => self.rt.send(Command::SetShape(shape))?,
            UiAction::ResetShape => {
                let shape = self.scene.task.shape_for(self.hand);
                self.model.shape = shape;
                self.rt.send(Command::SetShape(shape))?;
            }
            UiAction::SetAdaptation(on) => self.rt.send(Command::SetAdaptation(on))?,
            UiAction::SetHaptics(on) => self.rt.send(Command::SetHaptics(on))?,
            UiAction::SetHyper(h) => self.shaping.set_hyper(object, h)?,
            UiAction::FitHyper => self.shaping.fit(object)?,
            UiAction::AddSample { object } => {
                let r = *self.rt.latest();
                self.shaping.add_sample(object, &r)?;
                self.model.samples[object].1 = self.shaping.rows(object);
            }
            UiAction::DeleteSample { object, index } => {
                self.shaping.delete_sample(object, index)?;
                self.model.samples[object].1 = self.shaping.rows(object);
            }
            UiAction::SaveSamples { object } => {
                let set = Box::new(self.shaping.set(object)?);
                let path = self.samples_path(object);
                self.files.submit(FileJob::SaveSamples { path, set })?;
            }
            UiAction::LoadSamples { object } => {
                self.shaping.library(object)?;
                let path = self.samples_path(object);
                self.files.submit(FileJob::LoadSamples { object, path })?;
            }
            UiAction::StartRecording => {
                self.recording.start()?;
                self.model.recording = true;
            }
            UiAction::StopRecording => {
                self.model.recording = false;
                self.recording.stop()?;
            }
            UiAction::OpenTake(k) => self.open_take(k, TakeRole::Review)?,
            UiAction::CompareTake(k) => self.open_take(k, TakeRole::Compare)?,
            UiAction::StopCompare => self.review.stop_compare(&mut self.model),
            UiAction::PlayPause => Review::play_pause(&mut self.model),
            UiAction::Seek(t) => Review::seek(&mut self.model, t),
            UiAction::SetOverlays(_) | UiAction::SetDisplay(_) => {}
            UiAction::StudyNext => self.study_next()?,
            UiAction::StudyRedo => self.study_redo()?,
        }
        Ok(())
    }

    fn open_take(&mut self, k: usize, role: TakeRole) -> Result<(), LiveError> {
        if role == TakeRole::Compare && !self.review.reviewing() {
            return Err(ReviewError::NothingReviewed.into());
        }
        let path = self
            .model
            .takes
            .get(k)
            .ok_or(ReviewError::NoSuchTake(k))?
            .clone();
        let ticket = self.review.request(role)?;
        self.files
            .submit(FileJob::OpenTake { path, role, ticket })?;
        Ok(())
    }

    /// Leaves review and shows the live loop again.
    pub fn close_review(&mut self) {
        self.review.close(&mut self.model);
    }

    /// Stops recording (finishing the take) and the loop (device forces go to zero).
    pub fn stop(mut self) -> Result<Option<(PathBuf, u64)>, DemoError> {
        self.model.recording = false;
        let learned = self.save_learned();
        let take = self
            .recording
            .finish(FINISH_TIMEOUT)
            .map_err(|e| DemoError::Io {
                path: self.takes_dir.display().to_string(),
                why: e.to_string(),
            })?;
        let stopped = self.rt.stop().map_err(|e| match e {
            LoopError::Rt(e) => DemoError::from(e),
            other => DemoError::Io {
                path: "real-time loop".into(),
                why: other.to_string(),
            },
        });
        // The arm is closed with the loop (zero force, scheduler stopped): its last faults
        // and its figures now.
        if let Some(w) = &mut self.arm_watch {
            w.stop();
        }
        self.poll_arm();
        if let Some(servo) = self.arm.as_ref().and_then(|a| a.servo.as_ref()) {
            eprintln!("graspxr run: {}", servo.summary());
        }
        stopped?;
        learned?;
        Ok(take)
    }
}

/// One line, whatever the error's own formatting.
fn one_line(message: &str) -> String {
    let lines: Vec<&str> = message
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty())
        .collect();
    lines.join("; ")
}

/// Where live takes go by default.
pub fn default_takes_dir() -> PathBuf {
    Path::new("out").join("takes")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn errors_show_as_one_line() {
        assert_eq!(one_line("a\n  b\n\nc "), "a; b; c");
        let e = LiveError::from(ShapingError::TooFewToFit {
            object: "block".into(),
        });
        assert_eq!(
            e.to_string(),
            "block: fitting needs at least 2 shaping samples; add some first"
        );
    }
}
