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
//!
//! # Perception (the simulated participant, issue 11)
//! By default the operator feels the device force instantly and exactly (the deterministic demo
//! operator). With a [`Perception`] it senses like a person: with haptics on, the force reaches
//! its decisions after a spinal/cortical delay; with haptics off it *sees* instead: the rendered
//! fingertips sinking into a surface (the proxy-vs-reference gap, which the interface couples to
//! the force it would have rendered, eq 10–12) and the held object sagging in the hand, after a
//! visual reaction delay, below a visibility threshold nothing, above it with Weber noise. The
//! muscles still feel the device force mechanically at once (it is a force on the finger); only
//! the *decisions* (stop closing, stop pressing, how hard to grip) use the delayed senses. A
//! [`GripPolicy`] makes the grip follow the felt load with a safety margin (Westling & Johansson
//! 1984) instead of a fixed squeeze. Both live in fixed-size state (the delay line is a ring of
//! [`DELAY_LINE`] samples): the operator runs on the real-time thread and never allocates.

use super::{DeviceFault, HapticDevice};
use crate::types::{FingertipInput, TickRecord};
use glam::DVec3;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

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
    /// Tap what is held on a surface (§6.2 Task 3) without knowing when it will touch: move
    /// along `direction` at `speed` until the sensed force against the motion rises more than
    /// `detect_n` above its running level (a 0.1 s average of the descent: a change, not an
    /// absolute force, so the carried load does not count), then move back at `speed` to
    /// where the step began. The reversal is the participant's closed-loop correction: it
    /// comes one sensory delay after the sensed change (touch, or vision with its noise, which
    /// must show the change in two successive display frames). Gives up after `timeout`.
    Tap {
        direction: DVec3,
        speed: f64,
        detect_n: f64,
        timeout: f64,
    },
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
    /// Settle in the whole horizontal plane, not only along the grasp axis: a person's hand
    /// gives way to a sideways push of the object too. Without it a grasp whose fingers do
    /// not oppose each other (the outer fingers of the fingertip circle, eq 5, on a cube's
    /// corners: a net push across the grasp axis that only the table's friction takes) is
    /// lifted unbalanced, turns in the hand and slips out. The simulated participant sets it;
    /// the demo operator keeps the axis-only settling its recorded takes were made with.
    pub settle_across: bool,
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
            settle_across: false,
        }
    }
}

/// How the operator senses: delays, visibility and noise (see the module doc). Values and
/// their sources: `docs/simulated-participant.md`; drawn per trial by `study::participant`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Perception {
    /// Force at the fingertips → response (haptics on), s.
    pub haptic_delay_s: f64,
    /// Seen event → response (haptics off), s.
    pub visual_delay_s: f64,
    /// The smallest visible sink of a rendered fingertip into a surface, as the device force
    /// the interface couples to that gap (C·s/2 per metre, eq 10–12), N per fingertip: below it
    /// the eye reports no contact.
    pub visual_threshold_n: f64,
    /// Relative SD of the seen sink depth (Weber fraction), held for one display frame.
    pub visual_weber: f64,
    /// The operator's belief of how much force a seen sink means, relative to the truth
    /// (learned while familiarising with haptics on; 1 = exact).
    pub visual_gain: f64,
    /// Smallest visible sag of the held object in the hand, m.
    pub visual_slip_m: f64,
    /// Display frame, s: the visual noise is redrawn once a frame.
    pub frame_s: f64,
    /// Seed of the visual noise.
    pub seed: u64,
}

impl Default for Perception {
    /// Mid-range values of `docs/simulated-participant.md`.
    fn default() -> Self {
        Self {
            haptic_delay_s: 0.055,
            visual_delay_s: 0.2,
            visual_threshold_n: 0.25,
            visual_weber: 0.1,
            visual_gain: 1.0,
            visual_slip_m: 0.002,
            frame_s: 1.0 / 90.0,
            seed: 0,
        }
    }
}

