//! The OpenXR instance and the headset system: what the runtime offers and what we enable.
//!
//! Required: XR_KHR_vulkan_enable2 (the runtime makes the Vulkan objects). Optional, used
//! when offered: XR_EXT_hand_tracking (the `xr-hands` device), XR_KHR_composition_layer_depth
//! (depth for the compositor's reprojection), XR_EXT_debug_utils (runtime and validation-
//! layer messages are counted and logged, so tests can demand zero), and
//! XR_KHR_convert_timespec_time (XrTime ↔ the monotonic clock the loop uses).
#![allow(unsafe_code)] // the OpenXR interop zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::{XrError, XrResultExt};
use openxr as xr;
use openxr::sys::Handle as _;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

#[derive(Clone, Debug, Default)]
pub struct XrSystemOptions {
    /// API layers to enable (e.g. `XR_APILAYER_LUNARG_core_validation`); the loader also
    /// honours `XR_ENABLE_API_LAYERS`.
    pub layers: Vec<String>,
}

/// Messages the runtime and the API layers sent through XR_EXT_debug_utils.
#[derive(Debug, Default)]
pub struct XrMessageCounts {
    pub errors: AtomicU32,
    pub warnings: AtomicU32,
}

/// A snapshot of [`XrMessageCounts`], for reports.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct XrMessages {
    pub errors: u32,
    pub warnings: u32,
}

pub struct XrSystem {
    pub instance: xr::Instance,
    pub system: xr::SystemId,
    pub runtime_name: String,
    pub system_name: String,
    pub hand_tracking: bool,
    pub depth_layer: bool,
    pub timespec_time: bool,
    pub recommended: [u32; 2],
    counts: Arc<XrMessageCounts>,
    messenger: openxr::sys::DebugUtilsMessengerEXT,
    // Keeps the loader loaded for the instance's life.
    _entry: xr::Entry,
}

/// Counts and logs one XR_EXT_debug_utils message.
unsafe extern "system" fn on_message(
    severity: openxr::sys::DebugUtilsMessageSeverityFlagsEXT,
    _types: openxr::sys::DebugUtilsMessageTypeFlagsEXT,
    data: *const openxr::sys::DebugUtilsMessengerCallbackDataEXT,
    user: *mut std::ffi::c_void,
) -> openxr::sys::Bool32 {
    use openxr::sys::DebugUtilsMessageSeverityFlagsEXT as Sev;
    // SAFETY: user is the Arc<XrMessageCounts> pointer registered with the messenger, which
    // the XrSystem keeps alive until after the messenger is destroyed.
    let counts = unsafe { &*(user as *const XrMessageCounts) };
    // SAFETY: the runtime passes a valid callback struct whose strings live for the call.
    let text = unsafe {
        data.as_ref()
            .filter(|d| !d.message.is_null())
            .map(|d| {
                std::ffi::CStr::from_ptr(d.message)
                    .to_string_lossy()
                    .into_owned()
            })
            .unwrap_or_default()
    };
    if severity.contains(Sev::ERROR) {
        counts.errors.fetch_add(1, Ordering::Relaxed);
        log::error!("OpenXR: {text}");
    } else if severity.contains(Sev::WARNING) {
        counts.warnings.fetch_add(1, Ordering::Relaxed);
        log::warn!("OpenXR: {text}");
    } else {
        log::debug!("OpenXR: {text}");
    }
    openxr::sys::FALSE
}

