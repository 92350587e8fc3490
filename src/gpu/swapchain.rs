//! A window's swapchain: the surface, its images wrapped as [`RenderTarget`]s, and the
//! acquire → render → present cycle with one frame in flight.
//!
//! Why one frame in flight: the renderer keeps one set of per-frame buffers (uniforms,
//! skinning matrices), so the next frame's upload must wait for the previous frame's fence
//! anyway; a second set would buy overlap that a haptics app does not need (the display is
//! not its bottleneck, the real-time loop runs elsewhere). Semaphores: one "acquired" per
//! frame (reused only after the fence wait), one "rendered" per swapchain image (the
//! presentation engine may still hold it after the fence).
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::buffer::Buffer;
use super::commands::{Frame, image_barrier};
use super::context::{GpuContext, Shared};
use super::target::RenderTarget;
use super::{GpuError, VkResultExt};
use ash::{khr, vk};
use raw_window_handle::{RawDisplayHandle, RawWindowHandle};
use std::sync::Arc;

/// An image acquired for this frame.
#[derive(Clone, Copy, Debug)]
pub struct Acquired {
    pub index: u32,
    /// The swapchain image (layout UNDEFINED on hand-over; leave it in
    /// COLOR_ATTACHMENT_OPTIMAL, [`WindowSurface::finish_frame`] transitions for present).
    pub target: RenderTarget,
}

pub struct WindowSurface {
    shared: Arc<Shared>,
    surface_fn: khr::surface::Instance,
    surface: vk::SurfaceKHR,
    swapchain_fn: khr::swapchain::Device,
    swapchain: vk::SwapchainKHR,
    images: Vec<vk::Image>,
    views: Vec<vk::ImageView>,
    rendered: Vec<vk::Semaphore>,
    acquired: vk::Semaphore,
    format: vk::SurfaceFormatKHR,
    extent: vk::Extent2D,
    frame: Frame,
    current: Option<u32>,
    /// Readback of the next presented image, when asked for ([`Self::capture_next`]).
    capture: Option<(Buffer, vk::Extent2D, bool)>,
    capture_wanted: bool,
}

impl WindowSurface {
    /// A surface for the window and a swapchain of `extent` (clamped to what the surface
    /// allows). The context must have been made with `window_display` set.
    pub fn new(
        ctx: &GpuContext,
        display: RawDisplayHandle,
        window: RawWindowHandle,
        extent: vk::Extent2D,
    ) -> Result<Self, GpuError> {
        let shared = ctx.shared.clone();
        // SAFETY: the handles come from a live winit window that outlives this surface (the
        // window owner drops the WindowSurface first); the instance has the surface
        // extensions enumerated for this display (ContextOptions::window_display).
        let surface = unsafe {
            ash_window::create_surface(&shared.entry, &shared.instance, display, window, None)
        }
        .call("vkCreate*SurfaceKHR")?;
        let surface_fn = khr::surface::Instance::new(&shared.entry, &shared.instance);
        // SAFETY: valid physical device, family and surface.
        let supported = unsafe {
            surface_fn.get_physical_device_surface_support(
                shared.physical,
                shared.queue_family,
                surface,
            )
        }
        .unwrap_or(false);
        if !supported {
            // SAFETY: the surface is unused.
            unsafe { surface_fn.destroy_surface(surface, None) };
            return Err(GpuError::Invalid(
                "the Vulkan device's graphics queue cannot present to this window; run headless (graspxr render)"
                    .into(),
            ));
        }
        let swapchain_fn = khr::swapchain::Device::new(&shared.instance, &shared.device);
        let sem = vk::SemaphoreCreateInfo::default();
        // SAFETY: valid device.
        let acquired =
            unsafe { shared.device.create_semaphore(&sem, None) }.call("vkCreateSemaphore")?;
        let mut s = Self {
            frame: Frame::new(ctx)?,
            shared,
            surface_fn,
            surface,
            swapchain_fn,
            swapchain: vk::SwapchainKHR::null(),
            images: Vec::new(),
            views: Vec::new(),
            rendered: Vec::new(),
            acquired,
            format: vk::SurfaceFormatKHR::default(),
            extent,
            current: None,
            capture: None,
            capture_wanted: false,
        };
        s.recreate(extent)?;
        Ok(s)
    }

