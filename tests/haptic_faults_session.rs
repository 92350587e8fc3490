//! Faults injected into two Phantoms mid-grasp, end to end through `graspxr run --headset
//! --device phantom` (the fake libHD scripting fake-hd/scripts/lift-block.toml, the headless
//! OpenXR runtime, a take recorded from the controller's A button), as a user meets them:
//!
//! - every fault kind zeroes the force of BOTH arms within 2 ms of the fault on the fake's
//!   servo clock (its log's `tick`s) and shows exactly one line naming the arm and the fix;
//! - the transient kinds (comm error, force impulse, max force, max velocity, calibration
//!   needed, servo stall) ramp the force back in and the session goes on holding the block;
//!   warm motors keep the force off for the cool-down;
//! - unplugging one arm mid-grasp zeroes both for good and ends the grasp: the hand lets go
//!   (the block is put down by gravity, not held in the air), the session stays up, idle,
//!   and ends normally; the take being recorded keeps every frame up to the unplug and the
//!   release after it;
//! - a crash (SIGKILL) right after a fault loses nothing recorded before the fault: the take
//!   is put on disk when the fault is shown;
//! - a Force Dimension arm (`--device dhd`, the fake libdhd) zeroes on a comm error and goes
//!   on, and an unplug ends its grasp the same way (the hand opens, the block comes to rest).
//!
//! The first session also opens the example HID gimbal file: no such device is plugged in
//! here, so pointing falls back to the −Z hint with one warning and the lift still succeeds.

mod child_common;
use child_common::Kill;

mod xr_common;

use std::collections::BTreeMap;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use graspxr::take::format::Take;
use xr_common::{manifest, scratch};

/// The sessions of this file run one at a time: each is a headset session with a 1.5 kHz fake
/// servo thread, and on a 2-core CI machine three at once starve each other's loops (a lift that
/// has not pushed yet when its first fault fires). Parallelism across test binaries is cargo's.
static ONE_SESSION_AT_A_TIME: Mutex<()> = Mutex::new(());

fn one_session_at_a_time() -> std::sync::MutexGuard<'static, ()> {
    ONE_SESSION_AT_A_TIME
        .lock()
        .unwrap_or_else(std::sync::PoisonError::into_inner)
}

fn target_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_BIN_EXE_graspxr"))
        .parent()
        .expect("target dir")
        .to_path_buf()
}

fn fake_hd() -> PathBuf {
    let p = target_dir().join("libHD.so");
    assert!(
        p.is_file(),
        "{} is missing: build the fake vendor library first (cargo build -p graspxr-fake-hd)",
        p.display()
    );
    p
}

fn repo(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join(rel)
}

/// One line of the fake's log: a committed force (`force`) or an event.
#[derive(Debug, Clone)]
struct LogLine {
    t: f64,
    tick: u64,
    device: String,
    force: Option<[f64; 3]>,
    event: Option<String>,
    fault: Option<String>,
}

fn norm(f: [f64; 3]) -> f64 {
    (f[0] * f[0] + f[1] * f[1] + f[2] * f[2]).sqrt()
}

fn read_log(path: &Path) -> Vec<LogLine> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).ok())
        .map(|v| LogLine {
            t: v["t_s"].as_f64().unwrap_or(0.0),
            tick: v["tick"].as_u64().unwrap_or(0),
            device: v["device"].as_str().unwrap_or("").to_string(),
            force: v["force"]
                .as_array()
                .map(|a| [0, 1, 2].map(|i| a[i].as_f64().unwrap())),
            event: v["event"].as_str().map(str::to_string),
            fault: v["fault"].as_str().map(str::to_string),
        })
        .collect()
}

/// When the fake fired `kind` on `device` (its log's `fault` event).
fn fired<'a>(log: &'a [LogLine], device: &str, kind: &str) -> &'a LogLine {
    log.iter()
        .find(|l| {
            l.event.as_deref() == Some("fault")
                && l.fault.as_deref() == Some(kind)
                && l.device == device
        })
        .unwrap_or_else(|| panic!("the fake never fired {kind} on {device}"))
}

