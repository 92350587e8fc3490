//! A study's report figures in the review panel (issue 11, `run --study-results DIR`): the
//! panel drawn by the real panel renderer (egui-ash-renderer through `panel_gpu`, the path
//! the headset's quad layer takes) into an offscreen image on lavapipe with validation
//! shows a figure's known pixels where the panel says it drew the figure, at the headset's
//! and the desktop's pixel densities; a corrupt figure is a one-line message naming it.

mod render_common;
use egui_kittest::Harness;
use egui_kittest::kittest::{NodeT, Queryable};
use graspxr::app::live::review_plots::load_study_plots;
use graspxr::app::panel_gpu::{QUAD_CLEAR, panel_renderer, record_panel, upload_textures};
use graspxr::gpu::commands::{Frame, create_pool, destroy_pool, image_barrier};
use graspxr::gpu::{GpuContext, OffscreenTarget, vk};
use graspxr::grasp::shape::Morphology;
use graspxr::ui::{StudyView, UiModel, panel};
use std::path::{Path, PathBuf};

const MAGENTA: [u8; 3] = [235, 30, 200];
const GREEN: [u8; 3] = [20, 215, 60];
/// The figure: 1200 × 600, the left two thirds magenta, the right third green.
const FIG: (u32, u32) = (1200, 600);

fn study_dir(name: &str, corrupt: bool) -> PathBuf {
    let d = std::env::temp_dir().join(format!("graspxr-plots-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(d.join("plots")).unwrap();
    let px: Vec<u8> = (0..FIG.0 * FIG.1)
        .flat_map(|k| {
            let c = if k % FIG.0 < FIG.0 * 2 / 3 {
                MAGENTA
            } else {
                GREEN
            };
            [c[0], c[1], c[2], 255]
        })
        .collect();
    graspxr::render::output::write_png(&d.join("plots/blocks.png"), FIG.0, FIG.1, &px).unwrap();
    if corrupt {
        // A PNG signature and a truncated header: what a report interrupted mid-write leaves.
        std::fs::write(
            d.join("plots/broken.png"),
            b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR\0\0",
        )
        .unwrap();
    }
    d
}

fn model(dir: &Path) -> UiModel {
    let mut m = UiModel::new(Morphology::Human, Morphology::Human.default_shape());
    m.study = Some(StudyView::Results {
        title: "Task 4 on hourglass (human)".into(),
        comparisons: vec!["force_balance_cv: adaptive 0.300 vs default 0.480".into()],
        trials: vec!["b1 t1 a1 adaptive hourglass ok force_balance_cv 0.300".into()],
    });
    m.study_plots = load_study_plots(dir);
    m
}

fn near(p: &[u8], c: [u8; 3], tol: u8) -> bool {
    (0..3).all(|k| p[k].abs_diff(c[k]) <= tol)
}

/// Pixels (RGBA8), their width × height, the figure's rectangle (px) and uploaded sizes.
type Rendered = (Vec<u8>, (u32, u32), [f32; 4], Vec<[usize; 2]>);

/// The panel for `model` in a `size_pt` column at `ppp` pixels per point, through the panel
/// renderer into an sRGB offscreen image: its RGBA8 pixels, and the figure's rectangle in
/// pixels (from the panel's own record of where it drew it), and the sizes of the textures
/// the panel uploaded.
fn render_panel(ctx: &GpuContext, model: &mut UiModel, size_pt: (f32, f32), ppp: f32) -> Rendered {
    let (w, h) = (
        (size_pt.0 * ppp).round() as u32,
        (size_pt.1 * ppp).round() as u32,
    );
    let target = OffscreenTarget::new(ctx, w, h, 1).unwrap();
    let mut renderer = panel_renderer(ctx, vk::Format::R8G8B8A8_SRGB).unwrap();
    let pool = create_pool(ctx).unwrap();
    let egui_ctx = egui::Context::default();
    let mut frame = Frame::new(ctx).unwrap();
    let mut to_free = Vec::new();
    let mut pixels = Vec::new();
    let mut uploaded = Vec::new();
    // A few frames, as the window runs them: the first lays out, later ones settle sizes.
    for _ in 0..3 {
        let mut raw = egui::RawInput {
            screen_rect: Some(egui::Rect::from_min_size(
                egui::Pos2::ZERO,
                egui::vec2(size_pt.0, size_pt.1),
            )),
            ..Default::default()
        };
        raw.viewports
            .entry(egui::ViewportId::ROOT)
            .or_default()
            .native_pixels_per_point = Some(ppp);
        let mut output = egui_ctx.run_ui(raw, |root| {
            egui::CentralPanel::default().show(root, |ui| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let _ = panel(ui, model);
                });
            });
        });
        let primitives =
            egui_ctx.tessellate(std::mem::take(&mut output.shapes), output.pixels_per_point);
        frame.wait().unwrap();
        for id in to_free.drain(..) {
            renderer.free_texture(id).unwrap();
        }
        uploaded.extend(
            output
                .textures_delta
                .set
                .values()
                .flat_map(|ds| ds.iter().map(|d| d.image.size())),
        );
        to_free = upload_textures(&mut renderer, ctx, pool, &mut output.textures_delta).unwrap();
        let cmd = frame.begin().unwrap();
        let t = target.target();
        image_barrier(
            ctx.device(),
            cmd,
            t.image,
            vk::ImageAspectFlags::COLOR,
            1,
            (
                vk::ImageLayout::UNDEFINED,
                vk::PipelineStageFlags2::COPY,
                vk::AccessFlags2::TRANSFER_READ,
            ),
            (
                vk::ImageLayout::COLOR_ATTACHMENT_OPTIMAL,
                vk::PipelineStageFlags2::COLOR_ATTACHMENT_OUTPUT,
                vk::AccessFlags2::COLOR_ATTACHMENT_WRITE,
            ),
        );
        record_panel(
            &mut renderer,
            ctx,
            cmd,
            t.view,
            t.extent,
            QUAD_CLEAR,
            output.pixels_per_point,
            &primitives,
        )
        .unwrap();
        image_barrier(
            ctx.device(),
            cmd,
            t.image,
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
        target.record_readback(ctx, cmd);
        frame.submit(ctx).unwrap();
        frame.wait().unwrap();
        pixels = target.pixels().unwrap().to_vec();
    }
    for id in to_free.drain(..) {
        renderer.free_texture(id).unwrap();
    }
    let rect = model
        .widget_rect("study plot")
        .expect("the panel drew a figure")
        .map(|v| v * ppp);
    // The textures the context still holds go with it, then the renderer, then the pool.
    drop(egui_ctx);
    drop(renderer);
    ctx.wait_idle().unwrap();
    destroy_pool(ctx, pool);
    (pixels, (w, h), rect, uploaded)
}

