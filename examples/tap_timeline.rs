//! Diagnostic for Task 3: the first attempt of `study run --task 3 --trials 40 --seed SEED`'s
//! test trials, built as the study builds them and stepped at its 1500 Hz, with the tap's
//! timeline in ms from the onset (one tab-separated line per trial):
//!
//! `id condition object haptic_delay visual_delay detect_frac pre_N detect peak peak_N
//!  first_in_band last_platform_contact liftoff_swing_mN tap_response`
//!
//! `detect` is when the participant noticed the touch-down (its reaction time in the tap
//! step; negative: it "noticed" one before the block reached the platform), `first_in_band`
//! the first return of the block force within 10 % of its pre-tap level, `last_platform_contact`
//! the last tick the block pressed on the platform, `liftoff_swing_mN` the largest departure
//! of the block force in the 0.4 s after that. Offline only: the probe around the operator
//! locks and allocates on every tick, which a real-time device must not.
//!
//! `cargo run --example tap_timeline -- SEED [INDEX,INDEX,…] [CSV_DIR]`; `HD=seconds` and
//! `FRAC=x` fix the haptic delay and the detection fraction for what-if runs. With `CSV_DIR`,
//! each trial's −0.3…1 s around the onset goes to `CSV_DIR/<id>-<condition>.csv`.
use glam::DVec3;
use graspxr::app::demo::pipeline_for;
use graspxr::device::sim::ScriptedOperator;
use graspxr::device::{DeviceFault, HapticDevice};
use graspxr::grasp::shape::Morphology;
use graspxr::rt::tick::{Tick, TickConfig};
use graspxr::sim::{Scene, World};
use graspxr::study::metrics;
use graspxr::study::participant::{Condition, Participant, ParticipantParams};
use graspxr::study::protocol::{Protocol, StudyTask};
use graspxr::types::FingertipInput;
use graspxr::types::TickRecord;
use std::sync::{Arc, Mutex};

#[derive(Clone, Copy, Default)]
struct Row {
    t: f64,
    intent_y: f64,
    reactions: usize,
    squeeze: f64,
    label_tap: bool,
}

struct Probe {
    op: ScriptedOperator,
    log: Arc<Mutex<Vec<Row>>>,
}

