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
        workspace_scale: None,
        samples: None,
        study: None,
        self_sampling: true,
    }
}

const VIEW: ViewBasis = ViewBasis {
    right: DVec3::X,
    up: DVec3::Y,
    forward: DVec3::NEG_Z,
    metres_per_pixel: 0.001,
};

/// How long any wait for the loop or the session's threads may take before the test
/// fails: generous, so a loaded machine is slow rather than wrong.
const PATIENCE: Duration = Duration::from_secs(30);

/// One displayed frame, in the loop's own time: 16 ticks at 1 kHz.
const FRAME_S: f64 = 0.016;

/// Pumps until `done` holds (checked after each pump), failing after [`PATIENCE`]. Polls
/// every millisecond; what the test goes on with is the condition, never the time waited.
fn wait_until(s: &mut LiveSession, what: &str, mut done: impl FnMut(&LiveSession) -> bool) {
    let t0 = Instant::now();
    loop {
        s.pump(0.0);
        if done(s) {
            return;
        }
        assert!(
            t0.elapsed() < PATIENCE,
            "no {what} within {PATIENCE:?} (loop at tick {}, last error {:?})",
            s.latest().tick,
            s.last_error
        );
        std::thread::sleep(Duration::from_millis(1));
    }
}

/// Waits until every file, take and model asked for has come back ([`LiveSession::busy`]).
fn settle(s: &mut LiveSession) {
    wait_until(s, "answer from the session's threads", |s| !s.busy());
}

/// Runs like a 60 Hz window for `seconds` of the loop's time: `each` frame, the mouse's
/// intent goes out and the test waits until the loop has run one more frame's ticks.
fn run_for(s: &mut LiveSession, seconds: f64, mut each: impl FnMut(&mut LiveSession)) {
    s.pump(0.0);
    let t0 = s.latest().time_s;
    while s.latest().time_s - t0 < seconds {
        each(s);
        s.send_mouse();
        let t = s.latest().time_s;
        wait_until(s, "loop frame", |s| s.latest().time_s >= t + FRAME_S);
    }
}

