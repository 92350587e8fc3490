//! Per-trial measures of the study (§6.2), computed from recorded ticks at any rate (the
//! runner's full-rate ticks or a take's 100 Hz log): what makes a trial a success, the
//! numbers in `trials.csv`, and the time courses the report plots.
//!
//! Definitions (docs/formats/trials-csv.md repeats them):
//! * grip force GF = Σ over fingertips touching the target of the normal force f_i·n_i;
//!   load force LF = the vertical force the fingertips apply to the target, Σ (−f_i)·y
//!   (Westling & Johansson 1984);
//! * a metric of something that did not happen (no grasp, no tap, no contact) is `None`,
//!   never 0.

use super::protocol::{Outcome, StudyTask};
use crate::types::TickRecord;
use serde::{Deserialize, Serialize};

/// What the measures need to know about the trial besides its ticks.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TrialContext {
    pub task: StudyTask,
    /// Object index acted on (scratch: the surface).
    pub target: usize,
    pub mass_kg: f64,
    /// |g|, m/s².
    pub gravity: f64,
    /// Height the task asks the object to be lifted, m.
    pub lift_height_m: f64,
    /// Scratch: the minimum contact duration, s.
    pub hold_s: f64,
    /// Tap: distance from the target's origin down to its lowest point, m.
    pub target_bottom_offset_m: f64,
    /// Tap: the target's local bounding box [lo, hi], m, so the lowest point of a block
    /// that turned in the hand is found (`None`: the origin minus the offset above).
    #[serde(default)]
    pub target_local_bounds: Option<[[f64; 3]; 2]>,
    /// Tap: world height of the platform's top, m.
    pub platform_top_m: Option<f64>,
    /// Tap: horizontal extent of the platform's top, world `[[x_lo, z_lo], [x_hi, z_hi]]`
    /// (its world bounding box), m: a block lowered to the top's height beside the platform
    /// has not tapped it. `None`: the height alone decides.
    #[serde(default)]
    pub platform_top_xz: Option<[[f64; 2]; 2]>,
    /// Script step labels by step index (`TickRecord::phase`); empty for a live person.
    #[serde(default)]
    pub phase_labels: Vec<String>,
}

/// The measured numbers of one trial. Field names are `trials.csv` column names.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct TrialMetrics {
    /// Task 1/4: hold-phase mean GF / mean LF.
    pub grip_load_ratio: Option<f64>,
    /// Task 1/4: peak GF / peak LF from contact to the end of the hold.
    pub peak_grip_load_ratio: Option<f64>,
    /// Task 1/4: fastest upward speed of the object between lift-off and the hold, m/s.
    pub lift_peak_velocity_m_s: Option<f64>,
    /// Task 2: mean / SD of the fingertip's normal force on the surface while touching, N.
    pub scratch_force_mean_n: Option<f64>,
    pub scratch_force_sd_n: Option<f64>,
    /// Task 2: contact onset → the force stays within 25 % (at least 0.02 N) of its
    /// steady level (the median of the second half of the contact), ms.
    pub scratch_time_to_steady_ms: Option<f64>,
    /// Task 2: time the fingertip touched the surface during the scratch, s.
    pub scratch_contact_s: Option<f64>,
    /// Task 3: tap onset (block reaches the platform) → the block force is back within
    /// 10 % of its pre-tap level, ms.
    pub tap_response_ms: Option<f64>,
    /// Task 3: largest departure of the block force from its pre-tap level, N.
    pub tap_peak_force_n: Option<f64>,
    /// Task 1/4: CV of the per-finger mean normal forces during the hold.
    pub force_balance_cv: Option<f64>,
    /// Task 1/4: first to last fingertip's first touch of the target, ms.
    pub contact_onset_spread_ms: Option<f64>,
}

/// Every metric column, in `trials.csv` order.
pub const METRIC_NAMES: [&str; 11] = [
    "grip_load_ratio",
    "peak_grip_load_ratio",
    "lift_peak_velocity_m_s",
    "scratch_force_mean_n",
    "scratch_force_sd_n",
    "scratch_time_to_steady_ms",
    "scratch_contact_s",
    "tap_response_ms",
    "tap_peak_force_n",
    "force_balance_cv",
    "contact_onset_spread_ms",
];

