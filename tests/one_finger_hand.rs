//! The one-finger hand (`Morphology::Finger`, §6.2 Task 2's "single animated fingertip") in
//! the pipeline and the adaptive shaping: its tip rides on the index alone, its contact
//! force comes back to the index device only (eq 11–12), and the GPR shapes it with three
//! outputs (ρ, φ, z of its one finger, eq 15–18).

use glam::DVec3;
use graspxr::app::demo::pipeline_for;
use graspxr::grasp::adapt::{Gpr, Hyper, take_sample};
use graspxr::grasp::grasper::FingertipInput;
use graspxr::grasp::shape::Morphology;
use graspxr::math::Pose;
use graspxr::sim::{Scene, World};
use std::f64::consts::PI;

fn scratch_world() -> World {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes/scratch.toml");
    World::new(&Scene::load(&path).unwrap()).unwrap()
}

#[test]
fn pressing_the_slab_pushes_back_on_the_index_device_only() {
    let world = scratch_world();
    let slab = world.index_of("slab").unwrap();
    let mut pipeline = pipeline_for(&world, Morphology::Finger.default_shape(), false);
    let s = pipeline.config().grasper.scale;
    // Slab top at y = 0.02 m. The tip (the scaled index s·b) comes down from 3 cm above the
    // top to 1 cm below it while the thumb wanders: it must not matter.
    let top = 0.02;
    let mut touched = 0;
    for k in 0..=400 {
        let y = top + 0.03 - 0.04 * (k as f64 / 400.0);
        let index = DVec3::new(0.01, y, 0.005) / s;
        let wobble = 0.02 * (k as f64 * 0.1).sin();
        let input = FingertipInput {
            thumb: index + DVec3::new(wobble, -0.03, 0.01),
            index,
            index_dir: None,
        };
        let out = *pipeline.update(&input, 1e-3);
        assert_eq!(out.n, 1);
        // The reference tip is the scaled index itself, pad facing down.
        assert!((out.reference[0].translation - s * index).length() < 1e-12);
        let pad = out.reference[0].rotation * DVec3::Z;
        assert!((pad - DVec3::NEG_Y).length() < 1e-12, "pad {pad:?}");
        assert_eq!(out.device_forces[0], DVec3::ZERO, "thumb at step {k}");
        assert!((out.device_forces[1] - s * out.wrenches[0].force).length() < 1e-9);
        if let Some(c) = out.contacts[0] {
            assert_eq!(c.object, slab);
            touched += 1;
        }
        if k == 400 {
            // 1 cm below the top: the surface pushes the fingertip (and the index) up.
            let f = out.wrenches[0].force;
            assert!(out.contacts[0].is_some());
            assert!(f.y > 0.5 && f.y > 10.0 * f.x.abs().max(f.z.abs()), "{f:?}");
            assert!((out.device_forces[1].y - s * f.y).abs() < 1e-9);
        }
    }
    assert!(touched > 50, "touched in {touched} steps");
}

#[test]
fn gpr_shapes_one_finger_with_three_outputs() {
    let prior = Morphology::Finger.default_shape();
    let mut gpr = Gpr::new(prior, Hyper::default()).unwrap();
    assert_eq!(gpr.outputs(), 3);
    // A touching tip stopped 4 mm short of its reference along e1 (the surface below),
    // 1.5 mm along e3: eq 15 keeps φ = π and z; one finger's mean-free ρ is 0.
    let object = Pose::from_translation(DVec3::new(0.0, -0.05, 0.0));
    let grasper = Pose::IDENTITY;
    let tip = DVec3::new(-0.004, 0.0, 0.0015);
    let sample = take_sample(&object, &grasper, &[tip], &prior).unwrap();
    assert_eq!(sample.fingers.n, 1);
    let f = sample.fingers.fingers[0];
    assert!(f.rho.abs() < 1e-15, "ρ {}", f.rho);
    assert!((f.phi - PI).abs() < 1e-12, "φ {}", f.phi);
    assert!((f.z - 0.0015).abs() < 1e-15);
    gpr.add(&sample).unwrap();
    assert_eq!(gpr.len(), 1);
    let mut out = prior;
    gpr.predict(sample.context, &mut out);
    assert_eq!(out.n, 1);
    assert!(
        (out.fingers[0].z - 0.0015).abs() < 1e-5,
        "z {}",
        out.fingers[0].z
    );
    assert!((out.fingers[0].phi - PI).abs() < 1e-9);
    assert_eq!(out.fingers[0].sigma, 0.0);
    // Far from the sample: θ_d again.
    gpr.predict(sample.context + DVec3::splat(1.0), &mut out);
    assert!((out.fingers[0].z).abs() < 1e-9);
}
