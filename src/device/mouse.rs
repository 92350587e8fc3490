//! Mouse and keyboard as a two-fingertip device, for the desktop mode without haptic arms.
//!
//! The window thread owns the input events and turns them into an *intent* (where the
//! grasper should be, how open, how rolled) with [`MouseMapper`]; the intent crosses to the
//! real-time thread through a triple buffer (lock-free, newest wins), where [`MouseDevice`]
//! follows it. Why follow instead of jump: the window sees input at ~60 Hz and the loop runs
//! at 1–4 kHz, so a raw intent is a staircase whose steps would be velocity spikes in the
//! proxies' damping (eq 10's B term) and in the fingertip forces; a critically damped
//! second-order follower (time constant [`MouseDevice::TIME_CONSTANT_S`]) turns them into
//! smooth motion, like a hand moving a thimble.
//!
//! A mouse renders no force: [`MouseDevice::write_forces`] only keeps the last command so the
//! UI can show what a haptic arm would have pushed.
//!
//! Mapping (the same text is [`MouseMapper::HELP`], shown on screen and in the README):
//! moving the mouse with the left button held moves the grasper in the view plane, the wheel
//! moves it along the view direction, `A`/`Z` open/close the aperture, `Q`/`E` roll the
//! grasp about the pointing direction.

use glam::{DQuat, DVec3};
use triple_buffer::{Input, Output, triple_buffer};

use super::{DeviceFault, HapticDevice};
use crate::types::FingertipInput;

/// What the user asks for: the grasper's world position, aperture and roll.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MouseIntent {
    /// Grasper centre in the world frame, metres (eq 4's `s·(a+b)/2`).
    pub centre: DVec3,
    /// Fingertip separation ‖a − b‖, metres (eq 3's r; not scaled by s).
    pub aperture: f64,
    /// Rotation of the thumb→index axis about the pointing direction, radians.
    pub roll: f64,
}

/// View the mapper moves in: camera right and up (view plane) and forward (depth), unit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ViewBasis {
    pub right: DVec3,
    pub up: DVec3,
    pub forward: DVec3,
    /// Metres of grasper motion per pixel of mouse motion (depends on the camera distance).
    pub metres_per_pixel: f64,
}

/// Keys the mapper understands (the window layer translates its key codes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum MouseKey {
    Open,
    Close,
    RollLeft,
    RollRight,
}

/// Turns input events into a [`MouseIntent`] (window thread). Pure: no window needed, so
/// tests inject events exactly as the window layer does.
#[derive(Clone, Debug)]
pub struct MouseMapper {
    intent: MouseIntent,
    /// Metres of depth per wheel line.
    pub wheel_step_m: f64,
    /// Aperture change per second while Open/Close is held, m/s.
    pub aperture_speed: f64,
    /// Roll rate while a roll key is held, rad/s.
    pub roll_speed: f64,
    pub min_aperture: f64,
    pub max_aperture: f64,
}

impl MouseMapper {
    /// The controls, one per line, for the on-screen help and the README.
    pub const HELP: &'static str = "left drag: move hand in the view plane\n\
wheel: move hand toward / away from the camera\n\
A / Z: open / close the grasp\n\
Q / E: roll the grasp\n\
right drag: orbit camera, middle drag: pan, ctrl+wheel: zoom";

    pub fn new(start: MouseIntent) -> Self {
        Self {
            intent: start,
            wheel_step_m: 0.01,
            aperture_speed: 0.05,
            roll_speed: 1.5,
            min_aperture: 0.01,
            max_aperture: 0.15,
        }
    }

    pub fn intent(&self) -> MouseIntent {
        self.intent
    }

    /// A drag of `(dx, dy)` pixels (screen y down) moves the grasper in the view plane.
    pub fn drag(&mut self, view: &ViewBasis, dx: f64, dy: f64) {
        if !(dx.is_finite() && dy.is_finite()) {
            return;
        }
        let d = (view.right * dx - view.up * dy) * view.metres_per_pixel;
        if d.is_finite() {
            self.intent.centre += d;
        }
    }

    /// `lines` wheel notches (positive = away from the user, into the scene).
    pub fn wheel(&mut self, view: &ViewBasis, lines: f64) {
        if lines.is_finite() && view.forward.is_finite() {
            self.intent.centre += view.forward * (lines * self.wheel_step_m);
        }
    }

