//! Continuous self-sampling in a live session (§8, issue 11 item 4): the scripted operator
//! lifts the hourglass in an in-process live session; the frame thread's snapshots feed the
//! object's sample gate, the completed grasp gives its sample (the closing and the lift are
//! rejected, counted by reason), the library and the model the loop receives grow, the
//! real-time thread allocates nothing, and the learnt library is written at exit beside the
//! takes. A live Task 4 learns from its practice block only and runs its adaptive test trials
//! on exactly that model. Waits are on conditions with generous timeouts.

use graspxr::app::live::study::{StudyMode, StudySetup};
use graspxr::app::live::{LiveDevice, LiveOptions, LiveSession};
use graspxr::grasp::adapt::SampleLibrary;
use graspxr::rt::alloc_count::{AllocCounts, RtAllocCounter};
use graspxr::study::protocol::{Condition, StudyTask};
use graspxr::study::trial::read_csv;
use std::path::PathBuf;
use std::time::{Duration, Instant};

#[global_allocator]
static ALLOC: RtAllocCounter = RtAllocCounter;

/// Generous: the debug build runs the hourglass in real time on a shared, loaded machine.
const TIMEOUT: Duration = Duration::from_secs(600);

/// One live session at a time: each runs a 1 kHz real-time loop, and three of them on a
/// 2-core machine preempt each other past the 5 ms watchdog. A stall zeroes the device
/// forces (as it must), the scripted operator feels its grip vanish and squeezes, and the
/// hold these tests sample is no longer still.
static ONE_SESSION: std::sync::Mutex<()> = std::sync::Mutex::new(());

fn one_session() -> std::sync::MutexGuard<'static, ()> {
    ONE_SESSION.lock().unwrap_or_else(|e| e.into_inner())
}

fn options(tag: &str) -> LiveOptions {
    let dir = std::env::temp_dir().join(format!("graspxr-selfsample-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    LiveOptions {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/hourglass.toml"),
        hand: None,
        device: LiveDevice::Scripted,
        rate_hz: 1000.0,
        takes_dir: dir.join("takes"),
        // As `graspxr run` does: other processes (a parallel build, other test binaries)
        // must not preempt the loop past its watchdog.
        realtime_priority: true,
        calibration: None,
        workspace_scale: None,
        samples: None,
        study: None,
        self_sampling: true,
    }
}

/// Pumps like a 60 Hz window (one pump per 16 ms of wall time, as a window's frames come)
/// until `done`, failing after [`TIMEOUT`]; `each` sees every pumped snapshot.
fn pump_until(
    s: &mut LiveSession,
    what: &str,
    mut each: impl FnMut(&LiveSession),
    mut done: impl FnMut(&LiveSession) -> bool,
) {
    let t0 = Instant::now();
    while !done(s) {
        assert!(
            t0.elapsed() < TIMEOUT,
            "timed out waiting for {what} (loop at {:.2} s, {} stalls past the watchdog, \
             last error {:?})",
            s.latest().time_s,
            s.stats().stalls,
            s.last_error
        );
        std::thread::sleep(Duration::from_millis(16));
        s.pump(0.016);
        each(s);
        if let Some(e) = &s.last_error {
            panic!("session error while waiting for {what}: {e}");
        }
    }
}

#[test]
fn a_live_grasp_teaches_the_library_through_the_gate_and_the_model_grows() {
    let _one = one_session();
    let opts = options("lift");
    let mut s = LiveSession::start(&opts).expect("the live session starts");
    let k = s
        .scene
        .index_of("hourglass")
        .expect("the scene's hourglass");
    assert!(
        s.model.adaptation,
        "self-sampling starts with adaptation on"
    );
    assert_eq!(s.model_len(k), 0);
    assert_eq!(s.library(k).unwrap().len(), 0);
    let watched: Vec<usize> = s.self_sampling().unwrap().objects().collect();
    assert_eq!(
        watched,
        vec![k],
        "the movable hourglass only, not the table"
    );
    // (time, object position) of every pumped frame, to check the accepted stretch.
    let mut track: Vec<(f64, glam::DVec3)> = Vec::new();
    pump_until(
        &mut s,
        "a completed grasp and its model",
        |s| track.push((s.latest().time_s, s.latest().objects()[k].translation)),
        |s| {
            s.self_sampling().unwrap().tally(k).unwrap().grasps >= 1
                && !s.busy()
                && s.model_len(k) >= 1
        },
    );
    let tally = s.self_sampling().unwrap().tally(k).unwrap();
    eprintln!("tally {tally:?}");
    // One completed grasp, one sample: the best of its stable stretches.
    assert_eq!(tally.grasps, 1, "{tally:?}");
    assert_eq!(tally.accepted, 1, "{tally:?}");
    assert!(tally.stretches >= 1, "{tally:?}");
    // The closing (fingers arriving one by one, the aperture shrinking) and the lift and
    // place (the object moving) were turned away.
    let r = tally.rejected;
    assert!(
        r.not_all_touching + r.aperture_changing >= 1,
        "closing not rejected: {r:?}"
    );
    assert!(r.object_moving >= 5, "lift not rejected: {r:?}");
    // The accepted stretch was a still hold: the object moved < 3 mm/s over it, and it
    // lasted at least the settle time.
    let g = *s.self_sampling().unwrap().last_sample().unwrap();
    let (w0, w1) = g.gated.window_s;
    assert!(w1 - w0 >= 0.25, "stretch {w0:.3}–{w1:.3} s");
    let inside: Vec<_> = track.iter().filter(|(t, _)| *t >= w0 && *t <= w1).collect();
    assert!(inside.len() >= 5, "{} frames in the stretch", inside.len());
    let moved = inside.last().unwrap().1.distance(inside[0].1);
    let speed = moved / (inside.last().unwrap().0 - inside[0].0);
    assert!(
        speed < 0.003,
        "object speed {speed} m/s in the accepted stretch"
    );
    assert!(g.gated.quality > 0.0 && g.gated.quality <= 1.0);
    // The library and the loop's model grew by that sample; the panel lists it.
    assert_eq!(s.learned(k), 1);
    assert_eq!(s.library(k).unwrap().len(), 1);
    assert_eq!(s.library(k).unwrap().grasps(), 1);
    assert_eq!(s.model_len(k), 1);
    assert_eq!(s.model.samples[k].1.len(), 1);
    // The real-time thread never touched the heap, model swap included.
    let heap = s.stats().heap.expect("the counting allocator is installed");
    assert_eq!(heap, AllocCounts::default(), "RT heap operations");
    let path = s.learned_samples_path(k);
    let name = path.file_name().unwrap().to_string_lossy().into_owned();
    assert!(
        name.starts_with("samples-hourglass-") && name.ends_with("-hourglass.learned.json"),
        "{name}"
    );
    s.stop().expect("the session stops");
    // Saved at exit, beside the takes, as a library that loads with its one sample.
    let back = SampleLibrary::load(&path).expect("the learnt library was written");
    assert_eq!(back.len(), 1);
    assert_eq!(back.grasps(), 1);
    assert!((back.entries()[0].quality - g.gated.quality).abs() < 1e-9);
    let _ = std::fs::remove_dir_all(opts.takes_dir.parent().unwrap());
}

