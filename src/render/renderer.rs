//! The renderer: owns meshes, textures, per-frame buffers, the shadow map and its own
//! multisampled attachments, and records a frame — shadow pass, then one main pass
//! (scene, hand, overlays) in mono or multiview stereo — into any [`RenderTarget`].
//!
//! One frame in flight: the frame's fence is waited before its uniforms are rewritten.
//! That is what offscreen rendering, tests and the benchmark need; a window or XR loop
//! that wants two frames in flight duplicates the per-frame buffers (noted for issue 5).

use super::environment::{EnvironmentMeshes, EnvironmentPass};
use super::frame::{FrameDesc, MAX_HANDS, MeshId};
use super::hand_pass::HandPass;
use super::material::TextureId;
use super::mesh::{self, MeshData};
use super::overlay_pass::OverlayPass;
use super::scene_pass::ScenePass;
use super::shadow_pass::ShadowPass;
use super::uniforms::{self, FRAME_BYTES, MAX_JOINTS};
use super::{Camera, RenderError, View};
use crate::gpu::commands::Frame;
use crate::gpu::descriptors::{self, Pool, SetLayout, Write};
use crate::gpu::image::{Image, ImageDesc, Sampler, Texture};
use crate::gpu::memory::Location;
use crate::gpu::pipeline::PipelineLayout;
use crate::gpu::recorder::{ColourAttachment, DepthAttachment, Recorder};
use crate::gpu::shader::ShaderModule;
use crate::gpu::{Buffer, GpuContext, OffscreenTarget, RenderTarget, vk};
use crate::gpu::{GpuError, Pipeline, PipelineDesc, VertexLayout};
use crate::hand::SkinnedMesh;
use std::time::{Duration, Instant};

/// A mesh on the GPU.
pub(crate) struct GpuMesh {
    vertices: Buffer,
    indices: Buffer,
    count: u32,
}

impl GpuMesh {
    /// Uploads a rigid mesh (device-local vertex and index buffers).
    pub(crate) fn upload(ctx: &GpuContext, name: &str, mesh: &MeshData) -> Result<Self, GpuError> {
        let vertices = Buffer::with_data(
            ctx,
            name,
            &mesh.vertex_bytes(),
            vk::BufferUsageFlags::VERTEX_BUFFER,
        )?;
        let indices = Buffer::with_data(
            ctx,
            name,
            &mesh::index_bytes(&mesh.indices),
            vk::BufferUsageFlags::INDEX_BUFFER,
        )?;
        Ok(Self {
            vertices,
            indices,
            count: mesh.indices.len() as u32,
        })
    }

    pub(crate) fn draw(&self, rec: &mut Recorder) {
        rec.bind_vertex_buffer(&self.vertices);
        rec.bind_index_buffer(&self.indices);
        rec.draw_indexed(self.count);
    }
}

/// What the passes need while recording.
pub(crate) struct DrawContext<'a> {
    pub layout: &'a PipelineLayout,
    pub frame_set: vk::DescriptorSet,
    pub material_sets: &'a [vk::DescriptorSet],
    pub meshes: &'a [GpuMesh],
    pub skin: Option<&'a GpuMesh>,
    /// Sphere, cylinder, cone.
    pub primitives: [MeshId; 3],
}

/// Formats of the main pass: pipelines are made for them.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MainFormat {
    pub colour: vk::Format,
    pub depth: vk::Format,
    pub samples: vk::SampleCountFlags,
    pub view_mask: u32,
}

impl MainFormat {
    /// A main-pass pipeline for `shader`'s `vs_main`/`fs_main` in this format, depth-tested.
    /// Blended pipelines do not write depth: translucent draws come after every opaque one.
    pub(crate) fn pipeline(
        &self,
        ctx: &GpuContext,
        layout: &PipelineLayout,
        shader: &ShaderModule,
        vertex_layout: &VertexLayout,
        blend: bool,
        cull: vk::CullModeFlags,
    ) -> Result<Pipeline, GpuError> {
        Pipeline::new(
            ctx,
            &PipelineDesc {
                vertex: (shader, c"vs_main"),
                fragment: Some((shader, c"fs_main")),
                vertex_layout,
                layout,
                colour_format: Some(self.colour),
                depth_format: self.depth,
                samples: self.samples,
                view_mask: self.view_mask,
                blend,
                depth_test: true,
                depth_write: !blend,
                depth_bias: None,
                cull,
            },
        )
    }
}

