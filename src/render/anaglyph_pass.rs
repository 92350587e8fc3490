//! Red–cyan anaglyph: the stereo pair (a 2-layer image from the multiview pass) composited
//! into one mono image, red from the left eye and green + blue from the right, for viewing
//! the stereo hand with cheap glasses on an ordinary screen.

use crate::gpu::descriptors::{Pool, SetLayout, Write, update};
use crate::gpu::image::Sampler;
use crate::gpu::pipeline::{PipelineLayout, VertexLayout};
use crate::gpu::recorder::Recorder;
use crate::gpu::shader::ShaderModule;
use crate::gpu::{GpuContext, GpuError, Pipeline, PipelineDesc, RenderTarget, vk};

pub struct AnaglyphPass {
    pipeline: Pipeline,
    layout: PipelineLayout,
    set: vk::DescriptorSet,
    bound: vk::ImageView,
    sampler: Sampler,
    _pool: Pool,
    _set_layout: SetLayout,
    _unused: SetLayout,
    format: vk::Format,
}

impl AnaglyphPass {
    /// A pass writing `format` (the window's swapchain format).
    pub fn new(ctx: &GpuContext, format: vk::Format) -> Result<Self, GpuError> {
        let module = ShaderModule::embedded(ctx, "anaglyph")?;
        let frag = vk::ShaderStageFlags::FRAGMENT;
        let set_layout = SetLayout::new(
            ctx,
            &[
                (0, vk::DescriptorType::SAMPLED_IMAGE, frag),
                (1, vk::DescriptorType::SAMPLER, frag),
            ],
        )?;
        // Sets 0 and 1 are the renderer's (frame, material); the shader only uses set 2.
        let unused = SetLayout::new(ctx, &[])?;
        let layout = PipelineLayout::new(ctx, &[&unused, &unused, &set_layout])?;
        let pipeline = Pipeline::new(
            ctx,
            &PipelineDesc {
                vertex: (&module, c"anaglyph_vs"),
                fragment: Some((&module, c"anaglyph_fs")),
                vertex_layout: &VertexLayout {
                    stride: 0,
                    attributes: Vec::new(),
                },
                layout: &layout,
                colour_format: Some(format),
                depth_format: vk::Format::UNDEFINED,
                samples: vk::SampleCountFlags::TYPE_1,
                view_mask: 0,
                blend: false,
                depth_test: false,
                depth_write: false,
                depth_bias: None,
                cull: vk::CullModeFlags::NONE,
            },
        )?;
        let pool = Pool::new(ctx, 1)?;
        let set = pool.allocate(&set_layout)?;
        Ok(Self {
            pipeline,
            layout,
            set,
            bound: vk::ImageView::null(),
            sampler: Sampler::linear(ctx)?,
            _pool: pool,
            _set_layout: set_layout,
            _unused: unused,
            format,
        })
    }

    pub fn format(&self) -> vk::Format {
        self.format
    }

    /// Composites `eyes` (2 layers, SHADER_READ_ONLY_OPTIMAL) into `dst` (any content,
    /// left in COLOR_ATTACHMENT_OPTIMAL). The previous frame using the pass must be done
    /// (one frame in flight), since the descriptor set is rewritten when `eyes` changes.
    pub fn record(
        &mut self,
        ctx: &GpuContext,
        cmd: vk::CommandBuffer,
        eyes: &RenderTarget,
        dst: &RenderTarget,
    ) {
        if self.bound != eyes.view {
            update(
                ctx,
                self.set,
                &[
                    Write::SampledImage(0, eyes.view, vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL),
                    Write::Sampler(1, self.sampler.handle()),
                ],
            );
            self.bound = eyes.view;
        }
        let mut rec = Recorder::new(ctx, cmd);
        use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
        rec.transition(
            dst.image,
            vk::ImageAspectFlags::COLOR,
            1,
            (L::UNDEFINED, S::COLOR_ATTACHMENT_OUTPUT, A::NONE),
            (
                L::COLOR_ATTACHMENT_OPTIMAL,
                S::COLOR_ATTACHMENT_OUTPUT,
                A::COLOR_ATTACHMENT_WRITE,
            ),
        );
        rec.begin_rendering_colour(dst.extent, dst.view);
        rec.bind_pipeline(&self.pipeline);
        rec.bind_sets(&self.layout, 2, &[self.set]);
        rec.draw(3);
        rec.end_rendering();
    }
}
