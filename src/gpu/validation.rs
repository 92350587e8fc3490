//! The debug-utils messenger: routes validation-layer and driver messages to `log` and
//! counts errors and warnings, so tests can assert a run produced none (DESIGN §5: "a test
//! fails on any validation error").
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use ash::vk;
use std::ffi::CStr;
use std::sync::atomic::{AtomicU64, Ordering};

/// Message counts since the context was created.
#[derive(Debug, Default)]
pub struct Counters {
    pub errors: AtomicU64,
    pub warnings: AtomicU64,
}

/// A snapshot of [`Counters`].
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct ValidationCounts {
    pub errors: u64,
    pub warnings: u64,
    /// Whether the Khronos validation layer is actually enabled (counts are only
    /// meaningful then).
    pub layer_enabled: bool,
}

impl Counters {
    pub fn snapshot(&self, layer_enabled: bool) -> ValidationCounts {
        ValidationCounts {
            errors: self.errors.load(Ordering::Relaxed),
            warnings: self.warnings.load(Ordering::Relaxed),
            layer_enabled,
        }
    }
}

/// The messenger callback. `user_data` is a `*const Counters` owned by the context, which
/// destroys the messenger before freeing the counters.
pub(crate) unsafe extern "system" fn callback(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    kind: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    user_data: *mut std::ffi::c_void,
) -> vk::Bool32 {
    // SAFETY: the loader passes a valid callback-data pointer for the duration of the call;
    // p_message is a NUL-terminated string when non-null.
    let message = unsafe {
        data.as_ref()
            .and_then(|d| (!d.p_message.is_null()).then(|| CStr::from_ptr(d.p_message)))
            .map(|m| m.to_string_lossy().into_owned())
            .unwrap_or_default()
    };
    // SAFETY: user_data is the context's boxed Counters, alive while the messenger exists.
    let counters = unsafe { (user_data as *const Counters).as_ref() };
    // The loader reports some of its own housekeeping as "general" warnings (e.g. about
    // layers it found twice); only validation and performance messages count.
    let counted = kind.intersects(
        vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
            | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
    );
    if !counted {
        // Loader housekeeping ("found no drivers" before a NoDevice error that says the
        // same in one line; layer manifests) is for `RUST_LOG=info` readers only.
        log::info!(target: "vulkan", "{message}");
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        log::error!(target: "vulkan", "{message}");
        if let Some(c) = counters {
            c.errors.fetch_add(1, Ordering::Relaxed);
        }
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::WARNING) {
        log::warn!(target: "vulkan", "{message}");
        if let Some(c) = counters {
            c.warnings.fetch_add(1, Ordering::Relaxed);
        }
    } else if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::INFO) {
        log::debug!(target: "vulkan", "{message}");
    } else {
        log::trace!(target: "vulkan", "{message}");
    }
    vk::FALSE
}

#[cfg(test)]
mod tests {
    use crate::gpu::{ContextOptions, GpuContext};
    use ash::vk;

    /// The zero-message assertions of the rendering tests mean something only if a real
    /// validation error is counted: provoke one (a zero-sized buffer, VUID-VkBufferCreateInfo-
    /// size-00912) and watch the error count rise.
    #[test]
    fn a_provoked_validation_error_is_counted() {
        let ctx = match GpuContext::new(&ContextOptions {
            validation: true,
            pipeline_cache_path: None,
            window_display: None,
        }) {
            Ok(c) => c,
            Err(e) if e.is_unavailable() => {
                eprintln!("a_provoked_validation_error_is_counted: skipped, no Vulkan: {e}");
                return;
            }
            Err(e) => panic!("{e}"),
        };
        assert!(ctx.validation_enabled(), "install vulkan-validationlayers");
        let before = ctx.validation_counts();
        assert_eq!(before.errors, 0);
        let info = vk::BufferCreateInfo::default()
            .size(0)
            .usage(vk::BufferUsageFlags::UNIFORM_BUFFER);
        // SAFETY: deliberately invalid create info (size 0); lavapipe tolerates it and the
        // layer reports it. The buffer, if made, is destroyed before the context.
        let made = unsafe { ctx.device().create_buffer(&info, None) };
        if let Ok(b) = made {
            // SAFETY: the buffer is unused.
            unsafe { ctx.device().destroy_buffer(b, None) };
        }
        let after = ctx.validation_counts();
        assert!(
            after.errors > before.errors,
            "the layer's error was not counted: {after:?}"
        );
    }
}
