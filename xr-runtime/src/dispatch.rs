//! xrGetInstanceProcAddr: the name → function table.
//!
//! Every entry is assigned through its openxr-sys `pfn` type first, so the compiler
//! checks each function's real signature before it is erased to PFN_xrVoidFunction.
//! Extension functions are handed out only when their extension was enabled.

use crate::state;
use crate::{
    actions, debug_utils, ffi, frame, hand_tracking, instance, paths, session, spaces, swapchain,
    views, vulkan,
};
use openxr_sys as xr;
use openxr_sys::Handle as _;
use openxr_sys::pfn;
use std::ffi::c_char;

#[derive(Clone, Copy, PartialEq, Eq, Debug)]
pub(crate) enum Gate {
    /// Callable with XR_NULL_HANDLE (before an instance exists).
    Global,
    Core,
    Vulkan2,
    HandTracking,
    DebugUtils,
    Timespec,
}

macro_rules! entry {
    ($name:literal, $gate:ident, $ty:ident, $f:path) => {{
        let f: pfn::$ty = $f;
        // SAFETY: function pointers of any signature share one representation; the loader
        // casts it back to `pfn::$ty` by name.
        ($name, Gate::$gate, unsafe {
            std::mem::transmute::<pfn::$ty, pfn::VoidFunction>(f)
        })
    }};
}

