//! Instance, device and queue: the one [`GpuContext`] everything else is made from.
//!
//! Requirements are Vulkan 1.3 with `dynamicRendering` and `synchronization2` (no render
//! pass objects, so the same pass code draws into any image it is handed) and `multiview`
//! (stereo in one pass). Device choice prefers a discrete GPU, then integrated, virtual,
//! and finally a CPU implementation (lavapipe, what tests and CI use). The Khronos
//! validation layer is on in debug builds and tests (override with `GRASPXR_VALIDATION=0/1`);
//! its messages go to `log` and are counted ([`super::validation`]).
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::validation::{self, Counters, ValidationCounts};
use super::{GpuError, VkResultExt};
use ash::{ext, vk};
use gpu_allocator::vulkan::{Allocator, AllocatorCreateDesc};
use std::ffi::{CStr, c_char};
use std::path::PathBuf;
use std::sync::{Arc, Mutex};

const VALIDATION_LAYER: &CStr = c"VK_LAYER_KHRONOS_validation";

/// How to create a context.
#[derive(Clone, Debug)]
pub struct ContextOptions {
    /// Enable the Khronos validation layer (when installed; a warning otherwise).
    pub validation: bool,
    /// Where the pipeline cache is loaded from and saved to on drop (none: in memory only).
    pub pipeline_cache_path: Option<PathBuf>,
    /// Presenting to a window on this display: enables the surface instance extensions it
    /// needs and `VK_KHR_swapchain` on the device ([`super::swapchain`]).
    pub window_display: Option<raw_window_handle::RawDisplayHandle>,
}

impl Default for ContextOptions {
    /// Validation in debug builds, or as `GRASPXR_VALIDATION` says.
    fn default() -> Self {
        let validation = match std::env::var("GRASPXR_VALIDATION").ok().as_deref() {
            Some("0") | Some("false") | Some("off") => false,
            Some(_) => true,
            None => cfg!(debug_assertions),
        };
        Self {
            validation,
            pipeline_cache_path: None,
            window_display: None,
        }
    }
}

impl ContextOptions {
    /// The defaults plus a pipeline cache kept in the user's cache folder
    /// (`$XDG_CACHE_HOME/graspxr/pipeline-cache.bin`, else `~/.cache/…`), so later runs
    /// skip shader compilation on drivers that cache (the CLI uses this; tests do not).
    pub fn with_user_cache() -> Self {
        let base = std::env::var_os("XDG_CACHE_HOME")
            .map(PathBuf::from)
            .filter(|p| p.is_absolute())
            .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")));
        Self {
            pipeline_cache_path: base.map(|b| b.join("graspxr").join("pipeline-cache.bin")),
            ..Self::default()
        }
    }
}

/// Who makes the instance and the device. Vulkan itself by default; with a headset the
/// OpenXR runtime must (XR_KHR_vulkan_enable2: it adds what its compositor needs and picks
/// the GPU the headset is wired to), so `xr/` implements this over the runtime's calls and
/// the rest of the context (checks, allocator, validation counting) stays one code path.
pub trait VulkanCreator {
    /// Creates the instance described by `info` (already carrying layers and extensions).
    fn create_instance(
        &self,
        entry: &ash::Entry,
        info: &vk::InstanceCreateInfo<'_>,
    ) -> Result<vk::Instance, GpuError>;
    /// The physical device to use, or `None` to let the context pick the best one.
    fn physical_device(
        &self,
        instance: &ash::Instance,
    ) -> Result<Option<vk::PhysicalDevice>, GpuError>;
    /// Creates the logical device described by `info` on `physical`.
    fn create_device(
        &self,
        instance: &ash::Instance,
        physical: vk::PhysicalDevice,
        info: &vk::DeviceCreateInfo<'_>,
    ) -> Result<vk::Device, GpuError>;
}

/// Plain Vulkan: the loader makes both.
struct DirectCreator;

impl VulkanCreator for DirectCreator {
    fn create_instance(
        &self,
        entry: &ash::Entry,
        info: &vk::InstanceCreateInfo<'_>,
    ) -> Result<vk::Instance, GpuError> {
        // SAFETY: every pointer in `info` refers to the caller's locals alive across the call.
        match unsafe { entry.create_instance(info, None) } {
            Ok(i) => Ok(i.handle()),
            Err(vk::Result::ERROR_INCOMPATIBLE_DRIVER) => Err(GpuError::NoDevice(
                "no Vulkan driver (ICD) is installed".into(),
            )),
            Err(result) => Err(GpuError::Vk {
                call: "vkCreateInstance",
                result,
            }),
        }
    }