    /// `key` held for `dt` seconds.
    pub fn key(&mut self, key: MouseKey, dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let i = &mut self.intent;
        match key {
            MouseKey::Open => i.aperture += self.aperture_speed * dt,
            MouseKey::Close => i.aperture -= self.aperture_speed * dt,
            MouseKey::RollLeft => i.roll += self.roll_speed * dt,
            MouseKey::RollRight => i.roll -= self.roll_speed * dt,
        }
        i.aperture = i.aperture.clamp(self.min_aperture, self.max_aperture);
        i.roll = i.roll.rem_euclid(std::f64::consts::TAU);
    }
}

/// Geometry of the simulated thimbles: how an intent becomes two fingertip positions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MouseGeometry {
    /// Workspace scale s (must match the grasper's): device positions are world / s.
    pub scale: f64,
    /// Index pointing direction reported as the gimbal reading.
    pub pointing: DVec3,
    /// Thumb→index axis at zero roll (perpendicular to `pointing`).
    pub grasp_axis: DVec3,
}

impl Default for MouseGeometry {
    fn default() -> Self {
        Self {
            scale: 2.5,
            pointing: DVec3::NEG_Y,
            grasp_axis: DVec3::X,
        }
    }
}

/// The window side of the device: publish the newest intent.
pub struct MouseSender {
    input: Input<MouseIntent>,
}

impl MouseSender {
    pub fn send(&mut self, intent: MouseIntent) {
        self.input.write(intent);
    }
}

/// The real-time side: follows the intent with a critically damped second-order filter.
pub struct MouseDevice {
    name: String,
    geometry: MouseGeometry,
    output: Output<MouseIntent>,
    /// Filtered centre, aperture and roll, and their rates.
    state: [f64; 5],
    rate: [f64; 5],
    last_forces: [DVec3; 2],
}

impl MouseDevice {
    /// Follower time constant, s: fast enough to feel direct, slow enough to smooth 60 Hz.
    pub const TIME_CONSTANT_S: f64 = 0.03;

    /// A device starting at `start`, and the sender the window thread keeps.
    pub fn new(geometry: MouseGeometry, start: MouseIntent) -> (Self, MouseSender) {
        let (input, output) = triple_buffer(&start);
        let state = [
            start.centre.x,
            start.centre.y,
            start.centre.z,
            start.aperture,
            start.roll,
        ];
        (
            Self {
                name: "mouse".into(),
                geometry,
                output,
                state,
                rate: [0.0; 5],
                last_forces: [DVec3::ZERO; 2],
            },
            MouseSender { input },
        )
    }

    /// The force a haptic arm would have rendered last tick, [thumb, index].
    pub fn last_forces(&self) -> [DVec3; 2] {
        self.last_forces
    }

    fn fingertips(&self) -> FingertipInput {
        let g = self.geometry;
        let [x, y, z, aperture, roll] = self.state;
        let pointing = g.pointing.normalize_or(DVec3::NEG_Y);
        let axis = DQuat::from_axis_angle(pointing, roll) * g.grasp_axis.normalize_or(DVec3::X);
        let c = DVec3::new(x, y, z) / g.scale;
        let half = axis * (0.5 * aperture);
        FingertipInput {
            thumb: c + half,
            index: c - half,
            index_dir: Some(pointing),
        }
    }
}

impl HapticDevice for MouseDevice {
    fn name(&self) -> &str {
        &self.name
    }

    fn read(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault> {
        let target = *self.output.read();
        if dt.is_finite() && dt > 0.0 {
            let goal = [
                target.centre.x,
                target.centre.y,
                target.centre.z,
                target.aperture,
                // Roll follows the shortest way round.
                self.state[4]
                    + (target.roll - self.state[4] + std::f64::consts::PI)
                        .rem_euclid(std::f64::consts::TAU)
                    - std::f64::consts::PI,
            ];
            let w = 1.0 / Self::TIME_CONSTANT_S;
            // Semi-implicit Euler of x'' = w²(goal − x) − 2w x': stable for dt ≪ 1/w.
            let h = dt.min(0.25 * Self::TIME_CONSTANT_S);
            let mut left = dt;
            while left > 0.0 {
                let step = left.min(h);
                for ((x, v), g) in self.state.iter_mut().zip(&mut self.rate).zip(goal) {
                    if g.is_finite() {
                        let a = w * w * (g - *x) - 2.0 * w * *v;
                        *v += a * step;
                        *x += *v * step;
                    }
                }
                left -= step;
            }
        }
        Ok(self.fingertips())
    }

    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        self.last_forces = forces;
        Ok(())
    }

