//! The Force Dimension velocity guard at the binary interface: graspxr's DHD driver
//! (`device::dhd`) against the fake libdhd (`fake-dhd/`, `cargo build -p graspxr-fake-dhd`),
//! in this process, on the fake's stepped clock (one `fakedhd_step` = 1 ms, so every time
//! below is the device's own). The end effector is flung at 1 m/s and the guard trips (the
//! device turns its forces off, as the SDK's does); the arm must report it in one line at
//! once, command nothing until the arm is slow again, re-enable the forces itself
//! (`dhdEnableForce`) and ramp them back in over 1 s.
//!
//! The only unsafe here calls the fake's own test entry points (not part of the vendor API).
#![allow(unsafe_code)]
#![deny(clippy::undocumented_unsafe_blocks)]

use std::path::{Path, PathBuf};

use glam::DVec3;
use graspxr::device::HapticDevice;
use graspxr::device::dhd::{DhdArm, DhdOptions, GUARD_SLOW_FOR_S};

fn fake_library() -> PathBuf {
    let exe = std::env::current_exe().expect("test exe");
    let dir = exe.parent().and_then(Path::parent).expect("target dir");
    let lib = dir.join("libdhd.so");
    assert!(
        lib.is_file(),
        "{} is missing: build the fake Force Dimension library first (cargo build -p graspxr-fake-dhd)",
        lib.display()
    );
    lib
}

struct Fake {
    lib: libloading::Library,
}

impl Fake {
    fn open() -> Self {
        let path = fake_library();
        graspxr::device::dhd::ffi::library_from(&path).expect("graspxr opens the fake libdhd");
        // SAFETY: the same file graspxr has open; loading it again returns the same handle.
        let lib = unsafe { libloading::Library::new(&path) }.expect("fake libdhd");
        Self { lib }
    }

    fn load(&self, script: &Path) {
        let c = std::ffi::CString::new(script.to_str().unwrap()).unwrap();
        // SAFETY: the fake's `int fakedhd_load_script(const char *)`, given a valid
        // NUL-terminated path that outlives the call.
        let r = unsafe {
            let f: libloading::Symbol<unsafe extern "C" fn(*const std::ffi::c_char) -> i32> = self
                .lib
                .get(b"fakedhd_load_script\0")
                .expect("fakedhd_load_script");
            f(c.as_ptr())
        };
        assert_eq!(r, 0, "fakedhd_load_script({})", script.display());
    }

    fn step(&self) {
        // SAFETY: the fake's `uint32_t fakedhd_step(uint32_t)`, plain value.
        let n = unsafe {
            let f: libloading::Symbol<unsafe extern "C" fn(u32) -> u32> =
                self.lib.get(b"fakedhd_step\0").expect("fakedhd_step");
            f(1)
        };
        assert_eq!(n, 1, "the fake is not in stepped mode");
    }

    fn now(&self) -> f64 {
        // SAFETY: the fake's `double fakedhd_time_s(void)`.
        unsafe {
            let f: libloading::Symbol<unsafe extern "C" fn() -> f64> =
                self.lib.get(b"fakedhd_time_s\0").expect("fakedhd_time_s");
            f()
        }
    }
}

