//! The simulated participant (issue 11 item 2) in whole simulated trials: grip/load ratios of
//! lifts (scaling with weight, inversely with friction, harder without touch), grasps that
//! actually happen on the shipped scenes, generated awkward meshes and the YCB scans, and a
//! perceiving operator that still never touches the heap on the real-time path.

use graspxr::app::demo::pipeline_for;
use graspxr::grasp::shape::Morphology;
use graspxr::record::TickRecord;
use graspxr::rt::alloc_count::{self, RtAllocCounter};
use graspxr::rt::runner;
use graspxr::rt::tick::{Tick, TickConfig};
use graspxr::sim::{Scene, World};
use graspxr::study::participant::{Condition, Participant, ParticipantParams, TrialVariation};
use graspxr::study::plan::{Plan, hold_windows, plan_trial};
use std::path::{Path, PathBuf};

#[global_allocator]
static ALLOC: RtAllocCounter = RtAllocCounter;

const RATE_HZ: f64 = 1000.0;

fn scenes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes")
}

struct Trial {
    records: Vec<TickRecord>,
    plan: Plan,
    world: World,
}

fn run_trial(scene: &Scene, hand: Morphology, v: &TrialVariation) -> Trial {
    let world = World::new(scene).unwrap_or_else(|e| panic!("{}: {e}", scene.name));
    let shape = scene.task.shape_for(hand);
    let pipeline = pipeline_for(&world, shape, false);
    let config = *pipeline.config();
    let plan = plan_trial(scene, &world, &shape, config.grasper.scale, v).unwrap();
    let operator = v.operator(&plan, &config);
    let sim = World::new(scene).unwrap();
    let mut tick = Tick::new(
        pipeline,
        sim,
        Box::new(operator),
        TickConfig {
            haptics: v.condition.haptics,
            ..TickConfig::default()
        },
    )
    .unwrap();
    let mut records = Vec::new();
    runner::run_offline(&mut tick, 1.0 / RATE_HZ, 200_000, |r| records.push(*r));
    Trial {
        records,
        plan,
        world,
    }
}

/// Mean Σ normal force on object `k` over its hold window / its weight, and the mean
/// number of fingers touching it then.
fn hold_ratio(t: &Trial, k: usize) -> Option<(f64, f64)> {
    let (_, (a, b)) = *hold_windows(&t.records, &t.plan)
        .iter()
        .find(|(o, _)| *o == k)?;
    let (mut sum, mut touching, mut count) = (0.0, 0.0, 0usize);
    for r in t.records.iter().filter(|r| r.time_s >= a && r.time_s <= b) {
        count += 1;
        for i in 0..r.output.n {
            if let Some(c) = r.output.contacts[i].filter(|c| c.object == k) {
                sum += r.output.wrenches[i].force.dot(c.normal).max(0.0);
                touching += 1.0;
            }
        }
    }
    let w = t.world.objects()[k].mass_kg * 9.81;
    (count > 0).then(|| (sum / count as f64 / w, touching / count as f64))
}

fn lifted(t: &Trial, k: usize) -> f64 {
    let y0 = t.records[0].objects[k].translation.y;
    t.records
        .iter()
        .map(|r| r.objects[k].translation.y - y0)
        .fold(0.0, f64::max)
}

fn mean_sd(xs: &[f64]) -> (f64, f64) {
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let v = xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() - 1).max(1) as f64;
    (m, v.sqrt())
}

fn block_scene(mu: f64) -> Scene {
    let text = std::fs::read_to_string(scenes().join("lift-block.toml")).unwrap();
    let text = text.replace(
        "friction = { static = 0.9, dynamic = 0.7, torsional = 0.5 }",
        &format!(
            "friction = {{ static = {mu}, dynamic = {}, torsional = 0.5 }}",
            0.8 * mu
        ),
    );
    Scene::from_toml(&text, &scenes().join("lift-block.toml")).unwrap()
}

