//! What the renderer draws into: an image it is handed, not one it owns.
//!
//! The offscreen target ([`super::offscreen`]) owns its image and reads it back; a window
//! swapchain image (winit) or an OpenXR swapchain image (one 2-layer array image for both
//! eyes) is wrapped in a [`RenderTarget`] by its owner the same way, so every pass has one
//! code path. The renderer keeps its own multisampled colour and depth attachments sized to
//! the target and resolves into the target's image; the target only names the layouts it is
//! handed over in and must be left in.

use ash::vk;

#[derive(Clone, Copy, Debug)]
pub struct RenderTarget {
    pub image: vk::Image,
    /// A view of all `layers` layers (2D array when `layers > 1`).
    pub view: vk::ImageView,
    /// Colour format; an `_SRGB` format makes the hardware encode linear shading output.
    pub format: vk::Format,
    pub extent: vk::Extent2D,
    /// 1 for mono, 2 for multiview stereo (layer i = view i).
    pub layers: u32,
    /// The layout the image is in when handed over (UNDEFINED: contents may be discarded).
    pub initial_layout: vk::ImageLayout,
    /// The layout to leave it in: TRANSFER_SRC_OPTIMAL (readback), PRESENT_SRC_KHR
    /// (swapchain) or COLOR_ATTACHMENT_OPTIMAL (OpenXR releases images in that layout).
    pub final_layout: vk::ImageLayout,
}

impl RenderTarget {
    /// The stage and access of the first use after rendering, for the closing barrier.
    pub fn final_use(&self) -> (vk::PipelineStageFlags2, vk::AccessFlags2) {
        match self.final_layout {
            vk::ImageLayout::TRANSFER_SRC_OPTIMAL => (
                vk::PipelineStageFlags2::COPY,
                vk::AccessFlags2::TRANSFER_READ,
            ),
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL => (
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE | vk::AccessFlags2::COLOR_ATTACHMENT_READ,
            ),
            vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL => (
                vk::PipelineStageFlags2::FRAGMENT_SHADER,
                vk::AccessFlags2::SHADER_SAMPLED_READ,
            ),
            // Presentation: the semaphore wait orders it; no stage after.
            _ => (vk::PipelineStageFlags2::NONE, vk::AccessFlags2::NONE),
        }
    }
}
