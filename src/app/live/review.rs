//! Review of recorded takes: take A shown in place of the live loop, scrubbed and played;
//! and take B compared with it in lockstep (the same time since each one's start).
//!
//! Takes are read on the file thread ([`super::files`]); while one is on its way, the panel
//! actions that act on the review (seek, play, compare, …) wait in a queue and run, in
//! order, once it has arrived, so a batch like "open, then seek to the middle" means what
//! it did when opening was synchronous.

use super::files::{FileError, TakeRole};
use crate::record::TickRecord;
use crate::take::TakeHeader;
use crate::take::format::Take;
use crate::ui::{CompareView, ReplayState, UiAction, UiModel};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};

/// Why a take cannot be reviewed or compared. One line each, naming the take.
#[derive(Debug, thiserror::Error)]
pub enum ReviewError {
    #[error("{}: the take has no frames", path.display())]
    Empty { path: PathBuf },
    #[error("open a take for review first, then compare another with it")]
    NothingReviewed,
    #[error("no such take (number {0} of the list); pick one the take list shows")]
    NoSuchTake(usize),
    #[error(
        "{}: take B is scene `{}` with a {}-finger `{}` hand, take A scene `{}` with a {}-finger `{}` hand; compare takes of the same scene and hand",
        path.display(), b.scene, b.fingers, b.hand, a.scene, a.fingers, a.hand
    )]
    SceneOrHand {
        path: PathBuf,
        a: Box<TakeKind>,
        b: Box<TakeKind>,
    },
    #[error("{}: take B's objects {b:?} differ from take A's {a:?}", path.display())]
    Objects {
        path: PathBuf,
        a: Vec<String>,
        b: Vec<String>,
    },
    #[error(transparent)]
    File(#[from] FileError),
}

/// What must match for two takes to be compared.
#[derive(Debug)]
pub struct TakeKind {
    pub scene: String,
    pub hand: String,
    pub fingers: usize,
}

impl TakeKind {
    fn of(h: &TakeHeader) -> Box<Self> {
        Box::new(Self {
            scene: h.scene.clone(),
            hand: h.hand.clone(),
            fingers: h.fingers,
        })
    }
}

/// A take opened for review (A), or compared with it (B), and the frame shown.
pub struct Reviewed {
    take: Take,
    index: usize,
}

impl Reviewed {
    pub fn new(take: Take, path: &Path) -> Result<Self, ReviewError> {
        if take.frames.is_empty() {
            return Err(ReviewError::Empty {
                path: path.to_path_buf(),
            });
        }
        Ok(Self { take, index: 0 })
    }

    pub fn header(&self) -> &TakeHeader {
        &self.take.header
    }

    pub fn duration_s(&self) -> f64 {
        match (self.take.frames.first(), self.take.frames.last()) {
            (Some(a), Some(b)) => b.time_s - a.time_s,
            _ => 0.0,
        }
    }

    /// Moves to the frame `position_s` after the take's first (its last, past the end).
    pub fn seek(&mut self, position_s: f64) {
        let t0 = self.take.frames.first().map_or(0.0, |f| f.time_s);
        let target = t0 + position_s;
        self.index = self
            .take
            .frames
            .partition_point(|f| f.time_s < target)
            .min(self.take.frames.len().saturating_sub(1));
    }

    pub fn record(&self) -> Option<&TickRecord> {
        self.take.frames.get(self.index)
    }
}

/// Whether `action` acts on the review (and so must wait for a take being opened).
pub fn is_review_action(action: &UiAction) -> bool {
    matches!(
        action,
        UiAction::OpenTake(_)
            | UiAction::CompareTake(_)
            | UiAction::StopCompare
            | UiAction::PlayPause
            | UiAction::Seek(_)
    )
}

fn file_name(path: &Path) -> String {
    path.file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| path.display().to_string())
}

/// Takes A and B, the open on its way, and the actions waiting for it.
#[derive(Default)]
pub struct Review {
    a: Option<Reviewed>,
    b: Option<Reviewed>,
    /// The open in flight: its role and ticket (answers with another ticket are stale).
    waiting: Option<(TakeRole, u64)>,
    tickets: u64,
    queued: VecDeque<UiAction>,
}

impl Review {
    /// Asks for a take to be opened as A or B; returns the ticket to send with the file job.
    pub fn request(&mut self, role: TakeRole) -> Result<u64, ReviewError> {
        if role == TakeRole::Compare && self.a.is_none() {
            return Err(ReviewError::NothingReviewed);
        }
        self.tickets += 1;
        self.waiting = Some((role, self.tickets));
        Ok(self.tickets)
    }

    /// A take is being opened: review actions must wait ([`Self::queue`]).
    pub fn waiting(&self) -> bool {
        self.waiting.is_some()
    }

