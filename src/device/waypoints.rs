//! A scripted single-tip haptic device that visits a list of points and holds at each: the
//! stand-in for a haptic arm's thimble during `graspxr calibrate` tests and demos (the user
//! would move a real arm's tip to each point by hand).
//!
//! Script (`--device-script points.toml`, device frame, metres):
//! ```toml
//! move_s = 1.0          # optional: time to travel between points (default 1 s)
//! [[point]]
//! position = [0.0, 0.1, 0.0]
//! hold_s = 1.5          # optional (default 1.5 s)
//! ```
//! Motion between points is a minimum-jerk path (continuous position, velocity and
//! acceleration, like a hand's reach) and the hold is exactly at the point, so a test knows
//! the true tip at every instant from [`WaypointScript::position_at`]. Why not the scripted
//! operator of [`super::sim`]: it follows grasp tasks around scene objects with two fingers
//! and force-driven steps; calibration needs one tip parked exactly, which this is in a page.
//! Both fingertips are reported at the tip (a one-point device): the calibration's device
//! point is their midpoint.

use std::path::Path;

use glam::DVec3;
use serde::Deserialize;

use super::{DeviceFault, HapticDevice};
use crate::types::FingertipInput;

/// One point of the script.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Waypoint {
    pub position: DVec3,
    pub hold_s: f64,
}

/// The points to visit and how fast.
#[derive(Clone, Debug, PartialEq)]
pub struct WaypointScript {
    pub points: Vec<Waypoint>,
    pub move_s: f64,
}

/// Where the script has the tip at a given time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WaypointState {
    pub position: DVec3,
    /// Holding at point `i`; `None` while moving.
    pub holding: Option<usize>,
    /// Seconds into the current hold or move.
    pub elapsed_s: f64,
    /// The last hold is over.
    pub finished: bool,
}

/// A script file that could not be used. One line, naming the file.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{path}: {why}")]
pub struct WaypointError {
    pub path: String,
    pub why: String,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScript {
    move_s: Option<f64>,
    #[serde(default)]
    point: Vec<RawPoint>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPoint {
    position: [f64; 3],
    hold_s: Option<f64>,
}

impl WaypointScript {
    pub const DEFAULT_HOLD_S: f64 = 1.5;
    pub const DEFAULT_MOVE_S: f64 = 1.0;

    /// Loads a `[[point]]` TOML script.
    pub fn load(path: &Path) -> Result<Self, WaypointError> {
        let err = |why: String| WaypointError {
            path: path.display().to_string(),
            why,
        };
        let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
        Self::from_toml(&text).map_err(err)
    }

    /// Parses script text; the error is one line (with `line:col` for syntax errors).
    pub fn from_toml(text: &str) -> Result<Self, String> {
        let raw: RawScript = toml::from_str(text).map_err(|e| {
            let (line, col) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            let msg = e.message().split_whitespace().collect::<Vec<_>>().join(" ");
            format!("{line}:{col}: {msg}")
        })?;
        let move_s = raw.move_s.unwrap_or(Self::DEFAULT_MOVE_S);
        if !(move_s.is_finite() && move_s > 0.0) {
            return Err(format!(
                "move_s = {move_s}: must be a positive number of seconds"
            ));
        }
        if raw.point.is_empty() {
            return Err("no [[point]] entries; list the points the tip visits".into());
        }
        let mut points = Vec::with_capacity(raw.point.len());
        for (i, p) in raw.point.iter().enumerate() {
            let position = DVec3::from_array(p.position);
            let hold_s = p.hold_s.unwrap_or(Self::DEFAULT_HOLD_S);
            if !position.is_finite() {
                return Err(format!("point {}: position is not finite", i + 1));
            }
            if !(hold_s.is_finite() && hold_s > 0.0) {
                return Err(format!(
                    "point {}: hold_s = {hold_s} must be positive",
                    i + 1
                ));
            }
            points.push(Waypoint { position, hold_s });
        }
        Ok(Self { points, move_s })
    }

    /// Total time: every hold plus every move between them.
    pub fn duration_s(&self) -> f64 {
        self.points.iter().map(|p| p.hold_s).sum::<f64>()
            + self.move_s * self.points.len().saturating_sub(1) as f64
    }

    /// The tip at `t` seconds after the start (holding at the first point at t = 0).
    pub fn position_at(&self, t: f64) -> WaypointState {
        let mut t = if t.is_finite() { t.max(0.0) } else { 0.0 };
        let Some(last) = self.points.last() else {
            return WaypointState {
                position: DVec3::ZERO,
                holding: None,
                elapsed_s: 0.0,
                finished: true,
            };
        };
        for (i, p) in self.points.iter().enumerate() {
            if t < p.hold_s {
                return WaypointState {
                    position: p.position,
                    holding: Some(i),
                    elapsed_s: t,
                    finished: false,
                };
            }
            t -= p.hold_s;
            let Some(next) = self.points.get(i + 1) else {
                break;
            };
            if t < self.move_s {
                let s = t / self.move_s;
                // Minimum jerk: 10s³ − 15s⁴ + 6s⁵.
                let k = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s);
                return WaypointState {
                    position: p.position.lerp(next.position, k),
                    holding: None,
                    elapsed_s: t,
                    finished: false,
                };
            }
            t -= self.move_s;
        }
        WaypointState {
            position: last.position,
            holding: Some(self.points.len() - 1),
            elapsed_s: last.hold_s + t,
            finished: true,
        }
    }
}

fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

/// The device: plays a [`WaypointScript`] in the time its `read` calls add up to.
pub struct WaypointDevice {
    script: WaypointScript,
    time_s: f64,
    state: WaypointState,
    last_forces: [DVec3; 2],
}

impl WaypointDevice {
    pub fn new(script: WaypointScript) -> Self {
        let state = script.position_at(0.0);
        Self {
            script,
            time_s: 0.0,
            state,
            last_forces: [DVec3::ZERO; 2],
        }
    }

    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    pub fn state(&self) -> WaypointState {
        self.state
    }

