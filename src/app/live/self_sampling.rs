//! Continuous self-sampling in a live session (§8): every grasp of a movable object teaches
//! that object's sample library, as the study's training grasps do (`grasp::adapt::Learner`),
//! while the person (or the scripted operator) keeps working.
//!
//! Where the ticks come from: the frame thread's snapshots ([`super::LiveSession::pump`]
//! reads the loop's newest record once per displayed frame), so nothing is added to the
//! real-time thread, which stays allocation-free (tests/rt_heap.rs, and the session test's
//! own count). The [`SampleGate`] measures its speeds between consecutive snapshots, so at
//! 60–90 frames per second a stable stretch is 15+ snapshots of its 0.25 s settle time; the
//! contact-onset correction (`grasp::adapt::onset`) reads first touches at frame resolution
//! (~11–17 ms), coarser than a study's full-rate ticks, so its ρ step is smaller there.
//!
//! A grasp of object k starts with the first snapshot that has a finger on k and ends when
//! no finger has touched k for [`SelfSamplingParams::release_s`]. While it lasts, one gate
//! watches it (its rejection counts say why the closing, the lift and the placing were not
//! sampled), the snapshots of its closing are kept for the onset correction, and the best
//! stable stretch (highest quality, then longest: `grasp::adapt::best_sample`'s rule) is the
//! one sample the grasp contributes. At the grasp's end that sample is corrected
//! ([`corrected`]: φ toward balanced forces, ρ toward a together onset) and handed to the
//! session, which inserts it into the library (merge, age) and has the trainer refit and
//! rebuild the model off the frame thread. Adaptation stays preshaping: the new model reaches
//! the loop between grasps and θ freezes at the next first touch
//! (`PipelineConfig::preshape`).

use crate::grasp::HandShape;
use crate::grasp::adapt::{
    BalanceParams, GateParams, GatedSample, OnsetParams, Rejections, SampleGate, ShapingSample,
    corrected,
};
use crate::record::TickRecord;

/// How grasps are found and sampled.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SelfSamplingParams {
    pub gate: GateParams,
    pub balance: BalanceParams,
    pub onset: OnsetParams,
    /// A grasp ends after this long without a finger on the object, s (a finger that lifts
    /// off and lands again within it is the same grasp).
    pub release_s: f64,
}

impl Default for SelfSamplingParams {
    fn default() -> Self {
        Self {
            gate: GateParams::default(),
            balance: BalanceParams::default(),
            onset: OnsetParams::default(),
            release_s: 0.3,
        }
    }
}

/// What one object's grasps have taught so far (the session's report and tests).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ObjectTally {
    /// Grasps that ended.
    pub grasps: u64,
    /// Grasps that gave a sample (at most one each).
    pub accepted: u64,
    /// Stable stretches the gate emitted (a long hold gives one per `max_stretch_s`).
    pub stretches: u64,
    /// Snapshots the gate turned away, by reason, over every grasp (the one under way too).
    pub rejected: Rejections,
}

/// A finished grasp's sample, for the session to insert.
#[derive(Clone, Copy, Debug)]
pub struct GraspSample {
    pub object: usize,
    /// The best stretch as the gate measured it (uncorrected).
    pub gated: GatedSample,
    /// What goes into the library: `gated` with the learner's corrections.
    pub sample: ShapingSample,
}

/// One movable object's watch.
struct Watch {
    object: usize,
    prior: HandShape,
    gate: Option<SampleGate>,
    best: Option<GatedSample>,
    /// Snapshots from the first touch until every finger touched (or the onset window
    /// passed): the closing, for [`corrected`]'s onset step.
    closing: Vec<TickRecord>,
    closing_done: bool,
    last_touch_s: f64,
    /// The last snapshot had a finger on the object.
    was_touching: bool,
    tally: ObjectTally,
    /// Rejections of the grasps that ended.
    rejected_before: Rejections,
}

fn add(a: Rejections, b: Rejections) -> Rejections {
    Rejections {
        not_all_touching: a.not_all_touching + b.not_all_touching,
        object_moving: a.object_moving + b.object_moving,
        grasper_moving: a.grasper_moving + b.grasper_moving,
        aperture_changing: a.aperture_changing + b.aperture_changing,
        slipping: a.slipping + b.slipping,
        weak_grip: a.weak_grip + b.weak_grip,
        bad_shape: a.bad_shape + b.bad_shape,
    }
}

/// The better of two stretches: `best_sample`'s rule.
fn better(a: &GatedSample, b: &Option<GatedSample>) -> bool {
    b.as_ref().is_none_or(|b| {
        (a.quality, a.window_s.1 - a.window_s.0) > (b.quality, b.window_s.1 - b.window_s.0)
    })
}

/// See the module docs.
pub struct SelfSampler {
    params: SelfSamplingParams,
    watches: Vec<Watch>,
    last_tick: Option<u64>,
    last: Option<GraspSample>,
}

impl SelfSampler {
    /// Watches `objects` (record indices with their library's prior θ_d).
    pub fn new(objects: Vec<(usize, HandShape)>, params: SelfSamplingParams) -> Self {
        Self {
            params,
            watches: objects
                .into_iter()
                .map(|(object, prior)| Watch {
                    object,
                    prior,
                    gate: None,
                    best: None,
                    closing: Vec::new(),
                    closing_done: false,
                    last_touch_s: f64::NEG_INFINITY,
                    was_touching: false,
                    tally: ObjectTally::default(),
                    rejected_before: Rejections::default(),
                })
                .collect(),
            last_tick: None,
            last: None,
        }
    }

