//! Sessions: the state machine, its script-driven events, and the event queue.
//!
//! xrCreateSession queues IDLE, READY. xrBeginSession (from READY) starts script time;
//! the first xrWaitFrame brings SYNCHRONIZED, VISIBLE, FOCUSED. The script can take focus
//! away for intervals, request exit (the runtime then walks FOCUSED → VISIBLE →
//! SYNCHRONIZED → STOPPING, as the spec's state diagram requires), make the session
//! LOSS_PENDING (later calls: XR_ERROR_SESSION_LOST) or the instance loss-pending.
//! Each transition is queued for xrPollEvent and written to events.jsonl.

use crate::actions::SessionActions;
use crate::clock::now_ns;
use crate::ffi;
use crate::pose::{Pose, yaw_only};
use crate::script::{Pace, Script};
use crate::state::{self, Event, InstanceData, Runtime};
use crate::vulkan::SessionVk;
use openxr_sys as xr;
use openxr_sys::Handle as _;
use std::collections::VecDeque;

pub(crate) const SYSTEM_ID: u64 = 1;

/// Frame-loop bookkeeping (xrWaitFrame / xrBeginFrame / xrEndFrame ordering).
#[derive(Default)]
pub(crate) struct FrameState {
    /// xrWaitFrame calls whose frame has not been begun yet.
    pub(crate) waits_unbegun: u32,
    /// A frame was begun and not yet ended.
    pub(crate) in_frame: bool,
    /// Recent predicted display times, valid for xrEndFrame.
    pub(crate) display_times: VecDeque<i64>,
    pub(crate) last_pdt: i64,
    pub(crate) last_wake: i64,
    /// Number of xrEndFrame calls so far (the next frame's index).
    pub(crate) ended: u64,
}

pub(crate) struct SessionData {
    pub(crate) instance: u64,
    pub(crate) vk: SessionVk,
    pub(crate) state: xr::SessionState,
    pub(crate) running: bool,
    pub(crate) begin_time: Option<i64>,
    pub(crate) exit_requested: bool,
    pub(crate) lost: bool,
    /// LOSS_PENDING was entered; the session becomes lost once the app has been told
    /// (the event polled) or at its next xrWaitFrame, so the frame in flight can finish.
    pub(crate) loss_pending: bool,
    focus_marks: Vec<(bool, bool)>,
    exit_done: bool,
    loss_done: bool,
    instance_loss_done: bool,
    pub(crate) frame: FrameState,
    pub(crate) actions: SessionActions,
    /// LOCAL space in STAGE: the HMD at script time 0 without pitch and roll.
    pub(crate) local_origin: Pose,
}

impl SessionData {
    /// Script time (seconds) of an XrTime: 0 before the session began.
    pub(crate) fn script_t(&self, time: i64) -> f64 {
        match self.begin_time {
            Some(b) => ((time - b) as f64 / 1e9).max(0.0),
            None => 0.0,
        }
    }

    /// The "now" that drives script events and input sampling. With `pace = "free"` the
    /// display timeline is virtual (one period per frame), so it is the latest predicted
    /// display time; in real time it is the wall clock, never behind the display time.
    pub(crate) fn clock(&self, script: &Script) -> i64 {
        if script.display.pace == Pace::Free && self.frame.last_pdt > 0 {
            self.frame.last_pdt
        } else {
            now_ns().max(self.frame.last_pdt)
        }
    }

    pub(crate) fn visible(&self) -> bool {
        matches!(
            self.state,
            xr::SessionState::VISIBLE | xr::SessionState::FOCUSED
        )
    }
}

pub(crate) fn state_name(s: xr::SessionState) -> &'static str {
    match s {
        xr::SessionState::IDLE => "IDLE",
        xr::SessionState::READY => "READY",
        xr::SessionState::SYNCHRONIZED => "SYNCHRONIZED",
        xr::SessionState::VISIBLE => "VISIBLE",
        xr::SessionState::FOCUSED => "FOCUSED",
        xr::SessionState::STOPPING => "STOPPING",
        xr::SessionState::LOSS_PENDING => "LOSS_PENDING",
        xr::SessionState::EXITING => "EXITING",
        _ => "UNKNOWN",
    }
}

