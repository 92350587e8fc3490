//! A child process a test started ends with the test, passed or failed: a panicking test
//! must not leave a `graspxr run` (whose headless session never ends by itself) or an Xvfb
//! behind to eat the CPU of every test after it.

use std::ops::{Deref, DerefMut};
use std::process::{Child, Command};
use std::time::{Duration, Instant};

/// Owns a child; on drop sends SIGTERM (Xvfb then removes its /tmp/.X<n>-lock, which
/// SIGKILL leaves behind for a later run on that display to trip over; graspxr zeroes its
/// arms and closes its take), waits up to 2 s, then SIGKILLs and reaps it. A child that
/// already ended (and was waited for) is left alone.
pub struct Kill(pub Child);

impl Deref for Kill {
    type Target = Child;
    fn deref(&self) -> &Child {
        &self.0
    }
}

impl DerefMut for Kill {
    fn deref_mut(&mut self) -> &mut Child {
        &mut self.0
    }
}

impl Drop for Kill {
    fn drop(&mut self) {
        if let Ok(Some(_)) = self.0.try_wait() {
            return;
        }
        let _ = Command::new("kill")
            .args(["-TERM", &self.0.id().to_string()])
            .status();
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(2) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}