    pub fn extent(&self) -> vk::Extent2D {
        self.extent
    }

    pub fn format(&self) -> vk::Format {
        self.format.format
    }

    /// Rebuilds the swapchain for a new window size (also after OUT_OF_DATE).
    pub fn recreate(&mut self, wanted: vk::Extent2D) -> Result<(), GpuError> {
        self.frame.wait()?;
        let shared = self.shared.clone();
        let d = &shared.device;
        // SAFETY: valid physical device and surface.
        let caps = unsafe {
            self.surface_fn
                .get_physical_device_surface_capabilities(self.shared.physical, self.surface)
        }
        .call("vkGetPhysicalDeviceSurfaceCapabilitiesKHR")?;
        // SAFETY: as above.
        let formats = unsafe {
            self.surface_fn
                .get_physical_device_surface_formats(self.shared.physical, self.surface)
        }
        .call("vkGetPhysicalDeviceSurfaceFormatsKHR")?;
        // sRGB, so the renderer's linear shading is encoded on store (as offscreen).
        let format = formats
            .iter()
            .copied()
            .find(|f| {
                matches!(
                    f.format,
                    vk::Format::B8G8R8A8_SRGB | vk::Format::R8G8B8A8_SRGB
                ) && f.color_space == vk::ColorSpaceKHR::SRGB_NONLINEAR
            })
            .or_else(|| formats.first().copied())
            .ok_or_else(|| GpuError::Invalid("the window surface offers no formats".into()))?;
        let extent = if caps.current_extent.width != u32::MAX {
            caps.current_extent
        } else {
            vk::Extent2D {
                width: wanted
                    .width
                    .clamp(caps.min_image_extent.width, caps.max_image_extent.width),
                height: wanted
                    .height
                    .clamp(caps.min_image_extent.height, caps.max_image_extent.height),
            }
        };
        if extent.width == 0 || extent.height == 0 {
            // Minimised: keep the old swapchain until the window has a size again.
            return Ok(());
        }
        let mut count = caps.min_image_count + 1;
        if caps.max_image_count > 0 {
            count = count.min(caps.max_image_count);
        }
        let usage = vk::ImageUsageFlags::COLOR_ATTACHMENT
            | vk::ImageUsageFlags::TRANSFER_DST
            | vk::ImageUsageFlags::TRANSFER_SRC;
        if !caps.supported_usage_flags.contains(usage) {
            return Err(GpuError::Invalid(
                "the window surface cannot be rendered to, blitted into and read back".into(),
            ));
        }
        let old = self.swapchain;
        let info = vk::SwapchainCreateInfoKHR::default()
            .surface(self.surface)
            .min_image_count(count)
            .image_format(format.format)
            .image_color_space(format.color_space)
            .image_extent(extent)
            .image_array_layers(1)
            .image_usage(usage)
            .image_sharing_mode(vk::SharingMode::EXCLUSIVE)
            .pre_transform(caps.current_transform)
            .composite_alpha(vk::CompositeAlphaFlagsKHR::OPAQUE)
            // FIFO is always available and paces the window to the display.
            .present_mode(vk::PresentModeKHR::FIFO)
            .clipped(true)
            .old_swapchain(old);
        // SAFETY: every handle in `info` is valid; the old swapchain is retired by this call.
        let swapchain = unsafe { self.swapchain_fn.create_swapchain(&info, None) }
            .call("vkCreateSwapchainKHR")?;
        self.destroy_images();
        if old != vk::SwapchainKHR::null() {
            // SAFETY: the frame fence was waited: nothing of ours uses the old swapchain.
            unsafe { self.swapchain_fn.destroy_swapchain(old, None) };
        }
        self.swapchain = swapchain;
        // SAFETY: valid swapchain.
        self.images = unsafe { self.swapchain_fn.get_swapchain_images(swapchain) }
            .call("vkGetSwapchainImagesKHR")?;
        for &image in &self.images {
            let view_info = vk::ImageViewCreateInfo::default()
                .image(image)
                .view_type(vk::ImageViewType::TYPE_2D)
                .format(format.format)
                .subresource_range(vk::ImageSubresourceRange {
                    aspect_mask: vk::ImageAspectFlags::COLOR,
                    base_mip_level: 0,
                    level_count: 1,
                    base_array_layer: 0,
                    layer_count: 1,
                });
            // SAFETY: image belongs to the swapchain of this device.
            self.views
                .push(unsafe { d.create_image_view(&view_info, None) }.call("vkCreateImageView")?);
            // SAFETY: valid device.
            self.rendered.push(
                unsafe { d.create_semaphore(&vk::SemaphoreCreateInfo::default(), None) }
                    .call("vkCreateSemaphore")?,
            );
        }
        self.format = format;
        self.extent = extent;
        Ok(())
    }