    fn physical_device(
        &self,
        _instance: &ash::Instance,
    ) -> Result<Option<vk::PhysicalDevice>, GpuError> {
        Ok(None)
    }

    fn create_device(
        &self,
        instance: &ash::Instance,
        physical: vk::PhysicalDevice,
        info: &vk::DeviceCreateInfo<'_>,
    ) -> Result<vk::Device, GpuError> {
        // SAFETY: physical comes from this instance; the features were checked supported.
        unsafe { instance.create_device(physical, info, None) }
            .map(|d| d.handle())
            .call("vkCreateDevice")
    }
}

/// What the device is, for reports.
#[derive(Clone, Debug, serde::Serialize)]
pub struct DeviceInfo {
    pub name: String,
    pub kind: String,
    pub api_version: String,
    pub driver_version: u32,
}

/// The device and the handles every resource needs; resources keep an `Arc` of it.
pub struct Shared {
    pub(crate) entry: ash::Entry,
    pub(crate) instance: ash::Instance,
    pub(crate) physical: vk::PhysicalDevice,
    pub(crate) device: ash::Device,
    pub(crate) queue: vk::Queue,
    pub(crate) queue_family: u32,
    pub(crate) allocator: Mutex<Option<Allocator>>,
    pub(crate) pipeline_cache: vk::PipelineCache,
    debug: Option<(ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
    counters: *mut Counters,
    validation: bool,
    cache_path: Option<PathBuf>,
    pub(crate) info: DeviceInfo,
}

// SAFETY: `counters` is a Box leaked at creation and freed in Drop after the messenger is
// destroyed; it is only read through atomics, so sharing it across threads is sound. All
// other fields are Vulkan handles or ash tables, which are Send + Sync.
unsafe impl Send for Shared {}
// SAFETY: as above; queue access is externally synchronized by GpuContext::queue_lock.
unsafe impl Sync for Shared {}

/// The Vulkan context. Cheap to clone (an `Arc`).
#[derive(Clone)]
pub struct GpuContext {
    pub(crate) shared: Arc<Shared>,
    pub(crate) queue_lock: Arc<Mutex<()>>,
}

impl GpuContext {
    /// Creates instance, device and queue. Missing loader or device is a
    /// [`GpuError::NoLoader`] / [`GpuError::NoDevice`] naming the packages to install.
    pub fn new(options: &ContextOptions) -> Result<Self, GpuError> {
        Self::with_creator(options, &[], &[], &DirectCreator)
    }

