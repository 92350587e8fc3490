//! Live playback of recorded records: feeds a [`ContactAudio`] at the records' own pace.
//!
//! The display thread does the same with live snapshots; this is the path `graspxr audio
//! --play` takes to hear a take through the sound card.

use super::ContactAudio;
use crate::record::TickRecord;
use kira::backend::Backend;
use std::time::{Duration, Instant};

/// How often records are handed over: finer than kira's device buffer is pointless.
const BATCH: Duration = Duration::from_millis(5);

/// Feeds `records` (time order) to `audio` at their recorded pace, then waits `tail` for the
/// last sounds to ring out. Returns at once, `false`, when `audio` is silent.
pub fn play_records<B: Backend>(
    audio: &mut ContactAudio<B>,
    records: &[TickRecord],
    tail: Duration,
) -> bool {
    let Some(first) = records.first() else {
        return !audio.is_silent();
    };
    if audio.is_silent() {
        return false;
    }
    let start = Instant::now();
    let t0 = first.time_s;
    let mut next = 0;
    while next < records.len() {
        let now_s = start.elapsed().as_secs_f64();
        while next < records.len() && records[next].time_s - t0 <= now_s {
            audio.update(&records[next]);
            next += 1;
        }
        std::thread::sleep(BATCH);
    }
    std::thread::sleep(tail);
    true
}
