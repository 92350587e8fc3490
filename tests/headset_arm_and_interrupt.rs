//! The headset with a haptic arm instead of tracked hands (the scripted operator stands in
//! for one), and Ctrl-C ending a running session through the state machine.

mod child_common;
use child_common::Kill;

mod xr_common;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use xr_common::*;

const DISPLAY: &str = "[display]\nwidth = 96\nheight = 96\npace = \"realtime\"\n";

#[test]
fn a_haptic_arm_drives_the_hand_while_the_headset_shows_it() {
    let script = format!("{DISPLAY}[session]\nexit_request_at = 11.0\n");
    let run = run_headset(
        "xr-arm",
        &script,
        &[
            "--device",
            "scripted",
            "--hand",
            "pinch",
            "--no-calibration",
        ],
    );
    assert_eq!(run.report["device"], "scripted operator", "{}", run.report);
    let rise = run.report["object_rise_m"]
        .as_array()
        .unwrap()
        .iter()
        .map(|o| o[1].as_f64().unwrap())
        .fold(0.0, f64::max);
    assert!(
        rise > 0.05,
        "the operator lifted nothing in 11 s: {}",
        run.report
    );
    assert!(run.report["rendered_frames"].as_u64().unwrap() > 20);
    assert!(run.validation_errors().is_empty(), "{}", run.text);
}

#[test]
fn ctrl_c_ends_a_running_session_cleanly() {
    let dir = scratch("xr-ctrl-c");
    let script = dir.join("script.toml");
    std::fs::write(&script, DISPLAY).unwrap();
    let report = dir.join("report.json");
    let out = dir.join("xr-out");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let mut child = Kill(
        Command::new(env!("CARGO_BIN_EXE_graspxr"))
            .args(["run", "--headset", "--device", "xr-controllers"])
            .arg("--report")
            .arg(&report)
            .arg("--takes")
            .arg(dir.join("takes"))
            .env("XR_RUNTIME_JSON", manifest(&dir))
            .env("GRASPXR_XR_SCRIPT", &script)
            .env("GRASPXR_XR_OUT", &out)
            .env("XDG_RUNTIME_DIR", &xdg)
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .expect("graspxr starts"),
    );
    // Wait until the session is focused and the app has ended a few frames with its layers
    // (it is running its frame loop, not still setting up), then interrupt it.
    let t0 = Instant::now();
    let events = out.join("events.jsonl");
    let drawn_after_focus = |log: &str| {
        log.split_once("\"FOCUSED\"").map_or(0, |(_, after)| {
            after
                .lines()
                .filter(|l| l.contains("\"end_frame\"") && l.contains("\"projection\""))
                .count()
        })
    };
    while std::fs::read_to_string(&events).map_or(0, |s| drawn_after_focus(&s)) < 5 {
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "never focused and drawing"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    let killed = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill runs");
    assert!(killed.success());
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t1.elapsed() < Duration::from_secs(30),
            "Ctrl-C did not end the run"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    assert!(status.success(), "{status}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    assert_eq!(r["exit"], "app");
    let states: Vec<&str> = r["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s.as_str().unwrap())
        .collect();
    assert_eq!(
        &states[states.len() - 3..],
        ["STOPPING", "IDLE", "EXITING"],
        "{states:?}"
    );
    // The runtime saw the session end and the instance destroyed.
    let log = std::fs::read_to_string(&events).unwrap();
    assert!(log.contains("\"instance_destroyed\""), "{log}");
}
