//! XR_EXT_hand_tracking entry points over the synthesised joints in `hands`.

use crate::ffi::{self, xr_bool};
use crate::hands::{JOINT_COUNT, joints};
use crate::pose::Pose;
use crate::script::Hand;
use crate::spaces::{space_in_stage, tracked_flags, v3f, velocity};
use crate::state::{self, HandTrackerData, Runtime};
use openxr_sys as xr;
use openxr_sys::Handle as _;

pub(crate) extern "system" fn create_hand_tracker(
    session: xr::Session,
    info: *const xr::HandTrackerCreateInfoEXT,
    out: *mut xr::HandTrackerEXT,
) -> xr::Result {
    ffi::guard(|| {
        let mut guard = state::lock();
        let rt = &mut *guard;
        let (_, inst) = rt.session_and_instance(session)?;
        if !inst.exts.hand_tracking {
            return Err(xr::Result::ERROR_FUNCTION_UNSUPPORTED);
        }
        // SAFETY: app-provided input structure, type-checked; output checked for null.
        let (info, out) = unsafe { (ffi::input(info)?, ffi::out_ptr(out)?) };
        let hand = match info.hand {
            xr::HandEXT::LEFT => Hand::Left,
            xr::HandEXT::RIGHT => Hand::Right,
            _ => return Err(xr::Result::ERROR_VALIDATION_FAILURE),
        };
        if info.hand_joint_set != xr::HandJointSetEXT::DEFAULT {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let h = rt.new_handle();
        rt.hand_trackers.insert(
            h,
            HandTrackerData {
                session: session.into_raw(),
                hand,
            },
        );
        *out = xr::HandTrackerEXT::from_raw(h);
        Ok(xr::Result::SUCCESS)
    })
}

pub(crate) extern "system" fn destroy_hand_tracker(tracker: xr::HandTrackerEXT) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        rt.hand_trackers
            .remove(&tracker.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        Ok(xr::Result::SUCCESS)
    })
}

/// Joints relative to the base space at `time`; None when the hand or base is untracked.
fn located(
    rt: &Runtime,
    session: u64,
    hand: Hand,
    base: u64,
    time: i64,
) -> Option<[(Pose, f64); JOINT_COUNT]> {
    let s = rt.sessions.get(&session)?;
    let script = &rt.instances.get(&s.instance)?.script;
    let sample = script.hand(hand, s.script_t(time));
    if !sample.tracked {
        return None;
    }
    let b = space_in_stage(rt, rt.spaces.get(&base)?, time)?.inverse();
    Some(joints(hand, &sample).map(|j| (b.mul(&j.pose), j.radius)))
}

pub(crate) extern "system" fn locate_hand_joints(
    tracker: xr::HandTrackerEXT,
    info: *const xr::HandJointsLocateInfoEXT,
    out: *mut xr::HandJointLocationsEXT,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let t = rt
            .hand_trackers
            .get(&tracker.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        let (session, hand) = (t.session, t.hand);
        rt.session(xr::Session::from_raw(session))?;
        // SAFETY: app-provided input/output structures, type-checked.
        let (info, out) = unsafe { (ffi::input(info)?, ffi::output(out)?) };
        let base = rt
            .spaces
            .get(&info.base_space.into_raw())
            .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
        if base.session != session {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let time = info.time.as_nanos();
        if time <= 0 {
            return Err(xr::Result::ERROR_TIME_INVALID);
        }
        if out.joint_count as usize != JOINT_COUNT || out.joint_locations.is_null() {
            return Err(xr::Result::ERROR_VALIDATION_FAILURE);
        }
        let base_h = info.base_space.into_raw();
        let now = located(&rt, session, hand, base_h, time);
        // SAFETY: joint_count (= 26) writable elements per the spec's valid usage.
        let locs = unsafe { std::slice::from_raw_parts_mut(out.joint_locations, JOINT_COUNT) };
        out.is_active = xr_bool(now.is_some());
        for (i, l) in locs.iter_mut().enumerate() {
            match &now {
                Some(j) => {
                    l.location_flags = tracked_flags();
                    l.pose = j[i].0.to_xr();
                    l.radius = j[i].1 as f32;
                }
                None => {
                    l.location_flags = xr::SpaceLocationFlags::EMPTY;
                    l.pose = Pose::IDENTITY.to_xr();
                    l.radius = 0.0;
                }
            }
        }
        // SAFETY: the app's output next chain.
        let vel: Option<&mut xr::HandJointVelocitiesEXT> = unsafe { ffi::find_out(out.next) };
        if let Some(v) = vel {
            if v.joint_count as usize != JOINT_COUNT || v.joint_velocities.is_null() {
                return Err(xr::Result::ERROR_VALIDATION_FAILURE);
            }
            const H: i64 = 5_000_000;
            let a = located(&rt, session, hand, base_h, time - H);
            let b = located(&rt, session, hand, base_h, time + H);
            // SAFETY: joint_count (= 26) writable elements per the spec's valid usage.
            let vs = unsafe { std::slice::from_raw_parts_mut(v.joint_velocities, JOINT_COUNT) };
            for (i, jv) in vs.iter_mut().enumerate() {
                match (&a, &b, &now) {
                    (Some(a), Some(b), Some(_)) => {
                        let (l, w) = velocity(&a[i].0, &b[i].0, 2.0 * H as f64 / 1e9);
                        jv.velocity_flags = xr::SpaceVelocityFlags::LINEAR_VALID
                            | xr::SpaceVelocityFlags::ANGULAR_VALID;
                        jv.linear_velocity = v3f(l);
                        jv.angular_velocity = v3f(w);
                    }
                    _ => jv.velocity_flags = xr::SpaceVelocityFlags::EMPTY,
                }
            }
        }
        Ok(xr::Result::SUCCESS)
    })
}
