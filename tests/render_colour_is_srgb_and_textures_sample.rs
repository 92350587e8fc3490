//! Colour handling: shading is linear and the sRGB attachment encodes it (linear 0.5 grey is
//! stored as 188, not 128), and a material's base colour texture (sRGB texels) is sampled
//! and multiplied by its factor (glTF metallic-roughness).

mod render_common;
use glam::{Mat4, Vec3};
use graspxr::gpu::OffscreenTarget;
use graspxr::render::frame::{ObjectDraw, OverlayDraw, Primitive};
use graspxr::render::{
    Camera, FrameDesc, Material, MeshData, OverlayKind, Renderer, RendererOptions,
};
use render_common::*;

#[test]
fn linear_grey_is_srgb_encoded_and_a_texture_colours_a_sphere() {
    let ctx = context("render_colour");
    let mut renderer = Renderer::new(&ctx, RendererOptions::default()).unwrap();
    let (w, h) = (64, 64);
    let target = OffscreenTarget::new(&ctx, w, h, 1).unwrap();
    let camera: Camera = "eye=0,0,0.5;target=0,0,0;fov=30".parse().unwrap();
    let views = Renderer::views_for(&camera, target.extent(), false);

    // An unlit overlay sphere of linear 0.5 filling the image centre.
    let mut frame = FrameDesc {
        clear_colour: [0.0, 0.0, 0.0, 1.0],
        ..FrameDesc::default()
    };
    frame.overlays.push(OverlayDraw {
        kind: OverlayKind::Proxy,
        primitive: Primitive::Sphere,
        model: Mat4::from_scale(Vec3::splat(0.1)),
        colour: [0.5, 0.5, 0.5, 1.0],
    });
    renderer.render_offscreen(&frame, &views, &target).unwrap();
    let px = target.pixels().unwrap();
    let centre = ((h / 2 * w + w / 2) * 4) as usize;
    let expected = (255.0 * (1.055 * 0.5f64.powf(1.0 / 2.4) - 0.055)).round() as i32; // 188
    for c in 0..3 {
        assert!(
            (px[centre + c] as i32 - expected).abs() <= 1,
            "channel {c}: {} (sRGB of linear 0.5 is {expected})",
            px[centre + c]
        );
    }
    // The corner keeps the clear colour.
    assert_eq!(&px[..3], &[0, 0, 0]);

    // A lit sphere whose 1×4 texture is red in its top rows, blue in its bottom rows: v
    // runs from the north pole (v = 0, glTF's first texel row) to the south pole.
    let red = [255, 0, 0, 255];
    let blue = [0, 0, 255, 255];
    let texels: Vec<u8> = [red, red, blue, blue].concat();
    let tex = renderer.add_texture(1, 4, &texels).unwrap();
    let sphere = renderer.add_mesh(&MeshData::sphere(32, 16)).unwrap();
    let mut frame = FrameDesc {
        clear_colour: [0.0, 0.0, 0.0, 1.0],
        light: graspxr::render::uniforms::Light {
            direction: Vec3::Z,
            ..Default::default()
        },
        ..FrameDesc::default()
    };
    frame.objects.push(ObjectDraw {
        mesh: sphere,
        model: Mat4::from_scale(Vec3::splat(0.1)),
        material: Material {
            base_colour: [1.0, 1.0, 1.0, 1.0],
            metallic: 0.0,
            roughness: 0.8,
            texture: tex,
        },
        casts_shadow: true,
    });
    renderer.render_offscreen(&frame, &views, &target).unwrap();
    let px = target.pixels().unwrap();
    let (reddish, _, red_y) = blob(px, w, h, 0, |p| p[0] > 60 && p[2] < 20);
    let (bluish, _, blue_y) = blob(px, w, h, 0, |p| p[2] > 60 && p[0] < 20);
    assert!(
        reddish > 100 && bluish > 100,
        "red {reddish}, blue {bluish} pixels"
    );
    assert!(
        red_y < blue_y - 10.0,
        "red at row {red_y}, blue at row {blue_y}"
    );
    drop(renderer);
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
}