impl TrialMetrics {
    pub fn get(&self, name: &str) -> Option<f64> {
        match name {
            "grip_load_ratio" => self.grip_load_ratio,
            "peak_grip_load_ratio" => self.peak_grip_load_ratio,
            "lift_peak_velocity_m_s" => self.lift_peak_velocity_m_s,
            "scratch_force_mean_n" => self.scratch_force_mean_n,
            "scratch_force_sd_n" => self.scratch_force_sd_n,
            "scratch_time_to_steady_ms" => self.scratch_time_to_steady_ms,
            "scratch_contact_s" => self.scratch_contact_s,
            "tap_response_ms" => self.tap_response_ms,
            "tap_peak_force_n" => self.tap_peak_force_n,
            "force_balance_cv" => self.force_balance_cv,
            "contact_onset_spread_ms" => self.contact_onset_spread_ms,
            _ => None,
        }
    }

    pub fn set(&mut self, name: &str, v: Option<f64>) {
        let slot = match name {
            "grip_load_ratio" => &mut self.grip_load_ratio,
            "peak_grip_load_ratio" => &mut self.peak_grip_load_ratio,
            "lift_peak_velocity_m_s" => &mut self.lift_peak_velocity_m_s,
            "scratch_force_mean_n" => &mut self.scratch_force_mean_n,
            "scratch_force_sd_n" => &mut self.scratch_force_sd_n,
            "scratch_time_to_steady_ms" => &mut self.scratch_time_to_steady_ms,
            "scratch_contact_s" => &mut self.scratch_contact_s,
            "tap_response_ms" => &mut self.tap_response_ms,
            "tap_peak_force_n" => &mut self.tap_peak_force_n,
            "force_balance_cv" => &mut self.force_balance_cv,
            "contact_onset_spread_ms" => &mut self.contact_onset_spread_ms,
            _ => return,
        };
        *slot = v;
    }
}

/// The metrics a task compares between its conditions (`report.json` names).
pub fn compared_metrics(task: StudyTask) -> &'static [&'static str] {
    match task {
        StudyTask::Lift => &[
            "grip_load_ratio",
            "peak_grip_load_ratio",
            "lift_peak_velocity_m_s",
        ],
        StudyTask::Scratch => &[
            "scratch_force_mean_n",
            "scratch_force_sd_n",
            "scratch_time_to_steady_ms",
            "scratch_contact_s",
        ],
        StudyTask::Tap => &["tap_response_ms", "tap_peak_force_n"],
        StudyTask::Adapt => &[
            "force_balance_cv",
            "contact_onset_spread_ms",
            "grip_load_ratio",
        ],
    }
}

/// Grip force on object `k`: Σ normal forces of the fingertips touching it, N.
pub fn grip_force(r: &TickRecord, k: usize) -> f64 {
    (0..r.output.n)
        .filter_map(|i| {
            r.output.contacts[i]
                .filter(|c| c.object == k)
                .map(|c| r.output.wrenches[i].force.dot(c.normal).max(0.0))
        })
        .sum()
}

/// Load force on object `k`: the vertical force the fingertips apply to it (up +), N.
pub fn load_force(r: &TickRecord, k: usize) -> f64 {
    r.output.loads[..r.output.n]
        .iter()
        .flatten()
        .filter(|l| l.object == k)
        .map(|l| l.force.y)
        .sum()
}

fn touching(r: &TickRecord, k: usize) -> usize {
    r.output.contacts[..r.output.n]
        .iter()
        .filter(|c| c.is_some_and(|c| c.object == k))
        .count()
}

fn mean(v: &[f64]) -> Option<f64> {
    (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64)
}

fn sd(v: &[f64]) -> Option<f64> {
    let m = mean(v)?;
    (v.len() >= 2)
        .then(|| (v.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt())
}

/// Events of a lift (Tasks 1 and 4), as tick indices.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiftEvents {
    /// First tick with two or more fingertips on the target.
    pub contact: usize,
    /// First tick after contact with the target 2 mm above its start.
    pub lift_off: Option<usize>,
    /// Hold window [start, end] (inclusive).
    pub hold: Option<(usize, usize)>,
    /// Without script steps: the first tick of the release after lift-off
    /// ([`super::phases::release`]); `None` for a scripted trial, or never let go.
    pub release: Option<usize>,
}

