//! Images the GPU layer owns (attachments, shadow maps, textures) with one view each.
//! Views are 2D arrays whenever `layers > 1`, so one multiview pass writes both eyes.
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::buffer::Buffer;
use super::commands::{image_barrier, one_shot};
use super::context::{GpuContext, Shared};
use super::memory::{self, Location};
use super::{GpuError, VkResultExt};
use ash::vk;
use gpu_allocator::vulkan::Allocation;
use std::sync::Arc;

/// What image to make.
#[derive(Clone, Copy, Debug)]
pub struct ImageDesc {
    pub format: vk::Format,
    pub extent: vk::Extent2D,
    pub layers: u32,
    pub samples: vk::SampleCountFlags,
    pub usage: vk::ImageUsageFlags,
}

pub struct Image {
    shared: Arc<Shared>,
    pub(crate) image: vk::Image,
    pub(crate) view: vk::ImageView,
    allocation: Option<Allocation>,
    pub desc: ImageDesc,
}

/// The aspect of a format (depth formats have no stencil here).
pub fn aspect_of(format: vk::Format) -> vk::ImageAspectFlags {
    match format {
        vk::Format::D16_UNORM | vk::Format::D32_SFLOAT | vk::Format::X8_D24_UNORM_PACK32 => {
            vk::ImageAspectFlags::DEPTH
        }
        vk::Format::D24_UNORM_S8_UINT | vk::Format::D32_SFLOAT_S8_UINT => {
            vk::ImageAspectFlags::DEPTH
        }
        _ => vk::ImageAspectFlags::COLOR,
    }
}

impl Image {
    pub fn new(ctx: &GpuContext, name: &str, desc: ImageDesc) -> Result<Self, GpuError> {
        let shared = ctx.shared.clone();
        let d = &shared.device;
        let info = vk::ImageCreateInfo::default()
            .image_type(vk::ImageType::TYPE_2D)
            .format(desc.format)
            .extent(vk::Extent3D {
                width: desc.extent.width,
                height: desc.extent.height,
                depth: 1,
            })
            .mip_levels(1)
            .array_layers(desc.layers)
            .samples(desc.samples)
            .tiling(vk::ImageTiling::OPTIMAL)
            .usage(desc.usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE)
            .initial_layout(vk::ImageLayout::UNDEFINED);
        // SAFETY: valid device and create info.
        let image = unsafe { d.create_image(&info, None) }.call("vkCreateImage")?;
        // SAFETY: image was created on this device.
        let req = unsafe { d.get_image_memory_requirements(image) };
        let allocation = match memory::allocate(&shared, name, req, Location::GpuOnly, false) {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the image is unused.
                unsafe { d.destroy_image(image, None) };
                return Err(e);
            }
        };
        // SAFETY: memory satisfies the requirements; bound once before use.
        unsafe { d.bind_image_memory(image, allocation.memory(), allocation.offset()) }
            .call("vkBindImageMemory")?;
        let view = create_view(d, image, desc.format, desc.layers)?;
        Ok(Self {
            shared,
            image,
            view,
            allocation: Some(allocation),
            desc,
        })
    }

    pub fn handle(&self) -> vk::Image {
        self.image
    }

    pub fn view(&self) -> vk::ImageView {
        self.view
    }
}

/// A view of all `layers` of `image` (2D for one layer, 2D array otherwise).
pub(crate) fn create_view(
    d: &ash::Device,
    image: vk::Image,
    format: vk::Format,
    layers: u32,
) -> Result<vk::ImageView, GpuError> {
    let info = vk::ImageViewCreateInfo::default()
        .image(image)
        .view_type(if layers > 1 {
            vk::ImageViewType::TYPE_2D_ARRAY
        } else {
            vk::ImageViewType::TYPE_2D
        })
        .format(format)
        .subresource_range(
            vk::ImageSubresourceRange::default()
                .aspect_mask(aspect_of(format))
                .level_count(1)
                .layer_count(layers),
        );
    // SAFETY: image is a valid image of a compatible format with `layers` layers.
    unsafe { d.create_image_view(&info, None) }.call("vkCreateImageView")
}

impl Drop for Image {
    fn drop(&mut self) {
        // SAFETY: the GPU is done with the image (users wait before dropping); view before
        // image, image before its memory.
        unsafe {
            self.shared.device.destroy_image_view(self.view, None);
            self.shared.device.destroy_image(self.image, None);
        }
        if let Some(a) = self.allocation.take() {
            memory::free(&self.shared, a);
        }
    }
}

/// A sampler.
pub struct Sampler {
    shared: Arc<Shared>,
    pub(crate) sampler: vk::Sampler,
}

