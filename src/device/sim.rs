//! The scripted operator: a simulated animator's thumb and index finger.
//!
//! Each fingertip is a second-order system (mass, PID "muscle" toward an intended position)
//! that also feels the device force f_u of eq 12. The intent comes from a task script
//! (reach, pre-shape, close to contact, lift, hold, place, release; scratch; tap) and some
//! steps are closed-loop on what the fingers feel, the way a person uses touch: "close until
//! the grip feels firm", "lower until it touches", "press lightly while sliding". So haptic
//! feedback really changes the motion, which is what the paper's study is about, and the same
//! script with feedback off behaves differently.
//!
//! Positions are in the world frame; the grasper is s/2·(a+b) (eq 4), so the operator's own
//! fingertips move 1/s as far as the grasper does.

use super::{DeviceFault, HapticDevice};
use crate::types::FingertipInput;
use glam::DVec3;

/// One step of a task script.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Step {
    /// Move the grasper centre (world) and aperture to these values along a minimum-jerk
    /// path over `duration` seconds.
    MoveTo {
        centre: DVec3,
        aperture: f64,
        duration: f64,
    },
    /// Close the aperture at `speed` m/s until the felt squeeze force reaches `grip_n`, then
    /// keep regulating that grip in later steps (until `Release`). Gives up after `timeout`.
    Close {
        grip_n: f64,
        speed: f64,
        timeout: f64,
    },
    /// Keep the current intent for `duration` seconds.
    Hold { duration: f64 },
    /// Move the grasper along `direction` at `speed` until the force felt against the motion
    /// exceeds `force_n` (touching down, tapping). Gives up after `timeout`.
    Press {
        direction: DVec3,
        force_n: f64,
        speed: f64,
        timeout: f64,
    },
    /// Slide by `delta` over `duration` while regulating the force felt along `normal` to
    /// `force_n` (a light scratch).
    Slide {
        delta: DVec3,
        normal: DVec3,
        force_n: f64,
        duration: f64,
    },
    /// Stop regulating grip and open to `aperture` over `duration`.
    Release { aperture: f64, duration: f64 },
}

/// A labelled script: the label names the task phase (for summaries and take review).
#[derive(Clone, Debug, Default)]
pub struct Script {
    pub steps: Vec<(String, Step)>,
}

impl Script {
    pub fn push(&mut self, label: &str, step: Step) -> &mut Self {
        self.steps.push((label.to_string(), step));
        self
    }
}

/// The operator's body: effective mass and muscle gains per fingertip.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct OperatorParams {
    /// Effective moving mass per fingertip, kg.
    pub mass_kg: f64,
    /// Proportional gain toward the intended position, N/m.
    pub stiffness: f64,
    /// Damping, N·s/m.
    pub damping: f64,
    /// Integral gain (slow load compensation, as a person re-aims against a weight), N/(m·s).
    pub integral: f64,
    /// Workspace scale s (must match the grasper's).
    pub scale: f64,
    /// Pointing direction reported as the index orientation (a simulated gimbal).
    pub pointing: DVec3,
    /// Axis along which thumb and index are separated (the grasp axis e1 at rest).
    pub grasp_axis: DVec3,
    /// Grip regulation gain: aperture change per newton of grip error, m/(N·s).
    pub grip_gain: f64,
    /// Closest the thumb and index pads can come: real fingertips have thickness, and with
    /// them nearly touching the grasp axis (eq 4) is ill-conditioned.
    pub min_aperture: f64,
    /// Lateral compliance of the grasping hand, m/(N·s): while gripping, the hand drifts along
    /// the grasp axis with the net force felt along it, as a person's hand settles around an
    /// object instead of shoving it sideways. Without it a grasp whose fingers push unequally
    /// (a claw's two fingers against one thumb) holds only while the table's friction takes
    /// the imbalance, and rolls off the moment the object is lifted.
    pub centering_gain: f64,
}

