//! The desktop's anaglyph composite: red from the left eye, green and blue from the right,
//! pixel for pixel (±1 for the sRGB decode/encode round trip), with zero validation messages.

mod render_common;
use graspxr::gpu::commands::{Frame, image_barrier};
use graspxr::gpu::{OffscreenTarget, vk};
use graspxr::render::anaglyph_pass::AnaglyphPass;
use graspxr::render::{Camera, Layers, Renderer};
use render_common::*;

#[test]
fn anaglyph_takes_red_from_the_left_eye_and_cyan_from_the_right() {
    let ctx = context("render_anaglyph");
    let (world, records) = lift_records(6000, 25);
    let (held, _) = contact_and_free(&records);
    let mut fx = Fixture::new(ctx.clone(), &world);
    let frame = fx.frame(&held, &Layers::default());
    let camera: Camera = "eye=-0.06,0.12,0.17;target=-0.08,0.05,0;fov=45"
        .parse()
        .unwrap();
    let (w, h) = (128, 96);
    let stereo = OffscreenTarget::new(&ctx, w, h, 2).unwrap();
    let views = Renderer::views_for(&camera, stereo.extent(), true);
    // The pair as the renderer makes it (read back), then the same pair composited.
    let pair = fx.render(&frame, &views, &stereo).to_vec();
    let (left, right) = pair.split_at(pair.len() / 2);
    assert_ne!(left, right);

    let out = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let mut pass = AnaglyphPass::new(&ctx, vk::Format::R8G8B8A8_SRGB).unwrap();
    let mut f = Frame::new(&ctx).unwrap();
    fx.renderer.prepare(&frame, &views).unwrap();
    let cmd = f.begin().unwrap();
    let mut eyes = stereo.target();
    eyes.final_layout = vk::ImageLayout::SHADER_READ_ONLY_OPTIMAL;
    fx.renderer.record(cmd, &frame, &eyes).unwrap();
    let dst = out.target();
    pass.record(&ctx, cmd, &eyes, &dst);
    image_barrier(
        ctx.device(),
        cmd,
        dst.image,
        vk::ImageAspectFlags::COLOR,
        1,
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
    out.record_readback(&ctx, cmd);
    f.submit(&ctx).unwrap();
    f.wait().unwrap();
    let px = out.pixels().unwrap();
    let mut worst = 0u8;
    for ((o, l), r) in px.chunks(4).zip(left.chunks(4)).zip(right.chunks(4)) {
        worst = worst
            .max(o[0].abs_diff(l[0]))
            .max(o[1].abs_diff(r[1]))
            .max(o[2].abs_diff(r[2]));
    }
    assert!(worst <= 1, "largest channel difference {worst}");
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
