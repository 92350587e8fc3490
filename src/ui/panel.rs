//! The panel itself: sections in the order an animator works (shape, adapt, samples,
//! record/review, view, status).

use egui::{CollapsingHeader, Slider, Ui};

use super::model::{DisplayMode, StudyView, UiAction, UiModel};
use super::plot::{force_plot, force_plot_labelled};
use crate::device::mouse::MouseMapper;

/// Draws the panel into `ui`, editing `model`, and returns what the user asked for this frame.
pub fn panel(ui: &mut Ui, model: &mut UiModel) -> Vec<UiAction> {
    let mut actions = Vec::new();
    model.widget_rects.clear();
    // A study participant sees the protocol only: the shaping, adaptation and haptics
    // controls would tell (and let them change) the condition they are in.
    if matches!(model.study, Some(StudyView::Participant { .. })) {
        study(ui, model, &mut actions);
        return actions;
    }
    // A study's results come first: reviewing them is why the panel was opened with them,
    // and in the headset scrolling past every slider to reach the figures is a chore.
    let results = matches!(model.study, Some(StudyView::Results { .. }));
    if results {
        study(ui, model, &mut actions);
    }
    shaping(ui, model, &mut actions);
    adaptation(ui, model, &mut actions);
    samples(ui, model, &mut actions);
    takes(ui, model, &mut actions);
    if !results {
        study(ui, model, &mut actions);
    }
    view(ui, model, &mut actions);
    status(ui, model);
    actions
}

/// Per-finger θ_i = (σ, ρ, φ, z) sliders (eq 5–7). Labels name the finger, so each slider is
/// addressable (screen readers, tests, the XR pointer's hit list).
fn shaping(ui: &mut Ui, model: &mut UiModel, actions: &mut Vec<UiAction>) {
    CollapsingHeader::new("Hand shape θ")
        .default_open(true)
        .show(ui, |ui| {
            let names = model.hand.finger_names();
            let before = model.shape;
            let mut rects = Vec::new();
            for (i, f) in model
                .shape
                .fingers
                .iter_mut()
                .take(model.shape.n)
                .enumerate()
            {
                let name = names.get(i).copied().unwrap_or("finger");
                ui.label(egui::RichText::new(name).strong());
                let r = ui.add(Slider::new(&mut f.sigma, 0.05..=1.5).text(format!("σ {name}")));
                rects.push((format!("σ {name}"), r.rect));
                ui.add(
                    Slider::new(&mut f.rho, -0.04..=0.04)
                        .text(format!("ρ {name} (m)"))
                        .fixed_decimals(3),
                );
                // φ is edited in degrees; write back only a real edit, so the display's
                // rounding never nudges θ by an ulp (and never emits a spurious SetShape).
                let mut deg = f.phi.to_degrees();
                let r = ui.add(
                    Slider::new(&mut deg, 0.0..=360.0)
                        .step_by(1.0)
                        .text(format!("φ {name} (°)")),
                );
                // A step makes egui snap the shown value to whole degrees on any frame and
                // report that as a change; only a change the user made (pointer on it, or
                // keyboard focus) is an edit, or the first frame would round θ_d's φ.
                let touched = r.is_pointer_button_down_on() || r.has_focus() || r.dragged();
                let edited = r.changed() && touched;
                if edited && (deg - f.phi.to_degrees()).abs() > 1e-9 {
                    f.phi = deg.to_radians();
                }
                ui.add(
                    Slider::new(&mut f.z, -0.05..=0.05)
                        .text(format!("z {name} (m)"))
                        .fixed_decimals(3),
                );
            }
            model.widget_rects.extend(
                rects
                    .into_iter()
                    .map(|(l, r): (String, egui::Rect)| (l, [r.min.x, r.min.y, r.max.x, r.max.y])),
            );
            if model.shape != before {
                actions.push(UiAction::SetShape(model.shape));
            }
            let reset = ui.button("Reset to θ_d");
            remember(model, "Reset to θ_d", &reset);
            if reset.clicked() {
                model.shape = model.hand.default_shape();
                actions.push(UiAction::ResetShape);
            }
        });
}