    /// Like [`Self::new`], but the instance and device are made by `creator` (an OpenXR
    /// runtime), with these extra instance and device extensions enabled.
    pub fn with_creator(
        options: &ContextOptions,
        extra_instance_extensions: &[&CStr],
        extra_device_extensions: &[&CStr],
        creator: &dyn VulkanCreator,
    ) -> Result<Self, GpuError> {
        // SAFETY: loading the system Vulkan loader runs its initialisers; it is the
        // documented way to use ash's `loaded` feature.
        let entry = unsafe { ash::Entry::load() }.map_err(|e| GpuError::NoLoader(e.to_string()))?;
        // SAFETY: entry is a valid loaded entry.
        let version = unsafe { entry.try_enumerate_instance_version() }
            .call("vkEnumerateInstanceVersion")?
            .unwrap_or(vk::API_VERSION_1_0);
        if version < vk::API_VERSION_1_3 {
            return Err(GpuError::NoDevice(format!(
                "the Vulkan loader is {}.{}, 1.3 is needed",
                vk::api_version_major(version),
                vk::api_version_minor(version)
            )));
        }
        // SAFETY: entry is valid; the call only reads.
        let layers = unsafe { entry.enumerate_instance_layer_properties() }
            .call("vkEnumerateInstanceLayerProperties")?;
        let has_layer = |name: &CStr| {
            layers
                .iter()
                .any(|l| l.layer_name_as_c_str().is_ok_and(|n| n == name))
        };
        let validation = options.validation && has_layer(VALIDATION_LAYER);
        if options.validation && !validation {
            log::warn!(
                "the Khronos validation layer is not installed (apt-get install vulkan-validationlayers); running without it"
            );
        }
        // SAFETY: as above.
        let extensions = unsafe { entry.enumerate_instance_extension_properties(None) }
            .call("vkEnumerateInstanceExtensionProperties")?;
        let has_debug_utils = extensions
            .iter()
            .any(|e| e.extension_name_as_c_str() == Ok(ext::debug_utils::NAME));

        let app = vk::ApplicationInfo::default()
            .application_name(c"graspxr")
            .application_version(1)
            .engine_name(c"graspxr")
            .api_version(vk::API_VERSION_1_3);
        let layer_names: Vec<*const c_char> = if validation {
            vec![VALIDATION_LAYER.as_ptr()]
        } else {
            Vec::new()
        };
        let mut ext_names: Vec<*const c_char> = if has_debug_utils {
            vec![ext::debug_utils::NAME.as_ptr()]
        } else {
            Vec::new()
        };
        if let Some(display) = options.window_display {
            let needed = ash_window::enumerate_required_extensions(display).map_err(|e| {
                GpuError::Invalid(format!(
                    "this window system has no Vulkan surface support ({e}); run headless (graspxr render) instead"
                ))
            })?;
            ext_names.extend_from_slice(needed);
        }
        for e in extra_instance_extensions {
            if !extensions
                .iter()
                .any(|have| have.extension_name_as_c_str() == Ok(*e))
            {
                return Err(GpuError::NoDevice(format!(
                    "the Vulkan instance lacks {}",
                    e.to_string_lossy()
                )));
            }
            ext_names.push(e.as_ptr());
        }
        let counters = Box::into_raw(Box::new(Counters::default()));
        let mut messenger_info = vk::DebugUtilsMessengerCreateInfoEXT::default()
            .message_severity(
                vk::DebugUtilsMessageSeverityFlagsEXT::ERROR
                    | vk::DebugUtilsMessageSeverityFlagsEXT::WARNING
                    | vk::DebugUtilsMessageSeverityFlagsEXT::INFO,
            )
            .message_type(
                vk::DebugUtilsMessageTypeFlagsEXT::GENERAL
                    | vk::DebugUtilsMessageTypeFlagsEXT::VALIDATION
                    | vk::DebugUtilsMessageTypeFlagsEXT::PERFORMANCE,
            )
            .pfn_user_callback(Some(validation::callback))
            .user_data(counters.cast());
        let mut create = vk::InstanceCreateInfo::default()
            .application_info(&app)
            .enabled_layer_names(&layer_names)
            .enabled_extension_names(&ext_names);
        if has_debug_utils {
            // Also reports problems of vkCreateInstance/vkDestroyInstance themselves.
            create = create.push_next(&mut messenger_info);
        }
        let instance = match creator.create_instance(&entry, &create) {
            // SAFETY: the handle was just created from this entry's vkCreateInstance.
            Ok(raw) => unsafe { ash::Instance::load(entry.static_fn(), raw) },
            Err(e) => {
                // SAFETY: counters came from Box::into_raw above and no messenger uses it.
                drop(unsafe { Box::from_raw(counters) });
                return Err(e);
            }
        };
        let debug = if has_debug_utils {
            let du = ext::debug_utils::Instance::new(&entry, &instance);
            // SAFETY: instance has debug_utils enabled; messenger_info's user data outlives
            // the messenger (freed in Drop after destroying it).
            match unsafe { du.create_debug_utils_messenger(&messenger_info, None) } {
                Ok(m) => Some((du, m)),
                Err(e) => {
                    log::warn!("debug messenger: {e}");
                    None
                }
            }
        } else {
            None
        };

        // From here on, failing must still destroy the instance: build a guard.
        struct InstanceGuard<'a> {
            instance: &'a ash::Instance,
            debug: Option<&'a (ext::debug_utils::Instance, vk::DebugUtilsMessengerEXT)>,
            counters: *mut Counters,
            armed: bool,
        }
        impl Drop for InstanceGuard<'_> {
            fn drop(&mut self) {
                if self.armed {
                    // SAFETY: nothing was created from the instance but the messenger.
                    unsafe {
                        if let Some((du, m)) = self.debug {
                            du.destroy_debug_utils_messenger(*m, None);
                        }
                        self.instance.destroy_instance(None);
                        drop(Box::from_raw(self.counters));
                    }
                }
            }
        }
        let mut guard = InstanceGuard {
            instance: &instance,
            debug: debug.as_ref(),
            counters,
            armed: true,
        };