    fn destroy_images(&mut self) {
        let d = &self.shared.device;
        for v in self.views.drain(..) {
            // SAFETY: the frame fence was waited; the views are unused.
            unsafe { d.destroy_image_view(v, None) };
        }
        for s in self.rendered.drain(..) {
            // SAFETY: only waited on by presents of the retired swapchain, which have
            // completed once its images were re-acquired or it was destroyed.
            unsafe { d.destroy_semaphore(s, None) };
        }
        self.images.clear();
    }

    /// Waits for the previous frame, acquires the next image and begins the frame's command
    /// buffer. `Ok(None)`: the swapchain is out of date (resize, then try again).
    pub fn begin_frame(&mut self) -> Result<Option<(vk::CommandBuffer, Acquired)>, GpuError> {
        self.frame.wait()?;
        // SAFETY: valid swapchain; `acquired` is unsignalled (its last wait completed with
        // the fence above).
        let r = unsafe {
            self.swapchain_fn.acquire_next_image(
                self.swapchain,
                u64::MAX,
                self.acquired,
                vk::Fence::null(),
            )
        };
        let index = match r {
            Ok((i, _suboptimal)) => i,
            Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => return Ok(None),
            Err(e) => {
                return Err(GpuError::Vk {
                    call: "vkAcquireNextImageKHR",
                    result: e,
                });
            }
        };
        let cmd = self.frame.begin()?;
        self.current = Some(index);
        let target = RenderTarget {
            image: self.images[index as usize],
            view: self.views[index as usize],
            format: self.format.format,
            extent: self.extent,
            layers: 1,
            initial_layout: vk::ImageLayout::UNDEFINED,
            final_layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        };
        Ok(Some((cmd, Acquired { index, target })))
    }

