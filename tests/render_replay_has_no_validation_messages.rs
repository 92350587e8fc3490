//! A 300-frame replay render (stereo, every layer, the hand moving through approach, grasp
//! and lift) produces zero validation-layer errors and warnings.

mod render_common;
use graspxr::gpu::OffscreenTarget;
use graspxr::render::{Camera, Layers, Renderer};
use render_common::*;

#[test]
fn replay_of_300_frames_has_zero_validation_messages() {
    let ctx = context("render_replay_validation");
    // 300 frames at 60 fps of take time: 5 s of the lift trial.
    let (world, records) = lift_records(7500, 25);
    assert_eq!(records.len(), 300);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let target = OffscreenTarget::new(&ctx, 64, 48, 2).unwrap();
    let views = Renderer::views_for(&Camera::default(), target.extent(), true);
    let layers = Layers::all();
    let mut contacts = 0;
    for r in &records {
        let frame = fx.frame(r, &layers);
        contacts += usize::from(r.output.fingers_in_contact() > 0);
        fx.renderer
            .render_offscreen(&frame, &views, &target)
            .expect("render");
    }
    assert!(
        contacts > 50,
        "only {contacts} frames with contact: not a grasp"
    );
    drop(fx);
    let v = ctx.validation_counts();
    assert!(v.layer_enabled);
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
