//! The headless main job end to end: `graspxr demo` on the paper's tasks (§6.2), asserted
//! with the numbers its summary reports.

use graspxr::app::demo::{self, DemoOptions};
use graspxr::grasp::shape::Morphology;
use graspxr::sim::Scene;
use graspxr::take::format::Take;
use std::path::{Path, PathBuf};

fn scenes() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes")
}

fn run(scene: &str, hand: Morphology, tag: &str) -> (demo::DemoReport, PathBuf) {
    let out = std::env::temp_dir().join(format!("graspxr-demo-{}-{tag}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = DemoOptions {
        scene: scenes().join(scene),
        hand: Some(hand),
        adapt: false,
        samples: None,
        realtime: false,
        out: out.clone(),
        rate_hz: 1500.0,
        haptics: true,
        progress: false,
    };
    (
        demo::run(&opts).unwrap_or_else(|e| panic!("{scene} {hand}: {e}")),
        out,
    )
}

fn validator_errors(glb: &Path) -> u64 {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    assert!(
        root.join("tools/node_modules/gltf-validator").exists(),
        "the Khronos glTF-Validator is missing: run scripts/test.sh (npm install --prefix tools)"
    );
    let out = std::process::Command::new("node")
        .arg(root.join("tools/gltf-validate.mjs"))
        .arg(glb)
        .output()
        .expect("node runs");
    let report: serde_json::Value = serde_json::from_slice(&out.stdout).expect("validator JSON");
    report["numErrors"].as_u64().expect("numErrors")
}

#[test]
fn human_and_tripod_lift_and_hold_the_100g_and_300g_blocks() {
    for (hand, tag) in [(Morphology::Human, "human"), (Morphology::Tripod, "tripod")] {
        let (report, out) = run("lift-block.toml", hand, tag);
        let s = &report.summary;
        assert_eq!(s.objects.len(), 2);
        for o in &s.objects {
            assert!(
                o.max_height_m >= 0.10,
                "{hand}: {} lifted only {:.3} m",
                o.name,
                o.max_height_m
            );
            assert!(o.held_s >= 2.0, "{hand}: {} held {:.2} s", o.name, o.held_s);
            assert!(
                o.slip_mm <= 5.0,
                "{hand}: {} slipped {:.2} mm",
                o.name,
                o.slip_mm
            );
        }
        assert!(
            s.max_penetration_mm <= 0.5,
            "{hand}: penetration {} mm",
            s.max_penetration_mm
        );
        assert_eq!(s.nonfinite_events, 0);
        let hold = s.hold.as_ref().expect("hold summary");
        assert_eq!(hold.finger_normal_force_n.len(), hand.fingers());
        assert!(
            hold.grip_load_ratio.expect("the fingers touched the block") > 1.0,
            "grip must exceed load to hold: {:?}",
            hold.grip_load_ratio
        );

        // The outputs: take reads back whole, CSV at 100 Hz, GLB passes the validator.
        let take = Take::open(out.join("take.gxtake")).unwrap();
        assert!(!take.truncated);
        assert_eq!(take.frames.last().map(|r| r.time_s), Some(s.sim_seconds));
        let csv = std::fs::read_to_string(out.join("forces.csv")).unwrap();
        let rows = csv.lines().count() - 1;
        let expected = (s.sim_seconds * 100.0).floor() as usize + 1;
        assert!(
            rows.abs_diff(expected) <= 1,
            "{rows} CSV rows for {} s",
            s.sim_seconds
        );
        assert_eq!(validator_errors(&out.join("take.glb")), 0);
        if hand == Morphology::Human {
            imported_skin_animates_the_take(&take, &out);
        }
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(out.join("summary.json")).unwrap())
                .unwrap();
        for key in [
            "scene",
            "hand",
            "fingers",
            "adaptation",
            "rate_hz",
            "sim_seconds",
            "max_penetration_mm",
            "objects",
            "hold",
            "contact_onset_spread_ms",
            "nonfinite_events",
            "outputs",
        ] {
            assert!(json.get(key).is_some(), "summary.json lacks `{key}`");
        }
        let _ = std::fs::remove_dir_all(&out);
    }
}

