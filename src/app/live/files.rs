//! File I/O off the frame thread: opening takes for review, listing the takes folder, and
//! saving and loading shaping-sample files all run on one worker thread. The frame thread
//! queues a [`FileJob`] and polls [`FileWorker::try_result`] once per frame, so a slow or
//! network disk never stalls the display (or the headset's frame timing).
//!
//! Jobs run in the order queued; dropping the worker finishes the queue (a save asked for
//! just before quitting still happens) and joins the thread.

use crate::grasp::adapt::{AdaptError, SampleSet};
use crate::take::TakeError;
use crate::take::format::Take;
use std::path::{Path, PathBuf};
use std::sync::mpsc;
use std::thread::JoinHandle;
use std::time::Duration;

/// Which review slot an opened take is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TakeRole {
    /// Take A, reviewed.
    Review,
    /// Take B, compared with A.
    Compare,
}

/// Why a file job failed. One line each, naming the file.
#[derive(Debug, thiserror::Error)]
pub enum FileError {
    #[error("{}: {source}", path.display())]
    Take {
        path: PathBuf,
        #[source]
        source: TakeError,
    },
    #[error(transparent)]
    Samples(#[from] AdaptError),
    #[error("the file thread has stopped; restart the session to save or open files")]
    WorkerStopped,
}

pub enum FileJob {
    /// Lists `*.gxtake` in `dir`, sorted (a missing folder lists nothing).
    ListTakes {
        dir: PathBuf,
    },
    /// Reads a whole take; `ticket` comes back with it so a stale answer can be told apart.
    OpenTake {
        path: PathBuf,
        role: TakeRole,
        ticket: u64,
    },
    SaveSamples {
        path: PathBuf,
        set: Box<SampleSet>,
    },
    LoadSamples {
        object: usize,
        path: PathBuf,
    },
}

pub enum FileResult {
    Takes(Vec<PathBuf>),
    Opened {
        path: PathBuf,
        role: TakeRole,
        ticket: u64,
        take: Result<Box<Take>, FileError>,
    },
    Saved {
        path: PathBuf,
        result: Result<(), FileError>,
    },
    Loaded {
        object: usize,
        path: PathBuf,
        set: Result<Box<SampleSet>, FileError>,
    },
}

pub struct FileWorker {
    jobs: Option<mpsc::Sender<FileJob>>,
    results: mpsc::Receiver<FileResult>,
    thread: Option<JoinHandle<()>>,
    /// Jobs queued whose result has not been taken yet.
    in_flight: usize,
}

impl FileWorker {
    pub fn spawn() -> Result<Self, FileError> {
        let (jobs, rx) = mpsc::channel::<FileJob>();
        let (tx, results) = mpsc::channel();
        let thread = std::thread::Builder::new()
            .name("graspxr-files".into())
            .spawn(move || {
                // Ends when the worker is dropped and the queue is empty.
                for job in rx {
                    if tx.send(run(job)).is_err() {
                        return;
                    }
                }
            })
            .map_err(|_| FileError::WorkerStopped)?;
        Ok(Self {
            jobs: Some(jobs),
            results,
            thread: Some(thread),
            in_flight: 0,
        })
    }

    pub fn submit(&mut self, job: FileJob) -> Result<(), FileError> {
        let jobs = self.jobs.as_ref().ok_or(FileError::WorkerStopped)?;
        jobs.send(job).map_err(|_| FileError::WorkerStopped)?;
        self.in_flight += 1;
        Ok(())
    }

    /// The next finished job, if any (never blocks).
    pub fn try_result(&mut self) -> Option<FileResult> {
        let r = self.results.try_recv().ok()?;
        self.in_flight -= 1;
        Some(r)
    }

    /// Waits up to `timeout` for the next finished job (teardown, tests).
    pub fn wait_result(&mut self, timeout: Duration) -> Option<FileResult> {
        let r = self.results.recv_timeout(timeout).ok()?;
        self.in_flight -= 1;
        Some(r)
    }