/// Pipelines and multisampled attachments for one target shape.
struct MainPass {
    format: MainFormat,
    extent: vk::Extent2D,
    layers: u32,
    colour: Image,
    depth: Image,
    scene: ScenePass,
    hand: HandPass,
    overlays: OverlayPass,
    environment: EnvironmentPass,
}

#[derive(Clone, Copy, Debug)]
pub struct RendererOptions {
    /// MSAA sample count (4: every Vulkan implementation supports it for colour and depth).
    pub samples: u32,
    pub shadow_map_size: u32,
}

impl Default for RendererOptions {
    fn default() -> Self {
        Self {
            samples: 4,
            shadow_map_size: 1024,
        }
    }
}

/// Times of one offscreen frame.
#[derive(Clone, Copy, Debug, Default)]
pub struct FrameTiming {
    /// Thread CPU time spent recording the command buffer (begin → end).
    pub record_cpu: Duration,
    /// Wall time from submit until the readback fence signalled.
    pub gpu_wall: Duration,
}

pub struct Renderer {
    ctx: GpuContext,
    options: RendererOptions,
    _frame_layout: SetLayout,
    material_layout: SetLayout,
    layout: PipelineLayout,
    pool: Pool,
    frame_set: vk::DescriptorSet,
    textures: Vec<(Texture, vk::DescriptorSet)>,
    material_sets: Vec<vk::DescriptorSet>,
    linear: Sampler,
    _shadow_sampler: Sampler,
    uniforms: Buffer,
    joints: Buffer,
    shadow: ShadowPass,
    meshes: Vec<GpuMesh>,
    primitives: [MeshId; 3],
    skin: Option<GpuMesh>,
    environment: EnvironmentMeshes,
    main: Option<MainPass>,
    frame: Frame,
    scratch: Vec<u8>,
}

const DEPTH_FORMAT: vk::Format = vk::Format::D32_SFLOAT;

impl Renderer {
    /// The scene's depth format; a depth target handed to [`Self::record_with_depth`] must
    /// have it (the resolve does not convert).
    pub const DEPTH_FORMAT: vk::Format = DEPTH_FORMAT;
}
const MAX_TEXTURES: u32 = 64;

