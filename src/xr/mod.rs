//! The headset: OpenXR instance and system, the session's state machine, swapchains the
//! renderer draws into, actions and hand tracking, and the frame's composition layers.
//!
//! The runtime makes the Vulkan instance and device (XR_KHR_vulkan_enable2, [`vulkan`]), so
//! the renderer runs on the GPU the headset is wired to; colour and depth swapchains are
//! 2-layer arrays drawn by the renderer's multiview pass in the hand-over layouts the
//! extension prescribes ([`swapchains`]). Input ([`input`]) becomes fingertip samples for
//! the real-time loop's `xr-hands`/`xr-controllers` devices and pointer events for the
//! panel on a quad layer ([`panel_quad`]). Nothing here touches the loop's internals: the
//! headset app (`app::headset`) reads snapshots like the desktop window does.
//!
//! `unsafe` is allowed only in the files that call the FFI (the OpenXR/Vulkan interop zone,
//! DESIGN §2: `system`, `vulkan`, `frame_end`), where raw handles cross between the openxr and
//! ash crates and the depth layer is chained by pointer; each of those files opts in itself
//! and denies `unsafe` blocks without a `// SAFETY:` line.

pub mod frame_end;
pub mod input;
pub mod lifecycle;
pub mod panel_quad;
pub mod swapchains;
pub mod system;
pub mod tracked;
pub mod views;
pub mod vulkan;

pub use lifecycle::{Lifecycle, Phase, Step};
pub use system::{XrSystem, XrSystemOptions};

/// Why the headset path failed. One line, naming the fix.
#[derive(Debug, thiserror::Error)]
pub enum XrError {
    #[error(
        "no OpenXR loader ({0}); install it (apt-get install libopenxr-loader1) to use a headset"
    )]
    NoLoader(String),
    #[error(
        "no OpenXR runtime answered ({0}); start the headset's runtime (Monado, SteamVR, …) or point XR_RUNTIME_JSON at one (a preview without a headset: xr-runtime/README.md)"
    )]
    NoRuntime(String),
    #[error(
        "the OpenXR runtime sees no headset ({0}); connect it, switch it on and check the runtime's status"
    )]
    NoHeadset(String),
    #[error("the OpenXR runtime lacks {0}, which graspxr needs; update the runtime")]
    Missing(&'static str),
    #[error("OpenXR call {call} failed: {result}")]
    Call {
        call: &'static str,
        result: openxr::sys::Result,
    },
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    #[error("{0}")]
    Invalid(String),
}

/// Maps an OpenXR error to [`XrError::Call`] naming the call.
pub(crate) trait XrResultExt<T> {
    fn call(self, name: &'static str) -> Result<T, XrError>;
}

impl<T> XrResultExt<T> for Result<T, openxr::sys::Result> {
    fn call(self, name: &'static str) -> Result<T, XrError> {
        self.map_err(|result| XrError::Call { call: name, result })
    }
}