/// How hard the operator grips once it holds (replaces the fixed squeeze of `Step::Close`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GripPolicy {
    /// Felt squeeze kept per newton of felt load (the load-force coupling of Johansson &
    /// Westling 1984/1988: 1/(2·μ_felt·(1 − margin))). `None`: the load is not felt (no
    /// haptics) and the grip stays at its anticipatory level, raised only by seen slips.
    pub load_ratio: Option<f64>,
    /// Relative grip increase after a sensed slip (the catch-up response), e.g. 0.2.
    pub slip_boost: f64,
    /// The most the operator squeezes, N.
    pub max_squeeze_n: f64,
}

/// Capacity of the operator's sensory delay line (samples). Samples are pushed at most every
/// delay/(capacity/2), so any delay resolves to better than 1 % of itself.
pub const DELAY_LINE: usize = 512;

/// One sensory sample: what reaches the operator's decisions, later.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Sample {
    /// Force on [thumb, index] as felt (haptics) or as the seen sink implies (vision), N.
    force: [DVec3; 2],
    /// A contact on the held object slid (touch only).
    sliding: bool,
    /// Grasper height minus held object height, m (vision of sag); valid when `held`.
    rel_y: f64,
    held: bool,
}

/// A fixed ring of timed samples read at a constant lag: the reaction delay.
#[derive(Clone, Debug)]
struct DelayLine {
    t: [f64; DELAY_LINE],
    v: [Sample; DELAY_LINE],
    /// Oldest kept sample and how many are kept.
    head: usize,
    len: usize,
    min_dt: f64,
}

impl DelayLine {
    fn new(delay_s: f64) -> Self {
        Self {
            t: [f64::NEG_INFINITY; DELAY_LINE],
            v: [Sample::default(); DELAY_LINE],
            head: 0,
            len: 0,
            min_dt: delay_s.max(0.0) / (DELAY_LINE / 2) as f64,
        }
    }

    fn push(&mut self, t: f64, v: Sample) {
        if self.len > 0 {
            let last = (self.head + self.len - 1) % DELAY_LINE;
            if t - self.t[last] < self.min_dt {
                return;
            }
        }
        if self.len == DELAY_LINE {
            self.head = (self.head + 1) % DELAY_LINE;
            self.len -= 1;
        }
        let i = (self.head + self.len) % DELAY_LINE;
        self.t[i] = t;
        self.v[i] = v;
        self.len += 1;
    }

    /// The newest sample taken at or before `t` (nothing yet: a zero sample). Queries must
    /// not go back in time: older samples are dropped as they become unreachable.
    fn at(&mut self, t: f64) -> Sample {
        while self.len >= 2 && self.t[(self.head + 1) % DELAY_LINE] <= t {
            self.head = (self.head + 1) % DELAY_LINE;
            self.len -= 1;
        }
        if self.len > 0 && self.t[self.head] <= t {
            self.v[self.head]
        } else {
            Sample::default()
        }
    }
}

/// The sensing side of a perceiving operator.
#[derive(Clone, Debug)]
struct Senses {
    p: Perception,
    haptic: DelayLine,
    visual: DelayLine,
    /// Latest observation of the rendered state (from [`HapticDevice::observe`]).
    seen: Sample,
    /// The delayed sample decisions use now.
    now: Sample,
    rng: ChaCha8Rng,
    noise: [f64; 2],
    next_frame: f64,
    /// Seen sag reference since the grip began (vision), m.
    sag_ref: Option<f64>,
}

