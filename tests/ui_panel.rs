//! The control panel, driven headlessly through its accessibility tree (egui_kittest): what a
//! click or a drag does to θ and which actions reach the app.

use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use graspxr::grasp::shape::Morphology;
use graspxr::ui::{SampleRow, UiAction, UiModel, panel};

struct State {
    model: UiModel,
    actions: Vec<UiAction>,
}

fn harness(model: UiModel) -> Harness<'static, State> {
    let mut h = Harness::builder()
        .with_size(egui::Vec2::new(420.0, 1400.0))
        .build_ui_state(
            |ui, s: &mut State| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let a = panel(ui, &mut s.model);
                    s.actions.extend(a);
                });
            },
            State {
                model,
                actions: Vec::new(),
            },
        );
    h.run();
    h.state_mut().actions.clear();
    h
}

fn tripod() -> UiModel {
    UiModel::new(Morphology::Tripod, Morphology::Tripod.default_shape())
}

#[test]
fn dragging_a_sigma_slider_changes_that_fingers_theta_only() {
    let mut h = harness(tripod());
    let before = h.state().model.shape;
    let rect = h.get_by_role_and_label(Role::Slider, "σ index").rect();
    // Press in the slider's left part and drag to its right end.
    let from = egui::pos2(rect.left() + 0.3 * rect.width(), rect.center().y);
    let to = egui::pos2(rect.right() - 2.0, rect.center().y);
    h.hover_at(from);
    h.drag_at(from);
    h.run();
    h.hover_at(to);
    h.run();
    h.drop_at(to);
    h.run();
    let after = h.state().model.shape;
    assert!(
        after.fingers[1].sigma > before.fingers[1].sigma + 0.3,
        "σ index {} → {}",
        before.fingers[1].sigma,
        after.fingers[1].sigma
    );
    for f in [0, 2] {
        assert_eq!(after.fingers[f], before.fingers[f], "finger {f} untouched");
    }
    let last = h
        .state()
        .actions
        .iter()
        .rev()
        .find_map(|a| match a {
            UiAction::SetShape(s) => Some(*s),
            _ => None,
        })
        .expect("a SetShape action");
    assert_eq!(last, after);

    // "Reset to θ_d" restores the morphology's default.
    h.get_by_label("Reset to θ_d").click();
    h.run();
    assert_eq!(h.state().model.shape, Morphology::Tripod.default_shape());
    assert!(h.state().actions.contains(&UiAction::ResetShape));
}

#[test]
fn arrow_keys_step_a_focused_phi_slider_in_degrees() {
    let mut h = harness(tripod());
    // Keyboard: a focused slider steps with the arrow keys.
    let node = h.get_by_role_and_label(Role::Slider, "φ middle (°)");
    node.focus();
    h.run();
    h.key_press(egui::Key::ArrowRight);
    h.run();
    let phi = h.state().model.shape.fingers[2].phi.to_degrees();
    let d = Morphology::Tripod.default_shape().fingers[2]
        .phi
        .to_degrees();
    assert!((phi - (d + 1.0)).abs() < 1e-9, "one 1° step: {d} → {phi}");
    assert!(h.state().actions.iter().any(|a| matches!(a, UiAction::SetShape(s) if (s.fingers[2].phi - phi.to_radians()).abs() < 1e-12)));
}