        let (physical, queue_family, props) =
            pick_device(&instance, creator.physical_device(&instance)?)?;
        let priorities = [1.0f32];
        let queue_info = [vk::DeviceQueueCreateInfo::default()
            .queue_family_index(queue_family)
            .queue_priorities(&priorities)];
        let mut f11 = vk::PhysicalDeviceVulkan11Features::default().multiview(true);
        let mut f13 = vk::PhysicalDeviceVulkan13Features::default()
            .dynamic_rendering(true)
            .synchronization2(true);
        let mut device_exts: Vec<*const c_char> = if options.window_display.is_some() {
            vec![ash::khr::swapchain::NAME.as_ptr()]
        } else {
            Vec::new()
        };
        device_exts.extend(extra_device_extensions.iter().map(|e| e.as_ptr()));
        let device_info = vk::DeviceCreateInfo::default()
            .queue_create_infos(&queue_info)
            .enabled_extension_names(&device_exts)
            .push_next(&mut f11)
            .push_next(&mut f13);
        let raw_device = creator.create_device(&instance, physical, &device_info)?;
        // SAFETY: the handle was just created on this instance.
        let device = unsafe { ash::Device::load(instance.fp_v1_0(), raw_device) };
        // SAFETY: the family/index pair was requested in device_info.
        let queue = unsafe { device.get_device_queue(queue_family, 0) };

        let allocator = Allocator::new(&AllocatorCreateDesc {
            instance: instance.clone(),
            device: device.clone(),
            physical_device: physical,
            debug_settings: Default::default(),
            buffer_device_address: false,
            allocation_sizes: Default::default(),
        })
        .map_err(|e| GpuError::Memory(e.to_string()));
        let allocator = match allocator {
            Ok(a) => a,
            Err(e) => {
                // SAFETY: the device has no child objects yet.
                unsafe { device.destroy_device(None) };
                return Err(e);
            }
        };
        let initial = options
            .pipeline_cache_path
            .as_ref()
            .and_then(|p| std::fs::read(p).ok())
            .unwrap_or_default();
        // Drivers check the cache header and ignore data from another device or version.
        let cache_info = vk::PipelineCacheCreateInfo::default().initial_data(&initial);
        // SAFETY: device is valid; initial data is a readable slice.
        let pipeline_cache = unsafe { device.create_pipeline_cache(&cache_info, None) }
            .call("vkCreatePipelineCache")?;

        guard.armed = false;
        drop(guard);
        let name = props
            .device_name_as_c_str()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let info = DeviceInfo {
            name,
            kind: format!("{:?}", props.device_type),
            api_version: format!(
                "{}.{}.{}",
                vk::api_version_major(props.api_version),
                vk::api_version_minor(props.api_version),
                vk::api_version_patch(props.api_version)
            ),
            driver_version: props.driver_version,
        };
        log::info!("Vulkan device: {} ({})", info.name, info.kind);
        Ok(Self {
            shared: Arc::new(Shared {
                entry,
                instance,
                physical,
                device,
                queue,
                queue_family,
                allocator: Mutex::new(Some(allocator)),
                pipeline_cache,
                debug,
                counters,
                validation,
                cache_path: options.pipeline_cache_path.clone(),
                info,
            }),
            queue_lock: Arc::new(Mutex::new(())),
        })
    }

    /// The device in words.
    pub fn info(&self) -> &DeviceInfo {
        &self.shared.info
    }

    /// Validation messages counted so far (errors and warnings from the layer).
    pub fn validation_counts(&self) -> ValidationCounts {
        // SAFETY: counters is valid for the life of Shared (see its Drop).
        unsafe { &*self.shared.counters }.snapshot(self.shared.validation)
    }

    /// Whether the Khronos validation layer is enabled.
    pub fn validation_enabled(&self) -> bool {
        self.shared.validation
    }

    pub fn device(&self) -> &ash::Device {
        &self.shared.device
    }

    /// The physical device (a window swapchain queries surface support on it).
    pub fn physical_device(&self) -> vk::PhysicalDevice {
        self.shared.physical
    }

    pub fn instance(&self) -> &ash::Instance {
        &self.shared.instance
    }

    /// The queue, for a library that submits its own uploads on the calling thread (the
    /// egui renderer). Only for single-threaded users: it bypasses the queue lock.
    pub fn queue_for_uploads(&self) -> vk::Queue {
        self.shared.queue
    }

    pub fn queue_family(&self) -> u32 {
        self.shared.queue_family
    }

    /// Waits until the device is idle (before destroying per-frame resources in bulk).
    pub fn wait_idle(&self) -> Result<(), GpuError> {
        let _q = self.queue_lock.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: the queue lock is held, so no other thread submits meanwhile.
        unsafe { self.shared.device.device_wait_idle() }.call("vkDeviceWaitIdle")
    }
}

