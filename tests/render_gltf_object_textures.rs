//! A scene object loaded from a textured glTF is drawn with its base colour texture: the
//! file's own triangles carry the texture coordinates (the simulation's welded mesh does not).

mod render_common;
use graspxr::app::render_take::{apply_gltf_materials, scene_binding};
use graspxr::gpu::OffscreenTarget;
use graspxr::grasp::shape::Morphology;
use graspxr::record::{MAX_OBJECTS, TickRecord};
use graspxr::render::{Camera, FrameDesc, Layers, Renderer, RendererOptions};
use graspxr::sim::{Scene, World};
use render_common::*;

/// A 4 cm cube, each face mapping the whole texture; the texture's left half is red, the
/// right half green (2×1 texels, nearest-looking at this size).
fn write_textured_cube(path: &std::path::Path) {
    let h = 0.02f32;
    let faces: [([f32; 3], [f32; 3], [f32; 3]); 6] = [
        ([0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([0.0, 0.0, -1.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0]),
        ([1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]),
        ([-1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, 1.0, 0.0]),
        ([0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]),
        ([0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]),
    ];
    let (mut pos, mut uv, mut idx) = (Vec::<f32>::new(), Vec::<f32>::new(), Vec::<u16>::new());
    for (n, u, v) in faces {
        let base = (pos.len() / 3) as u16;
        for (su, sv) in [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
            for k in 0..3 {
                pos.push(h * (n[k] + su * u[k] + sv * v[k]));
            }
            uv.extend([(su + 1.0) * 0.5, (1.0 - sv) * 0.5]);
        }
        idx.extend([base, base + 1, base + 2, base, base + 2, base + 3]);
    }
    let mut png_bytes = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut png_bytes, 2, 1);
        enc.set_color(png::ColorType::Rgba);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().unwrap();
        w.write_image_data(&[230, 20, 20, 255, 20, 200, 40, 255])
            .unwrap();
    }
    let mut bin: Vec<u8> = Vec::new();
    let pos_off = bin.len();
    bin.extend(pos.iter().flat_map(|x| x.to_le_bytes()));
    let uv_off = bin.len();
    bin.extend(uv.iter().flat_map(|x| x.to_le_bytes()));
    let idx_off = bin.len();
    bin.extend(idx.iter().flat_map(|x| x.to_le_bytes()));
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let img_off = bin.len();
    bin.extend(&png_bytes);
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let nv = pos.len() / 3;
    let json = format!(
        r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0,"TEXCOORD_0":1}},"indices":2,"material":0}}]}}],
"materials":[{{"pbrMetallicRoughness":{{"baseColorTexture":{{"index":0}},"metallicFactor":0.0,"roughnessFactor":0.8}}}}],
"textures":[{{"source":0,"sampler":0}}],"samplers":[{{"magFilter":9728,"minFilter":9728}}],
"images":[{{"bufferView":3,"mimeType":"image/png"}}],
"buffers":[{{"byteLength":{bl}}}],
"bufferViews":[{{"buffer":0,"byteOffset":{pos_off},"byteLength":{pl}}},{{"buffer":0,"byteOffset":{uv_off},"byteLength":{ul}}},{{"buffer":0,"byteOffset":{idx_off},"byteLength":{il}}},{{"buffer":0,"byteOffset":{img_off},"byteLength":{gl}}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":{nv},"type":"VEC3","min":[-0.02,-0.02,-0.02],"max":[0.02,0.02,0.02]}},{{"bufferView":1,"componentType":5126,"count":{nv},"type":"VEC2"}},{{"bufferView":2,"componentType":5123,"count":{ni},"type":"SCALAR"}}]}}"#,
        bl = bin.len(),
        pl = pos.len() * 4,
        ul = uv.len() * 4,
        il = idx.len() * 2,
        gl = png_bytes.len(),
        ni = idx.len(),
    );
    let mut json = json.into_bytes();
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let total = 12 + 8 + json.len() + 8 + bin.len();
    let mut glb = Vec::new();
    glb.extend(b"glTF");
    glb.extend(2u32.to_le_bytes());
    glb.extend((total as u32).to_le_bytes());
    glb.extend((json.len() as u32).to_le_bytes());
    glb.extend(b"JSON");
    glb.extend(&json);
    glb.extend((bin.len() as u32).to_le_bytes());
    glb.extend(b"BIN\0");
    glb.extend(&bin);
    std::fs::write(path, glb).unwrap();
}

#[test]
fn a_textured_gltf_object_shows_its_texture() {
    let ctx = context("render_gltf_textures");
    let dir = std::env::temp_dir().join(format!("graspxr-gltf-tex-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    write_textured_cube(&dir.join("cube.glb"));
    let scene_path = dir.join("scene.toml");
    std::fs::write(
        &scene_path,
        r#"name = "textured"
hands = ["pinch"]

[[object]]
name = "cube"
body = "fixed"
position = [0.0, 0.02, 0.0]
shape = { type = "mesh", path = "cube.glb" }
colour = [0.2, 0.2, 0.9]

[task]
kind = "scratch"
surface = "cube"
"#,
    )
    .unwrap();
    let scene = Scene::load(&scene_path).unwrap();
    let world = World::new(&scene).unwrap();
    let mut renderer = Renderer::new(&ctx, RendererOptions::default()).unwrap();
    let mut binding = scene_binding(&mut renderer, &world, None).unwrap();
    apply_gltf_materials(&mut renderer, &mut binding, &scene);

    let mut record = TickRecord {
        tick: 0,
        time_s: 0.0,
        phase: 0,
        input: graspxr::grasp::grasper::FingertipInput {
            thumb: glam::DVec3::ZERO,
            index: glam::DVec3::X,
            index_dir: None,
        },
        output: graspxr::grasp::pipeline::PipelineOutput::empty(Morphology::Pinch.default_shape()),
        applied_forces: Default::default(),
        object_count: world.objects().len(),
        objects: [graspxr::math::Pose::IDENTITY; MAX_OBJECTS],
    };
    for i in 0..record.object_count {
        record.objects[i] = world.pose(i);
    }
    let layers = Layers {
        hand: false,
        ghosts: false,
        proxies: false,
        force_arrows: false,
        ..Layers::default()
    };
    let mut frame = FrameDesc::default();
    frame.build(&binding, &record, None, &layers);
    let camera: Camera = "eye=0,0.05,0.12;target=0,0.02,0;fov=40".parse().unwrap();
    let target = OffscreenTarget::new(&ctx, 96, 96, 1).unwrap();
    let views = Renderer::views_for(&camera, target.extent(), false);
    renderer.render_offscreen(&frame, &views, &target).unwrap();
    let px = target.pixels().unwrap();
    let reddish = px
        .chunks(4)
        .filter(|p| p[0] as u32 > 2 * p[1].max(p[2]) as u32 && p[0] > 60)
        .count();
    let greenish = px
        .chunks(4)
        .filter(|p| p[1] as u32 > 2 * p[0].max(p[2]) as u32 && p[1] > 60)
        .count();
    let bluish = px
        .chunks(4)
        .filter(|p| p[2] as u32 > 2 * p[0].max(p[1]) as u32 && p[2] > 60)
        .count();
    println!("red {reddish}, green {greenish}, blue (scene colour) {bluish} pixels");
    assert!(
        reddish > 200 && greenish > 200,
        "red {reddish}, green {greenish}"
    );
    assert_eq!(
        bluish, 0,
        "the scene colour must not show through the texture"
    );
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
    let _ = std::fs::remove_dir_all(&dir);
}