    /// Copies the two layers of `src` (left eye, right eye; TRANSFER_SRC_OPTIMAL) into the
    /// left and right halves of the acquired image (side-by-side stereo), leaving it in
    /// COLOR_ATTACHMENT_OPTIMAL for overlays.
    pub fn record_side_by_side(&self, cmd: vk::CommandBuffer, src: &RenderTarget, dst: &Acquired) {
        let d = &self.shared.device;
        let (w, h) = (
            dst.target.extent.width as i32,
            dst.target.extent.height as i32,
        );
        let (sw, sh) = (src.extent.width as i32, src.extent.height as i32);
        image_barrier(
            d,
            cmd,
            dst.target.image,
            vk::ImageAspectFlags::COLOR,
            1,
            (
                vk::ImageLayout::UNDEFINED,
                vk::PipelineStageFlags2::BLIT,
                vk::AccessFlags2::NONE,
            ),
            (
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::PipelineStageFlags2::BLIT,
                vk::AccessFlags2::TRANSFER_WRITE,
            ),
        );
        let regions: Vec<vk::ImageBlit2> = (0..2)
            .map(|eye| {
                let x0 = eye * w / 2;
                vk::ImageBlit2::default()
                    .src_subresource(
                        vk::ImageSubresourceLayers::default()
                            .aspect_mask(vk::ImageAspectFlags::COLOR)
                            .base_array_layer(eye as u32)
                            .layer_count(1),
                    )
                    .src_offsets([vk::Offset3D::default(), vk::Offset3D { x: sw, y: sh, z: 1 }])
                    .dst_subresource(
                        vk::ImageSubresourceLayers::default()
                            .aspect_mask(vk::ImageAspectFlags::COLOR)
                            .layer_count(1),
                    )
                    .dst_offsets([
                        vk::Offset3D { x: x0, y: 0, z: 0 },
                        vk::Offset3D {
                            x: x0 + w / 2,
                            y: h,
                            z: 1,
                        },
                    ])
            })
            .collect();
        let info = vk::BlitImageInfo2::default()
            .src_image(src.image)
            .src_image_layout(vk::ImageLayout::TRANSFER_SRC_OPTIMAL)
            .dst_image(dst.target.image)
            .dst_image_layout(vk::ImageLayout::TRANSFER_DST_OPTIMAL)
            .regions(&regions)
            .filter(vk::Filter::LINEAR);
        // SAFETY: cmd is recording; both images are in the layouts named (the renderer left
        // `src` in TRANSFER_SRC, the barrier above put `dst` in TRANSFER_DST); the regions lie
        // inside both images.
        unsafe { d.cmd_blit_image2(cmd, &info) };
        image_barrier(
            d,
            cmd,
            dst.target.image,
            vk::ImageAspectFlags::COLOR,
            1,
            (
                vk::ImageLayout::TRANSFER_DST_OPTIMAL,
                vk::PipelineStageFlags2::BLIT,
                vk::AccessFlags2::TRANSFER_WRITE,
            ),
            (
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE | vk::AccessFlags2::COLOR_ATTACHMENT_READ,
            ),
        );
    }

