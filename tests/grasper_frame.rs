//! The grasper frame of eq 3–4: values, orthonormality, continuity, and the degenerate cases
//! that must hold the last valid state instead of producing NaN.

use glam::{DMat3, DQuat, DVec3};
use graspxr::grasp::grasper::{
    Degeneracy, FingertipInput, GrasperParams, GrasperTracker, GrasperUpdate,
};
use proptest::prelude::*;

fn vec3(range: f64) -> impl Strategy<Value = DVec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn input() -> impl Strategy<Value = FingertipInput> {
    (vec3(0.5), vec3(0.5), prop::option::of(vec3(2.0))).prop_map(|(thumb, index, index_dir)| {
        FingertipInput {
            thumb,
            index,
            index_dir,
        }
    })
}

fn mat(q: DQuat) -> DMat3 {
    DMat3::from_quat(q)
}

fn max_abs(m: DMat3) -> f64 {
    m.to_cols_array().iter().fold(0.0, |a, x| a.max(x.abs()))
}

fn fresh(scale: f64) -> GrasperTracker {
    GrasperTracker::new(GrasperParams {
        scale,
        ..Default::default()
    })
}

fn assert_finite(up: &GrasperUpdate) {
    let g = &up.grasper;
    assert!(
        g.pose.is_finite() && g.aperture.is_finite() && g.pointing.is_finite(),
        "{up:?}"
    );
}

proptest! {
    /// |RᵀR − I| ≤ 1e-12 and det R = +1 for every output, held or not.
    #[test]
    fn frame_is_orthonormal_and_right_handed(i in input(), scale in 0.1..5.0f64) {
        let up = fresh(scale).update(&i);
        let r = mat(up.grasper.pose.rotation);
        prop_assert!(max_abs(r.transpose() * r - DMat3::IDENTITY) <= 1e-12);
        prop_assert!((r.determinant() - 1.0).abs() <= 1e-12);
        prop_assert!((r.x_axis.cross(r.y_axis) - r.z_axis).length() <= 1e-12);
    }

    /// Eq 3 and eq 4 evaluated independently: r = |a−b|, g_p = s/2 (a+b), e1 = (a−b)/r,
    /// e2 = e1×d/|e1×d|, e3 = e1×e2 (so e3·d = −|e1×d| ≤ 0: toward the knuckles).
    #[test]
    fn eq3_eq4_values(i in input(), scale in 0.1..5.0f64) {
        let up = fresh(scale).update(&i);
        let d = i.index_dir.unwrap_or(DVec3::NEG_Z).normalize_or_zero();
        let diff = i.thumb - i.index;
        let r = diff.length();
        prop_assert!((up.grasper.aperture - r).abs() <= 1e-15);
        prop_assert!((up.grasper.pose.translation - 0.5 * scale * (i.thumb + i.index)).length() <= 1e-15);
        prop_assert_eq!(up.scale, scale);
        if up.held.is_none() {
            let m = mat(up.grasper.pose.rotation);
            let e1 = diff / r;
            let e2 = e1.cross(d).normalize();
            prop_assert!((m.x_axis - e1).length() <= 1e-12, "{:?} vs {e1:?}", m.x_axis);
            prop_assert!((m.y_axis - e2).length() <= 1e-12);
            prop_assert!((m.z_axis - e1.cross(e2)).length() <= 1e-12);
            prop_assert!((m.z_axis.dot(d) + e1.cross(d).length()).abs() <= 1e-12);
            prop_assert!((up.grasper.pointing - d).length() <= 1e-15);
        }
    }

    /// Any f64 at all, NaN, ±inf, subnormal, 1e308: the output is finite and the reported
    /// degeneracy is consistent with the input.
    #[test]
    fn arbitrary_floats_never_give_nan(
        a in prop::array::uniform3(any::<f64>()), b in prop::array::uniform3(any::<f64>()),
        d in prop::option::of(prop::array::uniform3(any::<f64>())),
        prior in input(),
    ) {
        let i = FingertipInput {
            thumb: DVec3::from_array(a), index: DVec3::from_array(b),
            index_dir: d.map(DVec3::from_array),
        };
        for mut t in [fresh(2.5), { let mut t = fresh(2.5); t.update(&prior); t }] {
            let before = *t.last();
            let up = t.update(&i);
            assert_finite(&up);
            let any_nonfinite = !(i.thumb.is_finite() && i.index.is_finite()
                && i.index_dir.is_none_or(|d| d.is_finite()));
            if any_nonfinite {
                prop_assert_eq!(up.held, Some(Degeneracy::NonFinite));
            }
            if up.held == Some(Degeneracy::NonFinite) {
                prop_assert_eq!(up.grasper, before);
            }
        }
    }

    /// A smooth random path: each small step rotates the frame by no more than the bound the
    /// analytic angular velocity allows, |ω| ≤ |δ(a−b)| (1 + |cot α|)/r, and the quaternion
    /// stays in one hemisphere.
    #[test]
    fn frame_is_continuous_along_smooth_paths(
        a0 in vec3(0.2), b0 in vec3(0.2), da in vec3(0.1), db in vec3(0.1),
        w in prop::array::uniform2(0.5..3.0f64), dir in prop::option::of(vec3(1.0)),
        spin in vec3(2.0),
    ) {
        let mut t = fresh(2.5);
        let steps = 1000;
        let dt = 1.0 / steps as f64;
        let at = |s: f64| FingertipInput {
            thumb: a0 + da * (w[0] * s).sin(),
            index: b0 + db * (w[1] * s).cos(),
            index_dir: dir.map(|d| DQuat::from_scaled_axis(spin * s) * (d + DVec3::Z)),
        };
        let mut prev: Option<(GrasperUpdate, FingertipInput)> = None;
        for k in 0..=steps {
            let i = at(k as f64 * dt);
            let up = t.update(&i);
            if let Some((p, pi)) = prev
                && p.held.is_none() && up.held.is_none()
            {
                let angle = p.grasper.pose.rotation.angle_between(up.grasper.pose.rotation);
                let e1 = (i.thumb - i.index).normalize();
                let d = up.grasper.pointing;
                let cot = e1.dot(d).abs() / e1.cross(d).length();
                let step = ((i.thumb - i.index) - (pi.thumb - pi.index)).length();
                // Pointing also turns (gimbal spin): its contribution is ≤ |δd|/sin α.
                let dd = (d - p.grasper.pointing).length();
                let r = up.grasper.aperture.min(p.grasper.aperture);
                let bound = step * (1.0 + cot) / r + dd / e1.cross(d).length();
                // Only steps small against the local geometry are "small input steps".
                if step > 0.05 * r || dd > 0.05 * e1.cross(d).length() {
                    prev = Some((up, i));
                    continue;
                }
                prop_assert!(angle <= 1.5 * bound + 1e-9, "step {k}: {angle} > {bound}");
                prop_assert!(p.grasper.pose.rotation.dot(up.grasper.pose.rotation) > 0.0);
            }
            prev = Some((up, i));
        }
    }
}

