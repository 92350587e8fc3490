//! `graspxr render` (and the frames `graspxr demo` writes): a take replayed through the
//! renderer into numbered PNG frames.
//!
//! This is where snapshot data meets the renderer: the scene's objects become meshes and
//! materials once ([`scene_binding`]); per frame, the take's record plus the IK'd hand
//! pose (§4.5, run here on the consumer as DESIGN §1 says) become a
//! [`FrameDesc`](crate::render::FrameDesc).

use crate::geom::TriMesh;
use crate::gpu::{ContextOptions, GpuContext, OffscreenTarget, ValidationCounts};
use crate::hand::ik::{IkSolver, WristMode};
use crate::hand::rig::HandRig;
use crate::record::TickRecord;
use crate::render::output::{side_by_side, write_png};
use crate::render::{
    Camera, FrameDesc, Layers, Material, MeshData, RenderError, Renderer, RendererOptions,
    SceneBinding, SceneObject,
};
use crate::sim::{GROUND_INDEX, Scene, SceneAssets, World};
use crate::take::format::Take;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `graspxr render`.
#[derive(Clone, Debug)]
pub struct RenderOptions {
    pub out: PathBuf,
    /// Per view (a stereo frame is twice as wide).
    pub width: u32,
    pub height: u32,
    pub stereo: bool,
    pub fps: f64,
    pub camera: Camera,
    pub layers: Layers,
    pub progress: bool,
    /// Stop after this many frames (None: the whole take).
    pub max_frames: Option<usize>,
}

impl Default for RenderOptions {
    fn default() -> Self {
        Self {
            out: PathBuf::from("out/frames"),
            width: 640,
            height: 360,
            stereo: false,
            fps: 30.0,
            camera: Camera::default(),
            layers: Layers::default(),
            progress: false,
            max_frames: None,
        }
    }
}

