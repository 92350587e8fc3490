//! The one exported symbol: the loader's negotiation (loader interface version 1).

use crate::dispatch::get_instance_proc_addr;
use openxr_sys as xr;

/// Called by the Khronos loader right after it loads this library.
///
/// # Safety
/// The loader passes valid negotiation structures (checked for null, type and size).
#[unsafe(no_mangle)]
pub unsafe extern "system" fn xrNegotiateLoaderRuntimeInterface(
    info: *const xr::NegotiateLoaderInfo,
    req: *mut xr::NegotiateRuntimeRequest,
) -> xr::Result {
    crate::ffi::guard(|| {
        if info.is_null() || req.is_null() {
            return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
        }
        // SAFETY: non-null structures from the loader, layout per openxr_loader_negotiation.h.
        let (info, req) = unsafe { (&*info, &mut *req) };
        if info.struct_type != xr::LoaderInterfaceStructs::LOADER_INFO
            || info.struct_version != xr::NegotiateLoaderInfo::VERSION
            || info.struct_size != std::mem::size_of::<xr::NegotiateLoaderInfo>()
            || req.struct_type != xr::LoaderInterfaceStructs::RUNTIME_REQUEST
            || req.struct_version != xr::NegotiateRuntimeRequest::VERSION
            || req.struct_size != std::mem::size_of::<xr::NegotiateRuntimeRequest>()
        {
            return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
        }
        if info.min_interface_version > 1 || info.max_interface_version < 1 {
            return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
        }
        let ours = xr::Version::new(1, 0, 20);
        if info.min_api_version.into_raw() > xr::Version::new(1, 0, 0xfff).into_raw()
            || info.max_api_version.into_raw() < xr::Version::new(1, 0, 0).into_raw()
        {
            return Err(xr::Result::ERROR_INITIALIZATION_FAILED);
        }
        req.runtime_interface_version = 1;
        req.runtime_api_version = ours;
        req.get_instance_proc_addr = Some(get_instance_proc_addr);
        Ok(xr::Result::SUCCESS)
    })
}
