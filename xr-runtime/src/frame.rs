//! The frame loop: xrWaitFrame paces and predicts display times, xrBeginFrame /
//! xrEndFrame enforce the spec's ordering, and xrEndFrame validates the submitted
//! layers, logs them and (for the frames the script names) captures them.

use crate::capture;
use crate::clock::{now_ns, sleep_until};
use crate::ffi::{self, XrResult, xr_bool};
use crate::pose::Pose;
use crate::script::Pace;
use crate::session::{on_first_wait, update};
use crate::state::{self, Runtime};
use openxr_sys as xr;
use openxr_sys::Handle as _;

pub(crate) const MAX_LAYERS: u32 = 16;

pub(crate) extern "system" fn wait_frame(
    session: xr::Session,
    info: *const xr::FrameWaitInfo,
    frame_state: *mut xr::FrameState,
) -> xr::Result {
    ffi::guard(|| {
        // SAFETY: optional app-provided input; output checked for type.
        if !info.is_null() {
            unsafe { ffi::input(info) }?;
        }
        // SAFETY: app-provided output structure, type-checked.
        let fs = unsafe { ffi::output(frame_state) }?;
        let (wake, pace) = {
            let mut rt = state::lock();
            let (s, inst) = rt.session_and_instance(session)?;
            if s.loss_pending {
                s.lost = true;
                return Err(xr::Result::ERROR_SESSION_LOST);
            }
            if !s.running {
                return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
            }
            let period = inst.script.display.period_ns();
            let begin = s.begin_time.unwrap_or_else(now_ns);
            let now = now_ns();
            let k = (now - begin).div_euclid(period) + 1;
            let mut wake = begin + k * period;
            if wake <= s.frame.last_wake {
                wake = s.frame.last_wake + period;
            }
            (wake, inst.script.display.pace)
        };
        if pace == Pace::Realtime {
            sleep_until(wake);
        }
        let mut rt = state::lock();
        let h = session.into_raw();
        let (s, inst) = rt.session_and_instance(session)?;
        if !s.running {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        let period = inst.script.display.period_ns();
        let begin = s.begin_time.unwrap_or_else(now_ns);
        let pdt = match pace {
            Pace::Free if s.frame.last_pdt == 0 => begin + period,
            Pace::Free => s.frame.last_pdt + period,
            Pace::Realtime => (wake + period).max(s.frame.last_pdt + period),
        };
        s.frame.last_wake = wake;
        s.frame.last_pdt = pdt;
        s.frame.display_times.push_back(pdt);
        while s.frame.display_times.len() > 8 {
            s.frame.display_times.pop_front();
        }
        s.frame.waits_unbegun += 1;
        on_first_wait(s, inst, h, pdt);
        let clock = s.clock(&inst.script);
        let loss = update(s, inst, h, clock);
        fs.predicted_display_time = xr::Time::from_nanos(pdt);
        fs.predicted_display_period = xr::Duration::from_nanos(period);
        fs.should_render = xr_bool(s.visible());
        Ok(if loss {
            xr::Result::SESSION_LOSS_PENDING
        } else {
            xr::Result::SUCCESS
        })
    })
}

pub(crate) extern "system" fn begin_frame(
    session: xr::Session,
    info: *const xr::FrameBeginInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut rt = state::lock();
        let s = rt.session(session)?;
        if !info.is_null() {
            // SAFETY: optional app-provided input structure, type-checked.
            unsafe { ffi::input(info) }?;
        }
        if !s.running {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        if s.frame.waits_unbegun == 0 {
            return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
        }
        s.frame.waits_unbegun -= 1;
        let discarded = s.frame.in_frame;
        s.frame.in_frame = true;
        Ok(if discarded {
            xr::Result::FRAME_DISCARDED
        } else {
            xr::Result::SUCCESS
        })
    })
}