#[test]
fn no_self_sampling_learns_nothing_and_writes_nothing() {
    let _one = one_session();
    let mut opts = options("off");
    opts.self_sampling = false;
    opts.scene = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/lift-block.toml");
    let mut s = LiveSession::start(&opts).expect("the live session starts");
    assert!(s.self_sampling().is_none());
    assert!(!s.model.adaptation, "adaptation stays off as before");
    let k = s.scene.index_of("block-100g").unwrap();
    pump_until(&mut s, "some ticks", |_| {}, |s| s.latest().time_s > 0.2);
    assert_eq!(s.learned(k), 0);
    let path = s.learned_samples_path(k);
    s.stop().unwrap();
    assert!(!path.exists(), "{} written", path.display());
    let _ = std::fs::remove_dir_all(opts.takes_dir.parent().unwrap());
}

#[test]
fn live_task_4_learns_from_its_practice_block_and_tests_on_that_frozen_model() {
    let _one = one_session();
    let mut opts = options("task4");
    let out = opts.takes_dir.parent().unwrap().join("study");
    opts.study = Some(StudyMode::Run(StudySetup {
        task: StudyTask::Adapt,
        out: out.clone(),
        participant: 1,
        trials: 2,
        seed: 1,
    }));
    let mut s = LiveSession::start(&opts).expect("the live study starts");
    assert!(
        s.self_sampling().is_none(),
        "a study learns from its practice block only"
    );
    pump_until(
        &mut s,
        "the protocol's end",
        |_| {},
        |s| s.study().is_some_and(|st| st.finished()),
    );
    let st = s.study().unwrap();
    let learnt = st.learned_samples("hourglass").expect("Task 4 learns live");
    let tests = st.test_models().to_vec();
    let note = st
        .report
        .as_ref()
        .and_then(|r| r.adaptation.clone())
        .expect("the report's adaptation note");
    s.stop().unwrap();
    eprintln!("learnt {learnt}; test models {tests:?}; {note}");
    assert!(learnt > 0, "no sample learnt from the practice block");
    // Every adaptive test attempt ran on the model of exactly those samples.
    assert!(!tests.is_empty(), "no adaptive test trial");
    for (id, m) in &tests {
        assert_eq!(*m, learnt, "{id} ran on a model of {m} samples");
    }
    // trials.csv: the training rows are the grasps learnt from; the report says how many
    // samples and that the test trials were held out.
    let rows = read_csv(&out.join("trials.csv")).unwrap();
    let training = rows
        .iter()
        .filter(|r| r.condition == Condition::Training && r.outcome.is_ok())
        .count();
    assert!(
        training >= learnt,
        "{training} training grasps, {learnt} samples"
    );
    assert!(rows.iter().any(|r| r.condition == Condition::Adaptive));
    assert!(
        note.contains(&format!("{learnt} samples of `hourglass` learnt live")),
        "{note}"
    );
    assert!(note.contains("no test trial was learnt from"), "{note}");
    let lib = SampleLibrary::load(out.join("samples-hourglass.json")).unwrap();
    assert_eq!(lib.len(), learnt);
    let md = std::fs::read_to_string(out.join("report.md")).unwrap();
    assert!(md.contains("learnt live"), "report.md lacks the note");
    let _ = std::fs::remove_dir_all(opts.takes_dir.parent().unwrap());
}
