//! Lit scene pass: the rigid objects with metallic-roughness materials and shadows.

use super::frame::FrameDesc;
use super::mesh::VERTEX_BYTES;
use super::renderer::{DrawContext, MainFormat};
use super::uniforms::DrawPush;
use crate::gpu::pipeline::PipelineLayout;
use crate::gpu::recorder::Recorder;
use crate::gpu::shader::ShaderModule;
use crate::gpu::{GpuContext, GpuError, Pipeline, VertexLayout, vk};

pub fn rigid_layout() -> VertexLayout {
    VertexLayout {
        stride: VERTEX_BYTES,
        attributes: vec![
            (0, vk::Format::R32G32B32_SFLOAT, 0),
            (1, vk::Format::R32G32B32_SFLOAT, 12),
            (2, vk::Format::R32G32_SFLOAT, 24),
        ],
    }
}

pub struct ScenePass {
    pipeline: Pipeline,
}

impl ScenePass {
    pub fn new(
        ctx: &GpuContext,
        layout: &PipelineLayout,
        fmt: &MainFormat,
    ) -> Result<Self, GpuError> {
        let shader = ShaderModule::embedded(ctx, "scene")?;
        let pipeline = fmt.pipeline(
            ctx,
            layout,
            &shader,
            &rigid_layout(),
            false,
            vk::CullModeFlags::BACK,
        )?;
        Ok(Self { pipeline })
    }

    pub(crate) fn record(&self, rec: &mut Recorder, dc: &DrawContext, frame: &FrameDesc) {
        if frame.objects.is_empty() {
            return;
        }
        rec.bind_pipeline(&self.pipeline);
        rec.bind_sets(dc.layout, 0, &[dc.frame_set]);
        let mut bound = usize::MAX;
        for o in &frame.objects {
            let t = o.material.texture.0.min(dc.material_sets.len() - 1);
            if t != bound {
                rec.bind_sets(dc.layout, 1, &[dc.material_sets[t]]);
                bound = t;
            }
            let push = DrawPush {
                model: o.model,
                base_colour: o.material.base_colour,
                metallic: o.material.metallic,
                roughness: o.material.roughness,
                tint: 0.0,
                joint_base: 0,
            };
            rec.push_constants(dc.layout, &push.bytes());
            dc.meshes[o.mesh.0].draw(rec);
        }
    }
}
