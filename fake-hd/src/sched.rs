//! The process-wide fake: one [`Engine`] and the HD scheduler — a servo thread ticking at the
//! scheduler rate (real mode) or ticks run by `fakehd_step` on the caller's thread (stepped
//! mode), each tick running the scheduled callbacks in priority order.

use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Condvar, Mutex, MutexGuard, OnceLock};
use std::thread::{JoinHandle, ThreadId};
use std::time::{Duration, Instant};

use serde_json::json;

use crate::consts::*;
use crate::engine::Engine;
use crate::log::Logger;
use crate::script::{self, Script};

/// Longest wait of `hdScheduleSynchronous`, `hdUnschedule` and `hdStopScheduler` for the
/// servo thread: a dead or stuck scheduler gives an error, never a hung app.
pub const SERVO_WAIT: Duration = Duration::from_secs(2);
/// Most callbacks scheduled at once (then `HD_SCHEDULER_FULL`).
pub const MAX_CALLBACKS: usize = 1024;
/// How often a synchronous callback that keeps returning CONTINUE is re-run inline (stepped
/// mode, stopped scheduler, or called from the servo thread) before giving up.
const INLINE_LIMIT: usize = 10_000;

struct Entry {
    handle: HdSchedulerHandle,
    cb: HdSchedulerCallback,
    data: usize,
    priority: u16,
    seq: u64,
}

struct Sched {
    entries: Vec<Entry>,
    next_handle: HdSchedulerHandle,
    seq: u64,
    running: bool,
    stop: Arc<AtomicBool>,
    thread: Option<(JoinHandle<()>, mpsc::Receiver<()>)>,
    servo_thread: Option<ThreadId>,
    in_callback: Option<HdSchedulerHandle>,
    origin: Option<Instant>,
    tick_start: Instant,
    step_time_s: f64,
    /// Stepped time is `base_time + (tick − base_tick)/rate`: exact multiples of the period,
    /// re-based only when the rate changes.
    step_base: (f64, u64, u32),
    tick: u64,
}

pub struct Global {
    engine: Mutex<Engine>,
    sched: Mutex<Sched>,
    changed: Condvar,
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

static GLOBAL: OnceLock<Global> = OnceLock::new();

/// The fake, created on first use from the environment (`FAKEHD_SCRIPT`, `FAKEHD_DEVICES`,
/// `FAKEHD_STEPPED`, `FAKEHD_LOG`).
pub fn global() -> &'static Global {
    GLOBAL.get_or_init(|| {
        crate::log::at_exit(on_exit);
        Global {
            engine: Mutex::new(engine_from_env(None)),
            sched: Mutex::new(Sched {
                entries: Vec::new(),
                next_handle: 1,
                seq: 0,
                running: false,
                stop: Arc::new(AtomicBool::new(false)),
                thread: None,
                servo_thread: None,
                in_callback: None,
                origin: None,
                tick_start: Instant::now(),
                step_time_s: 0.0,
                step_base: (0.0, 0, 0),
                tick: 0,
            }),
            changed: Condvar::new(),
        }
    })
}

/// Builds the engine from a script path (`None`: `FAKEHD_SCRIPT`, else the defaults) and
/// the environment overrides.
fn engine_from_env(path: Option<Option<String>>) -> Engine {
    let path = path.unwrap_or_else(|| {
        std::env::var("FAKEHD_SCRIPT")
            .ok()
            .filter(|p| !p.is_empty())
    });
    let parsed: Result<Script, String> = match &path {
        None => Ok(Script::default()),
        Some(p) => std::fs::read_to_string(p)
            .map_err(|e| {
                format!("{p}: cannot read the script: {e}; set FAKEHD_SCRIPT to a readable file")
            })
            .and_then(|text| script::parse(&text, p)),
    };
    let log_path = |s: Option<&Script>| {
        std::env::var("FAKEHD_LOG")
            .ok()
            .filter(|p| !p.is_empty())
            .or_else(|| s.and_then(|s| s.log.clone()))
    };
    match parsed {
        Ok(mut s) => {
            if let Ok(names) = std::env::var("FAKEHD_DEVICES") {
                let names: Vec<String> = names
                    .split(',')
                    .map(|n| n.trim().to_string())
                    .filter(|n| !n.is_empty())
                    .collect();
                if !names.is_empty() {
                    s.devices = script::presets(&names);
                }
            }
            if let Ok(list) = std::env::var("FAKEHD_FAULTS") {
                let added =
                    script::parse_fault_list(&list).and_then(|f| script::add_faults(&mut s, f));
                if let Err(why) = added {
                    eprintln!("fake-hd: {why}");
                    let log = log_path(Some(&s))
                        .map_or_else(Logger::disabled, |p| Logger::to_file(&p, "fake-hd"));
                    let e = Engine::broken(why.clone(), log);
                    e.global_event("script-error", json!({"error": why}));
                    return e;
                }
            }
            if std::env::var("FAKEHD_STEPPED").is_ok_and(|v| v == "1") {
                s.stepped = true;
            }
            let log = log_path(Some(&s))
                .map_or_else(Logger::disabled, |p| Logger::to_file(&p, "fake-hd"));
            let e = Engine::new(s, log);
            e.global_event(
                "load",
                json!({"script": path, "stepped": e.stepped, "rate_hz": e.rate_hz}),
            );
            e
        }
        Err(why) => {
            eprintln!("fake-hd: {why}");
            let log =
                log_path(None).map_or_else(Logger::disabled, |p| Logger::to_file(&p, "fake-hd"));
            let e = Engine::broken(why.clone(), log);
            e.global_event("script-error", json!({"error": why}));
            e
        }
    }
}

