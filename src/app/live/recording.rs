//! Recording live takes through the process's one recorder thread
//! ([`crate::take::SessionRecorder`]): it drains the loop's record ring for the whole
//! session and writes a take between start and stop. Choosing the next free
//! `live-NNN.gxtake` name and creating the file happen on that thread too, so pressing
//! record never blocks the frame thread on the disk.

use crate::take::format::TakeWriter;
use crate::take::{RecorderEvent, SessionRecorder, TakeError, TakeHeader};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::{Duration, Instant};

/// Why a take could not be started or finished. One line each, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    #[error(transparent)]
    Take(#[from] TakeError),
    #[error(
        "the recorder did not finish the take within {0:?}; the take holds every chunk written so far"
    )]
    Timeout(Duration),
}

/// What the recorder reported, for the session to act on.
#[derive(Debug, PartialEq)]
pub enum RecordingEvent {
    Started(PathBuf),
    /// A take was finished with `frames` records: the take list needs refreshing.
    Finished {
        path: PathBuf,
        frames: u64,
    },
}

pub struct Recording {
    recorder: SessionRecorder,
    dir: PathBuf,
    header: TakeHeader,
    /// The last take number tried, shared with the openers run on the recorder thread.
    counter: Arc<AtomicU32>,
    /// A take is open or being opened (as far as this side knows).
    open: bool,
    /// Answers the recorder still owes (one per begin and per end).
    owed: usize,
}

impl Recording {
    /// Starts the recorder thread on the loop's record ring; takes go to `dir`.
    pub fn spawn(
        records: rtrb::Consumer<crate::record::TickRecord>,
        dir: PathBuf,
        header: TakeHeader,
    ) -> Result<Self, RecordingError> {
        Ok(Self {
            recorder: SessionRecorder::spawn(records)?,
            dir,
            header,
            counter: Arc::new(AtomicU32::new(0)),
            open: false,
            owed: 0,
        })
    }

    /// Starts a new take `live-NNN.gxtake` (the first free number), finishing one still open.
    pub fn start(&mut self) -> Result<(), RecordingError> {
        if self.open {
            self.stop()?;
        }
        let dir = self.dir.clone();
        let header = self.header.clone();
        let counter = Arc::clone(&self.counter);
        self.recorder.begin(Box::new(move || {
            std::fs::create_dir_all(&dir).map_err(|source| TakeError::Write {
                path: dir.clone(),
                source,
            })?;
            loop {
                let n = counter.fetch_add(1, Ordering::Relaxed) + 1;
                let path = dir.join(format!("live-{n:03}.gxtake"));
                if !path.exists() {
                    return TakeWriter::create(&path, &header);
                }
            }
        }))?;
        self.open = true;
        self.owed += 1;
        Ok(())
    }

    /// Starts a take at `path` (a study trial's `takes/<trial>-a<attempt>.gxtake`,
    /// replacing a redone attempt's), finishing one still open.
    pub fn start_at(&mut self, path: PathBuf) -> Result<(), RecordingError> {
        if self.open {
            self.stop()?;
        }
        let header = self.header.clone();
        self.recorder.begin(Box::new(move || {
            if let Some(dir) = path.parent() {
                std::fs::create_dir_all(dir).map_err(|source| TakeError::Write {
                    path: dir.to_path_buf(),
                    source,
                })?;
            }
            if path.exists() {
                std::fs::remove_file(&path).map_err(|source| TakeError::Write {
                    path: path.clone(),
                    source,
                })?;
            }
            TakeWriter::create(&path, &header)
        }))?;
        self.open = true;
        self.owed += 1;
        Ok(())
    }

    /// Finishes the take being recorded (nothing when none is).
    pub fn stop(&mut self) -> Result<(), RecordingError> {
        if !self.open {
            return Ok(());
        }
        // A recorder thread that has ended (its loop let go of the ring, as a simulated
        // study attempt's does) finished its take and holds none open: say so once, and
        // never again at the session's stop.
        let ended = self.recorder.end();
        self.open = false;
        ended?;
        self.owed += 1;
        Ok(())
    }

