//! `graspxr devices` and `graspxr run --device phantom|dhd` through the fake vendor libraries
//! (`cargo build -p graspxr-fake-hd -p graspxr-fake-dhd`), as a user runs them: the listing,
//! the headset lift with the headless OpenXR runtime (xr-runtime/), the desktop window under
//! Xvfb, and SIGTERM to a running session. Forces are checked in the fakes' logs: within the
//! arm's clamp, within the slew limit, non-zero only while the fingers hold the block, zero
//! at the end.

mod child_common;
use child_common::Kill;

mod xr_common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use xr_common::{manifest, scratch};

fn target_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_graspxr"))
        .parent()
        .expect("target dir")
        .to_path_buf()
}

fn fake(lib: &str, package: &str) -> PathBuf {
    let p = target_dir().join(lib);
    assert!(
        p.is_file(),
        "{} is missing: build the fake vendor libraries first (cargo build -p {package})",
        p.display()
    );
    p
}

fn fake_hd() -> PathBuf {
    fake("libHD.so", "graspxr-fake-hd")
}

fn fake_dhd() -> PathBuf {
    fake("libdhd.so", "graspxr-fake-dhd")
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// `graspxr` with a clean config dir and the fakes (or `None`: no library).
fn graspxr(dir: &Path, hd: Option<&Path>, dhd: Option<&Path>) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_graspxr"));
    let missing = dir.join("no-such-lib.so");
    c.env("XDG_CONFIG_HOME", dir.join("config"))
        .env("GRASPXR_HD_LIBRARY", hd.unwrap_or(&missing))
        .env("GRASPXR_DHD_LIBRARY", dhd.unwrap_or(&missing))
        .env("XR_RUNTIME_JSON", dir.join("no-runtime.json"))
        .env_remove("FAKEHD_LOG")
        .env_remove("FAKEHD_SCRIPT")
        .env_remove("FAKEDHD_LOG")
        .env_remove("FAKEDHD_SCRIPT")
        .env("RUST_LOG", "warn")
        .current_dir(env!("CARGO_MANIFEST_DIR"));
    if hd.is_none() || dhd.is_none() {
        // `cargo test` puts target/debug on LD_LIBRARY_PATH, where the fakes' libHD.so and
        // libdhd.so live: without this the search by name would find them.
        c.env_remove("LD_LIBRARY_PATH");
    }
    c
}

fn devices_json(cmd: &mut Command) -> serde_json::Value {
    let out = cmd
        .args(["devices", "--json"])
        .output()
        .expect("graspxr runs");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!("{e}: {}", String::from_utf8_lossy(&out.stdout));
    })
}

fn of_kind<'a>(v: &'a serde_json::Value, kind: &str) -> Vec<&'a serde_json::Value> {
    v["devices"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|d| d["kind"] == kind)
        .collect()
}

#[test]
fn devices_lists_both_scripted_phantoms_and_the_dhd() {
    let dir = scratch("arms-devices");
    let (hd, dhd) = (fake_hd(), fake_dhd());
    let v = devices_json(
        graspxr(&dir, Some(&hd), Some(&dhd))
            .env("FAKEHD_SCRIPT", repo("fake-hd/scripts/lift-block.toml"))
            .env("FAKEDHD_SCRIPT", repo("fake-dhd/scripts/lift-block.toml")),
    );
    let arms = of_kind(&v, "phantom");
    assert_eq!(arms.len(), 2, "{v:#}");
    let names: Vec<&str> = arms.iter().map(|a| a["name"].as_str().unwrap()).collect();
    assert_eq!(names, ["PHANToM 1", "PHANToM 2"]);
    let serials: Vec<&str> = arms.iter().map(|a| a["serial"].as_str().unwrap()).collect();
    assert_eq!(serials, ["FAKE-TOUCH-THUMB", "FAKE-TOUCH-INDEX"]);
    for a in &arms {
        assert_eq!(a["status"], "ok");
        assert_eq!(a["model"], "Touch");
        assert_eq!(a["max_force_n"].as_f64(), Some(3.3));
        assert_eq!(a["continuous_force_n"].as_f64(), Some(0.88));
        assert_eq!(a["calibration"], "ok");
        let ws: Vec<f64> = a["workspace_mm"]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect();
        assert_eq!(ws, [-80.0, -60.0, -35.0, 80.0, 60.0, 35.0]);
    }
    let d = of_kind(&v, "dhd");
    assert_eq!(d.len(), 1, "{v:#}");
    assert_eq!(d[0]["name"], "omega.7");
    assert_eq!(d[0]["serial"], "10001");
    assert_eq!(d[0]["gripper"], true);
    assert_eq!(of_kind(&v, "openxr").len(), 1);
    assert_eq!(of_kind(&v, "mouse").len(), 1);
}