pub(crate) fn table() -> Vec<(&'static str, Gate, pfn::VoidFunction)> {
    vec![
        entry!(
            "xrGetInstanceProcAddr",
            Global,
            GetInstanceProcAddr,
            get_instance_proc_addr
        ),
        entry!(
            "xrEnumerateApiLayerProperties",
            Global,
            EnumerateApiLayerProperties,
            instance::enumerate_api_layer_properties
        ),
        entry!(
            "xrEnumerateInstanceExtensionProperties",
            Global,
            EnumerateInstanceExtensionProperties,
            instance::enumerate_instance_extension_properties
        ),
        entry!(
            "xrCreateInstance",
            Global,
            CreateInstance,
            instance::create_instance
        ),
        entry!(
            "xrDestroyInstance",
            Core,
            DestroyInstance,
            instance::destroy_instance
        ),
        entry!(
            "xrResultToString",
            Core,
            ResultToString,
            instance::result_to_string
        ),
        entry!(
            "xrStructureTypeToString",
            Core,
            StructureTypeToString,
            instance::structure_type_to_string
        ),
        entry!(
            "xrGetInstanceProperties",
            Core,
            GetInstanceProperties,
            instance::get_instance_properties
        ),
        entry!("xrGetSystem", Core, GetSystem, instance::get_system),
        entry!(
            "xrGetSystemProperties",
            Core,
            GetSystemProperties,
            instance::get_system_properties
        ),
        entry!(
            "xrCreateSession",
            Core,
            CreateSession,
            session::create_session
        ),
        entry!(
            "xrDestroySession",
            Core,
            DestroySession,
            session::destroy_session
        ),
        entry!("xrDestroySpace", Core, DestroySpace, spaces::destroy_space),
        entry!(
            "xrEnumerateSwapchainFormats",
            Core,
            EnumerateSwapchainFormats,
            swapchain::enumerate_swapchain_formats
        ),
        entry!(
            "xrCreateSwapchain",
            Core,
            CreateSwapchain,
            swapchain::create_swapchain
        ),
        entry!(
            "xrDestroySwapchain",
            Core,
            DestroySwapchain,
            swapchain::destroy_swapchain
        ),
        entry!(
            "xrEnumerateSwapchainImages",
            Core,
            EnumerateSwapchainImages,
            swapchain::enumerate_swapchain_images
        ),
        entry!(
            "xrAcquireSwapchainImage",
            Core,
            AcquireSwapchainImage,
            swapchain::acquire_swapchain_image
        ),
        entry!(
            "xrWaitSwapchainImage",
            Core,
            WaitSwapchainImage,
            swapchain::wait_swapchain_image
        ),
        entry!(
            "xrReleaseSwapchainImage",
            Core,
            ReleaseSwapchainImage,
            swapchain::release_swapchain_image
        ),
        entry!("xrBeginSession", Core, BeginSession, session::begin_session),
        entry!("xrEndSession", Core, EndSession, session::end_session),
        entry!(
            "xrRequestExitSession",
            Core,
            RequestExitSession,
            session::request_exit_session
        ),
        entry!(
            "xrEnumerateReferenceSpaces",
            Core,
            EnumerateReferenceSpaces,
            spaces::enumerate_reference_spaces
        ),
        entry!(
            "xrCreateReferenceSpace",
            Core,
            CreateReferenceSpace,
            spaces::create_reference_space
        ),
        entry!(
            "xrCreateActionSpace",
            Core,
            CreateActionSpace,
            spaces::create_action_space
        ),
        entry!("xrLocateSpace", Core, LocateSpace, spaces::locate_space),
        entry!(
            "xrEnumerateViewConfigurations",
            Core,
            EnumerateViewConfigurations,
            views::enumerate_view_configurations
        ),
        entry!(
            "xrEnumerateEnvironmentBlendModes",
            Core,
            EnumerateEnvironmentBlendModes,
            views::enumerate_environment_blend_modes
        ),
        entry!(
            "xrGetViewConfigurationProperties",
            Core,
            GetViewConfigurationProperties,
            views::get_view_configuration_properties
        ),
        entry!(
            "xrEnumerateViewConfigurationViews",
            Core,
            EnumerateViewConfigurationViews,
            views::enumerate_view_configuration_views
        ),
        entry!("xrBeginFrame", Core, BeginFrame, frame::begin_frame),
        entry!("xrLocateViews", Core, LocateViews, views::locate_views),
        entry!("xrEndFrame", Core, EndFrame, frame::end_frame),
        entry!("xrWaitFrame", Core, WaitFrame, frame::wait_frame),
        entry!(
            "xrApplyHapticFeedback",
            Core,
            ApplyHapticFeedback,
            actions::apply_haptic_feedback
        ),
        entry!(
            "xrStopHapticFeedback",
            Core,
            StopHapticFeedback,
            actions::stop_haptic_feedback
        ),
        entry!("xrPollEvent", Core, PollEvent, session::poll_event),
        entry!("xrStringToPath", Core, StringToPath, paths::string_to_path),
        entry!("xrPathToString", Core, PathToString, paths::path_to_string),
        entry!(
            "xrGetReferenceSpaceBoundsRect",
            Core,
            GetReferenceSpaceBoundsRect,
            spaces::get_reference_space_bounds_rect
        ),
        entry!(
            "xrGetActionStateBoolean",
            Core,
            GetActionStateBoolean,
            actions::get_action_state_boolean
        ),
        entry!(
            "xrGetActionStateFloat",
            Core,
            GetActionStateFloat,
            actions::get_action_state_float
        ),
        entry!(
            "xrGetActionStateVector2f",
            Core,
            GetActionStateVector2f,
            actions::get_action_state_vector2f
        ),
        entry!(
            "xrGetActionStatePose",
            Core,
            GetActionStatePose,
            actions::get_action_state_pose
        ),
        entry!(
            "xrCreateActionSet",
            Core,
            CreateActionSet,
            actions::create_action_set
        ),
        entry!(
            "xrDestroyActionSet",
            Core,
            DestroyActionSet,
            actions::destroy_action_set
        ),
        entry!("xrCreateAction", Core, CreateAction, actions::create_action),
        entry!(
            "xrDestroyAction",
            Core,
            DestroyAction,
            actions::destroy_action
        ),
        entry!(
            "xrSuggestInteractionProfileBindings",
            Core,
            SuggestInteractionProfileBindings,
            actions::suggest_interaction_profile_bindings
        ),
        entry!(
            "xrAttachSessionActionSets",
            Core,
            AttachSessionActionSets,
            actions::attach_session_action_sets
        ),
        entry!(
            "xrGetCurrentInteractionProfile",
            Core,
            GetCurrentInteractionProfile,
            actions::get_current_interaction_profile
        ),
        entry!("xrSyncActions", Core, SyncActions, actions::sync_actions),
        entry!(
            "xrEnumerateBoundSourcesForAction",
            Core,
            EnumerateBoundSourcesForAction,
            actions::enumerate_bound_sources_for_action
        ),
        entry!(
            "xrGetInputSourceLocalizedName",
            Core,
            GetInputSourceLocalizedName,
            actions::get_input_source_localized_name
        ),
        // XR_KHR_vulkan_enable2
        entry!(
            "xrCreateVulkanInstanceKHR",
            Vulkan2,
            CreateVulkanInstanceKHR,
            vulkan::create_vulkan_instance
        ),
        entry!(
            "xrGetVulkanGraphicsDevice2KHR",
            Vulkan2,
            GetVulkanGraphicsDevice2KHR,
            vulkan::get_vulkan_graphics_device2
        ),
        entry!(
            "xrCreateVulkanDeviceKHR",
            Vulkan2,
            CreateVulkanDeviceKHR,
            vulkan::create_vulkan_device
        ),
        entry!(
            "xrGetVulkanGraphicsRequirements2KHR",
            Vulkan2,
            GetVulkanGraphicsRequirements2KHR,
            vulkan::get_graphics_requirements2
        ),
        // XR_EXT_hand_tracking
        entry!(
            "xrCreateHandTrackerEXT",
            HandTracking,
            CreateHandTrackerEXT,
            hand_tracking::create_hand_tracker
        ),
        entry!(
            "xrDestroyHandTrackerEXT",
            HandTracking,
            DestroyHandTrackerEXT,
            hand_tracking::destroy_hand_tracker
        ),
        entry!(
            "xrLocateHandJointsEXT",
            HandTracking,
            LocateHandJointsEXT,
            hand_tracking::locate_hand_joints
        ),
        // XR_EXT_debug_utils
        entry!(
            "xrSetDebugUtilsObjectNameEXT",
            DebugUtils,
            SetDebugUtilsObjectNameEXT,
            debug_utils::set_object_name
        ),
        entry!(
            "xrCreateDebugUtilsMessengerEXT",
            DebugUtils,
            CreateDebugUtilsMessengerEXT,
            debug_utils::create_messenger
        ),
        entry!(
            "xrDestroyDebugUtilsMessengerEXT",
            DebugUtils,
            DestroyDebugUtilsMessengerEXT,
            debug_utils::destroy_messenger
        ),
        entry!(
            "xrSubmitDebugUtilsMessageEXT",
            DebugUtils,
            SubmitDebugUtilsMessageEXT,
            debug_utils::submit_message
        ),
        entry!(
            "xrSessionBeginDebugUtilsLabelRegionEXT",
            DebugUtils,
            SessionBeginDebugUtilsLabelRegionEXT,
            debug_utils::begin_label_region
        ),
        entry!(
            "xrSessionEndDebugUtilsLabelRegionEXT",
            DebugUtils,
            SessionEndDebugUtilsLabelRegionEXT,
            debug_utils::end_label_region
        ),
        entry!(
            "xrSessionInsertDebugUtilsLabelEXT",
            DebugUtils,
            SessionInsertDebugUtilsLabelEXT,
            debug_utils::insert_label
        ),
        // XR_KHR_convert_timespec_time
        entry!(
            "xrConvertTimespecTimeToTimeKHR",
            Timespec,
            ConvertTimespecTimeToTimeKHR,
            instance::convert_timespec_to_time
        ),
        entry!(
            "xrConvertTimeToTimespecTimeKHR",
            Timespec,
            ConvertTimeToTimespecTimeKHR,
            instance::convert_time_to_timespec
        ),
    ]
}