/// Vertical speed of object `k` at each tick (central differences), m/s.
pub fn vertical_velocity(records: &[TickRecord], k: usize) -> Vec<f64> {
    let y = |i: usize| records[i].objects[k].translation.y;
    let t = |i: usize| records[i].time_s;
    (0..records.len())
        .map(|i| {
            let (a, b) = (i.saturating_sub(1), (i + 1).min(records.len() - 1));
            let dt = t(b) - t(a);
            if dt > 0.0 { (y(b) - y(a)) / dt } else { 0.0 }
        })
        .collect()
}

/// Finds contact, lift-off and the hold. The hold is the script's `hold` step when the
/// trial was scripted; for a person (no `phase_labels`), found in the data
/// ([`super::phases`]): the longest stretch between lift-off and the release with the
/// object at ≥ 80 % of its highest rise, moving slower than 3 cm/s.
pub fn lift_events(records: &[TickRecord], ctx: &TrialContext) -> Option<LiftEvents> {
    let k = ctx.target;
    let contact = records.iter().position(|r| touching(r, k) >= 2)?;
    let y0 = records.first()?.objects[k].translation.y;
    let lift_off = records[contact..]
        .iter()
        .position(|r| r.objects[k].translation.y - y0 > 0.002)
        .map(|i| i + contact);
    let hold_steps: Vec<u16> = ctx
        .phase_labels
        .iter()
        .enumerate()
        .filter(|(_, l)| l.starts_with("hold"))
        .map(|(i, _)| i as u16)
        .collect();
    // A person's attempt (no script steps): the hold between lift-off and the release,
    // found in the data (`phases`).
    let (hold, release) = if !hold_steps.is_empty() {
        let first = records.iter().position(|r| hold_steps.contains(&r.phase));
        let last = records.iter().rposition(|r| hold_steps.contains(&r.phase));
        (first.zip(last), None)
    } else {
        match lift_off {
            Some(l) => {
                let release = super::phases::release(records, k, l);
                let end = release.unwrap_or(records.len());
                (super::phases::hold(records, ctx, l, end), release)
            }
            None => (None, None),
        }
    };
    Some(LiftEvents {
        contact,
        lift_off,
        hold,
        release,
    })
}

/// Scores one trial: its outcome and its metrics (absent where the event did not happen).
pub fn evaluate(records: &[TickRecord], ctx: &TrialContext) -> (Outcome, TrialMetrics) {
    match ctx.task {
        StudyTask::Lift | StudyTask::Adapt => lift_metrics(records, ctx),
        StudyTask::Scratch => scratch_metrics(records, ctx),
        StudyTask::Tap => tap_metrics(records, ctx),
    }
}

fn failed(why: &str) -> (Outcome, TrialMetrics) {
    (Outcome::Failed(why.to_string()), TrialMetrics::default())
}

