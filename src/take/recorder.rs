//! The recorder thread: drains the real-time loop's SPSC ring into a [`TakeWriter`].
//!
//! The split exists so the haptic thread's only cost of recording is one wait-free `push`
//! of a `Copy` record: file writes, compression and `fsync` (which can stall for
//! milliseconds) happen here. If this thread falls behind, the ring fills and the producer's
//! `push` fails, which the loop counts as dropped frames; it never waits.

use super::format::{TakeOptions, TakeStats, TakeWriter};
use super::{TakeError, TakeHeader};
use crate::record::TickRecord;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::Duration;

/// What a finished recording wrote.
pub type RecorderStats = TakeStats;

/// How long the thread sleeps when the ring is empty: at 1500 Hz a ring of a few thousand
/// records covers over a second, so 1 ms of latency costs nothing and keeps the core idle.
const IDLE_SLEEP: Duration = Duration::from_millis(1);

/// A running recording. Dropping it without [`Recorder::stop`] detaches the thread, which
/// keeps writing until the producer is dropped and then finishes the take.
pub struct Recorder {
    stop: Arc<AtomicBool>,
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
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("graspxr-recorder".into())
            .spawn(move || drain(writer, consumer, &flag))
            .map_err(|source| TakeError::Write {
                path: path.clone(),
                source,
            })?;
        Ok(Recorder { stop, thread, path })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Drains what is still in the ring, writes the end marker and returns the totals.
    pub fn stop(self) -> Result<RecorderStats, TakeError> {
        self.stop.store(true, Ordering::Release);
        self.thread
            .join()
            .map_err(|_| TakeError::RecorderPanicked { path: self.path })?
    }
}

fn drain(
    mut writer: TakeWriter,
    mut consumer: rtrb::Consumer<TickRecord>,
    stop: &AtomicBool,
) -> Result<TakeStats, TakeError> {
    loop {
        // Read the flag before draining: whatever was pushed before `stop` is then seen.
        let stopping = stop.load(Ordering::Acquire) || consumer.is_abandoned();
        let mut drained = false;
        while let Ok(record) = consumer.pop() {
            writer.append(&record)?;
            drained = true;
        }
        if stopping {
            return writer.finish();
        }
        if !drained {
            std::thread::sleep(IDLE_SLEEP);
        }
    }
}