/// The fake's servo rate: the app asks 1500 Hz and the fake honours it (its log's `tick`s
/// count the servo frames actually run; a starved VM loses some, never adds).
const SERVO_HZ: f64 = 1500.0;
/// "Zero force within 2 ms" on the fake's servo clock: 3 ticks at 1.5 kHz.
const ZERO_WITHIN_S: f64 = 0.002;

/// The arms pushed in the third of a second before the fault (so the check below means
/// something; a starved loop misses answers, and the servo then sends zero, for stretches) and render
/// zero within [`ZERO_WITHIN_S`] of it on the servo clock: at a servo tick either a zero
/// force is committed, or no frame is (the fake renders zero then: a comm error's frame, the
/// ticks of a servo stall). Returns the slowest arm's delay in servo seconds and in wall
/// seconds.
fn assert_both_zeroed(log: &[LogLine], fault: &LogLine, what: &str) -> (f64, f64) {
    let mut worst = (0.0f64, 0.0f64);
    let mut pushed = 0.0f64;
    let last_tick = log.iter().map(|l| l.tick).max().unwrap_or(0);
    assert!(
        last_tick > fault.tick + 10,
        "{what}: the log ends at the fault"
    );
    for dev in ["PHANToM 1", "PHANToM 2"] {
        let mine = || {
            log.iter()
                .filter(move |l| l.device == dev && l.force.is_some())
        };
        let before = mine()
            .filter(|l| l.tick + 500 >= fault.tick && l.tick < fault.tick)
            .map(|l| norm(l.force.unwrap()))
            .fold(0.0, f64::max);
        pushed = pushed.max(before);
        // Tick → the force committed in it (the last line of the tick).
        let at: BTreeMap<u64, &LogLine> = mine()
            .filter(|l| l.tick >= fault.tick && l.tick <= fault.tick + 100)
            .map(|l| (l.tick, l))
            .collect();
        let zero_tick = (fault.tick..=fault.tick + 100)
            .find(|t| at.get(t).is_none_or(|l| norm(l.force.unwrap()) == 0.0))
            .unwrap();
        let servo_s = (zero_tick - fault.tick) as f64 / SERVO_HZ;
        assert!(
            servo_s <= ZERO_WITHIN_S + 1e-9,
            "{what}: {dev} rendered zero {:.2} ms after the fault (tick {} → {zero_tick})",
            servo_s * 1e3,
            fault.tick,
        );
        let wall = at.get(&zero_tick).map_or(0.0, |l| l.t - fault.t);
        worst.0 = worst.0.max(servo_s);
        worst.1 = worst.1.max(wall);
    }
    assert!(
        pushed > 0.005,
        "{what}: the arms pushed only {pushed:.3} N in the 500 servo ticks before the fault: the check would be empty"
    );
    worst
}

/// Lines of `stderr` that carry `needle` (a device name and the fault's words).
fn lines_with<'a>(stderr: &'a str, needle: &str) -> Vec<&'a str> {
    stderr.lines().filter(|l| l.contains(needle)).collect()
}

/// Minimum jerk, the fake's "smooth" segment: s(u) = u³(10 − 15u + 6u²).
fn min_jerk(u: f64) -> f64 {
    let u = u.clamp(0.0, 1.0);
    u * u * u * (10.0 - 15.0 * u + 6.0 * u * u)
}

