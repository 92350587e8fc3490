//! Friction of the soft-finger proxy on a flat face, checked against the cone geometry:
//! a reference inside the static cone (angle < atan μs) leaves the proxy exactly where it is;
//! outside it, the proxy slides until the reference sits on the dynamic cone (atan μd).
//! The twist about the normal never exceeds the torsional limit μt·μ·depth/r.

use glam::{DQuat, DVec3};
use graspxr::geom::{MeshBvh, shapes};
use graspxr::grasp::proxy::{FingerProxy, ProxyObject, ProxyParams};
use graspxr::math::{Pose, twist_swing};
use proptest::prelude::*;
use std::sync::Arc;

/// A 20 cm box (+Y face at y = 0.1), rotated and moved so the face is not axis-aligned.
fn setup(pose: Pose, params: ProxyParams) -> (Vec<ProxyObject>, FingerProxy, f64) {
    let bvh = Arc::new(MeshBvh::build(shapes::boxed(DVec3::splat(0.1), 3).unwrap()).unwrap());
    let objects = vec![ProxyObject::new(bvh, pose)];
    let mut proxy = FingerProxy::new(params);
    let above = pose.transform_point(DVec3::new(0.01, 0.13, 0.02));
    proxy.update(&Pose::from_translation(above), &objects);
    (objects, proxy, 0.1 + params.radius)
}

fn arb_pose() -> impl Strategy<Value = Pose> {
    (
        prop::array::uniform3(-1.0..1.0f64),
        0.0..3.1f64,
        prop::array::uniform3(-0.5..0.5f64),
    )
        .prop_map(|(a, angle, t)| {
            let axis = DVec3::from_array(a).try_normalize().unwrap_or(DVec3::X);
            Pose::new(DQuat::from_axis_angle(axis, angle), DVec3::from_array(t))
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn stick_inside_static_cone_slide_to_dynamic_boundary(
        pose in arb_pose(),
        mu_s in 0.1..1.2f64,
        ratio in 0.3..1.0f64,
        depth in 0.001..0.02f64,
        dir in 0.0..std::f64::consts::TAU,
        inside in 0.0..0.95f64,
        outside in 1.1..4.0f64,
    ) {
        let mu_d = mu_s * ratio;
        let params = ProxyParams { mu_static: mu_s, mu_dynamic: mu_d, ..ProxyParams::default() };
        let (objects, mut proxy, top) = setup(pose, params);
        let local = |x: f64, y: f64, z: f64| Pose::from_translation(pose.transform_point(DVec3::new(x, y, z)));
        // Press straight in: the proxy rests on the face above the reference.
        proxy.update(&local(0.01, top - depth, 0.02), &objects);
        let p0 = proxy.pose(&objects).translation;
        let rest = pose.inverse_transform_point(p0);
        prop_assert!((rest.y - top).abs() < 1e-6, "rest height {}", rest.y);
        let (c, s) = (dir.cos(), dir.sin());

        // Inside the static cone: no motion at all.
        let tan_in = inside * mu_s * depth;
        let h = DVec3::new(rest.x + tan_in * c, top - depth, rest.z + tan_in * s);
        let p1 = proxy.update(&local(h.x, h.y, h.z), &objects).translation;
        prop_assert!((p1 - p0).length() < 1e-9, "stuck proxy moved {:e}", (p1 - p0).length());

        // Outside: slide until the reference is on the dynamic cone.
        let tan_out = outside * mu_s * depth;
        let h = DVec3::new(rest.x + tan_out * c, top - depth, rest.z + tan_out * s);
        let p2 = pose.inverse_transform_point(proxy.update(&local(h.x, h.y, h.z), &objects).translation);
        let rel = p2 - h;
        let angle = DVec3::new(rel.x, 0.0, rel.z).length().atan2(rel.y);
        prop_assert!((angle - mu_d.atan()).abs() < 1e-6, "angle {} vs atan(μd) {}", angle, mu_d.atan());
        prop_assert!((p2.y - top).abs() < 1e-6);
    }

    #[test]
    fn twist_bounded_by_torsional_limit(
        pose in arb_pose(),
        torsion in 0.1..2.0f64,
        depth in 0.001..0.02f64,
        twists in prop::collection::vec(-1.5..1.5f64, 1..20),
    ) {
        let params = ProxyParams { torsion, ..ProxyParams::default() };
        let (objects, mut proxy, top) = setup(pose, params);
        let h = pose.transform_point(DVec3::new(0.01, top - depth, 0.02));
        proxy.update(&Pose::from_translation(h), &objects);
        let normal = pose.transform_vector(DVec3::Y);
        for angle in twists {
            let reference = Pose::new(DQuat::from_axis_angle(normal, angle) * pose.rotation, h);
            let got = proxy.update(&reference, &objects);
            let (twist, _) = twist_swing(reference.rotation * got.rotation.inverse(), normal);
            let c = proxy.contact().expect("still in contact");
            let limit = torsion * params.mu_static * c.depth / params.radius;
            prop_assert!(twist.abs() <= limit + 1e-9, "twist {} exceeds {}", twist, limit);
        }
    }
}