/// Σn/W of the 100 g and 300 g blocks over `n` participants' first trial.
fn block_ratios(scene: &Scene, haptics: bool, n: u64) -> (Vec<f64>, Vec<f64>) {
    let (mut light, mut heavy) = (Vec::new(), Vec::new());
    for seed in 0..n {
        let v =
            Participant::new(ParticipantParams::default(), seed).trial(1, 0, Condition { haptics });
        let t = run_trial(scene, Morphology::Human, &v);
        let world = &t.world;
        for (name, out) in [("block-100g", &mut light), ("block-300g", &mut heavy)] {
            let k = world.index_of(name).unwrap();
            // A dropped block is a failed trial: it has no hold ratio (absent, not 0).
            if lifted(&t, k) < 0.08 {
                eprintln!(
                    "seed {seed} haptics {haptics}: {name} not lifted ({:.3} m): failed trial",
                    lifted(&t, k)
                );
                continue;
            }
            let (ratio, fingers) = hold_ratio(&t, k).expect("a hold");
            // Fewer than two fingers on it over the hold: it fell out after rising (the
            // study's "dropped during the hold"), a failed trial too.
            if fingers < 2.0 {
                eprintln!(
                    "seed {seed} haptics {haptics}: {name} dropped during the hold ({fingers:.2} fingers): failed trial"
                );
                continue;
            }
            out.push(ratio);
        }
    }
    assert!(
        light.len() + heavy.len() > n as usize,
        "haptics {haptics}: most lifts failed ({} of {})",
        2 * n as usize - light.len() - heavy.len(),
        2 * n
    );
    (light, heavy)
}

#[test]
fn grip_load_ratio_is_in_the_westling_johansson_range_and_follows_weight_and_friction() {
    let scene = block_scene(0.9);
    let (light, heavy) = block_ratios(&scene, true, 6);
    let (ml, sl) = mean_sd(&light);
    let (mh, sh) = mean_sd(&heavy);
    eprintln!("haptics, μ 0.9: Σn/W 100 g {ml:.2} ± {sl:.2}, 300 g {mh:.2} ± {sh:.2}");
    // The policy alone: Σn/W = 1/(μ(1 − m)), m ∈ [0.1, 0.4] → 1.23–1.85 at μ 0.9 (W&J's
    // sandpaper-like range, two digits: Σn = 2·GF); an expected weight up to 20 % high and
    // catch-up responses to the proxies' local slips at lift-off raise it. Today's demo
    // operator: 7.6.
    for r in light.iter().chain(&heavy) {
        assert!((1.0..=5.0).contains(r), "Σn/W {r:.2} outside 1–5");
    }
    // Upper bound 4.0 (was 3.5): since the hand also settles across the grasp axis before the
    // lift (`OperatorParams::settle_across`), more of the four fingers reach the block at the
    // same felt squeeze (the device feels two points, eq 12), which raises Σn: measured
    // 3.11 → 3.27 (100 g) and 3.49 → 3.73 (300 g), 11 of 12 lifts held either way.
    assert!(
        (1.2..=4.0).contains(&ml) && (1.2..=4.0).contains(&mh),
        "mean Σn/W {ml:.2}, {mh:.2} outside 1.2–4.0"
    );
    // Grip scales with load: the 300 g block is held ~3× as hard in newtons.
    assert!(
        mh * 3.0 > 2.0 * ml,
        "grip does not scale with weight: {ml:.2} vs {mh:.2}"
    );

    let slippery = block_scene(0.45);
    let (light2, heavy2) = block_ratios(&slippery, true, 6);
    let (ml2, _) = mean_sd(&light2);
    let (mh2, _) = mean_sd(&heavy2);
    eprintln!("haptics, μ 0.45: Σn/W 100 g {ml2:.2}, 300 g {mh2:.2}");
    // Σn/W where the squeeze reaches the operator's cap (80 % of the device force limit,
    // S ≈ σ̄·Σn): a grip the arm cannot render is never asked for.
    let cap = |kg: f64| {
        0.8 * graspxr::rt::safety::SafetyLimits::default().max_force_n / 0.5 / (kg * 9.81)
    };
    eprintln!(
        "squeeze cap: Σn/W {:.2} (100 g), {:.2} (300 g)",
        cap(0.1),
        cap(0.3)
    );
    assert!(
        ml2 > 1.5 * ml,
        "grip does not rise as friction halves: {ml:.2}→{ml2:.2}"
    );
    assert!(
        mh2 > 1.5 * mh || mh2 > 0.85 * cap(0.3),
        "grip does not rise as friction halves: {mh:.2}→{mh2:.2} (cap {:.2})",
        cap(0.3)
    );

    let (light3, heavy3) = block_ratios(&scene, false, 6);
    let (ml3, sl3) = mean_sd(&light3);
    let (mh3, sh3) = mean_sd(&heavy3);
    eprintln!("vision only, μ 0.9: Σn/W 100 g {ml3:.2} ± {sl3:.2}, 300 g {mh3:.2} ± {sh3:.2}");
    assert!(
        ml3 > ml && mh3 > mh,
        "without touch the grip is not harder: {ml:.2}/{ml3:.2}, {mh:.2}/{mh3:.2}"
    );
}

