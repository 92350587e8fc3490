//! The live session the desktop window and the headset drive: mouse input moves the hand on
//! the real-time loop, panel actions reach the loop (θ, models), takes record and review.

use egui::accesskit::Role;
use egui_kittest::Harness;
use egui_kittest::kittest::Queryable;
use glam::DVec3;
use graspxr::app::live::{LiveDevice, LiveOptions, LiveSession};
use graspxr::device::mouse::{MouseKey, ViewBasis};
use graspxr::grasp::shape::Morphology;
use graspxr::ui::{UiAction, panel};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn options(tag: &str) -> LiveOptions {
    let dir = std::env::temp_dir().join(format!("graspxr-live-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    LiveOptions {
        scene: PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/lift-block.toml"),
        hand: Some(Morphology::Tripod),
        device: LiveDevice::Mouse,
        rate_hz: 1000.0,
        takes_dir: dir,
        realtime_priority: false,
        calibration: None,
    }
}

const VIEW: ViewBasis = ViewBasis {
    right: DVec3::X,
    up: DVec3::Y,
    forward: DVec3::NEG_Z,
    metres_per_pixel: 0.001,
};

/// Pumps the session like a 60 Hz window for `seconds` of wall time.
fn run_for(s: &mut LiveSession, seconds: f64, mut each: impl FnMut(&mut LiveSession)) {
    let t0 = Instant::now();
    while t0.elapsed().as_secs_f64() < seconds {
        each(s);
        s.send_mouse();
        std::thread::sleep(Duration::from_millis(16));
        s.pump(0.016);
    }
}

/// The first snapshot is the loop's initial record; wait for real ticks.
fn wait_for_first_ticks(s: &mut LiveSession) {
    let t0 = Instant::now();
    while s.latest().tick < 10 && t0.elapsed() < Duration::from_secs(5) {
        std::thread::sleep(Duration::from_millis(5));
        s.pump(0.0);
    }
    assert!(s.latest().tick >= 10, "the loop is not ticking");
}

/// Lowers the open hand around the 100 g block and closes it until the fingers touch.
fn grasp_block(s: &mut LiveSession) -> usize {
    wait_for_first_ticks(s);
    let block = s.scene.index_of("block-100g").unwrap();
    let above = s.latest().objects()[block].translation;
    let start = s.mouse().unwrap().intent().centre;
    // Down to the block's middle height, in 20 px steps.
    let dy_px = ((start.y - above.y) / VIEW.metres_per_pixel).round();
    let dx_px = ((above.x - start.x) / VIEW.metres_per_pixel).round();
    let mut left = dy_px;
    run_for(s, 0.6, |s| {
        let step = left.min(20.0);
        left -= step;
        let m = s.mouse().unwrap();
        m.drag(&VIEW, if left == dy_px - step { dx_px } else { 0.0 }, step);
    });
    run_for(s, 1.5, |s| {
        let touching = s.latest().output.contacts.iter().flatten().count();
        if touching < 3 {
            s.mouse().unwrap().key(MouseKey::Close, 0.016);
        }
    });
    block
}

#[test]
fn mouse_input_moves_the_hand_onto_the_block_on_the_realtime_loop() {
    let mut s = LiveSession::start(&options("mouse")).unwrap();
    wait_for_first_ticks(&mut s);
    let g0 = s.latest().output.grasper.pose.translation;
    let block = grasp_block(&mut s);
    let r = *s.latest();
    let g1 = r.output.grasper.pose.translation;
    assert!(g0.y - g1.y > 0.05, "the hand came down: {g0} → {g1}");
    let touching = r.output.contacts[..r.output.n]
        .iter()
        .flatten()
        .filter(|c| c.object == block)
        .count();
    assert!(touching >= 2, "{touching} fingers on the block");
    assert!(s.model.status.rate_hz > 500.0, "{:?}", s.model.status);
    assert!(s.model.status.contacts >= 2);
    // IK puts the rig's fingertips on the compliant tips.
    let pose = s.hand_pose();
    for f in 0..r.output.n {
        let tip = s.rig.fingertip_world(&pose, f).translation;
        assert!((tip - r.output.compliant[f].translation).length() < 2e-3);
    }
    s.stop().unwrap();
}

#[test]
fn a_slider_dragged_in_the_panel_reshapes_the_hand_on_the_loop() {
    let session = LiveSession::start(&options("slider")).unwrap();
    let mut h = Harness::builder()
        .with_size(egui::Vec2::new(420.0, 1400.0))
        .build_ui_state(
            |ui, s: &mut LiveSession| {
                egui::ScrollArea::vertical().show(ui, |ui| {
                    let actions = panel(ui, &mut s.model);
                    s.apply(actions);
                });
            },
            session,
        );
    h.run();
    let before = h.state().latest().output.theta.fingers[1].sigma;
    let rect = h.get_by_role_and_label(Role::Slider, "σ index").rect();
    let from = egui::pos2(rect.left() + 0.3 * rect.width(), rect.center().y);
    let to = egui::pos2(rect.right() - 2.0, rect.center().y);
    h.hover_at(from);
    h.drag_at(from);
    h.run();
    h.hover_at(to);
    h.run();
    h.drop_at(to);
    h.run();
    let wanted = h.state().model.shape.fingers[1].sigma;
    assert!(wanted > before + 0.3);
    // The loop picks it up within a few ticks.
    std::thread::sleep(Duration::from_millis(100));
    h.state_mut().pump(0.1);
    let theta = h.state().latest().output.theta;
    assert!(
        (theta.fingers[1].sigma - wanted).abs() < 1e-12,
        "loop θ σ index {} (wanted {wanted})",
        theta.fingers[1].sigma
    );
    assert_eq!(theta.fingers[0], h.state().model.shape.fingers[0]);
    h.into_state().stop().unwrap();
}

#[test]
fn record_review_and_shaping_samples() {
    let opts = options("record");
    let mut s = LiveSession::start(&opts).unwrap();
    s.apply(vec![UiAction::StartRecording]);
    assert!(
        s.model.recording && s.last_error.is_none(),
        "{:?}",
        s.last_error
    );
    let block = grasp_block(&mut s);
    // A shaping sample from the current grasp installs a model the loop adapts with.
    s.apply(vec![
        UiAction::AddSample { object: block },
        UiAction::SetAdaptation(true),
    ]);
    assert!(s.last_error.is_none(), "{:?}", s.last_error);
    assert_eq!(s.model.samples[block].1.len(), 1);
    run_for(&mut s, 0.3, |_| {});
    assert_eq!(s.latest().output.adapted_object, Some(block));
    s.apply(vec![UiAction::SaveSamples { object: block }]);
    assert!(s.last_error.is_none(), "{:?}", s.last_error);

    // Stop: the take is on disk, listed, and reads back with the loop's rate.
    s.apply(vec![UiAction::StopRecording]);
    assert!(s.last_error.is_none(), "{:?}", s.last_error);
    assert_eq!(s.model.takes.len(), 1);
    let take = graspxr::take::format::Take::open(&s.model.takes[0]).unwrap();
    let span = take.frames.last().unwrap().time_s - take.frames[0].time_s;
    assert!(span > 2.0, "{span} s recorded");
    assert!(
        take.frames.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "no tick lost while recording"
    );

    // Review: open, seek to the middle; the displayed record is the take's.
    s.apply(vec![UiAction::OpenTake(0), UiAction::Seek(span * 0.5)]);
    s.pump(0.0);
    let shown = s.display_record().time_s - take.frames[0].time_s;
    assert!(
        (shown - span * 0.5).abs() < 0.01,
        "{shown} vs {}",
        span * 0.5
    );
    s.apply(vec![UiAction::PlayPause]);
    s.pump(0.25);
    let later = s.display_record().time_s - take.frames[0].time_s;
    assert!((later - shown - 0.25).abs() < 0.01, "{later}");

    // Bad requests are one-line errors, and the session goes on.
    s.apply(vec![UiAction::FitHyper]);
    let e = s.last_error.take().unwrap();
    assert!(e.contains("at least 2") && !e.contains('\n'), "{e}");
    s.close_review();
    s.stop().unwrap();
    let _ = std::fs::remove_dir_all(&opts.takes_dir);
}
