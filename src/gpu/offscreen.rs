//! An offscreen target that owns its colour image (N layers) and reads it back to host
//! memory as RGBA8: `graspxr render`, tests and the benchmark draw into it.
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::buffer::Buffer;
use super::context::GpuContext;
use super::image::{Image, ImageDesc};
use super::memory::Location;
use super::target::RenderTarget;
use super::{GpuError, vk};

pub struct OffscreenTarget {
    image: Image,
    readback: Buffer,
}

impl OffscreenTarget {
    /// `layers` views of `width × height` in R8G8B8A8_SRGB (PNG's encoding, so the bytes
    /// read back are ready to write).
    pub fn new(ctx: &GpuContext, width: u32, height: u32, layers: u32) -> Result<Self, GpuError> {
        if width == 0 || height == 0 || layers == 0 {
            return Err(GpuError::Invalid(format!(
                "offscreen target {width}x{height}x{layers}"
            )));
        }
        let image = Image::new(
            ctx,
            "offscreen colour",
            ImageDesc {
                format: vk::Format::R8G8B8A8_SRGB,
                extent: vk::Extent2D { width, height },
                layers,
                samples: vk::SampleCountFlags::TYPE_1,
                // Sampled too: the window composites stereo pairs from it (anaglyph).
                usage: vk::ImageUsageFlags::COLOR_ATTACHMENT
                    | vk::ImageUsageFlags::TRANSFER_SRC
                    | vk::ImageUsageFlags::SAMPLED,
            },
        )?;
        let bytes = u64::from(width) * u64::from(height) * 4 * u64::from(layers);
        let readback = Buffer::new(
            ctx,
            "offscreen readback",
            bytes,
            vk::BufferUsageFlags::TRANSFER_DST,
            Location::GpuToCpu,
        )?;
        Ok(Self { image, readback })
    }

    pub fn target(&self) -> RenderTarget {
        RenderTarget {
            image: self.image.image,
            view: self.image.view,
            format: self.image.desc.format,
            extent: self.image.desc.extent,
            layers: self.image.desc.layers,
            initial_layout: vk::ImageLayout::UNDEFINED,
            final_layout: vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
        }
    }

    /// Records the copy of every layer into the readback buffer (layer i at offset
    /// i·w·h·4), after the renderer left the image in TRANSFER_SRC_OPTIMAL.
    pub fn record_readback(&self, ctx: &GpuContext, cmd: vk::CommandBuffer) {
        let d = ctx.device();
        let e = self.image.desc.extent;
        let regions: Vec<_> = (0..self.image.desc.layers)
            .map(|layer| {
                vk::BufferImageCopy::default()
                    .buffer_offset(u64::from(layer) * u64::from(e.width * e.height * 4))
                    .image_subresource(
                        vk::ImageSubresourceLayers::default()
                            .aspect_mask(vk::ImageAspectFlags::COLOR)
                            .base_array_layer(layer)
                            .layer_count(1),
                    )
                    .image_extent(vk::Extent3D {
                        width: e.width,
                        height: e.height,
                        depth: 1,
                    })
            })
            .collect();
        // SAFETY: cmd is recording; the image is in TRANSFER_SRC layout (the renderer's
        // closing barrier); the buffer holds all layers.
        unsafe {
            d.cmd_copy_image_to_buffer(
                cmd,
                self.image.image,
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                self.readback.handle(),
                &regions,
            )
        };
        super::commands::host_read_barrier(d, cmd, self.readback.handle());
    }

    /// The pixels of every layer, RGBA8 sRGB, rows top to bottom, layers one after
    /// another. Valid after the frame's fence was waited.
    pub fn pixels(&self) -> Result<&[u8], GpuError> {
        self.readback.read()
    }

    pub fn extent(&self) -> vk::Extent2D {
        self.image.desc.extent
    }

    pub fn layers(&self) -> u32 {
        self.image.desc.layers
    }
}
