//! Graphics pipelines for dynamic rendering, created through the context's pipeline cache.
//!
//! A pipeline is made for the formats, sample count and view mask of the pass that uses
//! it (`VkPipelineRenderingCreateInfo`), so the mono and the multiview stereo renderer are
//! the same code with a different [`PipelineDesc::view_mask`].
#![allow(unsafe_code)] // the Vulkan zone (DESIGN §2): this file calls the FFI
#![deny(clippy::undocumented_unsafe_blocks)]

use super::context::{GpuContext, Shared};
use super::descriptors::SetLayout;
use super::shader::ShaderModule;
use super::{GpuError, VkResultExt};
use ash::vk;
use std::sync::Arc;

/// Bytes of push constants every pipeline declares (render::uniforms::DrawPush).
pub const PUSH_BYTES: u32 = 96;

pub struct PipelineLayout {
    shared: Arc<Shared>,
    pub(crate) layout: vk::PipelineLayout,
}

impl PipelineLayout {
    pub fn new(ctx: &GpuContext, sets: &[&SetLayout]) -> Result<Self, GpuError> {
        let layouts: Vec<_> = sets.iter().map(|s| s.layout).collect();
        let push = [vk::PushConstantRange::default()
            .stage_flags(vk::ShaderStageFlags::VERTEX | vk::ShaderStageFlags::FRAGMENT)
            .size(PUSH_BYTES)];
        let info = vk::PipelineLayoutCreateInfo::default()
            .set_layouts(&layouts)
            .push_constant_ranges(&push);
        // SAFETY: valid device; the set layouts are alive.
        let layout = unsafe { ctx.shared.device.create_pipeline_layout(&info, None) }
            .call("vkCreatePipelineLayout")?;
        Ok(Self {
            shared: ctx.shared.clone(),
            layout,
        })
    }

    pub fn handle(&self) -> vk::PipelineLayout {
        self.layout
    }
}

impl Drop for PipelineLayout {
    fn drop(&mut self) {
        // SAFETY: no pending command buffer uses the layout (users wait first).
        unsafe {
            self.shared
                .device
                .destroy_pipeline_layout(self.layout, None)
        };
    }
}

/// Vertex buffer layout: one interleaved binding.
#[derive(Clone, Debug)]
pub struct VertexLayout {
    pub stride: u32,
    /// (location, format, byte offset)
    pub attributes: Vec<(u32, vk::Format, u32)>,
}

/// Everything that varies between the renderer's pipelines.
pub struct PipelineDesc<'a> {
    pub vertex: (&'a ShaderModule, &'a std::ffi::CStr),
    pub fragment: Option<(&'a ShaderModule, &'a std::ffi::CStr)>,
    pub vertex_layout: &'a VertexLayout,
    pub layout: &'a PipelineLayout,
    pub colour_format: Option<vk::Format>,
    pub depth_format: vk::Format,
    pub samples: vk::SampleCountFlags,
    /// Bit i set: render view i (multiview). 0 for a plain (mono) pass.
    pub view_mask: u32,
    /// Premultiplied-free "over" alpha blending (ghosts, friction cones).
    pub blend: bool,
    pub depth_test: bool,
    pub depth_write: bool,
    /// Constant and slope depth bias (shadow maps).
    pub depth_bias: Option<(f32, f32)>,
    /// BACK for closed, outward-wound (counter-clockwise seen from outside) meshes; NONE
    /// for meshes whose winding is not known (imported skins, flipped overlay primitives).
    pub cull: vk::CullModeFlags,
}

pub struct Pipeline {
    shared: Arc<Shared>,
    pub(crate) pipeline: vk::Pipeline,
}

