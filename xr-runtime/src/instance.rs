//! Instance-level entry points: extensions, xrCreateInstance (loads the script, opens
//! the output folder), properties, the one system, string conversions, time conversion.

use crate::clock::{ns_to_timespec, timespec_to_ns};
use crate::debug_utils::{MessengerData, runtime_message};
use crate::events_log::EventsLog;
use crate::ffi::{self, xr_bool};
use crate::script::Script;
use crate::session::{SYSTEM_ID, destroy_session_in};
use crate::state::{self, Exts, InstanceData};
use crate::vulkan::InstanceVk;
use openxr_sys as xr;
use openxr_sys::Handle as _;
use std::collections::{HashMap, VecDeque};
use std::ffi::c_char;
use std::sync::Arc;

pub(crate) const RUNTIME_NAME: &str = "graspxr headless runtime";
pub(crate) const SYSTEM_NAME: &str = "graspxr headless HMD";

/// (name, spec version) of every extension advertised.
pub(crate) const EXTENSIONS: [(&str, u32); 5] = [
    ("XR_KHR_vulkan_enable2", 2),
    ("XR_EXT_hand_tracking", 4),
    ("XR_KHR_composition_layer_depth", 6),
    ("XR_EXT_debug_utils", 5),
    ("XR_KHR_convert_timespec_time", 1),
];

pub(crate) extern "system" fn enumerate_api_layer_properties(
    cap: u32,
    count: *mut u32,
    props: *mut xr::ApiLayerProperties,
) -> xr::Result {
    // SAFETY: two-call idiom; zero layers, nothing is written to `props`.
    ffi::guard(|| unsafe { ffi::two_call(cap, count, props, 0, |_, _| Ok(())) })
}

pub(crate) extern "system" fn enumerate_instance_extension_properties(
    layer: *const c_char,
    cap: u32,
    count: *mut u32,
    props: *mut xr::ExtensionProperties,
) -> xr::Result {
    ffi::guard(|| {
        if !layer.is_null() {
            return Err(xr::Result::ERROR_API_LAYER_NOT_PRESENT);
        }
        // SAFETY: two-call idiom over the app's typed array.
        unsafe {
            ffi::two_call(cap, count, props, EXTENSIONS.len(), |p, i| {
                if p.ty != xr::ExtensionProperties::TYPE {
                    return Err(xr::Result::ERROR_VALIDATION_FAILURE);
                }
                ffi::write_str(&mut p.extension_name, EXTENSIONS[i].0);
                p.extension_version = EXTENSIONS[i].1;
                Ok(())
            })
        }
    })
}

