//! Views of images the program does not own: an OpenXR runtime's swapchain images.
//!
//! The runtime creates, owns and destroys those images; the renderer only needs a view to
//! resolve into. The view holds the device alive and is destroyed before the swapchain is
//! (its owner drops the views first, after the GPU is idle).
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::context::{GpuContext, Shared};
use super::image::create_view;
use super::{GpuError, RenderTarget};
use ash::vk;
use std::sync::Arc;

pub struct ExternalView {
    shared: Arc<Shared>,
    image: vk::Image,
    view: vk::ImageView,
    format: vk::Format,
    extent: vk::Extent2D,
    layers: u32,
}

impl ExternalView {
    /// A view of all `layers` of `image`, which must be a live image of `format` on this
    /// context's device (the runtime made it on the device the context handed it).
    pub fn new(
        ctx: &GpuContext,
        image: vk::Image,
        format: vk::Format,
        extent: vk::Extent2D,
        layers: u32,
    ) -> Result<Self, GpuError> {
        let view = create_view(&ctx.shared.device, image, format, layers)?;
        Ok(Self {
            shared: ctx.shared.clone(),
            image,
            view,
            format,
            extent,
            layers,
        })
    }

    pub fn image(&self) -> vk::Image {
        self.image
    }

    pub fn view(&self) -> vk::ImageView {
        self.view
    }

    pub fn format(&self) -> vk::Format {
        self.format
    }

    /// As a colour render target in the OpenXR hand-over layout: the runtime gives images
    /// in COLOR_ATTACHMENT_OPTIMAL and wants them back so (XR_KHR_vulkan_enable2).
    pub fn xr_colour_target(&self) -> RenderTarget {
        RenderTarget {
            image: self.image,
            view: self.view,
            format: self.format,
            extent: self.extent,
            layers: self.layers,
            initial_layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            final_layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        }
    }
}

impl Drop for ExternalView {
    fn drop(&mut self) {
        // SAFETY: the owner idles the GPU before dropping views; the image itself belongs
        // to the runtime and is not touched.
        unsafe { self.shared.device.destroy_image_view(self.view, None) };
    }
}