fn adaptation(ui: &mut Ui, model: &mut UiModel, actions: &mut Vec<UiAction>) {
    CollapsingHeader::new("Adaptation (GPR)")
        .default_open(true)
        .show(ui, |ui| {
            let adapt = ui.checkbox(&mut model.adaptation, "Adapt shape from samples");
            remember(model, "Adapt shape from samples", &adapt);
            if adapt.changed() {
                actions.push(UiAction::SetAdaptation(model.adaptation));
            }
            let before = model.hyper;
            let h = &mut model.hyper;
            ui.add(
                Slider::new(&mut h.length_scale, 0.002..=0.2)
                    .logarithmic(true)
                    .text("length scale l (m)"),
            );
            ui.add(
                Slider::new(&mut h.sigma_f, 0.001..=1.0)
                    .logarithmic(true)
                    .text("signal σ_f"),
            );
            ui.add(
                Slider::new(&mut h.sigma_n, 1e-5..=0.1)
                    .logarithmic(true)
                    .text("noise σ_n"),
            );
            if model.hyper != before {
                actions.push(UiAction::SetHyper(model.hyper));
            }
            if ui.button("Fit hyperparameters").clicked() {
                actions.push(UiAction::FitHyper);
            }
        });
}

fn samples(ui: &mut Ui, model: &mut UiModel, actions: &mut Vec<UiAction>) {
    CollapsingHeader::new("Shaping samples")
        .default_open(false)
        .show(ui, |ui| {
            if model.samples.is_empty() {
                ui.weak("no objects");
                return;
            }
            model.selected_object = model.selected_object.min(model.samples.len() - 1);
            let current = model.samples[model.selected_object].0.clone();
            egui::ComboBox::from_label("object")
                .selected_text(current)
                .show_ui(ui, |ui| {
                    for (k, (name, rows)) in model.samples.iter().enumerate() {
                        ui.selectable_value(
                            &mut model.selected_object,
                            k,
                            format!("{name} ({})", rows.len()),
                        );
                    }
                });
            let object = model.selected_object;
            ui.horizontal(|ui| {
                let add = ui.button("Add sample");
                remember(model, "Add sample", &add);
                if add.clicked() {
                    actions.push(UiAction::AddSample { object });
                }
                if ui.button("Save").clicked() {
                    actions.push(UiAction::SaveSamples { object });
                }
                if ui.button("Load").clicked() {
                    actions.push(UiAction::LoadSamples { object });
                }
            });
            for (index, row) in model.samples[object].1.iter().enumerate() {
                ui.horizontal(|ui| {
                    ui.monospace(format!(
                        "#{index} c=({:+.3}, {:+.3}, {:+.3}) Δφ {:.2}",
                        row.context[0], row.context[1], row.context[2], row.phi_change
                    ));
                    if ui.small_button(format!("delete #{index}")).clicked() {
                        actions.push(UiAction::DeleteSample { object, index });
                    }
                });
            }
        });
}

fn takes(ui: &mut Ui, model: &mut UiModel, actions: &mut Vec<UiAction>) {
    CollapsingHeader::new("Takes")
        .default_open(true)
        .show(ui, |ui| {
            let label = if model.recording {
                "Stop recording"
            } else {
                "Record"
            };
            let record = ui.button(label);
            remember(model, label, &record);
            if record.clicked() {
                actions.push(if model.recording {
                    UiAction::StopRecording
                } else {
                    UiAction::StartRecording
                });
            }
            // While reviewing (take A), each take can be picked as B to compare with it.
            let reviewing = model.replay.is_some();
            let mut rects = Vec::new();
            for (k, t) in model.takes.iter().enumerate() {
                let name = t
                    .file_name()
                    .map(|n| n.to_string_lossy().into_owned())
                    .unwrap_or_default();
                ui.horizontal(|ui| {
                    let label = format!("Open {name}");
                    let open = ui.button(&label);
                    if open.clicked() {
                        actions.push(UiAction::OpenTake(k));
                    }
                    rects.push((label, open.rect));
                    if reviewing {
                        let label = format!("Compare {name}");
                        let compare = ui.button(&label);
                        if compare.clicked() {
                            actions.push(UiAction::CompareTake(k));
                        }
                        rects.push((label, compare.rect));
                    }
                });
            }
            for (label, r) in rects {
                model
                    .widget_rects
                    .push((label, [r.min.x, r.min.y, r.max.x, r.max.y]));
            }
            if model.compare.is_some() {
                let stop = ui.button("Stop comparing");
                remember(model, "Stop comparing", &stop);
                if stop.clicked() {
                    actions.push(UiAction::StopCompare);
                }
            }
            if let Some(r) = &mut model.replay {
                ui.horizontal(|ui| {
                    if ui
                        .button(if r.playing { "Pause" } else { "Play" })
                        .clicked()
                    {
                        actions.push(UiAction::PlayPause);
                    }
                    let mut t = r.position_s;
                    if ui
                        .add(Slider::new(&mut t, 0.0..=r.duration_s.max(1e-3)).text("time (s)"))
                        .changed()
                    {
                        r.position_s = t;
                        actions.push(UiAction::Seek(t));
                    }
                });
            }
            let names = model.hand.finger_names();
            let n = model.shape.n;
            match &model.compare {
                None => force_plot(ui, names, model.forces.iter().take(n), 80.0),
                Some(b) => {
                    // A keeps the plain labels; B's carry a "B " prefix.
                    let a = model.reviewed.as_deref().unwrap_or("reviewed take");
                    ui.label(format!("A: {a}"));
                    force_plot(ui, names, model.forces.iter().take(n), 64.0);
                    ui.label(format!("B: {}", b.name));
                    force_plot_labelled(ui, "B ", names, b.forces.iter().take(n), 64.0);
                }
            }
        });
}

