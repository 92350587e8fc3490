//! Buffers: host-visible ones written in place (per-frame uniforms, joint matrices,
//! readback) and device-local ones filled once through a staging copy (meshes).
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::commands::one_shot;
use super::context::{GpuContext, Shared};
use super::memory::{self, Location};
use super::{GpuError, VkResultExt};
use ash::vk;
use gpu_allocator::vulkan::Allocation;
use std::sync::Arc;

pub struct Buffer {
    shared: Arc<Shared>,
    pub(crate) buffer: vk::Buffer,
    allocation: Option<Allocation>,
    size: u64,
}

impl Buffer {
    /// A buffer of `size` bytes in `location` (CpuToGpu/GpuToCpu ones are persistently mapped).
    pub fn new(
        ctx: &GpuContext,
        name: &str,
        size: u64,
        usage: vk::BufferUsageFlags,
        location: Location,
    ) -> Result<Self, GpuError> {
        let shared = ctx.shared.clone();
        let info = vk::BufferCreateInfo::default()
            .size(size.max(4))
            .usage(usage)
            .sharing_mode(vk::SharingMode::EXCLUSIVE);
        // SAFETY: valid device and create info.
        let buffer = unsafe { shared.device.create_buffer(&info, None) }.call("vkCreateBuffer")?;
        // SAFETY: buffer was just created on this device.
        let req = unsafe { shared.device.get_buffer_memory_requirements(buffer) };
        let allocation = match memory::allocate(&shared, name, req, location, true) {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the buffer is unused.
                unsafe { shared.device.destroy_buffer(buffer, None) };
                return Err(e);
            }
        };
        // SAFETY: the allocation satisfies `req` and is bound once, before any use.
        unsafe {
            shared
                .device
                .bind_buffer_memory(buffer, allocation.memory(), allocation.offset())
        }
        .call("vkBindBufferMemory")?;
        Ok(Self {
            shared,
            buffer,
            allocation: Some(allocation),
            size,
        })
    }

    /// A device-local buffer holding `data`, uploaded through a staging buffer.
    pub fn with_data(
        ctx: &GpuContext,
        name: &str,
        data: &[u8],
        usage: vk::BufferUsageFlags,
    ) -> Result<Self, GpuError> {
        let size = data.len() as u64;
        let dst = Self::new(
            ctx,
            name,
            size,
            usage | vk::BufferUsageFlags::TRANSFER_DST,
            Location::GpuOnly,
        )?;
        let mut staging = Self::new(
            ctx,
            "staging",
            size,
            vk::BufferUsageFlags::TRANSFER_SRC,
            Location::CpuToGpu,
        )?;
        staging.write(0, data)?;
        one_shot(ctx, |device, cmd| {
            let region = [vk::BufferCopy::default().size(size.max(4))];
            // SAFETY: both buffers are alive for the submission (one_shot waits), sized `size`.
            unsafe { device.cmd_copy_buffer(cmd, staging.buffer, dst.buffer, &region) };
        })?;
        Ok(dst)
    }

    pub fn size(&self) -> u64 {
        self.size
    }

    pub fn handle(&self) -> vk::Buffer {
        self.buffer
    }

    /// Writes `data` at `offset` into a mapped buffer. The caller makes sure the GPU is not
    /// reading the range (one frame in flight, fence waited).
    pub fn write(&mut self, offset: u64, data: &[u8]) -> Result<(), GpuError> {
        let end = offset as usize + data.len();
        let slice = self
            .allocation
            .as_mut()
            .and_then(|a| a.mapped_slice_mut())
            .ok_or_else(|| GpuError::Invalid("buffer is not host-visible".into()))?;
        if end > slice.len() {
            return Err(GpuError::Invalid(format!(
                "write of {} bytes at {offset} past the buffer's {}",
                data.len(),
                slice.len()
            )));
        }
        slice[offset as usize..end].copy_from_slice(data);
        Ok(())
    }

    /// The mapped contents (readback buffers).
    pub fn read(&self) -> Result<&[u8], GpuError> {
        self.allocation
            .as_ref()
            .and_then(|a| a.mapped_slice())
            .map(|s| &s[..self.size as usize])
            .ok_or_else(|| GpuError::Invalid("buffer is not host-visible".into()))
    }
}

impl Drop for Buffer {
    fn drop(&mut self) {
        // SAFETY: users wait for the GPU before dropping resources it uses (one frame in
        // flight, fences waited); the buffer is destroyed before its memory is freed.
        unsafe { self.shared.device.destroy_buffer(self.buffer, None) };
        if let Some(a) = self.allocation.take() {
            memory::free(&self.shared, a);
        }
    }
}
