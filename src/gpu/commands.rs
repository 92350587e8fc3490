//! Command buffers: a reusable per-frame [`Frame`] (command buffer + fence) and one-shot
//! submissions for uploads; synchronization2 barrier helpers.
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::context::{GpuContext, Shared};
use super::{GpuError, VkResultExt};
use ash::vk;
use std::sync::Arc;

/// Records `f` into a fresh command buffer, submits it and waits for it to finish.
/// For set-up work (uploads, layout transitions), not for per-frame rendering.
pub fn one_shot(
    ctx: &GpuContext,
    f: impl FnOnce(&ash::Device, vk::CommandBuffer),
) -> Result<(), GpuError> {
    let mut frame = Frame::new(ctx)?;
    let cmd = frame.begin()?;
    f(&ctx.shared.device, cmd);
    frame.submit(ctx)?;
    frame.wait()
}

/// A resettable command pool on the context's queue family, for libraries that record their
/// own uploads (the egui renderer's textures). Destroy it with [`destroy_pool`].
pub fn create_pool(ctx: &GpuContext) -> Result<vk::CommandPool, GpuError> {
    let info = vk::CommandPoolCreateInfo::default()
        .queue_family_index(ctx.shared.queue_family)
        .flags(vk::CommandPoolCreateFlags::RESET_COMMAND_BUFFER);
    // SAFETY: valid device and family.
    unsafe { ctx.shared.device.create_command_pool(&info, None) }.call("vkCreateCommandPool")
}

/// Destroys a pool from [`create_pool`]; the caller has waited for its buffers.
pub fn destroy_pool(ctx: &GpuContext, pool: vk::CommandPool) {
    // SAFETY: the caller waited for the device; the pool's buffers are not pending.
    unsafe { ctx.shared.device.destroy_command_pool(pool, None) };
}

/// A command pool with one primary command buffer and its fence: one frame in flight.
pub struct Frame {
    shared: Arc<Shared>,
    pool: vk::CommandPool,
    cmd: vk::CommandBuffer,
    fence: vk::Fence,
    pending: bool,
}

impl Frame {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        let shared = ctx.shared.clone();
        let d = &shared.device;
        let pool_info =
            vk::CommandPoolCreateInfo::default().queue_family_index(shared.queue_family);
        // SAFETY: valid device and family.
        let pool =
            unsafe { d.create_command_pool(&pool_info, None) }.call("vkCreateCommandPool")?;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: pool is valid.
        let cmd = match unsafe { d.allocate_command_buffers(&alloc) } {
            Ok(c) => c[0],
            Err(e) => {
                // SAFETY: the pool has no buffers in use.
                unsafe { d.destroy_command_pool(pool, None) };
                return Err(GpuError::Vk {
                    call: "vkAllocateCommandBuffers",
                    result: e,
                });
            }
        };
        // SAFETY: valid device.
        let fence = unsafe { d.create_fence(&vk::FenceCreateInfo::default(), None) }
            .call("vkCreateFence")?;
        Ok(Self {
            shared,
            pool,
            cmd,
            fence,
            pending: false,
        })
    }

    /// Waits for the previous submission, resets, and begins recording.
    pub fn begin(&mut self) -> Result<vk::CommandBuffer, GpuError> {
        self.wait()?;
        let d = &self.shared.device;
        // SAFETY: the fence wait above means the GPU no longer uses the pool's buffer.
        unsafe { d.reset_command_pool(self.pool, vk::CommandPoolResetFlags::empty()) }
            .call("vkResetCommandPool")?;
        let info = vk::CommandBufferBeginInfo::default()
            .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT);
        // SAFETY: the buffer is in the initial state after the reset.
        unsafe { d.begin_command_buffer(self.cmd, &info) }.call("vkBeginCommandBuffer")?;
        Ok(self.cmd)
    }

    /// Ends recording (without submitting): what `bench --render` times.
    pub fn end(&mut self) -> Result<(), GpuError> {
        // SAFETY: the buffer is recording (begin was called).
        unsafe { self.shared.device.end_command_buffer(self.cmd) }.call("vkEndCommandBuffer")
    }

    /// Ends and submits; signals the fence.
    pub fn submit(&mut self, ctx: &GpuContext) -> Result<(), GpuError> {
        self.end()?;
        self.submit_recorded(ctx)
    }

    /// Submits a command buffer already ended with [`Self::end`]; signals the fence.
    pub fn submit_recorded(&mut self, ctx: &GpuContext) -> Result<(), GpuError> {
        self.submit_with_semaphores(ctx, &[], &[])
    }

    /// Submits a command buffer already ended, waiting on `wait` semaphores (at their
    /// stages) and signalling `signal` ones as well as the fence (window presentation).
    pub fn submit_with_semaphores(
        &mut self,
        ctx: &GpuContext,
        wait: &[(vk::Semaphore, vk::PipelineStageFlags2)],
        signal: &[vk::Semaphore],
    ) -> Result<(), GpuError> {
        let cmds = [vk::CommandBufferSubmitInfo::default().command_buffer(self.cmd)];
        let waits: Vec<vk::SemaphoreSubmitInfo> = wait
            .iter()
            .map(|&(s, stage)| {
                vk::SemaphoreSubmitInfo::default()
                    .semaphore(s)
                    .stage_mask(stage)
            })
            .collect();
        let signals: Vec<vk::SemaphoreSubmitInfo> = signal
            .iter()
            .map(|&s| {
                vk::SemaphoreSubmitInfo::default()
                    .semaphore(s)
                    .stage_mask(vk::PipelineStageFlags2::ALL_COMMANDS)
            })
            .collect();
        let submit = [vk::SubmitInfo2::default()
            .command_buffer_infos(&cmds)
            .wait_semaphore_infos(&waits)
            .signal_semaphore_infos(&signals)];
        let _q = ctx.queue_lock.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: as submit_recorded; the semaphores belong to this device and are in the
        // state the spec wants (waits pending a signal, signals unsignalled).
        unsafe {
            self.shared
                .device
                .queue_submit2(self.shared.queue, &submit, self.fence)
        }
        .call("vkQueueSubmit2")?;
        self.pending = true;
        Ok(())
    }

    /// Waits for the last submission (no-op if none is pending).
    pub fn wait(&mut self) -> Result<(), GpuError> {
        if !self.pending {
            return Ok(());
        }
        let d = &self.shared.device;
        // SAFETY: the fence belongs to this device and was submitted.
        unsafe { d.wait_for_fences(&[self.fence], true, u64::MAX) }.call("vkWaitForFences")?;
        // SAFETY: the fence is signalled and not in use by a pending submission.
        unsafe { d.reset_fences(&[self.fence]) }.call("vkResetFences")?;
        self.pending = false;
        Ok(())
    }

    pub fn command_buffer(&self) -> vk::CommandBuffer {
        self.cmd
    }
}

