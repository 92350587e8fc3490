//! The soft-finger proxy sphere never enters a mesh (depth ≤ 1e-6 m), whatever the path:
//! random meshes (convex, concave, with edges and corners), random object poses and motion,
//! random reference walks with jumps far larger than the sphere.

use glam::{DQuat, DVec3};
use graspxr::geom::{MeshBvh, TriMesh, shapes};
use graspxr::grasp::proxy::{FingerProxy, ProxyObject, ProxyParams, penetration_depth};
use graspxr::math::Pose;
use proptest::prelude::*;
use std::sync::Arc;

fn mesh(kind: u8, res: u32) -> TriMesh {
    match kind % 4 {
        0 => shapes::icosphere(0.04, 2 + res % 8).unwrap(),
        1 => shapes::boxed(DVec3::new(0.03, 0.05, 0.04), 1 + res % 4).unwrap(),
        2 => shapes::hourglass(8 + res % 24, 12 + (res % 20) as usize).unwrap(),
        _ => shapes::pawn(8 + res % 24, 16 + (res % 20) as usize).unwrap(),
    }
}

fn arb_step() -> impl Strategy<Value = DVec3> {
    // Mostly haptic-rate steps (< 1 mm), sometimes jumps of up to 20 cm.
    prop_oneof![
        4 => prop::array::uniform3(-0.001..0.001f64).prop_map(DVec3::from_array),
        1 => prop::array::uniform3(-0.1..0.1f64).prop_map(DVec3::from_array),
    ]
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn proxy_sphere_never_penetrates(
        kind in 0u8..4,
        res in 0u32..64,
        radius in 0.002..0.008f64,
        mu in 0.0..1.0f64,
        axis in prop::array::uniform3(-1.0..1.0f64),
        angle in 0.0..3.0f64,
        start in prop::array::uniform3(-0.03..0.03f64),
        steps in prop::collection::vec(arb_step(), 150),
    ) {
        let bvh = Arc::new(MeshBvh::build(mesh(kind, res)).unwrap());
        let (lo, hi) = bvh.bounds();
        let (centre, half) = ((lo + hi) * 0.5, (hi - lo) * 0.5 * 1.3);
        let axis = DVec3::from_array(axis).try_normalize().unwrap_or(DVec3::Y);
        let pose = Pose::new(DQuat::from_axis_angle(axis, angle), DVec3::new(0.01, 0.02, -0.01));
        let objects = vec![ProxyObject::new(bvh, pose)];
        let params = ProxyParams { radius, mu_static: mu, mu_dynamic: 0.8 * mu, ..ProxyParams::default() };
        let mut proxy = FingerProxy::new(params);
        // The walk is pulled toward the centre and clamped to 1.3× the half-extents, so it
        // keeps entering, crossing and leaving the object, jumps included.
        let mut rel = DVec3::from_array(start);
        let mut touching = 0;
        for (i, step) in steps.iter().enumerate() {
            rel = ((rel + *step) * 0.95).clamp(-half, half);
            let h = pose.transform_point(centre + rel);
            let p = proxy.update(&Pose::from_translation(h), &objects).translation;
            let depth = penetration_depth(p, radius, &objects);
            prop_assert!(depth <= 1e-6, "step {i}: penetration {depth:e} m at {p:?}");
            touching += proxy.contact().is_some() as usize;
        }
        // The test means something only if the proxy was pressed against the object.
        prop_assert!(touching >= 1, "the proxy never touched the object");
    }

    #[test]
    fn a_moving_object_pushes_a_free_proxy_without_penetrating(
        res in 0u32..16,
        velocity in prop::array::uniform3(-0.003..0.003f64),
        spin in -0.05..0.05f64,
    ) {
        let bvh = Arc::new(MeshBvh::build(shapes::boxed(DVec3::splat(0.03), 1 + res % 3).unwrap()).unwrap());
        let mut objects = vec![ProxyObject::new(bvh, Pose::IDENTITY)];
        let mut proxy = FingerProxy::new(ProxyParams::default());
        let v = DVec3::from_array(velocity);
        let h = DVec3::new(0.0, 0.045, 0.0);
        for i in 0..200 {
            let t = i as f64;
            // The object drifts and spins toward/under a fingertip whose reference is still.
            let pose = Pose::new(DQuat::from_rotation_z(spin * t), v * t + DVec3::Y * (0.0002 * t));
            objects[0].set_pose(pose);
            let p = proxy.update(&Pose::from_translation(h), &objects).translation;
            let depth = penetration_depth(p, 0.005, &objects);
            prop_assert!(depth <= 1e-6, "tick {i}: penetration {depth:e}");
        }
    }
}

/// A pad pressed on a block's side near its bottom edge while the block is put down on the
/// table: the block carries the pad, the table stops it, and it must slide out of the pinch
/// instead of being pushed through either.
#[test]
fn a_pad_carried_onto_the_table_slides_out_of_the_pinch() {
    let table =
        Arc::new(MeshBvh::build(shapes::boxed(DVec3::new(0.3, 0.025, 0.3), 2).unwrap()).unwrap());
    let block = Arc::new(MeshBvh::build(shapes::boxed(DVec3::splat(0.025), 2).unwrap()).unwrap());
    let mut objects = vec![
        ProxyObject::new(table, Pose::from_translation(DVec3::new(0.0, -0.025, 0.0))),
        ProxyObject::new(block, Pose::from_translation(DVec3::new(0.0, 0.045, 0.0))),
    ];
    let mut proxy = FingerProxy::new(ProxyParams::default());
    // Press the +X face low down: the pad centre 3 mm above the block's bottom (y = 0.02),
    // so putting the block down would press the 5 mm pad 2 mm into the table.
    let h = DVec3::new(0.026, 0.023, 0.0);
    proxy.update(&Pose::from_translation(h + DVec3::X * 0.02), &objects);
    for i in 0..200 {
        let y = (0.045 - 0.0002 * i as f64).max(0.025);
        objects[1].set_pose(Pose::from_translation(DVec3::new(0.0, y, 0.0)));
        let reference = Pose::from_translation(DVec3::new(0.02, y - 0.022, 0.0));
        let p = proxy.update(&reference, &objects).translation;
        let depth = penetration_depth(p, 0.005, &objects);
        assert!(depth <= 1e-6, "tick {i}: penetration {depth:e} at {p:?}");
    }
    assert!(
        proxy.contact().is_some(),
        "the pad stayed pressed on the block"
    );
}
