//! The session's side of the real-time loop (DESIGN §1): commands go out through the SPSC
//! command ring, the newest snapshot and statistics come back through triple buffers, and
//! the GPR models the loop retires are dropped here, off the real-time thread.
//!
//! Built from the loop's [`RtHandle`] ([`LoopClient::connect`]) or from bare channel ends
//! ([`LoopClient::from_ends`]), so it can be driven without a real-time thread in tests.

use crate::grasp::adapt::Gpr;
use crate::record::TickRecord;
use crate::rt::runner::{Command, RtError, RtHandle};
use crate::rt::stats::LoopSummary;
use crate::rt::tick::Tick;
use crate::sim::World;
use crate::ui::LoopStatus;

/// Why a command did not reach the loop, or the loop did not end cleanly.
#[derive(Debug, thiserror::Error)]
pub enum LoopError {
    #[error("the loop's command queue is full; try again")]
    QueueFull,
    #[error("the real-time loop has stopped; restart the session")]
    Stopped,
    #[error("real-time loop: {0}")]
    Rt(#[from] RtError),
}

/// The consumer ends of the loop's channels (everything but the record ring, which the
/// recorder drains).
pub struct LoopEnds {
    pub snapshot: triple_buffer::Output<TickRecord>,
    pub commands: rtrb::Producer<Command>,
    pub retired: rtrb::Consumer<Gpr>,
    pub stats: triple_buffer::Output<LoopSummary>,
}

pub struct LoopClient {
    ends: LoopEnds,
    /// The loop thread to stop and join (`None` when built from bare ends, or stopped).
    thread: Option<RtHandle<World>>,
    latest: TickRecord,
    stats: LoopSummary,
    stopped: bool,
}

impl LoopClient {
    /// Takes the loop's channel ends; returns the record ring for the recorder.
    pub fn connect(mut handle: RtHandle<World>) -> (Self, rtrb::Consumer<TickRecord>) {
        let latest = *handle.snapshot.read();
        // The handle keeps only its join handle; its fields are swapped for unused ends.
        let ends = LoopEnds {
            snapshot: std::mem::replace(
                &mut handle.snapshot,
                triple_buffer::TripleBuffer::new(&latest).split().1,
            ),
            commands: std::mem::replace(&mut handle.commands, rtrb::RingBuffer::new(1).0),
            retired: std::mem::replace(&mut handle.retired, rtrb::RingBuffer::new(1).1),
            stats: std::mem::replace(
                &mut handle.stats,
                triple_buffer::TripleBuffer::new(&LoopSummary::default())
                    .split()
                    .1,
            ),
        };
        let records = std::mem::replace(&mut handle.records, rtrb::RingBuffer::new(1).1);
        let mut client = Self::from_ends(ends, latest);
        client.thread = Some(handle);
        (client, records)
    }

    /// A client of whatever plays the loop's side of `ends` (a test).
    pub fn from_ends(ends: LoopEnds, initial: TickRecord) -> Self {
        Self {
            ends,
            thread: None,
            latest: initial,
            stats: LoopSummary::default(),
            stopped: false,
        }
    }

    /// Queues a command for the loop's next tick (never blocks).
    pub fn send(&mut self, command: Command) -> Result<(), LoopError> {
        if self.stopped {
            return Err(LoopError::Stopped);
        }
        self.ends.commands.push(command).map_err(|_| {
            if self.ends.commands.is_abandoned() {
                LoopError::Stopped
            } else {
                LoopError::QueueFull
            }
        })
    }

    /// Reads the newest snapshot and statistics and drops the models the loop retired;
    /// returns how many were dropped.
    pub fn pump(&mut self) -> usize {
        self.latest = *self.ends.snapshot.read();
        self.stats = *self.ends.stats.read();
        let mut dropped = 0;
        while let Ok(old) = self.ends.retired.pop() {
            drop(old);
            dropped += 1;
        }
        dropped
    }

    /// The newest snapshot read by [`Self::pump`].
    pub fn latest(&self) -> &TickRecord {
        &self.latest
    }

    pub fn stats(&self) -> &LoopSummary {
        &self.stats
    }

