//! After warm-up, a pipeline update (grasper, GPR mean + variance, proxies, forces, Jacobian)
//! makes zero heap allocations and frees — the rule for anything on the real-time thread.
//! Counted with the crate's counting global allocator (`rt::alloc_count`), per thread.

use glam::DVec3;
use graspxr::bench::random_samples;
use graspxr::geom::{MeshBvh, shapes};
use graspxr::grasp::adapt::{Gpr, Hyper};
use graspxr::grasp::grasper::FingertipInput;
use graspxr::grasp::pipeline::{Pipeline, PipelineConfig};
use graspxr::grasp::shape::Morphology;
use graspxr::math::Pose;
use std::sync::Arc;

#[global_allocator]
static ALLOC: graspxr::rt::alloc_count::RtAllocCounter = graspxr::rt::alloc_count::RtAllocCounter;

fn input(t: f64) -> FingertipInput {
    let aperture = 0.075 + 0.035 * (2.0 * std::f64::consts::PI * t / 1.3).sin();
    let roll = 0.4 * (0.7 * t).sin();
    let axis = DVec3::new(roll.cos(), 0.0, roll.sin());
    let centre = DVec3::new(0.004 * t.sin(), 0.003 * t.cos(), 0.0);
    FingertipInput {
        thumb: centre + axis * (0.5 * aperture),
        index: centre - axis * (0.5 * aperture),
        index_dir: None,
    }
}

#[test]
fn pipeline_update_does_not_allocate_after_warm_up() {
    let shape = Morphology::Human.default_shape();
    let mut config = PipelineConfig::new(shape);
    config.confidence = true;
    let mut pipeline = Pipeline::new(config);
    let bvh = Arc::new(MeshBvh::build(shapes::icosphere(0.04, 12).unwrap()).unwrap());
    let block = Arc::new(MeshBvh::build(shapes::boxed(DVec3::splat(0.02), 2).unwrap()).unwrap());
    let sphere = pipeline.add_object(bvh, Pose::IDENTITY);
    let other = pipeline.add_object(block, Pose::from_translation(DVec3::new(0.3, 0.0, 0.0)));
    let samples = random_samples(&shape, 200, 3);
    pipeline.set_model(
        sphere,
        Some(Gpr::from_samples(shape, Hyper::default(), &samples).unwrap()),
    );

    let dt = 1e-3;
    for i in 0..1500 {
        pipeline.update(&input(i as f64 * dt), dt);
    }
    let mut contacts = 0usize;
    let mut free = 0usize;
    let (_, heap) = graspxr::rt::alloc_count::measure(|| {
        for i in 1500..4500 {
            let t = i as f64 * dt;
            // Objects moving every tick (as physics would move them) is part of the update.
            pipeline.set_object_pose(
                sphere,
                Pose::from_translation(DVec3::new(0.0, 0.001 * t.sin(), 0.0)),
            );
            pipeline.set_object_pose(
                other,
                Pose::from_translation(DVec3::new(0.3, 0.0, 0.001 * t)),
            );
            let out = pipeline.update(&input(t), dt);
            contacts += out.fingers_in_contact();
            free += out.n - out.fingers_in_contact();
        }
    });
    let heap = heap.expect("the counting allocator is installed in this test binary");
    assert!(heap.is_zero(), "{heap:?} in 3000 updates");
    // The path really exercised contact and free motion.
    assert!(
        contacts > 1000 && free > 1000,
        "contacts {contacts}, free {free}"
    );
}
