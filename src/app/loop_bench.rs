//! `graspxr bench --loop`: the real real-time thread, with the scripted operator in the lift
//! scene, at a given rate: achieved rate, period jitter, overruns, tick time, and the heap
//! operations on the real-time thread (none).

use super::demo::{DemoError, DemoOptions};
use crate::rt::runner::{self, Priority, RtConfig};
use crate::rt::stats::Summary;
use serde::Serialize;

#[derive(Clone, Debug, Serialize)]
pub struct LoopBench {
    pub scene: String,
    pub rate_hz: f64,
    pub seconds: f64,
    pub achieved_rate_hz: f64,
    pub ticks: u64,
    pub overruns: u64,
    /// Ticks arriving later than the watchdog (forces zeroed for that tick).
    pub stalls: u64,
    pub dropped_records: u64,
    pub priority: String,
    /// Wall-clock period between tick starts.
    pub period_wall: Summary,
    /// |period − nominal|, wall clock.
    pub jitter_wall: Summary,
    /// The tick's own work, thread CPU clock (the CPU clock does not run while the thread
    /// sleeps, so this is also the CPU-time "period" of the loop).
    pub tick_cpu: Summary,
    /// The tick's own work, wall clock.
    pub tick_wall: Summary,
    /// Heap allocations and frees made on the real-time thread during the run (must be 0);
    /// `null` when not counted (the counting allocator is not installed).
    pub rt_allocations: Option<u64>,
    pub rt_frees: Option<u64>,
}

pub fn run(opts: &DemoOptions, seconds: f64) -> Result<LoopBench, DemoError> {
    let scene = crate::sim::Scene::load(&opts.scene)?;
    let hand = opts.hand.unwrap_or_else(|| scene.default_hand());
    let trial = super::demo::build_trial_for_bench(&scene, hand, opts)?;
    let config = RtConfig {
        rate_hz: opts.rate_hz,
        realtime_priority: true,
        stop_when_device_finishes: false,
        max_seconds: Some(seconds),
        ..RtConfig::default()
    };
    let mut handle = runner::spawn(trial, config)?;
    let priority = match &handle.priority {
        Priority::RealtimeFifo => "realtime-fifo".to_string(),
        Priority::Elevated => "elevated".to_string(),
        Priority::Normal(why) => format!("normal ({why})"),
    };
    // Drain the record ring like the recorder would, so it never fills.
    while !handle.is_finished() {
        while handle.records.pop().is_ok() {}
        std::thread::sleep(std::time::Duration::from_millis(2));
    }
    let done = handle.join()?;
    let s = done.stats;
    Ok(LoopBench {
        scene: scene.name.clone(),
        rate_hz: opts.rate_hz,
        seconds,
        achieved_rate_hz: s.ticks as f64 / seconds,
        ticks: s.ticks,
        overruns: s.overruns,
        stalls: s.stalls,
        dropped_records: done.dropped_records,
        priority,
        period_wall: s.period_wall.summary(),
        jitter_wall: s.jitter_wall.summary(),
        tick_cpu: s.update_cpu.summary(),
        tick_wall: s.update_wall.summary(),
        rt_allocations: done.heap.map(|h| h.allocations),
        rt_frees: done.heap.map(|h| h.frees),
    })
}
