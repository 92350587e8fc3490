//! `graspxr run --study` (issue 11): the live session steps through the study protocol.
//! The simulated participant (`--device scripted`) performs a Task 1 protocol on its own;
//! a person (the mouse here) starts, ends and redoes attempts from the panel. Each attempt
//! is a take in DIR/takes/ and a row of DIR/trials.csv, the condition is applied (no
//! haptics: the device felt no force) but never shown, and the report is made at the end
//! and shown by `run --study-results DIR`. Waits are on conditions with generous timeouts.

mod child_common;
use child_common::Kill;

use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use graspxr::app::live::study::{StudyMode, StudySetup};
use graspxr::app::live::{LiveDevice, LiveOptions, LiveSession};
use graspxr::grasp::shape::Morphology;
use graspxr::study::protocol::{Condition, StudyTask};
use graspxr::study::trial::read_csv;
use graspxr::take::format::Take;
use graspxr::ui::{StudyView, UiAction, UiModel, panel};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

const TIMEOUT: Duration = Duration::from_secs(240);

fn options(tag: &str, device: LiveDevice, trials: usize) -> (LiveOptions, PathBuf) {
    let dir = std::env::temp_dir().join(format!("graspxr-study-live-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let out = dir.join("study");
    let opts = LiveOptions {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/lift-block.toml"),
        hand: Some(Morphology::Tripod),
        device,
        rate_hz: 1000.0,
        takes_dir: dir.join("takes"),
        realtime_priority: false,
        calibration: None,
        workspace_scale: None,
        samples: None,
        study: Some(StudyMode::Run(StudySetup {
            task: StudyTask::Lift,
            out: out.clone(),
            participant: 7,
            trials,
            seed: 3,
        })),
        self_sampling: true,
    };
    (opts, out)
}

/// Every text the participant's panel holds.
fn participant_text(view: &StudyView) -> String {
    match view {
        StudyView::Participant {
            instructions,
            counter,
            repeat,
            ..
        } => format!("{instructions} {counter} {repeat}"),
        StudyView::Results { .. } => panic!("a participant is shown a study's results"),
    }
}

fn pump_until(session: &mut LiveSession, what: &str, mut done: impl FnMut(&LiveSession) -> bool) {
    let t0 = Instant::now();
    while !done(session) {
        assert!(t0.elapsed() < TIMEOUT, "timed out waiting for {what}");
        session.pump(1.0 / 60.0);
        if let Some(e) = &session.last_error {
            panic!("session error while waiting for {what}: {e}");
        }
        let view = session
            .model
            .study
            .as_ref()
            .expect("the study panel is shown");
        let text = participant_text(view).to_lowercase();
        assert!(!text.contains("haptic"), "condition shown: {text}");
        std::thread::sleep(Duration::from_millis(5));
    }
}

/// A study take's frames and its peak device force; it must be a 100 Hz log.
fn peak_applied_force(path: &Path) -> (usize, f64) {
    let take = Take::open(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    // Logged at 100 Hz, as `study run` logs (the metrics saw every loop tick).
    assert_eq!(take.header.rate_hz, 100.0, "{}", path.display());
    let mut dt: Vec<f64> = take
        .frames
        .windows(2)
        .map(|w| w[1].time_s - w[0].time_s)
        .collect();
    dt.sort_by(f64::total_cmp);
    if let Some(median) = dt.get(dt.len() / 2) {
        assert!(
            (median - 0.010).abs() < 0.0005,
            "{}: median frame interval {median} s",
            path.display()
        );
    }
    let peak = take
        .frames
        .iter()
        .flat_map(|r| r.applied_forces)
        .map(|f| f.length())
        .fold(0.0, f64::max);
    (take.frames.len(), peak)
}

#[test]
fn the_simulated_participant_performs_a_live_protocol_and_its_report_is_shown() {
    let (opts, out) = options("sim", LiveDevice::Scripted, 4);
    let mut session = LiveSession::start(&opts).expect("the live study starts");
    pump_until(&mut session, "the protocol's end", |s| {
        s.study().is_some_and(|st| st.finished())
    });
    let report = session.study().unwrap().report.clone().expect("a report");
    let view = session.model.study.clone().unwrap();
    assert!(participant_text(&view).contains("All trials done"));
    session.stop().expect("the session stops");

    // trials.csv: 4 trials, counterbalanced 2 + 2, one row per attempt.
    let rows = read_csv(&out.join("trials.csv")).expect("trials.csv reads");
    let finals: Vec<_> = rows
        .iter()
        .filter(|r| r.outcome.is_ok() || r.attempt == 2)
        .collect();
    let firsts = rows.iter().filter(|r| r.attempt == 1).count();
    assert_eq!(firsts, 4, "{rows:?}");
    assert_eq!(rows.len(), 4 + rows.iter().filter(|r| r.repeated).count());
    let n = |c: Condition| {
        rows.iter()
            .filter(|r| r.attempt == 1 && r.condition == c)
            .count()
    };
    assert_eq!((n(Condition::Haptics), n(Condition::NoHaptics)), (2, 2));
    assert!(rows.iter().all(|r| r.participant == 7));
    assert!(
        finals.iter().filter(|r| r.outcome.is_ok()).count() >= 3,
        "the simulated participant lifts the block: {rows:?}"
    );
    // Each attempt's take loads; without haptics the device felt no force, with haptics it did.
    for r in &rows {
        let (frames, peak) = peak_applied_force(&out.join(&r.take));
        assert!(frames > 300, "{}: {frames} frames", r.take);
        match r.condition {
            Condition::NoHaptics => assert_eq!(peak, 0.0, "{}", r.take),
            _ if r.outcome.is_ok() => assert!(peak > 0.1, "{}: peak {peak} N", r.take),
            _ => {}
        }
        if r.outcome.is_ok() {
            let ratio = r.metrics.get("grip_load_ratio").expect("GF/LF of a lift");
            assert!((1.0..20.0).contains(&ratio), "{}: GF/LF {ratio}", r.take);
        }
    }
    // The report, as `study report` makes it.
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("report.json")).unwrap()).unwrap();
    let cmp = json["comparisons"]
        .as_array()
        .unwrap()
        .iter()
        .find(|c| c["metric"] == "grip_load_ratio")
        .expect("a GF/LF comparison")
        .clone();
    assert_eq!(cmp["a"], "haptics");
    assert_eq!(
        report.comparisons.len(),
        json["comparisons"].as_array().unwrap().len()
    );
    assert!(out.join("report.md").is_file());

    // `run --study-results DIR`: the panel shows the comparison's numbers and the trials.
    let results = LiveOptions {
        study: Some(StudyMode::Results(out.clone())),
        device: LiveDevice::Mouse,
        takes_dir: out.join("takes"),
        ..opts.clone()
    };
    let review = LiveSession::start(&results).expect("the review session starts");
    let model = review.model.clone();
    assert_eq!(
        model.takes.len(),
        rows.len(),
        "the study's takes are listed"
    );
    review.stop().unwrap();
    let h = harness(model);
    let line = match cmp["mean_a"].as_f64() {
        Some(a) => format!("grip_load_ratio: haptics {a:.3} vs no_haptics"),
        None => "grip_load_ratio: haptics – vs no_haptics".to_string(),
    };
    let shown = h.query_by_label_contains(&line);
    assert!(shown.is_some(), "`{line}` not in the results panel");
    h.get_by_label(&format!("{} trials", rows.len()));
}

fn harness(model: UiModel) -> Harness<'static, UiModel> {
    let mut h = Harness::builder()
        .with_size(egui::Vec2::new(520.0, 2400.0))
        .build_ui_state(
            |ui, m: &mut UiModel| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let _ = panel(ui, m);
                });
            },
            model,
        );
    h.run();
    h
}

