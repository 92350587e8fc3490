//! Colocation of a haptic device with the tracked space (DESIGN §3: eq 1's u is read "in
//! the world frame after the calibration transform"): the maths and the file of
//! `graspxr calibrate`, usable without a device, a headset or the app.
//!
//! The user holds the haptic device's tip (thimble) and a tracked controller's tip together at
//! ≥ 4 physical points and pulls the trigger at each. Each press records a point pair (device
//! frame, STAGE frame) once both have been still ([`PairCollector`]); [`solve`] fits the rigid
//! device → stage transform (Kabsch, `math::rigid_fit`), reports the residuals, and the
//! [`Calibration`] is saved as JSON. `graspxr run` then wraps the device in
//! `device::calibrated::Calibrated` with device → world = [`default_stage_to_world`] ∘
//! device → stage, so the rendered hand sits on the animator's fingers. The wiring (which
//! device, the live loop over a [`TrackedSource`]) is `app::calibrate`.
//!
//! Why a rigid fit and not an affine one: the arm's kinematics are already metric; an affine
//! fit would absorb tracking noise as shear and scale, and 4–6 points cannot tell them apart
//! from the noise. Why ≥ 4 points when 3 determine the rotation: with a fourth the residual
//! measures something, so a slipped thimble shows up as a large RMS instead of a wrong
//! transform that looks perfect.
//!
//! A module of its own because two layers need it: `xr` (the tracked controller is a
//! [`TrackedSource`]) and `app` (the command); in `app` it made `xr` import the app.

mod collector;
mod file;
mod fit;
mod source;

pub use collector::{Collected, PairCollector};
pub use file::{
    CalibratedArm, Calibration, PAIRS_CSV_HEADER, PairRecord, RigidTransform, default_path,
    read_pairs_csv, rfc3339, rfc3339_now,
};
pub use fit::solve;
pub use source::{TrackedFrame, TrackedSource};

use crate::math::Pose;
use glam::DVec3;

/// Fewest pairs [`solve`] accepts.
pub const MIN_PAIRS: usize = 4;
/// Smallest spread of the points across their second principal direction, m.
pub const MIN_SPAN_M: f64 = 0.01;
/// RMS residual above which the report warns (thimble slipped, controller tip offset wrong).
pub const WARN_RMS_MM: f64 = 3.0;

/// Where the scene's world frame sits in the OpenXR STAGE space: the scene's origin is on a
/// virtual table top 0.80 m above the stage floor and 0.35 m in front of the stage origin
/// (the user stands at the stage origin facing −Z), axes parallel (both +Y up, DESIGN §4).
/// So world = stage − (0, 0.80, −0.35), i.e. stage → world is the translation (0, −0.80,
/// +0.35): a scene object at the world origin appears on the table at arm's reach.
pub fn default_stage_to_world() -> Pose {
    Pose::from_translation(DVec3::new(0.0, -0.80, 0.35))
}

/// Everything that can go wrong, one line each, naming the file and the fix.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CalibrateError {
    #[error("{path}: no calibration file; run `graspxr calibrate` first")]
    Missing { path: String },
    #[error("{path}:{line}:{column}: {why}; fix the file or run `graspxr calibrate` again")]
    Malformed {
        path: String,
        line: usize,
        column: usize,
        why: String,
    },
    #[error("{path}: {why}; refused, run `graspxr calibrate` again")]
    Refused { path: String, why: String },
    #[error("{path}: {why}")]
    Io { path: String, why: String },
    #[error("{got} point pairs: a calibration needs at least {MIN_PAIRS}; record more points")]
    TooFewPairs { got: usize },
    #[error(
        "the points span less than 1 cm across ({span_mm:.1} mm); touch points that span a plane or a volume"
    )]
    Degenerate { span_mm: f64 },
    #[error("point pair {index}: non-finite coordinates; check the device and the tracking")]
    NonFinite { index: usize },
    #[error("{device}: {why}")]
    Device { device: String, why: String },
    #[error("tracked source: {0}")]
    Tracked(String),
    #[error(
        "the tracked source ended after {got} of {want} points; calibrate again and record every point"
    )]
    Ended { got: usize, want: usize },
}

/// One physical point seen in both frames, metres.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PointPair {
    /// Haptic device tip, device frame.
    pub device: DVec3,
    /// Tracked controller tip, STAGE frame.
    pub tracked: DVec3,
}

#[cfg(test)]
mod tests {
    use super::file::parse_pairs_csv;
    use super::*;

    #[test]
    fn rfc3339_formats_known_dates() {
        assert_eq!(rfc3339(0), "1970-01-01T00:00:00Z");
        assert_eq!(rfc3339(951_782_400), "2000-02-29T00:00:00Z");
        assert_eq!(rfc3339(1_700_000_000), "2023-11-14T22:13:20Z");
    }

    #[test]
    fn stage_to_world_puts_the_table_top_at_the_origin() {
        let w = default_stage_to_world();
        let p = w.transform_point(DVec3::new(0.0, 0.80, -0.35));
        assert!(p.length() < 1e-15, "{p}");
    }

    fn still(c: &mut PairCollector, t0: f64, d: DVec3, s: DVec3) -> f64 {
        let mut t = t0;
        for _ in 0..30 {
            assert_eq!(c.feed(t, d, s, false), Collected::Nothing);
            t += 1.0 / 90.0;
        }
        t
    }

