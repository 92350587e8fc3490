//! One Phantom plus a tracked hand (`graspxr run --headset --device phantom --one-arm` with
//! XR_EXT_hand_tracking): the thumb is the arm (fake libHD, scripted in device mm; no
//! calibration, so device mm / 1000 = world m), the index fingertip is the tracked right
//! hand's index tip (the headless OpenXR runtime's script, STAGE), not the one-arm fixed
//! aperture; read back from the run's `--report` (the fingertips at the end). The tracked
//! finger gets no force (no vibration), only the arm is driven.

mod xr_common;

use std::path::PathBuf;
use std::process::Command;

use glam::DVec3;
use xr_common::{manifest, scratch};

fn fake_hd() -> PathBuf {
    let p = PathBuf::from(env!("CARGO_BIN_EXE_graspxr"))
        .parent()
        .expect("target dir")
        .join("libHD.so");
    assert!(
        p.is_file(),
        "{} is missing: build the fake OpenHaptics library first (cargo build -p graspxr-fake-hd)",
        p.display()
    );
    p
}

fn v3(a: DVec3) -> String {
    format!("[{:.6}, {:.6}, {:.6}]", a.x, a.y, a.z)
}

/// Stage → world of the headset (`colocate::default_stage_to_world`).
fn world(stage: DVec3) -> DVec3 {
    graspxr::colocate::default_stage_to_world().transform_point(stage)
}

/// The arm's tip (world m) and the tracked index tip (STAGE m) in the two holds.
const ARM: [[f64; 3]; 2] = [[0.10, 0.20, 0.0], [0.14, 0.22, 0.03]];
const INDEX: [[f64; 3]; 2] = [[0.16, 1.00, -0.35], [0.17, 1.05, -0.30]];
/// Holds: [0, 1.5] s and [2.5, 5] s; moves in between.
const HOLDS: [(f64, f64); 2] = [(0.0, 1.5), (2.5, 5.0)];

#[test]
fn one_arm_is_the_thumb_and_the_tracked_hand_the_index() {
    let dir = scratch("one-arm-hand");
    // The arm.
    let mut hd = String::from(
        "[[device]]\nname = \"PHANToM 1\"\nserial = \"ONE-ARM\"\n[device.trajectory]\ninterpolation = \"smooth\"\n",
    );
    for (k, (a, b)) in HOLDS.iter().enumerate() {
        for t in [a, b] {
            let mm = DVec3::from_array(ARM[k]) * 1e3;
            hd.push_str(&format!(
                "[[device.trajectory.waypoint]]\nt_s = {t}\nposition_mm = {}\n",
                v3(mm)
            ));
        }
    }
    let hd_script = dir.join("arm.toml");
    std::fs::write(&hd_script, hd).unwrap();
    // The tracked right hand (thumb 4 cm from the index: it must not be used).
    let mut xr = String::from(
        "[display]\nwidth = 32\nheight = 32\nrate_hz = 60.0\npace = \"realtime\"\n[session]\nexit_request_at = 5.0\n",
    );
    for (k, (a, b)) in HOLDS.iter().enumerate() {
        for t in [a, b] {
            let index = DVec3::from_array(INDEX[k]);
            xr.push_str(&format!(
                "[[hands.right]]\nt = {t}\nwrist = {}\nthumb_tip = {}\nindex_tip = {}\ntracked = true\n",
                v3(index + DVec3::new(0.02, -0.03, 0.10)),
                v3(index + DVec3::new(-0.04, 0.0, 0.0)),
                v3(index)
            ));
        }
    }
    let xr_script = dir.join("xr.toml");
    std::fs::write(&xr_script, xr).unwrap();
    let log = dir.join("forces.jsonl");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let report_path = dir.join("report.json");
    let out = Command::new(env!("CARGO_BIN_EXE_graspxr"))
        .args(["run", "--headset", "--hand", "pinch", "--no-calibration"])
        .args(["--device", "phantom", "--one-arm", "--takes"])
        .arg(dir.join("takes"))
        .arg("--report")
        .arg(&report_path)
        .env("XDG_CONFIG_HOME", dir.join("config"))
        .env("XDG_CACHE_HOME", dir.join("cache"))
        .env("GRASPXR_HD_LIBRARY", fake_hd())
        .env("FAKEHD_SCRIPT", &hd_script)
        .env("FAKEHD_LOG", &log)
        .env("XR_RUNTIME_JSON", manifest(&dir))
        .env("GRASPXR_XR_SCRIPT", &xr_script)
        .env("GRASPXR_XR_OUT", dir.join("xr-out"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("graspxr runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "graspxr run failed:\n{text}");
    assert!(
        text.contains("one arm is the thumb; the index fingertip is the tracked right hand's"),
        "{text}"
    );
    // The fingertips the loop had at the end (well inside the last hold).
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report_path).unwrap()).unwrap();
    let at = |key: &str| {
        let v = &report[key];
        DVec3::new(
            v[0].as_f64().unwrap(),
            v[1].as_f64().unwrap(),
            v[2].as_f64().unwrap(),
        )
    };
    let (thumb, index) = (at("thumb_m"), at("index_m"));
    let thumb_err = (thumb - DVec3::from_array(ARM[1])).length();
    let index_err = (index - world(DVec3::from_array(INDEX[1]))).length();
    let gap = (index - thumb).length();
    println!(
        "thumb off the arm by {:.3} mm, index off the tracked tip by {:.3} mm, thumb–index {:.1} mm",
        thumb_err * 1e3,
        index_err * 1e3,
        gap * 1e3
    );
    assert!(
        thumb_err < 0.5e-3,
        "thumb off the arm by {thumb_err} m\n{text}"
    );
    assert!(
        index_err < 1e-3,
        "index off the tracked tip by {index_err} m\n{text}"
    );
    assert!(
        (gap - 0.08).abs() > 0.01,
        "thumb–index {gap} m: the one-arm fixed aperture, not the hand"
    );
    assert_eq!(report["hand_tracking"], true);
    assert_eq!(
        report["vibrations_applied"], 0,
        "the tracked finger was buzzed"
    );
    // The tracked finger gets no force: no vibration was asked of the runtime.
    let events = std::fs::read_to_string(dir.join("xr-out").join("events.jsonl")).unwrap();
    let buzzes = events
        .lines()
        .filter(|l| l.contains("\"haptic\"") && !l.contains("\"amplitude\":0.0"))
        .count();
    assert_eq!(buzzes, 0, "vibration for the tracked finger");
    // Only the one arm was driven.
    let fake_log = std::fs::read_to_string(&log).unwrap();
    assert!(fake_log.contains("\"PHANToM 1\""));
    assert!(!fake_log.contains("PHANToM 2"));
}