impl Default for OperatorParams {
    fn default() -> Self {
        let mass_kg = 0.08;
        let stiffness = 900.0;
        Self {
            mass_kg,
            stiffness,
            damping: 2.0 * 0.8 * (stiffness * mass_kg).sqrt(),
            integral: 400.0,
            scale: 2.5,
            pointing: DVec3::NEG_Y,
            grasp_axis: DVec3::X,
            grip_gain: 0.01,
            min_aperture: 0.02,
            centering_gain: 0.02,
        }
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Finger {
    x: DVec3,
    v: DVec3,
    integral: DVec3,
}

/// What the operator is doing now (for summaries).
#[derive(Clone, Debug, PartialEq)]
pub struct OperatorState {
    pub step: usize,
    pub label: String,
    pub time_s: f64,
    pub centre_intent: DVec3,
    pub aperture_intent: f64,
    pub grip_target: Option<f64>,
    pub felt_squeeze_n: f64,
}

/// The simulated operator as a [`HapticDevice`].
pub struct ScriptedOperator {
    name: String,
    params: OperatorParams,
    script: Script,
    step: usize,
    step_time: f64,
    time: f64,
    /// Intent at the start of the current step (MoveTo interpolates from it).
    from_centre: DVec3,
    /// Accumulated lateral settling of the grip (see [`OperatorParams::centering_gain`]).
    comply: DVec3,
    from_aperture: f64,
    centre: DVec3,
    aperture: f64,
    grip: Option<f64>,
    force: [DVec3; 2],
    fingers: [Finger; 2],
    feedback: bool,
}

impl ScriptedOperator {
    /// An operator whose fingers start at rest at `centre` (grasper, world) with `aperture`.
    pub fn new(params: OperatorParams, script: Script, centre: DVec3, aperture: f64) -> Self {
        let mut op = Self {
            name: "sim operator".to_string(),
            params,
            script,
            step: 0,
            step_time: 0.0,
            time: 0.0,
            from_centre: centre,
            comply: DVec3::ZERO,
            from_aperture: aperture,
            centre,
            aperture,
            grip: None,
            force: [DVec3::ZERO; 2],
            fingers: [Finger::default(); 2],
            feedback: true,
        };
        let targets = op.targets();
        for (f, t) in op.fingers.iter_mut().zip(targets) {
            f.x = t;
        }
        op
    }

    /// With feedback off the fingers do not feel the device force (the paper's no-haptics
    /// condition); the closed-loop steps then only see what vision would: nothing.
    pub fn set_feedback(&mut self, on: bool) {
        self.feedback = on;
    }

    pub fn state(&self) -> OperatorState {
        OperatorState {
            step: self.step,
            label: self
                .script
                .steps
                .get(self.step)
                .map_or_else(|| "done".to_string(), |(l, _)| l.clone()),
            time_s: self.time,
            centre_intent: self.centre + self.comply,
            aperture_intent: self.aperture,
            grip_target: self.grip,
            felt_squeeze_n: self.squeeze(),
        }
    }

    /// Label of the current step ("done" after the script); allocation-free.
    pub fn label(&self) -> &str {
        self.script
            .steps
            .get(self.step)
            .map_or("done", |(l, _)| l.as_str())
    }

    /// Total scripted duration if every closed-loop step ran to its timeout (an upper bound).
    pub fn max_duration(&self) -> f64 {
        self.script
            .steps
            .iter()
            .map(|(_, s)| match s {
                Step::MoveTo { duration, .. }
                | Step::Hold { duration }
                | Step::Slide { duration, .. }
                | Step::Release { duration, .. } => *duration,
                Step::Close { timeout, .. } | Step::Press { timeout, .. } => *timeout,
            })
            .sum()
    }

    fn axis(&self) -> DVec3 {
        self.params.grasp_axis.normalize_or(DVec3::X)
    }

    /// Intended thumb and index positions for the current intent.
    fn targets(&self) -> [DVec3; 2] {
        let c = (self.centre + self.comply) / self.params.scale;
        let half = self.axis() * (0.5 * self.aperture);
        [c + half, c - half]
    }

    /// The squeeze the fingers feel: device forces pushing them apart along the grasp axis.
    fn squeeze(&self) -> f64 {
        let e = self.axis();
        0.5 * (self.force[0].dot(e) - self.force[1].dot(e))
    }

    /// Net force felt along `direction` (positive = pushing back against moving that way).
    fn felt_against(&self, direction: DVec3) -> f64 {
        -(self.force[0] + self.force[1]).dot(direction.normalize_or_zero())
    }

    fn advance_script(&mut self, dt: f64) {
        let Some(step) = self.script.steps.get(self.step).map(|(_, s)| *s) else {
            return;
        };
        self.step_time += dt;
        let done = match step {
            Step::MoveTo {
                centre,
                aperture,
                duration,
            } => {
                let tau = if duration > 0.0 {
                    (self.step_time / duration).min(1.0)
                } else {
                    1.0
                };
                let s = tau * tau * tau * (10.0 - 15.0 * tau + 6.0 * tau * tau);
                self.centre = self.from_centre.lerp(centre, s);
                if self.grip.is_none() {
                    self.aperture = self.from_aperture + (aperture - self.from_aperture) * s;
                }
                tau >= 1.0
            }
            Step::Close {
                grip_n,
                speed,
                timeout,
            } => {
                if self.squeeze() < grip_n && self.step_time < timeout {
                    self.aperture = (self.aperture - speed * dt).max(self.params.min_aperture);
                    false
                } else {
                    // Out of time: keep holding as firmly as the fingers managed, as a person
                    // would rather than letting go.
                    self.grip = Some(grip_n.min(self.squeeze().max(0.0)));
                    true
                }
            }
            Step::Hold { duration } => self.step_time >= duration,
            Step::Press {
                direction,
                force_n,
                speed,
                timeout,
            } => {
                if self.felt_against(direction) < force_n {
                    self.centre += direction.normalize_or_zero() * (speed * dt);
                    self.step_time >= timeout
                } else {
                    true
                }
            }
            Step::Slide {
                delta,
                normal,
                force_n,
                duration,
            } => {
                let n = normal.normalize_or_zero();
                self.centre += delta * (dt / duration.max(dt));
                // Regulate contact force along −n: press in when too light, back off when heavy.
                let err = force_n - self.felt_against(-n);
                self.centre -= n * (0.02 * err * dt);
                self.step_time >= duration
            }
            Step::Release { aperture, duration } => {
                self.grip = None;
                self.comply = DVec3::ZERO;
                let tau = (self.step_time / duration.max(dt)).min(1.0);
                self.aperture = self.from_aperture + (aperture - self.from_aperture) * tau;
                tau >= 1.0
            }
        };
        // While closing on or gripping an object, the hand settles along the grasp axis.
        if self.grip.is_some() || matches!(step, Step::Close { .. }) {
            let e = self.axis();
            let net = (self.force[0] + self.force[1]).dot(e);
            if net.is_finite() {
                self.comply += e * (self.params.centering_gain * net * dt);
                self.comply = self.comply.clamp_length_max(0.05);
            }
        }
        // Grip regulation continues through lift, hold and place.
        if let Some(target) = self.grip {
            let err = target - self.squeeze();
            self.aperture =
                (self.aperture - self.params.grip_gain * err * dt).max(self.params.min_aperture);
        }
        if done {
            self.step += 1;
            self.step_time = 0.0;
            self.from_centre = self.centre;
            self.from_aperture = self.aperture;
        }
    }

    fn integrate(&mut self, dt: f64) {
        let p = self.params;
        let targets = self.targets();
        for (i, (f, target)) in self.fingers.iter_mut().zip(targets).enumerate() {
            let err = target - f.x;
            f.integral += err * dt;
            // Anti-windup: a person does not build up unbounded effort.
            f.integral = f.integral.clamp_length_max(0.01);
            let felt = if self.feedback {
                self.force[i]
            } else {
                DVec3::ZERO
            };
            let muscle = err * p.stiffness + f.integral * p.integral - f.v * p.damping;
            let a = (muscle + felt) / p.mass_kg;
            // Semi-implicit Euler: stable for the stiff muscle at haptic rates.
            f.v += a * dt;
            f.x += f.v * dt;
        }
    }
}

impl HapticDevice for ScriptedOperator {
    fn name(&self) -> &str {
        &self.name
    }

    fn read(&mut self, dt: f64) -> Result<FingertipInput, DeviceFault> {
        if dt > 0.0 && dt.is_finite() {
            self.advance_script(dt);
            self.integrate(dt);
            self.time += dt;
        }
        Ok(FingertipInput {
            thumb: self.fingers[0].x,
            index: self.fingers[1].x,
            index_dir: Some(self.params.pointing),
        })
    }

    fn write_forces(&mut self, forces: [DVec3; 2]) -> Result<(), DeviceFault> {
        self.force = if forces.iter().all(|f| f.is_finite()) {
            forces
        } else {
            [DVec3::ZERO; 2]
        };
        Ok(())
    }

    fn zero_forces(&mut self) {
        self.force = [DVec3::ZERO; 2];
    }

    fn finished(&self) -> bool {
        self.step >= self.script.steps.len()
    }

    fn phase(&self) -> u16 {
        self.step.min(u16::MAX as usize) as u16
    }

    fn phase_label(&self) -> &str {
        self.label()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn follows_a_move_and_settles_on_target() {
        let mut s = Script::default();
        let goal = DVec3::new(0.1, 0.2, -0.05);
        s.push(
            "reach",
            Step::MoveTo {
                centre: goal,
                aperture: 0.08,
                duration: 0.5,
            },
        );
        s.push("hold", Step::Hold { duration: 1.0 });
        let mut op = ScriptedOperator::new(OperatorParams::default(), s, DVec3::ZERO, 0.1);
        let dt = 1.0 / 1500.0;
        let mut u = op.read(dt).unwrap();
        while !op.finished() {
            u = op.read(dt).unwrap();
        }
        let grasper = (u.thumb + u.index) * 0.5 * 2.5;
        assert!((grasper - goal).length() < 1e-3, "{grasper:?}");
        assert!(((u.thumb - u.index).length() - 0.08).abs() < 1e-3);
    }

    #[test]
    fn close_stops_when_the_grip_is_felt() {
        let mut s = Script::default();
        s.push(
            "close",
            Step::Close {
                grip_n: 2.0,
                speed: 0.05,
                timeout: 3.0,
            },
        );
        let mut op = ScriptedOperator::new(OperatorParams::default(), s, DVec3::ZERO, 0.1);
        let dt = 1.0 / 1500.0;
        // A virtual wall at aperture 6 cm pushing the fingers apart with 500 N/m.
        for _ in 0..6000 {
            let u = op.read(dt).unwrap();
            let gap = (0.06 - (u.thumb - u.index).length()).max(0.0);
            let f = DVec3::X * (500.0 * gap);
            op.write_forces([f, -f]).unwrap();
            if op.finished() {
                break;
            }
        }
        assert!(op.finished());
        assert_eq!(op.state().grip_target, Some(2.0));
        assert!(op.state().felt_squeeze_n >= 2.0);
    }
}
