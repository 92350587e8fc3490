//! Input from the script: hand joints, controller actions for the bound profile,
//! haptics in the event log, and session loss.

mod common;

use common::*;
use openxr as xr;

const SCRIPT: &str = r#"
[display]
width = 32
height = 32
rate_hz = 100.0
pace = "free"

[session]
loss_pending_at = 0.5

[[hands.right]]
t = 0.0
wrist = [0.05, 1.0, -0.1]
thumb_tip = [0.03, 0.98, -0.19]
index_tip = [0.06, 0.98, -0.21]

[[hands.right]]
t = 0.2
wrist = [0.15, 1.2, -0.1]
thumb_tip = [0.13, 1.18, -0.19]
index_tip = [0.16, 1.18, -0.21]

[[hands.left]]
t = 0.0
wrist = [-0.1, 1.0, -0.1]
tracked = false

[[controllers.right]]
t = 0.0
grip = [0.2, 1.0, -0.1]
trigger = 0.0

[[controllers.right]]
t = 0.2
grip = [0.4, 1.0, -0.1]
trigger = 1.0
buttons = ["a"]
"#;

fn close(a: xr::Vector3f, b: [f32; 3]) -> bool {
    (a.x - b[0]).abs() < 1e-5 && (a.y - b[1]).abs() < 1e-5 && (a.z - b[2]).abs() < 1e-5
}

