//! The whole headset-mode life cycle through the real loader: states (polled and logged),
//! swapchains cleared to known colours per layer, projection + depth + quad layers, and
//! the captures holding exactly those colours and the submitted poses.

mod common;

use ash::vk;
use common::*;
use openxr as xr;
use std::ffi::c_void;
use std::path::Path;
use xr::sys;

const SCRIPT: &str = r#"
[display]
width = 64
height = 48
rate_hz = 100.0
pace = "free"

[session]
focus_lost = [[0.05, 0.08]]
exit_request_at = 0.15

[capture]
frames = [2]
"#;

const W: i32 = 64;
const H: i32 = 48;
const VIEW_COLOURS: [[f32; 4]; 2] = [[1.0, 0.2, 0.0, 1.0], [0.0, 0.2, 1.0, 1.0]];
const VIEW_BYTES: [[u8; 4]; 2] = [[255, 51, 0, 255], [0, 51, 255, 255]];
const DEPTHS: [f32; 2] = [0.25, 0.75];

fn chain(
    app: &App,
    format: vk::Format,
    w: u32,
    h: u32,
    layers: u32,
    depth: bool,
) -> (xr::Swapchain<xr::Vulkan>, Vec<vk::Image>) {
    let usage = if depth {
        xr::SwapchainUsageFlags::DEPTH_STENCIL_ATTACHMENT
    } else {
        xr::SwapchainUsageFlags::COLOR_ATTACHMENT
    } | xr::SwapchainUsageFlags::TRANSFER_DST;
    let sc = app
        .session
        .create_swapchain(&xr::SwapchainCreateInfo {
            create_flags: xr::SwapchainCreateFlags::EMPTY,
            usage_flags: usage,
            format: format.as_raw() as u32,
            sample_count: 1,
            width: w,
            height: h,
            face_count: 1,
            array_size: layers,
            mip_count: 1,
        })
        .expect("xrCreateSwapchain");
    let images = sc
        .enumerate_images()
        .unwrap()
        .into_iter()
        .map(vk::Image::from_raw)
        .collect();
    (sc, images)
}

use ash::vk::Handle;

fn sub(sc: &xr::Swapchain<xr::Vulkan>, w: i32, h: i32, layer: u32) -> sys::SwapchainSubImage {
    sys::SwapchainSubImage {
        swapchain: sc.as_raw(),
        image_rect: sys::Rect2Di {
            offset: sys::Offset2Di { x: 0, y: 0 },
            extent: sys::Extent2Di {
                width: w,
                height: h,
            },
        },
        image_array_index: layer,
    }
}

fn read_png(p: &Path) -> (png::OutputInfo, Vec<u8>) {
    let dec = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(p).unwrap_or_else(|e| panic!("{}: {e}", p.display())),
    ));
    let mut r = dec.read_info().unwrap();
    let mut buf = vec![0; r.output_buffer_size().unwrap()];
    let info = r.next_frame(&mut buf).unwrap();
    buf.truncate(info.buffer_size());
    (info, buf)
}