fn counter(session: &LiveSession) -> String {
    match session.model.study.as_ref() {
        Some(StudyView::Participant { counter, .. }) => counter.clone(),
        other => panic!("no participant view: {other:?}"),
    }
}

fn running(session: &LiveSession) -> Option<bool> {
    match session.model.study.as_ref() {
        Some(StudyView::Participant { running, .. }) => *running,
        _ => None,
    }
}

/// Runs the loop for `s` seconds of loop time.
fn run_for(session: &mut LiveSession, s: f64) {
    let t0 = session.latest().time_s;
    pump_until(session, "loop time", |x| x.latest().time_s > t0 + s);
}

#[test]
fn a_person_starts_ends_and_redoes_attempts_from_the_panel() {
    let (opts, out) = options("person", LiveDevice::Mouse, 2);
    let mut session = LiveSession::start(&opts).expect("the live study starts");
    assert_eq!(running(&session), Some(false), "waits for the person");
    let first = counter(&session);
    assert_eq!(first, "Trial 1 of 1, block 1 of 2");
    // The panel's buttons are the participant's only controls.
    let h = harness(session.model.clone());
    h.get_by_label("Start trial");
    h.get_by_label("Redo trial");
    assert!(h.query_by_label_contains("Haptic").is_none());

    session.apply(vec![UiAction::StudyNext]);
    assert_eq!(running(&session), Some(true));
    run_for(&mut session, 0.3);
    // Redo: the attempt is not counted and waits to start again.
    session.apply(vec![UiAction::StudyRedo]);
    assert_eq!(running(&session), Some(false));
    assert!(session.study().unwrap().rows().is_empty());
    assert_eq!(counter(&session), first);
    // Start, end: the mouse never grasped, so the attempt failed and is repeated once.
    session.apply(vec![UiAction::StudyNext]);
    run_for(&mut session, 0.3);
    session.apply(vec![UiAction::StudyNext]);
    assert!(session.last_error.is_none(), "{:?}", session.last_error);
    let rows = session.study().unwrap().rows().to_vec();
    assert_eq!(rows.len(), 1);
    assert!(!rows[0].outcome.is_ok(), "{:?}", rows[0].outcome);
    assert!(matches!(
        session.model.study,
        Some(StudyView::Participant { repeat: true, .. })
    ));
    // The repeat, then the second trial (block 2).
    for _ in 0..2 {
        session.apply(vec![UiAction::StudyNext]);
        run_for(&mut session, 0.2);
        session.apply(vec![UiAction::StudyNext]);
        assert!(session.last_error.is_none(), "{:?}", session.last_error);
    }
    assert_eq!(counter(&session), "Trial 1 of 1, block 2 of 2");
    session.apply(vec![UiAction::StudyNext]);
    run_for(&mut session, 0.2);
    session.apply(vec![UiAction::StudyNext]);
    assert!(session.study().unwrap().finished());
    assert_eq!(running(&session), None);
    session.stop().unwrap();
    let rows = read_csv(&out.join("trials.csv")).unwrap();
    assert_eq!(rows.len(), 4, "two trials, each failed once and repeated");
    let conditions: Vec<Condition> = rows.iter().map(|r| r.condition).collect();
    assert!(conditions.contains(&Condition::Haptics) && conditions.contains(&Condition::NoHaptics));
    for r in &rows {
        let (frames, _) = peak_applied_force(&out.join(&r.take));
        assert!(frames >= 10, "{}: {frames} frames", r.take);
    }
    assert!(out.join("report.json").is_file());
}