#[test]
fn devices_without_the_libraries_says_what_to_install_in_one_line() {
    let dir = scratch("arms-devices-none");
    let v = devices_json(&mut graspxr(&dir, None, None));
    let hd = of_kind(&v, "phantom");
    assert_eq!(hd.len(), 1, "{v:#}");
    let s = hd[0]["status"].as_str().unwrap();
    assert!(
        s.starts_with("error: OpenHaptics libHD not found")
            && s.contains("install OpenHaptics")
            && s.contains("GRASPXR_HD_LIBRARY")
            && !s.contains('\n'),
        "{s}"
    );
    let d = of_kind(&v, "dhd")[0]["status"]
        .as_str()
        .unwrap()
        .to_string();
    assert!(
        d.contains("install the Force Dimension SDK") && !d.contains('\n'),
        "{d}"
    );
}

#[derive(Debug)]
struct ForceLine {
    t: f64,
    device: String,
    force: [f64; 3],
    event: Option<String>,
}

fn norm(f: [f64; 3]) -> f64 {
    (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()
}

fn force_log(path: &Path) -> Vec<ForceLine> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    force_log_text(&text)
}

fn force_log_text(text: &str) -> Vec<ForceLine> {
    text.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .filter(|v| v.get("force").is_some())
        .map(|v| ForceLine {
            t: v["t_s"].as_f64().unwrap(),
            device: v["device"].as_str().unwrap().to_string(),
            force: {
                let a = v["force"].as_array().unwrap();
                [0, 1, 2].map(|i| a[i].as_f64().unwrap())
            },
            event: v["event"].as_str().map(str::to_string),
        })
        .collect()
}

/// The safety properties of a lift's force log: every force within `clamp`, growing no
/// faster than the loop's slew limit (500 N/s ≈ 0.34 N per 1.5 kHz tick; dropping is always
/// allowed), non-zero only inside `contact` (script seconds), and the last word to each
/// device zero.
fn check_lift_forces(log: &[ForceLine], devices: &[&str], clamp: f64, contact: (f64, f64)) {
    let mut pushed = 0;
    for dev in devices {
        let lines: Vec<&ForceLine> = log.iter().filter(|l| l.device == *dev).collect();
        assert!(lines.len() > 100, "{dev}: {} force lines", lines.len());
        for w in lines.windows(2) {
            let (a, b) = (norm(w[0].force), norm(w[1].force));
            assert!(
                b <= clamp + 1e-9,
                "{dev}: {b} N > {clamp} N at {:.3} s",
                w[1].t
            );
            if b > a {
                let step = (0..3)
                    .map(|i| (w[1].force[i] - w[0].force[i]).powi(2))
                    .sum::<f64>()
                    .sqrt();
                // 500 N/s over the ticks' spacing (at least a 1.5 kHz tick; 10 % for the
                // servo thread's clock against the fake's).
                let dt = (w[1].t - w[0].t).max(1.0 / 1500.0);
                assert!(
                    step <= 1.1 * 500.0 * dt + 1e-3,
                    "{dev}: force grew {step:.3} N in {:.2} ms at {:.3} s",
                    dt * 1e3,
                    w[1].t
                );
            }
            if b > 0.02 {
                pushed += 1;
                assert!(
                    (contact.0..contact.1).contains(&w[1].t),
                    "{dev}: {b:.3} N at {:.3} s, outside the grasp ({contact:?})",
                    w[1].t
                );
            }
        }
        let last = lines.last().unwrap();
        assert_eq!(
            norm(last.force),
            0.0,
            "{dev} left at {:?} ({:?})",
            last.force,
            last.event
        );
    }
    assert!(
        pushed > 100,
        "the arms felt the block for only {pushed} ticks"
    );
}

fn rise(report: &serde_json::Value, object: &str) -> f64 {
    report["object_rise_m"]
        .as_array()
        .unwrap_or_else(|| panic!("no object_rise_m: {report}"))
        .iter()
        .find(|o| o[0] == object)
        .and_then(|o| o[1].as_f64())
        .unwrap_or_else(|| panic!("no {object} in {report}"))
}