/// Runs the life cycle; returns the states polled and the out dir.
pub fn run_scenario(name: &str) -> (Vec<xr::SessionState>, std::path::PathBuf) {
    let dir = setup(name, Some(SCRIPT));
    let out = dir.join("out");
    let mut app = start(&all_exts());
    let formats = app.session.enumerate_swapchain_formats().unwrap();
    assert_eq!(
        formats[0],
        vk::Format::R8G8B8A8_SRGB.as_raw() as u32,
        "sRGB first"
    );
    let (mut colour, colour_imgs) = chain(
        &app,
        vk::Format::R8G8B8A8_UNORM,
        W as u32,
        H as u32,
        2,
        false,
    );
    let (mut depth, depth_imgs) = chain(&app, vk::Format::D32_SFLOAT, W as u32, H as u32, 2, true);
    let (mut quad, quad_imgs) = chain(&app, vk::Format::B8G8R8A8_SRGB, 32, 16, 1, false);
    let stage = app
        .session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();

    let mut states = Vec::new();
    let mut running = false;
    let mut frames = 0;
    'outer: for _ in 0..400 {
        for s in app.poll_states() {
            states.push(s);
            match s {
                xr::SessionState::READY => {
                    app.session
                        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
                        .unwrap();
                    running = true;
                }
                xr::SessionState::STOPPING => {
                    app.session.end().unwrap();
                    running = false;
                }
                xr::SessionState::EXITING => break 'outer,
                _ => {}
            }
        }
        if !running {
            continue;
        }
        let fs = app.waiter.wait().unwrap();
        app.stream.begin().unwrap();
        let (_, views) = app
            .session
            .locate_views(
                xr::ViewConfigurationType::PRIMARY_STEREO,
                fs.predicted_display_time,
                &stage,
            )
            .unwrap();
        let mut layer_count = 0;
        let (ci, di, qi);
        {
            ci = colour.acquire_image().unwrap();
            colour.wait_image(xr::Duration::INFINITE).unwrap();
            di = depth.acquire_image().unwrap();
            depth.wait_image(xr::Duration::INFINITE).unwrap();
            qi = quad.acquire_image().unwrap();
            quad.wait_image(xr::Duration::INFINITE).unwrap();
            if fs.should_render {
                for l in 0..2 {
                    app.clear(
                        colour_imgs[ci as usize],
                        false,
                        l,
                        VIEW_COLOURS[l as usize],
                        0.0,
                    );
                    app.clear(
                        depth_imgs[di as usize],
                        true,
                        l,
                        [0.0; 4],
                        DEPTHS[l as usize],
                    );
                }
                app.clear(quad_imgs[qi as usize], false, 0, [1.0, 0.0, 0.0, 1.0], 0.0);
                layer_count = 2;
            }
            colour.release_image().unwrap();
            depth.release_image().unwrap();
            quad.release_image().unwrap();
        }
        let depth_infos: Vec<sys::CompositionLayerDepthInfoKHR> = (0..2)
            .map(|i| sys::CompositionLayerDepthInfoKHR {
                ty: sys::CompositionLayerDepthInfoKHR::TYPE,
                next: std::ptr::null(),
                sub_image: sub(&depth, W, H, i),
                min_depth: 0.0,
                max_depth: 1.0,
                near_z: 0.1,
                far_z: 100.0,
            })
            .collect();
        let pviews: Vec<sys::CompositionLayerProjectionView> = (0..2)
            .map(|i| sys::CompositionLayerProjectionView {
                ty: sys::CompositionLayerProjectionView::TYPE,
                next: &depth_infos[i] as *const _ as *const c_void,
                pose: views[i].pose,
                fov: views[i].fov,
                sub_image: sub(&colour, W, H, i as u32),
            })
            .collect();
        let proj = sys::CompositionLayerProjection {
            ty: sys::CompositionLayerProjection::TYPE,
            next: std::ptr::null(),
            layer_flags: xr::CompositionLayerFlags::EMPTY,
            space: stage.as_raw(),
            view_count: 2,
            views: pviews.as_ptr(),
        };
        let q = sys::CompositionLayerQuad {
            ty: sys::CompositionLayerQuad::TYPE,
            next: std::ptr::null(),
            layer_flags: xr::CompositionLayerFlags::EMPTY,
            space: stage.as_raw(),
            eye_visibility: xr::EyeVisibility::BOTH,
            sub_image: sub(&quad, 32, 16, 0),
            pose: xr::Posef {
                orientation: xr::Quaternionf::IDENTITY,
                position: xr::Vector3f {
                    x: 0.0,
                    y: 1.5,
                    z: -1.0,
                },
            },
            size: xr::Extent2Df {
                width: 0.5,
                height: 0.25,
            },
        };
        let layers = [
            &proj as *const _ as *const sys::CompositionLayerBaseHeader,
            &q as *const _ as *const sys::CompositionLayerBaseHeader,
        ];
        let info = sys::FrameEndInfo {
            ty: sys::FrameEndInfo::TYPE,
            next: std::ptr::null(),
            display_time: fs.predicted_display_time,
            environment_blend_mode: xr::EnvironmentBlendMode::OPAQUE,
            layer_count,
            layers: layers.as_ptr(),
        };
        // SAFETY: valid layer structures that outlive the call.
        let r = unsafe { (app.instance.fp().end_frame)(app.session.as_raw(), &info) };
        assert_eq!(r, sys::Result::SUCCESS, "xrEndFrame");
        frames += 1;
    }
    assert!(frames >= 15, "ran {frames} frames");
    drop((colour, depth, quad, stage));
    app.destroy();
    (states, out)
}

fn expected_states() -> Vec<xr::SessionState> {
    use xr::SessionState as S;
    vec![
        S::IDLE,
        S::READY,
        S::SYNCHRONIZED,
        S::VISIBLE,
        S::FOCUSED,
        S::VISIBLE,
        S::FOCUSED,
        S::VISIBLE,
        S::SYNCHRONIZED,
        S::STOPPING,
        S::IDLE,
        S::EXITING,
    ]
}

