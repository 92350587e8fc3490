//! `graspxr run --headset --device scripted --study 1` (issue 11): the live study in the
//! headset, through the Khronos loader, the core validation layer and the project's headless
//! runtime. The simulated participant performs two Task-1 trials (one per condition); the
//! study directory is then whole (trials.csv, one 100 Hz take per attempt, study.json,
//! report.json), the device felt exactly no force in the no-haptics takes, and the panel
//! the participant saw never named the condition. Waits are on files with generous timeouts;
//! the run is ended with Ctrl-C once the report is written.

mod child_common;
use child_common::Kill;

mod xr_common;
use graspxr::study::protocol::Condition;
use graspxr::study::trial::read_csv;
use graspxr::take::format::Take;
use std::process::Stdio;
use std::time::{Duration, Instant};
use xr_common::*;

const DISPLAY: &str = "[display]\nwidth = 96\nheight = 96\npace = \"realtime\"\n";
const TIMEOUT: Duration = Duration::from_secs(400);

#[test]
fn the_simulated_participant_runs_a_live_study_in_the_headset() {
    let dir = scratch("xr-study");
    let out = dir.join("study");
    let (mut cmd, _xr_out, report_path) = headset_command(
        &dir,
        DISPLAY,
        &[
            "--device",
            "scripted",
            "--no-calibration",
            "--study",
            "1",
            "--study-trials",
            "2",
            "--participant",
            "4",
            "--study-seed",
            "5",
            "--study-out",
            out.to_str().expect("utf-8"),
        ],
    );
    let log = dir.join("stderr.txt");
    let mut child = Kill(
        cmd.stdout(Stdio::null())
            .stderr(std::fs::File::create(&log).expect("log file"))
            .spawn()
            .expect("graspxr starts"),
    );
    let text = || std::fs::read_to_string(&log).unwrap_or_default();
    let study_report = out.join("report.json");
    let t0 = Instant::now();
    while !study_report.is_file() {
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "graspxr ended ({status}) before the study's report:\n{}",
                text()
            );
        }
        if t0.elapsed() > TIMEOUT {
            let _ = child.kill();
            panic!(
                "no {} after {TIMEOUT:?}; trials.csv: {:?}\n{}",
                study_report.display(),
                std::fs::read_to_string(out.join("trials.csv")).ok(),
                text()
            );
        }
        std::thread::sleep(Duration::from_millis(200));
    }
    // The study is done: Ctrl-C walks the session down and writes the headset report.
    let killed = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if t1.elapsed() > Duration::from_secs(60) {
            let _ = child.kill();
            panic!("Ctrl-C did not end the run:\n{}", text());
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    let text = text();
    assert!(status.success(), "{status}\n{text}");
    assert!(
        text.contains("Core Validation"),
        "the core validation layer did not load:\n{text}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    assert_eq!(report["device"], "scripted operator", "{report}");
    assert_eq!(report["exit"], "app", "{report}");
    assert_eq!(report["xr_messages"]["errors"], 0, "{text}");
    let validation_errors: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("VALID_ERROR") || l.contains("VUID-") && l.contains("rror"))
        .collect();
    assert!(validation_errors.is_empty(), "{validation_errors:?}");

    // trials.csv: two trials, one per condition, one row per attempt.
    let rows = read_csv(&out.join("trials.csv")).expect("trials.csv reads");
    let firsts: Vec<_> = rows.iter().filter(|r| r.attempt == 1).collect();
    assert_eq!(firsts.len(), 2, "{rows:?}");
    assert_eq!(rows.len(), 2 + rows.iter().filter(|r| r.repeated).count());
    let mut conditions: Vec<&str> = firsts.iter().map(|r| r.condition.name()).collect();
    conditions.sort();
    assert_eq!(conditions, ["haptics", "no_haptics"]);
    assert!(rows.iter().all(|r| r.participant == 4));
    assert!(
        rows.iter().any(|r| r.outcome.is_ok()),
        "the simulated participant lifted the block in neither trial: {rows:?}"
    );

    // One take per attempt, nothing else in the folder; each is a 100 Hz log.
    let mut on_disk: Vec<String> = std::fs::read_dir(out.join("takes"))
        .unwrap()
        .map(|e| format!("takes/{}", e.unwrap().file_name().to_string_lossy()))
        .collect();
    on_disk.sort();
    let mut listed: Vec<String> = rows.iter().map(|r| r.take.clone()).collect();
    listed.sort();
    assert_eq!(
        on_disk, listed,
        "the takes folder holds one take per attempt"
    );
    for r in &rows {
        let take = Take::open(out.join(&r.take)).unwrap();
        assert!(!take.truncated, "{}", r.take);
        assert_eq!(take.header.rate_hz, 100.0, "{}", r.take);
        let frames = take.frames.len();
        assert!(frames > 300, "{}: {frames} frames", r.take);
        let mut dt: Vec<f64> = take
            .frames
            .windows(2)
            .map(|w| w[1].time_s - w[0].time_s)
            .collect();
        dt.sort_by(f64::total_cmp);
        let median = dt[dt.len() / 2];
        assert!(
            (median - 0.010).abs() < 0.0005,
            "{}: median frame interval {median} s",
            r.take
        );
        // The loop may miss a tick under load; a frame interval is still a multiple of 10 ms.
        assert!(
            dt.iter()
                .all(|d| (d / 0.010 - (d / 0.010).round()).abs() < 0.05),
            "{}: {:?}",
            r.take,
            (dt[0], dt[dt.len() - 1])
        );
        let peak = take
            .frames
            .iter()
            .flat_map(|f| f.applied_forces)
            .map(|f| f.length())
            .fold(0.0, f64::max);
        match r.condition {
            Condition::NoHaptics => assert_eq!(peak, 0.0, "{}: device force", r.take),
            _ if r.outcome.is_ok() => assert!(peak > 0.1, "{}: peak {peak} N", r.take),
            _ => {}
        }
    }

    // The report, as `study report` makes it.
    assert!(out.join("study.json").is_file() && out.join("report.md").is_file());
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&study_report).unwrap()).unwrap();
    let metrics: Vec<&str> = json["comparisons"]
        .as_array()
        .expect("comparisons")
        .iter()
        .map(|c| c["metric"].as_str().unwrap())
        .collect();
    assert!(metrics.contains(&"grip_load_ratio"), "{metrics:?}");

    // What the participant saw: every trial's counter, the end, never the condition.
    let panel: Vec<String> = report["study_panel"]
        .as_array()
        .expect("study_panel")
        .iter()
        .map(|s| s.as_str().unwrap().to_string())
        .collect();
    for want in [
        "Trial 1 of 1, block 1 of 2",
        "Trial 1 of 1, block 2 of 2",
        "All trials done",
    ] {
        assert!(
            panel.iter().any(|p| p.contains(want)),
            "`{want}` never shown: {panel:?}"
        );
    }
    for p in &panel {
        let l = p.to_lowercase();
        assert!(
            !l.contains("haptic") && !l.contains("condition") && !l.contains("force feedback"),
            "condition shown: {p}"
        );
    }
}