impl HapticDevice for Probe {
    fn name(&self) -> &str {
        self.op.name()
    }
    fn read(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault> {
        let r = self.op.read(dt);
        let s = self.op.state();
        self.log.lock().unwrap().push(Row {
            t: s.time_s,
            intent_y: s.centre_intent.y,
            reactions: self.op.reaction_times().len(),
            squeeze: s.felt_squeeze_n,
            label_tap: s.label.starts_with("tap"),
        });
        r
    }
    fn write_forces(&mut self, f: [DVec3; 2]) -> Result<(), DeviceFault> {
        self.op.write_forces(f)
    }
    fn zero_forces(&mut self) {
        self.op.zero_forces()
    }
    fn finished(&self) -> bool {
        self.op.finished()
    }
    fn phase(&self) -> u16 {
        self.op.phase()
    }
    fn phase_label(&self) -> &str {
        self.op.phase_label()
    }
    fn paces_loop(&self) -> bool {
        self.op.paces_loop()
    }
    fn observe(&mut self, seen: &TickRecord) {
        self.op.observe(seen)
    }
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let seed: u64 = args.get(1).map_or(1, |s| s.parse().unwrap());
    let which: Vec<usize> = args.get(2).map_or(vec![0, 1, 2, 3, 4, 5], |s| {
        s.split(',').map(|x| x.parse().unwrap()).collect()
    });
    let csv_dir = args.get(3).cloned();
    let root = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    let scene = Scene::load(&root.join("assets/scenes/tap.toml")).unwrap();
    let objects = scene.task.targets.clone();
    let participant = (seed % u64::from(u32::MAX)) as u32;
    let protocol = Protocol::generate(StudyTask::Tap, &objects, 40, seed, participant).unwrap();
    let mut pp = ParticipantParams::default();
    if let Ok(x) = std::env::var("HD") {
        let x: f64 = x.parse().unwrap();
        pp.haptic_delay_s = graspxr::study::participant::Range::new(x, x);
    }
    if let Ok(x) = std::env::var("FRAC") {
        let x: f64 = x.parse().unwrap();
        pp.tap_detect_frac = graspxr::study::participant::Range::new(x, x);
    }
    let person = Participant::new(pp, seed);
    let specs: Vec<_> = protocol.tests().cloned().collect();
    let assets = graspxr::sim::SceneAssets::build(&scene).unwrap();
    for &i in &which {
        let spec = &specs[i];
        let mut s = scene.clone();
        s.task.targets = vec![spec.object.clone()];
        let world = World::new(&s).unwrap();
        let shape = s.task.shape_for(Morphology::Human);
        let pipeline = pipeline_for(&world, shape, false);
        let config = *pipeline.config();
        let haptics = spec.condition.haptics();
        let variation = spec.variation_for_attempt(1);
        let v = person.trial(3, (variation & 0xffff_ffff) as u32, Condition { haptics });
        let plan =
            graspxr::study::plan_trial(&s, &world, &shape, config.grasper.scale, &v).unwrap();
        let op = v.operator(&plan, &config);
        let max_s = op.max_duration() + 0.5;
        let log = Arc::new(Mutex::new(Vec::new()));
        let k = world.index_of(&spec.object).unwrap();
        let platform = world.index_of("platform").unwrap();
        let sim = World::new(&s).unwrap();
        let mut tick = Tick::new(
            pipeline,
            sim,
            Box::new(Probe {
                op,
                log: log.clone(),
            }),
            TickConfig {
                haptics,
                ..TickConfig::default()
            },
        )
        .unwrap();
        let dt = 1.0 / 1500.0;
        let mut recs = Vec::new();
        let mut pf = Vec::new();
        for _ in 0..(max_s / dt) as usize {
            if tick.device().finished() {
                break;
            }
            recs.push(*tick.step(dt));
            pf.push(tick.physics.contact_force_between(k, platform));
        }
        let log = log.lock().unwrap();
        let (lo, _) = world.objects()[k].bvh.bounds();
        let ctx = graspxr::app::study::context_for(
            &scene,
            &assets,
            StudyTask::Tap,
            Morphology::Human,
            &spec.object,
            &person,
        )
        .unwrap();
        let (outcome, m) = metrics::evaluate(&recs, &ctx);
        let Some(on) = metrics::tap_onset(&recs, &ctx) else {
            println!(
                "{} {} {:?}: no onset ({:?})",
                spec.id(),
                spec.condition.name(),
                spec.object,
                outcome
            );
            let y0 = recs[0].objects[k].translation;
            let touching = |r: &TickRecord| {
                r.output.contacts[..r.output.n]
                    .iter()
                    .filter(|c| c.is_some_and(|c| c.object == k))
                    .count()
            };
            let lifted = recs
                .iter()
                .position(|r| r.objects[k].translation.y - y0.y >= 0.01)
                .unwrap_or(0);
            if let Some(j) = recs
                .iter()
                .skip(lifted)
                .position(|r| touching(r) < 2 && r.objects[k].translation.y - y0.y < 0.005)
                .map(|j| j + lifted)
            {
                let Some(last) = recs[..j].iter().rev().find(|r| touching(r) >= 2) else {
                    continue;
                };
                println!(
                    "   untouched near table at t={:.3} pos {:?} (start {:?}); last held t={:.3} up {:.4} max up {:.4}",
                    recs[j].time_s,
                    recs[j].objects[k].translation,
                    y0,
                    last.time_s,
                    last.objects[k].translation.y - y0.y,
                    recs.iter()
                        .map(|r| r.objects[k].translation.y - y0.y)
                        .fold(0.0f64, f64::max)
                );
            }
            continue;
        };
        let t0 = recs[on].time_s;
        let pre: f64 = {
            let v: Vec<f64> = recs[..on]
                .iter()
                .filter(|r| r.time_s >= t0 - 0.15 && r.time_s <= t0 - 0.05)
                .map(|r| metrics::load_force(r, k))
                .collect();
            v.iter().sum::<f64>() / v.len() as f64
        };
        // detection: first tick in tap step where reactions count rises
        let tap_rows: Vec<&Row> = log.iter().filter(|r| r.label_tap).collect();
        let r0 = tap_rows.first().map_or(0, |r| r.reactions);
        let det = tap_rows.iter().find(|r| r.reactions > r0).map(|r| r.t);
        // intent lowest point (reversal of intent is the detection); fingertip reversal from input
        let tip_y = |r: &TickRecord| 0.5 * (r.input.thumb.y + r.input.index.y);
        let pk = (on..recs.len().min(on + 1500))
            .max_by(|&a, &b| {
                (metrics::load_force(&recs[a], k) - pre)
                    .abs()
                    .total_cmp(&(metrics::load_force(&recs[b], k) - pre).abs())
            })
            .unwrap();
        let liftoff = (on..recs.len()).find(|&i| pf[i] == 0.0 && i > pk);
        let band = 0.1 * pre.abs().max(0.05);
        let first_in =
            (pk..recs.len()).find(|&i| (metrics::load_force(&recs[i], k) - pre).abs() <= band);
        // largest overshoot after lift-off
        let over = liftoff.map(|l| {
            (l..recs.len().min(l + 600))
                .map(|i| metrics::load_force(&recs[i], k) - pre)
                .fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a })
        });
        let contact_ms = {
            let c: Vec<usize> = (0..recs.len())
                .filter(|&i| pf[i] > 0.0 && recs[i].time_s >= t0 - 0.01)
                .collect();
            c.last().map(|&l| (recs[l].time_s - t0) * 1e3)
        };
        let ms = |i: usize| (recs[i].time_s - t0) * 1e3;
        let f = |x: Option<f64>| x.map_or("-".to_string(), |v| format!("{v:.0}"));
        println!(
            "{}\t{}\t{}\t{:.0}\t{:.0}\t{:.2}\t{:.2}\t{}\t{:.0}\t{:.2}\t{}\t{}\t{}\t{}",
            spec.id(),
            if haptics { "H" } else { "V" },
            &spec.object[6..],
            v.haptic_delay_s * 1e3,
            v.visual_delay_s * 1e3,
            v.tap_detect_frac,
            pre,
            f(det.map(|d| (d - t0) * 1e3)),
            ms(pk),
            metrics::load_force(&recs[pk], k) - pre,
            f(first_in.map(ms)),
            f(contact_ms),
            f(over.map(|o| o * 1e3)),
            f(m.tap_response_ms),
        );
        if let Some(dir) = &csv_dir {
            use std::io::Write;
            let mut f =
                std::fs::File::create(format!("{dir}/{}-{}.csv", spec.id(), spec.condition.name()))
                    .unwrap();
            writeln!(
                f,
                "t_ms,load_n,platform_n,grip_n,tip_y_mm,intent_y_mm,block_bottom_y_mm,squeeze_n"
            )
            .unwrap();
            for (i, r) in recs.iter().enumerate() {
                let t = r.time_s - t0;
                if !(-0.3..=1.0).contains(&t) {
                    continue;
                }
                let row = log
                    .iter()
                    .find(|x| (x.t - r.time_s).abs() < 5e-4)
                    .copied()
                    .unwrap_or_default();
                writeln!(
                    f,
                    "{:.0},{:.4},{:.4},{:.4},{:.2},{:.2},{:.2},{:.3}",
                    t * 1e3,
                    metrics::load_force(r, k),
                    pf[i],
                    metrics::grip_force(r, k),
                    tip_y(r) * 1e3,
                    row.intent_y * 1e3,
                    (r.objects[k].translation.y + lo.y) * 1e3,
                    row.squeeze
                )
                .unwrap();
            }
        }
    }
}
