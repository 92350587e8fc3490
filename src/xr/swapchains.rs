//! The swapchains the headset shows: the eyes (colour + depth, one 2-layer array each, drawn
//! by the renderer's multiview pass) and the panel quad (one layer, drawn by egui).
//!
//! The runtime owns the images; we wrap each in an [`ExternalView`] once, at creation, and
//! hand the acquired one to the renderer as a [`RenderTarget`] in the hand-over layouts of
//! XR_KHR_vulkan_enable2 (COLOR_ATTACHMENT_OPTIMAL / DEPTH_STENCIL_ATTACHMENT_OPTIMAL at
//! acquire and at release). Formats: sRGB colour first (the renderer shades in linear and
//! the hardware encodes), the renderer's own depth format for the depth layer (its MSAA
//! depth is resolved into it, no conversion).

use super::{XrError, XrResultExt};
use crate::gpu::external::ExternalView;
use crate::gpu::{GpuContext, RenderTarget, vk};
use crate::render::Renderer;
use ash::vk::Handle;
use openxr as xr;

/// Colour formats in order of preference.
const COLOUR_FORMATS: [vk::Format; 4] = [
    vk::Format::R8G8B8A8_SRGB,
    vk::Format::B8G8R8A8_SRGB,
    vk::Format::R8G8B8A8_UNORM,
    vk::Format::B8G8R8A8_UNORM,
];

/// One swapchain with a view per image.
pub struct Chain {
    // Views before the swapchain (they reference its images).
    views: Vec<ExternalView>,
    pub swapchain: xr::Swapchain<xr::Vulkan>,
    pub format: vk::Format,
    pub extent: vk::Extent2D,
    pub layers: u32,
    acquired: Option<u32>,
}

impl Chain {
    fn new(
        session: &xr::Session<xr::Vulkan>,
        ctx: &GpuContext,
        format: vk::Format,
        usage: xr::SwapchainUsageFlags,
        extent: vk::Extent2D,
        layers: u32,
    ) -> Result<Self, XrError> {
        let swapchain = session
            .create_swapchain(&xr::SwapchainCreateInfo {
                create_flags: xr::SwapchainCreateFlags::EMPTY,
                usage_flags: usage,
                format: format.as_raw() as u32,
                sample_count: 1,
                width: extent.width,
                height: extent.height,
                face_count: 1,
                array_size: layers,
                mip_count: 1,
            })
            .call("xrCreateSwapchain")?;
        let images = swapchain
            .enumerate_images()
            .call("xrEnumerateSwapchainImages")?;
        let views = images
            .into_iter()
            .map(|raw| ExternalView::new(ctx, vk::Image::from_raw(raw), format, extent, layers))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(Self {
            views,
            swapchain,
            format,
            extent,
            layers,
            acquired: None,
        })
    }

    /// Acquires and waits for the next image; the view to draw into.
    pub fn acquire(&mut self) -> Result<&ExternalView, XrError> {
        let i = self
            .swapchain
            .acquire_image()
            .call("xrAcquireSwapchainImage")?;
        self.swapchain
            .wait_image(xr::Duration::INFINITE)
            .call("xrWaitSwapchainImage")?;
        self.acquired = Some(i);
        self.views.get(i as usize).ok_or_else(|| {
            XrError::Invalid(format!(
                "the runtime acquired image {i}, which it never listed"
            ))
        })
    }

    /// Releases the acquired image (after the commands drawing it were submitted).
    pub fn release(&mut self) -> Result<(), XrError> {
        if self.acquired.take().is_some() {
            self.swapchain
                .release_image()
                .call("xrReleaseSwapchainImage")?;
        }
        Ok(())
    }

    /// The whole image as an OpenXR sub-image rectangle.
    pub fn rect(&self) -> xr::Rect2Di {
        xr::Rect2Di {
            offset: xr::Offset2Di { x: 0, y: 0 },
            extent: xr::Extent2Di {
                width: self.extent.width as i32,
                height: self.extent.height as i32,
            },
        }
    }
}

/// The two eyes' colour (and depth) arrays.
pub struct EyeChains {
    pub colour: Chain,
    pub depth: Option<Chain>,
}

fn pick(offered: &[u32], wanted: &[vk::Format]) -> Option<vk::Format> {
    wanted
        .iter()
        .copied()
        .find(|f| offered.contains(&(f.as_raw() as u32)))
}

impl EyeChains {
    pub fn new(
        session: &xr::Session<xr::Vulkan>,
        ctx: &GpuContext,
        extent: vk::Extent2D,
        want_depth: bool,
    ) -> Result<Self, XrError> {
        let offered = session
            .enumerate_swapchain_formats()
            .call("xrEnumerateSwapchainFormats")?;
        let colour_format = pick(&offered, &COLOUR_FORMATS).ok_or_else(|| {
            XrError::Invalid(format!(
                "the OpenXR runtime offers no 8-bit RGBA/BGRA swapchain format (it offers {offered:?})"
            ))
        })?;
        let colour = Chain::new(
            session,
            ctx,
            colour_format,
            xr::SwapchainUsageFlags::COLOR_ATTACHMENT | xr::SwapchainUsageFlags::SAMPLED,
            extent,
            2,
        )?;
        let depth = match (want_depth, pick(&offered, &[Renderer::DEPTH_FORMAT])) {
            (true, Some(f)) => Some(Chain::new(
                session,
                ctx,
                f,
                xr::SwapchainUsageFlags::DEPTH_STENCIL_ATTACHMENT,
                extent,
                2,
            )?),
            (true, None) => {
                log::warn!(
                    "the OpenXR runtime offers no {:?} depth swapchain; submitting colour only",
                    Renderer::DEPTH_FORMAT
                );
                None
            }
            (false, _) => None,
        };
        Ok(Self { colour, depth })
    }

    /// Acquires both; the colour target and the depth target (if any) for the renderer.
    pub fn acquire(&mut self) -> Result<(RenderTarget, Option<RenderTarget>), XrError> {
        let colour = self.colour.acquire()?.xr_colour_target();
        let depth = match &mut self.depth {
            Some(d) => {
                let v = d.acquire()?;
                Some(RenderTarget {
                    image: v.image(),
                    view: v.view(),
                    format: v.format(),
                    extent: colour.extent,
                    layers: 2,
                    initial_layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
                    final_layout: vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
                })
            }
            None => None,
        };
        Ok((colour, depth))
    }

    pub fn release(&mut self) -> Result<(), XrError> {
        self.colour.release()?;
        if let Some(d) = &mut self.depth {
            d.release()?;
        }
        Ok(())
    }
}

/// The panel's quad: one sRGB layer.
pub fn quad_chain(
    session: &xr::Session<xr::Vulkan>,
    ctx: &GpuContext,
    extent: vk::Extent2D,
) -> Result<Chain, XrError> {
    let offered = session
        .enumerate_swapchain_formats()
        .call("xrEnumerateSwapchainFormats")?;
    let format = pick(&offered, &COLOUR_FORMATS)
        .ok_or_else(|| XrError::Invalid("no colour swapchain format for the panel".into()))?;
    Chain::new(
        session,
        ctx,
        format,
        xr::SwapchainUsageFlags::COLOR_ATTACHMENT | xr::SwapchainUsageFlags::SAMPLED,
        extent,
        1,
    )
}