fn valid_input() -> FingertipInput {
    FingertipInput {
        thumb: DVec3::new(0.0, -0.02, 0.0),
        index: DVec3::new(0.01, 0.02, 0.0),
        index_dir: None,
    }
}

#[test]
fn coincident_tips_hold_rotation_but_follow_position_and_aperture() {
    let mut t = fresh(2.5);
    let first = t.update(&valid_input());
    assert_eq!(first.held, None);
    let p = DVec3::new(0.1, 0.2, 0.3);
    for gap in [0.0, 1e-13, 5e-4] {
        let i = FingertipInput {
            thumb: p + DVec3::new(gap, 0.0, 0.0),
            index: p,
            index_dir: Some(DVec3::X),
        };
        let up = t.update(&i);
        assert_eq!(up.held, Some(Degeneracy::CoincidentTips));
        assert_eq!(up.grasper.pose.rotation, first.grasper.pose.rotation);
        assert_eq!(up.grasper.pointing, first.grasper.pointing);
        assert!(
            (up.grasper.pose.translation - 2.5 * (p + DVec3::new(gap / 2.0, 0.0, 0.0))).length()
                < 1e-15
        );
        assert!((up.grasper.aperture - gap).abs() < 1e-16);
        assert_finite(&up);
    }
}

#[test]
fn non_finite_input_keeps_the_whole_grasper() {
    let mut t = fresh(2.5);
    let good = t.update(&valid_input());
    let bad = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY];
    for v in bad {
        for which in 0..3 {
            let mut i = valid_input();
            match which {
                0 => i.thumb.y = v,
                1 => i.index.z = v,
                _ => i.index_dir = Some(DVec3::new(0.0, v, -1.0)),
            }
            let up = t.update(&i);
            assert_eq!(up.held, Some(Degeneracy::NonFinite), "{i:?}");
            assert_eq!(up.grasper, good.grasper);
        }
    }
    // Finite but overflowing: the derived aperture is infinite.
    let i = FingertipInput {
        thumb: DVec3::splat(1e300),
        index: DVec3::splat(-1e300),
        index_dir: None,
    };
    let up = t.update(&i);
    assert_eq!(up.held, Some(Degeneracy::NonFinite));
    assert_eq!(up.grasper, good.grasper);
}

