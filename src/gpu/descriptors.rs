//! Descriptor set layouts, a pool and set updates: the small subset the renderer needs
//! (uniform/storage buffers, combined image samplers).
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::context::{GpuContext, Shared};
use super::{GpuError, VkResultExt};
use ash::vk;
use std::sync::Arc;

pub struct SetLayout {
    shared: Arc<Shared>,
    pub(crate) layout: vk::DescriptorSetLayout,
}

impl SetLayout {
    /// Bindings as (binding, type, stages), one descriptor each.
    pub fn new(
        ctx: &GpuContext,
        bindings: &[(u32, vk::DescriptorType, vk::ShaderStageFlags)],
    ) -> Result<Self, GpuError> {
        let b: Vec<_> = bindings
            .iter()
            .map(|&(binding, ty, stages)| {
                vk::DescriptorSetLayoutBinding::default()
                    .binding(binding)
                    .descriptor_type(ty)
                    .descriptor_count(1)
                    .stage_flags(stages)
            })
            .collect();
        let info = vk::DescriptorSetLayoutCreateInfo::default().bindings(&b);
        // SAFETY: valid device and create info.
        let layout = unsafe { ctx.shared.device.create_descriptor_set_layout(&info, None) }
            .call("vkCreateDescriptorSetLayout")?;
        Ok(Self {
            shared: ctx.shared.clone(),
            layout,
        })
    }

    pub fn handle(&self) -> vk::DescriptorSetLayout {
        self.layout
    }
}

impl Drop for SetLayout {
    fn drop(&mut self) {
        // SAFETY: pipelines made with this layout keep working after it is destroyed
        // (Vulkan allows it); no set is allocated with it afterwards.
        unsafe {
            self.shared
                .device
                .destroy_descriptor_set_layout(self.layout, None)
        };
    }
}

/// A descriptor pool; sets allocated from it live as long as the pool.
pub struct Pool {
    shared: Arc<Shared>,
    pool: vk::DescriptorPool,
}

impl Pool {
    pub fn new(ctx: &GpuContext, max_sets: u32) -> Result<Self, GpuError> {
        let sizes = [
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::UNIFORM_BUFFER)
                .descriptor_count(max_sets),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::STORAGE_BUFFER)
                .descriptor_count(max_sets),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                .descriptor_count(max_sets * 2),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::SAMPLED_IMAGE)
                .descriptor_count(max_sets),
            vk::DescriptorPoolSize::default()
                .ty(vk::DescriptorType::SAMPLER)
                .descriptor_count(max_sets),
        ];
        let info = vk::DescriptorPoolCreateInfo::default()
            .max_sets(max_sets)
            .pool_sizes(&sizes);
        // SAFETY: valid device and create info.
        let pool = unsafe { ctx.shared.device.create_descriptor_pool(&info, None) }
            .call("vkCreateDescriptorPool")?;
        Ok(Self {
            shared: ctx.shared.clone(),
            pool,
        })
    }

    pub fn allocate(&self, layout: &SetLayout) -> Result<vk::DescriptorSet, GpuError> {
        let layouts = [layout.layout];
        let info = vk::DescriptorSetAllocateInfo::default()
            .descriptor_pool(self.pool)
            .set_layouts(&layouts);
        // SAFETY: pool and layout are valid; the pool was sized for the renderer's sets.
        let sets = unsafe { self.shared.device.allocate_descriptor_sets(&info) }
            .call("vkAllocateDescriptorSets")?;
        Ok(sets[0])
    }
}

impl Drop for Pool {
    fn drop(&mut self) {
        // SAFETY: no pending command buffer uses the pool's sets (users wait first).
        unsafe { self.shared.device.destroy_descriptor_pool(self.pool, None) };
    }
}

/// One descriptor write.
pub enum Write {
    Buffer(u32, vk::DescriptorType, vk::Buffer),
    /// (binding, view, layout, sampler) as a combined image sampler.
    ImageSampler(u32, vk::ImageView, vk::ImageLayout, vk::Sampler),
    /// (binding, view, layout) as a sampled image.
    SampledImage(u32, vk::ImageView, vk::ImageLayout),
    Sampler(u32, vk::Sampler),
}

/// Points `set`'s bindings at resources. The caller keeps them alive while the set is used.
pub fn update(ctx: &GpuContext, set: vk::DescriptorSet, writes: &[Write]) {
    let buffers: Vec<[vk::DescriptorBufferInfo; 1]> = writes
        .iter()
        .map(|w| match w {
            Write::Buffer(_, _, b) => [vk::DescriptorBufferInfo::default()
                .buffer(*b)
                .range(vk::WHOLE_SIZE)],
            _ => [vk::DescriptorBufferInfo::default()],
        })
        .collect();
    let images: Vec<[vk::DescriptorImageInfo; 1]> = writes
        .iter()
        .map(|w| match w {
            Write::ImageSampler(_, v, l, s) => [vk::DescriptorImageInfo::default()
                .image_view(*v)
                .image_layout(*l)
                .sampler(*s)],
            Write::SampledImage(_, v, l) => [vk::DescriptorImageInfo::default()
                .image_view(*v)
                .image_layout(*l)],
            Write::Sampler(_, s) => [vk::DescriptorImageInfo::default().sampler(*s)],
            _ => [vk::DescriptorImageInfo::default()],
        })
        .collect();
    let vk_writes: Vec<_> = writes
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let base = vk::WriteDescriptorSet::default().dst_set(set);
            match w {
                Write::Buffer(b, ty, _) => base
                    .dst_binding(*b)
                    .descriptor_type(*ty)
                    .buffer_info(&buffers[i]),
                Write::ImageSampler(b, ..) => base
                    .dst_binding(*b)
                    .descriptor_type(vk::DescriptorType::COMBINED_IMAGE_SAMPLER)
                    .image_info(&images[i]),
                Write::SampledImage(b, ..) => base
                    .dst_binding(*b)
                    .descriptor_type(vk::DescriptorType::SAMPLED_IMAGE)
                    .image_info(&images[i]),
                Write::Sampler(b, _) => base
                    .dst_binding(*b)
                    .descriptor_type(vk::DescriptorType::SAMPLER)
                    .image_info(&images[i]),
            }
        })
        .collect();
    // SAFETY: the set is not in use by a pending command buffer (updated at set-up, or
    // after the frame fence); every info array outlives the call.
    unsafe { ctx.shared.device.update_descriptor_sets(&vk_writes, &[]) };
}
