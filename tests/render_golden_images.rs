//! Golden images of the lift scene mid-grasp (scene, shadows, skinned hand, overlays), in
//! mono and in multiview stereo (side by side), compared with a tolerance. Re-bless after
//! an intended change with `GRASPXR_BLESS=1 cargo test --test render_golden_images` and
//! look at the new PNGs in tests/golden/ before committing them.

mod render_common;
use graspxr::gpu::OffscreenTarget;
use graspxr::render::output::{read_png, side_by_side, write_png};
use graspxr::render::{Camera, Layers, Renderer};
use render_common::*;

/// Mean absolute difference per channel allowed (0–255), and the share of pixels that may
/// differ by more than `BIG` in some channel: room for rasterizer/LLVM changes across
/// Mesa versions, not for a moved object (which changes hundreds of pixels by far more).
const MEAN_TOL: f64 = 1.5;
const BIG: u8 = 40;
const BIG_SHARE: f64 = 0.005;

fn compare(name: &str, w: u32, h: u32, px: &[u8]) {
    let path = manifest().join("tests/golden").join(name);
    if std::env::var("GRASPXR_BLESS").is_ok_and(|v| v == "1") {
        write_png(&path, w, h, px).unwrap();
        eprintln!("blessed {}", path.display());
        return;
    }
    let (gw, gh, golden) = read_png(&path).unwrap_or_else(|e| {
        panic!("{e}: no golden image; create it with GRASPXR_BLESS=1 and check it by eye")
    });
    assert_eq!((gw, gh), (w, h), "{name}: golden size");
    let mut sum = 0u64;
    let mut big = 0usize;
    for (a, b) in px.chunks(4).zip(golden.chunks(4)) {
        let d: Vec<u8> = (0..3).map(|c| a[c].abs_diff(b[c])).collect();
        sum += d.iter().map(|&x| x as u64).sum::<u64>();
        if d.iter().any(|&x| x > BIG) {
            big += 1;
        }
    }
    let n = (w * h) as f64;
    let mean = sum as f64 / (n * 3.0);
    let share = big as f64 / n;
    if mean > MEAN_TOL || share > BIG_SHARE {
        let actual = std::env::temp_dir().join(format!("actual-{name}"));
        let _ = write_png(&actual, w, h, px);
        panic!(
            "{name}: mean difference {mean:.3} (≤ {MEAN_TOL}), {:.3}% pixels off by > {BIG} (≤ {:.1}%); this render: {}",
            share * 100.0,
            BIG_SHARE * 100.0,
            actual.display()
        );
    }
}

#[test]
fn lift_scene_matches_golden_mono_and_stereo() {
    let ctx = context("render_golden");
    let (world, records) = lift_records(6000, 25);
    let (held, _) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let frame = fx.frame(&held, &Layers::all());
    let camera: Camera = "eye=-0.06,0.12,0.17;target=-0.08,0.05,0;fov=45"
        .parse()
        .unwrap();

    let (w, h) = (192, 128);
    let mono = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let views = Renderer::views_for(&camera, mono.extent(), false);
    let px = fx.render(&frame, &views, &mono);
    // Not blank: the frame has the background, the blocks and the hand.
    let distinct: std::collections::HashSet<[u8; 3]> =
        px.chunks(4).map(|p| [p[0], p[1], p[2]]).collect();
    assert!(distinct.len() > 200, "{} distinct colours", distinct.len());
    compare("lift-mono.png", w, h, &px);

    let (sw, sh) = (128, 128);
    let stereo = OffscreenTarget::new(&ctx, sw, sh, 2).unwrap();
    let views = Renderer::views_for(&camera, stereo.extent(), true);
    let px = fx.render(&frame, &views, &stereo);
    let (l, r) = px.split_at(px.len() / 2);
    assert_ne!(l, r, "the two eyes see the same image");
    let mut sbs = Vec::new();
    side_by_side(&px, sw, sh, 2, &mut sbs);
    compare("lift-stereo.png", sw * 2, sh, &sbs);

    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}

/// The headset's place (`render::environment`): the lift scene mid-grasp on the table, the
/// table's legs down to the stage floor, the tiled floor and the room, seen from where a
/// standing animator's eyes are at the default stage placement. Mono: lavapipe's multiview
/// can drop a wedge of the room in the second view (src/render/environment.rs), which a
/// golden image must not bake in.
#[test]
fn headset_place_matches_golden() {
    let ctx = context("render_golden_place");
    let (world, records) = lift_records(6000, 25);
    let (held, _) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    // The stage origin 0.35 m in front of the scene and 0.80 m below its ground, as
    // `calibrate::default_stage_to_world` places it.
    let world_from_stage =
        graspxr::math::Pose::from_translation(glam::DVec3::new(0.0, -0.80, 0.35));
    let mut frame = fx.frame(&held, &Layers::default());
    frame.environment = Some(graspxr::render::Environment::stage(world_from_stage));
    let pose = fx.hand_pose(&held);
    frame.build(&fx.binding, &held, Some(&pose), &Layers::default());
    assert!(
        frame.objects.iter().all(|o| o.casts_shadow),
        "the table top replaces the ground"
    );
    // Eyes 1.45 m above the stage floor at its origin, looking down at the grasp.
    let camera: Camera = "eye=0,0.65,0.35;target=-0.04,0.02,-0.05;fov=80"
        .parse()
        .unwrap();
    let (w, h) = (192, 144);
    let mono = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let views = Renderer::views_for(&camera, mono.extent(), false);
    let px = fx.render(&frame, &views, &mono);
    // No void: every pixel is geometry, none the clear colour.
    let clear = frame.clear_colour;
    let srgb = |c: f32| {
        (if c <= 0.0031308 {
            12.92 * c
        } else {
            1.055 * c.powf(1.0 / 2.4) - 0.055
        } * 255.0)
            .round() as i32
    };
    let bg = [srgb(clear[0]), srgb(clear[1]), srgb(clear[2])];
    let void = px
        .chunks(4)
        .filter(|p| (0..3).all(|c| (p[c] as i32 - bg[c]).abs() <= 2))
        .count();
    if void > 0 {
        let actual = std::env::temp_dir().join("actual-place-mono.png");
        let _ = write_png(&actual, w, h, &px);
        panic!("{void} pixels show the void: {}", actual.display());
    }
    compare("place-mono.png", w, h, &px);
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
