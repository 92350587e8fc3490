//! Contact force arrows are drawn only for fingers in contact, with a length proportional
//! to the force (eq 10): none before the grasp, some while holding, none when the same
//! forces are shown without contacts, and longer at a larger scale.

mod render_common;
use graspxr::gpu::OffscreenTarget;
use graspxr::render::{Camera, Layers, Renderer};
use render_common::*;

#[test]
fn force_arrows_appear_only_when_in_contact() {
    let ctx = context("render_force_arrows");
    let (world, records) = lift_records(6000, 25);
    let (held, free) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let layers = Layers::parse("-all,+arrows").unwrap();
    // Far enough that arrows at twice the scale stay inside the image.
    let camera: Camera = "eye=-0.08,0.16,0.24;target=-0.08,0.06,0;fov=45"
        .parse()
        .unwrap();
    let (w, h) = (320, 240);
    let target = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let views = Renderer::views_for(&camera, target.extent(), false);
    let count_with =
        |fx: &mut Fixture, r: &graspxr::record::TickRecord, pred: fn(&[u8]) -> bool| {
            let frame = fx.frame(r, &layers);
            let px = fx.render(&frame, &views, &target);
            blob(&px, w, h, 0, pred).0
        };
    let count =
        |fx: &mut Fixture, r: &graspxr::record::TickRecord| count_with(fx, r, touches_arrow);

    assert_eq!(free.output.fingers_in_contact(), 0);
    let none = count(&mut fx, &free);
    assert_eq!(none, 0, "{none} arrow pixels with no finger in contact");

    let forces: Vec<f64> = (0..held.output.n)
        .map(|i| held.output.wrenches[i].force.length())
        .collect();
    assert!(forces.iter().sum::<f64>() > 1.0, "held forces {forces:?} N");
    let some = count(&mut fx, &held);
    assert!(
        some >= 100,
        "only {some} arrow pixels while holding with {forces:?} N"
    );

    // The same wrenches without contacts: no arrows (contact gates them, not force).
    // Fully covered pixels have exactly the arrow colour (linear yellow, sRGB-encoded).
    assert!(
        count_with(&mut fx, &held, is_arrow) > 0,
        "no pixel has the arrow colour"
    );
    let mut detached = held;
    detached.output.contacts = [None; graspxr::grasp::MAX_FINGERS];
    let gated = count(&mut fx, &detached);
    assert_eq!(gated, 0, "{gated} arrow pixels for fingers not in contact");

    // Length ∝ newtons: doubling the metres per newton gives clearly more arrow pixels
    // (the heads keep their size, the shafts grow).
    let covered = some;
    fx.binding.arrow_m_per_n *= 2.0;
    let longer = count_with(&mut fx, &held, touches_arrow);
    assert!(
        longer as f64 > 1.6 * covered as f64,
        "2x scale: {longer} arrow pixels vs {covered}"
    );
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