    /// Jobs queued whose results have not been taken.
    pub fn in_flight(&self) -> usize {
        self.in_flight
    }
}

impl Drop for FileWorker {
    fn drop(&mut self) {
        self.jobs = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// The takes in `dir`, sorted by name.
pub fn list_takes(dir: &Path) -> Vec<PathBuf> {
    let mut takes: Vec<PathBuf> = std::fs::read_dir(dir)
        .map(|d| {
            d.filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "gxtake"))
                .collect()
        })
        .unwrap_or_default();
    takes.sort();
    takes
}

fn run(job: FileJob) -> FileResult {
    match job {
        FileJob::ListTakes { dir } => FileResult::Takes(list_takes(&dir)),
        FileJob::OpenTake { path, role, ticket } => {
            let take = Take::open(&path)
                .map(Box::new)
                .map_err(|source| FileError::Take {
                    path: path.clone(),
                    source,
                });
            FileResult::Opened {
                path,
                role,
                ticket,
                take,
            }
        }
        FileJob::SaveSamples { path, set } => {
            let result = set.save(&path).map_err(FileError::from);
            FileResult::Saved { path, result }
        }
        FileJob::LoadSamples { object, path } => {
            let set = SampleSet::load(&path)
                .map(Box::new)
                .map_err(FileError::from);
            FileResult::Loaded { object, path, set }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::adapt::Hyper;
    use crate::grasp::{FingerShape, HandShape};

    fn wait(w: &mut FileWorker) -> FileResult {
        w.wait_result(Duration::from_secs(20))
            .expect("the file thread answers within 20 s")
    }

    #[test]
    fn saves_loads_lists_and_opens_on_the_worker() {
        let dir = std::env::temp_dir().join(format!("graspxr-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let mut w = FileWorker::spawn().unwrap();
        let prior = HandShape::from_fingers(&[FingerShape::default(); 3]).unwrap();
        let set = SampleSet::new("block", "tripod", prior, Hyper::default());
        let path = dir.join("samples.json");
        w.submit(FileJob::SaveSamples {
            path: path.clone(),
            set: Box::new(set.clone()),
        })
        .unwrap();
        w.submit(FileJob::LoadSamples {
            object: 4,
            path: path.clone(),
        })
        .unwrap();
        assert_eq!(w.in_flight(), 2);
        // In order: the save, then the load that reads what it wrote.
        match wait(&mut w) {
            FileResult::Saved { result, .. } => result.unwrap(),
            _ => panic!("expected the save first"),
        }
        match wait(&mut w) {
            FileResult::Loaded {
                object, set: got, ..
            } => {
                assert_eq!(object, 4);
                assert_eq!(*got.unwrap(), set);
            }
            _ => panic!("expected the load"),
        }
        assert_eq!(w.in_flight(), 0);
        // A take that is not one: an error naming the file.
        std::fs::write(dir.join("b.gxtake"), b"nope").unwrap();
        std::fs::write(dir.join("a.gxtake"), b"nope").unwrap();
        w.submit(FileJob::ListTakes { dir: dir.clone() }).unwrap();
        match wait(&mut w) {
            FileResult::Takes(t) => assert_eq!(t, [dir.join("a.gxtake"), dir.join("b.gxtake")]),
            _ => panic!("expected the listing"),
        }
        w.submit(FileJob::OpenTake {
            path: dir.join("b.gxtake"),
            role: TakeRole::Compare,
            ticket: 9,
        })
        .unwrap();
        match wait(&mut w) {
            FileResult::Opened {
                role, ticket, take, ..
            } => {
                assert_eq!((role, ticket), (TakeRole::Compare, 9));
                let e = take.expect_err("not a take").to_string();
                assert!(e.contains("b.gxtake") && !e.contains('\n'), "{e}");
            }
            _ => panic!("expected the open"),
        }
        // Dropping the worker finishes what was queued.
        let late = dir.join("late.json");
        w.submit(FileJob::SaveSamples {
            path: late.clone(),
            set: Box::new(set),
        })
        .unwrap();
        drop(w);
        assert!(late.exists());
        let _ = std::fs::remove_dir_all(&dir);
    }
}
