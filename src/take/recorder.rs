//! The recorder thread: drains the real-time loop's SPSC ring into a [`TakeWriter`].
//!
//! The split exists so the haptic thread's only cost of recording is one wait-free `push`
//! of a `Copy` record: file writes, compression and `fsync` (which can stall for
//! milliseconds) happen here. If this thread falls behind, the ring fills and the producer's
//! `push` fails, which the loop counts as dropped frames; it never waits.
//!
//! One thread body serves two owners. [`Recorder`] records one take from spawn to
//! [`Recorder::stop`] (`demo`, the take tests). [`SessionRecorder`] keeps draining the ring
//! for a whole live session and writes to a take only between [`SessionRecorder::begin`]
//! and [`SessionRecorder::end`], so starting and stopping a take never touches the loop and
//! the ring never fills between takes. Either way the process has one recorder thread per
//! loop, and all its file I/O (creating the take included) happens on it.

use super::format::{TakeOptions, TakeStats, TakeWriter};
use super::{TakeError, TakeHeader};
use crate::record::TickRecord;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// What a finished recording wrote.
pub type RecorderStats = TakeStats;

/// How long the thread sleeps when the ring is empty: at 1500 Hz a ring of a few thousand
/// records covers over a second, so 1 ms of latency costs nothing and keeps the core idle.
const IDLE_SLEEP: Duration = Duration::from_millis(1);

/// Creates the next take on the recorder thread (so choosing a file name and creating it,
/// which can block on a slow disk, never runs on the caller's frame thread).
pub type TakeOpener = Box<dyn FnOnce() -> Result<TakeWriter, TakeError> + Send>;

/// What the recorder thread tells a [`SessionRecorder`]'s owner.
#[derive(Debug)]
pub enum RecorderEvent {
    /// A take opened by [`SessionRecorder::begin`] is being written.
    Started { path: PathBuf },
    /// [`SessionRecorder::begin`]'s opener failed; nothing is being written.
    StartFailed(TakeError),
    /// A take was finished (by [`SessionRecorder::end`], a new `begin`, or shutdown).
    Finished { path: PathBuf, stats: TakeStats },
    /// Writing a take failed; it holds every chunk written before the failure.
    Failed(TakeError),
    /// [`SessionRecorder::end`] found no take open (its `begin` had failed).
    NotRecording,
}

enum Ctl {
    Begin(TakeOpener),
    /// Write what is buffered of the open take now ([`TakeWriter::flush`]).
    Flush,
    End,
    Quit,
}

/// A running recording. Dropping it without [`Recorder::stop`] detaches the thread, which
/// keeps writing until the producer is dropped and then finishes the take.
pub struct Recorder {
    ctl: mpsc::Sender<Ctl>,
    thread: JoinHandle<Result<TakeStats, TakeError>>,
    path: PathBuf,
}

impl Recorder {
    /// Creates the take (so a bad path fails here, not later on the thread) and starts draining.
    pub fn spawn(
        path: impl AsRef<Path>,
        header: &TakeHeader,
        consumer: rtrb::Consumer<TickRecord>,
    ) -> Result<Recorder, TakeError> {
        Self::spawn_with(path, header, consumer, TakeOptions::default())
    }

