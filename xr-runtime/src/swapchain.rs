//! Swapchains: three VkImages on the app's device, with our own memory.
//!
//! Images are transitioned once at creation to COLOR_ATTACHMENT_OPTIMAL (colour) or
//! DEPTH_STENCIL_ATTACHMENT_OPTIMAL (depth): that is the layout the app gets at acquire
//! and must return at release (XR_KHR_vulkan_enable2). There is no compositor, so a
//! released image is immediately available again; acquire hands images out round-robin.

use crate::ffi::{self, XrResult};
use crate::state;
use crate::vulkan::SessionVk;
use ash::vk::{self, Handle};
use openxr_sys as xr;
use openxr_sys::Handle as _;
use std::collections::VecDeque;

pub(crate) const IMAGE_COUNT: usize = 3;

/// Formats offered, in preference order (filtered by what the device supports).
const PREFERRED: [vk::Format; 7] = [
    vk::Format::R8G8B8A8_SRGB,
    vk::Format::B8G8R8A8_SRGB,
    vk::Format::R8G8B8A8_UNORM,
    vk::Format::B8G8R8A8_UNORM,
    vk::Format::D32_SFLOAT,
    vk::Format::D16_UNORM,
    vk::Format::D24_UNORM_S8_UINT,
];

pub(crate) fn is_depth(f: vk::Format) -> bool {
    matches!(
        f,
        vk::Format::D32_SFLOAT | vk::Format::D16_UNORM | vk::Format::D24_UNORM_S8_UINT
    )
}

pub(crate) fn aspect(f: vk::Format) -> vk::ImageAspectFlags {
    match f {
        vk::Format::D24_UNORM_S8_UINT => {
            vk::ImageAspectFlags::DEPTH | vk::ImageAspectFlags::STENCIL
        }
        vk::Format::D32_SFLOAT | vk::Format::D16_UNORM => vk::ImageAspectFlags::DEPTH,
        _ => vk::ImageAspectFlags::COLOR,
    }
}

/// The layout images are in while the app does not hold them.
pub(crate) fn rest_layout(f: vk::Format) -> vk::ImageLayout {
    if is_depth(f) {
        vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL
    } else {
        vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL
    }
}

pub(crate) fn supported_formats(vk: &SessionVk) -> Vec<vk::Format> {
    PREFERRED
        .iter()
        .copied()
        .filter(|&f| {
            let need = if is_depth(f) {
                vk::FormatFeatureFlags::DEPTH_STENCIL_ATTACHMENT
            } else {
                vk::FormatFeatureFlags::COLOR_ATTACHMENT
            } | vk::FormatFeatureFlags::TRANSFER_SRC;
            vk.format_features(f).contains(need)
        })
        .collect()
}

pub(crate) struct SwapchainData {
    pub(crate) session: u64,
    pub(crate) format: vk::Format,
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) array_size: u32,
    pub(crate) samples: u32,
    pub(crate) images: Vec<(vk::Image, vk::DeviceMemory)>,
    acquired: VecDeque<u32>,
    waited: bool,
    next: u32,
    /// The most recently released image: what a layer naming this swapchain shows.
    pub(crate) last_released: Option<u32>,
}

impl SwapchainData {
    pub(crate) fn destroy(&self, vk: &SessionVk) {
        vk.wait_idle();
        for &(img, mem) in &self.images {
            // SAFETY: our own images/memory; the device is idle.
            unsafe {
                vk.device.destroy_image(img, None);
                vk.device.free_memory(mem, None);
            }
        }
    }
}

fn usage_to_vk(
    u: xr::SwapchainUsageFlags,
    depth: bool,
) -> (vk::ImageUsageFlags, vk::ImageCreateFlags) {
    let mut v = vk::ImageUsageFlags::TRANSFER_SRC;
    // The resting layout needs the attachment usage, whatever the app asked for.
    v |= if depth {
        vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT
    } else {
        vk::ImageUsageFlags::COLOR_ATTACHMENT
    };
    let map = [
        (
            xr::SwapchainUsageFlags::UNORDERED_ACCESS,
            vk::ImageUsageFlags::STORAGE,
        ),
        (
            xr::SwapchainUsageFlags::TRANSFER_DST,
            vk::ImageUsageFlags::TRANSFER_DST,
        ),
        (
            xr::SwapchainUsageFlags::SAMPLED,
            vk::ImageUsageFlags::SAMPLED,
        ),
        (
            xr::SwapchainUsageFlags::INPUT_ATTACHMENT,
            vk::ImageUsageFlags::INPUT_ATTACHMENT,
        ),
    ];
    for (x, k) in map {
        if u.contains(x) {
            v |= k;
        }
    }
    let flags = if u.contains(xr::SwapchainUsageFlags::MUTABLE_FORMAT) {
        vk::ImageCreateFlags::MUTABLE_FORMAT
    } else {
        vk::ImageCreateFlags::empty()
    };
    (v, flags)
}

