//! The proxy spheres the renderer draws land within 2 px of where the snapshot's compliant
//! fingertips h̃_i project, in mono and in each eye of a multiview stereo frame: the whole
//! chain from TickRecord through frame description, uniforms, per-view matrices and
//! rasterization is checked against the camera's own projection.

mod render_common;
use graspxr::gpu::OffscreenTarget;
use graspxr::render::{Camera, Layers, OverlayKind, Renderer};
use render_common::*;

#[test]
fn proxy_spheres_land_within_2px_of_the_projected_fingertips() {
    let ctx = context("render_fingertips");
    let (world, records) = lift_records(6000, 25);
    let (held, free) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let layers = Layers::parse("-all,+proxies").unwrap();
    // Looking at the first target (block-100g at x = -0.08 m) from 0.17 m.
    let camera: Camera = "eye=-0.08,0.12,0.15;target=-0.08,0.04,0;fov=45"
        .parse()
        .unwrap();
    let (w, h) = (240, 180);
    let mut checked = 0;
    for stereo in [false, true] {
        let target = OffscreenTarget::new(&ctx, w, h, if stereo { 2 } else { 1 }).unwrap();
        let views = Renderer::views_for(&camera, target.extent(), stereo);
        for r in [&held, &free] {
            let full = fx.frame(r, &layers);
            let proxies: Vec<_> = full
                .overlays
                .iter()
                .filter(|o| o.kind == OverlayKind::Proxy)
                .copied()
                .collect();
            assert_eq!(proxies.len(), r.output.n);
            // One finger at a time, so neighbouring fingertips' discs cannot merge.
            for (i, p) in proxies.iter().enumerate() {
                let mut frame = full.clone();
                frame.overlays = vec![*p];
                let px = fx.render(&frame, &views, &target);
                let tip = r.output.compliant[i].translation.as_vec3();
                for (layer, view) in views.iter().enumerate() {
                    let Some(expected) = view.project(tip, w, h) else {
                        continue;
                    };
                    if expected.x < 8.0
                        || expected.y < 8.0
                        || expected.x > w as f32 - 8.0
                        || expected.y > h as f32 - 8.0
                    {
                        continue;
                    }
                    let (n, cx, cy) = blob(&px, w, h, layer as u32, is_proxy);
                    assert!(n >= 4, "finger {i} layer {layer}: only {n} proxy pixels");
                    let err = ((cx - expected.x).powi(2) + (cy - expected.y).powi(2)).sqrt();
                    assert!(
                        err <= 2.0,
                        "finger {i} layer {layer} stereo {stereo}: drawn at ({cx:.2}, {cy:.2}), snapshot projects to ({:.2}, {:.2}): {err:.2} px",
                        expected.x,
                        expected.y
                    );
                    checked += 1;
                }
            }
        }
    }
    // 5 fingers × 2 records × (1 mono + 2 stereo views), minus any off screen.
    assert!(checked >= 20, "only {checked} fingertips checked");
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
