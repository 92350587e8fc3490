//! XR_KHR_vulkan_enable2: the app's Vulkan, reached only through the app's own
//! `vkGetInstanceProcAddr` (no libvulkan of our own), plus the few Vulkan helpers the
//! swapchains and captures need.
//!
//! Queue rule: the runtime submits to the app's queue only inside the app's own calls
//! (xrCreateSwapchain, xrEndFrame, xrDestroySwapchain, xrEndSession/xrDestroySession)
//! and waits for its work with a fence before returning, so the app's thread is the only
//! one that ever uses the queue and the app needs no extra synchronisation.

use crate::ffi::{self, XrResult};
use crate::session::SYSTEM_ID;
use crate::state;
use ash::vk::{self, Handle};
use openxr_sys as xr;
use std::collections::HashMap;

/// Per-instance Vulkan bookkeeping.
#[derive(Default)]
pub(crate) struct InstanceVk {
    pub(crate) requirements_queried: bool,
    /// VkInstance (raw) → the app's vkGetInstanceProcAddr it was created through.
    gipa: HashMap<u64, vk::PFN_vkGetInstanceProcAddr>,
    /// VkPhysicalDevice (raw) → its VkInstance (raw).
    phys_instance: HashMap<u64, u64>,
}

fn gipa_from_xr(
    f: Option<xr::platform::VkGetInstanceProcAddr>,
) -> XrResult<vk::PFN_vkGetInstanceProcAddr> {
    let f = f.ok_or(xr::Result::ERROR_VALIDATION_FAILURE)?;
    // SAFETY: both types are `extern "system" fn(instance handle, *const c_char) -> Option<fn()>`;
    // VkInstance is a pointer-sized dispatchable handle in both bindings.
    Ok(unsafe {
        std::mem::transmute::<xr::platform::VkGetInstanceProcAddr, vk::PFN_vkGetInstanceProcAddr>(f)
    })
}

fn check_system(inst: &state::InstanceData, system: xr::SystemId) -> XrResult<()> {
    if !inst.exts.vulkan2 {
        return Err(xr::Result::ERROR_FUNCTION_UNSUPPORTED);
    }
    if system.into_raw() != SYSTEM_ID {
        return Err(xr::Result::ERROR_SYSTEM_INVALID);
    }
    Ok(())
}

pub(crate) extern "system" fn get_graphics_requirements2(
    instance: xr::Instance,
    system: xr::SystemId,
    req: *mut xr::GraphicsRequirementsVulkanKHR,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let inst = rt.instance(instance)?;
        check_system(inst, system)?;
        // SAFETY: app-provided output structure, type-checked.
        let req = unsafe { ffi::output(req) }?;
        req.min_api_version_supported = xr::Version::new(1, 0, 0);
        req.max_api_version_supported = xr::Version::new(1, 3, 0);
        inst.vk.requirements_queried = true;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn create_vulkan_instance(
    instance: xr::Instance,
    info: *const xr::VulkanInstanceCreateInfoKHR,
    vk_instance: *mut xr::platform::VkInstance,
    vk_result: *mut xr::platform::VkResult,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let inst = rt.instance(instance)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        check_system(inst, info.system_id)?;
        // SAFETY: checked for null.
        let (out, res) = unsafe { (ffi::out_ptr(vk_instance)?, ffi::out_ptr(vk_result)?) };
        if info.vulkan_create_info.is_null() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let gipa = gipa_from_xr(info.pfn_get_instance_proc_addr)?;
        // SAFETY: the app's vkGetInstanceProcAddr, used for global commands (null instance).
        let entry = unsafe {
            ash::Entry::from_static_fn(ash::StaticFn {
                get_instance_proc_addr: gipa,
            })
        };
        let mut created = vk::Instance::null();
        // SAFETY: the app's VkInstanceCreateInfo and allocator, passed on unchanged; nothing
        // is needed for headless use (no surface or swapchain extensions).
        let r = unsafe {
            (entry.fp_v1_0().create_instance)(
                info.vulkan_create_info as *const vk::InstanceCreateInfo,
                info.vulkan_allocator as *const vk::AllocationCallbacks,
                &mut created,
            )
        };
        *res = r.as_raw();
        if r == vk::Result::SUCCESS {
            inst.vk.gipa.insert(created.as_raw(), gipa);
            *out = created.as_raw() as usize as xr::platform::VkInstance;
        }
        Ok(xr::Result::SUCCESS)
    })
}

