//! A live session: the real-time loop running a scene with a live device (the mouse, or the
//! scripted operator as a demo), the panel's model, shaping samples and their GPR models,
//! recording, and review of takes. Window-agnostic: the desktop window (and later the
//! headset) calls [`LiveSession::pump`] once per displayed frame, hands the panel's actions
//! to [`LiveSession::apply`], and fills its frame with [`LiveSession::build_frame`]: the live
//! snapshot, or the reviewed take A with its ghost reference hand, or A and B side by side.
//!
//! Threads (DESIGN §1): the real-time thread owns device, pipeline and world; this side only
//! reads snapshots and statistics, sends commands, and drops the models the loop retires. The
//! relay thread drains the loop's record ring continuously and writes it to a take while
//! recording, so starting and stopping a take never touches the loop.

use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

use super::calibrate::{Calibration, default_stage_to_world};
use super::demo::{self, DemoError, DemoOptions};
use crate::device::HapticDevice;
use crate::device::calibrated::Calibrated;
use crate::device::mouse::{MouseDevice, MouseGeometry, MouseIntent, MouseMapper, MouseSender};
use crate::device::sim::{OperatorParams, Script, ScriptedOperator, Step};
use crate::grasp::adapt::{FitJob, Gpr, SampleSet, spawn_fit, take_sample};
use crate::grasp::shape::Morphology;
use crate::hand::{HandPose, HandRig, IkSolver, WristMode};
use crate::math::Pose;
use crate::record::TickRecord;
use crate::render::frame::HandPosers;
use crate::render::{FrameDesc, Layers, SceneBinding};
use crate::rt::runner::{self, Command, RtConfig, RtHandle};
use crate::rt::stats::LoopStats;
use crate::rt::tick::{Tick, TickConfig};
use crate::sim::{Scene, World};
use crate::take::format::{Take, TakeWriter};
use crate::take::{TakeError, TakeHeader};
use crate::ui::{CompareView, LoopStatus, ReplayState, SampleRow, UiAction, UiModel};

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
    /// through [`Calibrated`] with device → world = [`default_stage_to_world`] ∘ device →
    /// stage, so the rendered hand sits on the animator's fingers. `None`: device frame =
    /// world frame, as before. The mouse ignores it (it has no physical frame).
    pub calibration: Option<PathBuf>,
    /// Workspace scale s of eq 4 for a haptic arm (`None`: the paper's 2.5, a small desk
    /// workspace magnified over the scene). The headset sets 1: colocated, the drawn hand
    /// sits on the fingers in the thimbles.
    pub workspace_scale: Option<f64>,
}

/// Commands to the relay thread.
enum RelayCtl {
    Start(Box<TakeWriter>),
    Stop(mpsc::Sender<Result<(PathBuf, u64), TakeError>>),
    Quit,
}

/// Drains the loop's record ring forever; writes to a take while one is open.
struct RecordRelay {
    ctl: mpsc::Sender<RelayCtl>,
    thread: Option<JoinHandle<()>>,
}

