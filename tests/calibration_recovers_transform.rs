//! `graspxr calibrate` end to end without hardware: a scripted thimble visits points, a fake
//! tracked controller reports the same points through a known transform with noise, and the
//! recovered device → stage transform matches the truth; bad inputs are refused in one line.

use glam::{DQuat, DVec3};
use graspxr::app::calibrate::{
    self, CalibrateError, CalibrateOptions, Calibration, PointPair, TrackedFrame, TrackedSource,
};
use graspxr::device::waypoints::WaypointScript;
use graspxr::math::Pose;
use std::path::PathBuf;

fn scratch(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("graspxr-calib-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn truth() -> Pose {
    Pose::new(
        DQuat::from_axis_angle(DVec3::new(1.0, 2.0, 0.5).normalize(), 40f64.to_radians()),
        DVec3::new(0.3, 0.25, -0.33),
    )
}

const POINTS: &str = "move_s = 0.8
[[point]]
position = [0.0, 0.0, 0.0]
[[point]]
position = [0.10, 0.0, 0.0]
[[point]]
position = [0.0, 0.12, 0.0]
[[point]]
position = [0.0, 0.0, 0.09]
[[point]]
position = [0.08, 0.08, -0.05]
[[point]]
position = [-0.07, 0.05, 0.06]
";

/// The controller held against the thimble: T·(tip) + ~0.2 mm noise per axis, at 90 Hz, the
/// trigger pulled for 0.1 s in the middle of each 1.5 s hold.
struct FakeController {
    script: WaypointScript,
    truth: Pose,
    frame: u64,
    rng: u64,
}

impl FakeController {
    /// Irwin–Hall: the sum of 4 uniforms, scaled to unit variance (Gaussian-ish).
    fn gauss(&mut self) -> f64 {
        let mut s = 0.0;
        for _ in 0..4 {
            self.rng = self
                .rng
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            s += (self.rng >> 11) as f64 / (1u64 << 53) as f64;
        }
        (s - 2.0) * 3f64.sqrt()
    }
}

impl TrackedSource for FakeController {
    fn next(&mut self) -> Result<Option<TrackedFrame>, String> {
        let t = self.frame as f64 / 90.0;
        self.frame += 1;
        let s = self.script.position_at(t);
        if s.finished {
            return Ok(None);
        }
        let hold = s.holding.map(|i| self.script.points[i].hold_s);
        let trigger = hold.is_some_and(|h| (s.elapsed_s - 0.5 * h).abs() < 0.05);
        let noise = DVec3::new(self.gauss(), self.gauss(), self.gauss()) * 0.2e-3;
        Ok(Some(TrackedFrame {
            time_s: t,
            tip: self.truth.transform_point(s.position) + noise,
            trigger,
        }))
    }
}

#[test]
fn live_calibration_recovers_a_known_transform() {
    let dir = scratch("live");
    let script_path = dir.join("points.toml");
    std::fs::write(&script_path, POINTS).unwrap();
    let opts = CalibrateOptions {
        device: "scripted".into(),
        device_script: Some(script_path.clone()),
        points: 6,
        out: dir.join("calibration.json"),
        progress: false,
        ..CalibrateOptions::default()
    };
    let mut source = FakeController {
        script: WaypointScript::load(&script_path).unwrap(),
        truth: truth(),
        frame: 0,
        rng: 7,
    };
    let cal = calibrate::run_live(&opts, &mut source).expect("calibration");
    let got = cal.device_to_stage();
    let rot_err_deg = got.rotation.angle_between(truth().rotation).to_degrees();
    let trans_err_mm = (got.translation - truth().translation).length() * 1e3;
    println!(
        "recovered: rotation error {rot_err_deg:.4}°, translation error {trans_err_mm:.3} mm, \
         RMS {:.3} mm, max {:.3} mm over {} pairs",
        cal.rms_mm,
        cal.max_mm,
        cal.pairs.len()
    );
    assert_eq!(cal.pairs.len(), 6);
    assert_eq!(cal.device, "scripted");
    assert!(rot_err_deg < 0.1, "{rot_err_deg}");
    assert!(trans_err_mm < 0.5, "{trans_err_mm}");
    assert!(cal.rms_mm <= 0.5, "{}", cal.rms_mm);
    assert!(cal.warning().is_none());
    // Saved and loaded back bit for bit.
    cal.save(&opts.out).unwrap();
    assert_eq!(Calibration::load(&opts.out).unwrap(), cal);
    let line = cal.report_line(&opts.out);
    assert!(line.starts_with("calibration: 6 pairs, RMS "), "{line}");
}

#[test]
fn a_source_that_ends_early_says_how_far_it_got() {
    let dir = scratch("early");
    let script_path = dir.join("points.toml");
    std::fs::write(&script_path, POINTS).unwrap();
    let opts = CalibrateOptions {
        device_script: Some(script_path.clone()),
        points: 8,
        out: dir.join("c.json"),
        ..CalibrateOptions::default()
    };
    let mut source = FakeController {
        script: WaypointScript::load(&script_path).unwrap(),
        truth: truth(),
        frame: 0,
        rng: 1,
    };
    let e = calibrate::run_live(&opts, &mut source).unwrap_err();
    assert_eq!(e, CalibrateError::Ended { got: 6, want: 8 });
}

fn pairs(points: &[DVec3]) -> Vec<PointPair> {
    points
        .iter()
        .map(|p| PointPair {
            device: *p,
            tracked: truth().transform_point(*p),
        })
        .collect()
}

#[test]
fn too_few_or_collinear_points_are_refused() {
    let three = pairs(&[DVec3::ZERO, DVec3::X * 0.1, DVec3::Y * 0.1]);
    let e = calibrate::solve(&three, "scripted").unwrap_err();
    assert_eq!(e, CalibrateError::TooFewPairs { got: 3 });
    assert!(e.to_string().contains("at least 4"), "{e}");
    // On a line (with 1 mm of wobble): the rotation about it is undetermined.
    let line = pairs(&[
        DVec3::ZERO,
        DVec3::new(0.05, 0.001, 0.0),
        DVec3::new(0.10, 0.0, 0.001),
        DVec3::new(0.15, -0.001, 0.0),
        DVec3::new(0.20, 0.0, 0.0),
    ]);
    let e = calibrate::solve(&line, "scripted").unwrap_err();
    assert!(matches!(e, CalibrateError::Degenerate { .. }), "{e:?}");
    assert!(e.to_string().contains("span less than 1 cm"), "{e}");
    let coincident = pairs(&[DVec3::ZERO; 5]);
    assert!(calibrate::solve(&coincident, "scripted").is_err());
    // A good planar set solves exactly.
    let plane = pairs(&[
        DVec3::ZERO,
        DVec3::X * 0.1,
        DVec3::Z * 0.1,
        DVec3::new(0.1, 0.0, 0.1),
    ]);
    let cal = calibrate::solve(&plane, "scripted").unwrap();
    assert!(cal.rms_mm < 1e-9 && cal.max_mm < 1e-9);
    assert!(
        cal.device_to_stage()
            .rotation
            .angle_between(truth().rotation)
            < 1e-7
    );
}

#[test]
fn a_poor_fit_warns_but_is_kept() {
    let mut p = pairs(&[
        DVec3::ZERO,
        DVec3::X * 0.1,
        DVec3::Z * 0.1,
        DVec3::new(0.1, 0.0, 0.1),
        DVec3::new(0.05, 0.1, 0.05),
    ]);
    p[4].tracked += DVec3::Y * 0.02;
    let cal = calibrate::solve(&p, "scripted").unwrap();
    assert!(cal.rms_mm > 3.0);
    assert!(cal.warning().unwrap().contains("above 3 mm"));
}

#[test]
fn csv_pairs_solve_offline_and_malformed_files_are_one_line_errors() {
    let dir = scratch("csv");
    let good = dir.join("pairs.csv");
    let mut text = format!("{}\n", calibrate::PAIRS_CSV_HEADER);
    for p in pairs(&[
        DVec3::ZERO,
        DVec3::X * 0.1,
        DVec3::Z * 0.1,
        DVec3::new(0.1, 0.0, 0.1),
        DVec3::new(0.05, 0.1, 0.05),
    ]) {
        let (d, t) = (p.device, p.tracked);
        text += &format!("{},{},{},{},{},{}\n", d.x, d.y, d.z, t.x, t.y, t.z);
    }
    std::fs::write(&good, &text).unwrap();
    let read = calibrate::read_pairs_csv(&good).unwrap();
    let cal = calibrate::solve(&read, "scripted").unwrap();
    assert!(cal.rms_mm < 1e-6);

    let bad = dir.join("bad.csv");
    std::fs::write(&bad, text.replace("0.1,0,0.1,", "0.1,zero,0.1,")).unwrap();
    let e = calibrate::read_pairs_csv(&bad).unwrap_err().to_string();
    assert!(
        e.contains("bad.csv:5:") && e.contains("zero") && !e.contains('\n'),
        "{e}"
    );

    let json = dir.join("broken.json");
    std::fs::write(&json, "{\n  \"version\": 1,\n  \"device\": \n}\n").unwrap();
    let e = Calibration::load(&json).unwrap_err().to_string();
    assert!(e.contains("broken.json:4:") && !e.contains('\n'), "{e}");

    let missing = dir.join("nope.json");
    let e = Calibration::load(&missing).unwrap_err().to_string();
    assert!(
        e.contains("nope.json") && e.contains("run `graspxr calibrate` first"),
        "{e}"
    );

    // Non-unit and non-finite rotations are refused.
    let saved = dir.join("cal.json");
    cal.save(&saved).unwrap();
    let mut skew = cal.clone();
    skew.device_to_stage.rotation_xyzw = [0.0, 0.0, 0.0, 0.9];
    std::fs::write(&saved, serde_json::to_string(&skew).unwrap()).unwrap();
    let e = Calibration::load(&saved).unwrap_err().to_string();
    assert!(
        e.contains("not a unit quaternion") && e.contains("cal.json"),
        "{e}"
    );
    let text = serde_json::to_string(&cal).unwrap().replacen(
        "\"translation_m\":[",
        "\"translation_m\":[1e999,",
        1,
    );
    std::fs::write(&saved, text).unwrap();
    assert!(Calibration::load(&saved).is_err());
}

#[test]
fn save_and_load_round_trip_exactly() {
    let dir = scratch("roundtrip");
    let p = pairs(&[
        DVec3::new(0.013, -0.2, 0.7),
        DVec3::new(0.1, 0.03, 0.0),
        DVec3::new(-0.05, 0.11, 0.09),
        DVec3::new(0.07, 0.07, -0.1),
    ]);
    let cal = calibrate::solve(&p, "scripted").unwrap();
    let path = dir.join("sub").join("calibration.json");
    cal.save(&path).unwrap();
    assert!(!dir.join("sub").join("calibration.json.tmp").exists());
    let back = Calibration::load(&path).unwrap();
    assert_eq!(back, cal);
    assert_eq!(back.device_to_stage(), cal.device_to_stage());
    // run's device → world composes the stage placement.
    let w = calibrate::default_stage_to_world();
    let x = DVec3::new(0.01, 0.02, 0.03);
    let want = w.transform_point(cal.device_to_stage().transform_point(x));
    assert!((cal.device_to_world(&w).transform_point(x) - want).length() < 1e-15);
}