    /// Opens a rendering scope on the acquired image that keeps its contents (for drawing
    /// the UI over the scene); close it with [`Self::end_overlay`].
    pub fn begin_overlay(&self, cmd: vk::CommandBuffer, dst: &Acquired) {
        let colour = [vk::RenderingAttachmentInfo::default()
            .image_view(dst.target.view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::LOAD)
            .store_op(vk::AttachmentStoreOp::STORE)];
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent: dst.target.extent,
            })
            .layer_count(1)
            .color_attachments(&colour);
        // SAFETY: cmd is recording; the view is the acquired image's, in
        // COLOR_ATTACHMENT_OPTIMAL (the renderer or the blit left it there).
        unsafe { self.shared.device.cmd_begin_rendering(cmd, &info) };
    }

    pub fn end_overlay(&self, cmd: vk::CommandBuffer) {
        // SAFETY: begin_overlay opened the scope.
        unsafe { self.shared.device.cmd_end_rendering(cmd) };
    }

    /// The next presented frame is also copied to the host; fetch it with
    /// [`Self::take_capture`] after the following [`Self::begin_frame`] (or [`Self::wait`]).
    pub fn capture_next(&mut self) {
        self.capture_wanted = true;
    }

    /// Waits for the last submitted frame.
    pub fn wait(&mut self) -> Result<(), GpuError> {
        self.frame.wait()
    }

    /// The captured frame as RGBA8 (sRGB) rows top to bottom, once its fence has passed.
    pub fn take_capture(&mut self) -> Result<Option<(u32, u32, Vec<u8>)>, GpuError> {
        self.frame.wait()?;
        let Some((buf, extent, bgra)) = self.capture.take() else {
            return Ok(None);
        };
        let mut px = buf.read()?.to_vec();
        if bgra {
            for p in px.chunks_exact_mut(4) {
                p.swap(0, 2);
            }
        }
        Ok(Some((extent.width, extent.height, px)))
    }

    /// Transitions the image for presentation, submits (waiting on the acquire, signalling
    /// the image's "rendered" semaphore) and presents. `Ok(false)`: out of date or
    /// suboptimal, recreate before the next frame.
    pub fn finish_frame(
        &mut self,
        ctx: &GpuContext,
        cmd: vk::CommandBuffer,
    ) -> Result<bool, GpuError> {
        let Some(index) = self.current.take() else {
            return Err(GpuError::Invalid("finish_frame without begin_frame".into()));
        };
        let image = self.images[index as usize];
        let d = self.shared.device.clone();
        let written = (
            vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
            vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
            vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
        );
        let mut before_present = written;
        if std::mem::take(&mut self.capture_wanted) {
            let e = self.extent;
            let buf = Buffer::new(
                ctx,
                "window capture",
                u64::from(e.width) * u64::from(e.height) * 4,
                vk::BufferUsageFlags::TRANSFER_DST,
                super::memory::Location::GpuToCpu,
            )?;
            let src = (
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::PipelineStageFlags2::COPY,
                vk::AccessFlags2::TRANSFER_READ,
            );
            image_barrier(&d, cmd, image, vk::ImageAspectFlags::COLOR, 1, written, src);
            let region = [vk::BufferImageCopy::default()
                .image_subresource(
                    vk::ImageSubresourceLayers::default()
                        .aspect_mask(vk::ImageAspectFlags::COLOR)
                        .layer_count(1),
                )
                .image_extent(vk::Extent3D {
                    width: e.width,
                    height: e.height,
                    depth: 1,
                })];
            // SAFETY: cmd is recording; the image is in TRANSFER_SRC (barrier above); the
            // buffer holds the whole image.
            unsafe {
                d.cmd_copy_image_to_buffer(
                    cmd,
                    image,
                    vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                    buf.handle(),
                    &region,
                )
            };
            super::commands::host_read_barrier(&d, cmd, buf.handle());
            let bgra = matches!(
                self.format.format,
                vk::Format::B8G8R8A8_SRGB | vk::Format::B8G8R8A8_UNORM
            );
            self.capture = Some((buf, e, bgra));
            before_present = src;
        }
        image_barrier(
            &d,
            cmd,
            image,
            vk::ImageAspectFlags::COLOR,
            1,
            before_present,
            (
                vk::ImageLayout::PRESENT_SRC_KHR,
                vk::PipelineStageFlags2::NONE,
                vk::AccessFlags2::NONE,
            ),
        );
        self.frame.end()?;
        let rendered = self.rendered[index as usize];
        self.frame.submit_with_semaphores(
            ctx,
            &[(
                self.acquired,
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT | vk::PipelineStageFlags2::BLIT,
            )],
            &[rendered],
        )?;
        let swapchains = [self.swapchain];
        let indices = [index];
        let waits = [rendered];
        let present = vk::PresentInfoKHR::default()
            .wait_semaphores(&waits)
            .swapchains(&swapchains)
            .image_indices(&indices);
        let _q = ctx.queue_lock.lock().unwrap_or_else(|e| e.into_inner());
        // SAFETY: the queue is externally synchronized by the lock; the image was acquired
        // and its rendering signals `rendered`.
        match unsafe { self.swapchain_fn.queue_present(self.shared.queue, &present) } {
            Ok(false) => Ok(true),
            Ok(true) | Err(vk::Result::ERROR_OUT_OF_DATE_KHR) => Ok(false),
            Err(e) => Err(GpuError::Vk {
                call: "vkQueuePresentKHR",
                result: e,
            }),
        }
    }
}

impl Drop for WindowSurface {
    fn drop(&mut self) {
        let _ = self.frame.wait();
        // SAFETY: waiting for the whole device covers presentation still reading our images.
        let _ = unsafe { self.shared.device.device_wait_idle() };
        self.destroy_images();
        // SAFETY: after the idle wait nothing uses the semaphore, swapchain or surface.
        unsafe {
            self.shared.device.destroy_semaphore(self.acquired, None);
            if self.swapchain != vk::SwapchainKHR::null() {
                self.swapchain_fn.destroy_swapchain(self.swapchain, None);
            }
            self.surface_fn.destroy_surface(self.surface, None);
        }
    }
}
