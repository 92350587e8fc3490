//! The calibration file (JSON, `version` 1), its default place, and point pairs from CSV.

use std::path::{Path, PathBuf};

use glam::{DQuat, DVec3};
use serde::{Deserialize, Serialize};

use super::{CalibrateError, PointPair, WARN_RMS_MM};
use crate::math::Pose;

/// Default calibration file: `$XDG_CONFIG_HOME/graspxr/calibration.json`, else
/// `~/.config/graspxr/calibration.json`; `None` without either variable.
pub fn default_path() -> Option<PathBuf> {
    let base = std::env::var_os("XDG_CONFIG_HOME")
        .map(PathBuf::from)
        .filter(|p| p.is_absolute())
        .or_else(|| {
            std::env::var_os("HOME")
                .filter(|h| !h.is_empty())
                .map(|h| PathBuf::from(h).join(".config"))
        })?;
    Some(base.join("graspxr").join("calibration.json"))
}

/// The rigid transform as stored.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RigidTransform {
    pub rotation_xyzw: [f64; 4],
    pub translation_m: [f64; 3],
}

impl From<Pose> for RigidTransform {
    fn from(p: Pose) -> Self {
        let q = p.rotation.normalize();
        Self {
            rotation_xyzw: [q.x, q.y, q.z, q.w],
            translation_m: p.translation.to_array(),
        }
    }
}

/// One recorded pair with its residual after the fit.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PairRecord {
    pub device_m: [f64; 3],
    pub tracked_m: [f64; 3],
    pub residual_mm: f64,
}

/// One haptic arm a calibration was made with (its role and identity), so `run` can tell
/// when the arms it opened are not the ones calibrated (another arm, swapped cables).
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CalibratedArm {
    /// `"thumb"`, `"index"`, or `"both"` (one arm drives both fingertips).
    pub role: String,
    /// Touch_Setup name or DHD system name.
    pub name: String,
    /// Serial number as the device reports it (empty when it reports none).
    #[serde(default)]
    pub serial: String,
}

/// The calibration file (`version` 1; `device_kind` and `arms` were added by issue 10 and are
/// optional, so older files still load).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub version: u32,
    /// Which device was calibrated (its `HapticDevice::name`).
    pub device: String,
    /// `--device` it was made with: `"phantom"`, `"dhd"`, `"scripted"` (absent: not recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub device_kind: Option<String>,
    /// The haptic arms whose common frame `device_to_stage` places (both roles of two arms in
    /// one calibration; see docs/formats/calibration.md). Empty: not recorded.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub arms: Vec<CalibratedArm>,
    pub device_to_stage: RigidTransform,
    pub rms_mm: f64,
    pub max_mm: f64,
    pub pairs: Vec<PairRecord>,
    /// RFC 3339, UTC.
    pub created: String,
}

impl Calibration {
    pub const VERSION: u32 = 1;

    /// The device → stage transform.
    pub fn device_to_stage(&self) -> Pose {
        let [x, y, z, w] = self.device_to_stage.rotation_xyzw;
        Pose::new(
            DQuat::from_xyzw(x, y, z, w).normalize(),
            DVec3::from_array(self.device_to_stage.translation_m),
        )
    }

    /// Device → world for `run`: `stage_to_world ∘ device_to_stage`.
    pub fn device_to_world(&self, stage_to_world: &Pose) -> Pose {
        stage_to_world.mul_pose(&self.device_to_stage())
    }

    /// A warning line when `opened` (kind, arms) are not the device this calibration was made
    /// with; `None` when they match or the file does not say (older files).
    pub fn mismatch(&self, kind: &str, opened: &[CalibratedArm]) -> Option<String> {
        if let Some(k) = self.device_kind.as_deref().filter(|k| *k != kind) {
            return Some(format!(
                "warning: this calibration was made with --device {k}, not {kind}; run `graspxr calibrate --device {kind}`"
            ));
        }
        if self.arms.is_empty() {
            return None;
        }
        let same = self.arms.len() == opened.len()
            && self.arms.iter().zip(opened).all(|(a, b)| {
                a.role == b.role
                    && a.name == b.name
                    && (a.serial.is_empty() || a.serial == b.serial)
            });
        let list = |arms: &[CalibratedArm]| {
            arms.iter()
                .map(|a| format!("{} {} (serial {})", a.role, a.name, a.serial))
                .collect::<Vec<_>>()
                .join(", ")
        };
        (!same).then(|| {
            format!(
                "warning: this calibration was made with {}, but the arms are {}; run `graspxr calibrate --device {kind}` again",
                list(&self.arms),
                list(opened)
            )
        })
    }

    /// A warning line when the fit is poor (RMS above [`WARN_RMS_MM`]); not a failure.
    pub fn warning(&self) -> Option<String> {
        (self.rms_mm > WARN_RMS_MM).then(|| {
            format!(
                "warning: RMS residual {:.2} mm is above {WARN_RMS_MM} mm; check that the thimble \
                 and the controller tip touched the same spots, and calibrate again",
                self.rms_mm
            )
        })
    }