#[test]
fn pointing_along_axis_holds_rotation() {
    let mut t = fresh(2.5);
    let good = t.update(&valid_input());
    let i0 = valid_input();
    let e1 = (i0.thumb - i0.index).normalize();
    let off = e1.any_orthonormal_vector();
    let cases = [
        Some(e1),
        Some(-3.0 * e1),
        Some(e1 + 0.04 * off), // ≈2.3°, under the 5° default
        Some(DVec3::ZERO),     // gimbal reports no direction
    ];
    for dir in cases {
        let i = FingertipInput {
            index_dir: dir,
            thumb: i0.thumb + DVec3::splat(0.01),
            index: i0.index + DVec3::splat(0.01),
        };
        let up = t.update(&i);
        assert_eq!(up.held, Some(Degeneracy::PointingAlongAxis), "{dir:?}");
        assert_eq!(up.grasper.pose.rotation, good.grasper.pose.rotation);
        assert_eq!(up.grasper.pointing, good.grasper.pointing);
        assert!((up.grasper.pose.translation - 1.25 * (i.thumb + i.index)).length() < 1e-15);
        assert!((up.grasper.aperture - (i.thumb - i.index).length()).abs() < 1e-15);
    }
    // 10° off the axis is trusted again.
    let i = FingertipInput {
        index_dir: Some(e1 + 0.18 * off),
        ..i0
    };
    assert_eq!(t.update(&i).held, None);
}

#[test]
fn before_any_valid_frame_the_fallback_is_used() {
    // Default hint −Z with e1 = +X: e2 = +Y, e3 = +Z, the identity.
    let mut t = fresh(2.5);
    let i = FingertipInput {
        thumb: DVec3::ONE,
        index: DVec3::ONE,
        index_dir: None,
    };
    let up = t.update(&i);
    assert_eq!(up.held, Some(Degeneracy::CoincidentTips));
    assert_eq!(up.grasper.pose.rotation, DQuat::IDENTITY);
    assert_eq!(up.grasper.pointing, DVec3::NEG_Z);
    assert!(!t.has_valid_rotation());
    // NaN first: the whole fallback grasper, at the origin.
    let mut t = fresh(2.5);
    let up = t.update(&FingertipInput {
        thumb: DVec3::NAN,
        ..i
    });
    assert_eq!(up.held, Some(Degeneracy::NonFinite));
    assert_eq!(up.grasper.pose.translation, DVec3::ZERO);
    assert_eq!(up.grasper.pose.rotation, DQuat::IDENTITY);
    // Without a gimbal, thumb in front of the index along the −Z hint: held, fallback kept.
    let mut t = fresh(2.5);
    let up = t.update(&FingertipInput {
        thumb: DVec3::new(0.0, 0.0, -0.05),
        index: DVec3::ZERO,
        index_dir: None,
    });
    assert_eq!(up.held, Some(Degeneracy::PointingAlongAxis));
    assert_eq!(up.grasper.pose.rotation, DQuat::IDENTITY);
}

#[test]
fn typical_pinch_without_gimbal_is_well_conditioned() {
    // Thumb below index, fingers forward: the default −Z hint is perpendicular to the axis.
    let mut t = fresh(2.5);
    let up = t.update(&FingertipInput {
        thumb: DVec3::new(0.0, -0.02, -0.3),
        index: DVec3::new(0.0, 0.02, -0.3),
        index_dir: None,
    });
    assert_eq!(up.held, None);
    let m = mat(up.grasper.pose.rotation);
    assert!((m.x_axis - DVec3::NEG_Y).length() < 1e-12);
    // e3 toward the knuckles, i.e. back toward the user (+Z).
    assert!((m.z_axis - DVec3::Z).length() < 1e-12);
}
