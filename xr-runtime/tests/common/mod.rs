//! Test harness: drives the runtime through the real Khronos loader with a real Vulkan
//! device (lavapipe) made through XR_KHR_vulkan_enable2, validation layer on.
#![allow(dead_code)]

use ash::vk::{self, Handle};
use openxr as xr;
use std::ffi::c_void;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{Mutex, MutexGuard};

/// Environment variables are process-wide: one scenario at a time per test binary.
static SERIAL: Mutex<()> = Mutex::new(());
pub static VK_ERRORS: AtomicUsize = AtomicUsize::new(0);

pub fn serial() -> MutexGuard<'static, ()> {
    SERIAL.lock().unwrap_or_else(|e| e.into_inner())
}

/// The runtime library this test run built. `cargo test` rebuilds the cdylib in
/// target/<profile>/deps/ (next to the test binary) but does not copy it up to
/// target/<profile>/ (only `cargo build` does), so the deps/ copy is the fresh one.
pub fn runtime_lib() -> PathBuf {
    let exe = std::env::current_exe().expect("current_exe");
    let deps = exe.parent().expect("target/<profile>/deps");
    let fresh = deps.join("libgraspxr_xr_runtime.so");
    if fresh.exists() {
        return fresh;
    }
    let up = deps.parent().map(|d| d.join("libgraspxr_xr_runtime.so"));
    match up {
        Some(lib) if lib.exists() => lib,
        _ => panic!(
            "libgraspxr_xr_runtime.so is missing next to {}: `cargo test -p graspxr-xr-runtime` builds the cdylib; \
             build it with `cargo build -p graspxr-xr-runtime`",
            exe.display()
        ),
    }
}

pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("graspxr-xr-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Writes a manifest (absolute library path) and the script; points the env at them.
pub fn setup(name: &str, script: Option<&str>) -> PathBuf {
    let dir = temp_dir(name);
    let manifest = dir.join("runtime.json");
    let lib = runtime_lib();
    std::fs::write(
        &manifest,
        format!(r#"{{"file_format_version":"1.0.0","runtime":{{"name":"graspxr headless runtime","library_path":"{}"}}}}"#, lib.display()),
    )
    .unwrap();
    let out = dir.join("out");
    // SAFETY: tests in this binary hold `serial()` while they touch the environment.
    unsafe {
        std::env::set_var("XR_RUNTIME_JSON", &manifest);
        std::env::set_var("GRASPXR_XR_OUT", &out);
        std::env::set_var("XDG_RUNTIME_DIR", &dir);
        match script {
            Some(s) => {
                let p = dir.join("script.toml");
                std::fs::write(&p, s).unwrap();
                std::env::set_var("GRASPXR_XR_SCRIPT", p);
            }
            None => std::env::remove_var("GRASPXR_XR_SCRIPT"),
        }
    }
    dir
}

pub fn entry() -> xr::Entry {
    // SAFETY: Debian's libopenxr_loader.so.1 is a conforming loader.
    unsafe { xr::Entry::load(&()) }.expect("libopenxr-loader1 is installed")
}

pub fn all_exts() -> xr::ExtensionSet {
    let mut e = xr::ExtensionSet::default();
    e.khr_vulkan_enable2 = true;
    e.ext_hand_tracking = true;
    e.khr_composition_layer_depth = true;
    e.ext_debug_utils = true;
    e.khr_convert_timespec_time = true;
    e
}

pub fn create_instance(entry: &xr::Entry, exts: &xr::ExtensionSet) -> xr::Result<xr::Instance> {
    let app = xr::ApplicationInfo {
        application_name: "graspxr-xr-runtime-test",
        ..Default::default()
    };
    entry.create_instance(&app, exts, &[], &())
}

unsafe extern "system" fn vk_debug(
    severity: vk::DebugUtilsMessageSeverityFlagsEXT,
    _ty: vk::DebugUtilsMessageTypeFlagsEXT,
    data: *const vk::DebugUtilsMessengerCallbackDataEXT<'_>,
    _user: *mut c_void,
) -> vk::Bool32 {
    if severity.contains(vk::DebugUtilsMessageSeverityFlagsEXT::ERROR) {
        VK_ERRORS.fetch_add(1, Ordering::SeqCst);
        // SAFETY: the layer passes valid callback data.
        let msg = unsafe { (*data).message_as_c_str() }
            .map(|m| m.to_string_lossy().into_owned())
            .unwrap_or_default();
        eprintln!("VULKAN VALIDATION ERROR: {msg}");
    }
    vk::FALSE
}

/// Everything an app has after starting headset mode.
pub struct App {
    pub entry: xr::Entry,
    pub instance: xr::Instance,
    pub system: xr::SystemId,
    pub vk_entry: ash::Entry,
    pub vki: ash::Instance,
    pub phys: vk::PhysicalDevice,
    pub device: ash::Device,
    pub queue: vk::Queue,
    pub family: u32,
    pub pool: vk::CommandPool,
    pub session: xr::Session<xr::Vulkan>,
    pub waiter: xr::FrameWaiter,
    pub stream: xr::FrameStream<xr::Vulkan>,
}

pub fn start(exts: &xr::ExtensionSet) -> App {
    VK_ERRORS.store(0, Ordering::SeqCst);
    let entry = entry();
    let instance = create_instance(&entry, exts).expect("xrCreateInstance");
    let system = instance
        .system(xr::FormFactor::HEAD_MOUNTED_DISPLAY)
        .unwrap();
    let _req = instance
        .graphics_requirements::<xr::Vulkan>(system)
        .unwrap();
    // SAFETY: the system Vulkan loader.
    let vk_entry = unsafe { ash::Entry::load() }.expect("libvulkan1");
    let app = vk::ApplicationInfo::default().api_version(vk::make_api_version(0, 1, 1, 0));
    let layers = [c"VK_LAYER_KHRONOS_validation".as_ptr()];
    let vexts = [ash::ext::debug_utils::NAME.as_ptr()];
    let mut dbg = vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
        )
        .pfn_user_callback(Some(vk_debug));
    let ci = vk::InstanceCreateInfo::default()
        .application_info(&app)
        .enabled_layer_names(&layers)
        .enabled_extension_names(&vexts)
        .push_next(&mut dbg);
    // SAFETY: ash's and openxr's vkGetInstanceProcAddr types have the same ABI.
    let gipa = unsafe {
        std::mem::transmute::<vk::PFN_vkGetInstanceProcAddr, xr::sys::platform::VkGetInstanceProcAddr>(
            vk_entry.static_fn().get_instance_proc_addr,
        )
    };
    // SAFETY: valid create info; the runtime calls vkCreateInstance with it.
    let raw_inst =
        unsafe { instance.create_vulkan_instance(system, gipa, &ci as *const _ as *const c_void) }
            .expect("xrCreateVulkanInstanceKHR")
            .expect("vkCreateInstance");
    // SAFETY: a live instance made through this entry's loader.
    let vki = unsafe {
        ash::Instance::load(
            vk_entry.static_fn(),
            vk::Instance::from_raw(raw_inst as u64),
        )
    };
    // The messenger in pNext covers instance creation; a real one covers the rest.
    let du = ash::ext::debug_utils::Instance::new(&vk_entry, &vki);
    let dbg2 = vk::DebugUtilsMessengerCreateInfoEXT::default()
        .message_severity(
            vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING,
        )
        .message_type(
            vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION,
        )
        .pfn_user_callback(Some(vk_debug));
    // SAFETY: valid create info.
    let _messenger = unsafe { du.create_debug_utils_messenger(&dbg2, None) }.unwrap();
    // SAFETY: raw handles from the runtime / this instance.
    let phys = vk::PhysicalDevice::from_raw(
        unsafe { instance.vulkan_graphics_device(system, raw_inst) }.unwrap() as u64,
    );
    // SAFETY: a physical device of this instance.
    let family = unsafe { vki.get_physical_device_queue_family_properties(phys) }
        .iter()
        .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
        .unwrap() as u32;
    let prio = [1.0];
    let qci = [vk::DeviceQueueCreateInfo::default()
        .queue_family_index(family)
        .queue_priorities(&prio)];
    let dci = vk::DeviceCreateInfo::default().queue_create_infos(&qci);
    // SAFETY: valid create info; the runtime calls vkCreateDevice with it.
    let raw_dev = unsafe {
        instance.create_vulkan_device(
            system,
            gipa,
            phys.as_raw() as _,
            &dci as *const _ as *const c_void,
        )
    }
    .expect("xrCreateVulkanDeviceKHR")
    .expect("vkCreateDevice");
    // SAFETY: a live device of this instance.
    let device = unsafe { ash::Device::load(vki.fp_v1_0(), vk::Device::from_raw(raw_dev as u64)) };
    // SAFETY: family 0..n with one queue.
    let queue = unsafe { device.get_device_queue(family, 0) };
    // SAFETY: valid create info.
    let pool = unsafe {
        device.create_command_pool(
            &vk::CommandPoolCreateInfo::default().queue_family_index(family),
            None,
        )
    }
    .unwrap();
    // SAFETY: the handles above are live and belong together.
    let (session, waiter, stream) = unsafe {
        instance.create_session::<xr::Vulkan>(
            system,
            &xr::vulkan::SessionCreateInfo {
                instance: raw_inst,
                physical_device: phys.as_raw() as _,
                device: raw_dev,
                queue_family_index: family,
                queue_index: 0,
            },
        )
    }
    .expect("xrCreateSession");
    App {
        entry,
        instance,
        system,
        vk_entry,
        vki,
        phys,
        device,
        queue,
        family,
        pool,
        session,
        waiter,
        stream,
    }
}

impl App {
    /// Runs commands on the app's queue and waits.
    pub fn submit(&self, record: impl FnOnce(vk::CommandBuffer)) {
        let d = &self.device;
        // SAFETY: our own pool/queue, used on this thread only.
        unsafe {
            let cb = d
                .allocate_command_buffers(
                    &vk::CommandBufferAllocateInfo::default()
                        .command_pool(self.pool)
                        .command_buffer_count(1),
                )
                .unwrap()[0];
            d.begin_command_buffer(cb, &vk::CommandBufferBeginInfo::default())
                .unwrap();
            record(cb);
            d.end_command_buffer(cb).unwrap();
            let f = d
                .create_fence(&vk::FenceCreateInfo::default(), None)
                .unwrap();
            d.queue_submit(
                self.queue,
                &[vk::SubmitInfo::default().command_buffers(&[cb])],
                f,
            )
            .unwrap();
            d.wait_for_fences(&[f], true, u64::MAX).unwrap();
            d.destroy_fence(f, None);
            d.free_command_buffers(self.pool, &[cb]);
        }
    }

    /// Clears one array layer of a swapchain image (colour or depth), keeping the
    /// XR_KHR_vulkan_enable2 layout (attachment-optimal) before and after.
    pub fn clear(
        &self,
        image: vk::Image,
        depth: bool,
        layer: u32,
        colour: [f32; 4],
        depth_value: f32,
    ) {
        let aspect = if depth {
            vk::ImageAspectFlags::DEPTH
        } else {
            vk::ImageAspectFlags::COLOR
        };
        let rest = if depth {
            vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL
        } else {
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL
        };
        let range = vk::ImageSubresourceRange {
            aspect_mask: aspect,
            base_mip_level: 0,
            level_count: 1,
            base_array_layer: layer,
            layer_count: 1,
        };
        let b = |old, new, src, dst| {
            vk::ImageMemoryBarrier::default()
                .old_layout(old)
                .new_layout(new)
                .src_access_mask(src)
                .dst_access_mask(dst)
                .src_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .dst_queue_family_index(vk::QUEUE_FAMILY_IGNORED)
                .image(image)
                .subresource_range(range)
        };
        let d = &self.device;
        self.submit(|cb| {
            // SAFETY: recording on our command buffer; the image is acquired by us.
            unsafe {
                d.cmd_pipeline_barrier(
                    cb,
                    vk::PipelineStageFlags::ALL_COMMANDS,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &[b(
                        rest,
                        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        vk::AccessFlags::MEMORY_WRITE,
                        vk::AccessFlags::TRANSFER_WRITE,
                    )],
                );
                if depth {
                    d.cmd_clear_depth_stencil_image(
                        cb,
                        image,
                        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        &vk::ClearDepthStencilValue {
                            depth: depth_value,
                            stencil: 0,
                        },
                        &[range],
                    );
                } else {
                    d.cmd_clear_color_image(
                        cb,
                        image,
                        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        &vk::ClearColorValue { float32: colour },
                        &[range],
                    );
                }
                d.cmd_pipeline_barrier(
                    cb,
                    vk::PipelineStageFlags::TRANSFER,
                    vk::PipelineStageFlags::ALL_COMMANDS,
                    vk::DependencyFlags::empty(),
                    &[],
                    &[],
                    &[b(
                        vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                        rest,
                        vk::AccessFlags::TRANSFER_WRITE,
                        vk::AccessFlags::MEMORY_READ,
                    )],
                );
            }
        });
    }

    /// Drains xrPollEvent; returns the session states seen.
    pub fn poll_states(&self) -> Vec<xr::SessionState> {
        let mut buf = xr::EventDataBuffer::new();
        let mut out = Vec::new();
        while let Some(e) = self.instance.poll_event(&mut buf).unwrap() {
            if let xr::Event::SessionStateChanged(s) = e {
                out.push(s.state());
            }
        }
        out
    }

    pub fn destroy(self) {
        // SAFETY: the device is idle after the session is gone.
        unsafe {
            self.device.device_wait_idle().unwrap();
            self.device.destroy_command_pool(self.pool, None);
        }
        drop(self.stream);
        drop(self.waiter);
        drop(self.session);
        // SAFETY: everything made from the device/instance is destroyed.
        unsafe {
            self.device.destroy_device(None);
        }
        drop(self.instance);
    }
}

/// Reads events.jsonl as JSON values.
pub fn events(out: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(out.join("events.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| {
            serde_json::from_str(l).unwrap_or_else(|e| panic!("bad events.jsonl line {l:?}: {e}"))
        })
        .collect()
}
