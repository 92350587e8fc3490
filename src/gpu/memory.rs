//! Device memory through gpu-allocator (sub-allocation from large blocks, as Vulkan
//! implementations limit the number of live allocations). One allocator per context,
//! behind a mutex: allocation happens at set-up and on resize, never per draw.

use super::GpuError;
use super::context::Shared;
use ash::vk;
use gpu_allocator::MemoryLocation;
use gpu_allocator::vulkan::{Allocation, AllocationCreateDesc, AllocationScheme};

pub use gpu_allocator::MemoryLocation as Location;

pub(crate) fn allocate(
    shared: &Shared,
    name: &str,
    requirements: vk::MemoryRequirements,
    location: MemoryLocation,
    linear: bool,
) -> Result<Allocation, GpuError> {
    let mut guard = shared
        .allocator
        .lock()
        .map_err(|_| GpuError::Memory("allocator lock poisoned".into()))?;
    let allocator = guard
        .as_mut()
        .ok_or_else(|| GpuError::Memory("allocator already destroyed".into()))?;
    allocator
        .allocate(&AllocationCreateDesc {
            name,
            requirements,
            location,
            linear,
            allocation_scheme: AllocationScheme::GpuAllocatorManaged,
        })
        .map_err(|e| GpuError::Memory(format!("{name}: {e}")))
}

pub(crate) fn free(shared: &Shared, allocation: Allocation) {
    if let Ok(mut guard) = shared.allocator.lock()
        && let Some(a) = guard.as_mut()
        && let Err(e) = a.free(allocation)
    {
        log::warn!("freeing GPU memory: {e}");
    }
}