impl Renderer {
    pub fn new(ctx: &GpuContext, options: RendererOptions) -> Result<Self, RenderError> {
        use vk::{DescriptorType as D, ShaderStageFlags as S};
        let frame_layout = SetLayout::new(
            ctx,
            &[
                (0, D::UNIFORM_BUFFER, S::VERTEX | S::FRAGMENT),
                (1, D::SAMPLED_IMAGE, S::FRAGMENT),
                (2, D::SAMPLER, S::FRAGMENT),
                (3, D::STORAGE_BUFFER, S::VERTEX),
            ],
        )?;
        let material_layout = SetLayout::new(
            ctx,
            &[
                (0, D::SAMPLED_IMAGE, S::FRAGMENT),
                (1, D::SAMPLER, S::FRAGMENT),
            ],
        )?;
        let layout = PipelineLayout::new(ctx, &[&frame_layout, &material_layout])?;
        let pool = Pool::new(ctx, MAX_TEXTURES + 1)?;
        let frame_set = pool.allocate(&frame_layout)?;
        let linear = Sampler::linear(ctx)?;
        let shadow_sampler = Sampler::shadow(ctx)?;
        let uniforms = Buffer::new(
            ctx,
            "frame uniforms",
            FRAME_BYTES as u64,
            vk::BufferUsageFlags::UNIFORM_BUFFER,
            Location::CpuToGpu,
        )?;
        let mut joints = Buffer::new(
            ctx,
            "joint matrices",
            (MAX_HANDS * MAX_JOINTS * 64) as u64,
            vk::BufferUsageFlags::STORAGE_BUFFER,
            Location::CpuToGpu,
        )?;
        let identity: Vec<u8> = (0..MAX_HANDS * MAX_JOINTS)
            .flat_map(|_| glam::Mat4::IDENTITY.to_cols_array())
            .flat_map(f32::to_le_bytes)
            .collect();
        joints.write(0, &identity)?;
        let shadow = ShadowPass::new(ctx, &layout, options.shadow_map_size.max(16))?;
        descriptors::update(
            ctx,
            frame_set,
            &[
                Write::Buffer(0, D::UNIFORM_BUFFER, uniforms.handle()),
                Write::SampledImage(
                    1,
                    shadow.map.view(),
                    vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                ),
                Write::Sampler(2, shadow_sampler.handle()),
                Write::Buffer(3, D::STORAGE_BUFFER, joints.handle()),
            ],
        );
        let mut r = Self {
            ctx: ctx.clone(),
            options,
            _frame_layout: frame_layout,
            material_layout,
            layout,
            pool,
            frame_set,
            textures: Vec::new(),
            material_sets: Vec::new(),
            linear,
            _shadow_sampler: shadow_sampler,
            uniforms,
            joints,
            shadow,
            meshes: Vec::new(),
            primitives: [MeshId(0); 3],
            skin: None,
            environment: EnvironmentMeshes::new(ctx)?,
            main: None,
            frame: Frame::new(ctx)?,
            scratch: Vec::with_capacity(FRAME_BYTES),
        };
        let white = r.add_texture(1, 1, &[255, 255, 255, 255])?;
        debug_assert_eq!(white, TextureId::WHITE);
        r.primitives = [
            r.add_mesh(&MeshData::sphere(24, 12))?,
            r.add_mesh(&MeshData::cylinder(16))?,
            r.add_mesh(&MeshData::cone(16))?,
        ];
        Ok(r)
    }

    pub fn context(&self) -> &GpuContext {
        &self.ctx
    }

    /// Uploads a rigid mesh.
    pub fn add_mesh(&mut self, mesh: &MeshData) -> Result<MeshId, RenderError> {
        if mesh.indices.is_empty() {
            return Err(RenderError::Invalid("empty mesh".into()));
        }
        self.meshes.push(GpuMesh::upload(&self.ctx, "mesh", mesh)?);
        Ok(MeshId(self.meshes.len() - 1))
    }

    /// Uploads an RGBA8 sRGB base colour texture.
    pub fn add_texture(
        &mut self,
        width: u32,
        height: u32,
        rgba: &[u8],
    ) -> Result<TextureId, RenderError> {
        if self.textures.len() as u32 >= MAX_TEXTURES {
            return Err(RenderError::Invalid(format!(
                "more than {MAX_TEXTURES} textures"
            )));
        }
        let tex = Texture::rgba8(&self.ctx, "base colour", width, height, rgba)?;
        let set = self.pool.allocate(&self.material_layout)?;
        descriptors::update(
            &self.ctx,
            set,
            &[
                Write::SampledImage(
                    0,
                    tex.image.view(),
                    vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL,
                ),
                Write::Sampler(1, self.linear.handle()),
            ],
        );
        self.textures.push((tex, set));
        self.material_sets.push(set);
        Ok(TextureId(self.textures.len() - 1))
    }

    /// Uploads the hand's skinned mesh (replacing a previous one).
    pub fn set_hand_mesh(&mut self, skin: &SkinnedMesh) -> Result<(), RenderError> {
        if skin.inverse_bind.len() > MAX_JOINTS {
            return Err(RenderError::Invalid(format!(
                "the hand has {} joints; the renderer takes at most {MAX_JOINTS}",
                skin.inverse_bind.len()
            )));
        }
        if skin.indices.is_empty() {
            self.skin = None;
            return Ok(());
        }
        self.frame.wait()?;
        let vertices = Buffer::with_data(
            &self.ctx,
            "hand vertices",
            &mesh::skin_vertex_bytes(skin),
            vk::BufferUsageFlags::VERTEX_BUFFER,
        )?;
        let indices = Buffer::with_data(
            &self.ctx,
            "hand indices",
            &mesh::index_bytes(&skin.indices),
            vk::BufferUsageFlags::INDEX_BUFFER,
        )?;
        self.skin = Some(GpuMesh {
            vertices,
            indices,
            count: skin.indices.len() as u32,
        });
        Ok(())
    }