/// The first snapshot is the loop's initial record; wait for real ticks.
fn wait_for_first_ticks(s: &mut LiveSession) {
    wait_until(s, "ticks", |s| s.latest().tick >= 10);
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
    wait_until(h.state_mut(), "σ index on the loop", |s| {
        (s.latest().output.theta.fingers[1].sigma - wanted).abs() < 1e-12
    });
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
    // The trainer builds the model off the frame thread; the loop adapts once it arrives.
    run_for(&mut s, 0.3, |_| {});
    wait_until(&mut s, "adaptation on the loop", |s| {
        s.latest().output.adapted_object.is_some()
    });
    assert_eq!(s.latest().output.adapted_object, Some(block));
    s.apply(vec![UiAction::SaveSamples { object: block }]);
    settle(&mut s);
    assert!(s.last_error.is_none(), "{:?}", s.last_error);
    let saved = opts
        .takes_dir
        .join("samples-lift-block-tripod-block-100g.json");
    let back = graspxr::grasp::adapt::SampleSet::load(&saved).expect("the samples were saved");
    assert_eq!(back.samples.len(), 1);

    // Stop: the take is on disk, listed, and reads back with the loop's rate.
    s.apply(vec![UiAction::StopRecording]);
    settle(&mut s);
    assert!(s.last_error.is_none(), "{:?}", s.last_error);
    assert_eq!(s.model.takes.len(), 1);
    let take = graspxr::take::format::Take::open(&s.model.takes[0]).unwrap();
    let span = take.frames.last().unwrap().time_s - take.frames[0].time_s;
    assert!(span > 2.0, "{span} s recorded");
    assert!(
        take.frames.windows(2).all(|w| w[1].tick == w[0].tick + 1),
        "no tick lost while recording"
    );

    // Review: open, seek to the middle; the displayed record is the take's (the seek waits
    // for the take, which the file thread reads).
    s.apply(vec![UiAction::OpenTake(0), UiAction::Seek(span * 0.5)]);
    settle(&mut s);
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

/// A scene binding without meshes (no GPU needed): enough for `build_frame`'s hands.
fn hands_only_binding(s: &LiveSession) -> graspxr::render::SceneBinding {
    graspxr::render::SceneBinding {
        objects: Vec::new(),
        rig: Some(s.rig.clone()),
        proxy_radius: 0.008,
        arrow_m_per_n: 0.01,
        light: Default::default(),
    }
}

/// Mean translation of a hand's joint matrices (where the hand is drawn).
fn hand_centre(h: &graspxr::render::frame::HandDraw) -> glam::Vec3 {
    h.joint_matrices
        .iter()
        .map(|m| m.w_axis.truncate())
        .sum::<glam::Vec3>()
        / h.joint_matrices.len() as f32
}

#[test]
fn two_takes_compare_in_lockstep_and_bad_takes_are_one_line_errors() {
    use graspxr::render::frame::COMPARE_OFFSET_M;
    use graspxr::render::{FrameDesc, Layers};
    use graspxr::take::format::{Take, TakeWriter};
    let opts = options("compare");
    let mut s = LiveSession::start(&opts).unwrap();
    wait_for_first_ticks(&mut s);
    // Take A: 0.7 s of the hand coming down; take B: 1.4 s of it coming down and closing.
    s.apply(vec![UiAction::StartRecording]);
    run_for(&mut s, 0.7, |s| s.mouse().unwrap().drag(&VIEW, 0.0, 2.0));
    s.apply(vec![UiAction::StopRecording]);
    s.apply(vec![UiAction::StartRecording]);
    run_for(&mut s, 1.4, |s| {
        let m = s.mouse().unwrap();
        m.drag(&VIEW, 1.0, 3.0);
        m.key(MouseKey::Close, 0.016);
    });
    // A take of another scene, and a corrupt one, next to them (listed after the next stop).
    wait_until(&mut s, "first take listed", |s| !s.model.takes.is_empty());
    let first = Take::open(&s.model.takes[0]).unwrap();
    let mut other = first.header.clone();
    other.scene = "another-scene".into();
    let mut w = TakeWriter::create(opts.takes_dir.join("other-scene.gxtake"), &other).unwrap();
    for f in &first.frames[..10] {
        w.append(f).unwrap();
    }
    w.finish().unwrap();
    std::fs::write(
        opts.takes_dir.join("zz-corrupt.gxtake"),
        b"not a take\nat all\n",
    )
    .unwrap();
    s.apply(vec![UiAction::StopRecording]);
    settle(&mut s);
    assert!(s.last_error.is_none(), "{:?}", s.last_error);
    let names: Vec<String> = s
        .model
        .takes
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "live-001.gxtake",
            "live-002.gxtake",
            "other-scene.gxtake",
            "zz-corrupt.gxtake"
        ]
    );
    let ta = Take::open(&s.model.takes[0]).unwrap();
    let tb = Take::open(&s.model.takes[1]).unwrap();
    let span = |t: &Take| t.frames.last().unwrap().time_s - t.frames[0].time_s;
    let (da, db) = (span(&ta), span(&tb));
    assert!(db > da + 0.4, "B {db:.2} s, A {da:.2} s");

    // Comparing needs a take under review.
    s.apply(vec![UiAction::CompareTake(1)]);
    let e = s.last_error.take().expect("an error");
    assert!(e.contains("open a take") && !e.contains('\n'), "{e}");

    s.apply(vec![UiAction::OpenTake(0)]);
    settle(&mut s);
    s.pump(0.0);
    let binding = hands_only_binding(&s);
    let mut frame = FrameDesc::default();
    let layers = s.layers();
    assert!(layers.ghost_hand, "the ghost hand is on by default");
    s.build_frame(&mut frame, &binding, &layers);
    assert!(frame.hand.is_some());
    assert_eq!(frame.extra_hands.len(), 1, "review: A and its ghost");

    // Bad B takes: one line each, and A stays reviewed alone.
    for (k, wanted) in [(3, "zz-corrupt"), (2, "same scene and hand")] {
        s.apply(vec![UiAction::CompareTake(k)]);
        settle(&mut s);
        let e = s.last_error.take().expect("an error");
        assert!(e.contains(wanted) && !e.contains('\n'), "take {k}: {e}");
        assert!(s.model.compare.is_none() && s.compare_record().is_none());
    }

    // Compare A with B: one scrubber as long as the longer take.
    s.apply(vec![UiAction::CompareTake(1)]);
    settle(&mut s);
    assert!(s.last_error.is_none(), "{:?}", s.last_error);
    assert_eq!(s.model.compare.as_ref().unwrap().name, "live-002.gxtake");
    let r = s.model.replay.unwrap();
    assert!((r.duration_s - db).abs() < 1e-9, "{} vs {db}", r.duration_s);
    let since = |s: &LiveSession| {
        (
            s.display_record().time_s - ta.frames[0].time_s,
            s.compare_record().unwrap().time_s - tb.frames[0].time_s,
        )
    };
    // Seeking moves both to the same time since their starts.
    let t = da * 0.6;
    s.apply(vec![UiAction::Seek(t)]);
    s.pump(0.0);
    let (a, b) = since(&s);
    assert!(
        (a - t).abs() < 0.002 && (b - t).abs() < 0.002,
        "seek {t}: A {a}, B {b}"
    );
    // Playing advances both.
    s.apply(vec![UiAction::PlayPause]);
    s.pump(0.1);
    let (a2, b2) = since(&s);
    assert!(
        (a2 - a - 0.1).abs() < 0.002 && (b2 - b - 0.1).abs() < 0.002,
        "play 0.1 s: A {a} → {a2}, B {b} → {b2}"
    );
    // Past A's end, A holds its last frame and B goes on.
    s.pump(da);
    let (a3, b3) = since(&s);
    assert!((a3 - da).abs() < 0.002, "A held at its end: {a3} of {da}");
    assert!((b3 - (t + 0.1 + da)).abs() < 0.002, "B at {b3}");
    let forces_b = s.model.compare.as_ref().unwrap().forces[0].len();
    assert_eq!(
        forces_b, 3,
        "B's force history: one sample per pump since comparing"
    );

    // The frame: A, A's ghost, B and B's ghost, B 0.40 m along +X of where B's IK puts it.
    s.build_frame(&mut frame, &binding, &layers);
    assert_eq!(frame.extra_hands.len(), 3);
    let mut alone = FrameDesc::default();
    let mut posers = graspxr::render::frame::HandPosers::default();
    let b_rec = *s.compare_record().unwrap();
    alone.build_takes(&binding, &mut posers, &b_rec, None, &Layers::default());
    let shift = hand_centre(&frame.extra_hands[1]) - hand_centre(alone.hand.as_ref().unwrap());
    assert!(
        (shift - glam::Vec3::new(COMPARE_OFFSET_M as f32, 0.0, 0.0)).length() < 1e-3,
        "B's hand drawn {shift} from where its record puts it"
    );
    assert!(frame.extra_hands[0].alpha < 1.0 && frame.extra_hands[2].alpha < 1.0);

    // Stop comparing: A alone, its own duration.
    s.apply(vec![UiAction::StopCompare]);
    s.pump(0.0);
    assert!(s.model.compare.is_none() && s.compare_record().is_none());
    let r = s.model.replay.unwrap();
    assert!((r.duration_s - da).abs() < 1e-9 && r.position_s <= da);
    s.build_frame(&mut frame, &binding, &layers);
    assert_eq!(frame.extra_hands.len(), 1, "A and its ghost again");

    // Live again: no ghost hand, whatever the overlay says.
    s.close_review();
    s.pump(0.0);
    s.build_frame(&mut frame, &binding, &layers);
    assert!(frame.hand.is_some() && frame.extra_hands.is_empty());
    s.stop().unwrap();
    let _ = std::fs::remove_dir_all(&opts.takes_dir);
}