/// A sub-image as submitted, resolved to the image it showed (the last released one).
#[derive(Clone, Copy, Debug)]
pub(crate) struct SubImage {
    pub(crate) swapchain: u64,
    pub(crate) image: u32,
    pub(crate) rect: xr::Rect2Di,
    pub(crate) array_index: u32,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct DepthInfo {
    pub(crate) sub: SubImage,
    pub(crate) min_depth: f32,
    pub(crate) max_depth: f32,
    pub(crate) near_z: f32,
    pub(crate) far_z: f32,
}

#[derive(Clone, Copy, Debug)]
pub(crate) struct ProjView {
    pub(crate) pose: Pose,
    pub(crate) fov: xr::Fovf,
    pub(crate) sub: SubImage,
    pub(crate) depth: Option<DepthInfo>,
}

#[derive(Clone, Debug)]
pub(crate) enum Layer {
    Projection {
        space: u64,
        views: Vec<ProjView>,
    },
    Quad {
        space: u64,
        pose: Pose,
        size: xr::Extent2Df,
        sub: SubImage,
    },
}

fn check_sub(rt: &Runtime, session: u64, sub: &xr::SwapchainSubImage) -> XrResult<SubImage> {
    let c = rt
        .swapchains
        .get(&sub.swapchain.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    if c.session != session {
        return Err(xr::Result::ERROR_HANDLE_INVALID);
    }
    let image = c.last_released.ok_or(xr::Result::ERROR_LAYER_INVALID)?;
    if sub.image_array_index >= c.array_size {
        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
    }
    let r = sub.image_rect;
    let fits = r.offset.x >= 0
        && r.offset.y >= 0
        && r.extent.width > 0
        && r.extent.height > 0
        && (r.offset.x as i64 + r.extent.width as i64) <= c.width as i64
        && (r.offset.y as i64 + r.extent.height as i64) <= c.height as i64;
    if !fits {
        return Err(xr::Result::ERROR_SWAPCHAIN_RECT_INVALID);
    }
    Ok(SubImage {
        swapchain: sub.swapchain.into_raw(),
        image,
        rect: r,
        array_index: sub.image_array_index,
    })
}

fn check_space(rt: &Runtime, session: u64, space: xr::Space) -> XrResult<u64> {
    let sp = rt
        .spaces
        .get(&space.into_raw())
        .ok_or(xr::Result::ERROR_HANDLE_INVALID)?;
    if sp.session != session {
        return Err(xr::Result::ERROR_HANDLE_INVALID);
    }
    Ok(space.into_raw())
}

/// Validates the app's layers into our own description of them.
///
/// # Safety
/// `info.layers` must hold `info.layer_count` valid layer pointers.
unsafe fn parse_layers(
    rt: &Runtime,
    session: u64,
    info: &xr::FrameEndInfo,
    depth_ext: bool,
) -> XrResult<Vec<Layer>> {
    if info.layer_count > MAX_LAYERS {
        return Err(xr::Result::ERROR_LAYER_LIMIT_EXCEEDED);
    }
    // SAFETY: per the caller.
    let ptrs = unsafe { ffi::slice(info.layers, info.layer_count) }?;
    let mut out = Vec::new();
    for &p in ptrs {
        if p.is_null() {
            return Err(xr::Result::ERROR_LAYER_INVALID);
        }
        // SAFETY: a valid layer starts with XrCompositionLayerBaseHeader.
        match unsafe { (*p).ty } {
            xr::StructureType::COMPOSITION_LAYER_PROJECTION => {
                // SAFETY: the type tag says it is a projection layer.
                let l = unsafe { &*(p as *const xr::CompositionLayerProjection) };
                let space = check_space(rt, session, l.space)?;
                if l.view_count as usize != crate::views::VIEW_COUNT {
                    return Err(xr::Result::ERROR_VALIDATION_FAILURE);
                }
                // SAFETY: view_count views per the spec's valid usage.
                let views = unsafe { ffi::slice(l.views, l.view_count) }?;
                let mut pv = Vec::new();
                for v in views {
                    if v.ty != xr::CompositionLayerProjectionView::TYPE {
                        return Err(xr::Result::ERROR_VALIDATION_FAILURE);
                    }
                    if !crate::pose::xr_pose_valid(&v.pose) {
                        return Err(xr::Result::ERROR_POSE_INVALID);
                    }
                    let sub = check_sub(rt, session, &v.sub_image)?;
                    let depth = if depth_ext {
                        // SAFETY: the view's next chain.
                        let d: Option<&xr::CompositionLayerDepthInfoKHR> =
                            unsafe { ffi::find_in(v.next) };
                        match d {
                            Some(d) => Some(DepthInfo {
                                sub: check_sub(rt, session, &d.sub_image)?,
                                min_depth: d.min_depth,
                                max_depth: d.max_depth,
                                near_z: d.near_z,
                                far_z: d.far_z,
                            }),
                            None => None,
                        }
                    } else {
                        None
                    };
                    pv.push(ProjView {
                        pose: Pose::from_xr(&v.pose),
                        fov: v.fov,
                        sub,
                        depth,
                    });
                }
                out.push(Layer::Projection { space, views: pv });
            }
            xr::StructureType::COMPOSITION_LAYER_QUAD => {
                // SAFETY: the type tag says it is a quad layer.
                let l = unsafe { &*(p as *const xr::CompositionLayerQuad) };
                let space = check_space(rt, session, l.space)?;
                if !crate::pose::xr_pose_valid(&l.pose) {
                    return Err(xr::Result::ERROR_POSE_INVALID);
                }
                let sub = check_sub(rt, session, &l.sub_image)?;
                out.push(Layer::Quad {
                    space,
                    pose: Pose::from_xr(&l.pose),
                    size: l.size,
                    sub,
                });
            }
            _ => return Err(xr::Result::ERROR_LAYER_INVALID),
        }
    }
    Ok(out)
}

pub(crate) extern "system" fn end_frame(
    session: xr::Session,
    info: *const xr::FrameEndInfo,
) -> xr::Result {
    ffi::guard(|| {
        let mut guard = state::lock();
        let rt = &mut *guard;
        let h = session.into_raw();
        let (s, inst) = rt.session_and_instance(session)?;
        // SAFETY: app-provided input structure, type-checked.
        let info = unsafe { ffi::input(info) }?;
        if !s.running {
            return Err(xr::Result::ERROR_SESSION_NOT_RUNNING);
        }
        if !s.frame.in_frame {
            return Err(xr::Result::ERROR_CALL_ORDER_INVALID);
        }
        let dt = info.display_time.as_nanos();
        if !s.frame.display_times.contains(&dt) {
            return Err(xr::Result::ERROR_TIME_INVALID);
        }
        if info.environment_blend_mode != xr::EnvironmentBlendMode::OPAQUE {
            return Err(xr::Result::ERROR_ENVIRONMENT_BLEND_MODE_UNSUPPORTED);
        }
        let depth_ext = inst.exts.depth;
        // SAFETY: the app's layer array of layer_count pointers.
        let layers = unsafe { parse_layers(rt, h, info, depth_ext) }?;
        let (s, inst) = rt.session_and_instance(session)?;
        s.frame.in_frame = false;
        let frame = s.frame.ended;
        s.frame.ended += 1;
        s.frame.display_times.retain(|&t| t > dt);
        let names: Vec<&str> = layers
            .iter()
            .map(|l| match l {
                Layer::Projection { .. } => "projection",
                Layer::Quad { .. } => "quad",
            })
            .collect();
        let has_depth = layers.iter().any(|l| matches!(l, Layer::Projection { views, .. } if views.iter().any(|v| v.depth.is_some())));
        let t = s.script_t(dt);
        inst.log(
            t,
            frame,
            serde_json::json!({"event": "end_frame", "display_time_ns": dt, "layers": names, "depth": has_depth}),
        );
        let want = inst.script.capture_frame(frame);
        if let (true, Some(dir)) = (want, inst.out_dir.clone())
            && let Err(e) = capture::capture(rt, h, frame, dt, &layers, &dir)
        {
            eprintln!("graspxr-xr-runtime: capture of frame {frame} failed: {e}");
        }
        Ok(xr::Result::SUCCESS)
    })
}