    /// Makes pipelines and attachments for `target` if its shape changed.
    fn ensure_main(&mut self, target: &RenderTarget) -> Result<(), RenderError> {
        if !(1..=2).contains(&target.layers) {
            return Err(RenderError::Invalid(format!(
                "a target has 1 (mono) or 2 (stereo) layers, not {}",
                target.layers
            )));
        }
        let samples = match self.options.samples {
            1 => vk::SampleCountFlags::TYPE_1,
            2 => vk::SampleCountFlags::TYPE_2,
            8 => vk::SampleCountFlags::TYPE_8,
            _ => vk::SampleCountFlags::TYPE_4,
        };
        let format = MainFormat {
            colour: target.format,
            depth: DEPTH_FORMAT,
            samples,
            view_mask: if target.layers == 2 { 0b11 } else { 0 },
        };
        if let Some(m) = &self.main
            && m.format == format
            && m.extent == target.extent
            && m.layers == target.layers
        {
            return Ok(());
        }
        self.frame.wait()?;
        let attachment = |name: &str, format: vk::Format, usage: vk::ImageUsageFlags| {
            Image::new(
                &self.ctx,
                name,
                ImageDesc {
                    format,
                    extent: target.extent,
                    layers: target.layers,
                    samples,
                    usage: usage | vk::ImageUsageFlags::TRANSIENT_ATTACHMENT,
                },
            )
        };
        let colour = attachment(
            "msaa colour",
            target.format,
            vk::ImageUsageFlags::COLOR_ATTACHMENT,
        )?;
        let depth = attachment(
            "msaa depth",
            DEPTH_FORMAT,
            vk::ImageUsageFlags::DEPTH_STENCIL_ATTACHMENT,
        )?;
        let (scene, hand, overlays, environment) = match &mut self.main {
            Some(m) if m.format == format => {
                // Same formats: keep the pipelines, resize the attachments.
                let old = self.main.take().expect("checked");
                (old.scene, old.hand, old.overlays, old.environment)
            }
            _ => (
                ScenePass::new(&self.ctx, &self.layout, &format)?,
                HandPass::new(&self.ctx, &self.layout, &format)?,
                OverlayPass::new(&self.ctx, &self.layout, &format)?,
                EnvironmentPass::new(&self.ctx, &self.layout, &format)?,
            ),
        };
        self.main = Some(MainPass {
            format,
            extent: target.extent,
            layers: target.layers,
            colour,
            depth,
            scene,
            hand,
            overlays,
            environment,
        });
        Ok(())
    }

    /// Writes the frame's uniforms and joint matrices. Waits for the previous frame first,
    /// since its command buffer reads the same buffers.
    pub fn prepare(&mut self, frame: &FrameDesc, views: &[View]) -> Result<(), RenderError> {
        if views.is_empty() || views.len() > 2 {
            return Err(RenderError::Invalid(format!("{} views", views.len())));
        }
        self.frame.wait()?;
        let tint = glam::Vec3::from(super::frame::colours::CONFIDENCE_TINT);
        uniforms::frame_bytes(views, &frame.light, frame.shadows, tint, &mut self.scratch);
        self.uniforms.write(0, &self.scratch)?;
        // Hand k's matrices at k · MAX_JOINTS (what its draw's joint_base says).
        for (k, hand) in frame.hands().enumerate() {
            self.scratch.clear();
            for m in hand.joint_matrices.iter().take(MAX_JOINTS) {
                for x in m.to_cols_array() {
                    self.scratch.extend_from_slice(&x.to_le_bytes());
                }
            }
            self.joints
                .write((k * MAX_JOINTS * 64) as u64, &self.scratch)?;
        }
        Ok(())
    }

