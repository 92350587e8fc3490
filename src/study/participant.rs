//! The simulated participant (issue 11, item 2): a person's trial-to-trial variation and
//! senses on top of the scripted operator, so the study's results *emerge* from documented
//! parameters instead of being scripted. Every range here, its source and which ones are our
//! own estimates: `docs/simulated-participant.md`. Nothing is tuned to hit a study figure.
//!
//! # API (what the study protocols call)
//! ```ignore
//! let person = Participant::new(ParticipantParams::default(), seed);
//! let v = person.trial(task, trial_index, Condition { haptics: true });
//! let plan = study::plan::plan_trial(&scene, &world, &shape, Some(&v))?;
//! let operator = v.operator(&plan, pipeline.config());   // a ScriptedOperator
//! // haptics off: TickConfig { haptics: false, .. }; the operator then sees instead of feels.
//! ```
//! * `trial` is a pure function of (params, seed, task, trial_index): the same seed gives the
//!   same trials in any order; the condition does not change the motor draws (so haptics on and
//!   off differ by the senses, not by luck of the draw), only which senses are used.
//! * [`TrialVariation::none`] is the deterministic demo operator (`plan::plan` uses it).
//!
//! What varies per trial: approach direction (azimuth of the grasp axis) and height, grasp
//! height on the object, peak grip aperture (Jeannerod 1984; Smeets & Brenner 1999: scales
//! with object size), movement time, the go reaction, closing speed; the senses (haptic delay,
//! visual delay, visual threshold/noise/bias); the grip (safety margin, weight expectation,
//! friction prior without touch, catch-up after slips).

use crate::device::sim::{GripPolicy, OperatorParams, Perception, ScriptedOperator};
use crate::grasp::HandShape;
use crate::grasp::pipeline::PipelineConfig;
use crate::rt::safety::SafetyLimits;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use super::plan::Plan;

/// A closed range `[lo, hi]` a per-trial value is drawn from uniformly.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Range {
    pub lo: f64,
    pub hi: f64,
}

impl Range {
    pub const fn new(lo: f64, hi: f64) -> Self {
        Self { lo, hi }
    }
    pub fn mid(&self) -> f64 {
        0.5 * (self.lo + self.hi)
    }
    pub fn contains(&self, x: f64) -> bool {
        x >= self.lo.min(self.hi) - 1e-12 && x <= self.lo.max(self.hi) + 1e-12
    }
    fn draw(&self, rng: &mut ChaCha8Rng) -> f64 {
        let u: f64 = rng.random();
        self.lo + (self.hi - self.lo) * u
    }
}

/// The participant's documented parameter ranges (`docs/simulated-participant.md`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ParticipantParams {
    /// Force at the fingertips → a grip/press decision (long-latency reflex), s.
    pub haptic_delay_s: Range,
    /// Seen event → a decision (visual reaction time), s. Also the go-signal reaction.
    pub visual_delay_s: Range,
    /// Smallest visible sink of a rendered fingertip into a surface, m.
    pub visual_threshold_m: Range,
    /// Weber fraction of the seen sink depth.
    pub visual_weber: Range,
    /// Bias of the learned "seen sink → force" mapping (1 = exact).
    pub visual_gain: Range,
    /// Smallest visible sag of a held object in the hand, m.
    pub visual_slip_m: Range,
    /// Approach direction: deviation of the grasp axis from the planned one about vertical, deg.
    pub approach_azimuth_deg: Range,
    /// Height above the grasp point the hand comes in from before descending, m.
    pub approach_height_m: Range,
    /// Grasp height deviation, as a fraction of the object's height.
    pub grasp_height_frac: Range,
    /// Peak grip aperture per unit object width (slope of MGA vs size).
    pub pga_slope: Range,
    /// Peak grip aperture at zero object width (intercept), m.
    pub pga_intercept_m: Range,
    /// Movement time relative to the planned durations.
    pub movement_time_scale: Range,
    /// Closing speed of the fingers once at the object (device space), m/s.
    pub close_speed_m_s: Range,
    /// Grip safety margin above the slip limit with touch, fraction of the grip
    /// ((GF − GF_slip)/GF, Westling & Johansson 1984).
    pub margin_haptic: Range,
    /// The same without touch (vision only).
    pub margin_vision: Range,
    /// Expected weight relative to the true one (visual size cue + memory of earlier lifts).
    pub weight_expectation: Range,
    /// Friction a participant without touch assumes (static μ).
    pub friction_prior: Range,
    /// Relative grip increase after a sensed slip.
    pub slip_boost: Range,
    /// Felt force a "light" scratch aims at, N.
    pub light_touch_n: Range,
    /// Task 3: the change of the sensed vertical force, as a fraction of the expected felt
    /// load of the carried block, that the participant notices as the block touching down.
    pub tap_detect_frac: Range,
}