/// The script time at which the lift script's fingertips were at height `y_m` on a
/// monotone smooth segment from (t0, y0) to (t1, y1) (bisection).
fn script_time_at_height(y_m: f64, (t0, y0): (f64, f64), (t1, y1): (f64, f64)) -> f64 {
    let (mut lo, mut hi) = (0.0, 1.0);
    let s = (y_m - y0) / (y1 - y0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if min_jerk(mid) < s {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    t0 + 0.5 * (lo + hi) * (t1 - t0)
}

/// A headset run on the headless runtime, recording a take from its first tick (`--record`:
/// the arms' session runs from the moment they are opened, seconds before the headset shows
/// a frame on this machine), the runtime asking to exit at `exit_at` s of session time.
struct Session {
    dir: PathBuf,
    log: PathBuf,
    report: PathBuf,
    child: Kill,
    stderr: Arc<Mutex<String>>,
    reader: Option<std::thread::JoinHandle<()>>,
}

impl Session {
    fn start(name: &str, exit_at: f64, args: &[&str], env: &[(&str, &str)]) -> Session {
        let dir = scratch(name);
        let runtime = manifest(&dir);
        let script = dir.join("xr-script.toml");
        let xr = format!(
            "[display]\nwidth = 64\nheight = 64\npace = \"realtime\"\n[session]\nexit_request_at = {exit_at}\n"
        );
        std::fs::write(&script, xr).unwrap();
        let xdg = dir.join("xdg");
        std::fs::create_dir_all(&xdg).unwrap();
        let log = dir.join("forces.jsonl");
        let report = dir.join("report.json");
        let mut cmd = Command::new(env!("CARGO_BIN_EXE_graspxr"));
        cmd.args([
            "run",
            "--headset",
            "--hand",
            "pinch",
            "--no-calibration",
            "--record",
        ])
        .args(args)
        .arg("--takes")
        .arg(dir.join("takes"))
        .arg("--report")
        .arg(&report)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .env("XDG_CONFIG_HOME", dir.join("config"))
        .env("XDG_CACHE_HOME", dir.join("cache"))
        .env("XDG_RUNTIME_DIR", &xdg)
        .env("GRASPXR_HD_LIBRARY", fake_hd())
        .env("GRASPXR_DHD_LIBRARY", target_dir().join("libdhd.so"))
        .env("XR_RUNTIME_JSON", &runtime)
        .env("GRASPXR_XR_SCRIPT", &script)
        .env("GRASPXR_XR_OUT", dir.join("xr-out"))
        .env("FAKEHD_SCRIPT", repo("fake-hd/scripts/lift-block.toml"))
        .env("FAKEHD_LOG", &log)
        .env("FAKEDHD_LOG", &log)
        .envs(env.iter().copied())
        .env_remove("FAKEHD_STEPPED")
        .env_remove("FAKEHD_DEVICES")
        .env("RUST_LOG", "warn")
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
        let mut child = Kill(cmd.spawn().expect("graspxr runs"));
        let stderr = Arc::new(Mutex::new(String::new()));
        let pipe = child.stderr.take().unwrap();
        let sink = stderr.clone();
        let reader = std::thread::spawn(move || {
            for line in BufReader::new(pipe).lines().map_while(Result::ok) {
                let mut s = sink.lock().unwrap();
                s.push_str(&line);
                s.push('\n');
            }
        });
        Session {
            dir,
            log,
            report,
            child,
            stderr,
            reader: Some(reader),
        }
    }

    fn stderr(&self) -> String {
        self.stderr.lock().unwrap().clone()
    }

    /// Waits (generously) for the process to end by itself.
    fn wait(&mut self, limit: Duration) -> std::process::ExitStatus {
        let t0 = Instant::now();
        loop {
            if let Some(s) = self.child.try_wait().unwrap() {
                if let Some(r) = self.reader.take() {
                    let _ = r.join();
                }
                return s;
            }
            if t0.elapsed() > limit {
                let _ = self.child.kill();
                panic!(
                    "graspxr run did not end within {limit:?} (a hang):\n{}",
                    self.stderr()
                );
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    /// Waits until stderr has a line with `needle` (the process still running).
    fn wait_for_line(&mut self, needle: &str, limit: Duration) {
        let t0 = Instant::now();
        while !self.stderr().contains(needle) {
            assert!(
                self.child.try_wait().unwrap().is_none(),
                "graspxr ended before showing \"{needle}\":\n{}",
                self.stderr()
            );
            assert!(
                t0.elapsed() < limit,
                "no \"{needle}\" within {limit:?}:\n{}",
                self.stderr()
            );
            std::thread::sleep(Duration::from_millis(5));
        }
    }

    fn take(&self) -> Take {
        let dir = self.dir.join("takes");
        let takes: Vec<PathBuf> = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("{}: {e}", dir.display()))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "gxtake"))
            .collect();
        assert_eq!(takes.len(), 1, "one take was recorded: {takes:?}");
        Take::open(&takes[0]).unwrap_or_else(|e| panic!("the take loads: {e}"))
    }
}

/// Every frame of a take follows the one before (no frame lost in the middle).
fn assert_gapless(take: &Take) {
    assert!(take.frames.len() > 1500, "{} frames", take.frames.len());
    for w in take.frames.windows(2) {
        assert_eq!(
            w[1].tick,
            w[0].tick + 1,
            "frames missing after tick {} ({:.3} s)",
            w[0].tick,
            w[0].time_s
        );
    }
}

fn object_index(take: &Take, name: &str) -> usize {
    take.header
        .objects
        .iter()
        .position(|o| o.name == name)
        .unwrap_or_else(|| panic!("no {name} in the take"))
}

/// The take holds the frame of the unplug — the index tip frozen where the lift script
/// (Phantom's and DHD's alike: set down from 7.5 s at 7.5 cm to 9.0 s at 2.5 cm) had it when
/// the fake fired the unplug at `unplug_t`, the block in the air — and the release after it:
/// the hand opens (4 cm each finger) and the block comes to rest on the ground. Returns the
/// index of the unplug's frame.
fn assert_unplug_released(take: &Take, unplug_t: f64, what: &str) -> usize {
    let block = object_index(take, "block-100g");
    let f = &take.frames;
    let last = f.len() - 1;
    let frozen_y = f[last].input.index.y;
    let k = f
        .iter()
        .rposition(|r| (r.input.index.y - frozen_y).abs() > 1e-9)
        .expect("the index tip moved during the take")
        + 1;
    let t_freeze = script_time_at_height(frozen_y, (7.5, 0.075), (9.0, 0.025));
    assert!(
        (t_freeze - unplug_t).abs() < 0.02,
        "{what}: the index tip froze at y = {frozen_y:.4} m, where the script was at {t_freeze:.3} s; the unplug fired at {unplug_t:.3} s"
    );
    let held_y = f[k].objects[block].translation.y;
    assert!(
        held_y > 0.035,
        "{what}: the block was in the air at the unplug ({held_y:.4} m)"
    );
    let first_gap = f[0].input.index.distance(f[0].input.thumb);
    let last_gap = f[last].input.index.distance(f[last].input.thumb);
    assert!(
        last_gap > f[k].input.index.distance(f[k].input.thumb) + 0.07,
        "{what}: the hand opened after the unplug: {:.3} → {last_gap:.3} m (open at the start {first_gap:.3})",
        f[k].input.index.distance(f[k].input.thumb)
    );
    let rest_y = f[last].objects[block].translation.y;
    assert!(
        (rest_y - 0.025).abs() < 0.004,
        "{what}: the released block came to rest on the ground: {rest_y:.4} m"
    );
    eprintln!(
        "{what}: take {} frames, {:.2} s; unplug at frame {k} (loop {:.3} s, script {t_freeze:.3} s, fake {unplug_t:.3} s); block {held_y:.3} m → {rest_y:.3} m",
        f.len(),
        f[last].time_s - f[0].time_s,
        f[k].time_s,
    );
    k
}

#[test]
fn every_fault_mid_grasp_zeroes_both_arms_and_an_unplug_ends_the_grasp_keeping_the_take() {
    let _serial = one_session_at_a_time();
    // Contact lasts from the close (2.5–3.5 s) to the release (9.5–10.5 s): the block is
    // lifted 4.0–5.5, held until 7.5 and set down until 9.0. One fault every 0.7 s, so the
    // force has ramped back to most of its value (smoothstep over 1 s) before the next;
    // the unplug comes last, while the block is being set down, in the air.
    let plan: [(&str, &str, f64, &str); 7] = [
        (
            "PHANToM 1",
            "comm-error",
            4.0,
            "PHANToM 1: communication error",
        ),
        (
            "PHANToM 2",
            "force-impulse",
            4.7,
            "PHANToM 2: exceeded its force impulse limit",
        ),
        (
            "PHANToM 1",
            "max-force",
            5.4,
            "PHANToM 1: exceeded its maximum force",
        ),
        (
            "PHANToM 2",
            "max-velocity",
            6.1,
            "PHANToM 2: exceeded its maximum velocity",
        ),
        (
            "PHANToM 1",
            "calibration-needed",
            6.8,
            "PHANToM 1: needs calibration",
        ),
        (
            "PHANToM 1",
            "servo-stall",
            7.5,
            "PHANToM 1: the servo loop stopped",
        ),
        ("PHANToM 2", "unplug", 8.2, "PHANToM 2: communication error"),
    ];
    let faults: Vec<String> = plan
        .iter()
        .map(|(dev, kind, at, _)| {
            let extra = if *kind == "servo-stall" { "+0.05" } else { "" };
            format!("{dev}:{kind}@{at}{extra}")
        })
        .collect();
    let faults = faults.join(",");
    let mut s = Session::start(
        "faults-session-all",
        13.5,
        &[
            "--device",
            "phantom",
            "--gimbal",
            "assets/devices/gimbal-example.toml",
        ],
        &[("FAKEHD_FAULTS", &faults)],
    );
    let status = s.wait(Duration::from_secs(240));
    let err = s.stderr();
    assert!(status.success(), "{status}:\n{err}");
    let log = read_log(&s.log);
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&s.report).unwrap()).unwrap();

    // Each fault: both arms zero within 2 ms (servo clock), one line naming the arm and the fix.
    let mut delays = BTreeMap::new();
    for (dev, kind, _, line) in plan {
        let f = fired(&log, dev, kind);
        delays.insert(kind, assert_both_zeroed(&log, f, kind));
        let shown = lines_with(&err, line);
        if kind == "servo-stall" {
            // This VM also starves the servo thread now and then (5–20 ms): such a gap is
            // a real stall to the app and gets the same line; the injected one must be there.
            assert!(!shown.is_empty(), "{kind}: no \"{line}\" line:\n{err}");
        } else {
            assert_eq!(shown.len(), 1, "{kind}: one \"{line}\" line:\n{err}");
        }
        assert!(
            shown[0].contains(';'),
            "{kind}: the line says what to do: {}",
            shown[0]
        );
    }
    for (kind, (servo, wall)) in &delays {
        eprintln!(
            "{kind}: both arms zero after {:.2} ms of servo clock ({:.2} ms wall)",
            servo * 1e3,
            wall * 1e3
        );
    }
    let faults_reported: Vec<&str> = report["arm_faults"]
        .as_array()
        .expect("arm_faults in the report")
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert!(
        faults_reported
            .iter()
            .any(|l| l.starts_with("PHANToM 2: communication error")),
        "{faults_reported:?}"
    );

    // The transient faults ramped back in: force again between them (the last push before
    // the unplug is well after the servo stall).
    let unplug = fired(&log, "PHANToM 2", "unplug");
    let stall = fired(&log, "PHANToM 1", "servo-stall");
    let pushed_after_stall = log
        .iter()
        .filter(|l| l.tick > stall.tick + 200 && l.tick < unplug.tick)
        .filter_map(|l| l.force)
        .map(norm)
        .fold(0.0, f64::max);
    assert!(
        pushed_after_stall > 0.005,
        "the force came back after the stall: {pushed_after_stall}"
    );
    // After the unplug nothing pushes, on either arm, to the end of the session.
    for l in log.iter().filter(|l| l.tick > unplug.tick + 3) {
        if let Some(f) = l.force {
            assert_eq!(
                norm(f),
                0.0,
                "{} pushed at {:.3} s after the unplug",
                l.device,
                l.t
            );
        }
    }
    assert!(
        log.iter()
            .any(|l| l.device == "PHANToM 1" && l.force.is_some() && l.t > unplug.t + 2.0),
        "the thumb arm is still served (at zero) after the index arm is gone"
    );

    // The lift happened (faults do not drop the block) and the gimbal fell back to the hint
    // with one warning naming it and the fix.
    let rise = report["object_rise_m"]
        .as_array()
        .unwrap()
        .iter()
        .find(|o| o[0] == "block-100g")
        .and_then(|o| o[1].as_f64())
        .unwrap();
    assert!(rise > 0.03, "the block rose {rise} m:\n{err}");
    let gimbal = lines_with(&err, "Example encoder gimbal");
    assert_eq!(gimbal.len(), 1, "one gimbal warning:\n{err}");
    assert!(
        gimbal[0].contains("plug it in") && gimbal[0].contains("hint"),
        "{}",
        gimbal[0]
    );

    // The take: complete (finished at the session's end), gapless, and it holds the frame
    // of the unplug — the index tip frozen where the script had it at the unplug, the block
    // in the air — and the release after it: the hand opens, the block comes to rest.
    let take = s.take();
    assert!(!take.truncated, "the take was finished");
    assert_gapless(&take);
    let _ = assert_unplug_released(&take, unplug.t, "PHANToM 2 unplugged");
}