/// What a render produced.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RenderReport {
    pub frames: usize,
    pub dir: PathBuf,
    pub device: String,
    pub validation: ValidationCounts,
    pub seconds: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum RenderTakeError {
    #[error(transparent)]
    Render(#[from] RenderError),
    #[error(transparent)]
    Gpu(#[from] crate::gpu::GpuError),
    #[error("{path}: {why}")]
    Io { path: String, why: String },
    #[error("the take's hand `{0}` is not a known morphology")]
    Hand(String),
}

impl RenderTakeError {
    /// No Vulkan on this machine: callers that render as an extra (demo) skip with a line.
    pub fn is_unavailable(&self) -> bool {
        match self {
            RenderTakeError::Render(e) => e.is_unavailable(),
            RenderTakeError::Gpu(e) => e.is_unavailable(),
            _ => false,
        }
    }
}

/// Uploads `world`'s meshes and the rig's skin; the binding maps object index → mesh. The
/// proxies are drawn at the pipeline's default radius (a take does not store its own); a
/// live session knows its pipeline's and uses [`bind_scene`].
pub fn scene_binding(
    renderer: &mut Renderer,
    world: &World,
    rig: Option<HandRig>,
) -> Result<SceneBinding, RenderError> {
    let objects = world
        .objects()
        .iter()
        .map(|o| (o.bvh.mesh(), o.colour, o.friction.static_mu));
    let radius = crate::grasp::proxy::ProxyParams::default().radius;
    bind_objects(renderer, objects, radius, rig)
}

/// The renderer's binding of `scene` from its [`SceneAssets`] (built once per scene and
/// shared with the world and the pipeline, so no mesh, BVH or collider is built here):
/// each object's validated mesh uploaded once, its colour and pad friction from the scene,
/// the ground marked, and the proxies drawn at `proxy_radius` (the pipeline's
/// `config().proxy.radius`), plus the rig's skin.
pub fn bind_scene(
    renderer: &mut Renderer,
    scene: &Scene,
    assets: &SceneAssets,
    proxy_radius: f64,
    rig: Option<HandRig>,
) -> Result<SceneBinding, RenderError> {
    if assets.len() != scene.objects.len() {
        return Err(RenderError::Invalid(format!(
            "{}: {} objects, but its scene assets hold {}; build them from this scene",
            scene.source.display(),
            scene.objects.len(),
            assets.len()
        )));
    }
    let objects = scene
        .objects
        .iter()
        .zip(assets.objects())
        .map(|(spec, a)| (a.mesh(), spec.colour, spec.friction.static_mu));
    bind_objects(renderer, objects, proxy_radius, rig)
}

/// Uploads (mesh, scene colour, static pad friction) per object, in index order.
fn bind_objects<'a>(
    renderer: &mut Renderer,
    objects: impl ExactSizeIterator<Item = (&'a TriMesh, [f32; 3], f64)>,
    proxy_radius: f64,
    rig: Option<HandRig>,
) -> Result<SceneBinding, RenderError> {
    let mut bound = Vec::with_capacity(objects.len());
    for (i, (mesh, colour, mu_static)) in objects.enumerate() {
        let mesh = renderer.add_mesh(&MeshData::from_trimesh(mesh))?;
        let material = if colour.iter().all(|c| c.is_finite()) {
            // The ground is the first object; a rougher surface reads as a table top.
            Material::plastic(colour, if i == 0 { 0.85 } else { 0.5 })
        } else {
            Material::palette(i)
        };
        bound.push(SceneObject {
            mesh,
            material,
            mu_static,
            casts_shadow: i != GROUND_INDEX,
            ground: i == GROUND_INDEX,
        });
    }
    if let Some(r) = &rig {
        renderer.set_hand_mesh(&r.mesh)?;
    }
    Ok(SceneBinding {
        objects: bound,
        rig,
        proxy_radius,
        arrow_m_per_n: 0.01,
        light: Default::default(),
    })
}

/// Objects made of one glTF mesh part take that file's material (base colour factor,
/// metallic, roughness, base colour texture) instead of the scene colour: the file's author
/// chose it. A textured object is drawn from the file's own triangles, which carry the
/// texture coordinates the simulation's welded mesh drops.
pub fn apply_gltf_materials(
    renderer: &mut Renderer,
    binding: &mut SceneBinding,
    scene: &crate::sim::Scene,
) {
    use crate::render::material::load_gltf_material;
    for (o, spec) in binding.objects.iter_mut().zip(&scene.objects) {
        let [part] = spec.parts.as_slice() else {
            continue;
        };
        let crate::sim::scene::ShapeSpec::Mesh { path, scale } = &part.shape else {
            continue;
        };
        let is_gltf = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| e.eq_ignore_ascii_case("gltf") || e.eq_ignore_ascii_case("glb"));
        if !is_gltf {
            continue;
        }
        match load_gltf_material(path) {
            Ok(Some(m)) => {
                o.material.base_colour = m.base_colour;
                o.material.metallic = m.metallic;
                o.material.roughness = m.roughness;
                if let Some((w, h, texels)) = &m.texture {
                    let textured = crate::geom::load::read_gltf_textured(path)
                        .map_err(|e| e.to_string())
                        .and_then(|soup| {
                            let mesh = MeshData::from_textured(&soup, *scale, &part.offset);
                            let id = renderer.add_mesh(&mesh).map_err(|e| e.to_string())?;
                            let tex = renderer
                                .add_texture(*w, *h, texels)
                                .map_err(|e| e.to_string())?;
                            Ok((id, tex))
                        });
                    match textured {
                        Ok((mesh, tex)) => {
                            o.mesh = mesh;
                            o.material.texture = tex;
                        }
                        Err(e) => log::warn!("{}: {e}; drawn untextured", path.display()),
                    }
                }
            }
            Ok(None) => {}
            Err(e) => log::warn!("{e}; using the scene colour"),
        }
    }
}

/// The records shown at `fps`: the first record at or after each frame time.
pub fn frame_records(frames: &[TickRecord], fps: f64) -> Vec<&TickRecord> {
    let mut next = frames.first().map_or(0.0, |r| r.time_s);
    frames
        .iter()
        .filter(|r| {
            if r.time_s + 1e-9 >= next {
                next += 1.0 / fps;
                true
            } else {
                false
            }
        })
        .collect()
}

/// Renders `take` (recorded in `world`'s scene) to `opts.out/frame-NNNNN.png`. With the
/// scene, glTF mesh objects get their files' materials ([`apply_gltf_materials`]).
pub fn render_take(
    take: &Take,
    world: &World,
    scene: Option<&crate::sim::Scene>,
    opts: &RenderOptions,
) -> Result<RenderReport, RenderTakeError> {
    let t0 = Instant::now();
    let io = |p: &Path, e: &dyn std::fmt::Display| RenderTakeError::Io {
        path: p.display().to_string(),
        why: e.to_string(),
    };
    if !(opts.fps > 0.0 && opts.fps.is_finite()) {
        return Err(RenderError::Invalid(format!("--fps {} must be positive", opts.fps)).into());
    }
    let hand: crate::grasp::shape::Morphology = take
        .header
        .hand
        .parse()
        .map_err(|_| RenderTakeError::Hand(take.header.hand.clone()))?;
    let ctx = GpuContext::new(&ContextOptions::with_user_cache())?;
    let mut renderer = Renderer::new(&ctx, RendererOptions::default())?;
    let mut binding = scene_binding(&mut renderer, world, Some(HandRig::shipped(hand)))?;
    if let Some(scene) = scene {
        apply_gltf_materials(&mut renderer, &mut binding, scene);
    }
    let layers = if opts.stereo { 2 } else { 1 };
    let target = OffscreenTarget::new(&ctx, opts.width, opts.height, layers)?;
    let views = Renderer::views_for(&opts.camera, target.extent(), opts.stereo);
    std::fs::create_dir_all(&opts.out).map_err(|e| io(&opts.out, &e))?;

    let mut records = frame_records(&take.frames, opts.fps);
    if let Some(m) = opts.max_frames {
        records.truncate(m);
    }
    let bar = if opts.progress {
        indicatif::ProgressBar::new(records.len() as u64).with_style(
            indicatif::ProgressStyle::with_template(
                "render {bar:40} {pos}/{len} frames {elapsed} (eta {eta})",
            )
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
        )
    } else {
        indicatif::ProgressBar::hidden()
    };
    let rig = binding.rig.as_ref().expect("binding has the rig");
    let mut ik = IkSolver::new(rig);
    let mut frame = FrameDesc::default();
    let mut sbs = Vec::new();
    for (i, r) in records.iter().enumerate() {
        let out = &r.output;
        let pose = ik
            .solve(
                rig,
                &out.grasper.pose,
                &out.compliant[..out.n],
                WristMode::Fixed,
            )
            .pose;
        frame.build(&binding, r, Some(&pose), &opts.layers);
        renderer.render_offscreen(&frame, &views, &target)?;
        let px = target.pixels()?;
        let path = opts.out.join(format!("frame-{i:05}.png"));
        if layers == 2 {
            side_by_side(px, opts.width, opts.height, 2, &mut sbs);
            write_png(&path, opts.width * 2, opts.height, &sbs)?;
        } else {
            write_png(&path, opts.width, opts.height, px)?;
        }
        bar.inc(1);
    }
    bar.finish_and_clear();
    drop(renderer);
    Ok(RenderReport {
        frames: records.len(),
        dir: opts.out.clone(),
        device: ctx.info().name.clone(),
        validation: ctx.validation_counts(),
        seconds: t0.elapsed().as_secs_f64(),
    })
}

/// `graspxr demo`'s frames: renders the demo's take into `opts.out` and lists the folder
/// in summary.json's `outputs` as `frames`. With no Vulkan on the machine it prints one
/// line saying so and returns `Ok(None)`: the demo's other outputs stand on their own.
pub fn render_demo_frames(
    report: &mut super::demo::DemoReport,
    scene: &crate::sim::Scene,
    opts: &RenderOptions,
) -> Result<Option<RenderReport>, RenderTakeError> {
    let io = |p: &Path, e: &dyn std::fmt::Display| RenderTakeError::Io {
        path: p.display().to_string(),
        why: e.to_string(),
    };
    let take_path = report
        .summary
        .outputs
        .get("take")
        .map(PathBuf::from)
        .ok_or_else(|| io(&report.summary_path, &"summary lists no take"))?;
    let take = Take::open(&take_path).map_err(|e| io(&take_path, &e))?;
    let world =
        World::with_assets(scene, report.assets.clone()).map_err(|e| io(&scene.source, &e))?;
    let r = match render_take(&take, &world, Some(scene), opts) {
        Ok(r) => r,
        Err(e) if e.is_unavailable() => {
            eprintln!("demo: no frames rendered: {e}");
            return Ok(None);
        }
        Err(e) => return Err(e),
    };
    report
        .summary
        .outputs
        .insert("frames".into(), r.dir.display().to_string());
    let json =
        serde_json::to_string_pretty(&report.summary).map_err(|e| io(&report.summary_path, &e))?;
    std::fs::write(&report.summary_path, json).map_err(|e| io(&report.summary_path, &e))?;
    Ok(Some(r))
}