#[test]
fn a_trial_varies_with_the_seed_and_repeats_with_it() {
    let scene = Scene::load(&scenes().join("lift-block.toml")).unwrap();
    let run = |seed| {
        let v = Participant::new(ParticipantParams::default(), seed).trial(
            1,
            2,
            Condition { haptics: true },
        );
        run_trial(&scene, Morphology::Human, &v)
    };
    let (a, b, c) = (run(3), run(3), run(4));
    assert_eq!(a.records.len(), b.records.len());
    let last = |t: &Trial| t.records.last().unwrap().objects[1].translation;
    assert_eq!(last(&a), last(&b), "same seed, same trial");
    let ends_apart = (a.records.len() as f64 - c.records.len() as f64).abs() / RATE_HZ;
    let tip = |t: &Trial, i: usize| t.records[i.min(t.records.len() - 1)].input.thumb;
    let apart = (tip(&a, 1500) - tip(&c, 1500)).length();
    assert!(
        ends_apart > 0.05 || apart > 0.002,
        "different seeds, same trial: {ends_apart} s, {apart} m"
    );
}

#[test]
fn the_perceiving_operator_touches_no_heap_on_the_real_time_path() {
    let scene = Scene::load(&scenes().join("tap.toml")).unwrap();
    for haptics in [true, false] {
        let v =
            Participant::new(ParticipantParams::default(), 1).trial(3, 0, Condition { haptics });
        let world = World::new(&scene).unwrap();
        let shape = scene.task.shape_for(Morphology::Human);
        let pipeline = pipeline_for(&world, shape, false);
        let config = *pipeline.config();
        let plan = plan_trial(&scene, &world, &shape, config.grasper.scale, &v).unwrap();
        let operator = v.operator(&plan, &config);
        let mut tick = Tick::new(
            pipeline,
            world,
            Box::new(operator),
            TickConfig {
                haptics,
                ..TickConfig::default()
            },
        )
        .unwrap();
        rapier3d_f64::parry::query::epa::reserve_thread_scratch();
        let dt = 1.0 / 1500.0;
        tick.step(dt);
        let (ticks, heap) =
            alloc_count::measure(|| runner::run_offline(&mut tick, dt, 10_000_000, |_| {}));
        assert!(ticks > 1000 && tick.device().finished());
        let heap = heap.expect("the counting allocator is installed");
        assert!(
            heap.is_zero(),
            "haptics {haptics}: {heap:?} over {ticks} ticks"
        );
    }
}

/// A scene holding one mesh (or generated shape) lying at `rotation_deg`, for planning.
fn object_scene(name: &str, shape: &str, rotation_deg: [f64; 3], y: f64, mass: f64) -> Scene {
    let text = format!(
        "name = \"{name}\"\nhands = [\"human\", \"tripod\"]\n\n[[object]]\nname = \"{name}\"\n\
         mass_kg = {mass}\nposition = [0.0, {y}, 0.0]\nrotation_deg = [{}, {}, {}]\n\
         shape = {shape}\n\n[task]\nkind = \"lift\"\ntargets = [\"{name}\"]\n\
         lift_height_m = 0.10\nhold_s = 1.0\n",
        rotation_deg[0], rotation_deg[1], rotation_deg[2]
    );
    Scene::from_toml(&text, &scenes().join("generated.toml"))
        .unwrap_or_else(|e| panic!("{name}: {e}\n{text}"))
}

/// Grasp outcome of one trial: fingers touching the target when the hold starts, and lift.
fn grasp_outcome(scene: &Scene, hand: Morphology, v: &TrialVariation) -> (usize, f64) {
    let t = run_trial(scene, hand, v);
    let k = t.plan.targets[0];
    let touching = t
        .records
        .iter()
        .map(|r| {
            r.output.contacts[..r.output.n]
                .iter()
                .filter(|c| c.is_some_and(|c| c.object == k))
                .count()
        })
        .max()
        .unwrap_or(0);
    (touching, lifted(&t, k))
}