impl Default for ParticipantParams {
    fn default() -> Self {
        Self {
            haptic_delay_s: Range::new(0.03, 0.08),
            visual_delay_s: Range::new(0.15, 0.25),
            visual_threshold_m: Range::new(0.0005, 0.0015),
            visual_weber: Range::new(0.05, 0.15),
            visual_gain: Range::new(0.7, 1.3),
            visual_slip_m: Range::new(0.001, 0.003),
            approach_azimuth_deg: Range::new(-15.0, 15.0),
            approach_height_m: Range::new(0.04, 0.08),
            grasp_height_frac: Range::new(-0.08, 0.08),
            pga_slope: Range::new(0.7, 0.9),
            pga_intercept_m: Range::new(0.02, 0.04),
            movement_time_scale: Range::new(0.8, 1.25),
            close_speed_m_s: Range::new(0.04, 0.06),
            margin_haptic: Range::new(0.1, 0.4),
            margin_vision: Range::new(0.3, 0.6),
            weight_expectation: Range::new(0.8, 1.2),
            friction_prior: Range::new(0.4, 0.8),
            slip_boost: Range::new(0.1, 0.3),
            light_touch_n: Range::new(0.2, 0.4),
            tap_detect_frac: Range::new(0.1, 0.25),
        }
    }
}

/// The experimental condition of a trial, as far as the participant is concerned.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct Condition {
    pub haptics: bool,
}

/// One trial's draw: everything that makes this trial differ from the last.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct TrialVariation {
    pub seed: u64,
    pub task: u8,
    pub trial: u32,
    pub condition: Condition,
    /// False for [`TrialVariation::none`]: the plan then is the deterministic demo plan.
    pub varied: bool,
    pub haptic_delay_s: f64,
    pub visual_delay_s: f64,
    pub visual_threshold_m: f64,
    pub visual_weber: f64,
    pub visual_gain: f64,
    pub visual_slip_m: f64,
    pub approach_azimuth_rad: f64,
    pub approach_height_m: f64,
    pub grasp_height_frac: f64,
    pub pga_slope: f64,
    pub pga_intercept_m: f64,
    pub movement_time_scale: f64,
    pub close_speed_m_s: f64,
    /// The margin in use (haptic or vision range, by condition).
    pub margin: f64,
    pub weight_expectation: f64,
    pub friction_prior: f64,
    pub slip_boost: f64,
    pub light_touch_n: f64,
    pub tap_detect_frac: f64,
}

impl TrialVariation {
    /// No variation and no perception model: the demo's deterministic operator.
    pub fn none() -> Self {
        Self {
            seed: 0,
            task: 0,
            trial: 0,
            condition: Condition { haptics: true },
            varied: false,
            haptic_delay_s: 0.0,
            visual_delay_s: 0.0,
            visual_threshold_m: 0.0,
            visual_weber: 0.0,
            visual_gain: 1.0,
            visual_slip_m: 0.0,
            approach_azimuth_rad: 0.0,
            approach_height_m: 0.06,
            grasp_height_frac: 0.0,
            pga_slope: 1.0,
            pga_intercept_m: 0.07,
            movement_time_scale: 1.0,
            close_speed_m_s: 0.05,
            margin: 0.0,
            weight_expectation: 1.0,
            friction_prior: 1.0,
            slip_boost: 0.0,
            light_touch_n: 0.3,
            tap_detect_frac: 0.2,
        }
    }

    /// The operator's senses for this trial. `coupling_n_per_m`: device force per metre of a
    /// fingertip's sink into a surface (C·s/2, eq 10–12), to express the visual threshold.
    pub fn perception(&self, coupling_n_per_m: f64) -> Perception {
        Perception {
            haptic_delay_s: self.haptic_delay_s,
            visual_delay_s: self.visual_delay_s,
            visual_threshold_n: self.visual_threshold_m * coupling_n_per_m,
            visual_weber: self.visual_weber,
            visual_gain: self.visual_gain,
            visual_slip_m: self.visual_slip_m,
            frame_s: 1.0 / 90.0,
            seed: self
                .seed
                .wrapping_mul(0x9E37_79B9_7F4A_7C15)
                .wrapping_add(((self.task as u64) << 32) | self.trial as u64),
        }
    }

