//! The hand users see lands on the fingertips: for every shipped hand (the skinned WebXR
//! human hand, the smooth procedural tripod, claw and pinch), posed by the fixed-wrist IK
//! the window, the headset and `graspxr render` use, the GPU-skinned silhouette covers the
//! projection of every compliant fingertip h̃_i (eq 8–9) of the snapshot — in contact and in
//! free motion, in mono and in each eye of a multiview stereo frame — with zero Vulkan
//! validation messages. The pixels are the renderer's; the expected points come from the
//! record and the camera's own projection, so the whole chain (IK, joint matrices, skin,
//! rasterization) is checked against where the simulation says the fingers are.

mod render_common;
use graspxr::gpu::OffscreenTarget;
use graspxr::grasp::shape::Morphology;
use graspxr::hand::HandRig;
use graspxr::render::{Camera, Layers, Renderer};
use render_common::*;

/// A pixel differs from the black background (the hand, lit or in its own shadow).
fn covered(px: &[u8], w: u32, layer: u32, h: u32, x: i32, y: i32) -> bool {
    if x < 0 || y < 0 || x as u32 >= w || y as u32 >= h {
        return false;
    }
    let i = ((layer * w * h + y as u32 * w + x as u32) * 4) as usize;
    px[i..i + 3].iter().any(|&c| c > 12)
}

/// How far (px) from `(x, y)` the nearest covered pixel is, up to `max`.
fn distance_to_hand(
    px: &[u8],
    w: u32,
    h: u32,
    layer: u32,
    x: f32,
    y: f32,
    max: i32,
) -> Option<i32> {
    let (cx, cy) = (x.floor() as i32, y.floor() as i32);
    (0..=max).find(|&r| {
        (-r..=r).any(|dy| {
            (-r..=r).any(|dx| {
                (dx.abs() == r || dy.abs() == r) && covered(px, w, layer, h, cx + dx, cy + dy)
            })
        })
    })
}

#[test]
fn every_shipped_hand_covers_its_fingertips_projections() {
    let ctx = context("render_skinned_hand_covers_the_fingertips");
    let layers = Layers::parse("-all,+hand").unwrap();
    let (w, h) = (240, 180);
    // About 1 px per mm at the hand. The fingertip must be on the hand's pixels (1 px: room
    // for a rasterizer rounding the edge differently), though the fixed wrist leaves the
    // imported hand up to ~3 mm short in free motion (tests/hand_ik.rs): its tip joint sits
    // inside the finger's end.
    const TOLERANCE_PX: i32 = 1;
    let mut checked = 0;
    for m in Morphology::ALL {
        // A single finger cannot lift: it scratches, the task it is for.
        let (world, records) = if m == Morphology::Finger {
            scene_records_with("scratch.toml", m, 6000, 25)
        } else {
            lift_records_with(m, 6000, 25)
        };
        let (held, free) = contact_and_free(&records);
        let mut fx = Fixture::with_rig(ctx.clone(), &world, HandRig::shipped(m));
        for (what, r) in [("held", &held), ("free", &free)] {
            let mut frame = fx.frame(r, &layers);
            frame.clear_colour = [0.0, 0.0, 0.0, 1.0];
            let out = &r.output;
            // Look at the grasp from the animator's side, 0.2 m away, slightly above.
            let c = out.grasper.pose.translation.as_vec3();
            let camera = Camera {
                eye: c + glam::Vec3::new(0.03, 0.08, 0.18),
                target: c,
                ..Camera::default()
            };
            for stereo in [false, true] {
                let target = OffscreenTarget::new(&ctx, w, h, if stereo { 2 } else { 1 }).unwrap();
                let views = Renderer::views_for(&camera, target.extent(), stereo);
                let px = fx.render(&frame, &views, &target);
                for (layer, view) in views.iter().enumerate() {
                    let (n, _, _) =
                        blob(&px, w, h, layer as u32, |p| p[..3].iter().any(|&c| c > 12));
                    assert!(n > 400, "{m} {what}: the hand covers only {n} pixels");
                    for (i, tip) in out.compliant[..out.n].iter().enumerate() {
                        let p = view
                            .project(tip.translation.as_vec3(), w, h)
                            .expect("in front of the camera");
                        let d = distance_to_hand(&px, w, h, layer as u32, p.x, p.y, 12);
                        assert!(
                            d.is_some_and(|d| d <= TOLERANCE_PX),
                            "{m} {what} finger {i} layer {layer} stereo {stereo}: fingertip projects to ({:.1}, {:.1}), nearest hand pixel {d:?} px away",
                            p.x,
                            p.y
                        );
                        checked += 1;
                    }
                }
            }
        }
    }
    // Every finger of every hand × 2 records × 3 views (1 mono + 2 stereo).
    let fingers: usize = Morphology::ALL.iter().map(|m| m.fingers()).sum();
    assert_eq!(checked, fingers * 2 * 3);
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
