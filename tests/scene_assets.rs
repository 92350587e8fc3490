//! A scene's meshes, BVHs and colliders are built once per scene and shared: by every rapier
//! world of it, by the grasp pipeline, and by the renderer's binding (issue 9: the window
//! and the headset used to build a second world only to upload meshes).
//!
//! Builds are counted per thread (`SceneAssets::objects_built_on_this_thread`,
//! `MeshBvh::builds_on_this_thread`), so tests of this binary running in parallel on other
//! threads do not disturb the counts.

use graspxr::app::live::{LiveDevice, LiveOptions, LiveSession};
use graspxr::app::render_take::bind_scene;
use graspxr::geom::MeshBvh;
use graspxr::gpu::{ContextOptions, GpuContext};
use graspxr::grasp::proxy::ProxyParams;
use graspxr::render::{Renderer, RendererOptions};
use graspxr::sim::{Scene, SceneAssets, SimError, World};
use std::path::PathBuf;
use std::sync::Arc;

fn scene_path(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("assets/scenes")
        .join(name)
}

/// (scene objects built, BVHs built) on this thread so far.
fn builds() -> (usize, usize) {
    (
        SceneAssets::objects_built_on_this_thread(),
        MeshBvh::builds_on_this_thread(),
    )
}

#[test]
fn a_live_session_and_its_render_binding_build_each_object_once() {
    let path = scene_path("hammer.toml");
    let objects = Scene::load(&path).expect("hammer scene").objects.len();
    assert!(objects >= 2, "the hammer scene has {objects} objects");
    let dir = std::env::temp_dir().join(format!("graspxr-assets-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let opts = LiveOptions {
        scene: path,
        hand: None,
        device: LiveDevice::Mouse,
        rate_hz: 1000.0,
        takes_dir: dir,
        realtime_priority: false,
        calibration: None,
        workspace_scale: None,
        samples: None,
        study: None,
        self_sampling: true,
    };
    let before = builds();
    let session = LiveSession::start(&opts).expect("live session");
    assert_eq!(
        builds(),
        (before.0 + objects, before.1 + objects),
        "starting a live session builds each object's geometry once"
    );
    // The loop's world (and through it the pipeline) holds the same assets.
    assert!(Arc::strong_count(&session.assets) >= 2);
    assert_eq!(session.assets.len(), objects);
    assert_eq!(session.proxy_radius, ProxyParams::default().radius);

    let ctx = GpuContext::new(&ContextOptions {
        validation: true,
        pipeline_cache_path: None,
        window_display: None,
    })
    .unwrap_or_else(|e| {
        panic!(
            "{e}: this test draws with Vulkan; install it with \
             `apt-get install libvulkan1 mesa-vulkan-drivers vulkan-validationlayers`"
        )
    });
    let mut renderer = Renderer::new(&ctx, RendererOptions::default()).expect("renderer");
    let binding = bind_scene(
        &mut renderer,
        &session.scene,
        &session.assets,
        session.proxy_radius,
        Some(session.rig.clone()),
    )
    .expect("binding");
    assert_eq!(
        builds(),
        (before.0 + objects, before.1 + objects),
        "the render binding reuses the session's geometry"
    );
    assert_eq!(binding.objects.len(), objects);
    assert_eq!(binding.proxy_radius, session.proxy_radius);
    let grounds: Vec<bool> = binding.objects.iter().map(|o| o.ground).collect();
    assert!(grounds[0], "object 0 is the ground");
    assert!(grounds[1..].iter().all(|g| !g), "{grounds:?}");
    assert!(!binding.objects[0].casts_shadow && binding.objects[1].casts_shadow);
    assert_eq!(ctx.validation_counts().errors, 0);
    session.stop().expect("stop");
}

#[test]
fn worlds_built_over_shared_assets_match_a_fresh_world_and_share_its_meshes() {
    let scene = Scene::load(&scene_path("lift-block.toml")).expect("lift scene");
    let n = scene.objects.len();
    let before = builds();
    let assets = SceneAssets::build(&scene).expect("assets");
    assert_eq!(builds(), (before.0 + n, before.1 + n));
    let mut a = World::with_assets(&scene, assets.clone()).expect("world a");
    let mut b = World::with_assets(&scene, assets.clone()).expect("world b");
    assert_eq!(
        builds(),
        (before.0 + n, before.1 + n),
        "worlds reuse the assets"
    );
    for (i, o) in a.objects().iter().enumerate() {
        assert!(Arc::ptr_eq(&o.bvh, &assets.objects()[i].bvh));
        assert!(Arc::ptr_eq(&o.bvh, &b.objects()[i].bvh));
    }
    // Same physics as a world that builds its own geometry, bit for bit: the 100 g block
    // lifted off the ground by 2 N for 0.2 s while the other one rests.
    let mut fresh = World::new(&scene).expect("fresh world");
    assert_eq!(builds(), (before.0 + 2 * n, before.1 + 2 * n));
    let lift = glam::DVec3::new(0.0, 2.0, 0.0);
    for _ in 0..200 {
        for w in [&mut a, &mut b, &mut fresh] {
            let at = w.center_of_mass(1);
            w.apply_load(1, lift, glam::DVec3::ZERO, at);
            w.step(1e-3);
        }
    }
    for i in 0..n {
        assert_eq!(a.pose(i), fresh.pose(i), "object {i}");
        assert_eq!(b.pose(i), fresh.pose(i), "object {i}");
        assert_eq!(
            a.simulated_mass_kg(i),
            fresh.simulated_mass_kg(i),
            "object {i}"
        );
    }
    assert!(
        (a.pose(1).translation - scene.objects[1].pose.translation).length() > 1e-4,
        "the lifted block did not move"
    );
}

#[test]
fn assets_of_another_scene_are_refused_naming_both() {
    let lift = Scene::load(&scene_path("lift-block.toml")).expect("lift scene");
    let hammer = Scene::load(&scene_path("hammer.toml")).expect("hammer scene");
    assert_ne!(lift.objects.len(), hammer.objects.len());
    let assets = SceneAssets::build(&hammer).expect("assets");
    let err = match World::with_assets(&lift, assets) {
        Err(e) => e,
        Ok(_) => panic!("a world was built over another scene's assets"),
    };
    assert!(matches!(err, SimError::AssetsMismatch { .. }), "{err:?}");
    let msg = err.to_string();
    assert!(
        msg.contains("lift-block.toml") && msg.contains("hammer.toml"),
        "{msg}"
    );
}

#[test]
fn a_demo_with_adaptation_and_frames_builds_each_object_once() {
    use graspxr::app::demo::{self, DemoOptions};
    use graspxr::app::render_take::{RenderOptions, render_demo_frames};
    let path = scene_path("lift-block.toml");
    let scene = Scene::load(&path).expect("lift scene");
    let n = scene.objects.len();
    let out = std::env::temp_dir().join(format!("graspxr-assets-demo-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = DemoOptions {
        scene: path,
        hand: Some(graspxr::grasp::shape::Morphology::Pinch),
        // Two trials (the unrecorded one supplies the shaping sample), the summary's objects
        // and the exported animation: all on one build.
        adapt: true,
        samples: None,
        realtime: false,
        out: out.clone(),
        rate_hz: 1000.0,
        haptics: true,
        progress: false,
    };
    let before = builds();
    let mut report = demo::run(&opts).expect("demo");
    assert_eq!(builds(), (before.0 + n, before.1 + n), "demo::run");
    let ropts = RenderOptions {
        out: out.join("frames"),
        max_frames: Some(2),
        ..RenderOptions::default()
    };
    let frames = render_demo_frames(&mut report, &scene, &ropts)
        .expect("frames")
        .expect("Vulkan is installed (libvulkan1 mesa-vulkan-drivers)");
    assert_eq!(frames.frames, 2);
    assert_eq!(
        builds(),
        (before.0 + n, before.1 + n),
        "the demo's frames reuse its geometry"
    );
    let _ = std::fs::remove_dir_all(&out);
}
