//! The headset path end to end through the Khronos loader, the core validation layer and
//! the project's headless runtime: validation-clean frames, and every session state.

mod xr_common;
use xr_common::*;

const DISPLAY: &str = r#"
[display]
width = 192
height = 192
rate_hz = 90.0
fov_deg = 90.0
ipd_m = 0.063
pace = "free"
"#;

fn states(run: &Run) -> Vec<String> {
    run.report["states"]
        .as_array()
        .expect("states")
        .iter()
        .map(|s| s.as_str().unwrap_or("").to_string())
        .collect()
}

#[test]
fn three_hundred_frames_render_with_zero_validation_errors() {
    let run = run_headset(
        "xr-300-frames",
        DISPLAY,
        &["--device", "xr-controllers", "--exit-after-frames", "300"],
    );
    let r = &run.report;
    assert!(r["frames"].as_u64().unwrap() >= 300, "{r}");
    assert!(r["rendered_frames"].as_u64().unwrap() >= 290, "{r}");
    assert_eq!(r["exit"], "app", "{r}");
    assert_eq!(r["depth_layer"], true);
    let v = &r["validation"];
    assert_eq!(
        v["layer_enabled"], true,
        "the Vulkan validation layer must be on: {v}"
    );
    assert_eq!(
        (v["errors"].as_u64(), v["warnings"].as_u64()),
        (Some(0), Some(0)),
        "{v}\n{}",
        run.text
    );
    assert_eq!(r["xr_messages"]["errors"], 0, "{}", run.text);
    let errors = run.validation_errors();
    assert!(
        errors.is_empty(),
        "validation errors:\n{}",
        errors.join("\n")
    );
    // The runtime saw the same frames, each with a projection (depth chained) and the quad.
    let ends: Vec<_> = run
        .events()
        .into_iter()
        .filter(|e| e["event"] == "end_frame")
        .collect();
    assert!(ends.len() >= 300, "{} end_frame events", ends.len());
    let with_layers = ends
        .iter()
        .filter(|e| e["layers"] == serde_json::json!(["projection", "quad"]) && e["depth"] == true)
        .count();
    assert!(
        with_layers >= 290,
        "{with_layers} frames had projection+depth+quad"
    );
    // An app-requested exit still walks the session down cleanly.
    let s = states(&run);
    assert_eq!(&s[s.len() - 3..], ["STOPPING", "IDLE", "EXITING"], "{s:?}");
}

#[test]
fn every_session_state_is_handled_and_a_runtime_exit_ends_the_session() {
    let script =
        format!("{DISPLAY}\n[session]\nfocus_lost = [[0.6, 0.9]]\nexit_request_at = 1.6\n");
    let run = run_headset("xr-states", &script, &["--device", "xr-controllers"]);
    assert_eq!(
        states(&run),
        [
            "IDLE",
            "READY",
            "SYNCHRONIZED",
            "VISIBLE",
            "FOCUSED",
            "VISIBLE",
            "FOCUSED",
            "VISIBLE",
            "SYNCHRONIZED",
            "STOPPING",
            "IDLE",
            "EXITING"
        ],
        "{}",
        run.text
    );
    assert_eq!(run.report["exit"], "runtime");
    assert!(run.validation_errors().is_empty(), "{}", run.text);
    let logged: Vec<String> = run
        .events()
        .iter()
        .filter(|e| e["event"] == "state")
        .map(|e| e["state"].as_str().unwrap_or("").to_string())
        .collect();
    assert_eq!(
        logged,
        states(&run),
        "the runtime's log and the app disagree"
    );
}

#[test]
fn a_lost_session_ends_the_run_cleanly() {
    let script = format!("{DISPLAY}\n[session]\nloss_pending_at = 0.8\n");
    let run = run_headset("xr-loss", &script, &["--device", "xr-controllers"]);
    let s = states(&run);
    assert_eq!(s.last().map(String::as_str), Some("LOSS_PENDING"), "{s:?}");
    assert_eq!(run.report["exit"], "lost", "{}", run.text);
    assert!(run.validation_errors().is_empty(), "{}", run.text);
}

#[test]
fn without_a_runtime_run_says_why_it_opens_the_desktop_window() {
    let dir = scratch("xr-none");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_graspxr"))
        .args(["run", "--exit-after-frames", "1", "--takes"])
        .arg(dir.join("takes"))
        .env("XR_RUNTIME_JSON", dir.join("no-such-runtime.json"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .env_remove("DISPLAY")
        .env_remove("WAYLAND_DISPLAY")
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err
        .lines()
        .find(|l| l.starts_with("graspxr run:"))
        .unwrap_or_else(|| panic!("no decision line:\n{err}"));
    assert!(
        line.starts_with("graspxr run: desktop window, because no OpenXR runtime answered"),
        "{line}"
    );
    // No display either: a one-line error naming the fix, not a panic.
    assert!(!out.status.success());
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("cannot open a window"), "{err}");
    // And --headset insists: it fails with the reason instead of falling back.
    let insist = std::process::Command::new(env!("CARGO_BIN_EXE_graspxr"))
        .args(["run", "--headset"])
        .env("XR_RUNTIME_JSON", dir.join("no-such-runtime.json"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&insist.stderr);
    assert!(!insist.status.success());
    assert!(
        err.contains("no headset: no OpenXR runtime answered"),
        "{err}"
    );
}
