//! `graspxr study run` / `study report`: the paper's Tasks 1–4 (§6.2) performed by the
//! simulated participant under a [`Protocol`], one take per attempt, `trials.csv`,
//! `study.json`, then the report.
//!
//! Trials are independent of each other: each builds its own world, pipeline and
//! participant from the scene and the trial's variation, so they run on worker threads and
//! the results do not depend on how many. The one dependency is Task 4's model: the
//! training grasps run first and their samples shape every adaptive trial.

use crate::app::demo::{load_library, pipeline_for, take_header};
use crate::grasp::adapt::{Gpr, Learner, SampleLibrary};
use crate::grasp::shape::Morphology;
use crate::record::TickRecord;
use crate::rt::tick::{Tick, TickConfig};
use crate::sim::{Scene, SceneAssets, TaskKind, World};
use crate::study::metrics::{self, TrialContext, TrialMetrics};
use crate::study::participant::{self, Participant, ParticipantParams};
use crate::study::protocol::{self, Condition, Outcome, Protocol, StudyTask, TrialSpec};
use crate::study::report::{self, META_FILE, Report, StudyMeta, TRIALS_FILE};
use crate::study::trial::{TrialRow, write_csv};
use crate::take::format::TakeWriter;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Rate of the logged takes (the paper recorded at 100 Hz).
pub const LOG_RATE_HZ: f64 = 100.0;

/// A take logs every this-many-th tick of a loop at `rate_hz` ([`LOG_RATE_HZ`]; every tick
/// of a loop slower than that). The metrics are computed on every tick, before this.
pub fn log_stride(rate_hz: f64) -> u64 {
    (rate_hz / LOG_RATE_HZ).round().max(1.0) as u64
}