/// The WebXR hand skin shipped in assets/hands animates a recorded human take: its exported GLB validates and
/// its fingertips follow the compliant tips (free wrist: the skin's proportions are not θ_d's).
fn imported_skin_animates_the_take(take: &Take, out: &Path) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands/generic-hand-right.glb");
    let rig = graspxr::hand::HandRig::from_gltf(&path).expect("import");
    let scene = Scene::load(&scenes().join("lift-block.toml")).unwrap();
    let world = graspxr::sim::World::new(&scene).unwrap();
    let glb = out.join("imported.glb");
    demo::export_animation_with_rig(take, &rig, graspxr::hand::WristMode::Free, &world, &glb)
        .expect("export with the imported skin");
    assert_eq!(validator_errors(&glb), 0);
    let frames = demo::hand_frames_with(take, &rig, 60.0, graspxr::hand::WristMode::Free);
    // Whole take, and the grasp (any finger in contact), where the tips matter most.
    let (mut all, mut grasp) = (Vec::new(), Vec::new());
    for (t, pose) in &frames {
        let r = take.frames.iter().find(|r| r.time_s >= *t - 1e-9).unwrap();
        let touching = r.output.contacts[..5].iter().any(|c| c.is_some());
        for f in 0..5 {
            let tip = rig.fingertip_world(pose, f).translation;
            let e = (tip - r.output.compliant[f].translation).length();
            all.push(e);
            if e > 2e-3 && std::env::var("SKINDBG").is_ok() {
                eprintln!(
                    "t {t:.3} finger {f} err {:.1} mm aperture {:.1} mm phase {}",
                    e * 1e3,
                    r.output.grasper.aperture * 1e3,
                    r.phase
                );
            }
            if touching {
                grasp.push(e);
            }
        }
    }
    let pct = |v: &mut Vec<f64>, q: usize| {
        v.sort_by(f64::total_cmp);
        v[(v.len() - 1) * q / 100]
    };
    let (p50, p99) = (pct(&mut all, 50), pct(&mut all, 99));
    let (g50, g99) = (pct(&mut grasp, 50), pct(&mut grasp, 99));
    println!(
        "imported skin tip error: whole take p50 {:.2} / p99 {:.2} mm; while touching p50 {:.2} / p99 {:.2} mm",
        p50 * 1e3,
        p99 * 1e3,
        g50 * 1e3,
        g99 * 1e3
    );
    assert!(!grasp.is_empty());
    assert!(
        p50 <= 1e-3 && p99 <= 1.5e-3 && g99 <= 1.5e-3,
        "tip error p50 {p50} p99 {p99}, while touching p99 {g99}"
    );
}

#[test]
fn scratch_keeps_a_light_contact() {
    // Task 2's one-finger hand (the scene's default) and a pinch.
    for hand in [Morphology::Finger, Morphology::Pinch] {
        let (report, out) = run("scratch.toml", hand, &format!("scratch-{hand}"));
        assert_eq!(report.summary.fingers, hand.fingers());
        let c = report
            .summary
            .surface_contact
            .as_ref()
            .expect("surface contact");
        assert!(
            c.contact_s >= 1.0,
            "{hand}: touched only {:.2} s",
            c.contact_s
        );
        assert!(
            c.mean_normal_force_n > 0.0 && c.mean_normal_force_n <= 0.5,
            "{hand}: mean {}",
            c.mean_normal_force_n
        );
        assert!(
            c.max_normal_force_n <= 1.0,
            "{hand}: max {}",
            c.max_normal_force_n
        );
        let _ = std::fs::remove_dir_all(&out);
    }
}