impl Drop for Frame {
    fn drop(&mut self) {
        let _ = self.wait();
        // SAFETY: no submission is pending (waited above).
        unsafe {
            self.shared.device.destroy_fence(self.fence, None);
            self.shared.device.destroy_command_pool(self.pool, None);
        }
    }
}

/// Makes a copy into `buffer` visible to host reads (readbacks after their fence).
pub fn host_read_barrier(device: &ash::Device, cmd: vk::CommandBuffer, buffer: vk::Buffer) {
    let barrier = [vk::BufferMemoryBarrier2::default()
        .src_stage_mask(vk::PipelineStageFlags2::COPY)
        .src_access_mask(vk::AccessFlags2::TRANSFER_WRITE)
        .dst_stage_mask(vk::PipelineStageFlags2::HOST)
        .dst_access_mask(vk::AccessFlags2::HOST_READ)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .buffer(buffer)
        .size(vk::WHOLE_SIZE)];
    let dep = vk::DependencyInfo::default().buffer_memory_barriers(&barrier);
    // SAFETY: cmd is recording; the barrier struct is valid for the call.
    unsafe { device.cmd_pipeline_barrier2(cmd, &dep) };
}

/// One image layout transition (synchronization2), whole subresource range of `aspect`.
#[allow(clippy::too_many_arguments)]
pub fn image_barrier(
    device: &ash::Device,
    cmd: vk::CommandBuffer,
    image: vk::Image,
    aspect: vk::ImageAspectFlags,
    layers: u32,
    (old, src_stage, src_access): (vk::ImageLayout, vk::PipelineStageFlags2, vk::AccessFlags2),
    (new, dst_stage, dst_access): (vk::ImageLayout, vk::PipelineStageFlags2, vk::AccessFlags2),
) {
    let barrier = [vk::ImageMemoryBarrier2::default()
        .src_stage_mask(src_stage)
        .src_access_mask(src_access)
        .dst_stage_mask(dst_stage)
        .dst_access_mask(dst_access)
        .old_layout(old)
        .new_layout(new)
        .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
        .image(image)
        .subresource_range(
            vk::ImageSubresourceRange::default()
                .aspect_mask(aspect)
                .level_count(1)
                .layer_count(layers),
        )];
    let dep = vk::DependencyInfo::default().image_memory_barriers(&barrier);
    // SAFETY: cmd is recording; the barrier struct is valid for the call.
    unsafe { device.cmd_pipeline_barrier2(cmd, &dep) };
}