    #[test]
    fn collector_records_still_presses_and_refuses_moving_or_repeated_ones() {
        let mut c = PairCollector::new(4);
        assert!(c.status().starts_with("point 1/4"), "{}", c.status());
        // Pressing right away: not a quarter second of data yet.
        assert_eq!(
            c.feed(0.0, DVec3::ZERO, DVec3::ONE, true),
            Collected::Refused
        );
        assert!(c.status().contains("quarter second"), "{}", c.status());
        let t = still(&mut c, 0.01, DVec3::ZERO, DVec3::ONE);
        assert_eq!(
            c.feed(t, DVec3::ZERO, DVec3::ONE, true),
            Collected::Recorded(1)
        );
        // Holding the trigger is not a new press.
        assert_eq!(
            c.feed(t + 0.01, DVec3::ZERO, DVec3::ONE, true),
            Collected::Nothing
        );
        assert!(c.status().starts_with("point 2/4"));
        // A moving controller: refused with the motion in mm.
        let mut t = t + 0.02;
        for i in 0..30 {
            let s = DVec3::ONE + DVec3::X * (0.001 * i as f64);
            c.feed(t, DVec3::X * 0.1, s, false);
            t += 1.0 / 90.0;
        }
        assert_eq!(
            c.feed(t, DVec3::X * 0.1, DVec3::ONE, true),
            Collected::Refused
        );
        assert!(c.status().contains("controller moved"), "{}", c.status());
        // Too close to point 1.
        let t = still(&mut c, t + 0.01, DVec3::X * 0.01, DVec3::ONE);
        assert_eq!(
            c.feed(t, DVec3::X * 0.01, DVec3::ONE, true),
            Collected::Refused
        );
        assert!(c.status().contains("from point 1"), "{}", c.status());
        let mut t = t + 0.01;
        for k in 1..4 {
            let d = DVec3::new(0.05 * k as f64, 0.03 * (k % 2) as f64, 0.0);
            t = still(&mut c, t, d, d + DVec3::ONE);
            c.feed(t, d, d + DVec3::ONE, false);
            assert_eq!(
                c.feed(t + 0.001, d, d + DVec3::ONE, true),
                Collected::Recorded(k + 1)
            );
            t += 0.01;
        }
        assert!(c.done());
        assert_eq!(c.status(), "all 4 points recorded");
        assert_eq!(c.pairs().len(), 4);
        assert!((c.pairs()[2].device - DVec3::new(0.1, 0.0, 0.0)).length() < 1e-12);
    }

    #[test]
    fn csv_parses_and_bad_rows_name_line_and_column() {
        let ok = format!("{PAIRS_CSV_HEADER}\n0,0,0,1,1,1\n# note\n0.1,0,0,1.1,1,1\n");
        let p = parse_pairs_csv(&ok).unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!(p[1].tracked, DVec3::new(1.1, 1.0, 1.0));
        let e = parse_pairs_csv(&format!("{PAIRS_CSV_HEADER}\n0,0,x,1,1,1\n")).unwrap_err();
        assert_eq!((e.0, e.1), (2, 5), "{e:?}");
        assert!(parse_pairs_csv("a,b\n").unwrap_err().2.contains("header"));
        let e = parse_pairs_csv(&format!("{PAIRS_CSV_HEADER}\n0,0,0,1,1\n")).unwrap_err();
        assert!(e.2.contains("found 5"), "{e:?}");
    }

    #[test]
    fn a_file_without_arms_still_loads_and_other_arms_are_named() {
        // A version-1 file written before issue 10: no device_kind, no arms.
        let old = r#"{"version": 1, "device": "scripted",
            "device_to_stage": {"rotation_xyzw": [0, 0, 0, 1], "translation_m": [0.1, 0.9, -0.3]},
            "rms_mm": 0.2, "max_mm": 0.3, "pairs": [], "created": "2026-12-01T00:00:00Z"}"#;
        let dir = std::env::temp_dir().join(format!("graspxr-colocate-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("old.json");
        std::fs::write(&path, old).unwrap();
        let mut cal = Calibration::load(&path).unwrap();
        assert_eq!((cal.device_kind.as_deref(), cal.arms.len()), (None, 0));
        assert_eq!(
            cal.mismatch("phantom", &[]),
            None,
            "an old file cannot tell"
        );
        let arm = |role: &str, name: &str, serial: &str| CalibratedArm {
            role: role.into(),
            name: name.into(),
            serial: serial.into(),
        };
        let pair = [
            arm("thumb", "PHANToM 1", "A"),
            arm("index", "PHANToM 2", "B"),
        ];
        cal.device_kind = Some("phantom".into());
        cal.arms = pair.to_vec();
        assert_eq!(cal.mismatch("phantom", &pair), None);
        // Saved with the new fields, read back the same.
        cal.save(&path).unwrap();
        assert_eq!(Calibration::load(&path).unwrap(), cal);
        let swapped = [
            arm("thumb", "PHANToM 1", "B"),
            arm("index", "PHANToM 2", "A"),
        ];
        let w = cal.mismatch("phantom", &swapped).unwrap();
        assert!(
            w.contains("thumb PHANToM 1 (serial A)") && w.contains("thumb PHANToM 1 (serial B)"),
            "{w}"
        );
        assert!(!w.contains('\n'), "{w}");
        let w = cal.mismatch("dhd", &[]).unwrap();
        assert!(w.contains("made with --device phantom, not dhd"), "{w}");
    }
}