fn view(ui: &mut Ui, model: &mut UiModel, actions: &mut Vec<UiAction>) {
    CollapsingHeader::new("View and haptics")
        .default_open(false)
        .show(ui, |ui| {
            let haptics = ui.checkbox(&mut model.haptics, "Haptics on");
            remember(model, "Haptics on", &haptics);
            if haptics.changed() {
                actions.push(UiAction::SetHaptics(model.haptics));
            }
            let before = model.overlays;
            let o = &mut model.overlays;
            ui.checkbox(&mut o.reference_ghosts, "Reference fingertip ghosts");
            ui.checkbox(&mut o.ghost_hand, "Reference ghost hand (review)");
            ui.checkbox(&mut o.proxies, "Proxy spheres");
            ui.checkbox(&mut o.force_arrows, "Contact force arrows");
            ui.checkbox(&mut o.grasper_frame, "Grasper frame");
            ui.checkbox(&mut o.friction_cones, "Friction cones");
            ui.checkbox(&mut o.confidence_tint, "GPR confidence tint");
            if model.overlays != before {
                actions.push(UiAction::SetOverlays(model.overlays));
            }
            let mut display = model.display;
            for mode in DisplayMode::ALL {
                ui.radio_value(&mut display, mode, mode.label());
            }
            if display != model.display {
                model.display = display;
                actions.push(UiAction::SetDisplay(display));
            }
            ui.separator();
            ui.label(MouseMapper::HELP);
        });
}

/// The study protocol for the participant, or a study's results for review (issue 11).
fn study(ui: &mut Ui, model: &mut UiModel, actions: &mut Vec<UiAction>) {
    let Some(view) = model.study.clone() else {
        return;
    };
    let mut clicked = Vec::new();
    CollapsingHeader::new("Study")
        .default_open(true)
        .show(ui, |ui| match &view {
            StudyView::Participant {
                instructions,
                counter,
                repeat,
                running,
            } => {
                ui.heading(counter);
                if *repeat {
                    ui.label("Once more: this trial is repeated.");
                }
                ui.label(instructions);
                if let Some(running) = running {
                    ui.horizontal(|ui| {
                        let next = if *running { "End trial" } else { "Start trial" };
                        let r = ui.button(next);
                        clicked.push((next.to_string(), r.rect));
                        if r.clicked() {
                            actions.push(UiAction::StudyNext);
                        }
                        let r = ui.button("Redo trial");
                        clicked.push(("Redo trial".to_string(), r.rect));
                        if r.clicked() {
                            actions.push(UiAction::StudyRedo);
                        }
                    });
                }
            }
            StudyView::Results {
                title,
                comparisons,
                trials,
            } => {
                ui.strong(title);
                for c in comparisons {
                    ui.label(c);
                }
                study_plots(ui, model, &mut clicked);
                ui.separator();
                ui.label(format!("{} trials", trials.len()));
                egui::ScrollArea::vertical()
                    .id_salt("study-trials")
                    .max_height(160.0)
                    .show(ui, |ui| {
                        for t in trials {
                            ui.monospace(t);
                        }
                    });
            }
        });
    for (label, r) in clicked {
        model
            .widget_rects
            .push((label, [r.min.x, r.min.y, r.max.x, r.max.y]));
    }
}

