//! A trial's phases found in its data, for attempts no script labels: a person's live
//! attempts (`graspxr run --study` with the mouse, tracked hands or an arm), whose records
//! carry no step index, so [`TrialContext::phase_labels`] is empty. The simulated
//! participant's attempts are segmented by their script's steps instead (unchanged).
//!
//! What is read from the data (docs/formats/trials-csv.md repeats it):
//! * lift: contact (two or more fingertips on the target) → loading → lift-off (2 mm up) →
//!   hold → release (the grasp lets go: fewer than two fingertips for [`RELEASE_S`]);
//!   the hold is the longest stretch between lift-off and release with the object at
//!   ≥ 80 % of its highest rise and its vertical speed, averaged over
//!   ±[`VELOCITY_HALF_WINDOW_S`], under [`HOLD_SPEED_M_S`];
//! * scratch: from the first touch of the surface until the fingertip leaves it for longer
//!   than [`CONTACT_GAP_S`] (a later touch is another gesture, not the scratch).
//!
//! Times are read from the records' `time_s`, so the same thresholds hold at the loop's
//! full rate and in a 100 Hz log.

use super::metrics::TrialContext;
use crate::types::TickRecord;

/// Fewer than two fingertips on the object for this long is a release, s (a fingertip
/// slipping off for a few ticks is not).
pub const RELEASE_S: f64 = 0.05;
/// The hold's speed limit, m/s (the object carried up or put down moves faster).
pub const HOLD_SPEED_M_S: f64 = 0.03;
/// Half the window the hold's vertical speed is averaged over, s: the speed of the object,
/// not the solver's tick-to-tick jitter of a held body.
pub const VELOCITY_HALF_WINDOW_S: f64 = 0.025;
/// A break in surface contact shorter than this is part of the scratch, s.
pub const CONTACT_GAP_S: f64 = 0.1;

fn touching(r: &TickRecord, k: usize) -> usize {
    r.output.contacts[..r.output.n]
        .iter()
        .filter(|c| c.is_some_and(|c| c.object == k))
        .count()
}

/// Vertical speed of object `k` at each tick, averaged over ±`half_s` (the secant across
/// the window, clipped at the ends of the trial), m/s.
pub fn windowed_vertical_velocity(records: &[TickRecord], k: usize, half_s: f64) -> Vec<f64> {
    let n = records.len();
    let (mut a, mut b) = (0usize, 0usize);
    (0..n)
        .map(|i| {
            let t = records[i].time_s;
            while records[a].time_s < t - half_s {
                a += 1;
            }
            b = b.max(i);
            while b + 1 < n && records[b + 1].time_s <= t + half_s {
                b += 1;
            }
            let dt = records[b].time_s - records[a].time_s;
            if dt > 0.0 {
                (records[b].objects[k].translation.y - records[a].objects[k].translation.y) / dt
            } else {
                0.0
            }
        })
        .collect()
}

/// The first tick at or after `from` that starts a release of object `k`: fewer than two
/// fingertips on it from there on for at least [`RELEASE_S`] (a trial that ends sooner
/// than that after a fingertip came off was not seen letting go).
pub fn release(records: &[TickRecord], k: usize, from: usize) -> Option<usize> {
    let mut start: Option<usize> = None;
    for (i, r) in records.iter().enumerate().skip(from) {
        if touching(r, k) >= 2 {
            start = None;
            continue;
        }
        let s = *start.get_or_insert(i);
        if r.time_s - records[s].time_s >= RELEASE_S {
            return Some(s);
        }
    }
    None
}