#[derive(Clone, Debug)]
pub struct StudyOptions {
    pub task: StudyTask,
    pub scene: PathBuf,
    pub hand: Option<Morphology>,
    pub trials: usize,
    pub seed: u64,
    pub out: PathBuf,
    /// Task 4: shape adaptive trials from this sample file instead of training grasps.
    pub samples: Option<PathBuf>,
    pub rate_hz: f64,
    pub threads: usize,
    pub progress: bool,
}

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error(transparent)]
    Scene(#[from] crate::sim::SceneError),
    #[error(transparent)]
    Sim(#[from] crate::sim::SimError),
    #[error(transparent)]
    Plan(#[from] crate::study::PlanError),
    #[error(transparent)]
    Take(#[from] crate::take::TakeError),
    #[error(transparent)]
    Tick(#[from] crate::rt::tick::TickError),
    #[error(transparent)]
    Adapt(#[from] crate::grasp::adapt::AdaptError),
    #[error(transparent)]
    Protocol(#[from] protocol::ProtocolError),
    #[error(transparent)]
    Csv(#[from] crate::study::trial::CsvError),
    #[error(transparent)]
    Report(#[from] report::ReportError),
    #[error(transparent)]
    Demo(#[from] crate::app::demo::DemoError),
    #[error("{scene}: a `{kind}` scene cannot run Task {task}; pass --scene with a {want} task")]
    WrongTask {
        scene: String,
        kind: String,
        task: u32,
        want: &'static str,
    },
    #[error("{scene}: declares hands [{declared}], not `{asked}`; pick one of those with --hand")]
    Hand {
        scene: String,
        declared: String,
        asked: String,
    },
    #[error("{path}: {why}")]
    Io { path: String, why: String },
}

fn io_err(path: &Path, e: impl std::fmt::Display) -> StudyError {
    StudyError::Io {
        path: path.display().to_string(),
        why: e.to_string(),
    }
}

/// The scene restricted to one target (the other objects stay where they are).
pub fn scene_for(scene: &Scene, task: StudyTask, object: &str) -> Scene {
    let mut s = scene.clone();
    if task != StudyTask::Scratch {
        s.task.targets = vec![object.to_string()];
    }
    s
}

/// The measures' context for `object`.
pub fn context_for(
    scene: &Scene,
    assets: &Arc<SceneAssets>,
    task: StudyTask,
    hand: Morphology,
    object: &str,
    person: &Participant,
) -> Result<TrialContext, StudyError> {
    let s = scene_for(scene, task, object);
    let world = World::with_assets(&s, assets.clone())?;
    // A varied trial's plan: its step labels are every varied trial's (the `react` step
    // first), which is what the records' phase indices count.
    let v = person.trial(
        task.number() as u8,
        0,
        participant::Condition { haptics: true },
    );
    let shape = s.task.shape_for(hand);
    let scale = pipeline_for(&world, shape, false).config().grasper.scale;
    let plan = crate::study::plan_trial(&s, &world, &shape, scale, &v)?;
    let k = world.index_of(object).unwrap_or(0);
    // The eight corners of object i's local bounding box, in the world.
    let world_corners = |i: usize| {
        let (lo, hi) = world.objects()[i].bvh.bounds();
        let pose = world.pose(i);
        (0..8).map(move |c| {
            pose.transform_point(glam::DVec3::new(
                if c & 1 == 0 { lo.x } else { hi.x },
                if c & 2 == 0 { lo.y } else { hi.y },
                if c & 4 == 0 { lo.z } else { hi.z },
            ))
        })
    };
    let world_y_range = |i: usize| {
        world_corners(i).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), q| {
            (a.min(q.y), b.max(q.y))
        })
    };
    let platform = plan.contact_pair.filter(|(a, b)| a != b).map(|(_, p)| p);
    let platform_top = platform.map(|p| world_y_range(p).1);
    // The platform's top face, horizontally: its world bounding box in x and z.
    let platform_top_xz = platform.map(|p| {
        world_corners(p).fold([[f64::INFINITY; 2], [f64::NEG_INFINITY; 2]], |[l, h], q| {
            [
                [l[0].min(q.x), l[1].min(q.z)],
                [h[0].max(q.x), h[1].max(q.z)],
            ]
        })
    });
    Ok(TrialContext {
        task,
        target: k,
        mass_kg: world.objects()[k].mass_kg,
        gravity: -scene.gravity.y,
        lift_height_m: scene.task.lift_height_m,
        hold_s: scene.task.hold_s,
        target_bottom_offset_m: world.pose(k).translation.y - world_y_range(k).0,
        target_local_bounds: Some({
            let (lo, hi) = world.objects()[k].bvh.bounds();
            [lo.to_array(), hi.to_array()]
        }),
        platform_top_m: platform_top,
        platform_top_xz,
        phase_labels: plan.script.steps.iter().map(|(l, _)| l.clone()).collect(),
    })
}

/// What one attempt produced besides its outcome and metrics.
struct Attempt {
    metrics: TrialMetrics,
    take: String,
    /// The full-rate ticks, kept for training grasps only (the learner reads them).
    records: Vec<TickRecord>,
}

struct Shared<'a> {
    scene: &'a Scene,
    assets: &'a Arc<SceneAssets>,
    hand: Morphology,
    opts: &'a StudyOptions,
    contexts: &'a BTreeMap<String, TrialContext>,
    /// Task 4's model per object name.
    models: BTreeMap<String, Gpr>,
    person: Participant,
}

/// One attempt's tick as the simulated participant performs it (the study and a live
/// `run --study` with the scripted operator build it the same way), its measures' context
/// and its longest duration, seconds.
#[allow(clippy::too_many_arguments)]
pub fn attempt_tick(
    scene: &Scene,
    assets: &Arc<SceneAssets>,
    hand: Morphology,
    task: StudyTask,
    person: &Participant,
    model: Option<&Gpr>,
    base: &TrialContext,
    spec: &TrialSpec,
    attempt: u32,
) -> Result<(Tick<World>, TrialContext, f64), StudyError> {
    let scene = scene_for(scene, task, &spec.object);
    let world = World::with_assets(&scene, assets.clone())?;
    let shape = scene.task.shape_for(hand);
    let mut pipeline = pipeline_for(&world, shape, model.is_some());
    let mut ctx = base.clone();
    if let Some(model) = model {
        pipeline.set_model(ctx.target, Some(model.clone()));
    }
    let haptics = spec.condition.haptics();
    // The participant's variation for this attempt: the same variation under either
    // condition draws the same motor choices; the condition changes only the senses.
    let variation = spec.variation_for_attempt(attempt);
    let v = person.trial(
        task.number() as u8,
        (variation & 0xffff_ffff) as u32,
        participant::Condition { haptics },
    );
    let config = *pipeline.config();
    let plan = crate::study::plan_trial(&scene, &world, &shape, config.grasper.scale, &v)?;
    let operator = v.operator(&plan, &config);
    ctx.phase_labels = plan.script.steps.iter().map(|(l, _)| l.clone()).collect();
    let max_s = operator.max_duration() + 0.5;
    let tick = Tick::new(
        pipeline,
        world,
        Box::new(operator),
        TickConfig {
            haptics,
            ..TickConfig::default()
        },
    )?;
    Ok((tick, ctx, max_s))
}

fn run_attempt(
    sh: &Shared,
    spec: &TrialSpec,
    attempt: u32,
) -> Result<(Outcome, Attempt), StudyError> {
    let opts = sh.opts;
    let scene = scene_for(sh.scene, opts.task, &spec.object);
    // A training grasp is shaped by what the training grasps before it taught (self-sampling,
    // §8): the force-balance correction of φ (balance.rs) is one damped, linearised step per
    // grasp, so it converges only if each grasp is measured under the previous correction.
    // With every training grasp on θ_d (as before), six samples held six copies of the first
    // step and the pawn's adaptive CV stopped at −27 %.
    let model = (spec.condition.adaptive() || spec.condition == Condition::Training)
        .then(|| sh.models.get(&spec.object))
        .flatten();
    let (mut tick, ctx, max_s) = attempt_tick(
        sh.scene,
        sh.assets,
        sh.hand,
        opts.task,
        &sh.person,
        model,
        &sh.contexts[&spec.object],
        spec,
        attempt,
    )?;
    let take_rel = format!("takes/{}-a{attempt}.gxtake", spec.id());
    let take_path = opts.out.join(&take_rel);
    let mut header = take_header(&scene, sh.hand, &tick.physics, LOG_RATE_HZ);
    header.notes = format!(
        "study task {} participant {} block {} trial {} attempt {} condition {} object {}",
        opts.task.number(),
        opts.seed,
        spec.block,
        spec.trial,
        attempt,
        spec.condition.name(),
        spec.object
    );
    if take_path.exists() {
        std::fs::remove_file(&take_path).map_err(|e| io_err(&take_path, e))?;
    }
    let mut writer = TakeWriter::create(&take_path, &header)?;
    let dt = 1.0 / opts.rate_hz;
    let every = log_stride(opts.rate_hz);
    let max_ticks = (max_s * opts.rate_hz) as u64;
    let mut records: Vec<TickRecord> = Vec::with_capacity(max_ticks as usize);
    let training = spec.condition == Condition::Training;
    for i in 0..max_ticks {
        if tick.device().finished() {
            break;
        }
        let r = *tick.step(dt);
        if i % every == 0 {
            writer.append(&r)?;
        }
        records.push(r);
    }
    writer.finish()?;
    let (outcome, metrics) = metrics::evaluate(&records, &ctx);
    if opts.progress {
        eprintln!(
            "  {} attempt {attempt} {:<10} {:<12} {}",
            spec.id(),
            spec.condition.name(),
            spec.object,
            outcome.label()
        );
    }
    Ok((
        outcome,
        Attempt {
            metrics,
            take: take_rel,
            records: if training { records } else { Vec::new() },
        },
    ))
}

/// The scene's task kind must be the study task's.
pub fn check_task(scene: &Scene, task: StudyTask) -> Result<(), StudyError> {
    let (want, name) = match task {
        StudyTask::Lift | StudyTask::Adapt => (TaskKind::Lift, "lift"),
        StudyTask::Scratch => (TaskKind::Scratch, "scratch"),
        StudyTask::Tap => (TaskKind::Tap, "tap"),
    };
    if scene.task.kind != want {
        return Err(StudyError::WrongTask {
            scene: scene.source.display().to_string(),
            kind: format!("{:?}", scene.task.kind).to_lowercase(),
            task: task.number(),
            want: name,
        });
    }
    Ok(())
}

/// Runs the protocol, writes takes, `trials.csv` and `study.json`, then the report.
pub fn run(opts: &StudyOptions) -> Result<Report, StudyError> {
    let scene = Scene::load(&opts.scene)?;
    check_task(&scene, opts.task)?;
    let hand = opts.hand.unwrap_or_else(|| scene.default_hand());
    if !scene.hands.contains(&hand) {
        return Err(StudyError::Hand {
            scene: scene.source.display().to_string(),
            declared: scene
                .hands
                .iter()
                .map(|h| h.name())
                .collect::<Vec<_>>()
                .join(", "),
            asked: hand.name().to_string(),
        });
    }
    let takes = opts.out.join("takes");
    std::fs::create_dir_all(&takes).map_err(|e| io_err(&takes, e))?;
    let assets = SceneAssets::build(&scene)?;
    let objects: Vec<String> = match opts.task {
        StudyTask::Scratch => vec![scene.task.surface.clone().unwrap_or_default()],
        _ => scene.task.targets.clone(),
    };
    let participant = (opts.seed % u64::from(u32::MAX)) as u32;
    let protocol = Protocol::generate(opts.task, &objects, opts.trials, opts.seed, participant)?;
    let person = Participant::new(ParticipantParams::default(), opts.seed);
    let mut contexts = BTreeMap::new();
    for o in &objects {
        contexts.insert(
            o.clone(),
            context_for(&scene, &assets, opts.task, hand, o, &person)?,
        );
    }
    let mut shared = Shared {
        scene: &scene,
        assets: &assets,
        hand,
        opts,
        contexts: &contexts,
        models: BTreeMap::new(),
        person,
    };
    let mut rows: Vec<TrialRow> = Vec::new();
    let to_row = |spec: &TrialSpec, attempt: u32, outcome: &Outcome, a: &Attempt| {
        TrialRow::of_attempt(
            participant,
            spec,
            attempt,
            outcome.clone(),
            a.take.clone(),
            a.metrics.clone(),
        )
    };
    let run_specs =
        |sh: &Shared, specs: &[TrialSpec]| {
            protocol::run_all(&protocol, specs, opts.threads, |spec, n| match run_attempt(
                sh, spec, n,
            ) {
                Ok((o, a)) => (o, Ok(a)),
                Err(e) => (Outcome::Failed(e.to_string()), Err(e)),
            })
        };

    // Task 4: the model first, from a sample file or from the training grasps. Training is
    // sequential: each grasp is shaped by what the grasps before it taught (§8), then the
    // model is frozen for the test trials, none of which it learnt from.
    let mut adaptation = None;
    if opts.task == StudyTask::Adapt {
        let training: Vec<TrialSpec> = if opts.samples.is_some() {
            Vec::new()
        } else {
            protocol
                .trials
                .iter()
                .filter(|t| t.block == 0)
                .cloned()
                .collect()
        };
        let mut notes = Vec::new();
        for object in &objects {
            let ctx = &contexts[object];
            let library = match &opts.samples {
                Some(path) => load_library(path, object, hand, &scene)?,
                None => SampleLibrary::new(object.clone(), hand.name(), scene.task.shape_for(hand)),
            };
            let loaded = library.len();
            let mut learner = Learner::new(library, ctx.target)?;
            let mine: Vec<&TrialSpec> = training.iter().filter(|t| &t.object == object).collect();
            for spec in &mine {
                if let Some(m) = learner.model() {
                    shared.models.insert(object.clone(), m);
                }
                let mut learnt = false;
                for n in 1..=2u32 {
                    let (o, a) = run_attempt(&shared, spec, n)?;
                    if o.is_ok() {
                        learnt = learner.learn(&a.records)?.is_some();
                    }
                    rows.push(to_row(spec, n, &o, &a));
                    if o.is_ok() {
                        break;
                    }
                }
                if opts.progress {
                    eprintln!(
                        "  training {}: {} samples{}",
                        spec.id(),
                        learner.library.len(),
                        if learnt {
                            ""
                        } else {
                            " (no stable grasp to sample)"
                        }
                    );
                }
            }
            if !mine.is_empty() {
                let path = opts.out.join(format!("samples-{object}.json"));
                learner.library.save(&path)?;
                notes.push(format!(
                    "{} samples of `{object}` learnt from {} training grasps (block 0) → {}",
                    learner.library.len(),
                    mine.len(),
                    path.display()
                ));
            } else if let Some(path) = &opts.samples {
                notes.push(format!(
                    "{loaded} samples of `{object}` loaded from {}",
                    path.display()
                ));
            }
            match learner.model() {
                Some(m) => {
                    shared.models.insert(object.clone(), m);
                }
                None => {
                    shared.models.remove(object);
                    notes.push(format!(
                        "no model for `{object}`: adaptive trials ran on θ_d"
                    ));
                }
            }
        }
        // Held out by construction: the model is frozen before any test trial runs, test
        // trials' ticks are never given to the learner, and their variations (approach,
        // timing, grip) are other draws than the training grasps'.
        let trained: std::collections::BTreeSet<u64> = training
            .iter()
            .flat_map(|t| [t.variation_for_attempt(1), t.variation_for_attempt(2)])
            .collect();
        let shared_variations = protocol
            .tests()
            .filter(|t| {
                trained.contains(&t.variation_for_attempt(1))
                    || trained.contains(&t.variation_for_attempt(2))
            })
            .count();
        notes.push(format!(
            "the model was frozen after the training grasps; every test trial is held out (never sampled; {shared_variations} of {} test trials share a training grasp's variation)",
            protocol.tests().count()
        ));
        adaptation = Some(notes.join("; "));
    }

    let tests: Vec<TrialSpec> = protocol.tests().cloned().collect();
    if opts.progress {
        eprintln!(
            "task {}: {} trials on {} ({} worker threads)",
            opts.task.number(),
            tests.len(),
            scene.name,
            opts.threads
        );
    }
    for (spec, n, o, a) in run_specs(&shared, &tests) {
        let a = a?;
        rows.push(to_row(&spec, n, &o, &a));
    }
    write_csv(&opts.out.join(TRIALS_FILE), &rows)?;
    let meta = StudyMeta {
        task: opts.task,
        scene: scene.name.clone(),
        hand: hand.name().to_string(),
        participant: format!("simulated (seed {})", opts.seed),
        rate_hz: opts.rate_hz,
        log_rate_hz: LOG_RATE_HZ,
        protocol,
        contexts,
        adaptation,
    };
    let meta_path = opts.out.join(META_FILE);
    let json = serde_json::to_string_pretty(&meta).map_err(|e| io_err(&meta_path, e))?;
    std::fs::write(&meta_path, json).map_err(|e| io_err(&meta_path, e))?;
    Ok(report::report(&opts.out)?)
}

/// One line per comparison, for the terminal.
pub fn human(r: &Report) -> String {
    use std::fmt::Write;
    let mut s = format!(
        "task {} on {} ({} hand): {} attempts, {} repeated, {} trials failed\n",
        r.task, r.scene, r.hand, r.attempts, r.repeated, r.failed_trials
    );
    let f = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.4}"));
    for c in &r.comparisons {
        let _ = writeln!(
            s,
            "  {:<26} {} {} (n {}) vs {} {} (n {}): effect {} p {}{}",
            c.metric,
            c.a,
            f(c.mean_a),
            c.n_a,
            c.b,
            f(c.mean_b),
            c.n_b,
            c.effect
                .map_or("–".to_string(), |e| format!("{:+.1} %", e * 100.0)),
            f(c.p_value),
            if c.paired { " (paired)" } else { "" }
        );
    }
    s
}

/// The panel's "Study" section for a live participant: instructions and the counter, never
/// the condition (the same [`protocol::Session`] a live `graspxr run` steps through).
pub fn participant_view(session: &protocol::Session) -> crate::ui::StudyView {
    let d = session.display();
    crate::ui::StudyView::Participant {
        instructions: d.instructions.to_string(),
        counter: d.counter,
        repeat: d.repeat,
        running: None,
    }
}

/// The panel's "Study" section for reviewing a study directory: its comparisons and one
/// line per `trials.csv` row.
pub fn results_view(dir: &Path) -> Result<crate::ui::StudyView, StudyError> {
    let meta = report::load_meta(dir)?;
    let rows = crate::study::trial::read_csv(&dir.join(TRIALS_FILE))?;
    let finals = report::final_rows(&rows);
    let (a, b) = meta.task.conditions();
    let f = |v: Option<f64>| v.map_or("–".to_string(), |x| format!("{x:.3}"));
    let comparisons = metrics::compared_metrics(meta.task)
        .iter()
        .map(|m| {
            let c = report::compare(&finals, m, a, b);
            format!(
                "{m}: {} {} vs {} {} (n {}/{}), effect {}, p {}",
                c.a,
                f(c.mean_a),
                c.b,
                f(c.mean_b),
                c.n_a,
                c.n_b,
                c.effect
                    .map_or("–".to_string(), |e| format!("{:+.0} %", e * 100.0)),
                f(c.p_value)
            )
        })
        .collect();
    let trials = rows
        .iter()
        .map(|r| {
            let shown: Vec<String> = metrics::compared_metrics(meta.task)
                .iter()
                .filter_map(|m| r.metrics.get(m).map(|v| format!("{m} {v:.3}")))
                .collect();
            format!(
                "b{} t{} a{} {} {} {} {}",
                r.block,
                r.trial,
                r.attempt,
                r.condition.name(),
                r.object,
                r.outcome.label(),
                shown.join(" ")
            )
        })
        .collect();
    Ok(crate::ui::StudyView::Results {
        title: format!(
            "Task {} on {} ({})",
            meta.task.number(),
            meta.scene,
            meta.hand
        ),
        comparisons,
        trials,
    })
}