/// The report's figures: one tab per figure, the chosen one as wide as the panel (or at its
/// own pixel size, scrolled), and a line per figure that could not be read.
fn study_plots(ui: &mut Ui, model: &mut UiModel, rects: &mut Vec<(String, egui::Rect)>) {
    if model.study_plots.is_empty() {
        return;
    }
    ui.separator();
    for p in &model.study_plots {
        if let Err(why) = &p.image {
            ui.colored_label(egui::Color32::from_rgb(240, 110, 90), why);
        }
    }
    let shown: Vec<usize> = (0..model.study_plots.len())
        .filter(|&k| model.study_plots[k].image.is_ok())
        .collect();
    if shown.is_empty() {
        return;
    }
    if !shown.contains(&model.study_plot) {
        model.study_plot = shown[0];
    }
    ui.horizontal_wrapped(|ui| {
        for &k in &shown {
            let name = &model.study_plots[k].name;
            let label = name.strip_suffix(".png").unwrap_or(name).to_string();
            let r = ui.selectable_label(model.study_plot == k, &label);
            if r.clicked() {
                model.study_plot = k;
            }
            rects.push((format!("plot {label}"), r.rect));
        }
    });
    let full_size_id = ui.id().with("study-plot-full-size");
    let mut full_size = ui
        .ctx()
        .data(|d| d.get_temp::<bool>(full_size_id).unwrap_or(false));
    let r = ui.checkbox(&mut full_size, "Plot at full size");
    rects.push(("Plot at full size".to_string(), r.rect));
    ui.ctx()
        .data_mut(|d| d.insert_temp(full_size_id, full_size));

    let plot = &model.study_plots[model.study_plot];
    let Ok(pixels) = &plot.image else {
        return;
    };
    let [w, h] = pixels.size();
    let ppp = ui.ctx().pixels_per_point();
    let size = if full_size {
        egui::vec2(w as f32, h as f32) / ppp
    } else {
        let width = ui.available_width().max(120.0);
        egui::vec2(width, width * h as f32 / w.max(1) as f32)
    };
    let level = pixels.level_for(size.x * ppp);
    let texture = plot_texture(ui.ctx(), &plot.name, pixels, level);
    let image = egui::Image::new((texture.id(), size)).fit_to_exact_size(size);
    let r = if full_size {
        egui::ScrollArea::horizontal()
            .id_salt("study-plot-scroll")
            .show(ui, |ui| ui.add(image))
            .inner
    } else {
        ui.add(image)
    };
    rects.push(("study plot".to_string(), r.rect));
}

/// The texture of `level` of a decoded figure, uploaded on first use and kept in the egui
/// context (its handle frees the texture when the context goes).
fn plot_texture(
    ctx: &egui::Context,
    name: &str,
    pixels: &super::model::PlotPixels,
    level: usize,
) -> egui::TextureHandle {
    let id = egui::Id::new(("graspxr-study-plot", pixels.key, level));
    if let Some(t) = ctx.data(|d| d.get_temp::<egui::TextureHandle>(id)) {
        return t;
    }
    let t = ctx.load_texture(
        format!("{name} (level {level})"),
        egui::ImageData::from(pixels.levels[level].clone()),
        egui::TextureOptions::LINEAR,
    );
    ctx.data_mut(|d| d.insert_temp(id, t.clone()));
    t
}

fn status(ui: &mut Ui, model: &UiModel) {
    let s = &model.status;
    ui.separator();
    ui.label(format!(
        "{} · loop {:.0} Hz · jitter p99 {:.0} µs · tick p99 {:.1} µs · {} contacts",
        if s.device.is_empty() {
            "no device"
        } else {
            s.device
        },
        s.rate_hz,
        s.jitter_p99_us,
        s.tick_p99_us,
        s.contacts
    ));
}

/// Keeps where a labelled control was drawn (see [`UiModel::widget_rects`]).
fn remember(model: &mut UiModel, label: &str, response: &egui::Response) {
    let r = response.rect;
    model
        .widget_rects
        .push((label.to_string(), [r.min.x, r.min.y, r.max.x, r.max.y]));
}