#[test]
fn tap_produces_a_force_spike_on_the_platform() {
    let (report, out) = run("tap.toml", Morphology::Human, "tap");
    let peak = report
        .summary
        .peak_contact_force_n
        .expect("contact force tracked");
    // The heavier block weighs 2.9 N; a tap is an impact well above any resting load.
    assert!(peak > 2.0 * 0.3 * 9.81, "peak {peak} N");
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn every_shipped_scene_runs_with_every_declared_hand() {
    for entry in std::fs::read_dir(scenes()).unwrap() {
        let path = entry.unwrap().path();
        if path.extension().and_then(|e| e.to_str()) != Some("toml") {
            continue;
        }
        let scene = Scene::load(&path).unwrap();
        for &hand in &scene.hands {
            let file = path.file_name().unwrap().to_str().unwrap();
            let (report, out) = run(file, hand, &format!("every-{}-{hand}", scene.name));
            let s = &report.summary;
            assert_eq!(s.fingers, hand.fingers());
            assert!(s.sim_seconds > 1.0);
            assert_eq!(s.nonfinite_events, 0, "{file} {hand}");
            assert!(
                s.max_penetration_mm < 2.0,
                "{file} {hand}: {} mm",
                s.max_penetration_mm
            );
            // Every declared hand does the scene's task: targets go up and stay in the hand.
            if scene.task.kind != graspxr::sim::TaskKind::Scratch {
                for name in &scene.task.targets {
                    let o = s.objects.iter().find(|o| &o.name == name).unwrap();
                    let need = if scene.task.kind == graspxr::sim::TaskKind::Lift {
                        scene.task.lift_height_m
                    } else {
                        0.05
                    };
                    assert!(
                        o.max_height_m >= need,
                        "{file} {hand}: {name} rose {:.3} m of {need}",
                        o.max_height_m
                    );
                    assert!(
                        o.slip_mm <= 5.0,
                        "{file} {hand}: {name} slipped {} mm",
                        o.slip_mm
                    );
                }
            }
            let _ = std::fs::remove_dir_all(&out);
        }
    }
}

#[test]
fn a_hand_the_scene_does_not_declare_is_refused_in_one_line() {
    let opts = DemoOptions {
        scene: scenes().join("scratch.toml"),
        hand: Some(Morphology::Claw),
        adapt: false,
        samples: None,
        realtime: false,
        out: std::env::temp_dir().join("graspxr-demo-refused"),
        rate_hz: 1500.0,
        haptics: true,
        progress: false,
    };
    let e = demo::run(&opts).err().expect("refused").to_string();
    assert!(
        e.contains("scratch.toml") && e.contains("--hand") && !e.contains('\n'),
        "{e}"
    );
}

#[test]
fn adaptation_samples_a_first_grasp_and_shapes_the_recorded_one() {
    let out = std::env::temp_dir().join(format!("graspxr-demo-{}-adapt", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = DemoOptions {
        scene: scenes().join("hourglass.toml"),
        hand: Some(Morphology::Tripod),
        adapt: true,
        samples: None,
        realtime: false,
        out: out.clone(),
        rate_hz: 1500.0,
        haptics: true,
        progress: false,
    };
    let report = demo::run(&opts).unwrap();
    assert!(report.summary.adaptation);
    let set = graspxr::grasp::adapt::SampleSet::load(out.join("samples-hourglass.json")).unwrap();
    assert!(!set.samples.is_empty(), "no shaping samples were taken");
    assert_eq!(set.prior.n, 3);
    // The recorded take was shaped by the GPR: θ departs from θ_d somewhere near the object.
    let take = Take::open(out.join("take.gxtake")).unwrap();
    let prior = Morphology::Tripod.default_shape();
    let departed = take.frames.iter().any(|r| {
        r.output
            .theta
            .fingers()
            .iter()
            .zip(prior.fingers())
            .any(|(a, b)| (a.phi - b.phi).abs() > 1e-4 || (a.rho - b.rho).abs() > 1e-5)
    });
    assert!(departed, "adaptation never changed θ");
    assert!(report.summary.objects[0].max_height_m >= 0.10);
    let _ = std::fs::remove_dir_all(&out);
}

/// Issue 11's "done when": the demo's `--adapt` lowers its own summary's force_balance_cv on
/// the hourglass with the human hand (it used to raise it, 0.48 → 0.92).
#[test]
fn adaptation_lowers_the_hourglass_hold_force_cv() {
    let run = |adapt: bool| {
        let out =
            std::env::temp_dir().join(format!("graspxr-demo-{}-hg-{adapt}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out);
        let opts = DemoOptions {
            scene: scenes().join("hourglass.toml"),
            hand: Some(Morphology::Human),
            adapt,
            samples: None,
            realtime: false,
            out,
            rate_hz: 1000.0,
            haptics: true,
            progress: false,
        };
        let s = demo::run(&opts).unwrap().summary;
        (
            s.hold
                .expect("a hold")
                .force_balance_cv
                .expect("the hourglass hold is a grasp: its CV exists"),
            s.contact_onset_spread_ms
                .expect("the hourglass grasp has a contact-onset spread"),
        )
    };
    let (off, onset_off) = run(false);
    let (on, onset_on) = run(true);
    eprintln!("hourglass CV {off:.3} → {on:.3}, onset spread {onset_off:.1} → {onset_on:.1} ms");
    assert!(
        off > 0.3,
        "θ_d's CV {off}: the thumb-against-four floor is gone?"
    );
    assert!(on < 0.5 * off, "adaptive CV {on} vs θ_d {off}");
}
