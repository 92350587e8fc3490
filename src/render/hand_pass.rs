//! GPU-skinned hand: the rig's skinned mesh (procedural or imported glTF skin) deformed in
//! the vertex shader by the joint matrices of the IK'd pose (§4.5), lit like the scene and
//! tinted by the GPR confidence. Several hands per frame (the ghost reference hand, take B's
//! hands), each skinned by its own block of joint matrices; translucent ones are drawn after
//! all opaque geometry.

use super::frame::FrameDesc;
use super::mesh::SKIN_VERTEX_BYTES;
use super::renderer::{DrawContext, MainFormat};
use super::uniforms::{DrawPush, MAX_JOINTS};
use crate::gpu::pipeline::PipelineLayout;
use crate::gpu::recorder::Recorder;
use crate::gpu::shader::ShaderModule;
use crate::gpu::{GpuContext, GpuError, Pipeline, VertexLayout, vk};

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
    opaque: Pipeline,
    /// Translucent hands (the ghost): alpha-blended, depth-tested, no depth writes, back
    /// faces culled so the far side of a finger does not double the ghost's opacity.
    blended: Pipeline,
}

impl HandPass {
    pub fn new(
        ctx: &GpuContext,
        layout: &PipelineLayout,
        fmt: &MainFormat,
    ) -> Result<Self, GpuError> {
        let shader = ShaderModule::embedded(ctx, "hand")?;
        let make = |blend: bool| {
            let cull = if blend {
                vk::CullModeFlags::BACK
            } else {
                vk::CullModeFlags::NONE
            };
            fmt.pipeline(ctx, layout, &shader, &skinned_layout(), blend, cull)
        };
        Ok(Self {
            opaque: make(false)?,
            blended: make(true)?,
        })
    }

    /// Draws the frame's opaque hands (`translucent` false: with the scene) or its
    /// translucent ones (`translucent` true: after every opaque draw).
    pub(crate) fn record(
        &self,
        rec: &mut Recorder,
        dc: &DrawContext,
        frame: &FrameDesc,
        translucent: bool,
    ) {
        let Some(skin) = dc.skin else {
            return;
        };
        let mut bound = false;
        for (k, hand) in frame.hands().enumerate() {
            if hand.translucent() != translucent {
                continue;
            }
            if !bound {
                rec.bind_pipeline(if translucent {
                    &self.blended
                } else {
                    &self.opaque
                });
                rec.bind_sets(dc.layout, 0, &[dc.frame_set, dc.material_sets[0]]);
                bound = true;
            }
            let [r, g, b, a] = hand.material.base_colour;
            let push = DrawPush {
                model: glam::Mat4::IDENTITY,
                base_colour: [r, g, b, a * hand.alpha.clamp(0.0, 1.0)],
                metallic: hand.material.metallic,
                roughness: hand.material.roughness,
                tint: hand.tint,
                joint_base: (k * MAX_JOINTS) as u32,
            };
            rec.push_constants(dc.layout, &push.bytes());
            skin.draw(rec);
        }
    }
}
