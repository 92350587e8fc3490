//! Task 2 (§6.2: "using a single animated fingertip, scratch as lightly as possible") runs
//! with the one-finger hand: every trial's take has one animated finger, at most one contact
//! (exactly one while scratching), the thumb device feels nothing, and the row's scratch
//! force is that fingertip's own normal force.

use graspxr::app::study::{StudyOptions, run};
use graspxr::grasp::shape::Morphology;
use graspxr::sim::Scene;
use graspxr::study::metrics;
use graspxr::study::protocol::StudyTask;
use graspxr::study::trial::read_csv;
use std::path::PathBuf;

#[test]
fn task_2_measures_one_fingertip() {
    let scene_path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/scratch.toml");
    let scene = Scene::load(&scene_path).unwrap();
    assert_eq!(scene.default_hand(), Morphology::Finger, "Task 2's hand");

    let out = std::env::temp_dir().join(format!("graspxr-study-task2-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let opts = StudyOptions {
        task: StudyTask::Scratch,
        scene: scene_path,
        hand: None,
        trials: 4,
        seed: 1,
        out: out.clone(),
        samples: None,
        rate_hz: 1000.0,
        threads: 2,
        progress: false,
    };
    run(&opts).unwrap();

    let rows = read_csv(&out.join("trials.csv")).unwrap();
    assert!(rows.len() >= 4);
    let scale = graspxr::grasp::grasper::GrasperParams::default().scale;
    let mut measured = 0;
    for r in &rows {
        let take = graspxr::take::Take::open(out.join(&r.take)).unwrap();
        assert_eq!(take.header.hand, "finger");
        assert_eq!(take.header.fingers, 1);
        let k = take
            .header
            .objects
            .iter()
            .position(|o| o.name == "slab")
            .expect("slab in the take");
        let mut touching_frames = 0;
        for f in &take.frames {
            assert_eq!(f.output.n, 1);
            let contacts = f.output.contacts.iter().flatten().count();
            assert!(contacts <= 1, "{} contacts at {} s", contacts, f.time_s);
            if f.output.contacts[0].is_some_and(|c| c.object == k) {
                touching_frames += 1;
                // Its force goes to the index device alone (eq 12 with ∂h/∂a = 0).
                assert_eq!(f.output.device_forces[0], glam::DVec3::ZERO);
                let want = scale * f.output.wrenches[0].force;
                assert!((f.output.device_forces[1] - want).length() < 1e-9);
                // The measure is this one fingertip's normal force.
                let c = f.output.contacts[0].unwrap();
                let own = f.output.wrenches[0].force.dot(c.normal).max(0.0);
                assert!((metrics::scratch_force(f, k) - own).abs() < 1e-12);
            }
        }
        if r.outcome.is_ok() {
            // A vision-only participant stays on the surface as little as ~0.4 s.
            assert!(
                touching_frames >= 10,
                "{}: touched in {touching_frames} frames",
                r.take
            );
            let mean = r.metrics.scratch_force_mean_n.expect("mean measured");
            let sd = r.metrics.scratch_force_sd_n.expect("sd measured");
            assert!(mean > 0.0 && mean < 2.0, "mean {mean} N");
            assert!(sd >= 0.0 && sd < mean.max(0.5), "sd {sd} N");
            assert!(r.metrics.scratch_contact_s.unwrap() >= 0.1);
            measured += 1;
        }
    }
    assert!(measured >= 3, "only {measured} trials measured");

    // The take exports like any other hand's: CSV columns name the one finger, and the
    // glTF animation carries the finger rig's skin (wrist + base, 2 links, tip).
    let take = graspxr::take::Take::open(out.join(&rows[0].take)).unwrap();
    let cols = graspxr::take::csv_columns(&take);
    assert!(cols.iter().any(|c| c.starts_with("f0_index")), "{cols:?}");
    assert!(!cols.iter().any(|c| c.starts_with("f1")), "{cols:?}");
    let world = graspxr::sim::World::new(&scene).unwrap();
    let glb = out.join("finger.glb");
    graspxr::take::animation::export_animation(&take, Morphology::Finger, &world, &glb).unwrap();
    let doc = gltf::Gltf::from_slice(&std::fs::read(&glb).unwrap()).unwrap();
    assert_eq!(doc.skins().next().expect("a skin").joints().count(), 5);
    // The IK'd finger reaches the recorded compliant tip (§4.5) in every exported frame.
    let rig = graspxr::hand::HandRig::procedural(Morphology::Finger);
    let frames = graspxr::take::animation::hand_frames(&take, &rig, 60.0);
    assert!(frames.len() > 100);
    let mut worst = 0.0f64;
    for (t, pose) in &frames {
        let r = take
            .frames
            .iter()
            .find(|r| (r.time_s - t).abs() < 1e-9)
            .expect("exported frame is a record");
        let at = rig.fingertip_world(pose, 0).translation;
        worst = worst.max((at - r.output.compliant[0].translation).length());
    }
    assert!(worst < 2e-3, "finger tip {worst} m from the recorded tip");
    let _ = std::fs::remove_dir_all(&out);
}
