//! XR_EXT_debug_utils: messengers are stored and receive the app's own submitted
//! messages and the runtime's (e.g. a bad script, chained at xrCreateInstance).

use crate::ffi;
use crate::state;
use openxr_sys as xr;
use openxr_sys::Handle as _;
use std::ffi::{CString, c_void};

#[derive(Clone)]
pub(crate) struct MessengerData {
    pub(crate) instance: u64,
    severities: xr::DebugUtilsMessageSeverityFlagsEXT,
    types: xr::DebugUtilsMessageTypeFlagsEXT,
    callback: xr::pfn::DebugUtilsMessengerCallbackEXT,
    /// The app's user data pointer, kept as an integer (it is only handed back).
    user_data: usize,
}

impl MessengerData {
    pub(crate) fn from_info(
        instance: u64,
        info: &xr::DebugUtilsMessengerCreateInfoEXT,
    ) -> Option<MessengerData> {
        Some(MessengerData {
            instance,
            severities: info.message_severities,
            types: info.message_types,
            callback: info.user_callback?,
            user_data: info.user_data as usize,
        })
    }

    fn wants(
        &self,
        sev: xr::DebugUtilsMessageSeverityFlagsEXT,
        ty: xr::DebugUtilsMessageTypeFlagsEXT,
    ) -> bool {
        self.severities.intersects(sev) && self.types.intersects(ty)
    }
}

/// Calls each messenger that wants the message. Call without holding the runtime lock.
pub(crate) fn deliver(
    list: &[MessengerData],
    sev: xr::DebugUtilsMessageSeverityFlagsEXT,
    ty: xr::DebugUtilsMessageTypeFlagsEXT,
    data: &xr::DebugUtilsMessengerCallbackDataEXT,
) {
    for m in list.iter().filter(|m| m.wants(sev, ty)) {
        // SAFETY: the app's callback with a valid callback-data struct and its own user data.
        unsafe { (m.callback)(sev, ty, data, m.user_data as *mut c_void) };
    }
}

/// A runtime-originated message.
pub(crate) fn runtime_message(
    list: &[MessengerData],
    sev: xr::DebugUtilsMessageSeverityFlagsEXT,
    msg: &str,
) {
    let id = c"graspxr-xr-runtime";
    let text = CString::new(msg.replace('\0', " ")).unwrap_or_default();
    let data = xr::DebugUtilsMessengerCallbackDataEXT {
        ty: xr::DebugUtilsMessengerCallbackDataEXT::TYPE,
        next: std::ptr::null(),
        message_id: id.as_ptr(),
        function_name: std::ptr::null(),
        message: text.as_ptr(),
        object_count: 0,
        objects: std::ptr::null_mut(),
        session_label_count: 0,
        session_labels: std::ptr::null_mut(),
    };
    deliver(list, sev, xr::DebugUtilsMessageTypeFlagsEXT::GENERAL, &data);
}

pub(crate) extern "system" fn create_messenger(
    instance: xr::Instance,
    info: *const xr::DebugUtilsMessengerCreateInfoEXT,
    out: *mut xr::DebugUtilsMessengerEXT,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.instance(instance)?;
        // SAFETY: app-provided input structure, type-checked; output checked for null.
        let (info, out) = unsafe { (ffi::input(info)?, ffi::out_ptr(out)?) };
        let m = MessengerData::from_info(instance.into_raw(), info)
            .ok_or(xr::Result::ERROR_VALIDATION_FAILURE)?;
        let h = rt.new_handle();
        rt.messengers.insert(h, m);
        *out = xr::DebugUtilsMessengerEXT::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn destroy_messenger(m: xr::DebugUtilsMessengerEXT) -> xr::Result {
    ffi::guard(|| {
        state::lock()
            .messengers
            .remove(&m.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn submit_message(
    instance: xr::Instance,
    sev: xr::DebugUtilsMessageSeverityFlagsEXT,
    ty: xr::DebugUtilsMessageTypeFlagsEXT,
    data: *const xr::DebugUtilsMessengerCallbackDataEXT,
) -> xr::Result {
    ffi::guard(|| {
        let list: Vec<MessengerData> = {
            let mut rt = state::lock();
            rt.instance(instance)?;
            rt.messengers
                .values()
                .filter(|m| m.instance == instance.into_raw())
                .cloned()
                .collect()
        };
        // SAFETY: app-provided input structure, type-checked.
        let data = unsafe { ffi::input(data) }?;
        deliver(&list, sev, ty, data);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn set_object_name(
    instance: xr::Instance,
    info: *const xr::DebugUtilsObjectNameInfoEXT,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().instance(instance)?;
        // SAFETY: app-provided input structure, type-checked.
        unsafe { ffi::input(info) }?;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn begin_label_region(
    session: xr::Session,
    info: *const xr::DebugUtilsLabelEXT,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().session(session)?;
        // SAFETY: app-provided input structure, type-checked.
        unsafe { ffi::input(info) }?;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn end_label_region(session: xr::Session) -> xr::Result {
    ffi::guard(|| {
        state::lock().session(session)?;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn insert_label(
    session: xr::Session,
    info: *const xr::DebugUtilsLabelEXT,
) -> xr::Result {
    ffi::guard(|| {
        state::lock().session(session)?;
        // SAFETY: app-provided input structure, type-checked.
        unsafe { ffi::input(info) }?;
        Ok(xr::Result::SUCCESS)
    })
}