    pub fn script(&self) -> &WaypointScript {
        &self.script
    }

    /// Last commanded forces (the scripted tip ignores them).
    pub fn last_forces(&self) -> [DVec3; 2] {
        self.last_forces
    }
}

impl HapticDevice for WaypointDevice {
    fn name(&self) -> &str {
        "scripted"
    }

    fn read(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault> {
        if dt.is_finite() && dt > 0.0 {
            self.time_s += dt;
        }
        self.state = self.script.position_at(self.time_s);
        let p = self.state.position;
        Ok(FingertipInput {
            thumb: p,
            index: p,
            index_dir: None,
        })
    }

    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        self.last_forces = forces;
        Ok(())
    }

    fn zero_forces(&mut self) {
        self.last_forces = [DVec3::ZERO; 2];
    }

    fn finished(&self) -> bool {
        self.state.finished
    }

    fn phase(&self) -> u16 {
        self.state.holding.map_or(0, |i| i as u16 + 1)
    }

    fn phase_label(&self) -> &str {
        if self.state.holding.is_some() {
            "hold"
        } else {
            "move"
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = "move_s = 0.5\n[[point]]\nposition = [0, 0, 0]\nhold_s = 1.0\n\
                        [[point]]\nposition = [0.1, 0, 0]\n";

    #[test]
    fn visits_holds_and_moves_smoothly() {
        let s = WaypointScript::from_toml(TEXT).unwrap();
        assert_eq!(s.points[1].hold_s, WaypointScript::DEFAULT_HOLD_S);
        assert!((s.duration_s() - 3.0).abs() < 1e-12);
        assert_eq!(s.position_at(0.5).holding, Some(0));
        let mid = s.position_at(1.25);
        assert_eq!(mid.holding, None);
        assert!((mid.position.x - 0.05).abs() < 1e-12);
        let held = s.position_at(2.0);
        assert_eq!(
            (held.holding, held.position),
            (Some(1), DVec3::new(0.1, 0.0, 0.0))
        );
        assert!(s.position_at(3.5).finished);
        let mut d = WaypointDevice::new(s);
        let mut prev = d.read(0.0).unwrap().index;
        for _ in 0..3010 {
            let p = d.read(1e-3).unwrap().index;
            // Peak min-jerk speed 1.875·Δ/T = 0.375 m/s → ≤ 0.375 mm per ms.
            assert!((p - prev).length() <= 0.376e-3);
            prev = p;
        }
        assert!(d.finished());
    }

    #[test]
    fn bad_scripts_are_one_line_errors() {
        let e = WaypointScript::from_toml("[[point]]\nposition = [0, 0]\n").unwrap_err();
        assert!(e.starts_with("2:"), "{e}");
        assert!(!e.contains('\n'));
        assert!(
            WaypointScript::from_toml("")
                .unwrap_err()
                .contains("[[point]]")
        );
        let e = WaypointScript::from_toml("[[point]]\nposition = [0, 0, 0]\nhold_s = -1\n");
        assert!(e.unwrap_err().contains("hold_s"));
    }
}