pub(crate) extern "system" fn enumerate_swapchain_formats(
    session: xr::Session,
    cap: u32,
    count: *mut u32,
    formats: *mut i64,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let s = rt.session(session)?;
        let f = supported_formats(&s.vk);
        // SAFETY: two-call idiom over the app's array of `cap` formats.
        unsafe {
            ffi::two_call(cap, count, formats, f.len(), |o, i| {
                *o = f[i].as_raw() as i64;
                Ok(())
            })
        }
    })
}

pub(crate) extern "system" fn create_swapchain(
    session: xr::Session,
    info: *const xr::SwapchainCreateInfo,
    out: *mut xr::Swapchain,
) -> xr::Result {
    ffi::guard(|| {
        let mut guard = state::lock();
        let rt = &mut *guard;
        let s = rt.session(session)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        // SAFETY: checked for null.
        let out = unsafe { ffi::out_ptr(out) }?;
        let format = vk::Format::from_raw(info.format as i32);
        if info.format > i32::MAX as i64 || !supported_formats(&s.vk).contains(&format) {
            return Err(xr::Result::ERROR_SWAPCHAIN_FORMAT_UNSUPPORTED);
        }
        if info
            .create_flags
            .contains(xr::SwapchainCreateFlags::PROTECTED_CONTENT)
        {
            return Err(xr::Result::ERROR_FEATURE_UNSUPPORTED);
        }
        if info.width == 0 || info.height == 0 || info.width > 4096 || info.height > 4096 {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        if info.face_count != 1
            || info.array_size == 0
            || info.mip_count == 0
            || !info.sample_count.is_power_of_two()
        {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let depth = is_depth(format);
        let (usage, flags) = usage_to_vk(info.usage_flags, depth);
        let samples = vk::SampleCountFlags::from_raw(info.sample_count);
        let vkd = &s.vk;
        // SAFETY: a physical device of the app's instance.
        let props = unsafe {
            vkd.instance.get_physical_device_image_format_properties(
                vkd.phys,
                format,
                vk::ImageType::TYPE_2D,
                vk::ImageTiling::OPTIMAL,
                usage,
                flags,
            )
        }
        .map_err(|_| xr::Result::ERROR_FEATURE_UNSUPPORTED)?;
        if !props.sample_counts.contains(samples)
            || info.array_size > props.max_array_layers
            || info.mip_count > props.max_mip_levels
        {
            return Err(xr::Result::ERROR_FEATURE_UNSUPPORTED);
        }
        let mut images = Vec::with_capacity(IMAGE_COUNT);
        let cleanup = |images: &Vec<(vk::Image, vk::DeviceMemory)>| {
            for &(i, m) in images {
                // SAFETY: images/memory we created just now, never submitted.
                unsafe {
                    vkd.device.destroy_image(i, None);
                    vkd.device.free_memory(m, None);
                }
            }
        };
        for _ in 0..IMAGE_COUNT {
            let ci = vk::ImageCreateInfo::default()
                .flags(flags)
                .image_type(vk::ImageType::TYPE_2D)
                .format(format)
                .extent(vk::Extent3D {
                    width: info.width,
                    height: info.height,
                    depth: 1,
                })
                .mip_levels(info.mip_count)
                .array_layers(info.array_size)
                .samples(samples)
                .tiling(vk::ImageTiling::OPTIMAL)
                .usage(usage)
                .sharing_mode(vk::SharingMode::EXCLUSIVE)
                .initial_layout(vk::ImageLayout::UNDEFINED);
            // SAFETY: valid create info (checked against the format properties above);
            // on any failure what was made here is destroyed before returning.
            let made = (|| unsafe {
                let img = vkd.device.create_image(&ci, None)?;
                let req = vkd.device.get_image_memory_requirements(img);
                let ty = vkd.memory_type(
                    req.memory_type_bits,
                    vk::MemoryPropertyFlags::DEVICE_LOCAL,
                    false,
                );
                let Some(ty) = ty else {
                    vkd.device.destroy_image(img, None);
                    return Err(vk::Result::ERROR_OUT_OF_DEVICE_MEMORY);
                };
                let ai = vk::MemoryAllocateInfo::default()
                    .allocation_size(req.size)
                    .memory_type_index(ty);
                let mem = match vkd.device.allocate_memory(&ai, None) {
                    Ok(m) => m,
                    Err(e) => {
                        vkd.device.destroy_image(img, None);
                        return Err(e);
                    }
                };
                if let Err(e) = vkd.device.bind_image_memory(img, mem, 0) {
                    vkd.device.destroy_image(img, None);
                    vkd.device.free_memory(mem, None);
                    return Err(e);
                }
                Ok((img, mem))
            })();
            match made {
                Ok(pair) => images.push(pair),
                Err(_) => {
                    cleanup(&images);
                    return Err(xr::Result::ERROR_OUT_OF_MEMORY);
                }
            }
        }
        let range = vk::ImageSubresourceRange {
            aspect_mask: aspect(format),
            base_mip_level: 0,
            level_count: vk::REMAINING_MIP_LEVELS,
            base_array_layer: 0,
            layer_count: vk::REMAINING_ARRAY_LAYERS,
        };
        let dst_access = if depth {
            vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_READ
                | vk::AccessFlags::DEPTH_STENCIL_ATTACHMENT_WRITE
        } else {
            vk::AccessFlags::COLOR_ATTACHMENT_READ | vk::AccessFlags::COLOR_ATTACHMENT_WRITE
        };
        let barriers: Vec<vk::ImageMemoryBarrier> = images
            .iter()
            .map(|&(img, _)| {
                vk::ImageMemoryBarrier::default()
                    .src_access_mask(vk::AccessFlags::empty())
                    .dst_access_mask(dst_access)
                    .old_layout(vk::ImageLayout::UNDEFINED)
                    .new_layout(rest_layout(format))
                    .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                    .image(img)
                    .subresource_range(range)
            })
            .collect();
        let r = vkd.submit_and_wait(|d, cb| {
            // SAFETY: recording into our command buffer; barriers name our images.
            unsafe {
                d.cmd_pipeline_barrier(
                    cb,
                    vk::PipelineStageFlags::TOP_OF_PIPE,
                    vk::PipelineStageFlags::ALL_COMMANDS,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &barriers,
                )
            }
        });
        if r.is_err() {
            cleanup(&images);
            return Err(xr::Result::ERROR_RUNTIME_FAILURE);
        }
        let data = SwapchainData {
            session: session.into_raw(),
            format,
            width: info.width,
            height: info.height,
            array_size: info.array_size,
            samples: info.sample_count,
            images,
            acquired: VecDeque::new(),
            waited: false,
            next: 0,
            last_released: None,
        };
        let h = rt.new_handle();
        rt.swapchains.insert(h, data);
        *out = xr::Swapchain::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

/// A swapchain whose session is alive (XR_ERROR_SESSION_LOST otherwise).
fn chain(rt: &mut state::Runtime, h: xr::Swapchain) -> XrResult<&mut SwapchainData> {
    let sess = rt
        .swapchains
        .get(&h.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?
        .session;
    rt.session(xr::Session::from_raw(sess))?;
    rt.swapchains
        .get_mut(&h.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)
}

pub(crate) extern "system" fn destroy_swapchain(swapchain: xr::Swapchain) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let c = rt
            .swapchains
            .remove(&swapchain.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if let Some(s) = rt.sessions.get(&c.session) {
            c.destroy(&s.vk);
        }
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn enumerate_swapchain_images(
    swapchain: xr::Swapchain,
    cap: u32,
    count: *mut u32,
    images: *mut xr::SwapchainImageBaseHeader,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let c = chain(&mut rt, swapchain)?;
        let out = images as *mut xr::SwapchainImageVulkanKHR;
        // SAFETY: with XR_KHR_vulkan_enable2 the app's array is XrSwapchainImageVulkan2KHR[cap].
        unsafe {
            ffi::two_call(cap, count, out, c.images.len(), |o, i| {
                if o.ty != xr::SwapchainImageVulkanKHR::TYPE {
                    return Err(xr::Result::ERROR_VALIDATION_FAILURE);
                }
                o.image = c.images[i].0.as_raw();
                Ok(())
            })
        }
    })
}

pub(crate) extern "system" fn acquire_swapchain_image(
    swapchain: xr::Swapchain,
    info: *const xr::SwapchainImageAcquireInfo,
    index: *mut u32,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let c = chain(&mut rt, swapchain)?;
        if !info.is_null() {
            // SAFETY: optional app-provided input structure, type-checked.
            unsafe { ffi::input(info) }?;
        }
        // SAFETY: checked for null.
        let index = unsafe { ffi::out_ptr(index) }?;
        if c.acquired.len() >= c.images.len() {
            return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
        }
        let i = c.next;
        c.next = (c.next + 1) % c.images.len() as u32;
        c.acquired.push_back(i);
        *index = i;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn wait_swapchain_image(
    swapchain: xr::Swapchain,
    info: *const xr::SwapchainImageWaitInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let c = chain(&mut rt, swapchain)?;
        // SAFETY: app-provided input structure, type-checked.
        unsafe { ffi::input(info) }?;
        if c.acquired.is_empty() || c.waited {
            return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
        }
        c.waited = true;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn release_swapchain_image(
    swapchain: xr::Swapchain,
    info: *const xr::SwapchainImageReleaseInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let c = chain(&mut rt, swapchain)?;
        if !info.is_null() {
            // SAFETY: optional app-provided input structure, type-checked.
            unsafe { ffi::input(info) }?;
        }
        if !c.waited {
            return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
        }
        c.waited = false;
        c.last_released = c.acquired.pop_front();
        Ok(xr::Result::SUCCESS)
    })
}