fn assert_grasps(scene: &Scene, what: &str) {
    for (i, v) in [
        TrialVariation::none(),
        Participant::new(ParticipantParams::default(), 11).trial(4, 0, Condition { haptics: true }),
        Participant::new(ParticipantParams::default(), 12).trial(4, 1, Condition { haptics: true }),
    ]
    .iter()
    .enumerate()
    {
        let (touching, lift) = grasp_outcome(scene, Morphology::Human, v);
        eprintln!("{what} trial {i}: {touching} fingers touched, lifted {lift:.3} m");
        assert!(
            touching >= 2,
            "{what} trial {i}: the hand never grasped it ({touching} fingers touched)"
        );
    }
}

#[test]
fn grasps_happen_on_generated_awkward_objects() {
    let cases = [
        (
            "box-rotated",
            "{ type = \"box\", half_extents = [0.045, 0.02, 0.025] }",
            [0.0, 37.0, 0.0],
            0.02,
        ),
        (
            "box-tilted",
            "{ type = \"box\", half_extents = [0.03, 0.03, 0.03] }",
            [0.0, 45.0, 35.26],
            0.052,
        ),
        (
            "hourglass-lying",
            "{ type = \"hourglass\" }",
            [0.0, 30.0, 90.0],
            0.04,
        ),
    ];
    for (name, shape, rot, y) in cases {
        let scene = object_scene(name, shape, rot, y, 0.08);
        assert_grasps(&scene, name);
    }
    // A ring standing on its rim (9.4 cm across, 2.4 cm thick) and one lying flat: the
    // hand must close across the rim, not on the hole.
    let ring = torus_obj(0.035, 0.012);
    let shape = format!(
        "{{ type = \"mesh\", path = \"{}\", scale = 1.0 }}",
        ring.display()
    );
    assert_grasps(
        &object_scene("ring-standing", &shape, [90.0, 0.0, 0.0], 0.047, 0.08),
        "ring standing",
    );
    assert_grasps(
        &object_scene("ring-lying", &shape, [0.0, 0.0, 0.0], 0.012, 0.08),
        "ring lying",
    );
}

/// A closed torus mesh in the XZ plane (OBJ, in a temp file).
fn torus_obj(major: f64, minor: f64) -> PathBuf {
    use std::fmt::Write;
    let (nu, nv) = (48, 16);
    let mut s = String::new();
    for i in 0..nu {
        let u = std::f64::consts::TAU * i as f64 / nu as f64;
        for j in 0..nv {
            let w = std::f64::consts::TAU * j as f64 / nv as f64;
            let r = major + minor * w.cos();
            let _ = writeln!(s, "v {} {} {}", r * u.cos(), minor * w.sin(), r * u.sin());
        }
    }
    let id = |i: usize, j: usize| (i % nu) * nv + (j % nv) + 1;
    for i in 0..nu {
        for j in 0..nv {
            let (a, b, c, d) = (id(i, j), id(i + 1, j), id(i + 1, j + 1), id(i, j + 1));
            let _ = writeln!(s, "f {a} {d} {c}\nf {a} {c} {b}");
        }
    }
    let path = std::env::temp_dir().join(format!("graspxr-ring-{}.obj", std::process::id()));
    std::fs::write(&path, s).unwrap();
    path
}

#[test]
fn grasps_happen_on_the_ycb_scans() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/assets/objects");
    if !dir.is_dir() {
        eprintln!(
            "skipped: {} is absent (the YCB scans live in the shared assets folder)",
            dir.display()
        );
        return;
    }
    // (file, scale to 3–12 cm, rotation, height of the origin).
    let cases = [
        ("ycb_025_mug/textured.obj", 1.0, [-90.0, 0.0, 0.0], 0.0),
        ("ycb_025_mug/textured.obj", 1.0, [0.0, 0.0, 0.0], 0.03),
        ("pybullet_mug/mug.obj", 1.0, [-90.0, 0.0, 0.0], 0.0),
        (
            "ycb_006_mustard_bottle/textured.obj",
            0.6,
            [-90.0, 0.0, 0.0],
            0.0,
        ),
        (
            "ycb_036_wood_block/textured.obj",
            0.5,
            [-90.0, 0.0, 0.0],
            0.0,
        ),
    ];
    for (file, scale, rot, y) in cases {
        let path = dir.join(file);
        let shape = format!(
            "{{ type = \"mesh\", path = \"{}\", scale = {scale} }}",
            path.display()
        );
        let scene = object_scene("scan", &shape, rot, y, 0.1);
        assert_grasps(&scene, &format!("{file} rot {rot:?}"));
    }
}