    /// The panel's status line: rate, jitter and tick time from the statistics, contacts
    /// from the snapshot.
    pub fn status(&self, device: &'static str) -> LoopStatus {
        let (period, jitter, tick) = (
            self.stats.period_wall,
            self.stats.jitter_wall,
            self.stats.update_cpu,
        );
        LoopStatus {
            rate_hz: if period.count > 0 && period.mean_us > 0.0 {
                1e6 / period.mean_us
            } else {
                0.0
            },
            jitter_p99_us: jitter.p99_us,
            tick_p99_us: tick.p99_us,
            contacts: self.latest.output.contacts[..self.latest.output.n]
                .iter()
                .flatten()
                .count(),
            device,
        }
    }

    /// The loop ended by itself (its device's script ended, with
    /// `stop_when_device_finishes`).
    pub fn ended(&self) -> bool {
        self.thread.as_ref().is_some_and(|t| t.is_finished())
    }

    /// Stops the loop (device forces go to zero) and hands back its tick (device, world,
    /// pipeline), so a study's next trial runs on the same device (`None`: built from bare
    /// ends, or stopped before).
    pub fn stop_tick(&mut self) -> Result<Option<Tick<World>>, LoopError> {
        if !self.stopped {
            let _ = self.ends.commands.push(Command::Stop);
            self.stopped = true;
        }
        match self.thread.take() {
            Some(rt) => Ok(Some(rt.join()?.tick)),
            None => Ok(None),
        }
    }

    /// Stops the loop (device forces go to zero) and waits for its thread.
    pub fn stop(&mut self) -> Result<(), LoopError> {
        if !self.stopped {
            let _ = self.ends.commands.push(Command::Stop);
            self.stopped = true;
        }
        if let Some(rt) = self.thread.take() {
            rt.join()?;
        }
        Ok(())
    }
}

impl Drop for LoopClient {
    fn drop(&mut self) {
        let _ = self.stop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::app::live::test_support::record;
    use crate::grasp::adapt::Hyper;
    use crate::grasp::{FingerShape, HandShape};

    #[test]
    fn commands_snapshots_and_retired_models_without_a_loop_thread() {
        let (mut snap_in, snapshot) = triple_buffer::TripleBuffer::new(&record(0)).split();
        let (commands, mut cmd_rx) = rtrb::RingBuffer::new(2);
        let (mut retire_tx, retired) = rtrb::RingBuffer::new(4);
        let (_stats_in, stats) = triple_buffer::TripleBuffer::new(&LoopSummary::default()).split();
        let mut client = LoopClient::from_ends(
            LoopEnds {
                snapshot,
                commands,
                retired,
                stats,
            },
            record(0),
        );
        // The loop publishes tick 7; the client sees it after a pump.
        snap_in.write(record(7));
        assert_eq!(client.latest().tick, 0);
        assert_eq!(client.pump(), 0);
        assert_eq!(client.latest().tick, 7);
        // Commands arrive in order; a full ring is an error, not a wait.
        client.send(Command::SetAdaptation(true)).unwrap();
        client.send(Command::SetHaptics(false)).unwrap();
        assert!(matches!(
            client.send(Command::Reset),
            Err(LoopError::QueueFull)
        ));
        assert!(matches!(cmd_rx.pop(), Ok(Command::SetAdaptation(true))));
        assert!(matches!(cmd_rx.pop(), Ok(Command::SetHaptics(false))));
        // Retired models are dropped here.
        let prior = HandShape::from_fingers(&[FingerShape::default(); 3]).unwrap();
        for _ in 0..3 {
            assert!(
                retire_tx
                    .push(Gpr::new(prior, Hyper::default()).unwrap())
                    .is_ok()
            );
        }
        assert_eq!(client.pump(), 3);
        // Stop is the last command; afterwards sending is refused.
        client.stop().unwrap();
        assert!(matches!(cmd_rx.pop(), Ok(Command::Stop)));
        assert!(matches!(
            client.send(Command::Reset),
            Err(LoopError::Stopped)
        ));
        let status = client.status("test");
        assert_eq!((status.rate_hz, status.contacts), (0.0, 0));
    }
}