/// Changes state, queues the event and logs it.
pub(crate) fn transition(
    s: &mut SessionData,
    inst: &mut InstanceData,
    handle: u64,
    state: xr::SessionState,
    time: i64,
) {
    s.state = state;
    inst.events.push_back(Event::State {
        session: handle,
        state,
        time,
    });
    let t = s.script_t(time);
    inst.log(
        t,
        s.frame.ended,
        serde_json::json!({"event": "state", "state": state_name(state)}),
    );
}

/// FOCUSED/VISIBLE/SYNCHRONIZED → … → STOPPING.
fn walk_to_stopping(s: &mut SessionData, inst: &mut InstanceData, h: u64, time: i64) {
    if s.state == xr::SessionState::FOCUSED {
        transition(s, inst, h, xr::SessionState::VISIBLE, time);
    }
    if s.state == xr::SessionState::VISIBLE {
        transition(s, inst, h, xr::SessionState::SYNCHRONIZED, time);
    }
    if s.state == xr::SessionState::SYNCHRONIZED {
        transition(s, inst, h, xr::SessionState::STOPPING, time);
    }
}

/// Applies the script's session events up to `clock`. Returns true when the session
/// just became LOSS_PENDING.
pub(crate) fn update(s: &mut SessionData, inst: &mut InstanceData, h: u64, clock: i64) -> bool {
    let Some(begin) = s.begin_time else {
        return false;
    };
    if s.lost || s.loss_pending {
        return false;
    }
    let script = inst.script.clone();
    let t = s.script_t(clock);
    let at = |ts: f64| begin + (ts * 1e9) as i64;
    if let Some(tl) = script.session.instance_loss_at
        && !s.instance_loss_done
        && t >= tl
    {
        s.instance_loss_done = true;
        inst.events.push_back(Event::InstanceLossPending {
            loss_time: at(tl) + 1_000_000_000,
        });
        inst.log(
            t,
            s.frame.ended,
            serde_json::json!({"event": "instance_loss_pending"}),
        );
    }
    if let Some(tl) = script.session.loss_pending_at
        && !s.loss_done
        && t >= tl
    {
        s.loss_done = true;
        transition(s, inst, h, xr::SessionState::LOSS_PENDING, at(tl));
        s.loss_pending = true;
        return true;
    }
    if s.running
        && matches!(
            s.state,
            xr::SessionState::VISIBLE | xr::SessionState::FOCUSED
        )
    {
        for (i, &(t0, t1)) in script.session.focus_lost.iter().enumerate() {
            if !s.focus_marks[i].0 && t >= t0 {
                s.focus_marks[i].0 = true;
                if s.state == xr::SessionState::FOCUSED {
                    transition(s, inst, h, xr::SessionState::VISIBLE, at(t0));
                }
            }
            if s.focus_marks[i].0 && !s.focus_marks[i].1 && t >= t1 {
                s.focus_marks[i].1 = true;
                let still_lost = script
                    .session
                    .focus_lost
                    .iter()
                    .any(|&(a, b)| t >= a && t < b);
                if s.state == xr::SessionState::VISIBLE && !still_lost {
                    transition(s, inst, h, xr::SessionState::FOCUSED, at(t1));
                }
            }
        }
    }
    if let Some(te) = script.session.exit_request_at
        && !s.exit_done
        && t >= te
        && s.running
        && matches!(
            s.state,
            xr::SessionState::SYNCHRONIZED | xr::SessionState::VISIBLE | xr::SessionState::FOCUSED
        )
    {
        s.exit_done = true;
        s.exit_requested = true;
        walk_to_stopping(s, inst, h, at(te));
    }
    false
}

