//! Safe command recording: the calls the render passes make, each taking the resources it
//! binds by reference so their handles are alive while recording. The validation layer
//! checks the rest (compatibility of pipelines, sets and attachments) in tests.
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::buffer::Buffer;
use super::commands::image_barrier;
use super::context::GpuContext;
use super::pipeline::{Pipeline, PipelineLayout};
use ash::vk;

/// A colour attachment, multisampled and resolved into `resolve` when given.
#[derive(Clone, Copy, Debug)]
pub struct ColourAttachment {
    pub view: vk::ImageView,
    pub resolve: Option<vk::ImageView>,
    pub clear: [f32; 4],
}

#[derive(Clone, Copy, Debug)]
pub struct DepthAttachment {
    pub view: vk::ImageView,
    /// Keep the depth after the pass (shadow maps) or discard it (main pass).
    pub store: bool,
    /// Resolve the multisampled depth into this single-sampled view (sample 0: depth is
    /// not averaged), in DEPTH_STENCIL_ATTACHMENT_OPTIMAL: an OpenXR depth swapchain image,
    /// which the compositor uses to reproject.
    pub resolve: Option<vk::ImageView>,
}

pub struct Recorder<'a> {
    device: &'a ash::Device,
    cmd: vk::CommandBuffer,
}

impl<'a> Recorder<'a> {
    /// Records into `cmd`, which must be in the recording state (from `Frame::begin`).
    pub fn new(ctx: &'a GpuContext, cmd: vk::CommandBuffer) -> Self {
        Self {
            device: ctx.device(),
            cmd,
        }
    }

    pub fn command_buffer(&self) -> vk::CommandBuffer {
        self.cmd
    }

