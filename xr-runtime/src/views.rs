//! The one view configuration: PRIMARY_STEREO, symmetric FOV, eyes at ∓ipd/2 along the
//! HMD's +X with the HMD's orientation (view 0 = left eye).

use crate::ffi;
use crate::pose::Pose;
use crate::script::Script;
use crate::session::SYSTEM_ID;
use crate::spaces::space_in_stage;
use crate::state;
use glam::DVec3;
use openxr_sys as xr;
use openxr_sys::Handle as _;

pub(crate) const VIEW_COUNT: usize = 2;

/// Eye poses in STAGE at script time `t`.
pub(crate) fn eyes(script: &Script, t: f64) -> [Pose; VIEW_COUNT] {
    let hmd = script.hmd(t);
    let h = script.display.ipd_m / 2.0;
    [
        Pose::new(DVec3::new(-h, 0.0, 0.0), glam::DQuat::IDENTITY),
        Pose::new(DVec3::new(h, 0.0, 0.0), glam::DQuat::IDENTITY),
    ]
    .map(|e| hmd.mul(&e))
}

pub(crate) fn fov(script: &Script) -> xr::Fovf {
    let a = (script.display.fov_rad / 2.0) as f32;
    xr::Fovf {
        angle_left: -a,
        angle_right: a,
        angle_up: a,
        angle_down: -a,
    }
}

fn check_system(
    rt: &mut state::Runtime,
    instance: xr::Instance,
    system: xr::SystemId,
) -> ffi::XrResult<std::sync::Arc<Script>> {
    let inst = rt.instance(instance)?;
    if system.into_raw() != SYSTEM_ID {
        return Err(xr::Result::ERROR_SYSTEM_INVALID);
    }
    Ok(inst.script.clone())
}

pub(crate) extern "system" fn enumerate_view_configurations(
    instance: xr::Instance,
    system: xr::SystemId,
    cap: u32,
    count: *mut u32,
    out: *mut xr::ViewConfigurationType,
) -> xr::Result {
    ffi::guard(|| {
        check_system(&mut state::lock(), instance, system)?;
        // SAFETY: two-call idiom over the app's array.
        unsafe {
            ffi::two_call(cap, count, out, 1, |o, _| {
                *o = xr::ViewConfigurationType::PRIMARY_STEREO;
                Ok(())
            })
        }
    })
}

pub(crate) extern "system" fn get_view_configuration_properties(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    props: *mut xr::ViewConfigurationProperties,
) -> xr::Result {
    ffi::guard(|| {
        check_system(&mut state::lock(), instance, system)?;
        // SAFETY: app-provided output structure, type-checked.
        let p = unsafe { ffi::output(props) }?;
        if ty != xr::ViewConfigurationType::PRIMARY_STEREO {
            return Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED);
        }
        p.view_configuration_type = ty;
        p.fov_mutable = xr::FALSE;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn enumerate_view_configuration_views(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    cap: u32,
    count: *mut u32,
    out: *mut xr::ViewConfigurationView,
) -> xr::Result {
    ffi::guard(|| {
        let script = check_system(&mut state::lock(), instance, system)?;
        if ty != xr::ViewConfigurationType::PRIMARY_STEREO {
            return Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED);
        }
        let d = &script.display;
        // SAFETY: two-call idiom over the app's typed array.
        unsafe {
            ffi::two_call(cap, count, out, VIEW_COUNT, |v, _| {
                if v.ty != xr::ViewConfigurationView::TYPE {
                    return Err(xr::Result::ERROR_VALIDATION_FAILURE);
                }
                v.recommended_image_rect_width = d.width;
                v.recommended_image_rect_height = d.height;
                v.max_image_rect_width = (d.width * 2).min(4096);
                v.max_image_rect_height = (d.height * 2).min(4096);
                v.recommended_swapchain_sample_count = 1;
                v.max_swapchain_sample_count = 4;
                Ok(())
            })
        }
    })
}

pub(crate) extern "system" fn enumerate_environment_blend_modes(
    instance: xr::Instance,
    system: xr::SystemId,
    ty: xr::ViewConfigurationType,
    cap: u32,
    count: *mut u32,
    out: *mut xr::EnvironmentBlendMode,
) -> xr::Result {
    ffi::guard(|| {
        check_system(&mut state::lock(), instance, system)?;
        if ty != xr::ViewConfigurationType::PRIMARY_STEREO {
            return Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED);
        }
        // SAFETY: two-call idiom over the app's array.
        unsafe {
            ffi::two_call(cap, count, out, 1, |o, _| {
                *o = xr::EnvironmentBlendMode::OPAQUE;
                Ok(())
            })
        }
    })
}

pub(crate) extern "system" fn locate_views(
    session: xr::Session,
    info: *const xr::ViewLocateInfo,
    state_out: *mut xr::ViewState,
    cap: u32,
    count: *mut u32,
    views: *mut xr::View,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let s = rt.session(session)?;
        let inst_h = s.instance;
        // SAFETY: app-provided input/output structures, type-checked.
        let (info, vs) = unsafe { (ffi::input(info)?, ffi::output(state_out)?) };
        if info.view_configuration_type != xr::ViewConfigurationType::PRIMARY_STEREO {
            return Err(xr::Result::ERROR_VIEW_CONFIGURATION_TYPE_UNSUPPORTED);
        }
        if info.display_time.as_nanos() <= 0 {
            return Err(xr::Result::ERROR_TIME_INVALID);
        }
        let base = rt
            .spaces
            .get(&info.space.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if base.session != session.into_raw() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let time = info.display_time.as_nanos();
        let base_pose = space_in_stage(&rt, base, time);
        let s = &rt.sessions[&session.into_raw()];
        let script = rt.instances[&inst_h].script.clone();
        let e = eyes(&script, s.script_t(time));
        let f = fov(&script);
        let located = base_pose.map(|b| e.map(|eye| b.inverse().mul(&eye)));
        vs.view_state_flags = if located.is_some() {
            xr::ViewStateFlags::ORIENTATION_VALID
                | xr::ViewStateFlags::POSITION_VALID
                | xr::ViewStateFlags::ORIENTATION_TRACKED
                | xr::ViewStateFlags::POSITION_TRACKED
        } else {
            xr::ViewStateFlags::EMPTY
        };
        // SAFETY: two-call idiom over the app's typed array.
        unsafe {
            ffi::two_call(cap, count, views, VIEW_COUNT, |v, i| {
                if v.ty != xr::View::TYPE {
                    return Err(xr::Result::ERROR_VALIDATION_FAILURE);
                }
                v.pose = located.map_or(Pose::IDENTITY, |l| l[i]).to_xr();
                v.fov = f;
                Ok(())
            })
        }
    })
}
