//! The GPU layer: every `ash` call of the program lives here, behind a safe API (DESIGN §2).
//!
//! Resources hold an `Arc` of the device they were made on ([`context::Shared`]), so they
//! can be dropped in any order and always before the device. The renderer above works with
//! [`RenderTarget`]s it does not own: the offscreen target here, and later a window
//! swapchain image or an OpenXR swapchain image (2-layer array) wrapped the same way.
//!
//! `unsafe` is allowed only in the files of this module that call Vulkan (the crate denies it
//! in Cargo.toml `[lints]`); each opts in itself and denies `unsafe` blocks without a
//! `// SAFETY:` comment saying why the Vulkan rules hold.

pub mod buffer;
pub mod commands;
pub mod context;
pub mod descriptors;
pub mod external;
pub mod image;
pub mod memory;
pub mod offscreen;
pub mod pipeline;
pub mod recorder;
pub mod shader;
pub mod swapchain;
pub mod target;
pub mod validation;

pub use ash::vk;
pub use buffer::Buffer;
pub use context::{ContextOptions, GpuContext, VulkanCreator};
pub use image::{Image, ImageDesc, Texture};
pub use offscreen::OffscreenTarget;
pub use pipeline::{Pipeline, PipelineDesc, VertexLayout};
pub use target::RenderTarget;
pub use validation::ValidationCounts;

/// Why the GPU layer failed. The messages are one line and name the fix where there is one.
#[derive(Debug, thiserror::Error)]
pub enum GpuError {
    /// No Vulkan loader (libvulkan.so.1) could be opened.
    #[error(
        "no Vulkan loader found ({0}); install one: apt-get install libvulkan1 mesa-vulkan-drivers"
    )]
    NoLoader(String),
    /// The loader is there but no device with Vulkan 1.3 and the needed features is.
    #[error(
        "no usable Vulkan 1.3 device ({0}); install a driver, e.g. apt-get install mesa-vulkan-drivers (lavapipe)"
    )]
    NoDevice(String),
    #[error("Vulkan call {call} failed: {result}")]
    Vk {
        call: &'static str,
        result: vk::Result,
    },
    #[error("GPU memory: {0}")]
    Memory(String),
    #[error("{0}")]
    Invalid(String),
}

impl GpuError {
    /// Whether this error means "this machine has no Vulkan", as opposed to a bug or a
    /// driver failure: callers like `graspxr demo` then skip rendering with one line.
    pub fn is_unavailable(&self) -> bool {
        matches!(self, GpuError::NoLoader(_) | GpuError::NoDevice(_))
    }
}

/// Maps a `vk::Result` error to [`GpuError::Vk`] naming the call.
pub(crate) trait VkResultExt<T> {
    fn call(self, name: &'static str) -> Result<T, GpuError>;
}

impl<T> VkResultExt<T> for Result<T, vk::Result> {
    fn call(self, name: &'static str) -> Result<T, GpuError> {
        self.map_err(|result| GpuError::Vk { call: name, result })
    }
}