    /// Puts what the open take has buffered on disk now, from another thread (the arms'
    /// fault watcher: after a fault, so a crash that follows loses nothing recorded before).
    pub fn flusher(&self) -> crate::take::TakeFlusher {
        self.recorder.flusher()
    }

    /// A take is being recorded (or opened), as far as this side knows.
    pub fn is_open(&self) -> bool {
        self.open
    }

    /// The recorder still owes an answer (a take is being opened or finished).
    pub fn busy(&self) -> bool {
        self.owed > 0
    }

    /// The next thing the recorder reported (never blocks).
    pub fn poll(&mut self) -> Option<Result<RecordingEvent, RecordingError>> {
        loop {
            let e = self.recorder.try_event()?;
            if let Some(r) = self.accept(e) {
                return Some(r);
            }
        }
    }

    fn accept(&mut self, e: RecorderEvent) -> Option<Result<RecordingEvent, RecordingError>> {
        self.owed = self.owed.saturating_sub(1);
        match e {
            RecorderEvent::Started { path } => Some(Ok(RecordingEvent::Started(path))),
            RecorderEvent::StartFailed(e) => {
                self.open = false;
                Some(Err(e.into()))
            }
            RecorderEvent::Finished { path, stats } => Some(Ok(RecordingEvent::Finished {
                path,
                frames: stats.frames,
            })),
            RecorderEvent::Failed(e) => Some(Err(e.into())),
            RecorderEvent::NotRecording => None,
        }
    }

    /// Stops recording and waits (up to `timeout`) for every answer owed: the take finished
    /// last, if one was.
    pub fn finish(&mut self, timeout: Duration) -> Result<Option<(PathBuf, u64)>, RecordingError> {
        self.stop()?;
        let until = Instant::now() + timeout;
        let mut last = None;
        while self.owed > 0 {
            let left = until.saturating_duration_since(Instant::now());
            let e = self
                .recorder
                .wait_event(left)
                .ok_or(RecordingError::Timeout(timeout))?;
            match self.accept(e) {
                Some(Ok(RecordingEvent::Finished { path, frames })) => last = Some((path, frames)),
                Some(Err(e)) => return Err(e),
                _ => {}
            }
        }
        Ok(last)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::live::test_support::record;
    use crate::take::format::Take;

    #[test]
    fn takes_recorded_through_the_recorder_thread_read_back() {
        let dir = std::env::temp_dir().join(format!("graspxr-recording-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let (mut tx, rx) = rtrb::RingBuffer::new(4096);
        let header = TakeHeader::new("unit", "tripod", 3, 1000.0);
        let mut rec = Recording::spawn(rx, dir.join("takes"), header.clone()).unwrap();
        // A take that already exists is skipped, never overwritten.
        std::fs::create_dir_all(dir.join("takes")).unwrap();
        std::fs::write(dir.join("takes/live-001.gxtake"), b"someone else's").unwrap();
        rec.start().unwrap();
        assert!(rec.busy());
        // The answer comes from the recorder thread; wait for it, generously.
        let started = match rec
            .recorder
            .wait_event(Duration::from_secs(20))
            .map(|e| rec.accept(e))
        {
            Some(Some(Ok(RecordingEvent::Started(p)))) => p,
            other => panic!("{other:?}"),
        };
        assert_eq!(started, dir.join("takes/live-002.gxtake"));
        for t in 0..300 {
            tx.push(record(t)).unwrap();
        }
        let (path, frames) = rec
            .finish(Duration::from_secs(20))
            .unwrap()
            .expect("a take finished");
        assert_eq!(path, started);
        assert_eq!(frames, 300);
        assert!(!rec.busy());
        let take = Take::open(&path).unwrap();
        assert_eq!(take.header.scene, header.scene);
        assert_eq!(take.frames.len(), 300);
        assert!(
            take.frames
                .iter()
                .enumerate()
                .all(|(k, f)| f.tick == k as u64)
        );
        // The next take takes the next number; stopping twice is harmless.
        rec.start().unwrap();
        rec.stop().unwrap();
        rec.stop().unwrap();
        let (path, _) = rec.finish(Duration::from_secs(20)).unwrap().unwrap();
        assert_eq!(path, dir.join("takes/live-003.gxtake"));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