impl XrSystem {
    /// Loads the system's OpenXR loader, creates the instance and finds the headset. Each
    /// way this fails on a machine without a headset is its own one-line error, so `run`
    /// can say why it falls back to the desktop window.
    pub fn open(opts: &XrSystemOptions) -> Result<Self, XrError> {
        // SAFETY: loading the Khronos loader runs its initialisers; the openxr crate's
        // documented way to use its `loaded` feature.
        let entry =
            unsafe { xr::Entry::load(&()) }.map_err(|e| XrError::NoLoader(e.to_string()))?;
        let available = entry.enumerate_extensions().map_err(|e| match e {
            openxr::sys::Result::ERROR_RUNTIME_UNAVAILABLE
            | openxr::sys::Result::ERROR_RUNTIME_FAILURE
            | openxr::sys::Result::ERROR_INSTANCE_LOST => XrError::NoRuntime(e.to_string()),
            e => XrError::Call {
                call: "xrEnumerateInstanceExtensionProperties",
                result: e,
            },
        })?;
        if !available.khr_vulkan_enable2 {
            return Err(XrError::Missing("XR_KHR_vulkan_enable2"));
        }
        let mut wanted = xr::ExtensionSet::default();
        wanted.khr_vulkan_enable2 = true;
        wanted.ext_hand_tracking = available.ext_hand_tracking;
        wanted.khr_composition_layer_depth = available.khr_composition_layer_depth;
        wanted.ext_debug_utils = available.ext_debug_utils;
        wanted.khr_convert_timespec_time = available.khr_convert_timespec_time;
        let layers: Vec<&str> = opts.layers.iter().map(String::as_str).collect();
        let instance = entry
            .create_instance(
                &xr::ApplicationInfo {
                    application_name: "graspxr",
                    application_version: 1,
                    engine_name: "graspxr",
                    engine_version: 1,
                    api_version: xr::Version::new(1, 0, 0),
                },
                &wanted,
                &layers,
                &(),
            )
            .map_err(|e| match e {
                openxr::sys::Result::ERROR_RUNTIME_UNAVAILABLE
                | openxr::sys::Result::ERROR_RUNTIME_FAILURE
                | openxr::sys::Result::ERROR_INITIALIZATION_FAILED => {
                    XrError::NoRuntime(e.to_string())
                }
                e => XrError::Call {
                    call: "xrCreateInstance",
                    result: e,
                },
            })?;
        let counts = Arc::new(XrMessageCounts::default());
        let messenger = if wanted.ext_debug_utils {
            Self::create_messenger(&instance, &counts)
        } else {
            openxr::sys::DebugUtilsMessengerEXT::NULL
        };
        let props = instance.properties().call("xrGetInstanceProperties")?;
        let system = instance
            .system(xr::FormFactor::HEAD_MOUNTED_DISPLAY)
            .map_err(|e| match e {
                openxr::sys::Result::ERROR_FORM_FACTOR_UNAVAILABLE
                | openxr::sys::Result::ERROR_FORM_FACTOR_UNSUPPORTED => {
                    XrError::NoHeadset(e.to_string())
                }
                e => XrError::Call {
                    call: "xrGetSystem",
                    result: e,
                },
            })?;
        let sys_props = instance
            .system_properties(system)
            .call("xrGetSystemProperties")?;
        let hand_tracking = wanted.ext_hand_tracking
            && instance
                .supports_hand_tracking(system)
                .call("xrGetSystemProperties")?;
        let views = instance
            .enumerate_view_configuration_views(system, xr::ViewConfigurationType::PRIMARY_STEREO)
            .call("xrEnumerateViewConfigurationViews")?;
        if views.len() != 2 {
            return Err(XrError::Invalid(format!(
                "the headset has {} views in its primary stereo configuration, 2 are needed",
                views.len()
            )));
        }
        let blend = instance
            .enumerate_environment_blend_modes(system, xr::ViewConfigurationType::PRIMARY_STEREO)
            .call("xrEnumerateEnvironmentBlendModes")?;
        if !blend.contains(&xr::EnvironmentBlendMode::OPAQUE) {
            return Err(XrError::Missing("the OPAQUE environment blend mode"));
        }
        Ok(Self {
            instance,
            system,
            runtime_name: props.runtime_name,
            system_name: sys_props.system_name,
            hand_tracking,
            depth_layer: wanted.khr_composition_layer_depth,
            timespec_time: wanted.khr_convert_timespec_time,
            recommended: [
                views[0].recommended_image_rect_width,
                views[0].recommended_image_rect_height,
            ],
            counts,
            messenger,
            _entry: entry,
        })
    }

