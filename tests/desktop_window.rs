//! `graspxr run --desktop` in a real X server (Xvfb) on lavapipe with validation: the window
//! opens and draws a frame matching its golden, a mouse drag injected through the X server
//! (xdotool, so the real winit path) moves the hand, and a click on the panel's σ slider
//! reshapes the hand on the real-time loop. Re-bless with `GRASPXR_BLESS=1`. The test paces
//! on what the window reports (it rewrites its report while running): each input waits for
//! frames drawn after it, or for its effect on the loop, never a fixed time.

mod child_common;
use child_common::Kill;

use graspxr::render::output::{read_png, write_png};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// A display number no X server holds (no lock file, no socket), from a pid-based start.
fn free_display() -> u32 {
    let start = 40 + std::process::id() % 50;
    (0..200)
        .map(|i| 40 + (start - 40 + i) % 200)
        .find(|n| {
            !Path::new(&format!("/tmp/.X{n}-lock")).exists()
                && !Path::new(&format!("/tmp/.X11-unix/X{n}")).exists()
        })
        .expect("a free X display number between 40 and 239")
}

fn tool(name: &str) -> bool {
    Command::new("sh")
        .arg("-c")
        .arg(format!("command -v {name}"))
        .stdout(Stdio::null())
        .status()
        .is_ok_and(|s| s.success())
}

fn wait_for(what: &str, timeout: Duration, mut ok: impl FnMut() -> bool) {
    let t0 = Instant::now();
    while !ok() {
        assert!(t0.elapsed() < timeout, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(100));
    }
}