    /// The objects watched, by record index.
    pub fn objects(&self) -> impl Iterator<Item = usize> + '_ {
        self.watches.iter().map(|w| w.object)
    }

    /// What object `object`'s grasps taught (None: not watched).
    pub fn tally(&self, object: usize) -> Option<ObjectTally> {
        let w = self.watches.iter().find(|w| w.object == object)?;
        let mut t = w.tally;
        t.rejected = add(
            w.rejected_before,
            w.gate
                .as_ref()
                .map(SampleGate::rejections)
                .unwrap_or_default(),
        );
        Some(t)
    }

    /// The newest grasp sample handed out.
    pub fn last_sample(&self) -> Option<&GraspSample> {
        self.last.as_ref()
    }

    /// Feeds one snapshot (a repeated one is ignored); pushes the samples of grasps that
    /// ended onto `out`.
    pub fn observe(&mut self, r: &TickRecord, out: &mut Vec<GraspSample>) {
        if self.last_tick.is_some_and(|t| r.tick <= t) {
            return;
        }
        self.last_tick = Some(r.tick);
        let p = self.params;
        let n = r.output.n;
        for w in &mut self.watches {
            let object = w.object;
            let on = |i: usize| r.output.contacts[i].is_some_and(|c| c.object == object);
            let touching = (0..n).any(on);
            if touching {
                w.last_touch_s = r.time_s;
            }
            if w.gate.is_none() {
                if !touching {
                    continue;
                }
                w.gate = Some(SampleGate::new(w.object, w.prior, p.gate));
                w.best = None;
                w.closing.clear();
                w.closing_done = false;
            }
            if !w.closing_done {
                w.closing.push(*r);
                let spread = r.time_s - w.closing[0].time_s;
                w.closing_done = (0..n).all(on) || spread > p.onset.max_spread_s;
            }
            let gate = w.gate.as_mut().expect("a grasp under way has its gate");
            // The gate sees the grasp and the first snapshot after a let-go (which ends its
            // stretch), not every snapshot of the release wait.
            let feed = touching || w.was_touching;
            w.was_touching = touching;
            if feed && let Some(s) = gate.observe(r) {
                w.tally.stretches += 1;
                if better(&s, &w.best) {
                    w.best = Some(s);
                }
            }
            if touching || r.time_s - w.last_touch_s < p.release_s {
                continue;
            }
            // The grasp ended.
            if let Some(s) = gate.finish() {
                w.tally.stretches += 1;
                if better(&s, &w.best) {
                    w.best = Some(s);
                }
            }
            w.rejected_before = add(w.rejected_before, gate.rejections());
            w.gate = None;
            w.tally.grasps += 1;
            if let Some(g) = w.best.take() {
                w.tally.accepted += 1;
                let g = GraspSample {
                    object: w.object,
                    gated: g,
                    sample: corrected(&g, &w.closing, w.object, &p.balance, &p.onset),
                };
                self.last = Some(g);
                out.push(g);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::live::test_support::{contact_record, prior, record};

    /// `contact_record(1)` at tick `t` (1 kHz), the object still.
    fn holding(t: u64) -> TickRecord {
        let mut r = contact_record(1);
        r.tick = t;
        r.time_s = t as f64 * 1e-3;
        for i in 0..3 {
            let k = r.output.contacts[i].unwrap();
            r.output.wrenches[i].force = k.normal * 0.5;
        }
        r
    }

    #[test]
    fn a_still_hold_gives_one_sample_when_the_grasp_ends_and_repeats_are_ignored() {
        let mut s = SelfSampler::new(vec![(1, prior())], SelfSamplingParams::default());
        let mut out = Vec::new();
        // Reaching: nobody touches object 1, no grasp, nothing counted.
        for t in 0..50 {
            s.observe(&record(t), &mut out);
        }
        assert_eq!(s.tally(1).unwrap(), ObjectTally::default());
        // A 0.6 s still hold at 60 Hz snapshots (every 16th tick), each shown twice.
        for t in (50..650).step_by(16) {
            let r = holding(t);
            s.observe(&r, &mut out);
            s.observe(&r, &mut out);
        }
        assert!(out.is_empty(), "nothing before the grasp ends");
        // Released: the sample comes once the release time has passed.
        for t in (650..1000).step_by(16) {
            s.observe(&record(t), &mut out);
        }
        let tally = s.tally(1).unwrap();
        assert_eq!((tally.grasps, tally.accepted), (1, 1), "{tally:?}");
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].object, 1);
        let w = out[0].gated.window_s;
        assert!(w.1 - w.0 > 0.5, "the whole hold: {w:?}");
        assert!(out[0].gated.quality > 0.9, "{}", out[0].gated.quality);
        // The release was one rejection (not all touching), not a sample.
        assert_eq!(tally.rejected.not_all_touching, 1, "{tally:?}");
        assert!(s.tally(0).is_none());
    }

    #[test]
    fn a_moving_hold_is_rejected_and_gives_no_sample() {
        let mut s = SelfSampler::new(vec![(1, prior())], SelfSamplingParams::default());
        let mut out = Vec::new();
        // Lifted at 0.1 m/s the whole time.
        for t in (0..600).step_by(16) {
            let mut r = holding(t);
            r.objects[1].translation.y += 0.1 * r.time_s;
            s.observe(&r, &mut out);
        }
        for t in (600..1000).step_by(16) {
            s.observe(&record(t), &mut out);
        }
        let tally = s.tally(1).unwrap();
        assert_eq!((tally.grasps, tally.accepted, out.len()), (1, 0, 0));
        assert!(tally.rejected.object_moving >= 30, "{tally:?}");
    }
}