    fn zero_forces(&mut self) {
        self.last_forces = [DVec3::ZERO; 2];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view() -> ViewBasis {
        ViewBasis {
            right: DVec3::X,
            up: DVec3::Y,
            forward: DVec3::NEG_Z,
            metres_per_pixel: 0.001,
        }
    }

    fn start() -> MouseIntent {
        MouseIntent {
            centre: DVec3::new(0.0, 0.2, 0.0),
            aperture: 0.06,
            roll: 0.0,
        }
    }

    #[test]
    fn drag_wheel_and_keys_move_the_intent_in_view_axes() {
        let mut m = MouseMapper::new(start());
        m.drag(&view(), 100.0, 50.0);
        let c = m.intent().centre;
        assert!((c - DVec3::new(0.1, 0.15, 0.0)).length() < 1e-12, "{c}");
        m.wheel(&view(), 3.0);
        assert!((m.intent().centre.z + 0.03).abs() < 1e-12);
        m.key(MouseKey::Close, 0.5);
        assert!((m.intent().aperture - 0.035).abs() < 1e-12);
        m.key(MouseKey::Close, 10.0);
        assert_eq!(m.intent().aperture, m.min_aperture);
        m.key(MouseKey::RollLeft, 0.2);
        assert!((m.intent().roll - 0.3).abs() < 1e-12);
        // Garbage input changes nothing.
        let before = m.intent();
        m.drag(&view(), f64::NAN, 1.0);
        m.wheel(&view(), f64::INFINITY);
        m.key(MouseKey::Open, f64::NAN);
        assert_eq!(m.intent(), before);
    }

    #[test]
    fn device_follows_the_intent_smoothly_and_reports_the_grasp() {
        let g = MouseGeometry::default();
        let (mut dev, mut tx) = MouseDevice::new(g, start());
        let u0 = dev.read(1.0 / 1500.0).unwrap();
        assert!(((u0.thumb - u0.index).length() - 0.06).abs() < 1e-12);
        assert!(((u0.thumb + u0.index) * 0.5 * g.scale - start().centre).length() < 1e-12);
        // A 10 cm step of the intent: no jump, settles within 1 mm after 10 time constants.
        let mut goal = start();
        goal.centre.x += 0.1;
        tx.send(goal);
        let dt = 1.0 / 1500.0;
        let mut prev = (u0.thumb + u0.index) * 0.5 * g.scale;
        let mut worst_step = 0.0f64;
        for _ in 0..450 {
            let u = dev.read(dt).unwrap();
            let c = (u.thumb + u.index) * 0.5 * g.scale;
            worst_step = worst_step.max((c - prev).length());
            prev = c;
        }
        assert!((prev - goal.centre).length() < 1e-3, "{prev}");
        // Per tick the centre moves at most ~0.37 of the step per time constant: ≪ 1 mm.
        assert!(worst_step < 1e-3, "{worst_step}");
        // Forces are kept for display, and zeroed on request.
        dev.write_forces([DVec3::X, DVec3::Y]).unwrap();
        assert_eq!(dev.last_forces(), [DVec3::X, DVec3::Y]);
        dev.zero_forces();
        assert_eq!(dev.last_forces(), [DVec3::ZERO; 2]);
    }

    #[test]
    fn roll_turns_the_thumb_index_axis_about_the_pointing_direction() {
        let g = MouseGeometry::default();
        let mut s = start();
        s.roll = std::f64::consts::FRAC_PI_2;
        let (mut dev, _tx) = MouseDevice::new(g, s);
        let u = dev.read(1e-3).unwrap();
        let axis = (u.thumb - u.index).normalize();
        // About −Y, +X turns to +Z.
        assert!((axis - DVec3::Z).length() < 1e-9, "{axis}");
        assert_eq!(u.index_dir, Some(DVec3::NEG_Y));
    }
}