/// Same preference the app's desktop path uses: discrete > integrated > virtual > CPU.
fn device_rank(t: vk::PhysicalDeviceType) -> u32 {
    match t {
        vk::PhysicalDeviceType::DISCRETE_GPU => 4,
        vk::PhysicalDeviceType::INTEGRATED_GPU => 3,
        vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
        vk::PhysicalDeviceType::CPU => 1,
        _ => 0,
    }
}

fn load_instance(gipa: vk::PFN_vkGetInstanceProcAddr, raw: u64) -> ash::Instance {
    let sf = ash::StaticFn {
        get_instance_proc_addr: gipa,
    };
    // SAFETY: `raw` is a live VkInstance created through `gipa`.
    unsafe { ash::Instance::load(&sf, vk::Instance::from_raw(raw)) }
}

pub(crate) extern "system" fn get_vulkan_graphics_device2(
    instance: xr::Instance,
    info: *const xr::VulkanGraphicsDeviceGetInfoKHR,
    phys_out: *mut xr::platform::VkPhysicalDevice,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let inst = rt.instance(instance)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        check_system(inst, info.system_id)?;
        // SAFETY: checked for null.
        let out = unsafe { ffi::out_ptr(phys_out) }?;
        let raw = info.vulkan_instance as usize as u64;
        let Some(&gipa) = inst.vk.gipa.get(&raw) else {
            eprintln!(
                "graspxr-xr-runtime: xrGetVulkanGraphicsDevice2KHR: the VkInstance was not made by xrCreateVulkanInstanceKHR"
            );
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        };
        let vki = load_instance(gipa, raw);
        // SAFETY: a live instance with its functions loaded through the app's loader.
        let devices = unsafe { vki.enumerate_physical_devices() }
            .map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)?;
        let best = devices
            .iter()
            .copied()
            // SAFETY: physical devices of this instance.
            .max_by_key(|&d| {
                device_rank(unsafe { vki.get_physical_device_properties(d) }.device_type)
            })
            .ok_or(xr::Result::ERROR_RUNTIME_FAILURE)?;
        inst.vk.phys_instance.insert(best.as_raw(), raw);
        *out = best.as_raw() as usize as xr::platform::VkPhysicalDevice;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn create_vulkan_device(
    instance: xr::Instance,
    info: *const xr::VulkanDeviceCreateInfoKHR,
    dev_out: *mut xr::platform::VkDevice,
    vk_result: *mut xr::platform::VkResult,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let inst = rt.instance(instance)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        check_system(inst, info.system_id)?;
        // SAFETY: checked for null.
        let (out, res) = unsafe { (ffi::out_ptr(dev_out)?, ffi::out_ptr(vk_result)?) };
        if info.vulkan_create_info.is_null() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let phys = info.vulkan_physical_device as usize as u64;
        let Some(&raw_inst) = inst.vk.phys_instance.get(&phys) else {
            eprintln!(
                "graspxr-xr-runtime: xrCreateVulkanDeviceKHR: physical device not from xrGetVulkanGraphicsDevice2KHR"
            );
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        };
        let gipa = gipa_from_xr(info.pfn_get_instance_proc_addr)?;
        let vki = load_instance(gipa, raw_inst);
        let mut dev = vk::Device::null();
        // SAFETY: the app's VkDeviceCreateInfo and allocator, passed on unchanged.
        let r = unsafe {
            (vki.fp_v1_0().create_device)(
                vk::PhysicalDevice::from_raw(phys),
                info.vulkan_create_info as *const vk::DeviceCreateInfo,
                info.vulkan_allocator as *const vk::AllocationCallbacks,
                &mut dev,
            )
        };
        *res = r.as_raw();
        if r == vk::Result::SUCCESS {
            *out = dev.as_raw() as usize as xr::platform::VkDevice;
        }
        Ok(xr::Result::SUCCESS)
    })
}

/// The app's device as the session sees it (from XrGraphicsBindingVulkan2KHR).
pub(crate) struct SessionVk {
    pub(crate) instance: ash::Instance,
    pub(crate) device: ash::Device,
    pub(crate) phys: vk::PhysicalDevice,
    pub(crate) queue: vk::Queue,
    pub(crate) pool: vk::CommandPool,
    pub(crate) mem_props: vk::PhysicalDeviceMemoryProperties,
}