impl RecordRelay {
    fn spawn(mut records: rtrb::Consumer<TickRecord>) -> Result<Self, DemoError> {
        let (ctl, rx) = mpsc::channel::<RelayCtl>();
        let thread = std::thread::Builder::new()
            .name("graspxr-relay".into())
            .spawn(move || {
                let mut writer: Option<(Box<TakeWriter>, u64)> = None;
                let mut failed: Option<TakeError> = None;
                loop {
                    while let Ok(r) = records.pop() {
                        if let Some((w, n)) = &mut writer
                            && failed.is_none()
                        {
                            match w.append(&r) {
                                Ok(()) => *n += 1,
                                Err(e) => failed = Some(e),
                            }
                        }
                    }
                    match rx.try_recv() {
                        Ok(RelayCtl::Start(w)) => {
                            writer = Some((w, 0));
                            failed = None;
                        }
                        Ok(RelayCtl::Stop(reply)) => {
                            let result = match (writer.take(), failed.take()) {
                                (_, Some(e)) => Err(e),
                                (Some((w, n)), None) => {
                                    let path = w.path().to_path_buf();
                                    w.finish().map(|_| (path, n))
                                }
                                (None, None) => Ok((PathBuf::new(), 0)),
                            };
                            let _ = reply.send(result);
                        }
                        Ok(RelayCtl::Quit) | Err(mpsc::TryRecvError::Disconnected) => {
                            if let Some((w, _)) = writer.take() {
                                let _ = w.finish();
                            }
                            return;
                        }
                        Err(mpsc::TryRecvError::Empty) => {}
                    }
                    if records.is_abandoned() && records.is_empty() {
                        if let Some((w, _)) = writer.take() {
                            let _ = w.finish();
                        }
                        return;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            })
            .map_err(|e| DemoError::Io {
                path: "relay thread".into(),
                why: e.to_string(),
            })?;
        Ok(Self {
            ctl,
            thread: Some(thread),
        })
    }
}

impl Drop for RecordRelay {
    fn drop(&mut self) {
        let _ = self.ctl.send(RelayCtl::Quit);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// A take opened for review (A), or compared with it (B).
struct Review {
    take: Take,
    index: usize,
}

impl Review {
    fn open(path: &Path) -> Result<Self, String> {
        let take = Take::open(path).map_err(|e| format!("{}: {e}", path.display()))?;
        if take.frames.is_empty() {
            return Err(format!("{}: the take has no frames", path.display()));
        }
        Ok(Self { take, index: 0 })
    }

    fn duration_s(&self) -> f64 {
        match (self.take.frames.first(), self.take.frames.last()) {
            (Some(a), Some(b)) => b.time_s - a.time_s,
            _ => 0.0,
        }
    }

    /// Moves to the frame `position_s` after the take's first (its last, past the end).
    fn seek(&mut self, position_s: f64) {
        let t0 = self.take.frames.first().map_or(0.0, |f| f.time_s);
        let target = t0 + position_s;
        self.index = self
            .take
            .frames
            .partition_point(|f| f.time_s < target)
            .min(self.take.frames.len().saturating_sub(1));
    }

    fn record(&self) -> Option<&TickRecord> {
        self.take.frames.get(self.index)
    }
}

/// Per-finger normal force magnitudes |f_i · n_i| of a record, newtons (0 out of contact).
fn normal_forces(record: &TickRecord) -> Vec<f64> {
    (0..record.output.n)
        .map(|i| match record.output.contacts[i] {
            Some(c) => record.output.wrenches[i].force.dot(c.normal).abs(),
            None => 0.0,
        })
        .collect()
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

pub struct LiveSession {
    pub model: UiModel,
    pub scene: Scene,
    pub hand: Morphology,
    pub rig: HandRig,
    rt: Option<RtHandle<World>>,
    relay: RecordRelay,
    header: TakeHeader,
    mouse: Option<(MouseMapper, MouseSender)>,
    latest: TickRecord,
    stats: LoopStats,
    sets: Vec<SampleSet>,
    fit: Option<(usize, FitJob)>,
    review: Option<Review>,
    /// Take B, compared with the reviewed take A (only while `review` is open).
    compare: Option<Review>,
    ik: IkSolver,
    /// IK for the hands [`Self::build_frame`] draws (A, A's ghost, B, B's ghost).
    posers: HandPosers,
    takes_dir: PathBuf,
    take_counter: u32,
    /// Last thing that went wrong (shown by the window's status line), one line.
    pub last_error: Option<String>,
}

/// The scripted operator as a calibrated haptic arm: the operator is a person at the scene
/// (its task script is planned in world coordinates from the objects), the device measures
/// their fingertips in its own frame, and [`Calibrated`] maps them back. So the script is
/// expressed in the device frame here — centre c ↦ R⁻¹(c − s·t) for the grasper's scale s
/// (the operator moves 1/s of the grasper, eq 4), directions ↦ R⁻¹·d — and with a correct
/// calibration the session plays out as without one, the forces reaching the operator rotated
/// into its frame exactly as they would reach a real arm.
///
/// `scale` overrides the workspace scale s (the headset's colocated 1: the arm's thimble
/// and the drawn fingertip then coincide).
fn calibrated_operator(
    scene: &Scene,
    hand: Morphology,
    device_to_world: Pose,
    scale: Option<f64>,
) -> Result<Tick<World>, DemoError> {
    let world = World::new(scene)?;
    let shape = scene.task.shape_for(hand);
    let mut config = crate::grasp::pipeline::PipelineConfig::new(shape);
    config.adaptation = false;
    if let Some(s) = scale {
        config.grasper.scale = s;
    }
    let pipeline = demo::pipeline_with(&world, config);
    let scale = pipeline.config().grasper.scale;
    let plan = super::script::plan(scene, &world, &shape)?;
    let to_dev = |c: glam::DVec3| {
        device_to_world.inverse_transform_vector(c - scale * device_to_world.translation)
    };
    let dir = |d: glam::DVec3| device_to_world.inverse_transform_vector(d);
    let mut script = Script::default();
    for (label, step) in &plan.script.steps {
        let step = match *step {
            Step::MoveTo {
                centre,
                aperture,
                duration,
            } => Step::MoveTo {
                centre: to_dev(centre),
                aperture,
                duration,
            },
            Step::Press {
                direction,
                force_n,
                speed,
                timeout,
            } => Step::Press {
                direction: dir(direction),
                force_n,
                speed,
                timeout,
            },
            Step::Slide {
                delta,
                normal,
                force_n,
                duration,
            } => Step::Slide {
                delta: dir(delta),
                normal: dir(normal),
                force_n,
                duration,
            },
            other => other,
        };
        script.push(label, step);
    }
    let defaults = OperatorParams::default();
    let params = OperatorParams {
        scale,
        grasp_axis: dir(plan.grasp_axis),
        pointing: dir(defaults.pointing),
        ..defaults
    };
    let mut operator = ScriptedOperator::new(
        params,
        script,
        to_dev(plan.start_centre),
        plan.start_aperture,
    );
    operator.set_feedback(true);
    Ok(Tick::new(
        pipeline,
        world,
        Box::new(Calibrated::new(operator, device_to_world)),
        TickConfig::default(),
    )?)
}

impl LiveSession {
    pub fn start(opts: &LiveOptions) -> Result<Self, DemoError> {
        let scene = Scene::load(&opts.scene)?;
        let hand = match opts.hand {
            Some(h) => h,
            None => scene.default_hand(),
        };
        let demo_opts = DemoOptions {
            scene: opts.scene.clone(),
            hand: Some(hand),
            adapt: false,
            realtime: true,
            out: opts.takes_dir.clone(),
            rate_hz: opts.rate_hz,
            haptics: true,
            progress: false,
        };
        let shape = scene.task.shape_for(hand);
        let (tick, mouse) = match opts.device {
            LiveDevice::Scripted => match (&opts.calibration, opts.workspace_scale) {
                (None, None) => (demo::build_trial_for_bench(&scene, hand, &demo_opts)?, None),
                (calibration, scale) => {
                    let to_world = match calibration {
                        Some(path) => Calibration::load(path)
                            .map_err(|e| DemoError::Io {
                                path: "--calibration".into(),
                                why: e.to_string(),
                            })?
                            .device_to_world(&default_stage_to_world()),
                        // Uncalibrated: the device frame is the world frame.
                        None => Pose::IDENTITY,
                    };
                    (calibrated_operator(&scene, hand, to_world, scale)?, None)
                }
            },
            LiveDevice::Mouse => {
                let world = World::new(&scene)?;
                let pipeline = demo::pipeline_for(&world, shape, false);
                let scale = pipeline.config().grasper.scale;
                let start = Self::mouse_start(&scene, &world);
                let geometry = MouseGeometry {
                    scale,
                    ..MouseGeometry::default()
                };
                let (device, sender) = MouseDevice::new(geometry, start);
                let tick = Tick::new(
                    pipeline,
                    world,
                    Box::new(device) as Box<dyn HapticDevice>,
                    TickConfig::default(),
                )?;
                (tick, Some((MouseMapper::new(start), sender)))
            }
        };
        Self::from_tick(opts, scene, hand, shape, tick, mouse)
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
        let shape = scene.task.shape_for(hand);
        let world = World::new(&scene)?;
        let mut config = crate::grasp::pipeline::PipelineConfig::new(shape);
        config.grasper.scale = 1.0;
        let pipeline = demo::pipeline_with(&world, config);
        let tick = Tick::new(pipeline, world, device, TickConfig::default())?;
        let mut session = Self::from_tick(opts, scene, hand, shape, tick, None)?;
        session.model.status.device = label;
        Ok(session)
    }

    fn from_tick(
        opts: &LiveOptions,
        scene: Scene,
        hand: Morphology,
        shape: crate::grasp::HandShape,
        tick: Tick<World>,
        mouse: Option<(MouseMapper, MouseSender)>,
    ) -> Result<Self, DemoError> {
        let header = demo::take_header(&scene, hand, &tick.physics, opts.rate_hz);
        let latest = *tick.record();
        let sets = tick
            .physics
            .objects()
            .iter()
            .map(|o| SampleSet::new(o.name.clone(), hand.name(), shape, Default::default()))
            .collect();
        let config = RtConfig {
            rate_hz: opts.rate_hz,
            realtime_priority: opts.realtime_priority,
            stop_when_device_finishes: false,
            ..RtConfig::default()
        };
        let mut handle = runner::spawn(tick, config)?;
        let records = std::mem::replace(&mut handle.records, rtrb::RingBuffer::new(1).1);
        let relay = RecordRelay::spawn(records)?;
        let rig = HandRig::shipped(hand);
        let ik = IkSolver::new(&rig);
        let mut model = UiModel::new(hand, shape);
        model.samples = header
            .objects
            .iter()
            .map(|o| (o.name.clone(), Vec::new()))
            .collect();
        model.selected_object = 1.min(model.samples.len().saturating_sub(1));
        model.status.device = match opts.device {
            LiveDevice::Mouse => "mouse",
            LiveDevice::Scripted => "scripted operator",
        };
        let mut session = Self {
            model,
            scene,
            hand,
            rig,
            rt: Some(handle),
            relay,
            header,
            mouse,
            latest,
            stats: LoopStats::default(),
            sets,
            fit: None,
            review: None,
            compare: None,
            ik,
            posers: HandPosers::default(),
            takes_dir: opts.takes_dir.clone(),
            take_counter: 0,
            last_error: None,
        };
        session.refresh_takes();
        Ok(session)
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

    /// Mouse start: 12 cm above the first dynamic object, hand open.
    fn mouse_start(scene: &Scene, world: &World) -> MouseIntent {
        let target = scene
            .task
            .targets
            .first()
            .and_then(|n| scene.index_of(n))
            .unwrap_or(0);
        let p = world.pose(target).translation;
        MouseIntent {
            centre: p + glam::DVec3::new(0.0, 0.12, 0.0),
            aperture: 0.1,
            roll: 0.0,
        }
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
    /// statistics, drops retired models, advances a review, finishes a hyperparameter fit.
    pub fn pump(&mut self, dt: f64) {
        if let Some(rt) = &mut self.rt {
            self.latest = *rt.snapshot.read();
            self.stats = *rt.stats.read();
            while let Ok(old) = rt.retired.pop() {
                drop(old);
            }
        }
        let (period, jitter, tick) = (
            self.stats.period_wall.summary(),
            self.stats.jitter_wall.summary(),
            self.stats.update_cpu.summary(),
        );
        self.model.status = LoopStatus {
            rate_hz: if period.count > 0 && period.mean_us > 0.0 {
                1e6 / period.mean_us
            } else {
                0.0
            },
            jitter_p99_us: jitter.p99_us,
            tick_p99_us: tick.p99_us,
            contacts: self.latest.output.contacts[..self.latest.output.n]
                .iter()
                .flatten()
                .count(),
            device: self.model.status.device,
        };
        if let Some(review) = &mut self.review
            && let Some(r) = &mut self.model.replay
        {
            if r.playing && dt.is_finite() && dt > 0.0 {
                r.position_s = (r.position_s + dt).min(r.duration_s);
                if r.position_s >= r.duration_s {
                    r.playing = false;
                }
            }
            // A and B in lockstep: the same time since each one's start.
            review.seek(r.position_s);
            if let Some(b) = &mut self.compare {
                b.seek(r.position_s);
            }
        }
        let forces = normal_forces(self.display_record());
        self.model.push_forces(&forces);
        if let Some(b) = self.compare_record() {
            let forces = normal_forces(b);
            self.model.push_compare_forces(&forces);
        }
        if let Some((object, job)) = &mut self.fit
            && let Some(result) = job.try_take()
        {
            let object = *object;
            self.fit = None;
            match result {
                Ok(hyper) => {
                    self.model.hyper = hyper;
                    if let Some(set) = self.sets.get_mut(object) {
                        set.hyper = hyper;
                    }
                    self.install_model(object);
                }
                Err(e) => self.last_error = Some(format!("fit: {e}")),
            }
        }
    }

    /// The record to draw: the live snapshot, or the reviewed take's frame.
    pub fn display_record(&self) -> &TickRecord {
        match &self.review {
            Some(r) if !r.take.frames.is_empty() => &r.take.frames[r.index],
            _ => &self.latest,
        }
    }

    /// Take B's record shown beside A (same time since its start), while comparing.
    pub fn compare_record(&self) -> Option<&TickRecord> {
        self.compare.as_ref().and_then(Review::record)
    }

    /// Whether a take is under review (A), so [`Self::build_frame`] draws it.
    pub fn reviewing(&self) -> bool {
        self.review.is_some()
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
        layers.ghost_hand &= self.review.is_some();
        let a = *self.display_record();
        let b = self.compare_record().copied();
        frame.build_takes(binding, &mut self.posers, &a, b.as_ref(), &layers);
    }

    /// The newest live snapshot.
    pub fn latest(&self) -> &TickRecord {
        &self.latest
    }

    pub fn stats(&self) -> &LoopStats {
        &self.stats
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

    fn command(&mut self, c: Command) {
        if let Some(rt) = &mut self.rt
            && rt.commands.push(c).is_err()
        {
            self.last_error = Some("the loop's command queue is full; try again".into());
        }
    }

    fn install_model(&mut self, object: usize) {
        let Some(set) = self.sets.get(object) else {
            return;
        };
        let model = if set.samples.is_empty() {
            None
        } else {
            match Gpr::from_set(set) {
                Ok(m) => Some(m),
                Err(e) => {
                    self.last_error = Some(format!("{}: {e}", set.object));
                    return;
                }
            }
        };
        self.model.samples[object].1 = set
            .samples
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
            .collect();
        self.command(Command::SetModel { object, model });
    }

    fn samples_path(&self, object: usize) -> PathBuf {
        let name = self
            .sets
            .get(object)
            .map_or("object", |s| s.object.as_str());
        self.takes_dir.join(format!(
            "samples-{}-{}-{name}.json",
            self.scene.name,
            self.hand.name()
        ))
    }

    fn refresh_takes(&mut self) {
        let mut takes: Vec<PathBuf> = std::fs::read_dir(&self.takes_dir)
            .map(|d| {
                d.filter_map(|e| e.ok().map(|e| e.path()))
                    .filter(|p| p.extension().is_some_and(|x| x == "gxtake"))
                    .collect()
            })
            .unwrap_or_default();
        takes.sort();
        self.model.takes = takes;
    }

    /// Carries out the panel's actions. Failures are kept in [`Self::last_error`] (one line)
    /// rather than returned: a bad click must never end the session.
    pub fn apply(&mut self, actions: Vec<UiAction>) {
        for a in actions {
            if let Err(e) = self.apply_one(a) {
                // One line, whatever the error's own formatting.
                let line: Vec<&str> = e.lines().map(str::trim).filter(|l| !l.is_empty()).collect();
                self.last_error = Some(line.join("; "));
            }
        }
    }

    fn apply_one(&mut self, action: UiAction) -> Result<(), String> {
        match action {
            UiAction::SetShape(shape) => self.command(Command::SetShape(shape)),
            UiAction::ResetShape => {
                let shape = self.scene.task.shape_for(self.hand);
                self.model.shape = shape;
                self.command(Command::SetShape(shape));
            }
            UiAction::SetAdaptation(on) => self.command(Command::SetAdaptation(on)),
            UiAction::SetHaptics(on) => self.command(Command::SetHaptics(on)),
            UiAction::SetHyper(h) => {
                let object = self.model.selected_object;
                if let Some(set) = self.sets.get_mut(object) {
                    set.hyper = h;
                }
                self.install_model(object);
            }
            UiAction::FitHyper => {
                let object = self.model.selected_object;
                let set = self.sets.get(object).cloned().ok_or("no object selected")?;
                if set.samples.len() < 2 {
                    return Err(format!(
                        "{}: fitting needs at least 2 shaping samples; add some first",
                        set.object
                    ));
                }
                self.fit = Some((object, spawn_fit(set)));
            }
            UiAction::AddSample { object } => {
                let r = self.latest;
                let out = &r.output;
                let pose = r.objects().get(object).copied().ok_or("no such object")?;
                if !out.contacts[..out.n]
                    .iter()
                    .flatten()
                    .any(|c| c.object == object)
                {
                    return Err("a shaping sample needs a finger touching the object".into());
                }
                let tips: Vec<glam::DVec3> = out.compliant[..out.n]
                    .iter()
                    .map(|p| p.translation)
                    .collect();
                let set = &mut self.sets[object];
                let sample = take_sample(&pose, &out.grasper.pose, &tips, &set.prior)
                    .map_err(|e| e.to_string())?;
                set.samples.push(sample);
                self.install_model(object);
            }
            UiAction::DeleteSample { object, index } => {
                if let Some(set) = self.sets.get_mut(object)
                    && index < set.samples.len()
                {
                    set.samples.remove(index);
                }
                self.install_model(object);
            }
            UiAction::SaveSamples { object } => {
                let path = self.samples_path(object);
                self.sets
                    .get(object)
                    .ok_or("no such object")?
                    .save(&path)
                    .map_err(|e| e.to_string())?;
            }
            UiAction::LoadSamples { object } => {
                let path = self.samples_path(object);
                let set = SampleSet::load(&path).map_err(|e| e.to_string())?;
                if set.prior.n != self.model.shape.n {
                    return Err(format!(
                        "{}: samples are for a {}-finger hand, this is {}",
                        path.display(),
                        set.prior.n,
                        self.model.shape.n
                    ));
                }
                self.model.hyper = set.hyper;
                self.sets[object] = set;
                self.install_model(object);
            }
            UiAction::StartRecording => {
                std::fs::create_dir_all(&self.takes_dir)
                    .map_err(|e| format!("{}: {e}", self.takes_dir.display()))?;
                let path = loop {
                    self.take_counter += 1;
                    let p = self
                        .takes_dir
                        .join(format!("live-{:03}.gxtake", self.take_counter));
                    if !p.exists() {
                        break p;
                    }
                };
                let writer = TakeWriter::create(&path, &self.header).map_err(|e| e.to_string())?;
                self.relay
                    .ctl
                    .send(RelayCtl::Start(Box::new(writer)))
                    .map_err(|_| "the recorder thread has stopped")?;
                self.model.recording = true;
            }
            UiAction::StopRecording => {
                self.stop_recording()?;
            }
            UiAction::OpenTake(k) => {
                let path = self.model.takes.get(k).ok_or("no such take")?.clone();
                let review = Review::open(&path)?;
                self.model.replay = Some(ReplayState {
                    duration_s: review.duration_s(),
                    position_s: 0.0,
                    playing: false,
                });
                // A new take A ends a comparison with the old one.
                self.compare = None;
                self.model.compare = None;
                self.model.reviewed = Some(file_name(&path));
                self.review = Some(review);
            }
            UiAction::CompareTake(k) => {
                let a = self
                    .review
                    .as_ref()
                    .ok_or("open a take for review first, then compare another with it")?;
                let path = self.model.takes.get(k).ok_or("no such take")?.clone();
                let mut b = Review::open(&path)?;
                let (ha, hb) = (&a.take.header, &b.take.header);
                let names = |h: &crate::take::TakeHeader| -> Vec<String> {
                    h.objects.iter().map(|o| o.name.clone()).collect()
                };
                if ha.scene != hb.scene || ha.hand != hb.hand || ha.fingers != hb.fingers {
                    return Err(format!(
                        "{}: take B is scene `{}` with a {}-finger `{}` hand, take A scene `{}` with a {}-finger `{}` hand; compare takes of the same scene and hand",
                        path.display(),
                        hb.scene,
                        hb.fingers,
                        hb.hand,
                        ha.scene,
                        ha.fingers,
                        ha.hand
                    ));
                }
                if names(ha) != names(hb) {
                    return Err(format!(
                        "{}: take B's objects {:?} differ from take A's {:?}",
                        path.display(),
                        names(hb),
                        names(ha)
                    ));
                }
                let duration = a.duration_s().max(b.duration_s());
                if let Some(r) = &mut self.model.replay {
                    r.duration_s = duration;
                    b.seek(r.position_s);
                }
                self.model.compare = Some(CompareView {
                    name: file_name(&path),
                    ..CompareView::default()
                });
                self.compare = Some(b);
            }
            UiAction::StopCompare => {
                self.compare = None;
                self.model.compare = None;
                if let (Some(a), Some(r)) = (&self.review, &mut self.model.replay) {
                    r.duration_s = a.duration_s();
                    r.position_s = r.position_s.min(r.duration_s);
                    if r.position_s >= r.duration_s {
                        r.playing = false;
                    }
                }
            }
            UiAction::PlayPause => {
                if let Some(r) = &mut self.model.replay {
                    if r.position_s >= r.duration_s {
                        r.position_s = 0.0;
                    }
                    r.playing = !r.playing;
                }
            }
            UiAction::Seek(t) => {
                if let Some(r) = &mut self.model.replay {
                    r.position_s = t.clamp(0.0, r.duration_s);
                }
            }
            UiAction::SetOverlays(_) | UiAction::SetDisplay(_) => {}
        }
        Ok(())
    }

    /// Leaves review and shows the live loop again.
    pub fn close_review(&mut self) {
        self.review = None;
        self.compare = None;
        self.model.replay = None;
        self.model.reviewed = None;
        self.model.compare = None;
    }

    fn stop_recording(&mut self) -> Result<Option<(PathBuf, u64)>, String> {
        if !self.model.recording {
            return Ok(None);
        }
        self.model.recording = false;
        let (tx, rx) = mpsc::channel();
        self.relay
            .ctl
            .send(RelayCtl::Stop(tx))
            .map_err(|_| "the recorder thread has stopped")?;
        let done = rx
            .recv_timeout(Duration::from_secs(10))
            .map_err(|_| "the recorder did not finish the take within 10 s")?
            .map_err(|e| e.to_string())?;
        self.refresh_takes();
        Ok(Some(done))
    }

    /// Stops recording (finishing the take) and the loop (device forces go to zero).
    pub fn stop(mut self) -> Result<Option<(PathBuf, u64)>, DemoError> {
        let take = self.stop_recording().map_err(|why| DemoError::Io {
            path: self.takes_dir.display().to_string(),
            why,
        })?;
        if let Some(mut rt) = self.rt.take() {
            let _ = rt.commands.push(Command::Stop);
            rt.join()?;
        }
        Ok(take)
    }
}

impl Drop for LiveSession {
    fn drop(&mut self) {
        if let Some(mut rt) = self.rt.take() {
            let _ = rt.commands.push(Command::Stop);
            let _ = rt.join();
        }
    }
}

/// Where live takes go by default.
pub fn default_takes_dir() -> PathBuf {
    Path::new("out").join("takes")
}
