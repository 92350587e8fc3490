//! A recording process killed with SIGKILL mid-take leaves a readable take holding every
//! chunk it completed: the crash-safety promise of the take format, tested for real.
//!
//! The test binary re-executes itself as the recorder (child mode selected by an env var),
//! so the child runs the production `Recorder` in a process the parent can kill.

mod take_common;

use graspxr::take::{Recorder, Take};
use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};
use take_common::*;

const CHILD_ENV: &str = "GRASPXR_TAKE_KILL_CHILD";
const CHILD_TEST: &str = "child_records_until_killed";
/// The child never records longer than this; the parent kills it after ~2 s of recording.
const CHILD_CAP_S: f64 = 120.0;
/// How long the parent waits for the child's second chunk before failing.
const CHUNKS_TIMEOUT: Duration = Duration::from_secs(60);

/// Child mode: records at ~1500 Hz of wall-clock time until the parent kills it (which it
/// does once two chunks are on disk; the 120 s cap only ends an orphaned child).
/// Without the env var this is a no-op, so a plain `cargo test` passes it.
#[test]
fn child_records_until_killed() {
    let Ok(path) = std::env::var(CHILD_ENV) else {
        return;
    };
    let frames = records(1500, 5);
    let (mut producer, consumer) = rtrb::RingBuffer::new(4096);
    let recorder = Recorder::spawn(&path, &header(), consumer).expect("child: spawn recorder");
    println!("RECORDING");
    let start = Instant::now();
    let mut dropped = 0u64;
    for tick in 0..(CHILD_CAP_S * RATE_HZ) as u64 {
        let due = start + Duration::from_secs_f64(tick as f64 / RATE_HZ);
        if let Some(wait) = due.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
        let mut r = frames[tick as usize % frames.len()];
        r.tick = tick;
        r.time_s = tick as f64 / RATE_HZ;
        if producer.push(r).is_err() {
            dropped += 1;
        }
    }
    println!("NOT KILLED (dropped {dropped})");
    let _ = recorder.stop();
}

#[test]
fn take_survives_sigkill() {
    let path = temp_path("killed.take");
    let exe = std::env::current_exe().expect("test binary path");
    let mut child = Command::new(exe)
        .args(["--exact", CHILD_TEST, "--nocapture"])
        .env(CHILD_ENV, &path)
        .stdout(Stdio::piped())
        .spawn()
        .expect("re-execute the test binary as the recording child");
    let stdout = child.stdout.take().expect("child stdout");
    let mut lines = BufReader::new(stdout).lines();
    let started = lines.any(|l| l.is_ok_and(|l| l.contains("RECORDING")));
    assert!(started, "child never started recording");
    // Kill mid-take once the reader sees at least two synced one-second chunks (a condition,
    // not a guess at how long the child takes on a loaded machine).
    let t0 = Instant::now();
    let seen = loop {
        let frames = Take::open(&path).map_or(0, |t| t.frames.len());
        if frames as f64 >= 2.0 * RATE_HZ {
            break frames;
        }
        assert!(
            t0.elapsed() < CHUNKS_TIMEOUT,
            "the child wrote only {frames} frames in {CHUNKS_TIMEOUT:?}"
        );
        std::thread::sleep(Duration::from_millis(20));
    };
    child.kill().expect("SIGKILL the child");
    let status = child.wait().expect("reap the child");
    assert!(
        !status.success(),
        "child must die by the signal, not finish: {status:?}"
    );

    let take = Take::open(&path).unwrap_or_else(|e| panic!("killed take must open: {e}"));
    let n = take.frames.len();
    println!(
        "recovered {n} frames ({:.2} s), truncated = {}",
        n as f64 / RATE_HZ,
        take.truncated
    );
    assert!(take.truncated, "no end marker after a kill");
    assert!(
        n >= seen,
        "{n} frames survived the kill, but {seen} were readable before it"
    );
    assert_eq!(n % 1500, 0, "whole one-second chunks only");
    for (i, r) in take.frames.iter().enumerate() {
        assert_eq!(
            r.tick, i as u64,
            "frames are consecutive: nothing lost inside a chunk"
        );
    }
}