#[test]
fn hands_actions_haptics_and_loss() {
    let _g = serial();
    let dir = setup("input", Some(SCRIPT));
    let out = dir.join("out");
    let mut app = start(&all_exts());
    let i = &app.instance;
    let right = i.string_to_path("/user/hand/right").unwrap();
    let left = i.string_to_path("/user/hand/left").unwrap();
    let set = i.create_action_set("main", "Main", 0).unwrap();
    let trigger = set
        .create_action::<f32>("trigger", "Trigger", &[left, right])
        .unwrap();
    let a = set.create_action::<bool>("a", "A", &[]).unwrap();
    let grip = set
        .create_action::<xr::Posef>("grip", "Grip", &[right])
        .unwrap();
    let haptic = set
        .create_action::<xr::Haptic>("haptic", "Haptic", &[])
        .unwrap();
    // Bindings for another profile must not bind anything.
    i.suggest_interaction_profile_bindings(
        i.string_to_path("/interaction_profiles/khr/simple_controller")
            .unwrap(),
        &[xr::Binding::new(
            &a,
            i.string_to_path("/user/hand/right/input/select/click")
                .unwrap(),
        )],
    )
    .unwrap();
    i.suggest_interaction_profile_bindings(
        i.string_to_path("/interaction_profiles/oculus/touch_controller")
            .unwrap(),
        &[
            xr::Binding::new(
                &trigger,
                i.string_to_path("/user/hand/right/input/trigger/value")
                    .unwrap(),
            ),
            xr::Binding::new(
                &a,
                i.string_to_path("/user/hand/right/input/a/click").unwrap(),
            ),
            xr::Binding::new(
                &grip,
                i.string_to_path("/user/hand/right/input/grip/pose")
                    .unwrap(),
            ),
            xr::Binding::new(
                &haptic,
                i.string_to_path("/user/hand/right/output/haptic").unwrap(),
            ),
        ],
    )
    .unwrap();
    app.session.attach_action_sets(&[&set]).unwrap();
    let stage = app
        .session
        .create_reference_space(xr::ReferenceSpaceType::STAGE, xr::Posef::IDENTITY)
        .unwrap();
    let grip_space = grip
        .create_space(&app.session, right, xr::Posef::IDENTITY)
        .unwrap();
    let rh = app.session.create_hand_tracker(xr::Hand::RIGHT).unwrap();
    let lh = app.session.create_hand_tracker(xr::Hand::LEFT).unwrap();

    let mut running = false;
    let mut lost = false;
    let mut saw_profile_event = false;
    let mut checked = (false, false);
    for _ in 0..200 {
        let mut buf = xr::EventDataBuffer::new();
        while let Some(e) = app.instance.poll_event(&mut buf).unwrap() {
            match e {
                xr::Event::SessionStateChanged(s) if s.state() == xr::SessionState::READY => {
                    app.session
                        .begin(xr::ViewConfigurationType::PRIMARY_STEREO)
                        .unwrap();
                    running = true;
                }
                xr::Event::SessionStateChanged(s)
                    if s.state() == xr::SessionState::LOSS_PENDING =>
                {
                    lost = true
                }
                xr::Event::InteractionProfileChanged(_) => saw_profile_event = true,
                _ => {}
            }
        }
        if lost {
            break;
        }
        if !running {
            continue;
        }
        let fs = app.waiter.wait().unwrap();
        app.stream.begin().unwrap();
        app.stream
            .end(
                fs.predicted_display_time,
                xr::EnvironmentBlendMode::OPAQUE,
                &[],
            )
            .unwrap();
        app.session
            .sync_actions(&[xr::ActiveActionSet::new(&set)])
            .unwrap();
        let t = fs.predicted_display_time;
        let tr = trigger.state(&app.session, xr::Path::NULL).unwrap();
        let ab = a.state(&app.session, xr::Path::NULL).unwrap();
        let joints = stage.locate_hand_joints(&rh, t).unwrap();
        let script_t = script_time(&out, t);
        if (script_t - 0.10).abs() < 1e-9 {
            checked.0 = true;
            assert!(tr.is_active, "trigger bound for the right hand");
            assert!(
                (tr.current_state - 0.5).abs() < 1e-6,
                "trigger midway: {}",
                tr.current_state
            );
            assert!(tr.changed_since_last_sync);
            assert!(ab.is_active && !ab.current_state, "a steps at t=0.2");
            let j = joints.expect("right hand tracked");
            assert!(
                close(
                    j[xr::HandJointEXT::THUMB_TIP].pose.position,
                    [0.08, 1.08, -0.19]
                ),
                "{:?}",
                j[5].pose.position
            );
            assert!(close(
                j[xr::HandJointEXT::INDEX_TIP].pose.position,
                [0.11, 1.08, -0.21]
            ));
            assert!(close(
                j[xr::HandJointEXT::WRIST].pose.position,
                [0.10, 1.1, -0.1]
            ));
            assert!(
                j[xr::HandJointEXT::INDEX_TIP]
                    .location_flags
                    .contains(xr::SpaceLocationFlags::POSITION_TRACKED)
            );
            assert!(
                stage.locate_hand_joints(&lh, t).unwrap().is_none(),
                "left hand untracked"
            );
            let g = grip_space.locate(&stage, t).unwrap();
            assert!(
                g.location_flags
                    .contains(xr::SpaceLocationFlags::POSITION_VALID)
            );
            assert!(
                close(g.pose.position, [0.3, 1.0, -0.1]),
                "grip midway: {:?}",
                g.pose.position
            );
            let touch = app
                .instance
                .string_to_path("/interaction_profiles/oculus/touch_controller")
                .unwrap();
            assert_eq!(
                app.session.current_interaction_profile(right).unwrap(),
                touch
            );
            assert_eq!(
                app.session.current_interaction_profile(left).unwrap(),
                xr::Path::NULL,
                "nothing bound for the left hand"
            );
            haptic
                .apply_feedback(
                    &app.session,
                    xr::Path::NULL,
                    &xr::HapticVibration::new()
                        .amplitude(0.4)
                        .duration(xr::Duration::from_nanos(20_000_000))
                        .frequency(160.0),
                )
                .unwrap();
            haptic.stop_feedback(&app.session, xr::Path::NULL).unwrap();
            // The action has no subaction paths: naming one is an error (spec).
            assert_eq!(
                haptic.stop_feedback(&app.session, right).err(),
                Some(xr::sys::Result::ERROR_PATH_UNSUPPORTED)
            );
        }
        if (script_t - 0.30).abs() < 1e-9 {
            checked.1 = true;
            assert_eq!(tr.current_state, 1.0);
            assert!(ab.current_state && ab.is_active, "a pressed after t=0.2");
            let j = joints.unwrap();
            assert!(
                close(
                    j[xr::HandJointEXT::THUMB_TIP].pose.position,
                    [0.13, 1.18, -0.19]
                ),
                "held after the last keyframe"
            );
        }
    }
    assert!(
        checked.0 && checked.1,
        "sampled midway and after: {checked:?}"
    );
    assert!(
        saw_profile_event,
        "XrEventDataInteractionProfileChanged after attach"
    );
    assert!(lost, "LOSS_PENDING at t = 0.5");
    assert_eq!(
        app.session.current_interaction_profile(right).err(),
        Some(xr::sys::Result::ERROR_SESSION_LOST)
    );
    assert_eq!(
        app.waiter.wait().err(),
        Some(xr::sys::Result::ERROR_SESSION_LOST),
        "calls after loss"
    );
    assert_eq!(VK_ERRORS.load(std::sync::atomic::Ordering::SeqCst), 0);

    let ev = events(&out);
    let h: Vec<&serde_json::Value> = ev.iter().filter(|e| e["event"] == "haptic").collect();
    assert_eq!(h.len(), 1, "{ev:?}");
    assert_eq!(h[0]["hand"], "right");
    assert!((h[0]["amplitude"].as_f64().unwrap() - 0.4).abs() < 1e-6);
    assert_eq!(h[0]["duration_ns"], 20_000_000);
    assert!(
        ev.iter()
            .any(|e| e["event"] == "haptic_stop" && e["hand"] == "right")
    );
    assert!(ev.iter().any(|e| e["event"] == "profile"
        && e["hand"] == "right"
        && e["profile"] == "/interaction_profiles/oculus/touch_controller"));
    assert!(
        !ev.iter()
            .any(|e| e["event"] == "profile" && e["hand"] == "left")
    );
    assert!(
        ev.iter()
            .any(|e| e["event"] == "state" && e["state"] == "LOSS_PENDING")
    );
    drop((grip_space, stage, rh, lh));
    app.destroy();
}

/// XrTime of the session's begin: display time of frame 0 minus one period.
fn first_time(out: &std::path::Path) -> i64 {
    let ev = events(out);
    ev.iter()
        .find(|e| e["event"] == "end_frame")
        .and_then(|e| e["display_time_ns"].as_i64())
        .map_or(i64::MAX, |t| t - 10_000_000)
}

/// Script time of an XrTime, from the first logged frame (free pacing: frame 0 at 0.01 s).
fn script_time(out: &std::path::Path, t: xr::Time) -> f64 {
    let begin = first_time(out);
    if begin == i64::MAX {
        return 0.01;
    }
    ((t.as_nanos() - begin) as f64 / 1e9 * 1e6).round() / 1e6
}
