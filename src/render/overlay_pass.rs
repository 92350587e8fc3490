//! Overlays: reference fingertip ghosts, proxy spheres, contact force arrows, the grasper
//! frame and friction cones, drawn unlit in fixed colours over the lit scene (depth-tested
//! against it, so a fingertip behind an object stays hidden). Opaque overlays first, then
//! the translucent ones (ghosts, cones) blended without depth writes.

use super::frame::{FrameDesc, Primitive};
use super::renderer::{DrawContext, MainFormat};
use super::scene_pass::rigid_layout;
use super::uniforms::DrawPush;
use crate::gpu::pipeline::PipelineLayout;
use crate::gpu::recorder::Recorder;
use crate::gpu::shader::ShaderModule;
use crate::gpu::{GpuContext, GpuError, Pipeline, vk};

pub struct OverlayPass {
    opaque: Pipeline,
    blended: Pipeline,
}

impl OverlayPass {
    pub fn new(
        ctx: &GpuContext,
        layout: &PipelineLayout,
        fmt: &MainFormat,
    ) -> Result<Self, GpuError> {
        let shader = ShaderModule::embedded(ctx, "overlay")?;
        let make = |blend: bool| {
            fmt.pipeline(
                ctx,
                layout,
                &shader,
                &rigid_layout(),
                blend,
                vk::CullModeFlags::NONE,
            )
        };
        Ok(Self {
            opaque: make(false)?,
            blended: make(true)?,
        })
    }

    /// Draws the opaque overlays (`translucent` false) or the translucent ones.
    pub(crate) fn record(
        &self,
        rec: &mut Recorder,
        dc: &DrawContext,
        frame: &FrameDesc,
        translucent: bool,
    ) {
        let mut bound = false;
        for o in frame
            .overlays
            .iter()
            .filter(|o| (o.colour[3] < 1.0) == translucent)
        {
            if !bound {
                rec.bind_pipeline(if translucent {
                    &self.blended
                } else {
                    &self.opaque
                });
                rec.bind_sets(dc.layout, 0, &[dc.frame_set, dc.material_sets[0]]);
                bound = true;
            }
            let push = DrawPush {
                model: o.model,
                base_colour: o.colour,
                metallic: 0.0,
                roughness: 1.0,
                tint: 0.0,
                joint_base: 0,
            };
            rec.push_constants(dc.layout, &push.bytes());
            let mesh = match o.primitive {
                Primitive::Sphere => dc.primitives[0],
                Primitive::Cylinder => dc.primitives[1],
                Primitive::Cone => dc.primitives[2],
            };
            dc.meshes[mesh.0].draw(rec);
        }
    }
}
