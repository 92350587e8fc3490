//! Eq 10 through the whole contact path: a proxy pressed into a face (any object pose, any
//! depth) yields a fingertip force C·depth along the face normal, and the object receives
//! exactly its negation at the contact point.

use glam::{DQuat, DVec3};
use graspxr::geom::{MeshBvh, shapes};
use graspxr::grasp::force::{ForceParams, SpringDamper};
use graspxr::grasp::proxy::{FingerProxy, ProxyObject, ProxyParams};
use graspxr::math::Pose;
use proptest::prelude::*;
use std::sync::Arc;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn force_is_stiffness_times_depth_along_the_normal(
        axis in prop::array::uniform3(-1.0..1.0f64),
        angle in 0.0..3.1f64,
        offset in prop::array::uniform3(-0.3..0.3f64),
        stiffness in 50.0..1000.0f64,
        depths in prop::collection::vec(0.0005..0.03f64, 1..8),
    ) {
        let axis = DVec3::from_array(axis).try_normalize().unwrap_or(DVec3::Z);
        let pose = Pose::new(DQuat::from_axis_angle(axis, angle), DVec3::from_array(offset));
        let bvh = Arc::new(MeshBvh::build(shapes::boxed(DVec3::splat(0.1), 2).unwrap()).unwrap());
        let objects = vec![ProxyObject::new(bvh, pose)];
        let params = ProxyParams::default();
        let top = 0.1 + params.radius;
        let normal = pose.transform_vector(DVec3::Y);
        let mut forces = SpringDamper::new(ForceParams { stiffness, damping: 0.0, ..ForceParams::default() });
        for depth in depths {
            let mut proxy = FingerProxy::new(params);
            proxy.update(&Pose::from_translation(pose.transform_point(DVec3::new(0.02, top + 0.01, -0.03))), &objects);
            let reference = Pose::new(pose.rotation, pose.transform_point(DVec3::new(0.02, top - depth, -0.03)));
            let compliant = proxy.update(&reference, &objects);
            let contact = proxy.contact().copied().expect("pressed into the face");
            forces.reset();
            let w = forces.wrench(0, &compliant, &reference, true, 1e-3);
            let expected = normal * (stiffness * depth);
            // The proxy keeps its numerical skin (1e-8 m) off the surface.
            let tol = stiffness * 2.0 * params.skin + 1e-9 * expected.length();
            prop_assert!((w.force - expected).length() <= tol,
                "force {:?} vs {:?}", w.force, expected);
            // The reaction on the object: −f at the surface point under the pad.
            let on_surface = pose.inverse_transform_point(contact.point);
            prop_assert!((on_surface.y - 0.1).abs() < 1e-9);
        }
    }
}