#[test]
fn life_cycle_states_frames_and_captures() {
    let _g = serial();
    let (states, out) = run_scenario("lifecycle");
    assert_eq!(states, expected_states());
    assert_eq!(
        VK_ERRORS.load(std::sync::atomic::Ordering::SeqCst),
        0,
        "Vulkan validation errors"
    );

    // events.jsonl: the same states in order, frames, and the instance's end.
    let ev = events(&out);
    for e in &ev {
        assert!(e["t_s"].is_number() && e["frame"].is_u64(), "{e}");
    }
    let logged: Vec<&str> = ev
        .iter()
        .filter(|e| e["event"] == "state")
        .map(|e| e["state"].as_str().unwrap())
        .collect();
    assert_eq!(
        logged,
        [
            "IDLE",
            "READY",
            "SYNCHRONIZED",
            "VISIBLE",
            "FOCUSED",
            "VISIBLE",
            "FOCUSED",
            "VISIBLE",
            "SYNCHRONIZED",
            "STOPPING",
            "IDLE",
            "EXITING"
        ]
    );
    let ends: Vec<&serde_json::Value> = ev.iter().filter(|e| e["event"] == "end_frame").collect();
    assert!(ends.len() >= 15);
    assert_eq!(ends[2]["frame"], 2);
    assert_eq!(ends[2]["layers"], serde_json::json!(["projection", "quad"]));
    assert_eq!(ends[2]["depth"], true);
    let t: Vec<i64> = ends
        .iter()
        .map(|e| e["display_time_ns"].as_i64().unwrap())
        .collect();
    assert!(
        t.windows(2).all(|w| w[1] - w[0] >= 10_000_000),
        "display times advance a period per frame"
    );
    assert_eq!(ev.last().unwrap()["event"], "instance_destroyed");

    // Captures of frame 2: exactly the cleared colours, depth as 16-bit grey.
    for (v, want) in VIEW_BYTES.iter().enumerate() {
        let (info, px) = read_png(&out.join(format!("frame-00002-view{v}.png")));
        assert_eq!((info.width, info.height), (W as u32, H as u32));
        assert_eq!(info.color_type, png::ColorType::Rgba);
        assert!(
            px.chunks_exact(4).all(|p| p == want),
            "view {v}: {:?}",
            &px[..4]
        );
        let (dinfo, d) = read_png(&out.join(format!("frame-00002-depth-view{v}.png")));
        assert_eq!(
            (dinfo.color_type, dinfo.bit_depth),
            (png::ColorType::Grayscale, png::BitDepth::Sixteen)
        );
        let want_d = (DEPTHS[v] * 65535.0).round() as u16;
        assert!(
            d.chunks_exact(2)
                .all(|p| u16::from_be_bytes([p[0], p[1]]).abs_diff(want_d) <= 1),
            "depth view {v}"
        );
    }
    let (qinfo, q) = read_png(&out.join("frame-00002-quad0.png"));
    assert_eq!((qinfo.width, qinfo.height), (32, 16));
    assert!(
        q.chunks_exact(4).all(|p| p == [255, 0, 0, 255]),
        "BGRA swizzled to RGBA: {:?}",
        &q[..4]
    );
    assert!(
        !out.join("frame-00003-view0.png").exists(),
        "only the frames named are captured"
    );

    let doc: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("frame-00002.json")).unwrap())
            .unwrap();
    let proj = &doc["layers"][0];
    assert_eq!(proj["type"], "projection");
    let left = proj["views"][0]["pose"]["position"].as_array().unwrap();
    let right = proj["views"][1]["pose"]["position"].as_array().unwrap();
    let lx = left[0].as_f64().unwrap();
    let rx = right[0].as_f64().unwrap();
    assert!((rx - lx - 0.063).abs() < 1e-4, "ipd: {lx} {rx}");
    assert!((left[1].as_f64().unwrap() - 1.6).abs() < 1e-4, "HMD height");
    assert!(
        (proj["views"][0]["fov"]["angleLeft"].as_f64().unwrap() + std::f64::consts::FRAC_PI_4)
            .abs()
            < 1e-5
    );
    assert_eq!(
        proj["views"][0]["image_rect"]["extent"],
        serde_json::json!([W, H])
    );
    assert_eq!(proj["views"][1]["array_index"], 1);
    assert_eq!(proj["views"][0]["depth"]["farZ"], 100.0);
    let quad = &doc["layers"][1];
    assert_eq!(quad["type"], "quad");
    assert_eq!(quad["size_m"], serde_json::json!([0.5, 0.25]));
    assert_eq!(
        quad["pose"]["position"],
        serde_json::json!([0.0, 1.5, -1.0])
    );
}

/// Run by the parent test below with the core validation layer enabled.
#[test]
#[ignore = "child process of core_validation_layer_reports_nothing"]
fn child_under_core_validation() {
    let _g = serial();
    let (states, _) = run_scenario("corevalidation");
    assert_eq!(states, expected_states());
}

#[test]
fn core_validation_layer_reports_nothing() {
    let _g = serial();
    let _ = runtime_lib();
    let out = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--ignored",
            "--exact",
            "child_under_core_validation",
            "--nocapture",
            "--test-threads=1",
        ])
        .env("XR_ENABLE_API_LAYERS", "XR_APILAYER_LUNARG_core_validation")
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "child failed:\n{text}");
    assert!(text.contains("1 passed"), "child ran nothing:\n{text}");
    assert!(
        !text.contains("VALID_ERROR"),
        "core validation errors:\n{text}"
    );
}
