//! Showing a haptic arm's faults as they happen, on a thread of their own rather than once
//! per displayed frame: a headset or window that draws a frame every few seconds (the first
//! frames on a software rasteriser, a loaded machine) must not delay the message, or merge
//! two faults into the newest one, and the take must be put on disk at the fault, not at the
//! next frame. The forces never wait for this: the servo callback zeroed them already.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::device::arm::FaultWatch;
use crate::take::TakeFlusher;

/// How often the board is read: faults a few milliseconds apart still get a line each.
const POLL: Duration = Duration::from_millis(2);
/// The same fault on the same device is one line while it keeps recurring (an unplugged arm
/// faults every servo tick); after this long without it, it is a new fault and a new line.
const REPEAT_AFTER: Duration = Duration::from_secs(1);

/// The watcher thread: prints each new fault line to stderr once (a fault that persists,
/// such as an unplugged arm faulting every servo tick, is one line), asks the recorder to put
/// the open take on disk, and keeps the lines for the session to show.
pub struct ArmFaultWatcher {
    lines: Arc<Mutex<Vec<String>>>,
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl ArmFaultWatcher {
    pub fn spawn(mut watch: FaultWatch, flusher: TakeFlusher) -> std::io::Result<Self> {
        let lines = Arc::new(Mutex::new(Vec::new()));
        let stop = Arc::new(AtomicBool::new(false));
        let thread = std::thread::Builder::new()
            .name("graspxr-arm-faults".into())
            .spawn({
                let (lines, stop) = (lines.clone(), stop.clone());
                move || {
                    // Per device (the text before ": "): the last line shown and when the
                    // board last repeated it.
                    let mut last: Vec<(String, Instant)> = Vec::new();
                    loop {
                        // Read once more after the stop, so the last faults are shown.
                        let stopping = stop.load(Ordering::Acquire);
                        let mut shown = false;
                        let now = Instant::now();
                        for line in watch.new_faults() {
                            let device = line.split(": ").next().unwrap_or("");
                            let prev = last
                                .iter()
                                .position(|(l, _)| l.split(": ").next() == Some(device));
                            if let Some(k) = prev
                                && last[k].0 == line
                                && now - last[k].1 < REPEAT_AFTER
                            {
                                // The same fault, still going on.
                                last[k].1 = now;
                                continue;
                            }
                            eprintln!("graspxr run: {line}");
                            lines
                                .lock()
                                .unwrap_or_else(|e| e.into_inner())
                                .push(line.clone());
                            match prev {
                                Some(k) => last[k] = (line, now),
                                None => last.push((line, now)),
                            }
                            shown = true;
                        }
                        if shown {
                            flusher.flush();
                        }
                        if stopping {
                            return;
                        }
                        std::thread::park_timeout(POLL);
                    }
                }
            })?;
        Ok(Self {
            lines,
            stop,
            thread: Some(thread),
        })
    }

    /// The lines shown since the last call, oldest first.
    pub fn take_new(&self) -> Vec<String> {
        std::mem::take(&mut *self.lines.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// Reads the board a last time and ends the thread.
    pub fn stop(&mut self) {
        self.stop.store(true, Ordering::Release);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            let _ = t.join();
        }
    }
}

impl Drop for ArmFaultWatcher {
    fn drop(&mut self) {
        self.stop();
    }
}