#[test]
fn buttons_and_checkboxes_emit_their_actions() {
    let mut m = tripod();
    m.samples = vec![
        ("ground".into(), vec![]),
        (
            "block".into(),
            vec![SampleRow {
                context: [0.01, 0.02, 0.03],
                phi_change: 0.1,
            }],
        ),
    ];
    m.selected_object = 1;
    m.push_forces(&[1.25, 0.5, 0.75]);
    let mut h = harness(m);

    h.get_by_label("Adapt shape from samples").click();
    h.run();
    assert!(h.state().actions.contains(&UiAction::SetAdaptation(true)));

    h.get_by_label("Record").click();
    h.run();
    assert!(h.state().actions.contains(&UiAction::StartRecording));

    h.get_by_label("Fit hyperparameters").click();
    h.run();
    assert!(h.state().actions.contains(&UiAction::FitHyper));

    // The plot labels carry the newest force per finger.
    assert!(h.query_by_label("thumb 1.25 N").is_some());
    assert!(h.query_by_label("middle 0.75 N").is_some());

    // Sections closed by default open on click.
    h.get_by_label("Shaping samples").click();
    h.run();
    h.get_by_label("Add sample").click();
    h.run();
    assert!(
        h.state()
            .actions
            .contains(&UiAction::AddSample { object: 1 })
    );
    h.get_by_label("delete #0").click();
    h.run();
    assert!(h.state().actions.contains(&UiAction::DeleteSample {
        object: 1,
        index: 0
    }));

    h.get_by_label("View and haptics").click();
    h.run();
    h.get_by_label("Proxy spheres").click();
    h.run();
    let overlays = h.state().model.overlays;
    assert!(overlays.proxies);
    assert!(h.state().actions.contains(&UiAction::SetOverlays(overlays)));
    h.get_by_label("Haptics on").click();
    h.run();
    assert!(h.state().actions.contains(&UiAction::SetHaptics(false)));
    h.get_by_label("anaglyph").click();
    h.run();
    assert!(
        h.state()
            .actions
            .contains(&UiAction::SetDisplay(graspxr::ui::DisplayMode::Anaglyph))
    );
}

#[test]
fn compare_controls_emit_their_actions_and_the_b_plot_shows_only_while_comparing() {
    let mut m = tripod();
    m.takes = vec!["out/live-001.gxtake".into(), "out/live-002.gxtake".into()];
    m.push_forces(&[1.25, 0.5, 0.75]);
    let mut h = harness(m);
    // Not reviewing: no Compare buttons, no B plot.
    assert!(h.query_by_label("Compare live-002.gxtake").is_none());
    assert!(h.query_by_label("Open live-002.gxtake").is_some());

    // Reviewing take A: each take can be compared with it.
    h.state_mut().model.replay = Some(graspxr::ui::ReplayState {
        duration_s: 2.0,
        position_s: 0.0,
        playing: false,
    });
    h.state_mut().model.reviewed = Some("live-001.gxtake".into());
    h.run();
    assert!(h.query_by_label("Stop comparing").is_none());
    h.get_by_label("Compare live-002.gxtake").click();
    h.run();
    assert!(h.state().actions.contains(&UiAction::CompareTake(1)));
    assert!(
        h.query_by_label("B thumb 0.00 N").is_none(),
        "no B plot yet"
    );
    assert!(
        h.state()
            .model
            .widget_rect("Compare live-002.gxtake")
            .is_some()
    );

    // Comparing (the app set the model): A's and B's plots, labelled, and Stop comparing.
    let mut b = graspxr::ui::CompareView {
        name: "live-002.gxtake".into(),
        ..Default::default()
    };
    graspxr::ui::model::push_force_history(&mut b.forces, &[2.5, 0.0, 0.25], 10);
    h.state_mut().model.compare = Some(b);
    h.run();
    assert!(h.query_by_label("A: live-001.gxtake").is_some());
    assert!(h.query_by_label("B: live-002.gxtake").is_some());
    assert!(h.query_by_label("thumb 1.25 N").is_some(), "A's plot");
    assert!(h.query_by_label("B thumb 2.50 N").is_some(), "B's plot");
    assert!(h.query_by_label("B middle 0.25 N").is_some());
    h.get_by_label("Stop comparing").click();
    h.run();
    assert!(h.state().actions.contains(&UiAction::StopCompare));

    // Compare over: B's plot is gone, A's stays.
    h.state_mut().model.compare = None;
    h.run();
    assert!(h.query_by_label("B thumb 2.50 N").is_none());
    assert!(h.query_by_label("B: live-002.gxtake").is_none());
    assert!(h.query_by_label("thumb 1.25 N").is_some());
}