fn lift_metrics(records: &[TickRecord], ctx: &TrialContext) -> (Outcome, TrialMetrics) {
    let k = ctx.target;
    let Some(ev) = lift_events(records, ctx) else {
        return failed("no grasp (fewer than two fingertips touched the object)");
    };
    let mut m = TrialMetrics {
        contact_onset_spread_ms: onset_spread(records, k).map(|s| s * 1e3),
        ..TrialMetrics::default()
    };
    let y0 = records[0].objects[k].translation.y;
    let top = records
        .iter()
        .map(|r| r.objects[k].translation.y - y0)
        .fold(0.0, f64::max);
    if top < 0.5 * ctx.lift_height_m {
        return (
            Outcome::Failed(format!(
                "not lifted (rose {:.1} cm of {:.0} cm)",
                top * 1e2,
                ctx.lift_height_m * 1e2
            )),
            m,
        );
    }
    let Some((h0, h1)) = ev.hold else {
        return (Outcome::Failed("no hold phase".into()), m);
    };
    // Without script steps, a release high above the table is a drop (a scripted trial's
    // drop shows in its hold step, below).
    if let Some(r) = ev.release
        && records[r].objects[k].translation.y - y0 >= 0.5 * ctx.lift_height_m
    {
        return (
            Outcome::Failed(format!(
                "dropped (let go {:.1} cm above its start)",
                (records[r].objects[k].translation.y - y0) * 1e2
            )),
            m,
        );
    }
    let hold = &records[h0..=h1];
    // Dropped: the object lost its grasp (fewer than 2 fingers) or fell back during the hold.
    let lost = hold
        .iter()
        .filter(|r| touching(r, k) < 2 || r.objects[k].translation.y - y0 < 0.5 * ctx.lift_height_m)
        .count();
    if lost * 4 > hold.len() {
        return (Outcome::Failed("dropped during the hold".into()), m);
    }
    let gf: Vec<f64> = hold.iter().map(|r| grip_force(r, k)).collect();
    let lf: Vec<f64> = hold.iter().map(|r| load_force(r, k)).collect();
    let (mg, ml) = (mean(&gf).unwrap_or(0.0), mean(&lf).unwrap_or(0.0));
    m.grip_load_ratio = (ml > 0.2 * ctx.mass_kg * ctx.gravity).then(|| mg / ml);
    let span = &records[ev.contact..=h1];
    let peak_g = span.iter().map(|r| grip_force(r, k)).fold(0.0, f64::max);
    let peak_l = span.iter().map(|r| load_force(r, k)).fold(0.0, f64::max);
    m.peak_grip_load_ratio = (peak_l > 0.2 * ctx.mass_kg * ctx.gravity).then(|| peak_g / peak_l);
    if let Some(l) = ev.lift_off.filter(|&l| l <= h0) {
        let v = vertical_velocity(records, k);
        m.lift_peak_velocity_m_s = Some(v[l..=h0].iter().copied().fold(0.0, f64::max));
    }
    m.force_balance_cv = balance_cv(hold, k);
    (Outcome::Ok, m)
}

/// CV (population SD / mean) of the per-finger mean normal forces among the fingers that
/// touched during `hold`; `None` with fewer than two.
pub fn balance_cv(hold: &[TickRecord], k: usize) -> Option<f64> {
    let n = hold.first()?.output.n;
    let mut sum = vec![0.0; n];
    for r in hold {
        for (i, s) in sum.iter_mut().enumerate() {
            if let Some(c) = r.output.contacts[i].filter(|c| c.object == k) {
                *s += r.output.wrenches[i].force.dot(c.normal).max(0.0);
            }
        }
    }
    let f: Vec<f64> = sum
        .iter()
        .map(|s| s / hold.len() as f64)
        .filter(|&f| f > 1e-3)
        .collect();
    if f.len() < 2 {
        return None;
    }
    let m = f.iter().sum::<f64>() / f.len() as f64;
    let var = f.iter().map(|x| (x - m).powi(2)).sum::<f64>() / f.len() as f64;
    Some(var.sqrt() / m)
}

/// First to last fingertip's first touch of object `k`, s; `None` if fewer than two touched.
pub fn onset_spread(records: &[TickRecord], k: usize) -> Option<f64> {
    let n = records.first()?.output.n;
    let mut first = vec![None; n];
    for r in records {
        for (i, f) in first.iter_mut().enumerate() {
            if f.is_none() && r.output.contacts[i].is_some_and(|c| c.object == k) {
                *f = Some(r.time_s);
            }
        }
    }
    let t: Vec<f64> = first.into_iter().flatten().collect();
    (t.len() >= 2).then(|| {
        t.iter().copied().fold(f64::NEG_INFINITY, f64::max)
            - t.iter().copied().fold(f64::INFINITY, f64::min)
    })
}

/// The fingertip Task 2 measures: the index, finger 0 of the one-finger hand (the task's
/// "single animated fingertip", §6.2) and finger 1 (after the thumb) of every other hand.
pub fn scratch_finger(n: usize) -> usize {
    if n == 1 { 0 } else { 1 }
}