/// Picks the best device with Vulkan 1.3, the three features and a graphics queue.
/// When `only` is given (the headset's GPU) that device must qualify; nothing else is tried.
fn pick_device(
    instance: &ash::Instance,
    only: Option<vk::PhysicalDevice>,
) -> Result<(vk::PhysicalDevice, u32, vk::PhysicalDeviceProperties), GpuError> {
    let devices = match only {
        Some(pd) => vec![pd],
        None => {
            // SAFETY: instance is valid.
            unsafe { instance.enumerate_physical_devices() }.call("vkEnumeratePhysicalDevices")?
        }
    };
    if devices.is_empty() {
        return Err(GpuError::NoDevice("no Vulkan device found".into()));
    }
    let mut best: Option<(u32, vk::PhysicalDevice, u32, vk::PhysicalDeviceProperties)> = None;
    let mut why = Vec::new();
    for pd in devices {
        // SAFETY: pd comes from this instance.
        let props = unsafe { instance.get_physical_device_properties(pd) };
        let name = props
            .device_name_as_c_str()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        if props.api_version < vk::API_VERSION_1_3 {
            why.push(format!("{name}: Vulkan < 1.3"));
            continue;
        }
        let mut f11 = vk::PhysicalDeviceVulkan11Features::default();
        let mut f13 = vk::PhysicalDeviceVulkan13Features::default();
        let mut f2 = vk::PhysicalDeviceFeatures2::default()
            .push_next(&mut f11)
            .push_next(&mut f13);
        // SAFETY: pd is valid and the chain holds structs the device's version knows.
        unsafe { instance.get_physical_device_features2(pd, &mut f2) };
        if f11.multiview == 0 || f13.dynamic_rendering == 0 || f13.synchronization2 == 0 {
            why.push(format!(
                "{name}: lacks multiview/dynamicRendering/synchronization2"
            ));
            continue;
        }
        // SAFETY: pd is valid.
        let families = unsafe { instance.get_physical_device_queue_family_properties(pd) };
        let Some(family) = families
            .iter()
            .position(|f| f.queue_flags.contains(vk::QueueFlags::GRAPHICS))
        else {
            why.push(format!("{name}: no graphics queue"));
            continue;
        };
        let score = match props.device_type {
            vk::PhysicalDeviceType::DISCRETE_GPU => 4,
            vk::PhysicalDeviceType::INTEGRATED_GPU => 3,
            vk::PhysicalDeviceType::VIRTUAL_GPU => 2,
            vk::PhysicalDeviceType::CPU => 1,
            _ => 0,
        };
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, pd, family as u32, props));
        }
    }
    best.map(|(_, pd, f, p)| (pd, f, p))
        .ok_or_else(|| GpuError::NoDevice(why.join("; ")))
}

impl Drop for Shared {
    fn drop(&mut self) {
        // SAFETY: every resource holds an Arc<Shared>, so none is alive now; the device is
        // idled before destruction; the allocator's memory is freed before the device goes.
        unsafe {
            let _ = self.device.device_wait_idle();
            if let Some(path) = &self.cache_path
                && let Ok(data) = self.device.get_pipeline_cache_data(self.pipeline_cache)
            {
                if let Some(dir) = path.parent() {
                    let _ = std::fs::create_dir_all(dir);
                }
                let _ = std::fs::write(path, data);
            }
            self.device
                .destroy_pipeline_cache(self.pipeline_cache, None);
            if let Ok(mut a) = self.allocator.lock() {
                a.take();
            }
            self.device.destroy_device(None);
            if let Some((du, m)) = self.debug.take() {
                du.destroy_debug_utils_messenger(m, None);
            }
            self.instance.destroy_instance(None);
            drop(Box::from_raw(self.counters));
        }
        let _ = &self.entry;
    }
}