/// The first xrWaitFrame of a running session: READY → SYNCHRONIZED → VISIBLE → FOCUSED.
pub(crate) fn on_first_wait(s: &mut SessionData, inst: &mut InstanceData, h: u64, time: i64) {
    if s.state != xr::SessionState::READY {
        return;
    }
    transition(s, inst, h, xr::SessionState::SYNCHRONIZED, time);
    transition(s, inst, h, xr::SessionState::VISIBLE, time);
    let t = s.script_t(time);
    let unfocused = inst
        .script
        .session
        .focus_lost
        .iter()
        .any(|&(a, b)| t >= a && t < b);
    if !unfocused {
        transition(s, inst, h, xr::SessionState::FOCUSED, time);
    }
}

pub(crate) extern "system" fn create_session(
    instance: xr::Instance,
    info: *const xr::SessionCreateInfo,
    out: *mut xr::Session,
) -> xr::Result {
    ffi::guard(|| {
        let mut guard = state::lock();
        let rt = &mut *guard;
        let inst_h = instance.into_raw();
        let inst = rt
            .instances
            .get_mut(&inst_h)
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        // SAFETY: checked for null.
        let out = unsafe { ffi::out_ptr(out) }?;
        if info.system_id.into_raw() != SYSTEM_ID {
            return Err(xr::Result::ERROR_SYSTEM_INVALID);
        }
        // SAFETY: the app's next chain.
        let binding: Option<&xr::GraphicsBindingVulkanKHR> = unsafe { ffi::find_in(info.next) };
        let Some(binding) = binding.filter(|_| inst.exts.vulkan2) else {
            return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
        };
        if !inst.vk.requirements_queried {
            return Err(xr::Result::ERROR_GRAPHICS_REQUIREMENTS_CALL_MISSING);
        }
        if rt.sessions.values().any(|s| s.instance == inst_h) {
            return Err(xr::Result::ERROR_LIMIT_REACHED);
        }
        let vk = SessionVk::new(&inst.vk, binding)?;
        let script = inst.script.clone();
        let hmd0 = script.hmd(0.0);
        let mut s = SessionData {
            instance: inst_h,
            vk,
            state: xr::SessionState::UNKNOWN,
            running: false,
            begin_time: None,
            exit_requested: false,
            lost: false,
            loss_pending: false,
            focus_marks: vec![(false, false); script.session.focus_lost.len()],
            exit_done: false,
            loss_done: false,
            instance_loss_done: false,
            frame: FrameState::default(),
            actions: SessionActions::default(),
            local_origin: Pose::new(hmd0.p, yaw_only(hmd0.q)),
        };
        let h = rt.new_handle();
        let inst = rt
            .instances
            .get_mut(&inst_h)
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        let now = now_ns();
        transition(&mut s, inst, h, xr::SessionState::IDLE, now);
        transition(&mut s, inst, h, xr::SessionState::READY, now);
        rt.sessions.insert(h, s);
        *out = xr::Session::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

/// Destroys a session and everything made from it (lost sessions too).
pub(crate) fn destroy_session_in(rt: &mut Runtime, h: u64) {
    let Some(mut s) = rt.sessions.remove(&h) else {
        return;
    };
    let chains: Vec<u64> = rt
        .swapchains
        .iter()
        .filter(|(_, c)| c.session == h)
        .map(|(&k, _)| k)
        .collect();
    for k in chains {
        if let Some(c) = rt.swapchains.remove(&k) {
            c.destroy(&s.vk);
        }
    }
    rt.spaces.retain(|_, sp| sp.session != h);
    rt.hand_trackers.retain(|_, t| t.session != h);
    s.vk.destroy();
    if let Some(inst) = rt.instances.get_mut(&s.instance) {
        inst.events.retain(|e| match e {
            Event::State { session, .. } | Event::ProfileChanged { session } => *session != h,
            Event::InstanceLossPending { .. } => true,
        });
        inst.last_frame = s.frame.ended;
    }
    s.running = false;
}

pub(crate) extern "system" fn destroy_session(session: xr::Session) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        if !rt.sessions.contains_key(&session.into_raw()) {
            return Err(xr::Result::ERROR_HANDLE_INVALID);
        }
        destroy_session_in(&mut rt, session.into_raw());
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn begin_session(
    session: xr::Session,
    info: *const xr::SessionBeginInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let s = rt.session(session)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        if info.primary_view_configuration_type != xr::ViewConfigurationType::PRIMARY_STEREO {
            return Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED);
        }
        if s.running {
            return Err(xr::Result::ERROR_SESSION_RUNNING);
        }
        if s.state != xr::SessionState::READY {
            return Err(xr::Result::ERROR_SESSION_NOT_READY);
        }
        s.running = true;
        s.begin_time = Some(now_ns());
        s.frame = FrameState::default();
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn end_session(session: xr::Session) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let h = session.into_raw();
        let (s, inst) = rt.session_and_instance(session)?;
        if !s.running {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        if s.state != xr::SessionState::STOPPING {
            return Err(xr::Result::ERROR_SESSION_NOT_STOPPING);
        }
        // The app is done with the queue for this session: make sure our work is too.
        s.vk.wait_idle();
        s.running = false;
        let now = s.clock(&inst.script.clone());
        transition(s, inst, h, xr::SessionState::IDLE, now);
        if s.exit_requested {
            transition(s, inst, h, xr::SessionState::EXITING, now);
        } else {
            transition(s, inst, h, xr::SessionState::READY, now);
        }
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn request_exit_session(session: xr::Session) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let h = session.into_raw();
        let (s, inst) = rt.session_and_instance(session)?;
        if !s.running {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        s.exit_requested = true;
        let now = s.clock(&inst.script.clone());
        walk_to_stopping(s, inst, h, now);
        Ok(xr::Result::SUCCESS)
    })
}

/// Writes one queued event into the app's XrEventDataBuffer.
fn write_event(buf: &mut xr::EventDataBuffer, e: Event) {
    let p = buf as *mut xr::EventDataBuffer;
    // SAFETY: XrEventDataBuffer is 4016 bytes, larger than any event struct written here,
    // and every event struct starts with the same (ty, next) header.
    unsafe {
        match e {
            Event::State {
                session,
                state,
                time,
            } => (p as *mut xr::EventDataSessionStateChanged).write(
                xr::EventDataSessionStateChanged {
                    ty: xr::EventDataSessionStateChanged::TYPE,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                    state,
                    time: xr::Time::from_nanos(time),
                },
            ),
            Event::ProfileChanged { session } => (p as *mut xr::EventDataInteractionProfileChanged)
                .write(xr::EventDataInteractionProfileChanged {
                    ty: xr::EventDataInteractionProfileChanged::TYPE,
                    next: std::ptr::null(),
                    session: xr::Session::from_raw(session),
                }),
            Event::InstanceLossPending { loss_time } => (p
                as *mut xr::EventDataInstanceLossPending)
                .write(xr::EventDataInstanceLossPending {
                    ty: xr::EventDataInstanceLossPending::TYPE,
                    next: std::ptr::null(),
                    loss_time: xr::Time::from_nanos(loss_time),
                }),
        }
    }
}

pub(crate) extern "system" fn poll_event(
    instance: xr::Instance,
    buf: *mut xr::EventDataBuffer,
) -> xr::Result {
    ffi::guard(|| {
        let mut guard = state::lock();
        let rt = &mut *guard;
        let ih = instance.into_raw();
        let inst = rt
            .instances
            .get_mut(&ih)
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        // SAFETY: app-provided output buffer, type-checked.
        let buf = unsafe { ffi::output(buf) }?;
        for (&h, s) in rt.sessions.iter_mut().filter(|(_, s)| s.instance == ih) {
            let clock = s.clock(&inst.script);
            update(s, inst, h, clock);
        }
        match inst.events.pop_front() {
            Some(e) => {
                if let Event::State {
                    session,
                    state: xr::SessionState::LOSS_PENDING,
                    ..
                } = e
                    && let Some(s) = rt.sessions.get_mut(&session)
                {
                    s.lost = true;
                }
                write_event(buf, e);
                Ok(xr::Result::SUCCESS)
            }
            None => Ok(xr::Result::EVENT_UNAVAILABLE),
        }
    })
}