impl SessionVk {
    pub(crate) fn new(ivk: &InstanceVk, b: &xr::GraphicsBindingVulkanKHR) -> XrResult<SessionVk> {
        let raw_inst = b.instance as usize as u64;
        let Some(&gipa) = ivk.gipa.get(&raw_inst) else {
            eprintln!(
                "graspxr-xr-runtime: xrCreateSession: the VkInstance was not made by xrCreateVulkanInstanceKHR"
            );
            return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
        };
        if b.device.is_null() || b.physical_device.is_null() {
            return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
        }
        let instance = load_instance(gipa, raw_inst);
        let phys = vk::PhysicalDevice::from_raw(b.physical_device as usize as u64);
        // SAFETY: the app's live device; device functions come from its vkGetDeviceProcAddr.
        let device = unsafe {
            ash::Device::load(
                instance.fp_v1_0(),
                vk::Device::from_raw(b.device as usize as u64),
            )
        };
        // SAFETY: a physical device of this instance.
        let families = unsafe { instance.get_physical_device_queue_family_properties(phys) };
        let fam = families
            .get(b.queue_family_index as usize)
            .ok_or(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID)?;
        if b.queue_index >= fam.queue_count {
            return Err(xr::Result::ERROR_GRAPHICS_DEVICE_INVALID);
        }
        // SAFETY: family/index checked against the device's queue families above.
        let queue = unsafe { device.get_device_queue(b.queue_family_index, b.queue_index) };
        let pool_info = vk::CommandPoolCreateInfo::default()
            .queue_family_index(b.queue_family_index)
            .flags(vk::CommandPoolCreateFlags::TRANSIENT);
        // SAFETY: valid create info on the app's device.
        let pool = unsafe { device.create_command_pool(&pool_info, None) }
            .map_err(|_| xr::Result::ERROR_RUNTIME_FAILURE)?;
        // SAFETY: a physical device of this instance.
        let mem_props = unsafe { instance.get_physical_device_memory_properties(phys) };
        Ok(SessionVk {
            instance,
            device,
            phys,
            queue,
            pool,
            mem_props,
        })
    }

    /// Records one command buffer, submits it to the app's queue and waits for it.
    pub(crate) fn submit_and_wait(
        &self,
        record: impl FnOnce(&ash::Device, vk::CommandBuffer),
    ) -> Result<(), vk::Result> {
        let d = &self.device;
        let alloc = vk::CommandBufferAllocateInfo::default()
            .command_pool(self.pool)
            .level(vk::CommandBufferLevel::PRIMARY)
            .command_buffer_count(1);
        // SAFETY: our own pool on the app's device; used only inside the app's calls.
        unsafe {
            let cb = d.allocate_command_buffers(&alloc)?[0];
            let fence = d.create_fence(&vk::FenceCreateInfo::default(), None)?;
            let done = (|| {
                d.begin_command_buffer(
                    cb,
                    &vk::CommandBufferBeginInfo::default()
                        .flags(vk::CommandBufferUsageFlags::ONE_TIME_SUBMIT),
                )?;
                record(d, cb);
                d.end_command_buffer(cb)?;
                let cbs = [cb];
                let submit = vk::SubmitInfo::default().command_buffers(&cbs);
                d.queue_submit(self.queue, &[submit], fence)?;
                d.wait_for_fences(&[fence], true, u64::MAX)
            })();
            d.destroy_fence(fence, None);
            d.free_command_buffers(self.pool, &[cb]);
            done
        }
    }

    /// A memory type index allowed by `bits` with `want` properties (falls back to any allowed).
    pub(crate) fn memory_type(
        &self,
        bits: u32,
        want: vk::MemoryPropertyFlags,
        strict: bool,
    ) -> Option<u32> {
        let n = self.mem_props.memory_type_count as usize;
        let ok = |i: usize| bits & (1 << i) != 0;
        (0..n)
            .find(|&i| ok(i) && self.mem_props.memory_types[i].property_flags.contains(want))
            .or_else(|| {
                if strict {
                    None
                } else {
                    (0..n).find(|&i| ok(i))
                }
            })
            .map(|i| i as u32)
    }

    pub(crate) fn format_features(&self, f: vk::Format) -> vk::FormatFeatureFlags {
        // SAFETY: a physical device of this instance.
        unsafe {
            self.instance
                .get_physical_device_format_properties(self.phys, f)
        }
        .optimal_tiling_features
    }

    pub(crate) fn wait_idle(&self) {
        // SAFETY: called only inside the app's calls, so no other thread uses the queue.
        let _ = unsafe { self.device.device_wait_idle() };
    }

    pub(crate) fn destroy(&mut self) {
        self.wait_idle();
        // SAFETY: our pool; all its command buffers were freed after their fence.
        unsafe { self.device.destroy_command_pool(self.pool, None) };
        self.pool = vk::CommandPool::null();
    }
}