/// Scratch force: the normal force of the one scratching fingertip ([`scratch_finger`]) on the
/// surface, N; 0 while it does not touch it. Other fingertips of a multi-finger hand are not
/// part of it: the paper's measure is one fingertip's force (Fig. 9).
pub fn scratch_force(r: &TickRecord, surface: usize) -> f64 {
    let i = scratch_finger(r.output.n);
    if i >= r.output.n.min(r.output.contacts.len()) {
        return 0.0;
    }
    r.output.contacts[i]
        .filter(|c| c.object == surface)
        .map_or(0.0, |c| r.output.wrenches[i].force.dot(c.normal).max(0.0))
}

/// Whether the scratching fingertip touches the surface.
fn scratch_touching(r: &TickRecord, surface: usize) -> bool {
    let i = scratch_finger(r.output.n);
    i < r.output.n.min(r.output.contacts.len())
        && r.output.contacts[i].is_some_and(|c| c.object == surface)
}

fn scratch_metrics(records: &[TickRecord], ctx: &TrialContext) -> (Outcome, TrialMetrics) {
    let k = ctx.target;
    let Some(on) = records.iter().position(|r| scratch_touching(r, k)) else {
        return failed("no fingertip contact with the surface");
    };
    // The scratch ends where the script's sliding `hold` step ends (the lift-off after it is
    // not part of the scratch); for a person, where the fingertip leaves the surface.
    let hold_steps: Vec<u16> = ctx
        .phase_labels
        .iter()
        .enumerate()
        .filter(|(_, l)| l.starts_with("hold"))
        .map(|(i, _)| i as u16)
        .collect();
    let off = if hold_steps.is_empty() {
        Some(super::phases::scratch_end(records, on, |r| {
            scratch_touching(r, k)
        }))
    } else {
        records.iter().rposition(|r| hold_steps.contains(&r.phase))
    }
    .filter(|&i| i >= on)
    .unwrap_or(on);
    let window = &records[on..=off];
    let f: Vec<f64> = window
        .iter()
        .filter(|r| scratch_touching(r, k))
        .map(|r| scratch_force(r, k))
        .collect();
    let dt = if records.len() > 1 {
        (records[records.len() - 1].time_s - records[0].time_s) / (records.len() - 1) as f64
    } else {
        0.0
    };
    let m = TrialMetrics {
        scratch_force_mean_n: mean(&f),
        scratch_force_sd_n: sd(&f),
        scratch_time_to_steady_ms: time_to_steady(window, k).map(|t| t * 1e3),
        scratch_contact_s: Some(f.len() as f64 * dt),
        ..TrialMetrics::default()
    };
    // Touching for less than the asked second is a poorer scratch, not a failed trial: it
    // is measured (`scratch_contact_s`), and the trial is compared like any other.
    (Outcome::Ok, m)
}

/// Time from the window's first tick until the force settles for good within 25 % (at
/// least 0.02 N) of its steady level, the median over the window's second half.
pub fn time_to_steady(window: &[TickRecord], k: usize) -> Option<f64> {
    if window.len() < 4 {
        return None;
    }
    let f: Vec<f64> = window.iter().map(|r| scratch_force(r, k)).collect();
    let mut tail = f[f.len() / 2..].to_vec();
    tail.sort_by(f64::total_cmp);
    let steady = super::stats::quantile(&tail, 0.5);
    let band = (0.25 * steady).max(0.02);
    let last_out = f.iter().rposition(|x| (x - steady).abs() > band);
    let settled = last_out.map_or(0, |i| i + 1);
    (settled < window.len()).then(|| window[settled].time_s - window[0].time_s)
}

/// Tap onset: the first tick, after the block was carried above the platform (its lowest
/// point 5 mm over the top), at which its lowest point is within 0.5 mm of the top while its
/// footprint overlaps the platform's top face. Without the footprint test a block brought to
/// the top's height anywhere counted: the simulated vision-only participant that turned back
/// before the platform (a tap it wrongly saw) then "tapped" beside it, on the way back to
/// the block's start (carried at the lift height, its bottom at the top's height there).
pub fn tap_onset(records: &[TickRecord], ctx: &TrialContext) -> Option<usize> {
    let top = ctx.platform_top_m?;
    let above = records
        .iter()
        .position(|r| lowest_point(r, ctx) > top + 5e-3)?;
    records[above..]
        .iter()
        .position(|r| lowest_point(r, ctx) <= top + 5e-4 && over_platform(r, ctx))
        .map(|i| i + above)
}