/// `graspxr run --headset` on the headless runtime with `args` and `env`; the runtime asks
/// to exit at `exit_at` s.
fn run_headset(
    name: &str,
    exit_at: f64,
    args: &[&str],
    env: &[(&str, &Path)],
) -> (serde_json::Value, String) {
    let dir = scratch(name);
    let runtime = manifest(&dir);
    let script = dir.join("xr-script.toml");
    std::fs::write(
        &script,
        format!("[display]\nwidth = 64\nheight = 64\npace = \"realtime\"\n[session]\nexit_request_at = {exit_at}\n"),
    )
    .unwrap();
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let report = dir.join("report.json");
    let mut cmd = graspxr(&dir, Some(&fake_hd()), Some(&fake_dhd()));
    cmd.args(["run", "--headset", "--hand", "pinch", "--no-calibration"])
        .args(args)
        .arg("--takes")
        .arg(dir.join("takes"))
        .arg("--report")
        .arg(&report)
        .env("XR_RUNTIME_JSON", &runtime)
        .env("GRASPXR_XR_SCRIPT", &script)
        .env("GRASPXR_XR_OUT", dir.join("xr-out"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .env("XDG_CACHE_HOME", dir.join("cache"));
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("graspxr runs");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        out.status.success(),
        "graspxr run failed ({}):\n{text}",
        out.status
    );
    let r = serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    (r, text)
}

#[test]
fn two_phantoms_lift_the_block_in_the_headset() {
    let dir = scratch("arms-headset-phantom-log");
    let log = dir.join("forces.jsonl");
    let (report, text) = run_headset(
        "arms-headset-phantom",
        13.5,
        &["--device", "phantom"],
        &[
            ("FAKEHD_SCRIPT", &repo("fake-hd/scripts/lift-block.toml")),
            ("FAKEHD_LOG", &log),
        ],
    );
    assert_eq!(report["device"], "phantom", "{report}");
    assert!(
        text.contains("thumb arm PHANToM 1 (Touch, serial FAKE-TOUCH-THUMB)"),
        "{text}"
    );
    assert!(text.contains("index arm PHANToM 2"), "{text}");
    let r = rise(&report, "block-100g");
    assert!(
        r > 0.03,
        "the block rose {r} m (the script lifts 5 cm):\n{text}"
    );
    // Contact from the close (2.5–3.5 s) to the release (9.5–10.5 s).
    check_lift_forces(
        &force_log(&log),
        &["PHANToM 1", "PHANToM 2"],
        0.88,
        (2.6, 10.6),
    );
    let servo = text
        .lines()
        .find(|l| l.contains("servo loop:"))
        .unwrap_or("");
    eprintln!("{servo}");
}

#[test]
fn a_force_dimension_arm_lifts_the_block_in_the_headset() {
    let dir = scratch("arms-headset-dhd-log");
    let log = dir.join("forces.jsonl");
    let (report, text) = run_headset(
        "arms-headset-dhd",
        13.5,
        &["--device", "dhd"],
        &[
            ("FAKEDHD_SCRIPT", &repo("fake-dhd/scripts/lift-block.toml")),
            ("FAKEDHD_LOG", &log),
        ],
    );
    assert_eq!(report["device"], "dhd", "{report}");
    let r = rise(&report, "block-100g");
    assert!(r > 0.03, "the block rose {r} m:\n{text}");
    check_lift_forces(&force_log(&log), &["omega.7"], 8.0, (2.6, 10.6));
}

#[test]
fn sigterm_to_a_running_session_zeroes_the_arms_and_ends_it() {
    let dir = scratch("arms-sigterm");
    let runtime = manifest(&dir);
    let script = dir.join("xr-script.toml");
    std::fs::write(
        &script,
        "[display]\nwidth = 64\nheight = 64\npace = \"realtime\"\n",
    )
    .unwrap();
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let log = dir.join("forces.jsonl");
    let mut cmd = graspxr(&dir, Some(&fake_hd()), None);
    let mut child = Kill(
        cmd.args([
            "run",
            "--headset",
            "--device",
            "phantom",
            "--hand",
            "pinch",
            "--no-calibration",
        ])
        .arg("--takes")
        .arg(dir.join("takes"))
        .env("XR_RUNTIME_JSON", &runtime)
        .env("GRASPXR_XR_SCRIPT", &script)
        .env("GRASPXR_XR_OUT", dir.join("xr-out"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .env("FAKEHD_SCRIPT", repo("fake-hd/scripts/lift-block.toml"))
        .env("FAKEHD_LOG", &log)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap(),
    );
    // Wait until the fingers hold the block (the log shows force), then SIGTERM.
    let t0 = Instant::now();
    while !std::fs::read_to_string(&log)
        .is_ok_and(|s| force_log_text(&s).iter().any(|l| norm(l.force) > 0.1))
    {
        assert!(
            t0.elapsed() < Duration::from_secs(90),
            "the arms never pushed"
        );
        assert!(child.try_wait().unwrap().is_none(), "graspxr ended early");
        std::thread::sleep(Duration::from_millis(50));
    }
    let ok = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(ok.success());
    let t1 = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        assert!(
            t1.elapsed() < Duration::from_secs(30),
            "SIGTERM did not end the run"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    let mut err = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    assert!(status.success(), "{status}: {err}");
    let lines = force_log(&log);
    for dev in ["PHANToM 1", "PHANToM 2"] {
        let mine: Vec<&ForceLine> = lines.iter().filter(|l| l.device == dev).collect();
        // The servo callback itself went to zero (frames the app committed, before the
        // scheduler stopped), and nothing pushed after.
        let last_push = mine.iter().rposition(|l| norm(l.force) > 0.0).unwrap();
        let zeros_after = mine[last_push + 1..]
            .iter()
            .filter(|l| l.event.is_none())
            .count();
        assert!(
            zeros_after > 0,
            "{dev}: no zero frame committed after SIGTERM"
        );
        assert_eq!(norm(mine.last().unwrap().force), 0.0);
    }
}

#[test]
fn two_phantoms_lift_the_block_in_the_desktop_window() {
    let tool = |name: &str| {
        Command::new("sh")
            .arg("-c")
            .arg(format!("command -v {name}"))
            .stdout(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    };
    assert!(
        tool("Xvfb"),
        "Xvfb is needed: apt-get install xvfb (scripts/test.sh does)"
    );
    let dir = scratch("arms-desktop");
    let n = 240 + std::process::id() % 50;
    let display = format!(":{n}");
    let mut xvfb = Kill(
        Command::new("Xvfb")
            .args([
                display.as_str(),
                "-screen",
                "0",
                "800x600x24",
                "-nolisten",
                "tcp",
            ])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let socket = PathBuf::from(format!("/tmp/.X11-unix/X{n}"));
    let t0 = Instant::now();
    while !socket.exists() {
        assert!(t0.elapsed() < Duration::from_secs(20), "Xvfb did not start");
        std::thread::sleep(Duration::from_millis(50));
    }
    // The lift script is written for workspace scale 1 (colocated): say so in devices.toml.
    let cfg = dir.join("config").join("graspxr");
    std::fs::create_dir_all(&cfg).unwrap();
    std::fs::write(cfg.join("devices.toml"), "workspace_scale = 1.0\n").unwrap();
    let xdg = dir.join("xdg");
    std::fs::create_dir_all(&xdg).unwrap();
    let log = dir.join("forces.jsonl");
    let report = dir.join("report.json");
    let mut child = Kill(
        graspxr(&dir, Some(&fake_hd()), None)
            .args([
                "run",
                "--desktop",
                "--device",
                "phantom",
                "--hand",
                "pinch",
                "--size",
                "320x200",
            ])
            .arg("--takes")
            .arg(dir.join("takes"))
            .arg("--report")
            .arg(&report)
            .env("DISPLAY", &display)
            .env("XDG_RUNTIME_DIR", &xdg)
            .env("FAKEHD_SCRIPT", repo("fake-hd/scripts/lift-block.toml"))
            .env("FAKEHD_LOG", &log)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // Until the script has put the block down again (12.5 s of script), then close.
    let t0 = Instant::now();
    loop {
        let done = std::fs::read_to_string(&log)
            .is_ok_and(|s| force_log_text(&s).last().is_some_and(|l| l.t > 12.0));
        if done {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(120),
            "the script never ran out"
        );
        assert!(child.try_wait().unwrap().is_none(), "graspxr ended early");
        std::thread::sleep(Duration::from_millis(100));
    }
    let _ = Command::new("kill")
        .args(["-TERM", &child.id().to_string()])
        .status();
    let status = child.wait().unwrap();
    let mut err = String::new();
    use std::io::Read;
    child
        .stderr
        .take()
        .unwrap()
        .read_to_string(&mut err)
        .unwrap();
    let _ = Command::new("kill")
        .args(["-TERM", &xvfb.id().to_string()])
        .status();
    let _ = xvfb.wait();
    assert!(status.success(), "{status}: {err}");
    let r: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&report).unwrap()).unwrap();
    let risen = rise(&r, "block-100g");
    assert!(risen > 0.03, "the block rose {risen} m:\n{err}");
    check_lift_forces(
        &force_log(&log),
        &["PHANToM 1", "PHANToM 2"],
        0.88,
        (2.6, 10.6),
    );
}
