//! Scripted headset input through the real OpenXR path: tracked fingertips grasp and lift
//! the block, the controller vibrates only in contact, and the panel quad takes a click.

mod xr_common;
use glam::{DQuat, DVec3};
use graspxr::xr::panel_quad::PanelQuad;
use xr_common::*;

/// `pace = "free"`: script time advances one display period per frame, so presses and poses
/// land on the same frames however slowly software rendering runs on a loaded machine.
const DISPLAY: &str = r#"
[display]
width = 160
height = 160
rate_hz = 30.0
fov_deg = 90.0
ipd_m = 0.063
pace = "free"
"#;

/// block-100g of lift-block.toml sits at world (−0.08, 0.025, 0), 5 cm wide.
const BLOCK: [f64; 3] = [-0.08, 0.025, 0.0];

fn rise(run: &Run, object: &str) -> f64 {
    run.report["object_rise_m"]
        .as_array()
        .expect("object_rise_m")
        .iter()
        .find(|o| o[0] == object)
        .and_then(|o| o[1].as_f64())
        .unwrap_or_else(|| panic!("no {object} in {}", run.report))
}

#[test]
fn tracked_thumb_and_index_tips_grasp_and_lift_the_block() {
    let c = stage(BLOCK);
    // Open either side of the block, close 7 mm into it, lift 12 cm, hold.
    let key = |t: f64, half: f64, up: f64| {
        let thumb = [c[0] - half, c[1] + up, c[2]];
        let index = [c[0] + half, c[1] + up, c[2]];
        let wrist = [c[0], c[1] + up + 0.04, c[2] + 0.09];
        format!(
            "[[hands.right]]\nt = {t}\nwrist = {}\nthumb_tip = {}\nindex_tip = {}\ntracked = true\n",
            v3(wrist),
            v3(thumb),
            v3(index)
        )
    };
    let mut script = format!("{DISPLAY}\n[session]\nexit_request_at = 4.6\n");
    for (t, half, up) in [
        (0.0, 0.06, 0.0),
        (0.8, 0.06, 0.0),
        (1.5, 0.018, 0.0),
        (2.0, 0.018, 0.0),
        (3.0, 0.018, 0.12),
        (4.6, 0.018, 0.12),
    ] {
        script.push_str(&key(t, half, up));
    }
    let run = run_headset(
        "xr-hands-lift",
        &script,
        &["--device", "xr-hands", "--hand", "pinch"],
    );
    assert_eq!(run.report["device"], "xr-hands");
    assert_eq!(run.report["hand_tracking"], true);
    let lifted = rise(&run, "block-100g");
    assert!(
        lifted > 0.08,
        "the block rose {lifted:.3} m (fingers lifted 0.12 m)\n{}",
        run.report
    );
    // The other block was not disturbed.
    assert!(rise(&run, "block-300g").abs() < 0.005);
    assert!(run.validation_errors().is_empty(), "{}", run.text);
}

#[test]
fn the_controller_vibrates_only_while_a_finger_is_in_contact() {
    let c = stage(BLOCK);
    // The pinch centre is 5 cm ahead (−Z) of the grip: put it on the block's centre.
    let grip = [c[0], c[1], c[2] + 0.05];
    let mut script = format!("{DISPLAY}\n[session]\nexit_request_at = 3.8\n");
    for (t, trigger) in [
        (0.0, 0.0),
        (1.0, 0.0),
        (1.5, 0.7),
        (2.5, 0.7),
        (3.0, 0.0),
        (3.8, 0.0),
    ] {
        script.push_str(&format!(
            "[[controllers.right]]\nt = {t}\ngrip = {}\ntrigger = {trigger}\n",
            v3(grip)
        ));
    }
    let run = run_headset(
        "xr-vibration",
        &script,
        &["--device", "xr-controllers", "--hand", "pinch"],
    );
    let contact: Vec<u64> = run.report["contact_frames"]
        .as_array()
        .unwrap()
        .iter()
        .filter_map(|f| f.as_u64())
        .collect();
    assert!(contact.len() > 20, "{} frames in contact", contact.len());
    let events = run.events();
    let haptic: Vec<u64> = events
        .iter()
        .filter(|e| e["event"] == "haptic" && e["hand"] == "right")
        .filter_map(|e| e["frame"].as_u64())
        .collect();
    assert!(haptic.len() > 10, "{} vibration requests", haptic.len());
    // Every request falls on (or one frame beside) a frame with a finger in contact.
    let near_contact = |f: u64| contact.iter().any(|&c| c.abs_diff(f) <= 1);
    let stray: Vec<u64> = haptic
        .iter()
        .copied()
        .filter(|&f| !near_contact(f))
        .collect();
    assert!(
        stray.is_empty(),
        "vibration without contact at frames {stray:?}"
    );
    // Amplitudes are in (0, 1], and it is stopped once the fingers open.
    for e in events.iter().filter(|e| e["event"] == "haptic") {
        let a = e["amplitude"].as_f64().unwrap();
        assert!(a > 0.0 && a <= 1.0, "{e}");
    }
    let last_contact = *contact.last().unwrap();
    assert!(
        events
            .iter()
            .any(|e| e["event"] == "haptic_stop" && e["frame"].as_u64().unwrap() >= last_contact),
        "no haptic_stop after the last contact (frame {last_contact})"
    );
    assert!(run.validation_errors().is_empty(), "{}", run.text);
}

