//! What the runtime received: both eyes show the hand where its fingertips are, with the
//! disparity of its depth, read from the runtime's own captures of the submitted layers.

mod xr_common;
use glam::{DQuat, DVec3};
use xr_common::*;

const W: u32 = 256;

/// Pixel of a world point in an eye described by the report (stage pose, fov), with the
/// world placed in the stage as the report says. Independent of the app's projection code:
/// a pinhole through the fov's tangents.
fn project(
    eye: &serde_json::Value,
    world_from_stage: &[f64],
    p_world: DVec3,
) -> Option<(f64, f64)> {
    let f = |v: &serde_json::Value, i: usize| v[i].as_f64().unwrap();
    let pos = DVec3::new(
        f(&eye["position"], 0),
        f(&eye["position"], 1),
        f(&eye["position"], 2),
    );
    let o = &eye["orientation"];
    let rot = DQuat::from_xyzw(f(o, 0), f(o, 1), f(o, 2), f(o, 3)).normalize();
    let shift = DVec3::new(
        world_from_stage[0],
        world_from_stage[1],
        world_from_stage[2],
    );
    let p_stage = p_world - shift; // the placement is a pure translation by default
    let local = rot.inverse() * (p_stage - pos);
    if local.z >= 0.0 {
        return None;
    }
    let (tx, ty) = (local.x / -local.z, local.y / -local.z);
    let fov = &eye["fov"];
    let (l, r, u, d) = (
        f(fov, 0).tan(),
        f(fov, 1).tan(),
        f(fov, 2).tan(),
        f(fov, 3).tan(),
    );
    Some(((tx - l) / (r - l) * W as f64, (u - ty) / (u - d) * W as f64))
}

fn png(path: &std::path::Path) -> Vec<u8> {
    let (w, h, px) = graspxr::render::output::read_png(path).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!((w, h), (W, W), "{}", path.display());
    px
}

#[test]
fn both_eyes_show_the_hand_at_its_fingertips_with_the_right_disparity() {
    // The right controller holds the open hand still in view until 1.2 s, then moves it far
    // out of view: the difference of a capture from each phase is the hand.
    let here = [0.0, 1.0, -0.2];
    let away = [2.5, 1.0, -0.2];
    let mut script = format!(
        "[display]\nwidth = {W}\nheight = {W}\nrate_hz = 90.0\nfov_deg = 90.0\nipd_m = 0.063\npace = \"free\"\n\
         [[hmd]]\nt = 0.0\nposition = [0.0, 1.45, 0.35]\nlook_at = [0.0, 1.0, -0.2]\n\
         [session]\nexit_request_at = 2.6\n[capture]\nevery = 4\n"
    );
    for (t, p) in [(0.0, here), (1.2, here), (1.3, away), (2.6, away)] {
        script.push_str(&format!(
            "[[controllers.right]]\nt = {t}\ngrip = {}\n",
            v3(p)
        ));
    }
    let run = run_headset(
        "xr-eyes",
        &script,
        &["--device", "xr-controllers", "--hand", "pinch"],
    );
    let events = run.events();
    let time_of = |frame: u64| {
        events
            .iter()
            .find(|e| e["event"] == "end_frame" && e["frame"] == frame)
            .and_then(|e| e["t_s"].as_f64())
    };
    // Captured frames with their script times.
    let mut shots: Vec<(u64, f64)> = std::fs::read_dir(&run.out_dir)
        .unwrap()
        .filter_map(|e| {
            let name = e.ok()?.file_name().to_string_lossy().into_owned();
            let n: u64 = name
                .strip_prefix("frame-")?
                .strip_suffix("-view0.png")?
                .parse()
                .ok()?;
            Some((n, time_of(n)?))
        })
        .collect();
    shots.sort_by_key(|s| s.0);
    let with = shots
        .iter()
        .rev()
        .find(|s| s.1 > 0.4 && s.1 < 1.15)
        .expect("a capture with the hand");
    let without = shots
        .iter()
        .rev()
        .find(|s| s.1 > 1.6)
        .expect("a capture without it");
    let eyes = run.report["eyes"].as_array().expect("eyes").clone();
    let placement: Vec<f64> = run.report["world_from_stage"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    // The fingertips as the loop last placed them are where the hand was (the grasper
    // followed the controller; after it left, compliant tips are away too) — so take the
    // tips from the controller pose instead: ±aperture/2 along X, 5 cm ahead of the grip.
    let centre_world = DVec3::new(here[0], here[1] - 0.80, here[2] + 0.35 - 0.05);
    let tips = [
        centre_world - DVec3::X * 0.05,
        centre_world + DVec3::X * 0.05,
    ];
    let mut centroid_x = [0.0f64; 2];
    let mut expected_x = [0.0f64; 2];
    for v in 0..2 {
        let a = png(&run.out_dir.join(format!("frame-{:05}-view{v}.png", with.0)));
        let b = png(&run
            .out_dir
            .join(format!("frame-{:05}-view{v}.png", without.0)));
        let mask: Vec<bool> = a
            .chunks(4)
            .zip(b.chunks(4))
            .map(|(p, q)| (0..3).map(|i| p[i].abs_diff(q[i]) as u32).sum::<u32>() > 24)
            .collect();
        let count = mask.iter().filter(|m| **m).count();
        assert!(
            count > 100,
            "eye {v}: only {count} pixels changed when the hand left"
        );
        let (mut sx, mut n) = (0.0, 0.0);
        for (i, m) in mask.iter().enumerate() {
            if *m {
                sx += (i as u32 % W) as f64;
                n += 1.0;
            }
        }
        centroid_x[v] = sx / n;
        // The hand covers each fingertip's pixel (within 4 px).
        for tip in tips {
            let (x, y) = project(&eyes[v], &placement, tip).expect("in front of the eye");
            let near = (-4i32..=4).any(|dy| {
                (-4i32..=4).any(|dx| {
                    let (px, py) = (x as i32 + dx, y as i32 + dy);
                    px >= 0
                        && py >= 0
                        && (px as u32) < W
                        && (py as u32) < W
                        && mask[(py as u32 * W + px as u32) as usize]
                })
            });
            assert!(
                near,
                "eye {v}: no hand pixel near the fingertip's projection ({x:.1}, {y:.1})"
            );
            expected_x[v] += x / 2.0;
        }
    }
    // Disparity: the left eye sees the hand further right than the right eye does, by the
    // pinhole's f · IPD / depth.
    let measured = centroid_x[0] - centroid_x[1];
    let expected = expected_x[0] - expected_x[1];
    assert!(expected > 3.0, "expected disparity {expected:.2} px");
    assert!(
        (measured - expected).abs() < 2.0,
        "disparity {measured:.2} px, the fingertips' is {expected:.2} px"
    );
    assert!(run.validation_errors().is_empty(), "{}", run.text);
}