fn tool(name: &str) -> bool {
    std::process::Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {name}"))
        .stdout(std::process::Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

/// A display number no X server holds.
fn free_display() -> u32 {
    let start = 40 + (std::process::id() + 97) % 50;
    (0..200)
        .map(|i| 40 + (start - 40 + i) % 200)
        .find(|n| {
            !Path::new(&format!("/tmp/.X{n}-lock")).exists()
                && !Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
        })
        .expect("a free X display number between 40 and 239")
}

/// The real command line in a real window (Xvfb, lavapipe): `graspxr run --desktop
/// --device scripted --study 1` steps the simulated participant through the protocol and
/// writes the study directory, report included.
#[test]
fn run_desktop_study_writes_the_study_directory() {
    use std::process::{Command, Stdio};
    assert!(
        tool("Xvfb"),
        "Xvfb is needed: scripts/test.sh installs it (apt-get install xvfb)"
    );
    let n = free_display();
    let display = format!(":{n}");
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    let _xvfb = Kill(
        Command::new("Xvfb")
            .args([
                display.as_str(),
                "-screen",
                "0",
                "1024x768x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("Xvfb starts"),
    );
    let t0 = Instant::now();
    while !socket.exists() {
        assert!(t0.elapsed() < Duration::from_secs(20), "Xvfb did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    let dir = std::env::temp_dir().join(format!("graspxr-study-desktop-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let runtime = dir.join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    let out = dir.join("study");
    let _app = Kill(
        Command::new(env!("CARGO_BIN_EXE_graspxr"))
            .args([
                "run",
                "--desktop",
                "--device",
                "scripted",
                "--no-calibration",
            ])
            .args(["--size", "800x500", "--study", "1", "--study-trials", "2"])
            .args(["--participant", "4", "--study-seed", "5"])
            .arg("--study-out")
            .arg(&out)
            .arg("--takes")
            .arg(dir.join("takes"))
            .env("DISPLAY", &display)
            .env("XDG_RUNTIME_DIR", &runtime)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("graspxr runs"),
    );
    let report = out.join("report.json");
    let t0 = Instant::now();
    while !report.is_file() {
        assert!(
            t0.elapsed() < TIMEOUT,
            "timed out waiting for {}; trials.csv: {:?}",
            report.display(),
            std::fs::read_to_string(out.join("trials.csv")).ok()
        );
        std::thread::sleep(Duration::from_millis(200));
    }
    let rows = read_csv(&out.join("trials.csv")).unwrap();
    let firsts: Vec<_> = rows.iter().filter(|r| r.attempt == 1).collect();
    assert_eq!(firsts.len(), 2, "{rows:?}");
    assert!(rows.iter().all(|r| r.participant == 4));
    let mut conditions: Vec<&str> = firsts.iter().map(|r| r.condition.name()).collect();
    conditions.sort();
    assert_eq!(conditions, ["haptics", "no_haptics"]);
    for r in &rows {
        let (frames, _) = peak_applied_force(&out.join(&r.take));
        assert!(frames > 300, "{}: {frames} frames", r.take);
    }
    assert!(out.join("study.json").is_file() && out.join("report.md").is_file());
}