    /// Felt squeeze per felt load that keeps `margin` above the slip limit on a surface of
    /// static friction `mu`: the virtual grip Σn needs Σn·μ ≥ W; the operator feels the load
    /// as s·W (eq 4's workspace scale enters Jᵀ, eq 12) and its squeeze as σ̄·Σn (the aperture
    /// term of Jᵀ), so S/L = σ̄/(s·μ·(1 − margin)), i.e. Σn/W = 1/(μ·(1 − margin)).
    pub fn load_ratio(&self, mu: f64, sigma_mean: f64, scale: f64) -> f64 {
        sigma_mean / (scale.max(1e-3) * mu.max(0.05) * (1.0 - self.margin.clamp(0.0, 0.95)))
    }

    /// The friction the grip is planned for: the object's with touch (friction is sensed
    /// within the first ~0.1 s of contact, Johansson & Westling 1984), a prior without.
    pub fn planned_mu(&self, object_mu: f64) -> f64 {
        if self.condition.haptics {
            object_mu
        } else {
            self.friction_prior
        }
    }

    /// The trial's operator: plan's script and start, this trial's senses and grip policy.
    /// A [`TrialVariation::none`] gives the demo's deterministic operator.
    pub fn operator(&self, plan: &Plan, config: &PipelineConfig) -> ScriptedOperator {
        let params = OperatorParams {
            scale: config.grasper.scale,
            grasp_axis: plan.grasp_axis,
            settle_across: self.varied,
            ..OperatorParams::default()
        };
        let mut op = ScriptedOperator::new(
            params,
            plan.script.clone(),
            plan.start_centre,
            plan.start_aperture,
        );
        op.set_feedback(self.condition.haptics);
        if !self.varied {
            return op;
        }
        let coupling = sink_coupling(config);
        let max_squeeze_n = 0.8 * SafetyLimits::default().max_force_n;
        let sigma = sigma_mean(&config.default_shape);
        let load_ratio = self
            .condition
            .haptics
            .then(|| self.load_ratio(plan.grip_mu, sigma, config.grasper.scale));
        op.with_perception(self.perception(coupling))
            .with_grip_policy(GripPolicy {
                load_ratio,
                slip_boost: self.slip_boost,
                max_squeeze_n,
            })
    }
}

/// Device force per metre of one fingertip's sink into a surface: `C·s/2` for a hand on eq
/// 4's midpoint grasper (each input carries half of a tip's motion), `C·s` for the one-finger
/// hand (Task 2), whose tip rides on the index alone (`grasp::feedback`, "One finger").
pub fn sink_coupling(config: &PipelineConfig) -> f64 {
    let per_input = if config.default_shape.n == 1 {
        1.0
    } else {
        0.5
    };
    config.force.stiffness * per_input * config.grasper.scale
}

/// Mean σ of a hand shape (eq 5's fingertip circle radius per unit aperture).
pub fn sigma_mean(shape: &HandShape) -> f64 {
    let n = shape.n.max(1);
    shape.fingers().iter().map(|f| f.sigma).sum::<f64>() / n as f64
}

/// A seeded simulated participant.
#[derive(Clone, Debug, PartialEq)]
pub struct Participant {
    pub params: ParticipantParams,
    pub seed: u64,
}

impl Participant {
    pub fn new(params: ParticipantParams, seed: u64) -> Self {
        Self { params, seed }
    }

