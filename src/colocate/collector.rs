//! Trigger presses → point pairs, once both tips have been still.

use std::collections::VecDeque;

use glam::DVec3;

use super::{MIN_PAIRS, PointPair};

/// What one [`PairCollector::feed`] did.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Collected {
    /// No trigger press this frame.
    Nothing,
    /// The press recorded pair number `n` (1-based).
    Recorded(usize),
    /// The press was refused; [`PairCollector::status`] says why.
    Refused,
}

/// Turns a per-frame stream of (device tip, tracked tip, trigger) into point pairs. Pure: no
/// device, clock or OpenXR, so the whole interaction is unit-testable.
///
/// A pair is recorded on a trigger press edge when both tips have been still over the last
/// [`Self::WINDOW_S`] (every sample within [`Self::STILL_M`] of the window's mean); the pair is
/// that window's mean in each frame, which averages the tracking noise of ~20 frames. A press
/// while moving, or at a spot closer than [`Self::MIN_SEPARATION_M`] to an earlier point, is
/// refused with the reason in [`Self::status`].
pub struct PairCollector {
    want: usize,
    window: VecDeque<(f64, DVec3, DVec3)>,
    pairs: Vec<PointPair>,
    was_pressed: bool,
    status: String,
}

impl PairCollector {
    pub const WINDOW_S: f64 = 0.25;
    pub const STILL_M: f64 = 0.002;
    pub const MIN_SEPARATION_M: f64 = 0.02;

    /// Collects `points` pairs (at least [`MIN_PAIRS`]).
    pub fn new(points: usize) -> Self {
        let want = points.max(MIN_PAIRS);
        let mut c = Self {
            want,
            window: VecDeque::new(),
            pairs: Vec::with_capacity(want),
            was_pressed: false,
            status: String::new(),
        };
        c.status = c.prompt();
        c
    }

    fn prompt(&self) -> String {
        format!(
            "point {}/{}: hold the thimble and the controller together at a new spot and pull the trigger",
            self.pairs.len() + 1,
            self.want
        )
    }

    /// One frame: `time_s` increasing, tips in the device and STAGE frames.
    pub fn feed(
        &mut self,
        time_s: f64,
        device_tip: DVec3,
        tracked_tip: DVec3,
        trigger_pressed: bool,
    ) -> Collected {
        let press = trigger_pressed && !self.was_pressed;
        self.was_pressed = trigger_pressed;
        if !(time_s.is_finite() && device_tip.is_finite() && tracked_tip.is_finite()) {
            // A dropped frame of tracking: start the stillness window over.
            self.window.clear();
            if press && !self.done() {
                self.status = format!(
                    "point {}/{} refused: the controller is not tracked; keep it in view and pull the trigger again",
                    self.pairs.len() + 1,
                    self.want
                );
                return Collected::Refused;
            }
            return Collected::Nothing;
        }
        self.window.push_back((time_s, device_tip, tracked_tip));
        while self
            .window
            .front()
            .is_some_and(|(t, _, _)| *t < time_s - Self::WINDOW_S)
        {
            self.window.pop_front();
        }
        if !press || self.done() {
            return Collected::Nothing;
        }
        let k = self.pairs.len() + 1;
        let span =
            self.window.back().map_or(0.0, |b| b.0) - self.window.front().map_or(0.0, |f| f.0);
        if self.window.len() < 3 || span < 0.8 * Self::WINDOW_S {
            self.status = format!(
                "point {k}/{} refused: hold both still for a quarter second before pulling the trigger",
                self.want
            );
            return Collected::Refused;
        }
        let n = self.window.len() as f64;
        let md = self.window.iter().map(|w| w.1).sum::<DVec3>() / n;
        let mt = self.window.iter().map(|w| w.2).sum::<DVec3>() / n;
        let sd = self
            .window
            .iter()
            .map(|w| (w.1 - md).length())
            .fold(0.0, f64::max);
        let st = self
            .window
            .iter()
            .map(|w| (w.2 - mt).length())
            .fold(0.0, f64::max);
        if sd > Self::STILL_M || st > Self::STILL_M {
            let (what, s) = if st >= sd {
                ("controller", st)
            } else {
                ("thimble", sd)
            };
            self.status = format!(
                "point {k}/{} refused: the {what} moved {:.1} mm in the last 0.25 s; hold both still and pull the trigger again",
                self.want,
                s * 1e3
            );
            return Collected::Refused;
        }
        if let Some((i, d)) = self
            .pairs
            .iter()
            .map(|p| (p.device - md).length())
            .enumerate()
            .find(|(_, d)| *d < Self::MIN_SEPARATION_M)
        {
            self.status = format!(
                "point {k}/{} refused: {:.1} cm from point {}; move at least 2 cm away",
                self.want,
                d * 100.0,
                i + 1
            );
            return Collected::Refused;
        }
        self.pairs.push(PointPair {
            device: md,
            tracked: mt,
        });
        self.status = if self.done() {
            format!("all {} points recorded", self.want)
        } else {
            self.prompt()
        };
        Collected::Recorded(self.pairs.len())
    }

    /// One line for the user: what to do next, or why the last press was refused.
    pub fn status(&self) -> &str {
        &self.status
    }

    pub fn pairs(&self) -> &[PointPair] {
        &self.pairs
    }

    pub fn wanted(&self) -> usize {
        self.want
    }

    pub fn done(&self) -> bool {
        self.pairs.len() >= self.want
    }
}