    /// Records the whole frame into `cmd`: shadow map, then the main pass into `target`
    /// (resolving MSAA into it), leaving it in `target.final_layout`. Call [`Self::prepare`]
    /// first. Views must number `target.layers`. A caller recording into its own command
    /// buffer (window, XR) must have waited for that buffer's previous submission before
    /// `prepare`, since both read the same uniform buffers.
    pub fn record(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &FrameDesc,
        target: &RenderTarget,
    ) -> Result<(), RenderError> {
        self.record_with_depth(cmd, frame, target, None)
    }

    /// [`Self::record`], also resolving the scene's depth into `depth` (same extent and
    /// layers, format [`Self::DEPTH_FORMAT`], handed over and left in
    /// DEPTH_STENCIL_ATTACHMENT_OPTIMAL): the depth an OpenXR compositor reprojects with.
    pub fn record_with_depth(
        &mut self,
        cmd: vk::CommandBuffer,
        frame: &FrameDesc,
        target: &RenderTarget,
        depth: Option<&RenderTarget>,
    ) -> Result<(), RenderError> {
        if let Some(d) = depth
            && (d.format != DEPTH_FORMAT || d.extent != target.extent || d.layers != target.layers)
        {
            return Err(RenderError::Invalid(format!(
                "depth target {:?} {}x{}x{} does not match {:?} {}x{}x{}",
                d.format,
                d.extent.width,
                d.extent.height,
                d.layers,
                DEPTH_FORMAT,
                target.extent.width,
                target.extent.height,
                target.layers
            )));
        }
        self.ensure_main(target)?;
        let main = self.main.as_ref().expect("ensured");
        let ctx = &self.ctx;
        let mut rec = Recorder::new(ctx, cmd);
        let dc = DrawContext {
            layout: &self.layout,
            frame_set: self.frame_set,
            material_sets: &self.material_sets,
            meshes: &self.meshes,
            skin: self.skin.as_ref(),
            primitives: self.primitives,
        };
        self.shadow.record(&mut rec, &dc, frame);

        use vk::{AccessFlags2 as A, ImageLayout as L, PipelineStageFlags2 as S};
        let colour_aspect = vk::ImageAspectFlags::COLOR;
        let out = S::COLOR_ATTACHMENT_OUTPUT;
        let tests = S::EARLY_FRAGMENT_TESTS | S::LATE_FRAGMENT_TESTS;
        let rw = A::COLOR_ATTACHMENT_WRITE | A::COLOR_ATTACHMENT_READ;
        // Attachments are cleared every frame, so their old contents are discarded.
        rec.transition(
            main.colour.handle(),
            colour_aspect,
            main.layers,
            (L::UNDEFINED, out, A::NONE),
            (L::COLOR_ATTACHMENT_OPTIMAL, out, rw),
        );
        rec.transition(
            main.depth.handle(),
            vk::ImageAspectFlags::DEPTH,
            main.layers,
            (L::UNDEFINED, tests, A::NONE),
            (
                L::DEPTH_ATTACHMENT_OPTIMAL,
                tests,
                A::DEPTH_STENCIL_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_READ,
            ),
        );
        // The target: whatever it held is overwritten by the resolve.
        let (src_stage, src_access) = if target.initial_layout == L::UNDEFINED {
            (out, A::NONE)
        } else {
            (S::ALL_COMMANDS, A::MEMORY_READ | A::MEMORY_WRITE)
        };
        rec.transition(
            target.image,
            colour_aspect,
            target.layers,
            (L::UNDEFINED, src_stage, src_access),
            (L::COLOR_ATTACHMENT_OPTIMAL, out, rw),
        );
        if let Some(d) = depth {
            // Overwritten by the resolve: the old contents are discarded.
            rec.transition(
                d.image,
                vk::ImageAspectFlags::DEPTH,
                d.layers,
                (
                    L::UNDEFINED,
                    S::ALL_COMMANDS,
                    A::MEMORY_READ | A::MEMORY_WRITE,
                ),
                // Resolves run in COLOR_ATTACHMENT_OUTPUT with colour-attachment access, depth
                // ones too (Vulkan spec, "Render pass load/store/resolve").
                (
                    L::DEPTH_STENCIL_ATTACHMENT_OPTIMAL,
                    out | tests,
                    A::COLOR_ATTACHMENT_WRITE | A::DEPTH_STENCIL_ATTACHMENT_WRITE,
                ),
            );
        }
        rec.begin_rendering(
            target.extent,
            main.format.view_mask,
            Some(ColourAttachment {
                view: main.colour.view(),
                resolve: Some(target.view),
                clear: frame.clear_colour,
            }),
            DepthAttachment {
                view: main.depth.view(),
                store: false,
                resolve: depth.map(|d| d.view),
            },
        );
        // Opaque first (scene, hands, overlays, then the environment, so the depth test
        // rejects the room behind them before it is shaded), then the translucent hands
        // (ghost), then the translucent overlays, all blended over the opaque depth without
        // writing it.
        main.scene.record(&mut rec, &dc, frame);
        main.hand.record(&mut rec, &dc, frame, false);
        main.overlays.record(&mut rec, &dc, frame, false);
        if let Some(env) = &frame.environment {
            main.environment
                .record(&mut rec, &dc, &self.environment, env);
        }
        main.hand.record(&mut rec, &dc, frame, true);
        main.overlays.record(&mut rec, &dc, frame, true);
        rec.end_rendering();
        if target.final_layout != L::COLOR_ATTACHMENT_OPTIMAL {
            let (stage, access) = target.final_use();
            rec.transition(
                target.image,
                colour_aspect,
                target.layers,
                (L::COLOR_ATTACHMENT_OPTIMAL, out, A::COLOR_ATTACHMENT_WRITE),
                (target.final_layout, stage, access),
            );
        }
        Ok(())
    }

