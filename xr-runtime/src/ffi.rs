//! Helpers for the C boundary: panic guard, structure-type checks, next-chain walking,
//! the two-call idiom and fixed-size strings.
//!
//! Every exported entry point runs inside [`guard`] so that no panic unwinds into the
//! loader or the app (that would be undefined behaviour across `extern "system"`).

use openxr_sys as xr;
use std::ffi::{CStr, c_char, c_void};
use std::panic::{AssertUnwindSafe, catch_unwind};

/// Result of runtime internals: `Err` carries the XrResult to hand back.
pub(crate) type XrResult<T> = std::result::Result<T, xr::Result>;

/// Runs an entry point's body, turning a panic into `XR_ERROR_RUNTIME_FAILURE`.
pub(crate) fn guard(f: impl FnOnce() -> XrResult<xr::Result>) -> xr::Result {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(Ok(r)) | Ok(Err(r)) => r,
        Err(_) => {
            eprintln!("graspxr-xr-runtime: internal panic caught at the API boundary");
            xr::Result::ERROR_RUNTIME_FAILURE
        }
    }
}

/// OpenXR structures whose first field is `ty: XrStructureType`.
///
/// # Safety
/// Implement only for `#[repr(C)]` structures that start with an `XrStructureType`.
pub(crate) unsafe trait XrStruct {
    const TY: xr::StructureType;
}

macro_rules! xr_structs {
    ($($t:ident),* $(,)?) => {
        // SAFETY: every listed openxr-sys type is #[repr(C)] and starts with `ty`.
        $(unsafe impl XrStruct for xr::$t { const TY: xr::StructureType = xr::$t::TYPE; })*
    };
}

xr_structs!(
    InstanceCreateInfo,
    InstanceProperties,
    SystemGetInfo,
    SystemProperties,
    SystemHandTrackingPropertiesEXT,
    ViewConfigurationProperties,
    ViewConfigurationView,
    SessionCreateInfo,
    SessionBeginInfo,
    ReferenceSpaceCreateInfo,
    ActionSpaceCreateInfo,
    SpaceLocation,
    SpaceVelocity,
    SwapchainCreateInfo,
    SwapchainImageVulkanKHR,
    SwapchainImageAcquireInfo,
    SwapchainImageWaitInfo,
    SwapchainImageReleaseInfo,
    FrameWaitInfo,
    FrameState,
    FrameBeginInfo,
    FrameEndInfo,
    CompositionLayerProjection,
    CompositionLayerProjectionView,
    CompositionLayerQuad,
    CompositionLayerDepthInfoKHR,
    ViewLocateInfo,
    ViewState,
    View,
    EventDataBuffer,
    ActionSetCreateInfo,
    ActionCreateInfo,
    InteractionProfileSuggestedBinding,
    SessionActionSetsAttachInfo,
    InteractionProfileState,
    ActionsSyncInfo,
    ActionStateGetInfo,
    ActionStateBoolean,
    ActionStateFloat,
    ActionStateVector2f,
    ActionStatePose,
    BoundSourcesForActionEnumerateInfo,
    InputSourceLocalizedNameGetInfo,
    HapticActionInfo,
    HapticVibration,
    HandTrackerCreateInfoEXT,
    HandJointsLocateInfoEXT,
    HandJointLocationsEXT,
    HandJointVelocitiesEXT,
    VulkanInstanceCreateInfoKHR,
    VulkanDeviceCreateInfoKHR,
    VulkanGraphicsDeviceGetInfoKHR,
    GraphicsRequirementsVulkanKHR,
    GraphicsBindingVulkanKHR,
    DebugUtilsMessengerCreateInfoEXT,
    DebugUtilsMessengerCallbackDataEXT,
    DebugUtilsObjectNameInfoEXT,
    DebugUtilsLabelEXT,
    ExtensionProperties,
    ApiLayerProperties,
);

/// Reads the structure type of a (non-null) typed structure.
///
/// # Safety
/// `p` must point to readable memory that starts with an `XrStructureType`.
pub(crate) unsafe fn ty_of(p: *const c_void) -> xr::StructureType {
    // SAFETY: the caller guarantees `p` starts with a readable XrStructureType.
    unsafe { *(p as *const xr::StructureType) }
}