pub(crate) extern "system" fn create_instance(
    info: *const xr::InstanceCreateInfo,
    out: *mut xr::Instance,
) -> xr::Result {
    ffi::guard(|| {
        // SAFETY: app-provided input structure, type-checked; output checked for null.
        let (info, out) = unsafe { (ffi::input(info)?, ffi::out_ptr(out)?) };
        let v = info.application_info.api_version;
        if v.major() != 1 || v.minor() != 0 {
            return Err(xr::Result::ERROR_API_VERSION_UNSUPPORTED);
        }
        if ffi::array_str(&info.application_info.application_name)?.is_empty() {
            return Err(xr::Result::ERROR_NAME_INVALID);
        }
        // SAFETY: enabled_extension_count strings per the spec's valid usage.
        let names =
            unsafe { ffi::slice(info.enabled_extension_names, info.enabled_extension_count) }?;
        let mut exts = Exts::default();
        for &n in names {
            // SAFETY: each is a NUL-terminated string.
            match unsafe { ffi::cstr(n) }? {
                "XR_KHR_vulkan_enable2" => exts.vulkan2 = true,
                "XR_EXT_hand_tracking" => exts.hand_tracking = true,
                "XR_KHR_composition_layer_depth" => exts.depth = true,
                "XR_EXT_debug_utils" => exts.debug_utils = true,
                "XR_KHR_convert_timespec_time" => exts.timespec = true,
                _ => return Err(xr::Result::ERROR_EXTENSION_NOT_PRESENT),
            }
        }
        let script = match Script::from_env() {
            Ok(s) => s,
            Err(line) => {
                eprintln!("{line}");
                // A messenger chained here receives messages about instance creation.
                // SAFETY: the app's next chain.
                let chained: Option<&xr::DebugUtilsMessengerCreateInfoEXT> =
                    unsafe { ffi::find_in(info.next) };
                if let Some(m) = chained
                    .filter(|_| exts.debug_utils)
                    .and_then(|c| MessengerData::from_info(0, c))
                {
                    runtime_message(&[m], xr::DebugUtilsMessageSeverityFlagsEXT::ERROR, &line);
                }
                return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
            }
        };
        let out_dir = std::env::var_os("GRASPXR_XR_OUT")
            .filter(|p| !p.is_empty())
            .map(std::path::PathBuf::from);
        let log = match &out_dir {
            Some(d) => match EventsLog::open(d) {
                Ok(l) => Some(l),
                Err(e) => {
                    eprintln!(
                        "graspxr-xr-runtime: {}: cannot create events.jsonl: {e}",
                        d.display()
                    );
                    return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
                }
            },
            None => None,
        };
        let mut rt = state::lock();
        let h = rt.new_handle();
        rt.instances.insert(
            h,
            InstanceData {
                exts,
                script: Arc::new(script),
                out_dir,
                log,
                events: VecDeque::new(),
                suggested: HashMap::new(),
                vk: InstanceVk::default(),
                last_t: 0.0,
                last_frame: 0,
            },
        );
        *out = xr::Instance::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn destroy_instance(instance: xr::Instance) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let ih = instance.into_raw();
        rt.instance(instance)?;
        let sessions: Vec<u64> = rt
            .sessions
            .iter()
            .filter(|(_, s)| s.instance == ih)
            .map(|(&k, _)| k)
            .collect();
        for s in sessions {
            destroy_session_in(&mut rt, s);
        }
        rt.actions.retain(|_, a| a.instance != ih);
        rt.action_sets.retain(|_, a| a.instance != ih);
        rt.messengers.retain(|_, m| m.instance != ih);
        if let Some(mut inst) = rt.instances.remove(&ih) {
            let (t, f) = (inst.last_t, inst.last_frame);
            inst.log(t, f, serde_json::json!({"event": "instance_destroyed"}));
        }
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn get_instance_properties(
    instance: xr::Instance,
    props: *mut xr::InstanceProperties,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().instance(instance)?;
        // SAFETY: app-provided output structure, type-checked.
        let p = unsafe { ffi::output(props) }?;
        p.runtime_version = xr::Version::new(0, 1, 0);
        ffi::write_str(&mut p.runtime_name, RUNTIME_NAME);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn get_system(
    instance: xr::Instance,
    info: *const xr::SystemGetInfo,
    id: *mut xr::SystemId,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().instance(instance)?;
        // SAFETY: app-provided input structure, type-checked; output checked for null.
        let (info, id) = unsafe { (ffi::input(info)?, ffi::out_ptr(id)?) };
        match info.form_factor {
            xr::FormFactor::HEAD_MOUNTED_DISPLAY => {
                *id = xr::SystemId::from_raw(SYSTEM_ID);
                Ok(xr::Result::SUCCESS)
            }
            xr::FormFactor::HANDHELD_DISPLAY => Err(xr::Result::ERROR_FORM_FACTOR_UNSUPPORTED),
            _ => Err(xr::Result::ERROR_VALIDATION_FAILURE),
        }
    })
}

pub(crate) extern "system" fn get_system_properties(
    instance: xr::Instance,
    system: xr::SystemId,
    props: *mut xr::SystemProperties,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let exts = rt.instance(instance)?.exts;
        if system.into_raw() != SYSTEM_ID {
            return Err(xr::Result::ERROR_SYSTEM_INVALID);
        }
        // SAFETY: app-provided output structure, type-checked.
        let p = unsafe { ffi::output(props) }?;
        p.system_id = system;
        p.vendor_id = 0;
        ffi::write_str(&mut p.system_name, SYSTEM_NAME);
        p.graphics_properties = xr::SystemGraphicsProperties {
            max_swapchain_image_height: 4096,
            max_swapchain_image_width: 4096,
            max_layer_count: crate::frame::MAX_LAYERS,
        };
        p.tracking_properties = xr::SystemTrackingProperties {
            orientation_tracking: xr::TRUE,
            position_tracking: xr::TRUE,
        };
        // SAFETY: the app's output next chain.
        let hand: Option<&mut xr::SystemHandTrackingPropertiesEXT> =
            unsafe { ffi::find_out(p.next) };
        if let Some(h) = hand.filter(|_| exts.hand_tracking) {
            h.supports_hand_tracking = xr_bool(true);
        }
        Ok(xr::Result::SUCCESS)
    })
}

