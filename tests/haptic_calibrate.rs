//! `graspxr calibrate --device phantom|dhd` end to end, as a user runs it: the fake vendor
//! library (`cargo build -p graspxr-fake-hd -p graspxr-fake-dhd`) plays the arm(s) through a
//! scripted trajectory in device units, the headless OpenXR runtime (xr-runtime/) plays the
//! right controller at the same physical spots seen through a known device → stage transform,
//! and the saved calibration must give that transform back (degrees, millimetres), name the
//! arms it was made with, and the arms must have received zero force throughout.

mod xr_common;

use std::path::{Path, PathBuf};
use std::process::Command;

use glam::{DQuat, DVec3};
use xr_common::{manifest, scratch};

fn fake(lib: &str, package: &str) -> PathBuf {
    let p = PathBuf::from(env!("CARGO_BIN_EXE_graspxr"))
        .parent()
        .expect("target dir")
        .join(lib);
    assert!(
        p.is_file(),
        "{} is missing: build the fake vendor libraries first (cargo build -p {package})",
        p.display()
    );
    p
}

fn v3(a: [f64; 3]) -> String {
    format!("[{:.6}, {:.6}, {:.6}]", a[0], a[1], a[2])
}

/// The truth: device frame (graspxr axes, metres) → STAGE.
fn truth() -> (DQuat, DVec3) {
    (
        DQuat::from_axis_angle(DVec3::new(0.3, 1.0, -0.2).normalize(), 35f64.to_radians()),
        DVec3::new(0.12, 0.95, -0.31),
    )
}

/// Spots the arm visits, graspxr device axes, metres (a Touch-sized workspace).
const SPOTS: [[f64; 3]; 5] = [
    [0.0, 0.0, 0.0],
    [0.06, 0.005, 0.01],
    [0.005, 0.05, -0.02],
    [-0.05, 0.02, 0.03],
    [0.04, 0.045, 0.025],
];

/// ±0.15 mm of "tracking noise", fixed so the run is repeatable.
const NOISE_MM: [[f64; 3]; 5] = [
    [0.10, -0.05, 0.05],
    [-0.15, 0.05, 0.00],
    [0.05, 0.10, -0.10],
    [-0.05, -0.05, 0.15],
    [0.00, 0.10, -0.15],
];

/// Each spot is held `HOLD_S` then left over `TRAVEL_S`; the controller's trigger is pulled
/// `PULL_S` into the hold. The two clocks (the fake's since its scheduler started, the
/// runtime's since the session began) differ by the few ms between them, well inside the hold.
const HOLD_S: f64 = 1.6;
const TRAVEL_S: f64 = 0.4;
const PULL_S: f64 = 0.9;

fn spot_time(i: usize) -> f64 {
    i as f64 * (HOLD_S + TRAVEL_S)
}

/// The headless runtime's script: the right controller at the spots as the stage sees them.
fn controller_script() -> String {
    let (rot, shift) = truth();
    let mut s = String::from(
        "[display]\nwidth = 32\nheight = 32\nrate_hz = 60.0\npace = \"realtime\"\n[session]\nexit_request_at = 40.0\n",
    );
    for (i, p) in SPOTS.iter().enumerate() {
        let at = (rot * DVec3::from_array(*p) + shift + DVec3::from_array(NOISE_MM[i]) * 1e-3)
            .to_array();
        let t0 = spot_time(i);
        for (t, trigger) in [
            (t0, 0.0),
            (t0 + PULL_S - 0.05, 0.0),
            (t0 + PULL_S, 1.0),
            (t0 + PULL_S + 0.15, 1.0),
            (t0 + PULL_S + 0.2, 0.0),
            (t0 + HOLD_S, 0.0),
        ] {
            s.push_str(&format!(
                "[[controllers.right]]\nt = {t:.3}\ngrip = {}\naim = {}\ntrigger = {trigger}\n",
                v3(at),
                v3(at)
            ));
        }
    }
    s
}