fn xdotool(display: &str, args: &[&str]) -> String {
    let out = Command::new("xdotool")
        .args(args)
        .env("DISPLAY", display)
        .output()
        .expect("xdotool runs");
    assert!(
        out.status.success(),
        "xdotool {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).trim().to_string()
}

fn report(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The report as the window last wrote it (it rewrites it, whole, while running).
fn try_report(path: &Path) -> Option<serde_json::Value> {
    serde_json::from_str(&std::fs::read_to_string(path).ok()?).ok()
}

/// Waits (a minute at most) for the window's report to show `what`.
fn wait_report(
    path: &Path,
    what: &str,
    ok: impl Fn(&serde_json::Value) -> bool,
) -> serde_json::Value {
    let t0 = Instant::now();
    loop {
        if let Some(r) = try_report(path)
            && ok(&r)
        {
            return r;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "timed out waiting for {what}; the report: {:?}",
            try_report(path)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn frames(r: &serde_json::Value) -> u64 {
    r["frames"].as_u64().expect("frames in the report")
}

/// Waits until the window reports `n` frames drawn after `since`: the input sent before
/// this call has been handled by then.
fn frames_later(path: &Path, since: u64, n: u64) -> serde_json::Value {
    wait_report(path, &format!("{n} frames after frame {since}"), |r| {
        frames(r) >= since + n
    })
}

fn grasper(r: &serde_json::Value) -> Vec<f64> {
    r["grasper_m"]
        .as_array()
        .expect("grasper_m in the report")
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect()
}

/// The 3D view part of a window capture (left of the panel): the panel's status line shows
/// live loop figures that differ run to run.
fn view_region(w: u32, h: u32, px: &[u8], panel: u32) -> (u32, Vec<u8>) {
    let vw = w - panel;
    let mut out = Vec::with_capacity((vw * h * 4) as usize);
    for row in 0..h {
        let start = (row * w * 4) as usize;
        out.extend_from_slice(&px[start..start + (vw * 4) as usize]);
    }
    (vw, out)
}

fn compare_golden(name: &str, w: u32, h: u32, px: &[u8]) {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    if std::env::var("GRASPXR_BLESS").is_ok_and(|v| v == "1") {
        write_png(&path, w, h, px).unwrap();
        return;
    }
    let (gw, gh, golden) = read_png(&path).expect("golden image (bless with GRASPXR_BLESS=1)");
    assert_eq!((gw, gh), (w, h));
    let mut sum = 0u64;
    let mut big = 0usize;
    for (a, b) in px.chunks(4).zip(golden.chunks(4)) {
        let d: Vec<u8> = (0..3).map(|c| a[c].abs_diff(b[c])).collect();
        sum += d.iter().map(|&x| x as u64).sum::<u64>();
        big += usize::from(d.iter().any(|&x| x > 40));
    }
    let n = (w * h) as f64;
    let mean = sum as f64 / (n * 3.0);
    let share = big as f64 / n;
    if mean > 1.5 || share > 0.005 {
        let actual = std::env::temp_dir().join(format!("actual-{name}"));
        let _ = write_png(&actual, w, h, px);
        panic!(
            "{name}: mean difference {mean:.3}, {:.2}% pixels off; this frame: {}",
            share * 100.0,
            actual.display()
        );
    }
}

#[test]
fn desktop_window_renders_and_answers_injected_mouse_and_panel_input() {
    assert!(
        tool("Xvfb") && tool("xdotool"),
        "Xvfb and xdotool are needed: scripts/test.sh installs them (apt-get install xvfb xdotool)"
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
    wait_for("Xvfb", Duration::from_secs(20), || socket.exists());

    let dir = std::env::temp_dir().join(format!("graspxr-desktop-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let runtime = dir.join("xdg");
    std::fs::create_dir_all(&runtime).unwrap();
    let capture = dir.join("frame.png");
    let rep = dir.join("report.json");
    let mut app = Kill(
        Command::new(env!("CARGO_BIN_EXE_graspxr"))
            .args([
                "run",
                "--desktop",
                "--size",
                "800x500",
                "--capture-frame",
                "10",
            ])
            .arg("--capture")
            .arg(&capture)
            .arg("--report")
            .arg(&rep)
            .arg("--takes")
            .arg(dir.join("takes"))
            .args(["--exit-after-frames", "4000"])
            .env("DISPLAY", &display)
            .env("XDG_RUNTIME_DIR", &runtime)
            .env("GRASPXR_VALIDATION", "1")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("graspxr runs"),
    );
    wait_for("the captured frame", Duration::from_secs(120), || {
        rep.exists() && capture.exists()
    });
    let first = report(&rep);
    let panel = first["panel_px"].as_f64().unwrap() as u32;
    let (w, h, px) = read_png(&capture).unwrap();
    assert_eq!((w, h), (800, 500));
    let (vw, view) = view_region(w, h, &px, panel);
    compare_golden("desktop-mono.png", vw, h, &view);
    let g0 = grasper(&first);
    let sigma0 = first["theta_sigma"][0].as_f64().unwrap();

    // A 100 px downward drag in the 3D view, then a click near the right end of the σ thumb
    // slider's rail (egui's default rail is 100 px wide, from the control's left edge).
    // Without a window manager the window sits at the screen's origin, so XTEST events
    // (real input, not synthetic sends that toolkits may ignore) use window coordinates.
    let wid = xdotool(
        &display,
        &["search", "--sync", "--onlyvisible", "--name", "^graspxr$"],
    );
    let wid = wid.lines().next().unwrap().to_string();
    let geometry = xdotool(&display, &["getwindowgeometry", &wid]);
    assert!(geometry.contains("Position: 0,0"), "{geometry}");
    xdotool(&display, &["windowfocus", "--sync", &wid]);
    xdotool(&display, &["mousemove", "150", "150"]);
    let mut seen = frames_later(&rep, frames(&first), 2);
    xdotool(&display, &["mousedown", "1"]);
    for y in [170, 190, 210, 230, 250] {
        xdotool(&display, &["mousemove", "150", &y.to_string()]);
        // Each step on its own frames, as a hand drags.
        seen = frames_later(&rep, frames(&seen), 1);
    }
    xdotool(&display, &["mouseup", "1"]);
    wait_report(&rep, "the drag to move the hand down", |r| {
        grasper(r)[1] < g0[1] - 0.05
    });
    let rect = first["widgets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w[0] == "σ thumb")
        .map(|w| w[1].clone())
        .expect("the σ thumb slider's rect");
    let (x, y) = (
        rect[0].as_f64().unwrap() + 95.0,
        0.5 * (rect[1].as_f64().unwrap() + rect[3].as_f64().unwrap()),
    );
    // Hover, press, hold a few frames, release: egui reads the pointer per frame.
    xdotool(
        &display,
        &["mousemove", &format!("{x:.0}"), &format!("{y:.0}")],
    );
    let seen = frames_later(&rep, frames(&seen), 2);
    xdotool(&display, &["mousedown", "1"]);
    let seen = frames_later(&rep, frames(&seen), 3);
    xdotool(&display, &["mouseup", "1"]);
    // Frames drawn after the release, so egui has ended the slider's drag before the
    // pointer leaves it (a release and a move in one frame would drag σ along).
    let seen = frames_later(&rep, frames(&seen), 2);
    wait_report(&rep, "the slider click to reach the loop", |r| {
        r["theta_sigma"][0].as_f64().unwrap_or(0.0) > sigma0 + 0.5
    });
    // Escape over the 3D view until the window closes: the first may only take the
    // keyboard focus from the slider.
    xdotool(&display, &["mousemove", "150", "300"]);
    let t0 = Instant::now();
    let mut seen = seen;
    let status = loop {
        if let Some(s) = app.0.try_wait().unwrap() {
            break s;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(60),
            "the window did not close"
        );
        // The window may close between the check above and this key: then the key has
        // nowhere to go, and the next check sees the exit.
        let _ = Command::new("xdotool")
            .args(["key", "Escape"])
            .env("DISPLAY", &display)
            .output();
        // Until the window has drawn frames after the key (it was handled), or it is gone.
        let before = frames(&seen);
        let t1 = Instant::now();
        while app.0.try_wait().unwrap().is_none() && t1.elapsed() < Duration::from_secs(30) {
            if let Some(r) = try_report(&rep)
                && frames(&r) >= before + 2
            {
                seen = r;
                break;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
    };
    let mut stderr = String::new();
    if let Some(mut e) = app.0.stderr.take() {
        use std::io::Read;
        let _ = e.read_to_string(&mut stderr);
    }
    assert!(status.success(), "graspxr run failed: {stderr}");

    let last = report(&rep);
    let v = &last["validation"];
    assert_eq!(v["layer_enabled"], true);
    assert_eq!(v["errors"].as_u64(), Some(0), "{stderr}");
    assert_eq!(v["warnings"].as_u64(), Some(0), "{stderr}");
    let g1 = grasper(&last);
    // 100 px at the default camera (0.5 m, 45° over 500 px) is 8.3 cm along the view's up.
    let moved =
        ((g1[0] - g0[0]).powi(2) + (g1[1] - g0[1]).powi(2) + (g1[2] - g0[2]).powi(2)).sqrt();
    assert!(g1[1] < g0[1] - 0.05, "the hand went down: {g0:?} → {g1:?}");
    assert!((moved - 0.083).abs() < 0.015, "moved {moved} m");
    let sigma1 = last["theta_sigma"][0].as_f64().unwrap();
    assert!(
        sigma1 > sigma0 + 0.5,
        "σ thumb on the loop {sigma0} → {sigma1}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}
