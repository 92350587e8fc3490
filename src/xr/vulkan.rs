//! The GPU context made by the OpenXR runtime (XR_KHR_vulkan_enable2).
//!
//! The runtime, not the app, calls vkCreateInstance and vkCreateDevice: it adds the
//! extensions its compositor needs and picks the GPU the headset is attached to. The app's
//! create infos (layers incl. validation, features, queues) go through unchanged, so
//! [`crate::gpu::GpuContext::with_creator`] keeps one code path for checks and validation.
#![allow(unsafe_code)] // the OpenXR interop zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::XrError;
use crate::gpu::{ContextOptions, GpuContext, GpuError, VulkanCreator, vk};
use ash::vk::Handle;
use openxr as xr;

struct RuntimeCreator<'a> {
    instance: &'a xr::Instance,
    system: xr::SystemId,
    /// The loader's vkGetInstanceProcAddr, kept from instance creation for the device's.
    gipa: std::cell::Cell<Option<vk::PFN_vkGetInstanceProcAddr>>,
}

fn xr_failed(call: &'static str, e: xr::sys::Result) -> GpuError {
    GpuError::Invalid(format!("OpenXR {call} failed: {e}"))
}

impl VulkanCreator for RuntimeCreator<'_> {
    fn create_instance(
        &self,
        entry: &ash::Entry,
        info: &vk::InstanceCreateInfo<'_>,
    ) -> Result<vk::Instance, GpuError> {
        let gipa = entry.static_fn().get_instance_proc_addr;
        self.gipa.set(Some(gipa));
        // SAFETY: the openxr and ash function-pointer types are the same C signature
        // (PFN_vkGetInstanceProcAddr); info is a valid VkInstanceCreateInfo for the call's
        // duration; graphics requirements were queried before (see `context`).
        let made = unsafe {
            self.instance.create_vulkan_instance(
                self.system,
                std::mem::transmute::<
                    vk::PFN_vkGetInstanceProcAddr,
                    xr::sys::platform::VkGetInstanceProcAddr,
                >(gipa),
                info as *const vk::InstanceCreateInfo<'_> as *const _,
            )
        };
        match made {
            Ok(Ok(raw)) => Ok(vk::Instance::from_raw(raw as u64)),
            Ok(Err(code)) => Err(GpuError::Vk {
                call: "vkCreateInstance (through xrCreateVulkanInstanceKHR)",
                result: vk::Result::from_raw(code),
            }),
            Err(e) => Err(xr_failed("xrCreateVulkanInstanceKHR", e)),
        }
    }

    fn physical_device(
        &self,
        instance: &ash::Instance,
    ) -> Result<Option<vk::PhysicalDevice>, GpuError> {
        // SAFETY: the instance handle is the one the runtime just created for this system.
        let raw = unsafe {
            self.instance
                .vulkan_graphics_device(self.system, instance.handle().as_raw() as _)
        }
        .map_err(|e| xr_failed("xrGetVulkanGraphicsDevice2KHR", e))?;
        Ok(Some(vk::PhysicalDevice::from_raw(raw as u64)))
    }

    fn create_device(
        &self,
        instance: &ash::Instance,
        physical: vk::PhysicalDevice,
        info: &vk::DeviceCreateInfo<'_>,
    ) -> Result<vk::Device, GpuError> {
        let _ = instance;
        let Some(gipa) = self.gipa.get() else {
            return Err(GpuError::Invalid(
                "xrCreateVulkanDeviceKHR before xrCreateVulkanInstanceKHR".into(),
            ));
        };
        // SAFETY: as in create_instance; physical is the runtime's own choice on this
        // instance; info is valid for the call.
        let made = unsafe {
            self.instance.create_vulkan_device(
                self.system,
                std::mem::transmute::<
                    vk::PFN_vkGetInstanceProcAddr,
                    xr::sys::platform::VkGetInstanceProcAddr,
                >(gipa),
                physical.as_raw() as _,
                info as *const vk::DeviceCreateInfo<'_> as *const _,
            )
        };
        match made {
            Ok(Ok(raw)) => Ok(vk::Device::from_raw(raw as u64)),
            Ok(Err(code)) => Err(GpuError::Vk {
                call: "vkCreateDevice (through xrCreateVulkanDeviceKHR)",
                result: vk::Result::from_raw(code),
            }),
            Err(e) => Err(xr_failed("xrCreateVulkanDeviceKHR", e)),
        }
    }
}

/// Creates the GPU context through the runtime, after checking the Vulkan version it
/// accepts covers the 1.3 the renderer needs.
pub fn context(
    instance: &xr::Instance,
    system: xr::SystemId,
    options: &ContextOptions,
) -> Result<GpuContext, XrError> {
    let req = instance
        .graphics_requirements::<xr::Vulkan>(system)
        .map_err(|e| XrError::Call {
            call: "xrGetVulkanGraphicsRequirements2KHR",
            result: e,
        })?;
    let max = req.max_api_version_supported;
    if max.major() < 1 || (max.major() == 1 && max.minor() < 3) {
        return Err(XrError::Invalid(format!(
            "the OpenXR runtime supports Vulkan up to {}.{}; graspxr needs 1.3",
            max.major(),
            max.minor()
        )));
    }
    let creator = RuntimeCreator {
        instance,
        system,
        gipa: std::cell::Cell::new(None),
    };
    Ok(GpuContext::with_creator(options, &[], &[], &creator)?)
}