    pub fn queue(&mut self, action: UiAction) {
        self.queued.push_back(action);
    }

    /// The next action that waited for an open, once none is in flight.
    pub fn next_queued(&mut self) -> Option<UiAction> {
        if self.waiting() {
            return None;
        }
        self.queued.pop_front()
    }

    /// The file thread's answer to [`Self::request`]: installs A or B (stale answers are
    /// ignored, `Ok(false)`), updating the panel's replay state.
    pub fn opened(
        &mut self,
        role: TakeRole,
        ticket: u64,
        path: &Path,
        take: Result<Box<Take>, FileError>,
        model: &mut UiModel,
    ) -> Result<bool, ReviewError> {
        if self.waiting != Some((role, ticket)) {
            return Ok(false);
        }
        self.waiting = None;
        let reviewed = Reviewed::new(*take?, path)?;
        match role {
            TakeRole::Review => self.install_a(reviewed, path, model),
            TakeRole::Compare => self.install_b(reviewed, path, model)?,
        }
        Ok(true)
    }

    fn install_a(&mut self, a: Reviewed, path: &Path, model: &mut UiModel) {
        model.replay = Some(ReplayState {
            duration_s: a.duration_s(),
            position_s: 0.0,
            playing: false,
        });
        // A new take A ends a comparison with the old one.
        self.b = None;
        model.compare = None;
        model.reviewed = Some(file_name(path));
        self.a = Some(a);
    }

    fn install_b(
        &mut self,
        mut b: Reviewed,
        path: &Path,
        model: &mut UiModel,
    ) -> Result<(), ReviewError> {
        let a = self.a.as_ref().ok_or(ReviewError::NothingReviewed)?;
        let (ha, hb) = (a.header(), b.header());
        if ha.scene != hb.scene || ha.hand != hb.hand || ha.fingers != hb.fingers {
            return Err(ReviewError::SceneOrHand {
                path: path.to_path_buf(),
                a: TakeKind::of(ha),
                b: TakeKind::of(hb),
            });
        }
        let names =
            |h: &TakeHeader| -> Vec<String> { h.objects.iter().map(|o| o.name.clone()).collect() };
        if names(ha) != names(hb) {
            return Err(ReviewError::Objects {
                path: path.to_path_buf(),
                a: names(ha),
                b: names(hb),
            });
        }
        let duration = a.duration_s().max(b.duration_s());
        if let Some(r) = &mut model.replay {
            r.duration_s = duration;
            b.seek(r.position_s);
        }
        model.compare = Some(CompareView {
            name: file_name(path),
            ..CompareView::default()
        });
        self.b = Some(b);
        Ok(())
    }

    pub fn stop_compare(&mut self, model: &mut UiModel) {
        self.b = None;
        model.compare = None;
        if let (Some(a), Some(r)) = (&self.a, &mut model.replay) {
            r.duration_s = a.duration_s();
            r.position_s = r.position_s.min(r.duration_s);
            if r.position_s >= r.duration_s {
                r.playing = false;
            }
        }
    }

    pub fn play_pause(model: &mut UiModel) {
        if let Some(r) = &mut model.replay {
            if r.position_s >= r.duration_s {
                r.position_s = 0.0;
            }
            r.playing = !r.playing;
        }
    }

    pub fn seek(model: &mut UiModel, t: f64) {
        if let Some(r) = &mut model.replay {
            r.position_s = t.clamp(0.0, r.duration_s);
        }
    }

    /// Once per displayed frame: plays on by `dt` and shows A and B at the same time since
    /// each one's start.
    pub fn advance(&mut self, dt: f64, model: &mut UiModel) {
        if let Some(a) = &mut self.a
            && let Some(r) = &mut model.replay
        {
            if r.playing && dt.is_finite() && dt > 0.0 {
                r.position_s = (r.position_s + dt).min(r.duration_s);
                if r.position_s >= r.duration_s {
                    r.playing = false;
                }
            }
            a.seek(r.position_s);
            if let Some(b) = &mut self.b {
                b.seek(r.position_s);
            }
        }
    }

    /// Leaves review: drops A, B, an open on its way and the actions waiting for it.
    pub fn close(&mut self, model: &mut UiModel) {
        self.a = None;
        self.b = None;
        self.waiting = None;
        self.queued.clear();
        model.replay = None;
        model.reviewed = None;
        model.compare = None;
    }

    pub fn reviewing(&self) -> bool {
        self.a.is_some()
    }

    /// Take A's shown frame, while reviewing.
    pub fn record(&self) -> Option<&TickRecord> {
        self.a.as_ref().and_then(Reviewed::record)
    }