/// The hold of a lift found in the data: the longest stretch of ticks in
/// [`lift_off`, `end`) with the object at ≥ 80 % of its highest rise there (at least 1 cm)
/// and slower than [`HOLD_SPEED_M_S`]; `None` when no tick qualifies.
pub fn hold(
    records: &[TickRecord],
    ctx: &TrialContext,
    lift_off: usize,
    end: usize,
) -> Option<(usize, usize)> {
    let k = ctx.target;
    let end = end.min(records.len());
    if lift_off >= end {
        return None;
    }
    let y0 = records.first()?.objects[k].translation.y;
    let rise = |i: usize| records[i].objects[k].translation.y - y0;
    let top = (lift_off..end).map(rise).fold(0.0, f64::max);
    if top <= 0.01 {
        return None;
    }
    let v = windowed_vertical_velocity(records, k, VELOCITY_HALF_WINDOW_S);
    let mut best: Option<(usize, usize)> = None;
    let mut keep = |s: usize, last: usize| {
        if best.is_none_or(|(a, b)| last - s > b - a) {
            best = Some((s, last));
        }
    };
    let mut start = None;
    for (i, vi) in v.iter().enumerate().take(end).skip(lift_off) {
        let ok = rise(i) >= 0.8 * top && vi.abs() < HOLD_SPEED_M_S;
        match (ok, start) {
            (true, None) => start = Some(i),
            (false, Some(s)) => {
                keep(s, i - 1);
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        keep(s, end - 1);
    }
    best
}

/// The last tick of the scratch that starts at `on`: the end of the first stretch of
/// surface contact (`touches`: the scratching fingertip is on the surface), bridging breaks
/// shorter than [`CONTACT_GAP_S`].
pub fn scratch_end(
    records: &[TickRecord],
    on: usize,
    touches: impl Fn(&TickRecord) -> bool,
) -> usize {
    let mut last = on;
    for (i, r) in records.iter().enumerate().skip(on) {
        if touches(r) {
            last = i;
        } else if r.time_s - records[last].time_s > CONTACT_GAP_S {
            break;
        }
    }
    last
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::study::protocol::StudyTask;

    fn ctx() -> TrialContext {
        TrialContext {
            task: StudyTask::Lift,
            target: 0,
            mass_kg: 0.1,
            gravity: 9.81,
            lift_height_m: 0.1,
            hold_s: 2.0,
            target_bottom_offset_m: 0.025,
            target_local_bounds: None,
            platform_top_m: None,
            platform_top_xz: None,
            phase_labels: Vec::new(),
        }
    }

    /// Ticks at 100 Hz of an object at heights `y`, touched by `touch[i]` fingertips.
    fn records(y: &[f64], touch: &[usize]) -> Vec<TickRecord> {
        use crate::types::{FingerShape, HandShape, PipelineOutput};
        let shape = HandShape::from_fingers(&[FingerShape::default(); 3]).unwrap();
        y.iter()
            .zip(touch)
            .enumerate()
            .map(|(i, (&y, &n))| {
                let mut output = PipelineOutput::empty(shape);
                for c in output.contacts.iter_mut().take(n) {
                    *c = Some(crate::types::ProxyContact {
                        object: 0,
                        normal: glam::DVec3::X,
                        point: glam::DVec3::ZERO,
                        depth: 0.0,
                        sliding: false,
                        twisting: false,
                    });
                }
                let mut objects = [crate::math::Pose::IDENTITY; crate::types::MAX_OBJECTS];
                objects[0].translation.y = y;
                TickRecord {
                    tick: i as u64,
                    time_s: i as f64 * 0.01,
                    phase: 0,
                    input: crate::grasp::grasper::FingertipInput {
                        thumb: glam::DVec3::X,
                        index: glam::DVec3::Y,
                        index_dir: None,
                    },
                    output,
                    applied_forces: [glam::DVec3::ZERO; 2],
                    object_count: 1,
                    objects,
                }
            })
            .collect()
    }

    #[test]
    fn a_lift_is_segmented_from_heights_and_contacts() {
        // 0.5 s resting in the grasp, 1 s up to 12 cm, 2 s still, 1 s down, let go.
        let mut y = vec![0.0; 50];
        y.extend((0..100).map(|i| 0.12 * (i as f64 / 100.0)));
        y.extend(std::iter::repeat_n(0.12, 200));
        y.extend((0..100).map(|i| 0.12 * (1.0 - i as f64 / 100.0)));
        y.extend(std::iter::repeat_n(0.0, 50));
        let mut touch = vec![3; 450];
        touch.extend(std::iter::repeat_n(0, 50));
        let r = records(&y, &touch);
        let off = r
            .iter()
            .position(|r| r.objects[0].translation.y > 0.002)
            .unwrap();
        let rel = release(&r, 0, off).expect("a release");
        assert_eq!(rel, 450);
        let (h0, h1) = hold(&r, &ctx(), off, rel).expect("a hold");
        // The still 2 s, give or take the speed window's 25 ms at each end.
        assert!((148..=153).contains(&h0), "{h0}");
        assert!((347..=352).contains(&h1), "{h1}");
        // A fingertip off for 30 ms is not a release.
        let mut touch = vec![3; 500];
        touch[200..203].fill(1);
        assert_eq!(release(&records(&y, &touch), 0, off), None);
    }

    #[test]
    fn no_hold_without_a_rise_and_the_scratch_ends_at_the_lift_off() {
        let r = records(&[0.0; 100], &[2; 100]);
        assert_eq!(hold(&r, &ctx(), 0, 100), None);
        // Touch 1 s, a 50 ms break (kept), 0.5 s more, off 0.5 s, a second touch (not kept).
        let mut touch = vec![0; 10];
        touch.extend(std::iter::repeat_n(1, 100));
        touch.extend(std::iter::repeat_n(0, 5));
        touch.extend(std::iter::repeat_n(1, 50));
        touch.extend(std::iter::repeat_n(0, 50));
        touch.extend(std::iter::repeat_n(1, 20));
        let r = records(&vec![0.0; touch.len()], &touch);
        assert_eq!(scratch_end(&r, 10, |r| touching(r, 0) >= 1), 164);
    }
}