/// Writes a name into a fixed-size buffer the app passes (e.g. XR_MAX_RESULT_STRING_SIZE).
///
/// # Safety
/// `buf` must be null or hold `n` writable chars.
unsafe fn write_name(buf: *mut c_char, n: usize, s: &str) -> ffi::XrResult<xr::Result> {
    if buf.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: per the caller.
    ffi::write_str(unsafe { std::slice::from_raw_parts_mut(buf, n) }, s);
    Ok(xr::Result::SUCCESS)
}

pub(crate) extern "system" fn result_to_string(
    instance: xr::Instance,
    value: xr::Result,
    buf: *mut c_char,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().instance(instance)?;
        let d = format!("{value:?}");
        let name = if d.starts_with(|c: char| c.is_ascii_alphabetic()) {
            format!("XR_{d}")
        } else if value.into_raw() >= 0 {
            format!("XR_UNKNOWN_SUCCESS_{}", value.into_raw())
        } else {
            format!("XR_UNKNOWN_FAILURE_{}", value.into_raw())
        };
        // SAFETY: the spec's buffer is XR_MAX_RESULT_STRING_SIZE chars.
        unsafe { write_name(buf, xr::MAX_RESULT_STRING_SIZE, &name) }
    })
}

pub(crate) extern "system" fn structure_type_to_string(
    instance: xr::Instance,
    value: xr::StructureType,
    buf: *mut c_char,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().instance(instance)?;
        let d = format!("{value:?}");
        let name = if d.starts_with(|c: char| c.is_ascii_alphabetic()) {
            format!("XR_TYPE_{d}")
        } else {
            format!("XR_UNKNOWN_STRUCTURE_TYPE_{}", value.into_raw())
        };
        // SAFETY: the spec's buffer is XR_MAX_STRUCTURE_NAME_SIZE chars.
        unsafe { write_name(buf, xr::MAX_STRUCTURE_NAME_SIZE, &name) }
    })
}

pub(crate) extern "system" fn convert_timespec_to_time(
    instance: xr::Instance,
    ts: *const libc::timespec,
    time: *mut xr::Time,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().instance(instance)?;
        if ts.is_null() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        // SAFETY: non-null timespec from the app; output checked for null.
        let (ts, out) = unsafe { (&*ts, ffi::out_ptr(time)?) };
        let t = timespec_to_ns(ts);
        if t <= 0 {
            return Err(xr::Result::ERROR_TIME_INVALID);
        }
        *out = xr::Time::from_nanos(t);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn convert_time_to_timespec(
    instance: xr::Instance,
    time: xr::Time,
    ts: *mut libc::timespec,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().instance(instance)?;
        // SAFETY: checked for null.
        let out = unsafe { ffi::out_ptr(ts) }?;
        if time.as_nanos() <= 0 {
            return Err(xr::Result::ERROR_TIME_INVALID);
        }
        *out = ns_to_timespec(time.as_nanos());
        Ok(xr::Result::SUCCESS)
    })
}