    /// Begins dynamic rendering over `extent`; `view_mask` 0 renders one layer, 0b11 both
    /// views of a multiview pass.
    pub fn begin_rendering(
        &mut self,
        extent: vk::Extent2D,
        view_mask: u32,
        colour: Option<ColourAttachment>,
        depth: DepthAttachment,
    ) {
        let colours: Vec<_> = colour
            .iter()
            .map(|c| {
                let mut a = vk::RenderingAttachmentInfo::default()
                    .image_view(c.view)
                    .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
                    .load_op(vk::AttachmentLoadOp::CLEAR)
                    .store_op(if c.resolve.is_some() {
                        vk::AttachmentStoreOp::DONT_CARE
                    } else {
                        vk::AttachmentStoreOp::STORE
                    })
                    .clear_value(vk::ClearValue {
                        color: vk::ClearColorValue { float32: c.clear },
                    });
                if let Some(r) = c.resolve {
                    a = a
                        .resolve_mode(vk::ResolveModeFlags::AVERAGE)
                        .resolve_image_view(r)
                        .resolve_image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL);
                }
                a
            })
            .collect();
        let mut depth_info = vk::RenderingAttachmentInfo::default()
            .image_view(depth.view)
            .image_layout(vk::ImageLayout::DEPTH_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(if depth.store {
                vk::AttachmentStoreOp::STORE
            } else {
                vk::AttachmentStoreOp::DONT_CARE
            })
            .clear_value(vk::ClearValue {
                depth_stencil: vk::ClearDepthStencilValue {
                    depth: 1.0,
                    stencil: 0,
                },
            });
        if let Some(r) = depth.resolve {
            depth_info = depth_info
                .resolve_mode(vk::ResolveModeFlags::SAMPLE_ZERO)
                .resolve_image_view(r)
                .resolve_image_layout(vk::ImageLayout::DEPTH_STENCIL_ATTACHMENT_OPTIMAL);
        }
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent,
            })
            .layer_count(1)
            .view_mask(view_mask)
            .color_attachments(&colours)
            .depth_attachment(&depth_info);
        // SAFETY: cmd is recording; the views are alive (owned by the caller's images) and
        // in the layouts named (the caller's barriers put them there).
        unsafe { self.device.cmd_begin_rendering(self.cmd, &info) };
        self.viewport_and_scissor(extent);
    }

    /// Begins dynamic rendering into one single-sampled colour view (no depth; the old
    /// contents are discarded): full-screen composites.
    pub fn begin_rendering_colour(&mut self, extent: vk::Extent2D, view: vk::ImageView) {
        let colour = [vk::RenderingAttachmentInfo::default()
            .image_view(view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::DONT_CARE)
            .store_op(vk::AttachmentStoreOp::STORE)];
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent,
            })
            .layer_count(1)
            .color_attachments(&colour);
        // SAFETY: cmd is recording; the view is alive and in COLOR_ATTACHMENT_OPTIMAL (the
        // caller's barrier).
        unsafe { self.device.cmd_begin_rendering(self.cmd, &info) };
        self.viewport_and_scissor(extent);
    }

    /// Begins dynamic rendering into one single-sampled colour view cleared to `clear` (no
    /// depth): a UI layer drawn from scratch each frame (the XR panel quad).
    pub fn begin_rendering_cleared(
        &mut self,
        extent: vk::Extent2D,
        view: vk::ImageView,
        clear: [f32; 4],
    ) {
        let colour = [vk::RenderingAttachmentInfo::default()
            .image_view(view)
            .image_layout(vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL)
            .load_op(vk::AttachmentLoadOp::CLEAR)
            .store_op(vk::AttachmentStoreOp::STORE)
            .clear_value(vk::ClearValue {
                color: vk::ClearColorValue { float32: clear },
            })];
        let info = vk::RenderingInfo::default()
            .render_area(vk::Rect2D {
                offset: vk::Offset2D::default(),
                extent,
            })
            .layer_count(1)
            .color_attachments(&colour);
        // SAFETY: cmd is recording; the view is alive and in COLOR_ATTACHMENT_OPTIMAL.
        unsafe { self.device.cmd_begin_rendering(self.cmd, &info) };
        self.viewport_and_scissor(extent);
    }

    /// Viewport and scissor over `extent` (every pipeline declares them dynamic).
    fn viewport_and_scissor(&mut self, extent: vk::Extent2D) {
        let viewport = [vk::Viewport {
            x: 0.0,
            y: 0.0,
            width: extent.width as f32,
            height: extent.height as f32,
            min_depth: 0.0,
            max_depth: 1.0,
        }];
        let scissor = [vk::Rect2D {
            offset: vk::Offset2D::default(),
            extent,
        }];
        // SAFETY: cmd is recording inside a rendering scope; every pipeline declares viewport
        // and scissor dynamic.
        unsafe {
            self.device.cmd_set_viewport(self.cmd, 0, &viewport);
            self.device.cmd_set_scissor(self.cmd, 0, &scissor);
        }
    }

    /// A draw without vertex buffers (the vertex shader makes its positions).
    pub fn draw(&mut self, vertices: u32) {
        // SAFETY: cmd is recording inside a rendering scope with a pipeline bound.
        unsafe { self.device.cmd_draw(self.cmd, vertices, 1, 0, 0) };
    }

    pub fn end_rendering(&mut self) {
        // SAFETY: a rendering scope begun by begin_rendering is open.
        unsafe { self.device.cmd_end_rendering(self.cmd) };
    }

    pub fn bind_pipeline(&mut self, p: &Pipeline) {
        // SAFETY: cmd is recording; the pipeline is alive.
        unsafe {
            self.device
                .cmd_bind_pipeline(self.cmd, vk::PipelineBindPoint::GRAPHICS, p.pipeline)
        };
    }

    pub fn bind_sets(&mut self, layout: &PipelineLayout, first: u32, sets: &[vk::DescriptorSet]) {
        // SAFETY: cmd is recording; sets come from the renderer's pool and stay alive.
        unsafe {
            self.device.cmd_bind_descriptor_sets(
                self.cmd,
                vk::PipelineBindPoint::GRAPHICS,
                layout.layout,
                first,
                sets,
                &[],
            )
        };
    }

    pub fn push_constants(&mut self, layout: &PipelineLayout, bytes: &[u8]) {
        // SAFETY: cmd is recording; the layout declares PUSH_BYTES for vertex+fragment.
        unsafe {
            self.device.cmd_push_constants(
                self.cmd,
                layout.layout,
                vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT,
                0,
                bytes,
            )
        };
    }

    pub fn bind_vertex_buffer(&mut self, b: &Buffer) {
        // SAFETY: cmd is recording; the buffer is alive and has VERTEX_BUFFER usage.
        unsafe {
            self.device
                .cmd_bind_vertex_buffers(self.cmd, 0, &[b.buffer], &[0])
        };
    }

    pub fn bind_index_buffer(&mut self, b: &Buffer) {
        // SAFETY: cmd is recording; the buffer is alive and has INDEX_BUFFER usage.
        unsafe {
            self.device
                .cmd_bind_index_buffer(self.cmd, b.buffer, 0, vk::IndexType::UINT32)
        };
    }

    pub fn draw_indexed(&mut self, count: u32) {
        // SAFETY: cmd is recording inside a rendering scope with pipeline and buffers bound.
        unsafe { self.device.cmd_draw_indexed(self.cmd, count, 1, 0, 0, 0) };
    }

    /// A layout transition of all `layers` of `image` (synchronization2).
    pub fn transition(
        &mut self,
        image: vk::Image,
        aspect: vk::ImageAspectFlags,
        layers: u32,
        from: (vk::ImageLayout, vk::PipelineStageFlags2, vk::AccessFlags2),
        to: (vk::ImageLayout, vk::PipelineStageFlags2, vk::AccessFlags2),
    ) {
        image_barrier(self.device, self.cmd, image, aspect, layers, from, to);
    }
}
