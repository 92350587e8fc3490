//! A per-finger force plot drawn with egui's painter: a few hundred points per finger a frame
//! do not justify a plotting crate, and the same drawing works on the XR quad.

use egui::{Color32, Pos2, Sense, Stroke, Ui, Vec2};

/// One colour per finger, in shape order (thumb first); distinct on dark backgrounds.
pub const FINGER_COLOURS: [Color32; 6] = [
    Color32::from_rgb(240, 90, 80),
    Color32::from_rgb(90, 180, 250),
    Color32::from_rgb(120, 220, 120),
    Color32::from_rgb(240, 200, 80),
    Color32::from_rgb(200, 120, 240),
    Color32::from_rgb(200, 200, 200),
];

/// Draws `series` (newtons, oldest first) scaled to the largest value (at least 1 N), with
/// a label carrying the current value per finger.
pub fn force_plot<'a>(
    ui: &mut Ui,
    names: &[&str],
    series: impl Iterator<Item = &'a std::collections::VecDeque<f32>> + Clone,
    height: f32,
) {
    force_plot_labelled(ui, "", names, series, height);
}

/// [`force_plot`] whose value labels start with `prefix` (`"B "`: "B thumb 0.52 N"), so two
/// plots on one panel (an A/B comparison) keep distinct labels.
pub fn force_plot_labelled<'a>(
    ui: &mut Ui,
    prefix: &str,
    names: &[&str],
    series: impl Iterator<Item = &'a std::collections::VecDeque<f32>> + Clone,
    height: f32,
) {
    let width = ui.available_width().max(120.0);
    let (rect, _) = ui.allocate_exact_size(Vec2::new(width, height), Sense::hover());
    let painter = ui.painter_at(rect);
    painter.rect_filled(rect, 2.0, Color32::from_gray(24));
    let top = series
        .clone()
        .flat_map(|s| s.iter().copied())
        .fold(1.0f32, f32::max);
    for (k, s) in series.clone().enumerate() {
        let n = s.len();
        if n < 2 {
            continue;
        }
        let colour = FINGER_COLOURS[k % FINGER_COLOURS.len()];
        let pts: Vec<Pos2> = s
            .iter()
            .enumerate()
            .map(|(i, f)| {
                let x = rect.left() + rect.width() * i as f32 / (n - 1) as f32;
                let y = rect.bottom() - rect.height() * (f / top).clamp(0.0, 1.0);
                Pos2::new(x, y)
            })
            .collect();
        painter.add(egui::Shape::line(pts, Stroke::new(1.5, colour)));
    }
    ui.horizontal_wrapped(|ui| {
        for (k, s) in series.enumerate() {
            let now = s.back().copied().unwrap_or(0.0);
            let name = names.get(k).copied().unwrap_or("?");
            ui.colored_label(
                FINGER_COLOURS[k % FINGER_COLOURS.len()],
                format!("{prefix}{name} {now:.2} N"),
            );
        }
        ui.weak(format!("(scale {top:.1} N)"));
    });
}