impl Global {
    pub fn engine(&self) -> MutexGuard<'_, Engine> {
        lock(&self.engine)
    }

    fn on_servo_thread(&self) -> bool {
        lock(&self.sched).servo_thread == Some(std::thread::current().id())
    }

    /// Replaces the engine (tests, `fakehd_load_script`): stops the scheduler and forgets
    /// every callback first.
    pub fn reload(&self, path: Option<String>) -> bool {
        self.stop_scheduler();
        {
            let mut s = lock(&self.sched);
            s.entries.clear();
            s.origin = None;
            s.step_time_s = 0.0;
            s.step_base = (0.0, 0, 0);
            s.tick = 0;
        }
        let fresh = engine_from_env(Some(path));
        let ok = fresh.load_error.is_none();
        let old = std::mem::replace(&mut *self.engine(), fresh);
        old.logger().close();
        self.changed.notify_all();
        ok
    }

    pub fn start_scheduler(&self) {
        let stepped = self.engine().stepped;
        let mut s = lock(&self.sched);
        if s.running {
            return;
        }
        s.running = true;
        if s.origin.is_none() {
            s.origin = Some(Instant::now());
        }
        self.engine().global_event(
            "scheduler-start",
            json!({"mode": if stepped { "stepped" } else { "real" }}),
        );
        if stepped {
            return;
        }
        let stop = Arc::new(AtomicBool::new(false));
        s.stop = stop.clone();
        let (tx, rx) = mpsc::channel();
        let spawned = std::thread::Builder::new()
            .name("fake-hd-servo".into())
            .spawn(move || {
                servo_loop(stop);
                let _ = tx.send(());
            });
        match spawned {
            Ok(handle) => {
                s.servo_thread = Some(handle.thread().id());
                s.thread = Some((handle, rx));
            }
            Err(_) => {
                s.running = false;
                drop(s);
                self.engine()
                    .push_error(HD_TIMER_ERROR, -1, HD_INVALID_HANDLE);
            }
        }
    }

    pub fn stop_scheduler(&self) {
        let mut s = lock(&self.sched);
        if !s.running {
            return;
        }
        s.stop.store(true, Ordering::SeqCst);
        if s.servo_thread == Some(std::thread::current().id()) {
            // Called from a callback: the loop ends after this tick; nobody to join.
            return;
        }
        s.running = false;
        let thread = s.thread.take();
        s.servo_thread = None;
        drop(s);
        if let Some((handle, rx)) = thread {
            if rx.recv_timeout(SERVO_WAIT).is_ok() {
                let _ = handle.join();
            } else {
                self.engine()
                    .push_error(HD_TIMER_ERROR, -1, HD_INVALID_HANDLE);
            }
        }
        let mut e = self.engine();
        e.all_zero("scheduler-stop");
        e.global_event("scheduler-stop", json!({}));
        e.logger().flush();
    }

    /// `fakehd_step`: runs `ticks` servo ticks now, on this thread (stepped mode, scheduler
    /// started). Returns the number run.
    pub fn step(&self, ticks: u32) -> u32 {
        {
            let mut s = lock(&self.sched);
            if !self.engine().stepped || !s.running {
                drop(s);
                self.engine()
                    .push_error(HD_INVALID_OPERATION, 0, HD_INVALID_HANDLE);
                return 0;
            }
            s.servo_thread = Some(std::thread::current().id());
        }
        for _ in 0..ticks {
            let (t, tick) = {
                let mut s = lock(&self.sched);
                s.tick_start = Instant::now();
                (s.step_time_s, s.tick)
            };
            self.run_tick(t, tick);
            let rate = self.engine().rate_hz;
            let mut s = lock(&self.sched);
            if s.step_base.2 != rate {
                s.step_base = (s.step_time_s, s.tick, rate);
            }
            s.tick += 1;
            let (t0, k0, r) = s.step_base;
            s.step_time_s = t0 + (s.tick - k0) as f64 / r as f64;
        }
        lock(&self.sched).servo_thread = None;
        ticks
    }

    /// One servo tick at script time `t_s`.
    fn run_tick(&self, t_s: f64, tick: u64) {
        let stalled = self.engine().begin_tick(t_s, tick);
        if !stalled {
            let order: Vec<(HdSchedulerHandle, HdSchedulerCallback, usize)> = {
                let mut s = lock(&self.sched);
                s.entries
                    .sort_by(|a, b| b.priority.cmp(&a.priority).then(a.seq.cmp(&b.seq)));
                s.entries.iter().map(|e| (e.handle, e.cb, e.data)).collect()
            };
            for (handle, cb, data) in order {
                {
                    let mut s = lock(&self.sched);
                    if !s.entries.iter().any(|e| e.handle == handle) {
                        continue;
                    }
                    s.in_callback = Some(handle);
                }
                let code = call(cb, data);
                let mut s = lock(&self.sched);
                s.in_callback = None;
                if code != HD_CALLBACK_CONTINUE {
                    s.entries.retain(|e| e.handle != handle);
                }
                drop(s);
                self.changed.notify_all();
            }
        }
        self.engine().end_tick();
    }

    pub fn schedule_async(
        &self,
        cb: HdSchedulerCallback,
        data: usize,
        priority: u16,
    ) -> HdSchedulerHandle {
        let mut s = lock(&self.sched);
        if s.entries.len() >= MAX_CALLBACKS {
            drop(s);
            self.engine()
                .push_error(HD_SCHEDULER_FULL, 0, HD_INVALID_HANDLE);
            return 0;
        }
        let handle = s.next_handle;
        s.next_handle += 1;
        s.seq += 1;
        let seq = s.seq;
        s.entries.push(Entry {
            handle,
            cb,
            data,
            priority,
            seq,
        });
        handle
    }

    pub fn schedule_sync(&self, cb: HdSchedulerCallback, data: usize, priority: u16) {
        let threaded = {
            let s = lock(&self.sched);
            s.running && s.thread.is_some()
        };
        if !threaded || self.on_servo_thread() {
            // Run now, on this thread: from the servo thread (the vendor runs such callbacks
            // immediately), in stepped mode, or with the scheduler stopped.
            for _ in 0..INLINE_LIMIT {
                if call(cb, data) != HD_CALLBACK_CONTINUE {
                    return;
                }
            }
            self.engine()
                .push_error(HD_TIMER_ERROR, -1, HD_INVALID_HANDLE);
            return;
        }
        let handle = self.schedule_async(cb, data, priority);
        if handle == 0 {
            return;
        }
        let deadline = Instant::now() + SERVO_WAIT;
        let mut s = lock(&self.sched);
        loop {
            if !s.entries.iter().any(|e| e.handle == handle) {
                return;
            }
            let now = Instant::now();
            if now >= deadline && s.in_callback != Some(handle) {
                s.entries.retain(|e| e.handle != handle);
                drop(s);
                self.engine()
                    .push_error(HD_TIMER_ERROR, -1, HD_INVALID_HANDLE);
                return;
            }
            if now >= deadline + SERVO_WAIT {
                // Stuck inside the callback itself: leave it, report, return.
                s.entries.retain(|e| e.handle != handle);
                drop(s);
                self.engine()
                    .push_error(HD_TIMER_ERROR, -1, HD_INVALID_HANDLE);
                return;
            }
            let wait = deadline.max(now + Duration::from_millis(1)) - now;
            s = self
                .changed
                .wait_timeout(s, wait.min(Duration::from_millis(50)))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    pub fn unschedule(&self, handle: HdSchedulerHandle) {
        let on_servo = self.on_servo_thread();
        let mut s = lock(&self.sched);
        let before = s.entries.len();
        s.entries.retain(|e| e.handle != handle);
        if s.entries.len() == before {
            drop(s);
            self.engine()
                .push_error(HD_INVALID_OPERATION, 0, HD_INVALID_HANDLE);
            return;
        }
        // Once this returns the app may free the callback's data: wait out a running call.
        let deadline = Instant::now() + SERVO_WAIT;
        while !on_servo && s.in_callback == Some(handle) && Instant::now() < deadline {
            s = self
                .changed
                .wait_timeout(s, Duration::from_millis(10))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
    }

    /// `hdWaitForCompletion`: whether `handle` is still scheduled (after waiting, bounded,
    /// for it to finish with `HD_WAIT_INFINITE` while the servo thread runs).
    pub fn wait_for_completion(&self, handle: HdSchedulerHandle, code: u32) -> bool {
        let mut s = lock(&self.sched);
        let scheduled = |s: &Sched| s.entries.iter().any(|e| e.handle == handle);
        if code == HD_WAIT_INFINITE && s.thread.is_some() {
            let deadline = Instant::now() + SERVO_WAIT * 5;
            while scheduled(&s) && Instant::now() < deadline {
                s = self
                    .changed
                    .wait_timeout(s, Duration::from_millis(10))
                    .unwrap_or_else(|e| e.into_inner())
                    .0;
            }
        }
        scheduled(&s)
    }

    /// `hdGetSchedulerTimeStamp`: seconds since the current servo tick began.
    pub fn tick_elapsed_s(&self) -> f64 {
        lock(&self.sched).tick_start.elapsed().as_secs_f64()
    }

    /// Script time now: the tick clock in stepped mode, wall time since the first
    /// `hdStartScheduler` in real mode (0 before it).
    pub fn time_s(&self) -> f64 {
        let s = lock(&self.sched);
        if self.engine().stepped {
            s.step_time_s
        } else {
            s.origin.map_or(0.0, |o| o.elapsed().as_secs_f64())
        }
    }
}

/// Calls an app callback; a panic (a Rust app's) counts as DONE instead of crossing C.
fn call(cb: HdSchedulerCallback, data: usize) -> u32 {
    std::panic::catch_unwind(|| cb(data as *mut c_void)).unwrap_or(HD_CALLBACK_DONE)
}

/// OpenHaptics runs its servo loop on a high-priority thread; the fake asks for the same
/// (SCHED_FIFO where allowed, else the highest normal priority, else unchanged), so a busy
/// test machine delays it no more than the vendor's would be.
fn raise_servo_priority() {
    use thread_priority::*;
    let fifo = unix::set_thread_priority_and_policy(
        unix::thread_native_id(),
        ThreadPriority::Crossplatform(ThreadPriorityValue::try_from(85u8).unwrap_or_default()),
        unix::ThreadSchedulePolicy::Realtime(unix::RealtimeThreadSchedulePolicy::Fifo),
    );
    if fifo.is_err() {
        let _ = set_current_thread_priority(ThreadPriority::Max);
    }
}

fn servo_loop(stop: Arc<AtomicBool>) {
    raise_servo_priority();
    let g = global();
    let origin = lock(&g.sched).origin.unwrap_or_else(Instant::now);
    let mut next = Instant::now();
    let mut previous: Option<Instant> = None;
    let mut tick: u64 = 0;
    while !stop.load(Ordering::SeqCst) {
        let now = Instant::now();
        if now < next {
            std::thread::sleep(next - now);
        }
        let start = Instant::now();
        lock(&g.sched).tick_start = start;
        if let Some(p) = previous {
            let dt = (start - p).as_secs_f64();
            if dt > 0.0 {
                g.engine().measured_rate_hz = 1.0 / dt;
            }
        }
        previous = Some(start);
        g.run_tick((start - origin).as_secs_f64(), tick);
        tick += 1;
        let period = Duration::from_secs_f64(1.0 / g.engine().rate_hz as f64);
        next += period;
        let late = Instant::now();
        if late > next + period * 10 {
            // Far behind (a stall, a loaded machine): resume the rate, do not burst.
            next = late;
        }
    }
}

/// At process exit: stop calling into an app that is going away, log the zero force every
/// arm now renders, and flush the log.
fn on_exit() {
    let Some(g) = GLOBAL.get() else { return };
    let thread = {
        let mut s = lock(&g.sched);
        s.stop.store(true, Ordering::SeqCst);
        s.thread.take()
    };
    if let Some((_, rx)) = thread {
        // Let a tick in progress finish (bounded: the app may be stuck in its callback).
        let _ = rx.recv_timeout(Duration::from_millis(100));
    }
    let mut e = g.engine();
    e.exiting = true;
    e.all_zero("exit");
    e.global_event("exit", json!({}));
    e.logger().flush();
}