impl Pipeline {
    pub fn new(ctx: &GpuContext, desc: &PipelineDesc) -> Result<Self, GpuError> {
        let mut stages = vec![
            vk::PipelineShaderStageCreateInfo::default()
                .stage(vk::ShaderStageFlags::VERTEX)
                .module(desc.vertex.0.module)
                .name(desc.vertex.1),
        ];
        if let Some((m, name)) = desc.fragment {
            stages.push(
                vk::PipelineShaderStageCreateInfo::default()
                    .stage(vk::ShaderStageFlags::FRAGMENT)
                    .module(m.module)
                    .name(name),
            );
        }
        let bindings = [vk::VertexInputBindingDescription::default()
            .binding(0)
            .stride(desc.vertex_layout.stride)
            .input_rate(vk::VertexInputRate::VERTEX)];
        let attributes: Vec<_> = desc
            .vertex_layout
            .attributes
            .iter()
            .map(|&(location, format, offset)| {
                vk::VertexInputAttributeDescription::default()
                    .location(location)
                    .binding(0)
                    .format(format)
                    .offset(offset)
            })
            .collect();
        let vertex_input = vk::PipelineVertexInputStateCreateInfo::default()
            .vertex_binding_descriptions(&bindings)
            .vertex_attribute_descriptions(&attributes);
        let assembly = vk::PipelineInputAssemblyStateCreateInfo::default()
            .topology(vk::PrimitiveTopology::TRIANGLE_LIST);
        let viewport = vk::PipelineViewportStateCreateInfo::default()
            .viewport_count(1)
            .scissor_count(1);
        let mut raster = vk::PipelineRasterizationStateCreateInfo::default()
            .polygon_mode(vk::PolygonMode::FILL)
            .cull_mode(desc.cull)
            .front_face(vk::FrontFace::COUNTER_CLOCKWISE)
            .line_width(1.0);
        if let Some((constant, slope)) = desc.depth_bias {
            raster = raster
                .depth_bias_enable(true)
                .depth_bias_constant_factor(constant)
                .depth_bias_slope_factor(slope);
        }
        let multisample =
            vk::PipelineMultisampleStateCreateInfo::default().rasterization_samples(desc.samples);
        let depth = vk::PipelineDepthStencilStateCreateInfo::default()
            .depth_test_enable(desc.depth_test)
            .depth_write_enable(desc.depth_write)
            .depth_compare_op(vk::CompareOp::LESS_OR_EQUAL);
        let attachment = [if desc.blend {
            vk::PipelineColorBlendAttachmentState::default()
                .blend_enable(true)
                .src_color_blend_factor(vk::BlendFactor::SRC_ALPHA)
                .dst_color_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
                .color_blend_op(vk::BlendOp::ADD)
                .src_alpha_blend_factor(vk::BlendFactor::ONE)
                .dst_alpha_blend_factor(vk::BlendFactor::ONE_MINUS_SRC_ALPHA)
                .alpha_blend_op(vk::BlendOp::ADD)
                .color_write_mask(vk::ColorComponentFlags::RGBA)
        } else {
            vk::PipelineColorBlendAttachmentState::default()
                .color_write_mask(vk::ColorComponentFlags::RGBA)
        }];
        let blend = vk::PipelineColorBlendStateCreateInfo::default().attachments(
            if desc.colour_format.is_some() {
                &attachment[..]
            } else {
                &[]
            },
        );
        let dynamic_states = [vk::DynamicState::VIEWPORT, vk::DynamicState::SCISSOR];
        let dynamic = vk::PipelineDynamicStateCreateInfo::default().dynamic_states(&dynamic_states);
        let colour_formats: Vec<vk::Format> = desc.colour_format.into_iter().collect();
        let mut rendering = vk::PipelineRenderingCreateInfo::default()
            .view_mask(desc.view_mask)
            .color_attachment_formats(&colour_formats)
            .depth_attachment_format(desc.depth_format);
        let info = [vk::GraphicsPipelineCreateInfo::default()
            .stages(&stages)
            .vertex_input_state(&vertex_input)
            .input_assembly_state(&assembly)
            .viewport_state(&viewport)
            .rasterization_state(&raster)
            .multisample_state(&multisample)
            .depth_stencil_state(&depth)
            .color_blend_state(&blend)
            .dynamic_state(&dynamic)
            .layout(desc.layout.layout)
            .push_next(&mut rendering)];
        // SAFETY: all referenced state lives across the call; shaders and layout are valid.
        let pipeline = unsafe {
            ctx.shared
                .device
                .create_graphics_pipelines(ctx.shared.pipeline_cache, &info, None)
        }
        .map_err(|(_, e)| GpuError::Vk {
            call: "vkCreateGraphicsPipelines",
            result: e,
        })?[0];
        Ok(Self {
            shared: ctx.shared.clone(),
            pipeline,
        })
    }

    pub fn handle(&self) -> vk::Pipeline {
        self.pipeline
    }
}

impl Drop for Pipeline {
    fn drop(&mut self) {
        // SAFETY: no pending command buffer uses the pipeline (users wait first).
        unsafe { self.shared.device.destroy_pipeline(self.pipeline, None) };
    }
}
