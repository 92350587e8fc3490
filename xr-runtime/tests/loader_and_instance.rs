//! Loader handshake, the function table, the system, and script errors.

mod common;

use common::*;
use openxr as xr;
use std::ffi::CString;
use xr::sys;

const CORE: [&str; 55] = [
    "xrGetInstanceProcAddr",
    "xrEnumerateApiLayerProperties",
    "xrEnumerateInstanceExtensionProperties",
    "xrCreateInstance",
    "xrDestroyInstance",
    "xrResultToString",
    "xrStructureTypeToString",
    "xrGetInstanceProperties",
    "xrGetSystem",
    "xrGetSystemProperties",
    "xrCreateSession",
    "xrDestroySession",
    "xrDestroySpace",
    "xrEnumerateSwapchainFormats",
    "xrCreateSwapchain",
    "xrDestroySwapchain",
    "xrEnumerateSwapchainImages",
    "xrAcquireSwapchainImage",
    "xrWaitSwapchainImage",
    "xrReleaseSwapchainImage",
    "xrBeginSession",
    "xrEndSession",
    "xrRequestExitSession",
    "xrEnumerateReferenceSpaces",
    "xrCreateReferenceSpace",
    "xrCreateActionSpace",
    "xrLocateSpace",
    "xrEnumerateViewConfigurations",
    "xrEnumerateEnvironmentBlendModes",
    "xrGetViewConfigurationProperties",
    "xrEnumerateViewConfigurationViews",
    "xrBeginFrame",
    "xrLocateViews",
    "xrEndFrame",
    "xrWaitFrame",
    "xrApplyHapticFeedback",
    "xrStopHapticFeedback",
    "xrPollEvent",
    "xrStringToPath",
    "xrPathToString",
    "xrGetReferenceSpaceBoundsRect",
    "xrGetActionStateBoolean",
    "xrGetActionStateFloat",
    "xrGetActionStateVector2f",
    "xrGetActionStatePose",
    "xrCreateActionSet",
    "xrDestroyActionSet",
    "xrCreateAction",
    "xrDestroyAction",
    "xrSuggestInteractionProfileBindings",
    "xrAttachSessionActionSets",
    "xrGetCurrentInteractionProfile",
    "xrSyncActions",
    "xrEnumerateBoundSourcesForAction",
    "xrGetInputSourceLocalizedName",
];

const EXT: [&str; 16] = [
    "xrCreateVulkanInstanceKHR",
    "xrGetVulkanGraphicsDevice2KHR",
    "xrCreateVulkanDeviceKHR",
    "xrGetVulkanGraphicsRequirements2KHR",
    "xrCreateHandTrackerEXT",
    "xrDestroyHandTrackerEXT",
    "xrLocateHandJointsEXT",
    "xrSetDebugUtilsObjectNameEXT",
    "xrCreateDebugUtilsMessengerEXT",
    "xrDestroyDebugUtilsMessengerEXT",
    "xrSubmitDebugUtilsMessageEXT",
    "xrSessionBeginDebugUtilsLabelRegionEXT",
    "xrSessionEndDebugUtilsLabelRegionEXT",
    "xrSessionInsertDebugUtilsLabelEXT",
    "xrConvertTimespecTimeToTimeKHR",
    "xrConvertTimeToTimespecTimeKHR",
];

fn proc_addr(i: &xr::Instance, name: &str) -> (sys::Result, bool) {
    let c = CString::new(name).unwrap();
    let mut f = None;
    // SAFETY: valid instance, name and output.
    let r = unsafe { (i.fp().get_instance_proc_addr)(i.as_raw(), c.as_ptr(), &mut f) };
    (r, f.is_some())
}

