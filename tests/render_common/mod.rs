//! Shared by the rendering tests: a Vulkan context with validation (a failure naming the
//! packages to install when this machine has no Vulkan driver), the lift scene's records from an offline trial, and
//! pixel helpers.
#![allow(dead_code)]

use graspxr::app::demo::{DemoOptions, build_trial_for_bench};
use graspxr::app::render_take::scene_binding;
use graspxr::gpu::{ContextOptions, GpuContext, OffscreenTarget};
use graspxr::grasp::shape::Morphology;
use graspxr::hand::ik::{IkSolver, WristMode};
use graspxr::hand::{HandPose, HandRig};
use graspxr::record::TickRecord;
use graspxr::render::{FrameDesc, Layers, Renderer, RendererOptions, SceneBinding, View};
use graspxr::sim::{Scene, World};
use std::path::PathBuf;

pub fn manifest() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// A validating context. The test command installs lavapipe and the validation layer, so a
/// missing driver or layer fails the test with the install line instead of letting it pass
/// without having rendered anything.
pub fn context(test: &str) -> GpuContext {
    match GpuContext::new(&ContextOptions {
        validation: true,
        pipeline_cache_path: None,
        window_display: None,
    }) {
        Ok(ctx) => {
            assert!(
                ctx.validation_enabled(),
                "the Khronos validation layer is not installed: apt-get install vulkan-validationlayers"
            );
            ctx
        }
        Err(e) if e.is_unavailable() => panic!(
            "{test}: no Vulkan driver ({e}); install one: apt-get install libvulkan1 mesa-vulkan-drivers vulkan-validationlayers (scripts/test.sh does)"
        ),
        Err(e) => panic!("{test}: {e}"),
    }
}

/// The lift scene's records: an offline trial at 1500 Hz, one record every `every` ticks,
/// until `ticks`, with the scene's default hand.
pub fn lift_records(ticks: usize, every: usize) -> (World, Vec<TickRecord>) {
    let path = manifest().join("assets/scenes/lift-block.toml");
    let scene = Scene::load(&path).expect("lift scene");
    lift_records_with(scene.default_hand(), ticks, every)
}

/// [`lift_records`] with `hand`.
pub fn lift_records_with(hand: Morphology, ticks: usize, every: usize) -> (World, Vec<TickRecord>) {
    scene_records_with("lift-block.toml", hand, ticks, every)
}

/// [`lift_records_with`] on another shipped scene (`assets/scenes/<file>`), e.g. the
/// one-finger hand's scratch.
pub fn scene_records_with(
    file: &str,
    hand: Morphology,
    ticks: usize,
    every: usize,
) -> (World, Vec<TickRecord>) {
    let path = manifest().join("assets/scenes").join(file);
    let scene = Scene::load(&path).expect("lift scene");
    let opts = DemoOptions {
        scene: path,
        hand: Some(hand),
        adapt: false,
        samples: None,
        realtime: false,
        out: std::env::temp_dir(),
        rate_hz: 1500.0,
        haptics: true,
        progress: false,
    };
    let mut tick = build_trial_for_bench(&scene, hand, &opts).expect("trial");
    let mut out = Vec::new();
    for i in 0..ticks {
        let r = *tick.step(1.0 / 1500.0);
        if i % every == 0 {
            out.push(r);
        }
    }
    (World::new(&scene).expect("world"), out)
}

/// The first record where every finger touches, and the last one before any does.
pub fn contact_and_free(records: &[TickRecord]) -> (TickRecord, TickRecord) {
    let full = records
        .iter()
        .position(|r| r.output.fingers_in_contact() == r.output.n)
        .expect("the trial reaches a full grasp");
    let free = records[..full]
        .iter()
        .rposition(|r| r.output.fingers_in_contact() == 0)
        .expect("a record before contact");
    // A few records into the grasp, so the forces have built up.
    let held = (full + 5).min(records.len() - 1);
    (records[held], records[free])
}

pub struct Fixture {
    pub ctx: GpuContext,
    pub renderer: Renderer,
    pub binding: SceneBinding,
    pub ik: Option<IkSolver>,
}

impl Fixture {
    /// The renderer with `world`'s objects and the human hand users see (the skinned WebXR
    /// hand, `HandRig::shipped`).
    pub fn new(ctx: GpuContext, world: &World) -> Self {
        Self::with_rig(ctx, world, HandRig::shipped(Morphology::Human))
    }

    pub fn with_rig(ctx: GpuContext, world: &World, rig: HandRig) -> Self {
        let mut renderer = Renderer::new(&ctx, RendererOptions::default()).expect("renderer");
        let binding = scene_binding(&mut renderer, world, Some(rig)).expect("binding");
        let ik = binding.rig.as_ref().map(IkSolver::new);
        Self {
            ctx,
            renderer,
            binding,
            ik,
        }
    }

    pub fn hand_pose(&mut self, r: &TickRecord) -> HandPose {
        let rig = self.binding.rig.as_ref().unwrap();
        let out = &r.output;
        self.ik
            .as_mut()
            .unwrap()
            .solve(
                rig,
                &out.grasper.pose,
                &out.compliant[..out.n],
                WristMode::Fixed,
            )
            .pose
    }

    pub fn frame(&mut self, r: &TickRecord, layers: &Layers) -> FrameDesc {
        let pose = self.hand_pose(r);
        let mut f = FrameDesc::default();
        f.build(&self.binding, r, Some(&pose), layers);
        f
    }

    /// Renders and returns the pixels of every layer (RGBA8 sRGB, layer after layer).
    pub fn render(
        &mut self,
        frame: &FrameDesc,
        views: &[View],
        target: &OffscreenTarget,
    ) -> Vec<u8> {
        self.renderer
            .render_offscreen(frame, views, target)
            .expect("render");
        target.pixels().expect("pixels").to_vec()
    }
}

/// Pixels of one layer that satisfy `pred`: (count, centroid x, centroid y) with pixel
/// centres at +0.5.
pub fn blob(
    px: &[u8],
    w: u32,
    h: u32,
    layer: u32,
    pred: impl Fn(&[u8]) -> bool,
) -> (usize, f32, f32) {
    let start = (layer * w * h * 4) as usize;
    let (mut n, mut sx, mut sy) = (0usize, 0f64, 0f64);
    for y in 0..h {
        for x in 0..w {
            let i = start + ((y * w + x) * 4) as usize;
            if pred(&px[i..i + 4]) {
                n += 1;
                sx += x as f64 + 0.5;
                sy += y as f64 + 0.5;
            }
        }
    }
    if n == 0 {
        return (0, f32::NAN, f32::NAN);
    }
    (n, (sx / n as f64) as f32, (sy / n as f64) as f32)
}

/// The proxy colour (linear magenta → sRGB 255, 0, 255), with room for MSAA edge blends
/// excluded: only fully covered pixels count.
pub fn is_proxy(p: &[u8]) -> bool {
    p[0] >= 250 && p[1] <= 5 && p[2] >= 250
}

/// The force-arrow colour (linear yellow → sRGB 255, 255, 0).
pub fn is_arrow(p: &[u8]) -> bool {
    p[0] >= 250 && p[1] >= 250 && p[2] <= 5
}

/// Any pixel the arrow colour covers at least partly (MSAA edges blend it with the dark
/// background: red and green rise together, blue stays at the background's).
pub fn touches_arrow(p: &[u8]) -> bool {
    p[0] >= 90 && p[1] >= 90 && p[2] <= 70 && (p[0] as i32 - p[1] as i32).abs() <= 25
}
