//! `run` applies a `graspxr calibrate` file: the scripted operator is read through the
//! calibration (device → world = stage → world ∘ device → stage), and because its script is
//! expressed in the device frame, the fingertips land where the uncalibrated run puts them.

use glam::{DQuat, DVec3};
use graspxr::app::calibrate::{self, PointPair};
use graspxr::app::live::{LiveDevice, LiveOptions, LiveSession};
use graspxr::grasp::shape::Morphology;
use graspxr::math::Pose;
use graspxr::sim::{Scene, World};
use std::path::PathBuf;
use std::time::{Duration, Instant};

fn scene_path() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/lift-block.toml")
}

fn options(dir: &std::path::Path, calibration: Option<PathBuf>) -> LiveOptions {
    LiveOptions {
        scene: scene_path(),
        hand: Some(Morphology::Tripod),
        device: LiveDevice::Scripted,
        rate_hz: 1000.0,
        takes_dir: dir.join("takes"),
        realtime_priority: false,
        calibration,
        workspace_scale: None,
        samples: None,
        study: None,
        self_sampling: true,
    }
}

#[test]
fn a_calibrated_scripted_session_reads_in_the_world_frame() {
    let dir = std::env::temp_dir().join(format!("graspxr-livecal-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    // A device standing rotated 35° and shifted half a metre in the stage.
    let truth = Pose::new(
        DQuat::from_axis_angle(DVec3::new(0.3, 1.0, 0.2).normalize(), 35f64.to_radians()),
        DVec3::new(0.2, 0.9, -0.4),
    );
    let pts = [
        DVec3::ZERO,
        DVec3::X * 0.1,
        DVec3::Z * 0.1,
        DVec3::new(0.1, 0.1, 0.0),
        DVec3::new(0.0, 0.05, 0.08),
    ];
    let pairs: Vec<PointPair> = pts
        .iter()
        .map(|p| PointPair {
            device: *p,
            tracked: truth.transform_point(*p),
        })
        .collect();
    let cal = calibrate::solve(&pairs, "scripted").unwrap();
    let file = dir.join("calibration.json");
    cal.save(&file).unwrap();

    let mut s = LiveSession::start(&options(&dir, Some(file))).expect("session");
    // Wait for the loop's own tick count (generously: a loaded machine is slow, not wrong),
    // polling each millisecond; the test goes on from the condition, not the time.
    let t0 = Instant::now();
    loop {
        s.pump(0.0);
        if s.latest().tick >= 50 || t0.elapsed() > Duration::from_secs(30) {
            break;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let u = s.latest().input;
    assert!(s.latest().tick >= 50, "the loop is not ticking");
    // Where the uncalibrated operator starts: the plan's start centre / s (eq 4).
    let scene = Scene::load(&scene_path()).unwrap();
    let world = World::new(&scene).unwrap();
    let shape = scene.task.shape_for(Morphology::Tripod);
    let plan = graspxr::app::script::plan(&scene, &world, &shape).unwrap();
    let scale = graspxr::grasp::grasper::GrasperParams::default().scale;
    let mid = 0.5 * (u.thumb + u.index);
    let want = plan.start_centre / scale;
    assert!(
        (mid - want).length() < 0.01,
        "grasper midpoint {mid} vs uncalibrated start {want}"
    );
    drop(s);

    // A missing calibration file is one line naming it and the fix.
    let err = LiveSession::start(&options(&dir, Some(dir.join("absent.json"))))
        .err()
        .expect("refused")
        .to_string();
    assert!(
        err.contains("absent.json") && err.contains("graspxr calibrate") && !err.contains('\n'),
        "{err}"
    );
}