    /// Renders `frame` into `target` and reads it back; returns when the pixels are on the
    /// host ([`OffscreenTarget::pixels`]).
    pub fn render_offscreen(
        &mut self,
        frame: &FrameDesc,
        views: &[View],
        target: &OffscreenTarget,
    ) -> Result<FrameTiming, RenderError> {
        let t = target.target();
        if views.len() as u32 != t.layers {
            return Err(RenderError::Invalid(format!(
                "{} views for a {}-layer target",
                views.len(),
                t.layers
            )));
        }
        self.prepare(frame, views)?;
        self.ensure_main(&t)?;
        let cpu0 = crate::clock::thread_cpu_seconds();
        let cmd = self.frame.begin()?;
        self.record(cmd, frame, &t)?;
        target.record_readback(&self.ctx, cmd);
        self.frame.end()?;
        let record_cpu = Duration::from_secs_f64(crate::clock::thread_cpu_seconds() - cpu0);
        let wall0 = Instant::now();
        self.frame.submit_recorded(&self.ctx)?;
        self.frame.wait()?;
        Ok(FrameTiming {
            record_cpu,
            gpu_wall: wall0.elapsed(),
        })
    }

    /// Records a frame for `target` into the frame's command buffer and ends it without
    /// submitting: what `bench --render` times as the CPU cost of a frame.
    pub fn record_only(
        &mut self,
        frame: &FrameDesc,
        target: &RenderTarget,
    ) -> Result<Duration, RenderError> {
        self.ensure_main(target)?;
        self.frame.wait()?;
        let cpu0 = crate::clock::thread_cpu_seconds();
        let cmd = self.frame.begin()?;
        self.record(cmd, frame, target)?;
        self.frame.end()?;
        Ok(Duration::from_secs_f64(
            crate::clock::thread_cpu_seconds() - cpu0,
        ))
    }

    /// Mono or stereo views of `camera` for `target`'s aspect.
    pub fn views_for(camera: &Camera, extent: vk::Extent2D, stereo: bool) -> Vec<View> {
        camera.views(extent.width as f32 / extent.height as f32, stereo)
    }
}

impl Drop for Renderer {
    fn drop(&mut self) {
        // Buffers and images drop after this; the GPU must be done with them.
        let _ = self.frame.wait();
    }
}
