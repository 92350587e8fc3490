//! Spaces: VIEW (the HMD), LOCAL (HMD at session start without pitch/roll), STAGE (the
//! script's frame, floor origin) and action spaces (controller grip/aim poses).
//! Every space resolves to a pose in STAGE at a given time; locating is then
//! `inverse(base) ∘ space`.

use crate::ffi::{self, XrResult};
use crate::pose::{Pose, xr_pose_valid};
use crate::state::{self, Runtime};
use glam::{DQuat, DVec3};
use openxr_sys as xr;
use openxr_sys::Handle as _;

pub(crate) enum SpaceKind {
    Reference(xr::ReferenceSpaceType),
    Action { action: u64, sub: u64 },
}

pub(crate) struct SpaceData {
    pub(crate) session: u64,
    pub(crate) kind: SpaceKind,
    pub(crate) offset: Pose,
}

const REFERENCE_SPACES: [xr::ReferenceSpaceType; 3] = [
    xr::ReferenceSpaceType::VIEW,
    xr::ReferenceSpaceType::LOCAL,
    xr::ReferenceSpaceType::STAGE,
];

/// The pose of a space in STAGE at XrTime `time`; `None` when it is not tracked.
pub(crate) fn space_in_stage(rt: &Runtime, sp: &SpaceData, time: i64) -> Option<Pose> {
    let s = rt.sessions.get(&sp.session)?;
    let inst = rt.instances.get(&s.instance)?;
    let t = s.script_t(time);
    let base = match sp.kind {
        SpaceKind::Reference(xr::ReferenceSpaceType::VIEW) => inst.script.hmd(t),
        SpaceKind::Reference(xr::ReferenceSpaceType::LOCAL) => s.local_origin,
        SpaceKind::Reference(_) => Pose::IDENTITY,
        SpaceKind::Action { action, sub } => {
            crate::actions::pose_source(s, &inst.script, &rt.paths, action, sub, t)?
        }
    };
    Some(base.mul(&sp.offset))
}

/// Space relative to base at `time`.
pub(crate) fn relative(rt: &Runtime, space: u64, base: u64, time: i64) -> XrResult<Option<Pose>> {
    let sp = rt
        .spaces
        .get(&space)
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    let bs = rt
        .spaces
        .get(&base)
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    Ok(
        match (space_in_stage(rt, sp, time), space_in_stage(rt, bs, time)) {
            (Some(a), Some(b)) => Some(b.inverse().mul(&a)),
            _ => None,
        },
    )
}

pub(crate) fn tracked_flags() -> xr::SpaceLocationFlags {
    xr::SpaceLocationFlags::ORIENTATION_VALID
        | xr::SpaceLocationFlags::POSITION_VALID
        | xr::SpaceLocationFlags::ORIENTATION_TRACKED
        | xr::SpaceLocationFlags::POSITION_TRACKED
}

/// Finite-difference velocity between two poses `dt` seconds apart.
pub(crate) fn velocity(a: &Pose, b: &Pose, dt: f64) -> (DVec3, DVec3) {
    let lin = (b.p - a.p) / dt;
    let mut dq = b.q * a.q.inverse();
    if dq.w < 0.0 {
        dq = -dq;
    }
    let (axis, angle) = dq.to_axis_angle();
    let ang = if angle.abs() < 1e-12 {
        DVec3::ZERO
    } else {
        axis * angle / dt
    };
    (lin, ang)
}

pub(crate) fn v3f(v: DVec3) -> xr::Vector3f {
    xr::Vector3f {
        x: v.x as f32,
        y: v.y as f32,
        z: v.z as f32,
    }
}

pub(crate) extern "system" fn enumerate_reference_spaces(
    session: xr::Session,
    cap: u32,
    count: *mut u32,
    out: *mut xr::ReferenceSpaceType,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.session(session)?;
        // SAFETY: two-call idiom over the app's array.
        unsafe {
            ffi::two_call(cap, count, out, REFERENCE_SPACES.len(), |o, i| {
                *o = REFERENCE_SPACES[i];
                Ok(())
            })
        }
    })
}

pub(crate) extern "system" fn get_reference_space_bounds_rect(
    session: xr::Session,
    ty: xr::ReferenceSpaceType,
    bounds: *mut xr::Extent2Df,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.session(session)?;
        // SAFETY: checked for null.
        let b = unsafe { ffi::out_ptr(bounds) }?;
        if !REFERENCE_SPACES.contains(&ty) {
            return Err(xr::Result::ERROR_REFERENCE_SPACE_UNSUPPORTED);
        }
        if ty == xr::ReferenceSpaceType::STAGE {
            *b = xr::Extent2Df {
                width: 3.0,
                height: 3.0,
            };
            Ok(xr::Result::SUCCESS)
        } else {
            *b = xr::Extent2Df {
                width: 0.0,
                height: 0.0,
            };
            Ok(xr::Result::SPACE_BOUNDS_UNAVAILABLE)
        }
    })
}