    fn create_messenger(
        instance: &xr::Instance,
        counts: &Arc<XrMessageCounts>,
    ) -> openxr::sys::DebugUtilsMessengerEXT {
        use openxr::sys;
        let Some(du) = instance.exts().ext_debug_utils.as_ref() else {
            return sys::DebugUtilsMessengerEXT::NULL;
        };
        let info = sys::DebugUtilsMessengerCreateInfoEXT {
            ty: sys::DebugUtilsMessengerCreateInfoEXT::TYPE,
            next: std::ptr::null(),
            message_severities: sys::DebugUtilsMessageSeverityFlagsEXT::ERROR
                | sys::DebugUtilsMessageSeverityFlagsEXT::WARNING
                | sys::DebugUtilsMessageSeverityFlagsEXT::INFO,
            message_types: sys::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | sys::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | sys::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE
                | sys::DebugUtilsMessageTypeFlagsEXT::CONFORMANCE,
            user_callback: Some(on_message),
            user_data: Arc::as_ptr(counts) as *mut std::ffi::c_void,
        };
        let mut messenger = sys::DebugUtilsMessengerEXT::NULL;
        // SAFETY: the instance has XR_EXT_debug_utils enabled (the table exists); info and
        // the counts it points to outlive the messenger (destroyed in Drop before them).
        let r =
            unsafe { (du.create_debug_utils_messenger)(instance.as_raw(), &info, &mut messenger) };
        if r != sys::Result::SUCCESS {
            log::warn!("OpenXR debug messenger: {r}");
            return sys::DebugUtilsMessengerEXT::NULL;
        }
        messenger
    }

    /// The session on the runtime-made GPU context `ctx` (from [`super::vulkan::context`]).
    /// The caller keeps `ctx` alive until the session and everything made from it is gone.
    #[allow(clippy::type_complexity)]
    pub fn create_session(
        &self,
        ctx: &crate::gpu::GpuContext,
    ) -> Result<
        (
            xr::Session<xr::Vulkan>,
            xr::FrameWaiter,
            xr::FrameStream<xr::Vulkan>,
        ),
        XrError,
    > {
        use ash::vk::Handle;
        let info = xr::vulkan::SessionCreateInfo {
            instance: ctx.instance().handle().as_raw() as _,
            physical_device: ctx.physical_device().as_raw() as _,
            device: ctx.device().handle().as_raw() as _,
            queue_family_index: ctx.queue_family(),
            queue_index: 0,
        };
        // SAFETY: the Vulkan handles are those the runtime made for this system
        // (xrCreateVulkanInstanceKHR/DeviceKHR through `ctx`), alive as the caller keeps ctx.
        unsafe {
            self.instance
                .create_session::<xr::Vulkan>(self.system, &info)
        }
        .call("xrCreateSession")
    }

    /// Runtime and API-layer messages seen so far.
    pub fn messages(&self) -> XrMessages {
        XrMessages {
            errors: self.counts.errors.load(Ordering::Relaxed),
            warnings: self.counts.warnings.load(Ordering::Relaxed),
        }
    }

    /// The current time on the runtime's clock (needs XR_KHR_convert_timespec_time; falls
    /// back to `None`).
    pub fn now(&self) -> Option<xr::Time> {
        if self.timespec_time {
            self.instance.now().ok()
        } else {
            None
        }
    }
}

impl Drop for XrSystem {
    fn drop(&mut self) {
        if self.messenger != openxr::sys::DebugUtilsMessengerEXT::NULL
            && let Some(du) = self.instance.exts().ext_debug_utils.as_ref()
        {
            // SAFETY: the messenger was created on this instance and is destroyed once.
            unsafe { (du.destroy_debug_utils_messenger)(self.messenger) };
        }
    }
}