/// Waypoints of one device: each spot (in the device's own units and axes via `to_device`)
/// reached at its time and held.
fn waypoints(to_device: impl Fn(DVec3) -> String, extra: &str) -> String {
    let mut s = String::from("[device.trajectory]\ninterpolation = \"smooth\"\n");
    for (i, p) in SPOTS.iter().enumerate() {
        let p = DVec3::from_array(*p);
        for t in [spot_time(i), spot_time(i) + HOLD_S] {
            s.push_str(&format!(
                "[[device.trajectory.waypoint]]\nt_s = {t:.3}\n{}\n{extra}",
                to_device(p)
            ));
        }
    }
    s
}

struct Outcome {
    cal: serde_json::Value,
    text: String,
    log: Vec<serde_json::Value>,
}

fn calibrate(dir: &Path, device: &str, envs: &[(&str, PathBuf)], log_var: &str) -> Outcome {
    let xr_script = dir.join("xr.toml");
    std::fs::write(&xr_script, controller_script()).unwrap();
    let out = dir.join("calibration.json");
    let log = dir.join("forces.jsonl");
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let missing = dir.join("no-such-lib.so");
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_graspxr"));
    cmd.args(["calibrate", "--points", "5", "--device", device, "--out"])
        .arg(&out)
        .env("XDG_CONFIG_HOME", dir.join("config"))
        .env("GRASPXR_HD_LIBRARY", &missing)
        .env("GRASPXR_DHD_LIBRARY", &missing)
        .env("XR_RUNTIME_JSON", manifest(dir))
        .env("GRASPXR_XR_SCRIPT", &xr_script)
        .env("GRASPXR_XR_OUT", dir.join("xr-out"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .env(log_var, &log)
        .env_remove("XR_ENABLE_API_LAYERS")
        .current_dir(env!("CARGO_MANIFEST_DIR"));
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let o = cmd.output().expect("graspxr calibrate runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    );
    assert!(o.status.success(), "calibrate failed:\n{text}");
    let cal = serde_json::from_str(&std::fs::read_to_string(&out).unwrap()).unwrap();
    let log = std::fs::read_to_string(&log)
        .unwrap_or_else(|e| panic!("{}: {e}", log.display()))
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).expect("log line"))
        .collect();
    Outcome { cal, text, log }
}

/// Rotation error (degrees) and translation error (mm) of the saved transform.
fn errors(cal: &serde_json::Value) -> (f64, f64) {
    let f = |v: &serde_json::Value, i: usize| v[i].as_f64().unwrap();
    let q = &cal["device_to_stage"]["rotation_xyzw"];
    let got = DQuat::from_xyzw(f(q, 0), f(q, 1), f(q, 2), f(q, 3));
    let t = &cal["device_to_stage"]["translation_m"];
    let got_t = DVec3::new(f(t, 0), f(t, 1), f(t, 2));
    let (rot, shift) = truth();
    (
        got.angle_between(rot).to_degrees(),
        (got_t - shift).length() * 1e3,
    )
}

/// Every committed force (lines with `force`) is zero; returns how many there were.
fn all_zero(log: &[serde_json::Value]) -> usize {
    let forces: Vec<&serde_json::Value> = log.iter().filter(|l| l.get("force").is_some()).collect();
    for l in &forces {
        let n: f64 = l["force"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap().abs())
            .sum();
        assert_eq!(n, 0.0, "a force during calibration: {l}");
    }
    forces.len()
}

fn check(o: &Outcome, what: &str) {
    let (deg, mm) = errors(&o.cal);
    let rms = o.cal["rms_mm"].as_f64().unwrap();
    println!(
        "{what}: rotation off by {deg:.4}°, translation off by {mm:.3} mm, RMS {rms:.3} mm, {} zero force lines",
        all_zero(&o.log)
    );
    assert_eq!(o.cal["pairs"].as_array().unwrap().len(), 5, "{}", o.text);
    assert!(deg < 0.3, "{what}: rotation off by {deg:.4}°\n{}", o.text);
    assert!(
        mm < 0.5,
        "{what}: translation off by {mm:.3} mm\n{}",
        o.text
    );
    assert!(
        rms > 0.01 && rms < 0.4,
        "{what}: RMS {rms:.3} mm (noise ≤ 0.2 mm)"
    );
    assert!(o.text.contains("calibration: 5 pairs, RMS"), "{}", o.text);
}

#[test]
fn two_phantoms_pinching_the_controller_recover_the_transform_at_zero_force() {
    let dir = scratch("calibrate-phantom");
    // Both thimbles pinch the controller tip: thumb 9 mm to its −X, index 9 mm to its +X, so
    // the midpoint (the device tip) is the spot.
    let mut script = String::new();
    for (name, serial, dx) in [
        ("PHANToM 1", "CAL-THUMB", -9.0),
        ("PHANToM 2", "CAL-INDEX", 9.0),
    ] {
        script.push_str(&format!(
            "[[device]]\nname = \"{name}\"\nserial = \"{serial}\"\n"
        ));
        script.push_str(&waypoints(
            |p| {
                let mm = p * 1e3 + DVec3::new(dx, 0.0, 0.0);
                format!("position_mm = {}", v3(mm.to_array()))
            },
            "",
        ));
    }
    let path = dir.join("arms.toml");
    std::fs::write(&path, script).unwrap();
    let o = calibrate(
        &dir,
        "phantom",
        &[
            ("GRASPXR_HD_LIBRARY", fake("libHD.so", "graspxr-fake-hd")),
            ("FAKEHD_SCRIPT", path),
        ],
        "FAKEHD_LOG",
    );
    check(&o, "two Phantoms");
    assert!(all_zero(&o.log) > 100, "the arms were not driven at all");
    assert_eq!(o.cal["device_kind"], "phantom");
    assert_eq!(o.cal["device"], "PHANToM 1 + PHANToM 2");
    let arms = o.cal["arms"].as_array().unwrap();
    let got: Vec<(&str, &str, &str)> = arms
        .iter()
        .map(|a| {
            (
                a["role"].as_str().unwrap(),
                a["name"].as_str().unwrap(),
                a["serial"].as_str().unwrap(),
            )
        })
        .collect();
    assert_eq!(
        got,
        [
            ("thumb", "PHANToM 1", "CAL-THUMB"),
            ("index", "PHANToM 2", "CAL-INDEX")
        ]
    );
    assert!(
        o.text.contains("graspxr calibrate: thumb arm PHANToM 1"),
        "{}",
        o.text
    );
}

#[test]
fn a_force_dimension_arm_recovers_the_transform_at_zero_force() {
    let dir = scratch("calibrate-dhd");
    // DHD axes: +X toward the user, +Y right, +Z up = graspxr (z, x, y); the app turns them
    // into graspxr's, so the transform recovered is the one in graspxr's device axes.
    let mut script = String::from("[[device]]\nsystem_name = \"omega.7\"\nserial = 20002\n");
    script.push_str(&waypoints(
        |p| format!("position_m = {}", v3([p.z, p.x, p.y])),
        "gripper_gap_m = 0.03\n",
    ));
    let path = dir.join("omega.toml");
    std::fs::write(&path, script).unwrap();
    let o = calibrate(
        &dir,
        "dhd",
        &[
            ("GRASPXR_DHD_LIBRARY", fake("libdhd.so", "graspxr-fake-dhd")),
            ("FAKEDHD_SCRIPT", path),
        ],
        "FAKEDHD_LOG",
    );
    check(&o, "omega.7");
    assert!(all_zero(&o.log) > 100, "the arm was not driven at all");
    assert_eq!(o.cal["device_kind"], "dhd");
    assert_eq!(o.cal["arms"][0]["role"], "both");
    assert_eq!(o.cal["arms"][0]["serial"], "20002");
}

#[test]
fn an_unknown_calibration_device_is_one_line_naming_the_choices() {
    let dir = scratch("calibrate-unknown");
    let o = Command::new(env!("CARGO_BIN_EXE_graspxr"))
        .args(["calibrate", "--device", "xr-hands", "--out"])
        .arg(dir.join("c.json"))
        .env("XR_RUNTIME_JSON", dir.join("no-runtime.json"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(
        err.contains("xr-hands: not a haptic device to calibrate; use scripted, phantom or dhd"),
        "{err}"
    );
}