/// A standard normal deviate (Box–Muller; rand_distr is not among the project's crates).
fn normal(rng: &mut ChaCha8Rng) -> f64 {
    let u1: f64 = rng.random_range(f64::EPSILON..1.0);
    let u2: f64 = rng.random();
    (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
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
    senses: Option<Box<Senses>>,
    policy: Option<GripPolicy>,
    /// When the grip was last raised after a slip, s.
    last_boost: f64,
    /// Time of every reaction the decisions made (for tests and take review): the first time
    /// a closed-loop step ended on what was sensed.
    reactions: [f64; 4],
    reaction_count: usize,
    /// `Step::Tap`: running level of the sensed force, when the change was first over the
    /// threshold, and whether the reversal has begun.
    tap_level: Option<f64>,
    tap_over_since: Option<f64>,
    tap_back: bool,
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
            senses: None,
            policy: None,
            last_boost: f64::NEG_INFINITY,
            reactions: [f64::NAN; 4],
            reaction_count: 0,
            tap_level: None,
            tap_over_since: None,
            tap_back: false,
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

    /// Senses like a person (see the module doc): delayed touch with haptics on, delayed,
    /// thresholded, noisy vision with haptics off. Call before the trial starts (allocates the
    /// delay lines once).
    pub fn with_perception(mut self, p: Perception) -> Self {
        self.senses = Some(Box::new(Senses {
            p,
            haptic: DelayLine::new(p.haptic_delay_s),
            visual: DelayLine::new(p.visual_delay_s),
            seen: Sample::default(),
            now: Sample::default(),
            rng: ChaCha8Rng::seed_from_u64(p.seed),
            noise: [0.0; 2],
            next_frame: 0.0,
            sag_ref: None,
        }));
        self
    }

    /// Grips from the felt load with a margin instead of a fixed squeeze.
    pub fn with_grip_policy(mut self, g: GripPolicy) -> Self {
        self.policy = Some(g);
        self
    }

    /// The perception in use, if any.
    pub fn perception(&self) -> Option<Perception> {
        self.senses.as_ref().map(|s| s.p)
    }

    /// Times (operator clock, s) at which closed-loop steps ended on what was sensed: a
    /// `Close` reaching its grip, a `Press` feeling (or seeing) its force. At most 4.
    pub fn reaction_times(&self) -> &[f64] {
        &self.reactions[..self.reaction_count]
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
                Step::Close { timeout, .. }
                | Step::Press { timeout, .. }
                | Step::Tap { timeout, .. } => *timeout,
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

    /// What the decisions go on: the device force now (default operator), or the delayed
    /// touch/vision sample of a perceiving one.
    fn felt(&self) -> [DVec3; 2] {
        self.senses.as_ref().map_or(self.force, |s| s.now.force)
    }

    /// The squeeze the fingers feel: device forces pushing them apart along the grasp axis.
    fn squeeze(&self) -> f64 {
        let e = self.axis();
        let f = self.felt();
        0.5 * (f[0].dot(e) - f[1].dot(e))
    }

    /// Net force felt along `direction` (positive = pushing back against moving that way).
    fn felt_against(&self, direction: DVec3) -> f64 {
        let f = self.felt();
        -(f[0] + f[1]).dot(direction.normalize_or_zero())
    }

    /// The load the fingers feel carrying: the downward part of the felt force, N.
    fn felt_load(&self) -> f64 {
        let f = self.felt();
        (-(f[0] + f[1]).y).max(0.0)
    }

    fn note_reaction(&mut self) {
        if self.reaction_count < self.reactions.len() {
            self.reactions[self.reaction_count] = self.time;
            self.reaction_count += 1;
        }
    }

    /// Updates the delayed sample the decisions use (perceiving operator only).
    fn sense(&mut self) {
        let time = self.time;
        let feedback = self.feedback;
        let force = self.force;
        let Some(s) = self.senses.as_deref_mut() else {
            return;
        };
        if feedback {
            let raw = Sample { force, ..s.seen };
            s.haptic.push(time, raw);
            s.now = s.haptic.at(time - s.p.haptic_delay_s);
        } else {
            if time >= s.next_frame {
                s.noise = [normal(&mut s.rng), normal(&mut s.rng)];
                s.next_frame = time + s.p.frame_s.max(1e-4);
            }
            let mut raw = s.seen;
            raw.sliding = false;
            for (f, n) in raw.force.iter_mut().zip(s.noise) {
                *f = if f.length() < s.p.visual_threshold_n {
                    DVec3::ZERO
                } else {
                    *f * (s.p.visual_gain * (1.0 + s.p.visual_weber * n).max(0.0))
                };
            }
            s.visual.push(time, raw);
            s.now = s.visual.at(time - s.p.visual_delay_s);
        }
    }

    /// Whether the delayed senses report the held object slipping now.
    fn slip_sensed(&mut self) -> bool {
        let feedback = self.feedback;
        let Some(s) = self.senses.as_deref_mut() else {
            return false;
        };
        if !s.now.held {
            s.sag_ref = None;
            return false;
        }
        if feedback {
            return s.now.sliding;
        }
        let r = *s.sag_ref.get_or_insert(s.now.rel_y);
        if s.now.rel_y - r > s.p.visual_slip_m {
            s.sag_ref = Some(s.now.rel_y);
            true
        } else {
            false
        }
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
                    if self.step_time < timeout {
                        self.note_reaction();
                    }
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
                    self.note_reaction();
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
            Step::Tap {
                direction,
                speed,
                detect_n,
                timeout,
            } => self.tap(direction, speed, detect_n, timeout, dt),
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
            let felt = self.felt();
            let sum = felt[0] + felt[1];
            // Across the axis only while closing and settling on the object: that is what
            // balances the grasp before the lift; once lifted, the hold keeps the old settling.
            let before_lift = matches!(step, Step::Close { .. } | Step::Hold { .. });
            let net = if self.params.settle_across && before_lift {
                DVec3::new(sum.x, 0.0, sum.z)
            } else {
                e * sum.dot(e)
            };
            if net.is_finite() {
                self.comply += net * (self.params.centering_gain * dt);
                self.comply = self.comply.clamp_length_max(0.05);
            }
        }
        // Grip regulation continues through lift, hold and place.
        if let Some(base) = self.grip {
            let target = self.grip_target(base, step);
            let err = target - self.squeeze();
            self.aperture =
                (self.aperture - self.params.grip_gain * err * dt).max(self.params.min_aperture);
        }
        if done {
            self.tap_level = None;
            self.tap_over_since = None;
            self.tap_back = false;
            self.step += 1;
            self.step_time = 0.0;
            self.from_centre = self.centre;
            self.from_aperture = self.aperture;
        }
    }

    /// One tick of `Step::Tap`; true when the step is done.
    fn tap(&mut self, direction: DVec3, speed: f64, detect_n: f64, timeout: f64, dt: f64) -> bool {
        let d = direction.normalize_or_zero();
        if self.tap_back {
            // The correction: back to where the tap began, at the tapping speed.
            let to_go = (self.from_centre - self.centre).dot(-d);
            let stepped = (speed * dt).min(to_go.max(0.0));
            self.centre -= d * stepped;
            return to_go <= speed * dt || self.step_time >= timeout;
        }
        // The descent starts smoothly (0.2 s ramp to `speed`), and while the hand is still
        // speeding up the participant discounts the force of its own acceleration (the
        // efference copy predicts it): detection is armed once the descent is steady and its
        // running level has settled (the ramp, then one averaging time).
        const RAMP_S: f64 = 0.2;
        const LEVEL_S: f64 = 0.1;
        let ramp = (self.step_time / RAMP_S).min(1.0);
        self.centre += d * (speed * ramp * dt);
        let felt = self.felt_against(d);
        let level = *self.tap_level.get_or_insert(felt);
        let armed = self.step_time >= RAMP_S + LEVEL_S;
        // Vision must show the change over two display frames (its noise is redrawn per
        // frame); touch is noise-free here, so one sample suffices.
        let persist = match self.senses.as_deref() {
            Some(s) if !self.feedback => 1.5 * s.p.frame_s,
            _ => 0.0,
        };
        if armed && felt - level > detect_n {
            let since = *self.tap_over_since.get_or_insert(self.time);
            if self.time - since >= persist {
                self.note_reaction();
                self.tap_back = true;
                return false;
            }
        } else {
            self.tap_over_since = None;
            let a = (dt / LEVEL_S).min(1.0);
            self.tap_level = Some(level + a * (felt - level));
        }
        self.step_time >= timeout
    }

    /// The squeeze to keep now: `base` (set on closing), or with a [`GripPolicy`] the felt
    /// load times its ratio when that is more, raised after sensed slips, capped.
    fn grip_target(&mut self, base: f64, step: Step) -> f64 {
        let Some(g) = self.policy else {
            return base;
        };
        let mut base = base;
        if !matches!(step, Step::Release { .. })
            && self.slip_sensed()
            && self.time - self.last_boost > 0.25
        {
            base = (base * (1.0 + g.slip_boost)).min(g.max_squeeze_n);
            self.grip = Some(base);
            self.last_boost = self.time;
        }
        let from_load = g.load_ratio.map_or(0.0, |r| r * self.felt_load());
        base.max(from_load).min(g.max_squeeze_n)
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
            self.sense();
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

    fn observe(&mut self, seen: &TickRecord) {
        let Some(s) = self.senses.as_deref_mut() else {
            return;
        };
        let out = &seen.output;
        // The held object: one that two or more fingers touch.
        let n = out.n.min(out.contacts.len());
        let mut held = None;
        let mut sliding = false;
        for (i, c) in out.contacts[..n].iter().enumerate() {
            let Some(c) = c else { continue };
            let others = out.contacts[..n]
                .iter()
                .skip(i + 1)
                .filter(|d| d.is_some_and(|d| d.object == c.object))
                .count();
            if others > 0 && held.is_none() {
                held = Some(c.object);
            }
        }
        if let Some(k) = held {
            sliding = out.contacts[..n]
                .iter()
                .any(|c| c.is_some_and(|c| c.object == k && c.sliding));
        }
        let forces = out.device_forces;
        s.seen = Sample {
            force: if forces.iter().all(|f| f.is_finite()) {
                forces
            } else {
                [DVec3::ZERO; 2]
            },
            sliding,
            rel_y: held.filter(|&k| k < seen.object_count).map_or(0.0, |k| {
                out.grasper.pose.translation.y - seen.objects[k].translation.y
            }),
            held: held.is_some_and(|k| k < seen.object_count),
        };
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

    /// A press toward −y at 5 cm/s; from `onset_s` the operator's fingers are pushed back
    /// with 2 N each, as force (haptics) or as a rendered sink it can only see (no haptics).
    /// Returns when its decision (stop pressing) came, on its own clock.
    fn press_reaction(perception: Option<Perception>, haptics: bool, onset_s: f64) -> f64 {
        let press = Step::Press {
            direction: DVec3::NEG_Y,
            force_n: 1.0,
            speed: 0.05,
            timeout: 5.0,
        };
        reaction(press, perception, haptics, onset_s).0
    }

    /// [`press_reaction`] for any step; also returns the operator's intended centre at the
    /// end of each 1 ms tick.
    fn reaction(
        step: Step,
        perception: Option<Perception>,
        haptics: bool,
        onset_s: f64,
    ) -> (f64, Vec<DVec3>) {
        use crate::math::Pose;
        use crate::types::{MAX_OBJECTS, Morphology, PipelineOutput};
        let mut s = Script::default();
        s.push("tap", step);
        let mut op = ScriptedOperator::new(OperatorParams::default(), s, DVec3::ZERO, 0.05);
        if let Some(p) = perception {
            op = op.with_perception(p);
        }
        op.set_feedback(haptics);
        let dt = 1e-3;
        let mut seen = TickRecord {
            tick: 0,
            time_s: 0.0,
            phase: 0,
            input: FingertipInput {
                thumb: DVec3::ZERO,
                index: DVec3::ZERO,
                index_dir: None,
            },
            output: PipelineOutput::empty(Morphology::Human.default_shape()),
            applied_forces: [DVec3::ZERO; 2],
            object_count: 0,
            objects: [Pose::IDENTITY; MAX_OBJECTS],
        };
        let mut t = 0.0;
        let mut centres = Vec::new();
        while !op.finished() && t < 5.0 {
            op.read(dt).unwrap();
            t += dt;
            let push = if t >= onset_s {
                DVec3::Y * 2.0
            } else {
                DVec3::ZERO
            };
            // The tick: forces reach the device only with haptics; the render always shows.
            op.write_forces(if haptics { [push; 2] } else { [DVec3::ZERO; 2] })
                .unwrap();
            seen.output.device_forces = [push; 2];
            op.observe(&seen);
            centres.push(op.state().centre_intent);
        }
        (
            op.reaction_times().first().copied().unwrap_or(f64::NAN),
            centres,
        )
    }

    /// The tap is closed-loop: the operator lowers until the force against the descent
    /// changes, notices one sensory delay later (vision: plus the two-frame check), then
    /// moves back up to where it started. Its own speeding-up is not taken for a touch.
    #[test]
    fn a_tap_reverses_one_sensory_delay_after_the_touch_down() {
        let tap = Step::Tap {
            direction: DVec3::NEG_Y,
            speed: 0.1,
            detect_n: 0.5,
            timeout: 3.0,
        };
        let onset = 0.7;
        let tick = 1e-3;
        let p = Perception::default();
        let (felt, centres) = reaction(tap, Some(p), true, onset);
        assert!(
            (felt - onset - p.haptic_delay_s).abs() <= 1.5 * tick,
            "touch: {felt}"
        );
        // Back up to the start once it noticed: the last intent is the start height.
        let lowest = centres.iter().map(|c| c.y).fold(f64::INFINITY, f64::min);
        assert!(lowest < -0.05, "it descended ({lowest})");
        assert!(centres.last().unwrap().y.abs() < 1e-9);
        let (seen, _) = reaction(tap, Some(p), false, onset);
        let frames = seen - onset - p.visual_delay_s;
        assert!(
            frames >= 1.5 * p.frame_s - 1.5 * tick && frames <= 2.5 * p.frame_s + 1.5 * tick,
            "vision: {seen}"
        );
        // No touch-down: it runs to its timeout without a reaction.
        let (never, _) = reaction(tap, Some(p), true, 10.0);
        assert!(never.is_nan());
    }

    #[test]
    fn reactions_come_one_sensory_delay_after_the_event() {
        let onset = 0.3;
        let tick = 1e-3;
        // The demo operator: the next tick.
        let instant = press_reaction(None, true, onset) - onset;
        assert!(instant.abs() <= 1.5 * tick, "instant {instant}");
        for delay in [0.03, 0.055, 0.08] {
            let p = Perception {
                haptic_delay_s: delay,
                ..Perception::default()
            };
            let r = press_reaction(Some(p), true, onset) - onset;
            assert!((r - delay).abs() <= 1.5 * tick, "haptic {delay}: {r}");
        }
        for delay in [0.15, 0.2, 0.25] {
            let p = Perception {
                visual_delay_s: delay,
                ..Perception::default()
            };
            let r = press_reaction(Some(p), false, onset) - onset;
            assert!((r - delay).abs() <= 1.5 * tick, "visual {delay}: {r}");
        }
        // Vision reacts later than touch with the documented mid-range delays.
        let p = Perception::default();
        assert!(press_reaction(Some(p), false, onset) > press_reaction(Some(p), true, onset) + 0.1);
    }

    #[test]
    fn vision_misses_what_is_below_its_threshold() {
        // A 0.2 N sink per finger under a 0.25 N visibility threshold is never seen: the press
        // runs to its timeout; felt, the same force stops it.
        let p = Perception {
            visual_threshold_n: 0.25,
            ..Perception::default()
        };
        let mut s = Script::default();
        s.push(
            "touch",
            Step::Press {
                direction: DVec3::NEG_Y,
                force_n: 0.3,
                speed: 0.05,
                timeout: 1.0,
            },
        );
        let run = |haptics: bool| {
            let mut op =
                ScriptedOperator::new(OperatorParams::default(), s.clone(), DVec3::ZERO, 0.05)
                    .with_perception(p);
            op.set_feedback(haptics);
            let mut seen = TickRecord {
                tick: 0,
                time_s: 0.0,
                phase: 0,
                input: FingertipInput {
                    thumb: DVec3::ZERO,
                    index: DVec3::ZERO,
                    index_dir: None,
                },
                output: crate::types::PipelineOutput::empty(
                    crate::types::Morphology::Human.default_shape(),
                ),
                applied_forces: [DVec3::ZERO; 2],
                object_count: 0,
                objects: [crate::math::Pose::IDENTITY; crate::types::MAX_OBJECTS],
            };
            let f = DVec3::Y * 0.2;
            for _ in 0..2000 {
                op.read(1e-3).unwrap();
                op.write_forces(if haptics { [f; 2] } else { [DVec3::ZERO; 2] })
                    .unwrap();
                seen.output.device_forces = [f; 2];
                op.observe(&seen);
                if op.finished() {
                    break;
                }
            }
            op.reaction_times().len()
        };
        assert_eq!(run(true), 1, "felt");
        assert_eq!(run(false), 0, "unseen");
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
