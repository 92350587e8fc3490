//! The renderer (DESIGN §2): passes drawing into any target the GPU layer hands it
//! (offscreen image now; window swapchain and OpenXR swapchain images later), mono or
//! multiview stereo, with correct sRGB (linear shading into an `_SRGB` attachment) and
//! 4× MSAA resolved into the target.
//!
//! One pass per file: [`shadow_pass`], [`scene_pass`] (lit metallic-roughness objects),
//! [`hand_pass`] (GPU skinning), [`overlay_pass`], [`environment`] (the room and table the
//! headset stands the scene in). [`frame::FrameDesc`] is built from
//! snapshot data only, so nothing here reads `sim` or `rt` state.

pub mod anaglyph_pass;
pub mod camera;
pub mod environment;
pub mod frame;
pub mod hand_pass;
pub mod material;
pub mod mesh;
pub mod output;
pub mod overlay_pass;
pub mod renderer;
pub mod scene_pass;
pub mod shadow_pass;
pub mod uniforms;

pub use camera::{Camera, View};
pub use environment::Environment;
pub use frame::{FrameDesc, Layers, MeshId, OverlayKind, SceneBinding, SceneObject};
pub use material::{Material, TextureId};
pub use mesh::MeshData;
pub use renderer::{FrameTiming, Renderer, RendererOptions};

#[derive(Debug, thiserror::Error)]
pub enum RenderError {
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    #[error("render: {0}")]
    Invalid(String),
    #[error("{path}: {why}")]
    Io { path: String, why: String },
}

impl RenderError {
    /// No Vulkan on this machine (as opposed to a failure while rendering).
    pub fn is_unavailable(&self) -> bool {
        matches!(self, RenderError::Gpu(e) if e.is_unavailable())
    }
}