/// The target's world corners at the recorded pose: its local bounding box's 8 corners, or
/// its origin moved down by the bottom offset without bounds.
fn corners(r: &TickRecord, ctx: &TrialContext) -> [glam::DVec3; 8] {
    let pose = r.objects[ctx.target];
    match ctx.target_local_bounds {
        Some([lo, hi]) => std::array::from_fn(|c| {
            pose.transform_point(glam::DVec3::new(
                if c & 1 == 0 { lo[0] } else { hi[0] },
                if c & 2 == 0 { lo[1] } else { hi[1] },
                if c & 4 == 0 { lo[2] } else { hi[2] },
            ))
        }),
        None => [pose.translation - glam::DVec3::Y * ctx.target_bottom_offset_m; 8],
    }
}

/// World height of the target's lowest point: the lowest corner of its bounding box at the
/// recorded pose (a block tilted in the hand touches down on a corner, lower than its origin
/// minus its half height), or the origin minus the bottom offset without bounds.
fn lowest_point(r: &TickRecord, ctx: &TrialContext) -> f64 {
    corners(r, ctx)
        .iter()
        .map(|c| c.y)
        .fold(f64::INFINITY, f64::min)
}

/// Whether the target's horizontal footprint (its corners' x/z range) overlaps the
/// platform's top face; true without a known face.
fn over_platform(r: &TickRecord, ctx: &TrialContext) -> bool {
    let Some([lo, hi]) = ctx.platform_top_xz else {
        return true;
    };
    let c = corners(r, ctx);
    let (x0, x1) = c
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.x), b.max(p.x))
        });
    let (z0, z1) = c
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
            (a.min(p.z), b.max(p.z))
        });
    x1 >= lo[0] && x0 <= hi[0] && z1 >= lo[1] && z0 <= hi[1]
}

/// Mean block force over [onset − 150 ms, onset − 50 ms] (the carry before the tap).
fn pre_tap_level(records: &[TickRecord], onset: usize, k: usize) -> Option<f64> {
    let t0 = records[onset].time_s;
    let pre: Vec<f64> = records[..onset]
        .iter()
        .filter(|r| r.time_s >= t0 - 0.15 && r.time_s <= t0 - 0.05)
        .map(|r| load_force(r, k))
        .collect();
    mean(&pre)
}

fn tap_metrics(records: &[TickRecord], ctx: &TrialContext) -> (Outcome, TrialMetrics) {
    let k = ctx.target;
    if !records.iter().any(|r| touching(r, k) >= 2) {
        return failed("no grasp (fewer than two fingertips touched the block)");
    }
    let y0 = records[0].objects[k].translation.y;
    let top = records
        .iter()
        .map(|r| r.objects[k].translation.y - y0)
        .fold(0.0, f64::max);
    if top < 0.01 {
        return failed(&format!(
            "not lifted (rose {:.1} cm; the block stayed on the table)",
            top * 1e2
        ));
    }
    let Some(onset) = tap_onset(records, ctx) else {
        // Lifted, then back near the table untouched: it fell out of the hand on the way,
        // unless it had been carried above the platform's top and the hand still held it
        // when it came down there: then it was put back without a tap (the participant
        // turned back before the platform, on a touch-down it wrongly sensed).
        let lifted_at = records
            .iter()
            .position(|r| r.objects[k].translation.y - y0 >= 0.01)
            .unwrap_or(records.len());
        let after = &records[lifted_at..];
        let up = |r: &TickRecord| r.objects[k].translation.y - y0;
        let carried_over = ctx
            .platform_top_m
            .is_some_and(|top| after.iter().any(|r| lowest_point(r, ctx) > top + 5e-3));
        let dropped = after
            .iter()
            .position(|r| touching(r, k) < 2 && up(r) < 0.005)
            .is_some_and(|j| {
                let put_back = after[..j]
                    .iter()
                    .rev()
                    .find(|r| touching(r, k) >= 2)
                    .is_some_and(|r| up(r) < 0.005);
                !(carried_over && put_back)
            });
        return failed(if dropped {
            "no tap (the block was dropped while carried to the platform)"
        } else {
            "no tap (the block never reached the platform)"
        });
    };
    let Some(pre) = pre_tap_level(records, onset, k) else {
        return failed("tap before the block was carried");
    };
    let mut m = TrialMetrics::default();
    let (resp, peak) = tap_response(records, onset, pre, k);
    m.tap_response_ms = resp.map(|s| s * 1e3);
    m.tap_peak_force_n = Some(peak);
    (Outcome::Ok, m)
}