    /// Take B's shown frame, while comparing.
    pub fn compare_record(&self) -> Option<&TickRecord> {
        self.b.as_ref().and_then(Reviewed::record)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::live::test_support::{prior, record};
    use crate::grasp::shape::Morphology;

    /// A take of `n` frames at 1 kHz starting at `t0`, of scene `scene`.
    fn take(scene: &str, n: u64, t0: f64) -> Box<Take> {
        let mut header = TakeHeader::new(scene, "tripod", 3, 1000.0);
        header.objects = Vec::new();
        let frames = (0..n)
            .map(|k| {
                let mut r = record(k);
                r.time_s = t0 + k as f64 * 1e-3;
                r
            })
            .collect();
        Box::new(Take {
            header,
            frames,
            truncated: false,
        })
    }

    fn model() -> UiModel {
        UiModel::new(Morphology::Tripod, prior())
    }

    #[test]
    fn review_seeks_plays_and_compares_in_lockstep() {
        let mut review = Review::default();
        let mut m = model();
        // Compare needs A.
        assert!(matches!(
            review.request(TakeRole::Compare),
            Err(ReviewError::NothingReviewed)
        ));
        let t = review.request(TakeRole::Review).unwrap();
        assert!(review.waiting());
        // Actions that arrive meanwhile wait.
        review.queue(UiAction::Seek(0.25));
        assert!(review.next_queued().is_none());
        let a = Path::new("a.gxtake");
        assert!(
            review
                .opened(TakeRole::Review, t, a, Ok(take("s", 501, 10.0)), &mut m)
                .unwrap()
        );
        assert_eq!(m.reviewed.as_deref(), Some("a.gxtake"));
        assert!((m.replay.unwrap().duration_s - 0.5).abs() < 1e-9);
        let Some(UiAction::Seek(s)) = review.next_queued() else {
            panic!("the seek waited for the open")
        };
        Review::seek(&mut m, s);
        review.advance(0.0, &mut m);
        assert!((review.record().unwrap().time_s - 10.25).abs() < 1e-9);
        // B of 1 s: one scrubber as long as the longer take; both at 0.25 s since start.
        let t = review.request(TakeRole::Compare).unwrap();
        review
            .opened(
                TakeRole::Compare,
                t,
                Path::new("b.gxtake"),
                Ok(take("s", 1001, 50.0)),
                &mut m,
            )
            .unwrap();
        assert!((m.replay.unwrap().duration_s - 1.0).abs() < 1e-9);
        assert!((review.compare_record().unwrap().time_s - 50.25).abs() < 1e-9);
        // Play 0.5 s: A holds its last frame, B goes on.
        Review::play_pause(&mut m);
        review.advance(0.5, &mut m);
        assert!((review.record().unwrap().time_s - 10.5).abs() < 1e-9);
        assert!((review.compare_record().unwrap().time_s - 50.75).abs() < 1e-9);
        // Stop comparing: A's own duration, the position clamped to it.
        review.stop_compare(&mut m);
        let r = m.replay.unwrap();
        assert!((r.duration_s - 0.5).abs() < 1e-9 && r.position_s <= 0.5 && !r.playing);
        review.close(&mut m);
        assert!(!review.reviewing() && m.replay.is_none());
    }

    #[test]
    fn bad_and_stale_takes() {
        let mut review = Review::default();
        let mut m = model();
        let t = review.request(TakeRole::Review).unwrap();
        let e = review
            .opened(
                TakeRole::Review,
                t,
                Path::new("empty.gxtake"),
                Ok(take("s", 0, 0.0)),
                &mut m,
            )
            .unwrap_err()
            .to_string();
        assert!(e.contains("empty.gxtake") && e.contains("no frames"), "{e}");
        let t = review.request(TakeRole::Review).unwrap();
        review
            .opened(
                TakeRole::Review,
                t,
                Path::new("a"),
                Ok(take("s", 10, 0.0)),
                &mut m,
            )
            .unwrap();
        // B of another scene is refused, A stays alone.
        let t = review.request(TakeRole::Compare).unwrap();
        let e = review
            .opened(
                TakeRole::Compare,
                t,
                Path::new("other.gxtake"),
                Ok(take("elsewhere", 10, 0.0)),
                &mut m,
            )
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("same scene and hand") && !e.contains('\n'),
            "{e}"
        );
        assert!(review.compare_record().is_none() && m.compare.is_none());
        // An answer to an open that was closed meanwhile is ignored.
        let t = review.request(TakeRole::Review).unwrap();
        review.close(&mut m);
        let shown = review
            .opened(
                TakeRole::Review,
                t,
                Path::new("late"),
                Ok(take("s", 10, 0.0)),
                &mut m,
            )
            .unwrap();
        assert!(!shown && !review.reviewing());
    }
}