/// The smoothstep ramp the arm applies, at `x` seconds after its start.
fn ramp(x: f64) -> f64 {
    let t = x.clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

#[test]
fn after_a_velocity_guard_trip_forces_come_back_only_when_slow_and_ramp_in() {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR")).join("dhd-velocity-guard");
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let log = dir.join("forces.jsonl");
    // Still until 1.5 s, then 10 cm along DHD +Y in 0.1 s (1 m/s), still again from 1.6 s;
    // the guard trips in the middle of the fling.
    let script = format!(
        r#"[clock]
mode = "stepped"
rate_hz = 1000
[log]
path = "{}"
[[device]]
system_name = "omega.3"
serial = 30003
has_gripper = false
has_wrist = false
max_force_n = 12.0
[device.trajectory]
interpolation = "linear"
[[device.trajectory.waypoint]]
t_s = 0.0
position_m = [0.0, 0.0, 0.0]
[[device.trajectory.waypoint]]
t_s = 1.5
position_m = [0.0, 0.0, 0.0]
[[device.trajectory.waypoint]]
t_s = 1.6
position_m = [0.0, 0.1, 0.0]
[[device.fault]]
at_s = 1.55
kind = "velocity-guard"
"#,
        log.display()
    );
    let path = dir.join("script.toml");
    std::fs::write(&path, script).unwrap();
    let fake = Fake::open();
    fake.load(&path);

    let mut arm = DhdArm::open(&DhdOptions::default(), None).expect("the fake omega opens");
    let mut watch = arm.fault_watch();
    // 2 N up in graspxr's frame (DHD +Z), held throughout, as a grasp would.
    let f = DVec3::new(0.0, 2.0, 0.0);
    let mut reported_at = None;
    let mut message = String::new();
    let mut tripped_ticks = 0;
    while fake.now() < 4.0 {
        fake.step();
        match arm.read(1e-3) {
            Ok(_) => arm.write_forces([f, DVec3::ZERO]).expect("force"),
            Err(_) => arm.zero_forces(),
        }
        tripped_ticks += arm.guard_tripped() as u32;
        if reported_at.is_none()
            && let Some(m) = watch.new_faults().pop()
        {
            reported_at = Some(fake.now());
            message = m;
        }
    }
    drop(arm);

    let text = std::fs::read_to_string(&log).unwrap();
    let lines: Vec<serde_json::Value> = text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    let t_fault = lines
        .iter()
        .find(|l| l["event"] == "fault" && l["fault"] == "velocity-guard")
        .expect("the fault fired")["t_s"]
        .as_f64()
        .unwrap();
    // Commanded forces (DHD frame: graspxr +Y is DHD +Z), without the zero event lines.
    let forces: Vec<(f64, f64)> = lines
        .iter()
        .filter(|l| l.get("force").is_some() && l.get("event").is_none())
        .map(|l| (l["t_s"].as_f64().unwrap(), l["force"][2].as_f64().unwrap()))
        .collect();
    let before = forces.iter().rfind(|(t, _)| *t < t_fault).unwrap();
    assert!(
        (before.1 - 2.0).abs() < 1e-9,
        "full force before the trip: {before:?}"
    );
    // The device itself rendered zero at the trip (its force-off line) …
    assert!(
        lines
            .iter()
            .any(|l| l["event"] == "force-off" && l["t_s"].as_f64() == Some(t_fault)),
        "no force-off zero line at {t_fault}"
    );
    // … the arm said so within 2 ms, in one line naming it …
    let reported = reported_at.expect("no fault reported");
    println!(
        "velocity guard at {t_fault:.3} s, reported at {reported:.3} s: {message}; forces off for {tripped_ticks} ticks"
    );
    assert!(
        reported - t_fault <= 0.002,
        "reported {reported} for a trip at {t_fault}"
    );
    assert_eq!(
        message,
        "omega.3: exceeded its maximum velocity; forces ramp back in — move more slowly"
    );
    // … and re-enabled forces only once the arm had been slow (from 1.6 s) for the hold.
    let after: Vec<(f64, f64)> = forces
        .iter()
        .copied()
        .filter(|(t, _)| *t > t_fault)
        .collect();
    let (t_back, f_back) = *after
        .first()
        .expect("forces never came back after the trip");
    println!(
        "forces back at {t_back:.3} s ({:.0} ms after the trip) starting at {f_back:.4} N",
        (t_back - t_fault) * 1e3
    );
    // (One 1 ms tick of slack: the fling's last tick reads the end of the segment.)
    assert!(
        (1.6 + GUARD_SLOW_FOR_S - 0.0015..=1.6 + GUARD_SLOW_FOR_S + 0.005).contains(&t_back),
        "forces back at {t_back}"
    );
    // Ramped in over 1 s: never above the ramp, full only after it.
    for (t, f) in &after {
        let cap = 2.0 * ramp(t - t_back + 0.002);
        assert!(*f <= cap + 1e-9, "{f} N at {t} s, above the ramp's {cap}");
    }
    let half = after
        .iter()
        .find(|(t, _)| *t >= t_back + 0.5)
        .expect("half-way");
    assert!(
        (half.1 - 1.0).abs() < 0.01,
        "half-way through the ramp: {half:?}"
    );
    let full = after.iter().find(|(t, _)| *t >= t_back + 1.0).unwrap();
    assert!((full.1 - 2.0).abs() < 1e-6, "after the ramp: {full:?}");
}