/// Fraction of the pixels in `[x0, x1) × [y0, y1)` near colour `c`.
fn fraction(px: &[u8], w: u32, (x0, y0, x1, y1): (f32, f32, f32, f32), c: [u8; 3]) -> f64 {
    let (x0, y0, x1, y1) = (
        x0.ceil() as u32,
        y0.ceil() as u32,
        x1.floor() as u32,
        y1.floor() as u32,
    );
    assert!(x1 > x0 + 4 && y1 > y0 + 4, "area {x0},{y0}–{x1},{y1}");
    let mut hit = 0usize;
    for y in y0..y1 {
        for x in x0..x1 {
            let i = ((y * w + x) * 4) as usize;
            hit += usize::from(near(&px[i..i + 4], c, 14));
        }
    }
    hit as f64 / ((x1 - x0) * (y1 - y0)) as f64
}

fn check_figure(px: &[u8], (w, h): (u32, u32), r: [f32; 4], what: &str) {
    let [x0, y0, x1, y1] = r;
    assert!(
        x0 >= 0.0 && y0 >= 0.0 && x1 <= w as f32 && y1 <= h as f32,
        "{what}: figure at {r:?} outside the {w}×{h} panel"
    );
    // Drawn as wide as the panel and with the figure's aspect (2:1).
    let (fw, fh) = (x1 - x0, y1 - y0);
    assert!(
        fw > 0.8 * w as f32,
        "{what}: figure {fw} px wide in a {w} px panel"
    );
    assert!((fw / fh - 2.0).abs() < 0.02, "{what}: aspect {}", fw / fh);
    // The left two thirds magenta, the right third green (a 3-pixel margin at the edges
    // and at the boundary for the linear filter).
    let split = x0 + fw * 2.0 / 3.0;
    let m = fraction(px, w, (x0 + 3.0, y0 + 3.0, split - 3.0, y1 - 3.0), MAGENTA);
    let g = fraction(px, w, (split + 3.0, y0 + 3.0, x1 - 3.0, y1 - 3.0), GREEN);
    eprintln!(
        "{what}: figure {fw:.0}×{fh:.0} px at ({x0:.0}, {y0:.0}); magenta {m:.4}, green {g:.4}"
    );
    assert!(m > 0.99, "{what}: {:.3} of the left part magenta", m);
    assert!(g > 0.99, "{what}: {:.3} of the right part green", g);
    // Nowhere else: the figure's colours outside its rectangle are under 0.1 % of the rest.
    let mut outside = 0usize;
    let mut total = 0usize;
    for y in 0..h {
        for x in 0..w {
            let (xf, yf) = (x as f32 + 0.5, y as f32 + 0.5);
            if xf >= x0 - 1.0 && xf <= x1 + 1.0 && yf >= y0 - 1.0 && yf <= y1 + 1.0 {
                continue;
            }
            total += 1;
            let i = ((y * w + x) * 4) as usize;
            let p = &px[i..i + 4];
            outside += usize::from(near(p, MAGENTA, 14) || near(p, GREEN, 14));
        }
    }
    assert!(
        (outside as f64) < 1e-3 * total as f64,
        "{what}: {outside} figure-coloured pixels outside the figure"
    );
}

