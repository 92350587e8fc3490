//! The runtime's one global state: every live handle, behind one mutex.
//!
//! OpenXR handles are opaque u64s; one counter hands them out for every type, and each
//! type has its own table, so a handle of the wrong type is simply not found
//! (XR_ERROR_HANDLE_INVALID). Blocking work (xrWaitFrame's sleep) happens outside the lock.

use crate::actions::{ActionData, ActionSetData};
use crate::debug_utils::MessengerData;
use crate::events_log::EventsLog;
use crate::ffi::XrResult;
use crate::paths::PathTable;
use crate::script::Script;
use crate::session::SessionData;
use crate::spaces::SpaceData;
use crate::swapchain::SwapchainData;
use crate::vulkan::InstanceVk;
use openxr_sys as xr;
use openxr_sys::Handle as _;
use std::collections::{HashMap, VecDeque};
use std::path::PathBuf;
use std::sync::{Arc, LazyLock, Mutex, MutexGuard};

/// Extensions the app enabled at xrCreateInstance (gates xrGetInstanceProcAddr).
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Exts {
    pub(crate) vulkan2: bool,
    pub(crate) hand_tracking: bool,
    pub(crate) depth: bool,
    pub(crate) debug_utils: bool,
    pub(crate) timespec: bool,
}

/// A queued xrPollEvent event.
#[derive(Clone, Copy, Debug)]
pub(crate) enum Event {
    State {
        session: u64,
        state: xr::SessionState,
        time: i64,
    },
    ProfileChanged {
        session: u64,
    },
    InstanceLossPending {
        loss_time: i64,
    },
}

pub(crate) struct InstanceData {
    pub(crate) exts: Exts,
    pub(crate) script: Arc<Script>,
    pub(crate) out_dir: Option<PathBuf>,
    pub(crate) log: Option<EventsLog>,
    pub(crate) events: VecDeque<Event>,
    /// Suggested bindings: profile path → (action, binding path).
    pub(crate) suggested: HashMap<u64, Vec<(u64, u64)>>,
    pub(crate) vk: InstanceVk,
    /// Script time and frame of the most recent session, for instance-level log lines.
    pub(crate) last_t: f64,
    pub(crate) last_frame: u64,
}

impl InstanceData {
    pub(crate) fn log(&mut self, t_s: f64, frame: u64, fields: serde_json::Value) {
        self.last_t = t_s;
        self.last_frame = frame;
        if let Some(log) = &mut self.log {
            log.write(t_s, frame, fields);
        }
    }
}

pub(crate) struct HandTrackerData {
    pub(crate) session: u64,
    pub(crate) hand: crate::script::Hand,
}

#[derive(Default)]
pub(crate) struct Runtime {
    next_handle: u64,
    pub(crate) instances: HashMap<u64, InstanceData>,
    pub(crate) sessions: HashMap<u64, SessionData>,
    pub(crate) spaces: HashMap<u64, SpaceData>,
    pub(crate) swapchains: HashMap<u64, SwapchainData>,
    pub(crate) action_sets: HashMap<u64, ActionSetData>,
    pub(crate) actions: HashMap<u64, ActionData>,
    pub(crate) hand_trackers: HashMap<u64, HandTrackerData>,
    pub(crate) messengers: HashMap<u64, MessengerData>,
    pub(crate) paths: PathTable,
}

static RUNTIME: LazyLock<Mutex<Runtime>> = LazyLock::new(|| Mutex::new(Runtime::default()));

/// Locks the runtime. A panic caught at the boundary must not brick every later call,
/// so a poisoned lock is taken over as it is.
pub(crate) fn lock() -> MutexGuard<'static, Runtime> {
    RUNTIME.lock().unwrap_or_else(|e| e.into_inner())
}

impl Runtime {
    pub(crate) fn new_handle(&mut self) -> u64 {
        self.next_handle += 1;
        // Offset so that small integers (and null) are never valid handles.
        0x1000 + self.next_handle
    }

    pub(crate) fn instance(&mut self, h: xr::Instance) -> XrResult<&mut InstanceData> {
        self.instances
            .get_mut(&h.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)
    }

    /// A live session (not lost): most session calls go through here.
    pub(crate) fn session(&mut self, h: xr::Session) -> XrResult<&mut SessionData> {
        let s = self
            .sessions
            .get_mut(&h.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if s.lost {
            return Err(xr::Result::ERROR_SESSION_LOST);
        }
        Ok(s)
    }

    /// Session and its instance, both mutable.
    pub(crate) fn session_and_instance(
        &mut self,
        h: xr::Session,
    ) -> XrResult<(&mut SessionData, &mut InstanceData)> {
        let s = self
            .sessions
            .get_mut(&h.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if s.lost {
            return Err(xr::Result::ERROR_SESSION_LOST);
        }
        let i = self
            .instances
            .get_mut(&s.instance)
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        Ok((s, i))
    }
}
