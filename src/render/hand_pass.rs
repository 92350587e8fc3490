//! GPU-skinned hand: the rig's skinned mesh (procedural or imported glTF skin) deformed in
//! the vertex shader by the joint matrices of the IK'd pose (§4.5), lit like the scene and
//! tinted by the GPR confidence.

use super::frame::FrameDesc;
use super::mesh::SKIN_VERTEX_BYTES;
use super::renderer::{DrawContext, MainFormat};
use super::uniforms::DrawPush;
use crate::gpu::pipeline::PipelineLayout;
use crate::gpu::recorder::Recorder;
use crate::gpu::shader::ShaderModule;
use crate::gpu::{GpuContext, GpuError, Pipeline, PipelineDesc, VertexLayout, vk};

pub fn skinned_layout() -> VertexLayout {
    VertexLayout {
        stride: SKIN_VERTEX_BYTES,
        attributes: vec![
            (0, vk::Format::R32G32B32_SFLOAT, 0),
            (1, vk::Format::R32G32B32_SFLOAT, 12),
            (2, vk::Format::R16G16B16A16_UINT, 24),
            (3, vk::Format::R32G32B32A32_SFLOAT, 32),
        ],
    }
}

pub struct HandPass {
    pipeline: Pipeline,
}

impl HandPass {
    pub fn new(
        ctx: &GpuContext,
        layout: &PipelineLayout,
        fmt: &MainFormat,
    ) -> Result<Self, GpuError> {
        let shader = ShaderModule::embedded(ctx, "hand")?;
        let pipeline = Pipeline::new(
            ctx,
            &PipelineDesc {
                vertex: (&shader, c"vs_main"),
                fragment: Some((&shader, c"fs_main")),
                vertex_layout: &skinned_layout(),
                layout,
                colour_format: Some(fmt.colour),
                depth_format: fmt.depth,
                samples: fmt.samples,
                view_mask: fmt.view_mask,
                blend: false,
                depth_test: true,
                depth_write: true,
                depth_bias: None,
                cull: vk::CullModeFlags::NONE,
            },
        )?;
        Ok(Self { pipeline })
    }

    pub(crate) fn record(&self, rec: &mut Recorder, dc: &DrawContext, frame: &FrameDesc) {
        let (Some(hand), Some(skin)) = (&frame.hand, dc.skin) else {
            return;
        };
        rec.bind_pipeline(&self.pipeline);
        rec.bind_sets(dc.layout, 0, &[dc.frame_set, dc.material_sets[0]]);
        let push = DrawPush {
            model: glam::Mat4::IDENTITY,
            base_colour: hand.material.base_colour,
            metallic: hand.material.metallic,
            roughness: hand.material.roughness,
            tint: hand.tint,
        };
        rec.push_constants(dc.layout, &push.bytes());
        skin.draw(rec);
    }
}