/// `run --samples FILE`: the file's samples are in the panel from the start and their model
/// reaches the loop; a file for an object the scene lacks stops the start with one line.
#[test]
fn a_sample_file_given_at_start_shapes_the_hand() {
    use graspxr::grasp::adapt::{FingerSample, FingerSamples, SampleLibrary, ShapingSample};
    let mut opts = options("samples");
    std::fs::create_dir_all(&opts.takes_dir).unwrap();
    let prior = Morphology::Tripod.default_shape();
    let mut lib = SampleLibrary::new("block-100g", "tripod", prior);
    let fingers: Vec<FingerSample> = prior
        .fingers()
        .iter()
        .map(|f| FingerSample {
            rho: 0.0,
            phi: f.phi + 0.1,
            z: 0.0,
        })
        .collect();
    lib.insert(
        ShapingSample {
            context: DVec3::new(0.0, 0.0, 0.0),
            fingers: FingerSamples::from_fingers(&fingers).unwrap(),
        },
        1.0,
    )
    .unwrap();
    let path = opts.takes_dir.join("lib.json");
    lib.save(&path).unwrap();
    opts.samples = Some(path.clone());
    let mut s = LiveSession::start(&opts).unwrap();
    let k = s.model.selected_object;
    assert_eq!(s.model.samples[k].0, "block-100g");
    assert_eq!(s.model.samples[k].1.len(), 1);
    s.apply(vec![UiAction::SetAdaptation(true)]);
    wait_until(&mut s, "the file's model on the loop", |s| {
        s.latest().output.adapted_object == Some(k)
    });
    drop(s);

    lib.object = "teapot".into();
    lib.save(&path).unwrap();
    let e = LiveSession::start(&opts)
        .err()
        .expect("no teapot in the scene")
        .to_string();
    assert!(
        e.contains("lib.json") && e.contains("teapot") && !e.contains('\n'),
        "{e}"
    );
}
