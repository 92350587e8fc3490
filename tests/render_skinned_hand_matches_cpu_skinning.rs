//! The GPU-skinned hand covers exactly the image region its pose says: the bounding box of
//! the hand's pixels matches, within 2 px, the box of its vertices skinned on the CPU with
//! the same joint matrices (linear blend skinning, glTF) and projected by the view — for the
//! shipped skinned human hand (the WebXR generic hand built into the binary) posed by IK
//! from a grasp, the procedural human hand's smooth skin, and the left WebXR hand imported
//! from the repository's `assets/hands/`.

mod render_common;
use glam::{Vec2, Vec3, Vec4};
use graspxr::gpu::OffscreenTarget;
use graspxr::hand::HandRig;
use graspxr::render::frame::HandDraw;
use graspxr::render::{Camera, Layers, Renderer, View};
use render_common::*;

fn cpu_box(rig: &HandRig, hand: &HandDraw, view: &View, w: u32, h: u32) -> (Vec2, Vec2) {
    let m = &rig.mesh;
    let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
    for i in 0..m.positions.len() {
        let p = Vec3::from(m.positions[i]).extend(1.0);
        let mut s = Vec4::ZERO;
        for k in 0..4 {
            s += hand.joint_matrices[m.joints[i][k] as usize] * p * m.weights[i][k];
        }
        let q = view
            .project(s.truncate(), w, h)
            .expect("in front of the camera");
        lo = lo.min(q);
        hi = hi.max(q);
    }
    (lo, hi)
}

fn gpu_box(px: &[u8], w: u32, h: u32, clear: [u8; 3]) -> (Vec2, Vec2) {
    let (mut lo, mut hi) = (Vec2::splat(f32::MAX), Vec2::splat(f32::MIN));
    for y in 0..h {
        for x in 0..w {
            let i = ((y * w + x) * 4) as usize;
            if (0..3).any(|c| px[i + c].abs_diff(clear[c]) > 8) {
                lo = lo.min(Vec2::new(x as f32, y as f32));
                hi = hi.max(Vec2::new(x as f32 + 1.0, y as f32 + 1.0));
            }
        }
    }
    (lo, hi)
}

fn check(fx: &mut Fixture, rig: HandRig, record: &graspxr::record::TickRecord, what: &str) {
    fx.renderer.set_hand_mesh(&rig.mesh).unwrap();
    fx.binding.rig = Some(rig.clone());
    fx.ik = Some(graspxr::hand::IkSolver::new(&rig));
    let mut frame = fx.frame(record, &Layers::parse("-all,+hand").unwrap());
    frame.clear_colour = [0.0, 0.0, 0.0, 1.0];
    let hand = frame.hand.clone().expect("hand drawn");
    // Frame the thumb tip from about 0.34 m.
    let centre = rig
        .fingertip_world(&fx.hand_pose(record), 0)
        .translation
        .as_vec3();
    let camera = Camera {
        eye: centre + Vec3::new(0.05, 0.2, 0.34),
        target: centre + Vec3::new(0.0, 0.04, 0.0),
        ..Camera::default()
    };
    let (w, h) = (160, 120);
    let target = OffscreenTarget::new(&fx.ctx, w, h, 1).unwrap();
    let views = Renderer::views_for(&camera, target.extent(), false);
    let px = fx.render(&frame, &views, &target);
    let (glo, ghi) = gpu_box(&px, w, h, [0, 0, 0]);
    let (clo, chi) = cpu_box(&rig, &hand, &views[0], w, h);
    // Only compare edges inside the image (the hand may leave it on one side).
    let mut compared = 0;
    for (g, c, name, lim) in [
        (glo.x, clo.x, "left", w as f32),
        (glo.y, clo.y, "top", h as f32),
        (ghi.x, chi.x, "right", w as f32),
        (ghi.y, chi.y, "bottom", h as f32),
    ] {
        if c < 1.0 || c > lim - 1.0 {
            continue;
        }
        assert!(
            (g - c).abs() <= 2.0,
            "{what}: hand pixels' {name} edge at {g:.1}, CPU-skinned vertices at {c:.1}"
        );
        compared += 1;
    }
    assert!(
        compared >= 3,
        "{what}: only {compared} box edges inside the image"
    );
    eprintln!("{what}: {compared} edges within 2 px; box {clo} – {chi}");
    assert!(
        chi.x - clo.x > 20.0,
        "{what}: the hand is only {:.1} px wide",
        chi.x - clo.x
    );
}

#[test]
fn gpu_skinned_hands_cover_their_cpu_skinned_vertices() {
    let ctx = context("render_skinned_hand");
    let (world, records) = lift_records(6000, 25);
    let (held, _) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let rig = fx.binding.rig.clone().unwrap();
    assert_eq!(
        rig.joints.len(),
        25,
        "the shipped human hand is the WebXR skin"
    );
    check(
        &mut fx,
        rig,
        &held,
        "shipped human hand (generic-hand-right.glb)",
    );
    check(
        &mut fx,
        HandRig::procedural(graspxr::grasp::shape::Morphology::Human),
        &held,
        "procedural human hand",
    );
    let glb = manifest().join("assets/hands/generic-hand-left.glb");
    let rig = HandRig::from_gltf(&glb).expect("import the left WebXR hand");
    check(&mut fx, rig, &held, "generic-hand-left.glb");
    drop(fx);
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
