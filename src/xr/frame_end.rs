//! xrEndFrame with the frame's layers: the eyes' projection layer, each view's depth
//! chained (XR_KHR_composition_layer_depth) when there is a depth swapchain, and the panel
//! quad. Raw structs, because the openxr crate's layer builders do not chain depth infos.
#![allow(unsafe_code)] // the OpenXR interop zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::XrError;
use super::panel_quad::PanelQuad;
use super::swapchains::{Chain, EyeChains};
use super::views::pose_to_xr;
use openxr as xr;

/// xrEndFrame with the projection layer (each view's depth chained when there is a depth
/// swapchain) and the panel quad. Raw structs: the openxr crate's builders do not chain
/// XrCompositionLayerDepthInfoKHR.
pub fn end_frame(
    session: &xr::Session<xr::Vulkan>,
    stage: &xr::Space,
    time: xr::Time,
    views: &[xr::View],
    eyes: &EyeChains,
    panel: Option<(&Chain, &PanelQuad)>,
    (near_m, far_m): (f32, f32),
) -> Result<(), XrError> {
    use xr::sys;
    let colour_rect = eyes.colour.rect();
    let depth: Vec<sys::CompositionLayerDepthInfoKHR> = match &eyes.depth {
        Some(d) => (0..2)
            .map(|i| sys::CompositionLayerDepthInfoKHR {
                ty: sys::CompositionLayerDepthInfoKHR::TYPE,
                next: std::ptr::null(),
                sub_image: sys::SwapchainSubImage {
                    swapchain: d.swapchain.as_raw(),
                    image_rect: d.rect(),
                    image_array_index: i,
                },
                min_depth: 0.0,
                max_depth: 1.0,
                near_z: near_m,
                far_z: far_m,
            })
            .collect(),
        None => Vec::new(),
    };
    let proj_views: Vec<sys::CompositionLayerProjectionView> = views
        .iter()
        .enumerate()
        .map(|(i, v)| sys::CompositionLayerProjectionView {
            ty: sys::CompositionLayerProjectionView::TYPE,
            next: depth.get(i).map_or(std::ptr::null(), |d| {
                d as *const _ as *const std::ffi::c_void
            }),
            pose: v.pose,
            fov: v.fov,
            sub_image: sys::SwapchainSubImage {
                swapchain: eyes.colour.swapchain.as_raw(),
                image_rect: colour_rect,
                image_array_index: i as u32,
            },
        })
        .collect();
    let projection = sys::CompositionLayerProjection {
        ty: sys::CompositionLayerProjection::TYPE,
        next: std::ptr::null(),
        layer_flags: sys::CompositionLayerFlags::EMPTY,
        space: stage.as_raw(),
        view_count: proj_views.len() as u32,
        views: proj_views.as_ptr(),
    };
    let mut layers: Vec<*const sys::CompositionLayerBaseHeader> =
        vec![&projection as *const _ as *const sys::CompositionLayerBaseHeader];
    let quad_layer = panel.map(|(chain, quad)| sys::CompositionLayerQuad {
        ty: sys::CompositionLayerQuad::TYPE,
        next: std::ptr::null(),
        layer_flags: sys::CompositionLayerFlags::BLEND_TEXTURE_SOURCE_ALPHA,
        space: stage.as_raw(),
        eye_visibility: sys::EyeVisibility::BOTH,
        sub_image: sys::SwapchainSubImage {
            swapchain: chain.swapchain.as_raw(),
            image_rect: chain.rect(),
            image_array_index: 0,
        },
        pose: pose_to_xr(&quad.pose),
        size: sys::Extent2Df {
            width: quad.size_m[0] as f32,
            height: quad.size_m[1] as f32,
        },
    });
    if let Some(q) = &quad_layer {
        layers.push(q as *const _ as *const sys::CompositionLayerBaseHeader);
    }
    let info = sys::FrameEndInfo {
        ty: sys::FrameEndInfo::TYPE,
        next: std::ptr::null(),
        display_time: time,
        environment_blend_mode: sys::EnvironmentBlendMode::OPAQUE,
        layer_count: layers.len() as u32,
        layers: layers.as_ptr(),
    };
    // SAFETY: every pointer in `info` refers to locals alive across the call (layers,
    // projection views, depth infos); the swapchains' images were released this frame.
    let r = unsafe { (session.instance().fp().end_frame)(session.as_raw(), &info) };
    if r.into_raw() < 0 {
        return Err(XrError::Call {
            call: "xrEndFrame",
            result: r,
        });
    }
    Ok(())
}