    pub fn spawn_with(
        path: impl AsRef<Path>,
        header: &TakeHeader,
        consumer: rtrb::Consumer<TickRecord>,
        options: TakeOptions,
    ) -> Result<Recorder, TakeError> {
        let path = path.as_ref().to_path_buf();
        let writer = TakeWriter::create_with(&path, header, options)?;
        let (ctl, rx) = mpsc::channel();
        // Events go nowhere: the one-shot owner learns everything from `stop`.
        let (events, _) = mpsc::channel();
        let drain = Drain {
            consumer,
            ctl: rx,
            events,
            take: Some(OpenTake {
                path: path.clone(),
                writer,
                failed: None,
            }),
            one_shot: true,
        };
        let thread = spawn_thread(drain, &path)?;
        Ok(Recorder { ctl, thread, path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Drains what is still in the ring, writes the end marker and returns the totals.
    pub fn stop(self) -> Result<RecorderStats, TakeError> {
        // The thread may have ended already (a write failed); join reports why.
        let _ = self.ctl.send(Ctl::End);
        self.thread
            .join()
            .map_err(|_| TakeError::RecorderPanicked { path: self.path })?
    }
}

/// Asks a [`SessionRecorder`] to put its open take's buffered frames on disk, from any
/// thread (the arms' fault watcher).
#[derive(Clone, Debug)]
pub struct TakeFlusher(mpsc::Sender<Ctl>);

impl TakeFlusher {
    /// `false` when the recorder thread has ended.
    pub fn flush(&self) -> bool {
        self.0.send(Ctl::Flush).is_ok()
    }
}

/// The recorder thread of a live session: drains the ring for as long as the session runs
/// and writes the records that arrive between [`Self::begin`] and [`Self::end`] to a take.
/// Results arrive as [`RecorderEvent`]s ([`Self::try_event`], [`Self::wait_event`]).
pub struct SessionRecorder {
    ctl: mpsc::Sender<Ctl>,
    events: mpsc::Receiver<RecorderEvent>,
    thread: Option<JoinHandle<Result<TakeStats, TakeError>>>,
}

impl SessionRecorder {
    /// Starts draining `consumer` (records are dropped until a take begins).
    pub fn spawn(consumer: rtrb::Consumer<TickRecord>) -> Result<Self, TakeError> {
        let (ctl, rx) = mpsc::channel();
        let (events, events_rx) = mpsc::channel();
        let drain = Drain {
            consumer,
            ctl: rx,
            events,
            take: None,
            one_shot: false,
        };
        let thread = spawn_thread(drain, Path::new("session recorder"))?;
        Ok(Self {
            ctl,
            events: events_rx,
            thread: Some(thread),
        })
    }

    /// Opens a take with `opener` on the recorder thread (finishing one still open) and
    /// writes every record drained after it. Answered by `Started` or `StartFailed`.
    pub fn begin(&self, opener: TakeOpener) -> Result<(), TakeError> {
        self.ctl.send(Ctl::Begin(opener)).map_err(|_| self.lost())
    }

    /// Finishes the open take after draining what the ring holds now. Answered by
    /// `Finished`, `Failed`, or `NotRecording` when no take is open: every `begin` and
    /// every `end` gets exactly one answer.
    pub fn end(&self) -> Result<(), TakeError> {
        self.ctl.send(Ctl::End).map_err(|_| self.lost())
    }

    /// Writes the open take's buffered frames, drained up to now, to disk without ending
    /// it (a fault: the frames up to it then survive a crash). Not answered; a failure
    /// shows at the take's end, like any write failure.
    pub fn flush(&self) -> Result<(), TakeError> {
        self.ctl.send(Ctl::Flush).map_err(|_| self.lost())
    }

    /// A handle that asks for [`Self::flush`] from another thread (nothing when no take is
    /// open then).
    pub fn flusher(&self) -> TakeFlusher {
        TakeFlusher(self.ctl.clone())
    }

    /// The next event, if one has arrived.
    pub fn try_event(&self) -> Option<RecorderEvent> {
        self.events.try_recv().ok()
    }

    /// Waits up to `timeout` for the next event (teardown, tests).
    pub fn wait_event(&self, timeout: Duration) -> Option<RecorderEvent> {
        self.events.recv_timeout(timeout).ok()
    }

    fn lost(&self) -> TakeError {
        TakeError::RecorderStopped
    }
}

impl Drop for SessionRecorder {
    /// Finishes an open take and ends the thread.
    fn drop(&mut self) {
        let _ = self.ctl.send(Ctl::Quit);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

fn spawn_thread(
    drain: Drain,
    path: &Path,
) -> Result<JoinHandle<Result<TakeStats, TakeError>>, TakeError> {
    std::thread::Builder::new()
        .name("graspxr-recorder".into())
        .spawn(move || drain.run())
        .map_err(|source| TakeError::Write {
            path: path.to_path_buf(),
            source,
        })
}

struct OpenTake {
    path: PathBuf,
    writer: TakeWriter,
    /// A failed append: later records are dropped, the error is reported at the end.
    failed: Option<TakeError>,
}

struct Drain {
    consumer: rtrb::Consumer<TickRecord>,
    ctl: mpsc::Receiver<Ctl>,
    events: mpsc::Sender<RecorderEvent>,
    take: Option<OpenTake>,
    /// [`Recorder`]: the thread returns at the first end or write error, and a dropped owner
    /// does not end it (it runs until the producer is gone).
    one_shot: bool,
}

impl Drain {
    fn run(mut self) -> Result<TakeStats, TakeError> {
        let mut detached = false;
        loop {
            // Read the control and the producer's state before draining: whatever was pushed
            // before `end` (or before the producer went away) is then written.
            let ctl = if detached {
                None
            } else {
                match self.ctl.try_recv() {
                    Ok(c) => Some(c),
                    Err(mpsc::TryRecvError::Empty) => None,
                    Err(mpsc::TryRecvError::Disconnected) if self.one_shot => {
                        detached = true;
                        None
                    }
                    Err(mpsc::TryRecvError::Disconnected) => Some(Ctl::Quit),
                }
            };
            let abandoned = self.consumer.is_abandoned();
            let mut drained = false;
            while let Ok(record) = self.consumer.pop() {
                drained = true;
                if let Some(t) = &mut self.take
                    && t.failed.is_none()
                    && let Err(e) = t.writer.append(&record)
                {
                    if self.one_shot {
                        return Err(e);
                    }
                    t.failed = Some(e);
                }
            }
            match ctl {
                Some(Ctl::Begin(opener)) => {
                    self.finish_take();
                    let event = match opener() {
                        Ok(writer) => {
                            let path = writer.path().to_path_buf();
                            self.take = Some(OpenTake {
                                path: path.clone(),
                                writer,
                                failed: None,
                            });
                            RecorderEvent::Started { path }
                        }
                        Err(e) => RecorderEvent::StartFailed(e),
                    };
                    let _ = self.events.send(event);
                }
                Some(Ctl::Flush) => {
                    if let Some(t) = &mut self.take
                        && t.failed.is_none()
                        && let Err(e) = t.writer.flush()
                    {
                        t.failed = Some(e);
                    }
                }
                Some(Ctl::End) => {
                    let done = self.finish_take();
                    if self.one_shot {
                        return done.unwrap_or_else(|| Ok(TakeStats::default()));
                    }
                    if done.is_none() {
                        let _ = self.events.send(RecorderEvent::NotRecording);
                    }
                }
                Some(Ctl::Quit) => {
                    let done = self.finish_take();
                    return done.unwrap_or_else(|| Ok(TakeStats::default()));
                }
                None => {}
            }
            if abandoned {
                let done = self.finish_take();
                return done.unwrap_or_else(|| Ok(TakeStats::default()));
            }
            if !drained {
                std::thread::sleep(IDLE_SLEEP);
            }
        }
    }

    /// Finishes the open take and returns its result (`None`: none was open). A session's
    /// owner is told by an event instead (the result returned is then a copy of the stats).
    fn finish_take(&mut self) -> Option<Result<TakeStats, TakeError>> {
        let t = self.take.take()?;
        let result = match t.failed {
            Some(e) => {
                // Close what was written; the take stays readable up to the failure.
                let _ = t.writer.finish();
                Err(e)
            }
            None => t.writer.finish(),
        };
        if self.one_shot {
            return Some(result);
        }
        let (event, back) = match result {
            Ok(stats) => (
                RecorderEvent::Finished {
                    path: t.path,
                    stats,
                },
                Ok(stats),
            ),
            Err(e) => (RecorderEvent::Failed(e), Ok(TakeStats::default())),
        };
        let _ = self.events.send(event);
        Some(back)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::take::Take;

    fn header() -> TakeHeader {
        TakeHeader::new("unit", "tripod", 3, 1000.0)
    }

    fn dir(tag: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("graspxr-rec-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn record(tick: u64) -> TickRecord {
        use crate::grasp::pipeline::PipelineOutput;
        use crate::grasp::{FingerShape, HandShape};
        let shape = HandShape::from_fingers(&[FingerShape::default(); 3]).unwrap();
        TickRecord {
            tick,
            time_s: tick as f64 * 1e-3,
            phase: 0,
            input: crate::grasp::grasper::FingertipInput {
                thumb: glam::DVec3::X,
                index: glam::DVec3::Y,
                index_dir: None,
            },
            output: PipelineOutput::empty(shape),
            applied_forces: [glam::DVec3::ZERO; 2],
            object_count: 0,
            objects: [crate::math::Pose::IDENTITY; crate::record::MAX_OBJECTS],
        }
    }

    fn wait(rec: &SessionRecorder) -> RecorderEvent {
        rec.wait_event(Duration::from_secs(20))
            .expect("the recorder answers within 20 s")
    }

    #[test]
    fn a_session_recorder_writes_only_between_begin_and_end() {
        let d = dir("session");
        let (mut tx, rx) = rtrb::RingBuffer::new(4096);
        let rec = SessionRecorder::spawn(rx).unwrap();
        // Before a take: drained and dropped.
        for t in 0..50 {
            tx.push(record(t)).unwrap();
        }
        let path = d.join("a.gxtake");
        let p = path.clone();
        rec.begin(Box::new(move || TakeWriter::create(&p, &header())))
            .unwrap();
        match wait(&rec) {
            RecorderEvent::Started { path: got } => assert_eq!(got, path),
            other => panic!("{other:?}"),
        }
        for t in 50..250 {
            tx.push(record(t)).unwrap();
        }
        rec.end().unwrap();
        let stats = match wait(&rec) {
            RecorderEvent::Finished { path: got, stats } => {
                assert_eq!(got, path);
                stats
            }
            other => panic!("{other:?}"),
        };
        // Exactly the records pushed after the take started and before `end`: the 50
        // pushed before `begin` were drained and dropped when it was read.
        let take = Take::open(&path).unwrap();
        assert_eq!(stats.frames, 200);
        assert_eq!(take.frames.len(), 200);
        assert_eq!(take.frames[0].tick, 50);
        assert_eq!(take.frames.last().unwrap().tick, 249);
        assert!(take.frames.windows(2).all(|w| w[1].tick == w[0].tick + 1));
        // A bad opener is an event, and the thread goes on.
        rec.begin(Box::new(|| {
            Err(TakeError::Exists {
                path: "taken".into(),
            })
        }))
        .unwrap();
        assert!(matches!(wait(&rec), RecorderEvent::StartFailed(_)));
        rec.end().unwrap();
        assert!(matches!(wait(&rec), RecorderEvent::NotRecording));
        drop(rec);
        let _ = std::fs::remove_dir_all(&d);
    }
}