#[test]
fn warm_motors_mid_grasp_then_a_crash_keeps_the_take_up_to_the_fault() {
    let _serial = one_session_at_a_time();
    // Mid-lift (4.0–5.5 s): the fingertips rise, so the take's last height says how far the
    // take got on the script's clock.
    let mut s = Session::start(
        "faults-session-warm-crash",
        20.0,
        &["--device", "phantom"],
        &[("FAKEHD_FAULTS", "PHANToM 2:warm-motors@5.2+1.0")],
    );
    s.wait_for_line("PHANToM 2: motors are warm", Duration::from_secs(180));
    // The fake writes its log every 20 ms: wait until it holds the fault and what follows
    // (a crash loses the fake's unwritten lines too).
    let t0 = Instant::now();
    while !std::fs::read_to_string(&s.log).is_ok_and(|_| {
        let log = read_log(&s.log);
        log.iter()
            .find(|l| l.fault.as_deref() == Some("warm-motors"))
            .is_some_and(|f| {
                log.iter()
                    .any(|l| l.force.is_some() && l.tick > f.tick + 20)
            })
    }) {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "the fake's log never showed the fault"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    // A crash right after the fault is shown: nothing is finished or flushed at exit.
    s.child.kill().unwrap();
    let _ = s.wait(Duration::from_secs(30));
    let err = s.stderr();
    let log = read_log(&s.log);
    let warm = fired(&log, "PHANToM 2", "warm-motors");
    let (servo, wall) = assert_both_zeroed(&log, warm, "warm-motors");
    assert_eq!(
        lines_with(&err, "PHANToM 2: motors are warm").len(),
        1,
        "{err}"
    );
    // Force stays off while the motors cool (the app's cool-down is 10 s; the process died
    // first): nothing committed after the fault pushes.
    for l in log.iter().filter(|l| l.tick > warm.tick + 3) {
        if let Some(f) = l.force {
            assert_eq!(
                norm(f),
                0.0,
                "{} pushed at {:.3} s while cooling",
                l.device,
                l.t
            );
        }
    }
    // The killed take has no end marker; the loader keeps every complete chunk.
    let take = s.take();
    assert_gapless(&take);
    let y = take.frames.last().unwrap().input.index.y;
    let t_last = script_time_at_height(y, (4.0, 0.025), (5.5, 0.075));
    assert!(
        t_last >= warm.t - 1.0,
        "the take reaches {t_last:.3} s of script time (index at {y:.4} m); the fault was at {:.3} s",
        warm.t
    );
    eprintln!(
        "warm-motors: zero after {:.2} ms servo ({:.2} ms wall); killed take ends at script {t_last:.3} s, fault at {:.3} s ({} frames)",
        servo * 1e3,
        wall * 1e3,
        warm.t,
        take.frames.len()
    );
}

#[test]
fn a_force_dimension_arm_zeroes_on_a_comm_error_and_an_unplug_mid_grasp_ends_the_grasp() {
    let _serial = one_session_at_a_time();
    // fake-dhd's fault kinds: a communication error while the block is held, then the USB
    // cable pulled while it is being set down. No servo thread there: the loop's own call
    // that meets the fault zeroes the force, on the fake's clock (wall time from open). The
    // comm error is transient (the grasp goes on: the block stays lifted); the unplug ends
    // the grasp as a Phantom's does (the hand opens, the block falls to rest).
    let dir = scratch("faults-session-dhd-script");
    let script = dir.join("lift-faults.toml");
    let mut text = std::fs::read_to_string(repo("fake-dhd/scripts/lift-block.toml")).unwrap();
    text.push_str(
        "\n[[device.fault]]\nat_s = 6.0\nkind = \"comm-error\"\n\
         \n[[device.fault]]\nat_s = 8.2\nkind = \"unplug\"\n",
    );
    std::fs::write(&script, text).unwrap();
    let script = script.to_str().unwrap().to_string();
    let mut s = Session::start(
        "faults-session-dhd",
        13.5,
        &["--device", "dhd"],
        &[("FAKEDHD_SCRIPT", &script)],
    );
    let status = s.wait(Duration::from_secs(240));
    let err = s.stderr();
    assert!(status.success(), "{status}:\n{err}");
    let log = read_log(&s.log);
    for kind in ["comm-error", "unplug"] {
        let f = fired(&log, "omega.7", kind);
        let before = log
            .iter()
            .filter(|l| l.force.is_some() && l.t < f.t && l.t > f.t - 0.1)
            .map(|l| norm(l.force.unwrap()))
            .fold(0.0, f64::max);
        assert!(
            before > 0.005,
            "{kind}: the arm pushed only {before} N before it"
        );
        let zero = log
            .iter()
            .find(|l| l.t >= f.t && l.force.is_some_and(|x| norm(x) == 0.0))
            .unwrap_or_else(|| panic!("{kind}: no zero force after the fault"));
        assert!(
            zero.t - f.t <= ZERO_WITHIN_S,
            "{kind}: zero {:.2} ms after the fault",
            (zero.t - f.t) * 1e3
        );
        eprintln!("dhd {kind}: zero after {:.3} ms", (zero.t - f.t) * 1e3);
    }
    let unplug = fired(&log, "omega.7", "unplug");
    for l in log.iter().filter(|l| l.t > unplug.t + 0.002) {
        if let Some(f) = l.force {
            assert_eq!(norm(f), 0.0, "pushed at {:.3} s after the unplug", l.t);
        }
    }
    // Two faults 2.2 s apart with the same message: two lines, not one per loop tick.
    let shown = lines_with(&err, "omega.7: communication error");
    assert_eq!(shown.len(), 2, "{err}");
    assert!(
        shown.iter().all(|l| l.contains("restart")),
        "the line says to reconnect and restart: {shown:?}"
    );
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&s.report).unwrap()).unwrap();
    let faults_reported: Vec<&str> = report["arm_faults"]
        .as_array()
        .expect("arm_faults in the report")
        .iter()
        .map(|l| l.as_str().unwrap())
        .collect();
    assert!(
        faults_reported
            .iter()
            .any(|l| l.starts_with("omega.7: communication error")),
        "{faults_reported:?}"
    );
    let take = s.take();
    assert!(!take.truncated, "the take was finished");
    assert_gapless(&take);
    // The comm error at 6.0 s did not end the grasp: the block is still in the hand, in
    // the air, at the unplug 2.2 s later (checked with the release after it). The lift is
    // read from the take, every tick (the report's `object_rise_m` samples only the frames
    // the headset showed, a handful on a loaded machine).
    let k = assert_unplug_released(&take, unplug.t, "omega.7 unplugged");
    let block = object_index(&take, "block-100g");
    let y0 = take.frames[0].objects[block].translation.y;
    let rise = take.frames[..k]
        .iter()
        .map(|r| r.objects[block].translation.y - y0)
        .fold(f64::MIN, f64::max);
    assert!(
        rise > 0.04,
        "the block was lifted (5 cm by the script) before the unplug: {rise:.4} m"
    );
}