    /// `calibration: 5 pairs, RMS 0.31 mm, max 0.52 mm → FILE`.
    pub fn report_line(&self, path: &Path) -> String {
        format!(
            "calibration: {} pairs, RMS {:.2} mm, max {:.2} mm → {}",
            self.pairs.len(),
            self.rms_mm,
            self.max_mm,
            path.display()
        )
    }

    /// Reads and checks a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibrateError> {
        let name = path.display().to_string();
        let text = match std::fs::read_to_string(path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                return Err(CalibrateError::Missing { path: name });
            }
            Err(e) => {
                return Err(CalibrateError::Io {
                    path: name,
                    why: e.to_string(),
                });
            }
        };
        let cal: Calibration =
            serde_json::from_str(&text).map_err(|e| CalibrateError::Malformed {
                path: name.clone(),
                line: e.line(),
                column: e.column(),
                why: one_line(&e.to_string()),
            })?;
        cal.check()
            .map_err(|why| CalibrateError::Refused { path: name, why })?;
        Ok(cal)
    }

    fn check(&self) -> Result<(), String> {
        if self.version != Self::VERSION {
            return Err(format!(
                "version {} (this build reads version {})",
                self.version,
                Self::VERSION
            ));
        }
        let q = self.device_to_stage.rotation_xyzw;
        let t = self.device_to_stage.translation_m;
        if !q.iter().chain(&t).all(|v| v.is_finite()) {
            return Err("device_to_stage has non-finite numbers".into());
        }
        let len = q.iter().map(|v| v * v).sum::<f64>().sqrt();
        if (len - 1.0).abs() > 1e-6 {
            return Err(format!(
                "rotation_xyzw is not a unit quaternion (length {len:.6})"
            ));
        }
        Ok(())
    }

    /// Writes the file atomically (a temporary file beside it, then rename), creating the
    /// folder, so a crash never leaves a half-written calibration for `run` to load.
    pub fn save(&self, path: &Path) -> Result<(), CalibrateError> {
        let io = |e: std::io::Error| CalibrateError::Io {
            path: path.display().to_string(),
            why: e.to_string(),
        };
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(io)?;
        }
        let text = serde_json::to_string_pretty(self).map_err(|e| CalibrateError::Io {
            path: path.display().to_string(),
            why: e.to_string(),
        })?;
        let mut tmp = path.as_os_str().to_owned();
        tmp.push(".tmp");
        let tmp = PathBuf::from(tmp);
        std::fs::write(&tmp, text + "\n").map_err(io)?;
        std::fs::rename(&tmp, path).map_err(|e| {
            let _ = std::fs::remove_file(&tmp);
            io(e)
        })
    }
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Reads point pairs from CSV with the header
/// `device_x,device_y,device_z,tracked_x,tracked_y,tracked_z` (metres).
pub fn read_pairs_csv(path: &Path) -> Result<Vec<PointPair>, CalibrateError> {
    let name = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| CalibrateError::Io {
        path: name.clone(),
        why: e.to_string(),
    })?;
    parse_pairs_csv(&text).map_err(|(line, column, why)| CalibrateError::Malformed {
        path: name,
        line,
        column,
        why,
    })
}

/// The CSV header [`read_pairs_csv`] expects.
pub const PAIRS_CSV_HEADER: &str = "device_x,device_y,device_z,tracked_x,tracked_y,tracked_z";

pub(super) fn parse_pairs_csv(text: &str) -> Result<Vec<PointPair>, (usize, usize, String)> {
    let mut lines = text
        .lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
    let header_ok = lines
        .next()
        .is_some_and(|(_, h)| h.split(',').map(str::trim).eq(PAIRS_CSV_HEADER.split(',')));
    if !header_ok {
        return Err((1, 1, format!("expected the header `{PAIRS_CSV_HEADER}`")));
    }
    let mut pairs = Vec::new();
    for (line, l) in lines {
        let mut v = [0.0f64; 6];
        let mut fields = l.split(',');
        let mut column = 1;
        for (k, slot) in v.iter_mut().enumerate() {
            let f = fields.next().ok_or((
                line,
                l.len() + 1,
                format!("expected 6 numbers, found {k}"),
            ))?;
            *slot = f
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or((
                    line,
                    column,
                    format!("`{}` is not a finite number", f.trim()),
                ))?;
            column += f.len() + 1;
        }
        if fields.next().is_some() {
            return Err((line, column, "more than 6 fields".into()));
        }
        pairs.push(PointPair {
            device: DVec3::new(v[0], v[1], v[2]),
            tracked: DVec3::new(v[3], v[4], v[5]),
        });
    }
    Ok(pairs)
}

/// Now as RFC 3339 UTC (`2025-01-31T12:00:00Z`).
pub fn rfc3339_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    rfc3339(secs)
}

/// Unix seconds → RFC 3339 UTC (days → civil date after H. Hinnant's algorithm).
pub fn rfc3339(unix_s: u64) -> String {
    let days = (unix_s / 86_400) as i64;
    let rem = unix_s % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        rem / 60 % 60,
        rem % 60
    )
}