impl Sampler {
    /// Linear filtering, repeat addressing (base colour textures).
    pub fn linear(ctx: &GpuContext) -> Result<Self, GpuError> {
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::LINEAR)
            .min_filter(vk::Filter::LINEAR)
            .address_mode_u(vk::SamplerAddressMode::REPEAT)
            .address_mode_v(vk::SamplerAddressMode::REPEAT)
            .address_mode_w(vk::SamplerAddressMode::REPEAT)
            .max_lod(0.0);
        Self::new(ctx, &info)
    }

    /// Depth comparison (shadow map, hardware PCF), clamped to a white (lit) border.
    pub fn shadow(ctx: &GpuContext) -> Result<Self, GpuError> {
        let info = vk::SamplerCreateInfo::default()
            .mag_filter(vk::Filter::LINEAR)
            .min_filter(vk::Filter::LINEAR)
            .address_mode_u(vk::SamplerAddressMode::CLAMP_TO_BORDER)
            .address_mode_v(vk::SamplerAddressMode::CLAMP_TO_BORDER)
            .address_mode_w(vk::SamplerAddressMode::CLAMP_TO_BORDER)
            .border_color(vk::BorderColor::FLOAT_OPAQUE_WHITE)
            .compare_enable(true)
            .compare_op(vk::CompareOp::LESS_OR_EQUAL)
            .max_lod(0.0);
        Self::new(ctx, &info)
    }

    fn new(ctx: &GpuContext, info: &vk::SamplerCreateInfo) -> Result<Self, GpuError> {
        // SAFETY: valid device and create info.
        let sampler =
            unsafe { ctx.shared.device.create_sampler(info, None) }.call("vkCreateSampler")?;
        Ok(Self {
            shared: ctx.shared.clone(),
            sampler,
        })
    }

    pub fn handle(&self) -> vk::Sampler {
        self.sampler
    }
}

impl Drop for Sampler {
    fn drop(&mut self) {
        // SAFETY: no pending work uses the sampler (users wait before dropping).
        unsafe { self.shared.device.destroy_sampler(self.sampler, None) };
    }
}

/// A sampled RGBA8 sRGB texture (glTF base colour textures are sRGB-encoded).
pub struct Texture {
    pub image: Image,
}

impl Texture {
    /// Uploads `rgba` (width × height × 4 bytes, rows top to bottom) and leaves the image
    /// in SHADER_READ_ONLY_OPTIMAL.
    pub fn rgba8(
        ctx: &GpuContext,
        name: &str,
        width: u32,
        height: u32,
        rgba: &[u8],
    ) -> Result<Self, GpuError> {
        if rgba.len() != (width * height * 4) as usize || width == 0 || height == 0 {
            return Err(GpuError::Invalid(format!(
                "{name}: {} bytes for a {width}x{height} RGBA8 texture",
                rgba.len()
            )));
        }
        let image = Image::new(
            ctx,
            name,
            ImageDesc {
                format: vk::Format::R8G8B8A8_SRGB,
                extent: vk::Extent2D { width, height },
                layers: 1,
                samples: vk::SampleCountFlags::TYPE_1,
                usage: vk::ImageUsageFlags::SAMPLED | vk::ImageUsageFlags::TRANSFER_DST,
            },
        )?;
        let mut staging = Buffer::new(
            ctx,
            "texture staging",
            rgba.len() as u64,
            vk::BufferUsageFlags::TRANSFER_SRC,
            Location::CpuToGpu,
        )?;
        staging.write(0, rgba)?;
        let img = image.image;
        one_shot(ctx, |d, cmd| {
            use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
            let colour = vk::ImageAspectFlags::COLOR;
            image_barrier(
                d,
                cmd,
                img,
                colour,
                1,
                (L::UNDEFINED, S::NONE, A::NONE),
                (L::TRANSFER_DST_OPTIMAL, S::COPY, A::TRANSFER_WRITE),
            );
            let region = [vk::BufferImageCopy::default()
                .image_subresource(
                    vk::ImageSubresourceLayers::default()
                        .aspect_mask(colour)
                        .layer_count(1),
                )
                .image_extent(vk::Extent3D {
                    width,
                    height,
                    depth: 1,
                })];
            // SAFETY: the image is in TRANSFER_DST layout and the buffer holds the texels.
            unsafe {
                d.cmd_copy_buffer_to_image(
                    cmd,
                    staging.buffer,
                    img,
                    L::TRANSFER_DST_OPTIMAL,
                    &region,
                )
            };
            image_barrier(
                d,
                cmd,
                img,
                colour,
                1,
                (L::TRANSFER_DST_OPTIMAL, S::COPY, A::TRANSFER_WRITE),
                (
                    L::SHADER_READ_ONLY_OPTIMAL,
                    S::FRAGMENT_SHADER,
                    A::SHADER_SAMPLED_READ,
                ),
            );
        })?;
        Ok(Self { image })
    }
}
