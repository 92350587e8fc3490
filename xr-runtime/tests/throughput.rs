//! Frames per second with `pace = "free"` at 640×640 per eye, capture off and on.
//! A measurement, not a check: `cargo test -p graspxr-xr-runtime --test throughput -- --ignored --nocapture`.

mod common;

use ash::vk::{self, Handle};
use common::*;
use openxr as xr;
use xr::sys;

fn run(capture_every: u32, frames: u32) -> f64 {
    let script = format!(
        "[display]\nwidth = 640\nheight = 640\npace = \"free\"\n[capture]\nevery = {capture_every}\n"
    );
    setup(&format!("fps{capture_every}"), Some(&script));
    let mut app = start(&all_exts());
    let mut sc = app
        .session
        .create_swapchain(&xr::SwapchainCreateInfo {
            create_flags: xr::SwapchainCreateFlags::EMPTY,
            usage_flags: xr::SwapchainUsageFlags::COLOR_ATTACHMENT
                | xr::SwapchainUsageFlags::TRANSFER_DST,
            format: vk::Format::R8G8B8A8_SRGB.as_raw() as u32,
            sample_count: 1,
            width: 640,
            height: 640,
            face_count: 1,
            array_size: 2,
            mip_count: 1,
        })
        .unwrap();
    let imgs: Vec<vk::Image> = sc
        .enumerate_images()
        .unwrap()
        .into_iter()
        .map(vk::Image::from_raw)
        .collect();
    let stage = app
        .session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();
    for s in app.poll_states() {
        if s == xr::SessionState::READY {
            app.session
                .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
                .unwrap();
        }
    }
    let t0 = std::time::Instant::now();
    for _ in 0..frames {
        app.poll_states();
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
        let i = sc.acquire_image().unwrap();
        sc.wait_image(xr::Duration::INFINITE).unwrap();
        app.clear(imgs[i as usize], false, 0, [0.3, 0.6, 0.9, 1.0], 0.0);
        app.clear(imgs[i as usize], false, 1, [0.9, 0.6, 0.3, 1.0], 0.0);
        sc.release_image().unwrap();
        let pv: Vec<xr::CompositionLayerProjectionView<xr::Vulkan>> = (0..2)
            .map(|k| {
                xr::CompositionLayerProjectionView::new()
                    .pose(views[k].pose)
                    .fov(views[k].fov)
                    .sub_image(
                        xr::SwapchainSubImage::new()
                            .swapchain(&sc)
                            .image_array_index(k as u32)
                            .image_rect(xr::Rect2Di {
                                offset: xr::Offset2Di { x: 0, y: 0 },
                                extent: xr::Extent2Di {
                                    width: 640,
                                    height: 640,
                                },
                            }),
                    )
            })
            .collect();
        let proj = xr::CompositionLayerProjection::new()
            .space(&stage)
            .views(&pv);
        app.stream
            .end(
                fs.predicted_display_time,
                xr::EnvironmentBlendMode::OPAQUE,
                &[&proj],
            )
            .unwrap();
    }
    let fps = frames as f64 / t0.elapsed().as_secs_f64();
    let _ = sys::Result::SUCCESS;
    drop((sc, stage));
    app.destroy();
    fps
}

#[test]
#[ignore = "measurement"]
fn frames_per_second_640() {
    let _g = serial();
    let off = run(0, 120);
    let on = run(1, 30);
    eprintln!(
        "pace=free 640x640x2: capture off {off:.0} frames/s, capture every frame {on:.1} frames/s (validation layer on)"
    );
}