/// The aim pose at `from` pointing its −Z at `target`, as script text.
fn aim_at(from: DVec3, target: DVec3) -> (String, String) {
    let q = DQuat::from_rotation_arc(DVec3::NEG_Z, (target - from).normalize());
    (
        v3(from.to_array()),
        format!("[{:.6}, {:.6}, {:.6}, {:.6}]", q.x, q.y, q.z, q.w),
    )
}

#[test]
fn the_panel_quad_responds_to_a_scripted_pointer_click() {
    // First learn where the panel's controls are (the report lists them in panel pixels).
    let probe = run_headset(
        "xr-panel-probe",
        DISPLAY,
        &["--device", "xr-controllers", "--exit-after-frames", "5"],
    );
    let widgets = probe.report["widgets"].as_array().expect("widgets").clone();
    let rect = |label: &str| -> Option<[f32; 4]> {
        widgets.iter().find(|w| w[0] == label).map(|w| {
            let r = &w[1];
            [0, 1, 2, 3].map(|i| r[i].as_f64().unwrap() as f32)
        })
    };
    // The thumb's σ slider (first on the panel): a click a tenth along its track sets σ
    // near the low end of its 0.05–1.5 range.
    let [x0, y0, _x1, y1] = rect("σ thumb").expect("the σ thumb slider is listed");
    let panel = PanelQuad::default();
    assert!(
        y1 < panel.pixels[1] as f32,
        "the slider is below the fold: {y0}..{y1}"
    );
    let target = panel.point_at_pixel([x0 + 20.0, (y0 + y1) / 2.0]);
    let from = DVec3::new(0.05, 1.15, 0.1);
    let (pos, rot) = aim_at(from, target);
    let mut script = format!("{DISPLAY}\n[session]\nexit_request_at = 2.4\n");
    for (t, trigger) in [
        (0.0, 0.0),
        (0.99, 0.0),
        (1.0, 1.0),
        (1.5, 1.0),
        (1.51, 0.0),
        (2.4, 0.0),
    ] {
        script.push_str(&format!(
            "[[controllers.right]]\nt = {t}\ngrip = {pos}\ngrip_orientation = {rot}\naim = {pos}\naim_orientation = {rot}\ntrigger = {trigger}\n"
        ));
    }
    let run = run_headset("xr-panel-click", &script, &["--device", "xr-controllers"]);
    let actions: Vec<String> = run.report["ui_actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| a.as_str().unwrap_or("").to_string())
        .collect();
    assert!(
        actions.iter().any(|a| a.starts_with("SetShape")),
        "the click set no shape: {actions:?}"
    );
    let sigma = run.report["theta_sigma"][0].as_f64().unwrap();
    let before = probe.report["theta_sigma"][0].as_f64().unwrap();
    assert!((before - 0.5).abs() < 1e-9, "σ thumb started at {before}");
    assert!(
        sigma < 0.35,
        "σ thumb {sigma} after a click near the low end"
    );
    // The other fingers' σ are untouched.
    for f in 1..run.report["theta_sigma"].as_array().unwrap().len() {
        assert_eq!(run.report["theta_sigma"][f], probe.report["theta_sigma"][f]);
    }
    // Nothing is clicked without the trigger: the probe run saw no actions.
    assert_eq!(probe.report["ui_actions"], serde_json::json!([]));
}

#[test]
fn the_a_button_records_a_take_and_stops_it() {
    // Presses are held 0.4 s: a button is read at xrSyncActions, once per frame, and a
    // loaded 2-core machine may show only a few frames per second.
    let mut script = format!("{DISPLAY}\n[session]\nexit_request_at = 3.0\n");
    for (t, pressed) in [
        (0.0, false),
        (0.5, true),
        (0.9, false),
        (1.8, true),
        (2.2, false),
        (3.0, false),
    ] {
        let buttons = if pressed { "[\"a\"]" } else { "[]" };
        script.push_str(&format!(
            "[[controllers.right]]\nt = {t}\ngrip = [0.3, 1.0, -0.1]\nbuttons = {buttons}\n"
        ));
    }
    let run = run_headset("xr-record", &script, &["--device", "xr-controllers"]);
    assert_eq!(run.report["recording"], false, "the second press stops it");
    let takes_dir = run.out_dir.parent().unwrap().join("takes");
    let takes: Vec<_> = std::fs::read_dir(&takes_dir)
        .unwrap_or_else(|e| panic!("{}: {e}", takes_dir.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "gxtake"))
        .collect();
    assert_eq!(takes.len(), 1, "{takes:?}");
    let take = graspxr::take::format::Take::open(&takes[0]).expect("a valid take");
    let seconds = take.frames.last().unwrap().time_s - take.frames[0].time_s;
    // Pressed at 0.5 s and 1.8 s of script time, 39 frames apart (pace "free", 30 Hz). The
    // loop runs on the wall clock, so the take lasts the wall time of those frames: not
    // empty, and recorded at the loop's rate without gaps.
    assert!(seconds > 0.1, "{seconds:.2} s recorded");
    assert!(
        take.frames.len() as f64 > seconds * 1000.0,
        "{} frames",
        take.frames.len()
    );
}

#[test]
fn a_tracked_index_tip_pokes_the_panel() {
    let probe = run_headset(
        "xr-poke-probe",
        DISPLAY,
        &["--device", "xr-hands", "--exit-after-frames", "5"],
    );
    let w = probe.report["widgets"]
        .as_array()
        .unwrap()
        .iter()
        .find(|w| w[0] == "σ thumb")
        .expect("the σ thumb slider is listed")[1]
        .clone();
    let r = [0, 1, 2, 3].map(|i| w[i].as_f64().unwrap() as f32);
    let panel = PanelQuad::default();
    let on = panel.point_at_pixel([r[0] + 20.0, (r[1] + r[3]) / 2.0]);
    let normal = panel.pose.transform_vector(DVec3::Z);
    // In front of the panel, then touching it (4 mm in front), then back.
    let mut script = format!("{DISPLAY}\n[session]\nexit_request_at = 2.4\n");
    for (t, out) in [
        (0.0, 0.06),
        (0.9, 0.06),
        (1.0, 0.004),
        (1.5, 0.004),
        (1.6, 0.06),
        (2.4, 0.06),
    ] {
        let index = on + normal * out;
        let thumb = index + DVec3::new(-0.03, -0.02, 0.02);
        let wrist = index + DVec3::new(0.02, -0.03, 0.10);
        script.push_str(&format!(
            "[[hands.right]]\nt = {t}\nwrist = {}\nthumb_tip = {}\nindex_tip = {}\n",
            v3(wrist.to_array()),
            v3(thumb.to_array()),
            v3(index.to_array())
        ));
    }
    let run = run_headset("xr-poke", &script, &["--device", "xr-hands"]);
    let sigma = run.report["theta_sigma"][0].as_f64().unwrap();
    assert!(
        sigma < 0.35,
        "σ thumb {sigma} after a poke near the slider's low end\n{}",
        run.report
    );
    assert!(
        probe.report["theta_sigma"][0].as_f64().unwrap() > 0.49,
        "σ thumb changed without a poke"
    );
}

#[test]
fn the_thumbstick_scrolls_the_panel_under_the_aim_ray() {
    let panel = PanelQuad::default();
    let target = panel.point_at_pixel([340.0, 480.0]);
    let from = DVec3::new(0.05, 1.15, 0.1);
    let (pos, rot) = aim_at(from, target);
    let mut script = format!("{DISPLAY}\n[session]\nexit_request_at = 2.4\n");
    for (t, y) in [
        (0.0, 0.0),
        (0.8, 0.0),
        (0.81, -1.0),
        (1.8, -1.0),
        (1.81, 0.0),
        (2.4, 0.0),
    ] {
        script.push_str(&format!(
            "[[controllers.right]]\nt = {t}\ngrip = {pos}\ngrip_orientation = {rot}\naim = {pos}\naim_orientation = {rot}\nthumbstick = [0.0, {y}]\n"
        ));
    }
    let run = run_headset("xr-scroll", &script, &["--device", "xr-controllers"]);
    let top = |r: &serde_json::Value| -> f64 {
        r["widgets"]
            .as_array()
            .unwrap()
            .iter()
            .find(|w| w[0] == "σ thumb")
            .map(|w| w[1][1].as_f64().unwrap())
            .expect("σ thumb listed")
    };
    // ~1 s at full deflection, 600 points/s at 2 px per point: far more than 200 px.
    let probe = run_headset(
        "xr-scroll-probe",
        DISPLAY,
        &["--device", "xr-controllers", "--exit-after-frames", "5"],
    );
    let moved = top(&probe.report) - top(&run.report);
    assert!(
        moved > 200.0,
        "the slider moved up {moved:.0} px only: {}",
        run.report["widgets"]
    );
    assert_eq!(
        run.report["ui_actions"],
        serde_json::json!([]),
        "scrolling clicked something"
    );
}
