//! Shadow map pass: depth of the scene and the skinned hand from the key light, rendered
//! once per frame (mono, the light has one view) and sampled with hardware PCF by the lit
//! passes. A square D32 map over the light's shadow region; depth bias against acne.

use super::frame::FrameDesc;
use super::mesh::{SKIN_VERTEX_BYTES, VERTEX_BYTES};
use super::renderer::DrawContext;
use super::uniforms::{DrawPush, MAX_JOINTS};
use crate::gpu::image::{Image, ImageDesc};
use crate::gpu::pipeline::PipelineLayout;
use crate::gpu::recorder::{DepthAttachment, Recorder};
use crate::gpu::shader::ShaderModule;
use crate::gpu::{GpuContext, GpuError, Pipeline, PipelineDesc, VertexLayout, vk};

pub const SHADOW_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

pub struct ShadowPass {
    pub map: Image,
    rigid: Pipeline,
    skinned: Pipeline,
}

impl ShadowPass {
    pub fn new(ctx: &GpuContext, layout: &PipelineLayout, size: u32) -> Result<Self, GpuError> {
        let map = Image::new(
            ctx,
            "shadow map",
            ImageDesc {
                format: SHADOW_FORMAT,
                extent: vk::Extent2D {
                    width: size,
                    height: size,
                },
                layers: 1,
                samples: vk::SampleCountFlags::TYPE_1,
                usage: vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT | vk::ImageUsageFlags::SAMPLED,
            },
        )?;
        let shader = ShaderModule::embedded(ctx, "shadow")?;
        let rigid_layout = VertexLayout {
            stride: VERTEX_BYTES,
            attributes: vec![(0, vk::Format::R32G32B32_SFLOAT, 0)],
        };
        let skin_layout = VertexLayout {
            stride: SKIN_VERTEX_BYTES,
            attributes: vec![
                (0, vk::Format::R32G32B32_SFLOAT, 0),
                (2, vk::Format::R16G16B16A16_UINT, 24),
                (3, vk::Format::R32G32B32A32_SFLOAT, 32),
            ],
        };
        let make = |entry: &std::ffi::CStr, vl: &VertexLayout| {
            Pipeline::new(
                ctx,
                &PipelineDesc {
                    vertex: (&shader, entry),
                    fragment: None,
                    vertex_layout: vl,
                    layout,
                    colour_format: None,
                    depth_format: SHADOW_FORMAT,
                    samples: vk::SampleCountFlags::TYPE_1,
                    view_mask: 0,
                    blend: false,
                    depth_test: true,
                    depth_write: true,
                    depth_bias: Some((1.25, 1.75)),
                    cull: vk::CullModeFlags::NONE,
                },
            )
        };
        Ok(Self {
            rigid: make(c"vs_static", &rigid_layout)?,
            skinned: make(c"vs_skinned", &skin_layout)?,
            map,
        })
    }

    /// Renders the map and leaves it in SHADER_READ_ONLY_OPTIMAL for the lit passes.
    pub(crate) fn record(&self, rec: &mut Recorder, dc: &DrawContext, frame: &FrameDesc) {
        use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
        let depth = vk::ImageAspectFlags::DEPTH;
        let tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
        rec.transition(
            self.map.handle(),
            depth,
            1,
            (L::UNDEFINED, S::FRAGMENT_SHADER, A::NONE),
            (
                L::DEPTH_ATTACHMENT_OPTIMAL,
                tests,
                A::DEPTH_STENCIL_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_READ,
            ),
        );
        rec.begin_rendering(
            self.map.desc.extent,
            0,
            None,
            DepthAttachment {
                view: self.map.view(),
                store: true,
                resolve: None,
            },
        );
        if frame.shadows {
            rec.bind_pipeline(&self.rigid);
            rec.bind_sets(dc.layout, 0, &[dc.frame_set]);
            for o in frame.objects.iter().filter(|o| o.casts_shadow) {
                let mesh = &dc.meshes[o.mesh.0];
                let push = DrawPush {
                    model: o.model,
                    base_colour: [1.0; 4],
                    metallic: 0.0,
                    roughness: 1.0,
                    tint: 0.0,
                    joint_base: 0,
                };
                rec.push_constants(dc.layout, &push.bytes());
                mesh.draw(rec);
            }
            if let Some(skin) = dc.skin {
                let mut bound = false;
                // Opaque hands only: a translucent ghost casts no shadow.
                for (k, hand) in frame.hands().enumerate() {
                    if hand.translucent() {
                        continue;
                    }
                    if !bound {
                        rec.bind_pipeline(&self.skinned);
                        bound = true;
                    }
                    let push = DrawPush {
                        model: glam::Mat4::IDENTITY,
                        base_colour: [1.0; 4],
                        metallic: 0.0,
                        roughness: 1.0,
                        tint: 0.0,
                        joint_base: (k * MAX_JOINTS) as u32,
                    };
                    rec.push_constants(dc.layout, &push.bytes());
                    skin.draw(rec);
                }
            }
        }
        rec.end_rendering();
        rec.transition(
            self.map.handle(),
            depth,
            1,
            (
                L::DEPTH_ATTACHMENT_OPTIMAL,
                tests,
                A::DEPTH_STENCIL_ATTACHMENT_WRITE,
            ),
            (
                L::SHADER_READ_ONLY_OPTIMAL,
                S::FRAGMENT_SHADER,
                A::SHADER_SAMPLED_READ,
            ),
        );
    }
}