#[test]
fn every_core_and_extension_function_is_there() {
    let _g = serial();
    setup("procs", None);
    let entry = entry();
    let names: Vec<String> = entry
        .enumerate_extensions()
        .unwrap()
        .names()
        .iter()
        .map(|n| {
            String::from_utf8_lossy(n)
                .trim_end_matches(char::from(0))
                .to_owned()
        })
        .collect();
    for e in [
        "XR_KHR_vulkan_enable2",
        "XR_EXT_hand_tracking",
        "XR_KHR_composition_layer_depth",
        "XR_EXT_debug_utils",
        "XR_KHR_convert_timespec_time",
    ] {
        assert!(
            names.iter().any(|n| n == e),
            "{e} not advertised: {names:?}"
        );
    }
    // The openxr crate refuses to load an Instance with any null core/extension pointer.
    let i = create_instance(&entry, &all_exts()).expect("instance through the loader");
    for n in CORE.iter().chain(EXT.iter()) {
        assert_eq!(proc_addr(&i, n), (sys::Result::SUCCESS, true), "{n}");
    }
    assert_eq!(
        proc_addr(&i, "xrNoSuchFunction"),
        (sys::Result::ERROR_FUNCTION_UNSUPPORTED, false)
    );
    let props = i.properties().unwrap();
    assert_eq!(props.runtime_name, "graspxr headless runtime");
    let sys_id = i.system(xr::FormFactor::HEAD_MOUNTED_DISPLAY).unwrap();
    let sp = i.system_properties(sys_id).unwrap();
    assert_eq!(sp.system_name, "graspxr headless HMD");
    assert!(i.supports_hand_tracking(sys_id).unwrap());
    assert_eq!(
        i.enumerate_view_configurations(sys_id).unwrap(),
        [xr::ViewConfigurationType::PRIMARY_STEREO]
    );
    let views = i
        .enumerate_view_configuration_views(sys_id, xr::ViewConfigurationType::PRIMARY_STEREO)
        .unwrap();
    assert_eq!(views.len(), 2);
    assert_eq!(
        (
            views[0].recommended_image_rect_width,
            views[0].max_image_rect_width
        ),
        (640, 1280)
    );
    assert_eq!(
        i.enumerate_environment_blend_modes(sys_id, xr::ViewConfigurationType::PRIMARY_STEREO)
            .unwrap(),
        [xr::EnvironmentBlendMode::OPAQUE]
    );
    let p = i.string_to_path("/user/hand/left").unwrap();
    assert_eq!(i.path_to_string(p).unwrap(), "/user/hand/left");
    assert!(i.string_to_path("/user/hand/").is_err());
    // timespec conversion is CLOCK_MONOTONIC.
    let now = i.now().unwrap().as_nanos();
    assert!(now > 0);
    drop(i);

    // Extension functions of extensions not enabled are refused.
    let mut only_vk = xr::ExtensionSet::default();
    only_vk.khr_vulkan_enable2 = true;
    let i = create_instance(&entry, &only_vk).unwrap();
    assert_eq!(
        proc_addr(&i, "xrCreateHandTrackerEXT"),
        (sys::Result::ERROR_FUNCTION_UNSUPPORTED, false)
    );
    assert_eq!(
        proc_addr(&i, "xrCreateVulkanInstanceKHR"),
        (sys::Result::SUCCESS, true)
    );
}

#[test]
fn repo_manifest_resolves_relative_to_its_folder() {
    let _g = serial();
    setup("manifest", None);
    let lib = runtime_lib();
    let repo_target = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../target/debug/libgraspxr_xr_runtime.so");
    let in_repo_target = lib
        .parent()
        .and_then(|d| d.parent())
        .and_then(|d| d.canonicalize().ok())
        == repo_target.parent().and_then(|d| d.canonicalize().ok());
    if !in_repo_target || !repo_target.exists() {
        eprintln!(
            "skipped: no <repo>/target/debug/libgraspxr_xr_runtime.so (run `cargo build -p graspxr-xr-runtime`)"
        );
        return;
    }
    let manifest = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("manifest/debug.json");
    // SAFETY: serialised by `serial()`.
    unsafe { std::env::set_var("XR_RUNTIME_JSON", manifest) };
    let entry = entry();
    // Run from elsewhere so a cwd-relative lookup would fail.
    let cwd = std::env::current_dir().unwrap();
    std::env::set_current_dir(std::env::temp_dir()).unwrap();
    let r = create_instance(&entry, &all_exts());
    std::env::set_current_dir(cwd).unwrap();
    r.expect("the loader resolves library_path relative to the manifest");
}

#[test]
#[ignore = "child process of bad_script_fails_with_one_line"]
fn child_bad_script() {
    let _g = serial();
    let script = "[display]\nwidth = 640\n\n[sesion]\nexit_request_at = 1.0\n";
    setup("badscript", Some(script));
    let r = create_instance(&entry(), &all_exts());
    assert_eq!(r.err(), Some(sys::Result::ERROR_INITIALIZATION_FAILED));
}

#[test]
fn bad_script_fails_with_one_line() {
    let _g = serial();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "child_bad_script",
            "--test-threads=1",
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        out.status.success(),
        "child failed: {stderr}{}",
        String::from_utf8_lossy(&out.stdout)
    );
    let lines: Vec<&str> = stderr
        .lines()
        .filter(|l| l.starts_with("graspxr-xr-runtime:"))
        .collect();
    assert_eq!(lines.len(), 1, "{stderr}");
    let l = lines[0];
    assert!(l.contains("script.toml:4:"), "names FILE:LINE: {l}");
    assert!(l.contains("sesion"), "says what is wrong: {l}");
}