pub(crate) extern "system" fn get_instance_proc_addr(
    instance: xr::Instance,
    name: *const c_char,
    function: *mut Option<pfn::VoidFunction>,
) -> xr::Result {
    ffi::guard(|| {
        // SAFETY: checked for null.
        let out = unsafe { ffi::out_ptr(function) }?;
        *out = None;
        // SAFETY: the caller's NUL-terminated name.
        let name = unsafe { ffi::cstr(name) }?;
        let entry = table().into_iter().find(|e| e.0 == name);
        if instance == xr::Instance::NULL {
            return match entry {
                Some((_, Gate::Global, f)) => {
                    *out = Some(f);
                    Ok(xr::Result::SUCCESS)
                }
                _ => Err(xr::Result::ERROR_HANDLE_INVALID),
            };
        }
        let exts = state::lock().instance(instance)?.exts;
        let Some((_, gate, f)) = entry else {
            return Err(xr::Result::ERROR_FUNCTION_UNSUPPORTED);
        };
        let enabled = match gate {
            Gate::Global | Gate::Core => true,
            Gate::Vulkan2 => exts.vulkan2,
            Gate::HandTracking => exts.hand_tracking,
            Gate::DebugUtils => exts.debug_utils,
            Gate::Timespec => exts.timespec,
        };
        if !enabled {
            return Err(xr::Result::ERROR_FUNCTION_UNSUPPORTED);
        }
        *out = Some(f);
        Ok(xr::Result::SUCCESS)
    })
}

#[cfg(test)]
mod tests {
    #[test]
    fn table_has_55_core_commands_and_unique_names() {
        let t = super::table();
        let core = t
            .iter()
            .filter(|e| matches!(e.1, super::Gate::Global | super::Gate::Core))
            .count();
        assert_eq!(core, 55);
        let mut names: Vec<_> = t.iter().map(|e| e.0).collect();
        names.sort();
        names.dedup();
        assert_eq!(names.len(), t.len());
    }
}
