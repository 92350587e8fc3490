//! Every overlay layer can be switched per frame on one renderer (no rebuild), and each one
//! shows up where it should: ghosts, grasper frame axes and friction cones add pixels when
//! switched on, and the GPR confidence tint turns the hand green in proportion.

mod render_common;
use graspxr::gpu::OffscreenTarget;
use graspxr::render::{Camera, Layers, Renderer};
use render_common::*;

fn differing(a: &[u8], b: &[u8]) -> usize {
    a.chunks(4)
        .zip(b.chunks(4))
        .filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > 12))
        .count()
}

/// Mean of g − r over the hand's pixels (those differing from the background, whose colour
/// the top-left corner shows).
fn greenness(px: &[u8]) -> f64 {
    let bg = [px[0], px[1], px[2]];
    let hand: Vec<&[u8]> = px
        .chunks(4)
        .filter(|p| (0..3).any(|c| p[c].abs_diff(bg[c]) > 12))
        .collect();
    assert!(hand.len() > 200, "only {} hand pixels", hand.len());
    hand.iter().map(|p| p[1] as f64 - p[0] as f64).sum::<f64>() / hand.len() as f64
}

#[test]
fn overlay_layers_switch_per_frame_and_the_tint_follows_confidence() {
    let ctx = context("render_overlay_toggles");
    let (world, records) = lift_records(6000, 25);
    let (held, _) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let camera: Camera = "eye=-0.06,0.14,0.2;target=-0.08,0.05,0;fov=45"
        .parse()
        .unwrap();
    let (w, h) = (200, 150);
    let target = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let views = Renderer::views_for(&camera, target.extent(), false);
    let base = Layers::parse("-all,+scene").unwrap();
    let render = |fx: &mut Fixture, r: &graspxr::record::TickRecord, l: &Layers| {
        let f = fx.frame(r, l);
        fx.render(&f, &views, &target)
    };
    let plain = render(&mut fx, &held, &base);
    for (name, on) in [
        ("ghosts", "+ghosts"),
        ("frame", "+frame"),
        ("cones", "+cones"),
        ("proxies", "+proxies"),
        ("arrows", "+arrows"),
    ] {
        let l = Layers::parse(&format!("-all,+scene,{on}")).unwrap();
        let px = render(&mut fx, &held, &l);
        let n = differing(&px, &plain);
        assert!(n >= 10, "{name}: switching it on changed only {n} pixels");
        // And off again: back to the plain frame.
        let again = render(&mut fx, &held, &base);
        assert_eq!(
            differing(&again, &plain),
            0,
            "{name}: switching off left pixels"
        );
    }

    // The tint pulls the hand towards green by the GPR confidence (0 without a model).
    let hand = Layers::parse("-all,+hand,+tint").unwrap();
    let mut confident = held;
    confident.output.confidence = 1.0;
    let mut unsure = held;
    unsure.output.confidence = 0.0;
    let g0 = greenness(&render(&mut fx, &unsure, &hand));
    let g1 = greenness(&render(&mut fx, &confident, &hand));
    assert!(
        g1 > g0 + 20.0,
        "confidence 1: g−r {g1:.1}, confidence 0: {g0:.1}"
    );
    let untinted = Layers::parse("-all,+hand").unwrap();
    let g_off = greenness(&render(&mut fx, &confident, &untinted));
    assert!((g_off - g0).abs() < 1.0, "tint off: {g_off:.1} vs {g0:.1}");
    drop(fx);
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