/// Exactly one copy of the figure was uploaded: the smallest of 1200, 600 and 300 pixels
/// wide that is at least as wide as the pixels the figure covers (never a copy stretched).
fn check_level(uploaded: &[[usize; 2]], r: [f32; 4], what: &str) {
    let drawn = r[2] - r[0];
    let want = [1200usize, 600, 300]
        .into_iter()
        .rfind(|&w| w as f32 >= drawn - 0.5)
        .unwrap_or(1200);
    let figures: Vec<&[usize; 2]> = uploaded
        .iter()
        .filter(|s| [[1200, 600], [600, 300], [300, 150]].contains(s))
        .collect();
    assert_eq!(
        figures,
        [&[want, want / 2]],
        "{what}: figure drawn {drawn:.0} px wide, uploaded {uploaded:?}"
    );
}

#[test]
fn the_review_panel_shows_a_studys_figure_in_the_headset_and_window_densities() {
    let ctx = render_common::context("study_panel_plots");
    let dir = study_dir("shown", true);
    let mut m = model(&dir);
    // The headset's panel quad (680 × 960 px at 2 px per point: src/xr/panel_quad.rs,
    // PANEL_PPP) and the window's 340-point column at 1 px per point.
    let (px, size, rect, uploaded) = render_panel(&ctx, &mut m, (340.0, 480.0), 2.0);
    check_figure(&px, size, rect, "headset");
    check_level(&uploaded, rect, "headset");
    let mut m = model(&dir);
    let (px, size, rect, uploaded) = render_panel(&ctx, &mut m, (340.0, 900.0), 1.0);
    check_figure(&px, size, rect, "window");
    check_level(&uploaded, rect, "window");
    let v = ctx.validation_counts();
    assert_eq!((v.errors, v.warnings), (0, 0), "validation messages: {v:?}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_corrupt_figure_is_one_line_naming_it_and_the_others_still_show() {
    let dir = study_dir("corrupt", true);
    let mut h = Harness::builder()
        .with_size(egui::Vec2::new(420.0, 1400.0))
        .build_ui_state(
            |ui, m: &mut UiModel| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let _ = panel(ui, m);
                });
            },
            model(&dir),
        );
    h.run();
    let msg = h.get_by_label_contains("broken.png");
    let node = msg.accesskit_node();
    let text = node.label().or(node.value()).unwrap_or_default();
    assert!(
        !text.contains('\n') && text.contains("graspxr study report"),
        "{text}"
    );
    // The good figure keeps its tab and is drawn.
    h.get_by_label("blocks");
    assert!(
        h.query_by_label("broken").is_none(),
        "a tab for the corrupt figure"
    );
    assert!(h.state().widget_rect("study plot").is_some());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn only_corrupt_figures_leave_messages_and_no_figure() {
    let dir = study_dir("only-corrupt", true);
    std::fs::remove_file(dir.join("plots/blocks.png")).unwrap();
    let mut h = Harness::builder()
        .with_size(egui::Vec2::new(420.0, 1400.0))
        .build_ui_state(
            |ui, m: &mut UiModel| {
                let _ = panel(ui, m);
            },
            model(&dir),
        );
    h.run();
    h.get_by_label_contains("broken.png");
    assert!(h.state().widget_rect("study plot").is_none());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn each_figure_has_a_tab_and_a_click_shows_it() {
    let dir = study_dir("tabs", false);
    std::fs::copy(dir.join("plots/blocks.png"), dir.join("plots/second.png")).unwrap();
    let mut h = Harness::builder()
        .with_size(egui::Vec2::new(420.0, 1400.0))
        .build_ui_state(
            |ui, m: &mut UiModel| {
                let _ = panel(ui, m);
            },
            model(&dir),
        );
    h.run();
    assert_eq!(
        h.state().study_plot,
        0,
        "the first figure (by name) is shown first"
    );
    h.get_by_label("second").click();
    h.run();
    assert_eq!(
        h.state().study_plots[h.state().study_plot].name,
        "second.png"
    );
    assert!(h.state().widget_rect("plot blocks").is_some());
    assert!(h.state().widget_rect("study plot").is_some());
    let _ = std::fs::remove_dir_all(&dir);
}