    /// Trial `trial_index` of `task` (1–4): reproducible from (params, seed, task, index).
    pub fn trial(&self, task: u8, trial_index: u32, condition: Condition) -> TrialVariation {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(((task as u64) << 32) | trial_index as u64);
        let p = &self.params;
        // Fixed draw order: adding a parameter at the end keeps earlier draws.
        let haptic_delay_s = p.haptic_delay_s.draw(&mut rng);
        let visual_delay_s = p.visual_delay_s.draw(&mut rng);
        let visual_threshold_m = p.visual_threshold_m.draw(&mut rng);
        let visual_weber = p.visual_weber.draw(&mut rng);
        let visual_gain = p.visual_gain.draw(&mut rng);
        let visual_slip_m = p.visual_slip_m.draw(&mut rng);
        let approach_azimuth_rad = p.approach_azimuth_deg.draw(&mut rng).to_radians();
        let approach_height_m = p.approach_height_m.draw(&mut rng);
        let grasp_height_frac = p.grasp_height_frac.draw(&mut rng);
        let pga_slope = p.pga_slope.draw(&mut rng);
        let pga_intercept_m = p.pga_intercept_m.draw(&mut rng);
        let movement_time_scale = p.movement_time_scale.draw(&mut rng);
        let close_speed_m_s = p.close_speed_m_s.draw(&mut rng);
        let margin_haptic = p.margin_haptic.draw(&mut rng);
        let margin_vision = p.margin_vision.draw(&mut rng);
        let weight_expectation = p.weight_expectation.draw(&mut rng);
        let friction_prior = p.friction_prior.draw(&mut rng);
        let slip_boost = p.slip_boost.draw(&mut rng);
        let light_touch_n = p.light_touch_n.draw(&mut rng);
        let tap_detect_frac = p.tap_detect_frac.draw(&mut rng);
        TrialVariation {
            seed: self.seed,
            task,
            trial: trial_index,
            condition,
            varied: true,
            haptic_delay_s,
            visual_delay_s,
            visual_threshold_m,
            visual_weber,
            visual_gain,
            visual_slip_m,
            approach_azimuth_rad,
            approach_height_m,
            grasp_height_frac,
            pga_slope,
            pga_intercept_m,
            movement_time_scale,
            close_speed_m_s,
            margin: if condition.haptics {
                margin_haptic
            } else {
                margin_vision
            },
            weight_expectation,
            friction_prior,
            slip_boost,
            light_touch_n,
            tap_detect_frac,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const ON: Condition = Condition { haptics: true };
    const OFF: Condition = Condition { haptics: false };

    #[test]
    fn same_seed_same_trials_in_any_order() {
        let a = Participant::new(ParticipantParams::default(), 7);
        let b = Participant::new(ParticipantParams::default(), 7);
        let forward: Vec<_> = (0..20).map(|i| a.trial(1, i, ON)).collect();
        let backward: Vec<_> = (0..20).rev().map(|i| b.trial(1, i, ON)).collect();
        for (f, r) in forward.iter().zip(backward.iter().rev()) {
            assert_eq!(f, r);
        }
        // Condition changes the senses used, not the motor draw.
        let off = a.trial(1, 3, OFF);
        let on = a.trial(1, 3, ON);
        assert_eq!(off.approach_azimuth_rad, on.approach_azimuth_rad);
        assert_eq!(off.visual_delay_s, on.visual_delay_s);
        assert!(off.margin > on.margin - 1.0 && off.margin >= 0.3 && on.margin <= 0.4);
    }

    #[test]
    fn different_seeds_spread_within_the_documented_ranges() {
        let p = ParticipantParams::default();
        let draws: Vec<TrialVariation> = (0..200u64)
            .map(|s| Participant::new(p, s).trial(2, 0, ON))
            .collect();
        let check = |name: &str, r: Range, get: &dyn Fn(&TrialVariation) -> f64| {
            let xs: Vec<f64> = draws.iter().map(get).collect();
            let (lo, hi) = xs
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &x| {
                    (a.min(x), b.max(x))
                });
            assert!(xs.iter().all(|&x| r.contains(x)), "{name} outside {r:?}");
            // 200 uniform draws cover at least 80 % of the range.
            assert!(
                hi - lo >= 0.8 * (r.hi - r.lo),
                "{name}: spread {lo}..{hi} of {r:?}"
            );
        };
        check("haptic delay", p.haptic_delay_s, &|v| v.haptic_delay_s);
        check("visual delay", p.visual_delay_s, &|v| v.visual_delay_s);
        check("pga slope", p.pga_slope, &|v| v.pga_slope);
        check("margin", p.margin_haptic, &|v| v.margin);
        check("azimuth", p.approach_azimuth_deg, &|v| {
            v.approach_azimuth_rad.to_degrees()
        });
        check("movement time", p.movement_time_scale, &|v| {
            v.movement_time_scale
        });
        let distinct = draws
            .windows(2)
            .filter(|w| w[0].haptic_delay_s != w[1].haptic_delay_s)
            .count();
        assert_eq!(distinct, 199);
    }

    #[test]
    fn load_ratio_gives_the_westling_johansson_grip() {
        let mut v = TrialVariation::none();
        v.margin = 0.3;
        // σ̄ = 0.5, s = 2.5, μ = 0.9: Σn/W = r·s/σ̄ = 1/(μ(1 − m)) = 1.587.
        let r = v.load_ratio(0.9, 0.5, 2.5);
        assert!((r * 2.5 / 0.5 - 1.0 / (0.9 * 0.7)).abs() < 1e-12);
        // Slipperier → harder: inversely with μ.
        assert!((v.load_ratio(0.45, 0.5, 2.5) / r - 2.0).abs() < 1e-12);
    }
}