/// How long the block force must stay within the band to count as back (Task 3), s.
pub const TAP_SETTLE_S: f64 = 0.05;

/// From the onset: the largest departure from `pre`, and the time until the force is back
/// within 10 % of `pre` after it left that band (0 if it never left; `None` if it never
/// came back).
pub fn tap_response(
    records: &[TickRecord],
    onset: usize,
    pre: f64,
    k: usize,
) -> (Option<f64>, f64) {
    let band = 0.1 * pre.abs().max(0.05);
    let t0 = records[onset].time_s;
    let mut left = false;
    let mut peak: f64 = 0.0;
    let mut back = None;
    // Back = in the band and staying there for TAP_SETTLE_S: a force swinging through the
    // band (the block bouncing, the hand pushing on) has not recovered.
    let mut entered: Option<f64> = None;
    for r in &records[onset..] {
        let d = (load_force(r, k) - pre).abs();
        peak = peak.max(d);
        if d > band {
            left = true;
            entered = None;
        } else if left && back.is_none() {
            let since = *entered.get_or_insert(r.time_s);
            if r.time_s - since >= TAP_SETTLE_S {
                back = Some(since - t0);
            }
        }
    }
    let resp = if left { back } else { Some(0.0) };
    (resp, peak)
}

/// A time course aligned to an event: (t − t_event, value) at every tick.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Trace {
    pub t: Vec<f64>,
    pub v: Vec<f64>,
}

/// The time courses the report plots, by name: Task 1/4 `grip_force`, `load_force` (from
/// lift-off) and `lift_velocity`; Task 2 `scratch_force` (from contact onset); Task 3
/// `tap_force` (centred on tap onset).
pub fn traces(records: &[TickRecord], ctx: &TrialContext) -> Vec<(&'static str, Trace)> {
    let k = ctx.target;
    let aligned = |t0: f64, from: f64, to: f64, f: &dyn Fn(usize) -> f64| {
        let mut tr = Trace::default();
        for (i, r) in records.iter().enumerate() {
            let t = r.time_s - t0;
            if t >= from && t <= to {
                tr.t.push(t);
                tr.v.push(f(i));
            }
        }
        tr
    };
    match ctx.task {
        StudyTask::Lift | StudyTask::Adapt => {
            let Some(ev) = lift_events(records, ctx) else {
                return Vec::new();
            };
            let Some(l) = ev.lift_off else {
                return Vec::new();
            };
            let t0 = records[l].time_s;
            let v = vertical_velocity(records, k);
            vec![
                (
                    "grip_force",
                    aligned(t0, -1.0, 3.0, &|i| grip_force(&records[i], k)),
                ),
                (
                    "load_force",
                    aligned(t0, -1.0, 3.0, &|i| load_force(&records[i], k)),
                ),
                ("lift_velocity", aligned(t0, -0.5, 2.0, &|i| v[i])),
            ]
        }
        StudyTask::Scratch => match records.iter().position(|r| scratch_touching(r, k)) {
            Some(on) => vec![(
                "scratch_force",
                aligned(records[on].time_s, -0.2, 2.5, &|i| {
                    scratch_force(&records[i], k)
                }),
            )],
            None => Vec::new(),
        },
        StudyTask::Tap => match tap_onset(records, ctx) {
            Some(on) => vec![(
                "tap_force",
                aligned(records[on].time_s, -0.3, 1.0, &|i| {
                    load_force(&records[i], k)
                }),
            )],
            None => Vec::new(),
        },
    }
}