pub(crate) extern "system" fn create_reference_space(
    session: xr::Session,
    info: *const xr::ReferenceSpaceCreateInfo,
    out: *mut xr::Space,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.session(session)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        // SAFETY: checked for null.
        let out = unsafe { ffi::out_ptr(out) }?;
        if !REFERENCE_SPACES.contains(&info.reference_space_type) {
            return Err(xr::Result::ERROR_REFERENCE_SPACE_UNSUPPORTED);
        }
        if !xr_pose_valid(&info.pose_in_reference_space) {
            return Err(xr::Result::ERROR_POSE_INVALID);
        }
        let h = rt.new_handle();
        rt.spaces.insert(
            h,
            SpaceData {
                session: session.into_raw(),
                kind: SpaceKind::Reference(info.reference_space_type),
                offset: Pose::from_xr(&info.pose_in_reference_space),
            },
        );
        *out = xr::Space::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn create_action_space(
    session: xr::Session,
    info: *const xr::ActionSpaceCreateInfo,
    out: *mut xr::Space,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let inst = rt.session(session)?.instance;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        // SAFETY: checked for null.
        let out = unsafe { ffi::out_ptr(out) }?;
        let a = rt
            .actions
            .get(&info.action.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if a.instance != inst {
            return Err(xr::Result::ERROR_HANDLE_INVALID);
        }
        if a.ty != xr::ActionType::POSE_INPUT {
            return Err(xr::Result::ERROR_ACTION_TYPE_MISMATCH);
        }
        let sub = info.subaction_path.into_raw();
        if sub != 0 && !a.subactions.contains(&sub) {
            return Err(xr::Result::ERROR_PATH_UNSUPPORTED);
        }
        if !xr_pose_valid(&info.pose_in_action_space) {
            return Err(xr::Result::ERROR_POSE_INVALID);
        }
        let h = rt.new_handle();
        rt.spaces.insert(
            h,
            SpaceData {
                session: session.into_raw(),
                kind: SpaceKind::Action {
                    action: info.action.into_raw(),
                    sub,
                },
                offset: Pose::from_xr(&info.pose_in_action_space),
            },
        );
        *out = xr::Space::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn destroy_space(space: xr::Space) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.spaces
            .remove(&space.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn locate_space(
    space: xr::Space,
    base: xr::Space,
    time: xr::Time,
    location: *mut xr::SpaceLocation,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let sess = rt
            .spaces
            .get(&space.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?
            .session;
        let bsess = rt
            .spaces
            .get(&base.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?
            .session;
        if sess != bsess {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        rt.session(xr::Session::from_raw(sess))?;
        // SAFETY: app-provided output structure, type-checked.
        let loc = unsafe { ffi::output(location) }?;
        if time.as_nanos() <= 0 {
            return Err(xr::Result::ERROR_TIME_INVALID);
        }
        let t = time.as_nanos();
        let rel = relative(&rt, space.into_raw(), base.into_raw(), t)?;
        // SAFETY: the app's output next chain.
        let vel: Option<&mut xr::SpaceVelocity> = unsafe { ffi::find_out(loc.next) };
        match rel {
            Some(p) => {
                loc.location_flags = tracked_flags();
                loc.pose = p.to_xr();
                if let Some(v) = vel {
                    const H: i64 = 5_000_000;
                    let a = relative(&rt, space.into_raw(), base.into_raw(), t - H)?;
                    let b = relative(&rt, space.into_raw(), base.into_raw(), t + H)?;
                    if let (Some(a), Some(b)) = (a, b) {
                        let (l, w) = velocity(&a, &b, 2.0 * H as f64 / 1e9);
                        v.velocity_flags = xr::SpaceVelocityFlags::LINEAR_VALID
                            | xr::SpaceVelocityFlags::ANGULAR_VALID;
                        v.linear_velocity = v3f(l);
                        v.angular_velocity = v3f(w);
                    } else {
                        v.velocity_flags = xr::SpaceVelocityFlags::EMPTY;
                    }
                }
            }
            None => {
                loc.location_flags = xr::SpaceLocationFlags::EMPTY;
                loc.pose = Pose::new(DVec3::ZERO, DQuat::IDENTITY).to_xr();
                if let Some(v) = vel {
                    v.velocity_flags = xr::SpaceVelocityFlags::EMPTY;
                }
            }
        }
        Ok(xr::Result::SUCCESS)
    })
}
