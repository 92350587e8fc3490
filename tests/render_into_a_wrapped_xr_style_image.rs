//! The renderer draws into an image it does not own, handed over and left in the layout an
//! OpenXR swapchain uses (COLOR_ATTACHMENT_OPTIMAL, 2 layers), through the same
//! `Renderer::record` the offscreen path uses: the pixels equal the offscreen render's and the
//! validation layer stays silent. (A window swapchain image is wrapped the same way with
//! PRESENT_SRC_KHR once the device enables VK_KHR_swapchain.)

mod render_common;
use graspxr::gpu::commands::Frame;
use graspxr::gpu::recorder::Recorder;
use graspxr::gpu::{OffscreenTarget, RenderTarget, vk};
use graspxr::render::{Camera, Layers, Renderer};
use render_common::*;

#[test]
fn a_wrapped_two_layer_image_gets_the_same_pixels_as_the_offscreen_path() {
    let ctx = context("render_wrapped_image");
    let (world, records) = lift_records(6000, 25);
    let (held, _) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let frame = fx.frame(&held, &Layers::all());
    let image = OffscreenTarget::new(&ctx, 96, 64, 2).unwrap();
    let views = Renderer::views_for(&Camera::default(), image.extent(), true);
    let reference = fx.render(&frame, &views, &image);

    // The same image as an XR runtime would hand it over: already in COLOR_ATTACHMENT_OPTIMAL
    // on every frame after the first, and to be released in that layout.
    let xr = RenderTarget {
        initial_layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        final_layout: vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
        ..image.target()
    };
    let mut cmds = Frame::new(&ctx).unwrap();
    for _ in 0..2 {
        fx.renderer.prepare(&frame, &views).unwrap();
        let cmd = cmds.begin().unwrap();
        fx.renderer.record(cmd, &frame, &xr).unwrap();
        // What the test adds to see the result: a copy out, as a compositor would read it.
        let mut rec = Recorder::new(&ctx, cmd);
        rec.transition(
            xr.image,
            vk::ImageAspectFlags::COLOR,
            2,
            (
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
            ),
            (
                vk::ImageLayout::TRANSFER_SRC_OPTIMAL,
                vk::PipelineStageFlags2::COPY,
                vk::AccessFlags2::TRANSFER_READ,
            ),
        );
        image.record_readback(&ctx, cmd);
        cmds.submit(&ctx).unwrap();
        cmds.wait().unwrap();
        let px = image.pixels().unwrap();
        assert_eq!(px.len(), reference.len());
        let differing = px.iter().zip(&reference).filter(|(a, b)| a != b).count();
        assert_eq!(
            differing, 0,
            "{differing} bytes differ from the offscreen render"
        );
    }
    drop(cmds);
    drop(fx);
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
