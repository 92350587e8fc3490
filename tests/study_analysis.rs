//! The study tool's analysis side (issue 11): protocol generation, trials.csv round trip,
//! metrics on synthetic ticks with known answers, comparisons, and the plots' pixels.

use glam::DVec3;
use graspxr::grasp::shape::Morphology;
use graspxr::math::Pose;
use graspxr::record::{MAX_OBJECTS, TickRecord};
use graspxr::study::metrics::{self, TrialContext, TrialMetrics};
use graspxr::study::plots::{self, BoxGroup, TraceGroup, condition_colour};
use graspxr::study::protocol::{
    BLOCK_TRIALS, Condition, Outcome, Protocol, Session, StudyTask, TRAINING_TRIALS,
};
use graspxr::study::report::{compare, final_rows};
use graspxr::study::trial::{TrialRow, read_csv, write_csv};
use graspxr::types::{FingertipInput, ObjectLoad, PipelineOutput, ProxyContact, Wrench};
use std::collections::BTreeMap;

/// A fresh directory under the system temp dir, for this test only.
fn tempdir(tag: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("graspxr-study-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn objects() -> Vec<String> {
    vec!["block-100g".into(), "block-300g".into()]
}

#[test]
fn tasks_1_to_3_alternate_haptics_per_block_and_counterbalance_the_first() {
    for participant in [0u32, 1, 2, 3] {
        let p = Protocol::generate(StudyTask::Tap, &objects(), 40, 7, participant).unwrap();
        assert_eq!(p.trials.len(), 40);
        let blocks: BTreeMap<usize, Vec<_>> = p.trials.iter().fold(BTreeMap::new(), |mut m, t| {
            m.entry(t.block).or_insert_with(Vec::new).push(t);
            m
        });
        assert_eq!(blocks.len(), 4);
        for (b, ts) in &blocks {
            assert_eq!(ts.len(), BLOCK_TRIALS);
            assert!(
                ts.iter().all(|t| t.condition == ts[0].condition),
                "block {b} mixes"
            );
            // Objects balanced within a block.
            let light = ts.iter().filter(|t| t.object == "block-100g").count();
            assert_eq!(light, 5, "block {b}");
            let mut pos: Vec<usize> = ts.iter().map(|t| t.trial).collect();
            pos.sort();
            assert_eq!(pos, (1..=10).collect::<Vec<_>>());
        }
        let first = if participant % 2 == 0 {
            Condition::Haptics
        } else {
            Condition::NoHaptics
        };
        let conds: Vec<Condition> = blocks.values().map(|t| t[0].condition).collect();
        let other = if first == Condition::Haptics {
            Condition::NoHaptics
        } else {
            Condition::Haptics
        };
        assert_eq!(conds, vec![first, other, first, other]);
        // Every pair: one trial per condition with the same variation and object.
        let mut pairs: BTreeMap<usize, Vec<_>> = BTreeMap::new();
        for t in &p.trials {
            pairs.entry(t.pair.unwrap()).or_default().push(t);
        }
        assert_eq!(pairs.len(), 20);
        for ts in pairs.values() {
            assert_eq!(ts.len(), 2);
            assert_ne!(ts[0].condition, ts[1].condition);
            assert_eq!(ts[0].variation, ts[1].variation);
            assert_eq!(ts[0].object, ts[1].object);
        }
    }
}

#[test]
fn task_4_adapts_a_seeded_random_half_of_each_block_in_pairs() {
    let p = Protocol::generate(StudyTask::Adapt, &["hourglass".into()], 40, 1, 1).unwrap();
    let training: Vec<_> = p.trials.iter().filter(|t| t.block == 0).collect();
    assert_eq!(training.len(), TRAINING_TRIALS);
    assert!(training.iter().all(|t| t.condition == Condition::Training));
    let tests: Vec<_> = p.tests().collect();
    assert_eq!(tests.len(), 40);
    for b in 1..=4 {
        let block: Vec<_> = tests.iter().filter(|t| t.block == b).collect();
        assert_eq!(block.len(), 10);
        let adaptive = block
            .iter()
            .filter(|t| t.condition == Condition::Adaptive)
            .count();
        assert_eq!(adaptive, 5, "block {b}");
        for t in &block {
            let mate = block
                .iter()
                .find(|u| u.pair == t.pair && u.condition != t.condition)
                .expect("pair inside the block");
            assert_eq!(mate.variation, t.variation);
        }
    }
    // Training variations are not test variations.
    assert!(
        training
            .iter()
            .all(|t| tests.iter().all(|u| u.variation != t.variation))
    );
    // Seeded: the same seed gives the same order, another seed another one.
    let again = Protocol::generate(StudyTask::Adapt, &["hourglass".into()], 40, 1, 1).unwrap();
    assert_eq!(p, again);
    let other = Protocol::generate(StudyTask::Adapt, &["hourglass".into()], 40, 2, 1).unwrap();
    let order = |p: &Protocol| p.tests().map(|t| t.condition).collect::<Vec<_>>();
    assert_ne!(order(&p), order(&other));
}

#[test]
fn too_few_trials_is_a_one_line_error() {
    let e = Protocol::generate(StudyTask::Lift, &objects(), 1, 1, 0).unwrap_err();
    assert!(e.to_string().contains("--trials 1"), "{e}");
}

#[test]
fn a_live_session_repeats_a_failed_trial_once_and_never_names_the_condition() {
    let p = Protocol::generate(StudyTask::Lift, &objects(), 4, 3, 0).unwrap();
    let mut s = Session::new(p);
    let d = s.display();
    assert_eq!(d.counter, "Trial 1 of 2, block 1 of 2");
    for word in ["haptic", "feedback", "adaptive"] {
        assert!(!d.counter.to_lowercase().contains(word));
        assert!(!d.instructions.to_lowercase().contains(word));
    }
    s.finish(Outcome::Failed("dropped".into()));
    assert_eq!(s.current().unwrap().1, 2);
    assert!(s.display().repeat);
    s.finish(Outcome::Failed("dropped".into()));
    let (t, attempt) = s.current().unwrap();
    assert_eq!((t.block, t.trial, attempt), (1, 2, 1));
    for _ in 0..3 {
        s.finish(Outcome::Ok);
    }
    assert!(s.current().is_none());
    assert!(s.display().finished);
    assert_eq!(s.log.len(), 5);
}

fn row(
    block: usize,
    trial: usize,
    attempt: u32,
    c: Condition,
    pair: usize,
    cv: Option<f64>,
) -> TrialRow {
    TrialRow {
        participant: 1,
        block,
        trial,
        attempt,
        condition: c,
        object: "hourglass, \"big\"".into(),
        variation: 12345678901234567890,
        pair: Some(pair),
        outcome: if cv.is_some() {
            Outcome::Ok
        } else {
            Outcome::Failed("no grasp (fewer than two fingertips touched the object)".into())
        },
        repeated: cv.is_none() && attempt == 1,
        take: format!("takes/b{block:02}-t{trial:02}-a{attempt}.gxtake"),
        metrics: TrialMetrics {
            force_balance_cv: cv,
            contact_onset_spread_ms: cv.map(|c| c * 100.0),
            ..TrialMetrics::default()
        },
    }
}

#[test]
fn trials_csv_round_trips_and_keeps_absent_metrics_absent() {
    let dir = tempdir("csv");
    let path = dir.join("trials.csv");
    let rows = vec![
        row(1, 1, 1, Condition::Adaptive, 0, Some(0.123456789012345)),
        row(1, 2, 1, Condition::Default, 0, None),
        row(1, 2, 2, Condition::Default, 0, Some(0.5)),
    ];
    write_csv(&path, &rows).unwrap();
    let back = read_csv(&path).unwrap();
    assert_eq!(back, rows);
    let text = std::fs::read_to_string(&path).unwrap();
    let header = text.lines().next().unwrap();
    assert!(header.starts_with(
        "participant,block,trial,attempt,condition,object,variation,pair,outcome,repeated,take,"
    ));
    // The failed row's metric cells are empty, not 0.
    let failed = text.lines().nth(2).unwrap();
    assert!(failed.contains("failed: no grasp"), "{failed}");
    assert!(failed.ends_with(",,,,,,,,,,"), "{failed}");
    // A broken file names the line.
    std::fs::write(&path, text.replace("adaptive", "sometimes")).unwrap();
    let e = read_csv(&path).unwrap_err().to_string();
    assert!(e.contains("line 2") && e.contains("sometimes"), "{e}");
}

#[test]
fn comparisons_pair_by_variation_use_final_attempts_and_exclude_absent_metrics() {
    // 4 pairs; pair 3's default trial failed twice (absent): 3 pairs are tested.
    let a = [0.30, 0.25, 0.35, 0.2];
    let b = [0.50, 0.45, 0.52, 0.0];
    let mut rows = Vec::new();
    for i in 0..4 {
        rows.push(row(1, 2 * i + 1, 1, Condition::Adaptive, i, Some(a[i])));
        if i == 3 {
            rows.push(row(1, 2 * i + 2, 1, Condition::Default, i, None));
            rows.push(row(1, 2 * i + 2, 2, Condition::Default, i, None));
        } else if i == 0 {
            // A failed first attempt, then the repeat that counts.
            rows.push(row(1, 2 * i + 2, 1, Condition::Default, i, None));
            rows.push(row(1, 2 * i + 2, 2, Condition::Default, i, Some(b[i])));
        } else {
            rows.push(row(1, 2 * i + 2, 1, Condition::Default, i, Some(b[i])));
        }
    }
    let finals = final_rows(&rows);
    assert_eq!(finals.len(), 8);
    let c = compare(
        &finals,
        "force_balance_cv",
        Condition::Adaptive,
        Condition::Default,
    );
    assert!(c.paired);
    assert_eq!((c.n_a, c.n_b), (3, 3));
    let ma = (0.30 + 0.25 + 0.35) / 3.0;
    let mb = (0.50 + 0.45 + 0.52) / 3.0;
    assert!((c.mean_a.unwrap() - ma).abs() < 1e-12);
    assert!((c.mean_b.unwrap() - mb).abs() < 1e-12);
    assert!((c.effect.unwrap() - (ma - mb) / mb).abs() < 1e-12);
    // Differences −0.20, −0.20, −0.17: t = mean/(sd/√3) with df 2.
    let d = [-0.20f64, -0.20, -0.17];
    let m = d.iter().sum::<f64>() / 3.0;
    let sd = (d.iter().map(|x| (x - m).powi(2)).sum::<f64>() / 2.0).sqrt();
    assert!((c.t.unwrap() - m / (sd / 3f64.sqrt())).abs() < 1e-9);
    assert!(c.p_value.unwrap() < 0.01, "{:?}", c.p_value);
    let json = serde_json::to_value(&c).unwrap();
    for k in [
        "metric", "a", "b", "mean_a", "mean_b", "n_a", "n_b", "paired", "effect", "p_value",
    ] {
        assert!(json.get(k).is_some(), "report.json comparison lacks {k}");
    }
    assert_eq!(json["a"], "adaptive");
    assert_eq!(json["b"], "default");
}

// --- metrics on synthetic ticks -------------------------------------------------------

const DT: f64 = 0.001;

/// A tick at `t` with `fingers` of a 5-finger hand touching object 1 with `normal_n` each
/// (finger i's force scaled by `share[i]`), carrying `load_n` upward, object 1 at height `y`.
fn tick(t: f64, share: &[f64], normal_n: f64, load_n: f64, y: f64) -> TickRecord {
    let mut out = PipelineOutput::empty(Morphology::Human.default_shape());
    let touching = share.iter().filter(|s| **s > 0.0).count().max(1) as f64;
    for (i, &s) in share.iter().enumerate() {
        if s <= 0.0 {
            continue;
        }
        let n = if i == 0 { DVec3::X } else { DVec3::NEG_X };
        out.contacts[i] = Some(ProxyContact {
            object: 1,
            normal: n,
            point: DVec3::ZERO,
            depth: 0.0,
            sliding: false,
            twisting: false,
        });
        out.wrenches[i] = Wrench {
            force: n * normal_n * s,
            torque: DVec3::ZERO,
        };
        out.loads[i] = Some(ObjectLoad {
            object: 1,
            force: DVec3::Y * load_n / touching,
            torque: DVec3::ZERO,
            point: DVec3::ZERO,
        });
    }
    let mut objects = [Pose::IDENTITY; MAX_OBJECTS];
    objects[1] = Pose::from_translation(DVec3::new(0.0, y, 0.0));
    TickRecord {
        tick: (t / DT).round() as u64,
        time_s: t,
        phase: 0,
        input: FingertipInput {
            thumb: DVec3::ZERO,
            index: DVec3::ZERO,
            index_dir: None,
        },
        output: out,
        applied_forces: [DVec3::ZERO; 2],
        object_count: 2,
        objects,
    }
}

fn ctx(task: StudyTask) -> TrialContext {
    TrialContext {
        task,
        target: 1,
        mass_kg: 0.1,
        gravity: 9.81,
        lift_height_m: 0.10,
        hold_s: 1.0,
        target_bottom_offset_m: 0.025,
        target_local_bounds: None,
        platform_top_m: Some(0.06),
        platform_top_xz: None,
        phase_labels: vec!["reach".into(), "lift".into(), "hold".into(), "place".into()],
    }
}

#[test]
fn lift_metrics_give_the_known_grip_load_ratio_cv_and_onset_spread() {
    // 0–0.5 s: free. Fingers touch one after another (thumb at 0.5 s, then one every 10 ms).
    // 0.6–1.6 s lift at 0.1 m/s; 1.6–3.6 s hold at 0.1 m: GF 3 N over LF 0.981 N.
    let weight = 0.1 * 9.81;
    let share_hold = [2.0, 1.0, 1.0, 0.5, 0.5]; // CV of [2,1,1,.5,.5]·k
    let mut recs = Vec::new();
    for i in 0..4000 {
        let t = i as f64 * DT;
        let (share, y, phase): (Vec<f64>, f64, u16) = if t < 0.5 {
            (vec![0.0; 5], 0.0, 0)
        } else if t < 0.6 {
            let k = ((t - 0.5) / 0.01).floor() as usize;
            (
                (0..5).map(|j| if j <= k { 1.0 } else { 0.0 }).collect(),
                0.0,
                0,
            )
        } else if t < 1.6 {
            (share_hold.to_vec(), 0.1 * (t - 0.6), 1)
        } else if t < 3.6 {
            (share_hold.to_vec(), 0.1, 2)
        } else {
            (share_hold.to_vec(), 0.1, 3)
        };
        // Σ normal = normal_n·Σshare = 5 N·... pick normal so ΣGF = 3 N in the hold.
        let gf_unit = 3.0 / share_hold.iter().sum::<f64>();
        let mut r = tick(t, &share, gf_unit, if t >= 0.6 { weight } else { 0.0 }, y);
        r.phase = phase;
        recs.push(r);
    }
    let (o, m) = metrics::evaluate(&recs, &ctx(StudyTask::Lift));
    assert_eq!(o, Outcome::Ok);
    let r = m.grip_load_ratio.unwrap();
    assert!((r - 3.0 / weight).abs() < 1e-9, "GF/LF {r}");
    let f = [2.0, 1.0, 1.0, 0.5, 0.5];
    let mean = 1.0;
    let cv = (f.iter().map(|x: &f64| (x - mean).powi(2)).sum::<f64>() / 5.0).sqrt() / mean;
    assert!((m.force_balance_cv.unwrap() - cv).abs() < 1e-9);
    let spread = m.contact_onset_spread_ms.unwrap();
    assert!((spread - 40.0).abs() < 1.01, "spread {spread}");
    let v = m.lift_peak_velocity_m_s.unwrap();
    assert!((v - 0.1).abs() < 1e-6, "lift velocity {v}");
    assert!(m.tap_response_ms.is_none() && m.scratch_force_mean_n.is_none());
}

#[test]
fn a_grasp_that_did_not_happen_fails_with_absent_metrics() {
    let recs: Vec<TickRecord> = (0..1000)
        .map(|i| tick(i as f64 * DT, &[1.0, 0.0, 0.0, 0.0, 0.0], 1.0, 0.0, 0.0))
        .collect();
    let (o, m) = metrics::evaluate(&recs, &ctx(StudyTask::Adapt));
    assert!(
        matches!(o, Outcome::Failed(ref w) if w.starts_with("no grasp")),
        "{o:?}"
    );
    assert_eq!(m.force_balance_cv, None);
    assert_eq!(m.contact_onset_spread_ms, None);
    assert_eq!(m.grip_load_ratio, None);
}

#[test]
fn tap_response_runs_from_onset_to_the_force_back_within_10_percent() {
    // Carried at 0.10 m (block bottom 0.075 m), lowered at 0.15 m/s to the platform (bottom
    // at 0.06 m) reached at t = 1.0 s (onset is 0.5 mm before: 3.3 ms early); the hand force drops from +w to −2 N, and recovers linearly
    // from t = 1.05 s to t = 1.25 s back to +w: back within 10 % at 1.25 − 0.2·0.1·w/(w+2).
    let w = 0.981;
    let mut recs = Vec::new();
    for i in 0..2000 {
        let t = i as f64 * DT;
        let y = if t < 0.2 {
            0.025
        } else if t < 0.5 {
            0.025 + 0.075 * (t - 0.2) / 0.3
        } else if t < 0.9 {
            0.1
        } else if t < 1.0 {
            0.1 - 0.015 * (t - 0.9) / 0.1
        } else {
            0.085
        };
        let f = if t < 1.0 {
            w
        } else if t < 1.05 {
            -2.0
        } else if t < 1.25 {
            -2.0 + (w + 2.0) * (t - 1.05) / 0.2
        } else {
            w
        };
        recs.push(tick(t, &[1.0, 1.0, 0.0, 0.0, 0.0], 2.0, f, y));
    }
    let (o, m) = metrics::evaluate(&recs, &ctx(StudyTask::Tap));
    assert_eq!(o, Outcome::Ok);
    let onset_t = recs[metrics::tap_onset(&recs, &ctx(StudyTask::Tap)).unwrap()].time_s;
    assert!((onset_t - 1.0).abs() < 4.5e-3, "onset {onset_t}");
    // Back within 0.1·w of w: (w − f) ≤ 0.1 w ⇔ t ≥ 1.25 − 0.2·0.1w/(w + 2).
    let expect_ms = (1.25 - 0.2 * 0.1 * w / (w + 2.0) - onset_t) * 1e3;
    let got = m.tap_response_ms.unwrap();
    assert!(
        (got - expect_ms).abs() < 1.5,
        "response {got} ms, expected {expect_ms}"
    );
    assert!((m.tap_peak_force_n.unwrap() - (w + 2.0)).abs() < 1e-9);
}

#[test]
fn scratch_force_mean_sd_and_time_to_steady() {
    // Touch at 0.2 s with 1.0 N decaying linearly to a steady 0.3 N at 0.5 s, held to 1.7 s.
    let mut recs = Vec::new();
    for i in 0..2000 {
        let t = i as f64 * DT;
        let f = if !(0.2..=1.7).contains(&t) {
            0.0
        } else if t < 0.5 {
            1.0 - 0.7 * (t - 0.2) / 0.3
        } else {
            0.3
        };
        // The index (finger 1 of a five-finger hand) scratches; a thumb resting on the
        // surface from 1.0 s is not the measured fingertip and must not count.
        let share = if f > 0.0 && t >= 1.0 {
            [0.7, 1.0, 0.0, 0.0, 0.0]
        } else if f > 0.0 {
            [0.0, 1.0, 0.0, 0.0, 0.0]
        } else {
            [0.0; 5]
        };
        let mut r = tick(t, &share, f, 0.0, 0.0);
        // The sliding `hold` step (label index 2) spans the contact.
        r.phase = if t < 0.2 {
            0
        } else if t <= 1.7 {
            2
        } else {
            3
        };
        recs.push(r);
    }
    let (o, m) = metrics::evaluate(&recs, &ctx(StudyTask::Scratch));
    assert_eq!(o, Outcome::Ok);
    let f: Vec<f64> = recs
        .iter()
        .map(|r| metrics::scratch_force(r, 1))
        .filter(|&x| x > 0.0)
        .collect();
    let mean = f.iter().sum::<f64>() / f.len() as f64;
    assert!((m.scratch_force_mean_n.unwrap() - mean).abs() < 1e-12);
    // One fingertip's force: the steady part is 0.3 N, not the 0.51 N of index + thumb.
    let steady: Vec<f64> = recs
        .iter()
        .filter(|r| (1.0..=1.7).contains(&r.time_s))
        .map(|r| metrics::scratch_force(r, 1))
        .collect();
    assert!(
        steady.iter().all(|&x| (x - 0.3).abs() < 1e-12),
        "{steady:?}"
    );
    assert!((metrics::grip_force(&recs[1200], 1) - 0.51).abs() < 1e-12);
    assert!(m.scratch_force_sd_n.unwrap() > 0.1);
    assert!((m.scratch_contact_s.unwrap() - 1.5).abs() < 2e-3);
    // Within 25 % of 0.3 N (0.375 N) once 1 − 0.7 (t − 0.2)/0.3 ≤ 0.375: t − 0.2 = 0.268 s.
    let tts = m.scratch_time_to_steady_ms.unwrap();
    assert!((tts - 268.0).abs() < 1.5, "time to steady {tts}");
}

// --- plots ------------------------------------------------------------------------------

fn rgb(img: &image_pixels::Image, x: i32, y: i32) -> [u8; 3] {
    img.at(x as u32, y as u32)
}

mod image_pixels {
    /// A decoded RGB PNG.
    pub struct Image {
        pub w: u32,
        pub h: u32,
        pub data: Vec<u8>,
        pub channels: usize,
    }
    impl Image {
        pub fn open(path: &std::path::Path) -> Image {
            let dec =
                png::Decoder::new(std::io::BufReader::new(std::fs::File::open(path).unwrap()));
            let mut rd = dec.read_info().unwrap();
            let mut buf = vec![0; rd.output_buffer_size().unwrap()];
            let info = rd.next_frame(&mut buf).unwrap();
            let channels = info.color_type.samples();
            Image {
                w: info.width,
                h: info.height,
                data: buf[..info.buffer_size()].to_vec(),
                channels,
            }
        }
        pub fn at(&self, x: u32, y: u32) -> [u8; 3] {
            let i = (y as usize * self.w as usize + x as usize) * self.channels;
            [self.data[i], self.data[i + 1], self.data[i + 2]]
        }
    }
}

#[test]
fn trace_plot_draws_each_condition_mean_where_the_data_says() {
    let dir = tempdir("traces");
    let path = dir.join("traces.png");
    let mk = |level: f64, wobble: f64| {
        (0..5)
            .map(|k| metrics::Trace {
                t: (0..=200).map(|i| i as f64 * 0.01).collect(),
                v: (0..=200)
                    .map(|_| level + wobble * (k as f64 - 2.0))
                    .collect(),
            })
            .collect::<Vec<_>>()
    };
    let (ha, nh) = (mk(1.0, 0.1), mk(3.0, 0.2));
    let frame = plots::trace_plot(
        &path,
        "test",
        "t (s)",
        "F (N)",
        &[
            TraceGroup {
                label: "haptics",
                colour: condition_colour("haptics"),
                traces: ha.iter().collect(),
            },
            TraceGroup {
                label: "no_haptics",
                colour: condition_colour("no_haptics"),
                traces: nh.iter().collect(),
            },
        ],
    )
    .unwrap();
    let img = image_pixels::Image::open(&path);
    assert_eq!((img.w, img.h), (900, 560));
    let c = |n: &str| {
        let c = condition_colour(n);
        [c.0, c.1, c.2]
    };
    // The mean lines (1.0 and 3.0) at t = 0.5 s, exactly the condition colours.
    let (x, y1) = frame.to_pixel(0.5, 1.0);
    let (_, y3) = frame.to_pixel(0.5, 3.0);
    assert_eq!(rgb(&img, x, y1), c("haptics"));
    assert_eq!(rgb(&img, x, y3), c("no_haptics"));
    // Halfway between, no data: neither colour.
    let (_, y2) = frame.to_pixel(0.5, 2.0);
    let mid = rgb(&img, x, y2);
    assert_ne!(mid, c("haptics"));
    assert_ne!(mid, c("no_haptics"));
    // Inside no_haptics' quartile band (3.0 ± 0.2) but off the mean: a light tint of orange.
    let (_, yb) = frame.to_pixel(0.5, 3.15);
    let band = rgb(&img, x, yb);
    assert!(
        band[0] > band[2] && band != c("no_haptics") && band != [255, 255, 255],
        "{band:?}"
    );
}

#[test]
fn box_plot_draws_the_median_line_at_the_median() {
    let dir = tempdir("box");
    let path = dir.join("box.png");
    let a = [0.2, 0.25, 0.3, 0.35, 0.4];
    let b = [0.5, 0.6, 0.7, 0.8, 0.9];
    let frame = plots::box_plot(
        &path,
        "CV",
        "CV",
        &[
            BoxGroup {
                label: "adaptive",
                colour: condition_colour("adaptive"),
                values: &a,
            },
            BoxGroup {
                label: "default",
                colour: condition_colour("default"),
                values: &b,
            },
        ],
    )
    .unwrap();
    let img = image_pixels::Image::open(&path);
    for (i, median, q3) in [(0.0, 0.3, 0.35), (1.0, 0.7, 0.8)] {
        let (x, y) = frame.to_pixel(i, median);
        assert_eq!(rgb(&img, x, y), [0, 0, 0], "median of box {i}");
        // Between the median and Q3: the box's fill, not black.
        let (_, yq) = frame.to_pixel(i, 0.5 * (median + q3));
        let fill = rgb(&img, x, yq);
        assert_ne!(fill, [0, 0, 0]);
        assert_ne!(fill, [255, 255, 255]);
        // Above Q3 by a margin (whisker region at the box's centre line only): beside it, white.
        let (_, ya) = frame.to_pixel(i, q3 + 0.02);
        assert_eq!(rgb(&img, x + 40, ya), [255, 255, 255]);
    }
}

/// A block force that only swings through the 10 % band (a bounce) has not recovered: the
/// response ends where the force enters the band and stays there for 50 ms.
#[test]
fn a_tap_force_swinging_through_the_band_is_not_back() {
    let w = 0.981;
    let mut recs = Vec::new();
    for i in 0..2000 {
        let t = i as f64 * DT;
        let y = if t < 0.2 {
            0.025
        } else if t < 0.5 {
            0.025 + 0.075 * (t - 0.2) / 0.3
        } else if t < 0.9 {
            0.1
        } else if t < 1.0 {
            0.1 - 0.015 * (t - 0.9) / 0.1
        } else {
            0.085
        };
        // After onset: 2 N below, a 20 ms pass through w at 1.10 s, 1.5 w until 1.30 s,
        // then back at w for good.
        let f = if t < 1.0 {
            w
        } else if t < 1.1 {
            -2.0
        } else if t < 1.12 {
            w
        } else if t < 1.3 {
            1.5 * w
        } else {
            w
        };
        recs.push(tick(t, &[1.0, 1.0, 0.0, 0.0, 0.0], 2.0, f, y));
    }
    let c = ctx(StudyTask::Tap);
    let (o, m) = metrics::evaluate(&recs, &c);
    assert_eq!(o, Outcome::Ok);
    let onset_t = recs[metrics::tap_onset(&recs, &c).unwrap()].time_s;
    let got = m.tap_response_ms.unwrap();
    let expect = (1.3 - onset_t) * 1e3;
    assert!(
        (got - expect).abs() < 1.5,
        "response {got} ms, expected {expect} (not the 20 ms pass at 1.10 s)"
    );
    // A force that never settles back within the take: absent, not a number.
    let never: Vec<TickRecord> = recs
        .iter()
        .map(|r| {
            let mut r = *r;
            if r.time_s >= 1.3 {
                r = tick(r.time_s, &[1.0, 1.0, 0.0, 0.0, 0.0], 2.0, 1.5 * w, 0.085);
            }
            r
        })
        .collect();
    let (o, m) = metrics::evaluate(&never, &c);
    assert_eq!(o, Outcome::Ok);
    assert_eq!(m.tap_response_ms, None);
    assert!(m.tap_peak_force_n.is_some());
}

/// Tap onset needs the block over the platform's top face: lowered to the top's height
/// beside the platform (the way back to its start, after turning back early) it has not
/// tapped, and the trial fails as "never reached the platform", not "dropped"; over the face
/// the same heights give the onset as before; a block let go in the air was dropped.
#[test]
fn a_block_at_the_platform_height_beside_it_has_not_tapped() {
    let w = 0.981;
    // Lifted at x = 0 to 0.10 m, moved to x = `x_at_top` (a platform spans x 0.02–0.18),
    // lowered until its bottom is at the top's 0.06 m (t = 1.0 s), carried back to x = 0
    // and set down on the table by 1.4 s; the fingers let go at `release` s (falling to the
    // table within 0.1 s when that is in the air).
    let trial = |x_at_top: f64, release: f64| -> Vec<TickRecord> {
        (0..2000)
            .map(|i| {
                let t = i as f64 * DT;
                let (mut y, x) = if t < 0.2 {
                    (0.025, 0.0)
                } else if t < 0.5 {
                    (0.025 + 0.075 * (t - 0.2) / 0.3, 0.0)
                } else if t < 0.9 {
                    (0.1, x_at_top * (t - 0.5) / 0.4)
                } else if t < 1.0 {
                    (0.1 - 0.015 * (t - 0.9) / 0.1, x_at_top)
                } else if t < 1.2 {
                    (0.085, x_at_top)
                } else if t < 1.4 {
                    let u = (t - 1.2) / 0.2;
                    (0.085 - 0.06 * u, x_at_top * (1.0 - u))
                } else {
                    (0.025, 0.0)
                };
                let held = t < release;
                if !held && release < 1.4 {
                    y = 0.025 + (0.1f64 - 0.025) * (1.0 - (t - release) / 0.1).max(0.0);
                }
                let touch: &[f64] = if held {
                    &[1.0, 1.0, 0.0, 0.0, 0.0]
                } else {
                    &[0.0; 5]
                };
                let mut r = tick(t, touch, 2.0, if held { w } else { 0.0 }, y);
                r.objects[1] = Pose::from_translation(DVec3::new(x, y, 0.0));
                r
            })
            .collect()
    };
    let c = TrialContext {
        platform_top_xz: Some([[0.02, -0.08], [0.18, 0.08]]),
        ..ctx(StudyTask::Tap)
    };
    let beside = trial(-0.2, 1.5);
    assert_eq!(metrics::tap_onset(&beside, &c), None);
    let (o, m) = metrics::evaluate(&beside, &c);
    assert_eq!(
        o,
        Outcome::Failed("no tap (the block never reached the platform)".into())
    );
    assert_eq!(m.tap_response_ms, None);
    // Let go in the air on the way (0.7 s, 0.1 m up): dropped.
    let (o, _) = metrics::evaluate(&trial(-0.2, 0.7), &c);
    assert_eq!(
        o,
        Outcome::Failed("no tap (the block was dropped while carried to the platform)".into())
    );
    // Over the face (x = 0.1): the onset at the same height, 3.3 ms before 1.0 s.
    let over = trial(0.1, 1.5);
    let on = metrics::tap_onset(&over, &c).expect("onset over the platform");
    assert!(
        (over[on].time_s - 1.0).abs() < 4.5e-3,
        "{}",
        over[on].time_s
    );
    // Straddling the edge (centre 1 cm outside the face): without bounds only the origin
    // is known, and it is not over the face; a 5 cm block's footprint is.
    let edge = trial(0.01, 1.5);
    assert_eq!(metrics::tap_onset(&edge, &c), None);
    let c_box = TrialContext {
        target_local_bounds: Some([[-0.025; 3], [0.025; 3]]),
        ..c.clone()
    };
    assert!(metrics::tap_onset(&edge, &c_box).is_some());
}
