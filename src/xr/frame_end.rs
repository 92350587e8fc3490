//! xrEndFrame, in one place: every frame the headset begins ends here, through the openxr
//! crate's [`xr::FrameStream::end`], with the frame's layers — the eyes' projection layer
//! (each view's depth chained, XR_KHR_composition_layer_depth, when there is a depth
//! swapchain) and the panel quad — or with none while the session is not visible.
//!
//! The crate's builders cover the projection and quad layers but cannot chain a depth info
//! onto a projection view; that one `next` pointer is set on the raw view and the view
//! rebuilt from it, with the depth infos kept alive across the call.
#![allow(unsafe_code)] // the OpenXR interop zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::panel_quad::PanelQuad;
use super::swapchains::{Chain, EyeChains};
use super::views::pose_to_xr;
use super::{XrError, XrResultExt};
use openxr as xr;

/// What one rendered frame shows: both eyes and, when shown, the panel.
pub struct FrameLayers<'a> {
    pub stage: &'a xr::Space,
    pub views: &'a [xr::View; 2],
    pub eyes: &'a EyeChains,
    pub panel: Option<(&'a Chain, &'a PanelQuad)>,
    /// Near and far planes the eyes were rendered with (the depth layer's range).
    pub near_far_m: (f32, f32),
}

/// Ends the frame with the projection layer (depth chained when there is a depth
/// swapchain) and the panel quad.
pub fn end_frame(
    stream: &mut xr::FrameStream<xr::Vulkan>,
    time: xr::Time,
    frame: &FrameLayers<'_>,
) -> Result<(), XrError> {
    use xr::sys;
    let (near_z, far_z) = frame.near_far_m;
    let eyes = frame.eyes;
    let depth: Option<[sys::CompositionLayerDepthInfoKHR; 2]> = eyes.depth.as_ref().map(|d| {
        [0, 1].map(|i| sys::CompositionLayerDepthInfoKHR {
            ty: sys::CompositionLayerDepthInfoKHR::TYPE,
            next: std::ptr::null(),
            sub_image: sys::SwapchainSubImage {
                swapchain: d.swapchain.as_raw(),
                image_rect: d.rect(),
                image_array_index: i,
            },
            min_depth: 0.0,
            max_depth: 1.0,
            near_z,
            far_z,
        })
    });
    let colour_rect = eyes.colour.rect();
    let proj_views: [xr::CompositionLayerProjectionView<'_, xr::Vulkan>; 2] =
        [0usize, 1].map(|i| {
            let v = &frame.views[i];
            let view = xr::CompositionLayerProjectionView::new()
                .pose(v.pose)
                .fov(v.fov)
                .sub_image(
                    xr::SwapchainSubImage::new()
                        .swapchain(&eyes.colour.swapchain)
                        .image_rect(colour_rect)
                        .image_array_index(i as u32),
                );
            match &depth {
                Some(d) => {
                    let mut raw = view.into_raw();
                    raw.next = &d[i] as *const sys::CompositionLayerDepthInfoKHR as *const _;
                    // SAFETY: `raw` came from a valid builder and only gains a `next` pointer
                    // to a CompositionLayerDepthInfoKHR in `depth`, which outlives the
                    // xrEndFrame call below (both are locals of this function).
                    unsafe { xr::CompositionLayerProjectionView::from_raw(raw) }
                }
                None => view,
            }
        });
    let projection = xr::CompositionLayerProjection::new()
        .space(frame.stage)
        .views(&proj_views);
    let quad = frame.panel.map(|(chain, quad)| {
        xr::CompositionLayerQuad::new()
            .layer_flags(xr::CompositionLayerFlags::BLEND_TEXTURE_SOURCE_ALPHA)
            .space(frame.stage)
            .eye_visibility(xr::EyeVisibility::BOTH)
            .sub_image(
                xr::SwapchainSubImage::new()
                    .swapchain(&chain.swapchain)
                    .image_rect(chain.rect())
                    .image_array_index(0),
            )
            .pose(pose_to_xr(&quad.pose))
            .size(xr::Extent2Df {
                width: quad.size_m[0] as f32,
                height: quad.size_m[1] as f32,
            })
    });
    let layers: [&xr::CompositionLayerBase<'_, xr::Vulkan>; 2] = [
        &*projection,
        match &quad {
            Some(q) => &**q,
            None => &*projection,
        },
    ];
    let count = if quad.is_some() { 2 } else { 1 };
    stream
        .end(time, xr::EnvironmentBlendMode::OPAQUE, &layers[..count])
        .call("xrEndFrame")
}

/// Ends a frame that shows nothing (the session is not visible, the views are not located,
/// or the session is winding down): the runtime still needs it to advance.
pub fn end_empty(stream: &mut xr::FrameStream<xr::Vulkan>, time: xr::Time) -> Result<(), XrError> {
    stream
        .end(time, xr::EnvironmentBlendMode::OPAQUE, &[])
        .call("xrEndFrame")
}