/// Checks an input structure pointer: non-null and of the right type.
///
/// # Safety
/// `p` must be null or point to a valid, readable `T` for the returned lifetime.
pub(crate) unsafe fn input<'a, T: XrStruct>(p: *const T) -> XrResult<&'a T> {
    if p.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: non-null and readable per the caller; T starts with `ty` (XrStruct).
    if unsafe { ty_of(p as *const c_void) } != T::TY {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: as above.
    Ok(unsafe { &*p })
}

/// Checks an output structure pointer: non-null and of the right type (the app sets `ty`).
///
/// # Safety
/// `p` must be null or point to a valid, writable `T` for the returned lifetime.
pub(crate) unsafe fn output<'a, T: XrStruct>(p: *mut T) -> XrResult<&'a mut T> {
    if p.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: non-null and readable per the caller; T starts with `ty` (XrStruct).
    if unsafe { ty_of(p as *const c_void) } != T::TY {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: as above, and writable per the caller.
    Ok(unsafe { &mut *p })
}

/// Checks a non-null plain output pointer.
///
/// # Safety
/// `p` must be null or valid for writes of `T`.
pub(crate) unsafe fn out_ptr<'a, T>(p: *mut T) -> XrResult<&'a mut T> {
    if p.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: non-null; valid for writes per the caller.
    Ok(unsafe { &mut *p })
}

/// Finds the first structure of type `T` in an input `next` chain.
///
/// # Safety
/// `next` must be null or the start of a valid chain of OpenXR structures.
pub(crate) unsafe fn find_in<'a, T: XrStruct>(mut next: *const c_void) -> Option<&'a T> {
    while !next.is_null() {
        // SAFETY: every element of a valid chain starts with XrBaseInStructure.
        let base = unsafe { &*(next as *const xr::BaseInStructure) };
        if base.ty == T::TY {
            // SAFETY: the type tag says this element is a T.
            return Some(unsafe { &*(next as *const T) });
        }
        next = base.next as *const c_void;
    }
    None
}

/// Finds the first structure of type `T` in an output `next` chain.
///
/// # Safety
/// `next` must be null or the start of a valid, writable chain of OpenXR structures.
pub(crate) unsafe fn find_out<'a, T: XrStruct>(mut next: *mut c_void) -> Option<&'a mut T> {
    while !next.is_null() {
        // SAFETY: every element of a valid chain starts with XrBaseOutStructure.
        let base = unsafe { &*(next as *const xr::BaseOutStructure) };
        if base.ty == T::TY {
            // SAFETY: the type tag says this element is a T; writable per the caller.
            return Some(unsafe { &mut *(next as *mut T) });
        }
        next = base.next as *mut c_void;
    }
    None
}

/// The two-call idiom: capacity 0 → count only; too small → SIZE_INSUFFICIENT.
/// `fill` writes element `i` (and may reject a mistyped element).
///
/// # Safety
/// `count` must be null or writable; `out` must be null or hold `cap` writable elements.
pub(crate) unsafe fn two_call<T>(
    cap: u32,
    count: *mut u32,
    out: *mut T,
    n: usize,
    mut fill: impl FnMut(&mut T, usize) -> XrResult<()>,
) -> XrResult<xr::Result> {
    // SAFETY: per the caller.
    let count = unsafe { out_ptr(count) }?;
    *count = n as u32;
    if cap == 0 {
        return Ok(xr::Result::SUCCESS);
    }
    if (cap as usize) < n {
        return Err(xr::Result::ERROR_SIZE_INSUFFICIENT);
    }
    if out.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    for i in 0..n {
        // SAFETY: i < n <= cap elements are writable per the caller.
        fill(unsafe { &mut *out.add(i) }, i)?;
    }
    Ok(xr::Result::SUCCESS)
}

/// Two-call idiom for a string buffer (capacity counts the terminating NUL).
///
/// # Safety
/// As [`two_call`].
pub(crate) unsafe fn two_call_str(
    cap: u32,
    count: *mut u32,
    buf: *mut c_char,
    s: &str,
) -> XrResult<xr::Result> {
    let bytes: Vec<u8> = s.bytes().chain(std::iter::once(0)).collect();
    // SAFETY: forwarded caller contract.
    unsafe {
        two_call(cap, count, buf, bytes.len(), |c, i| {
            *c = bytes[i] as c_char;
            Ok(())
        })
    }
}

/// Copies `s` into a fixed-size C string array, truncating and NUL-terminating.
pub(crate) fn write_str(dst: &mut [c_char], s: &str) {
    let n = s.len().min(dst.len().saturating_sub(1));
    for (d, b) in dst.iter_mut().zip(s.bytes().take(n)) {
        *d = b as c_char;
    }
    if let Some(z) = dst.get_mut(n) {
        *z = 0;
    }
}

/// Reads a fixed-size C string array; it must contain a NUL.
pub(crate) fn array_str(a: &[c_char]) -> XrResult<&str> {
    let len = a
        .iter()
        .position(|&c| c == 0)
        .ok_or(xr::Result::ERROR_VALIDATION_FAILURE)?;
    // SAFETY: `a` holds `len` initialised bytes; c_char and u8 have the same layout.
    let bytes = unsafe { std::slice::from_raw_parts(a.as_ptr() as *const u8, len) };
    std::str::from_utf8(bytes).map_err(|_| xr::Result::ERROR_VALIDATION_FAILURE)
}

/// Reads a NUL-terminated C string.
///
/// # Safety
/// `p` must be null or a valid NUL-terminated string for the returned lifetime.
pub(crate) unsafe fn cstr<'a>(p: *const c_char) -> XrResult<&'a str> {
    if p.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: per the caller.
    unsafe { CStr::from_ptr(p) }
        .to_str()
        .map_err(|_| xr::Result::ERROR_VALIDATION_FAILURE)
}

/// Reads `n` elements of a C array (null allowed when `n == 0`).
///
/// # Safety
/// `p` must point to `n` readable elements when `n > 0`.
pub(crate) unsafe fn slice<'a, T>(p: *const T, n: u32) -> XrResult<&'a [T]> {
    if n == 0 {
        return Ok(&[]);
    }
    if p.is_null() {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    // SAFETY: per the caller.
    Ok(unsafe { std::slice::from_raw_parts(p, n as usize) })
}

pub(crate) fn xr_bool(b: bool) -> xr::Bool32 {
    if b { xr::TRUE } else { xr::FALSE }
}
