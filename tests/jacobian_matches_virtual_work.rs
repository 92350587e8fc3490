//! Eq 11–12 checked against the mapping itself: the analytic Jacobian must agree with central
//! finite differences of `reference_tips` (eq 7) through the real tracker (eq 3–4), column by
//! column and in the virtual-work identity `f_u·δu = Σ f_i·δp_i + τ_i·δω_i`.

use glam::DVec3;
use graspxr::grasp::feedback::{GraspJacobian, INPUT_DIM, device_forces, jacobian};
use graspxr::grasp::grasper::{
    Degeneracy, FingertipInput, GrasperParams, GrasperTracker, GrasperUpdate,
};
use graspxr::grasp::shape::reference_tips;
use graspxr::grasp::{FingerShape, HandShape, MAX_FINGERS, Wrench};
use graspxr::math::{Pose, rotation_difference};
use proptest::prelude::*;

/// Central-difference step, metres. Inputs are ≤ 0.5 m and apertures ≥ 1 cm, so truncation
/// (~(ε/r)²) and rounding (~1e-16/ε) errors both stay below 1e-8 relative.
const EPS: f64 = 1e-6;

fn vec3(range: f64) -> impl Strategy<Value = DVec3> {
    (-range..range, -range..range, -range..range).prop_map(|(x, y, z)| DVec3::new(x, y, z))
}

fn unit() -> impl Strategy<Value = DVec3> {
    vec3(1.0)
        .prop_filter("non-degenerate direction", |v| v.length() > 0.2)
        .prop_map(|v| v.normalize())
}

/// A well-conditioned input: aperture 1–15 cm and the pointing direction at least 0.3 rad
/// from the grasp axis (the singular frame is tested separately, in held form).
fn input() -> impl Strategy<Value = FingertipInput> {
    (
        vec3(0.3),
        unit(),
        0.01..0.15f64,
        prop::option::of((unit(), 0.5..2.0f64)),
    )
        .prop_map(|(c, e, r, dir)| FingertipInput {
            thumb: c + 0.5 * r * e,
            index: c - 0.5 * r * e,
            index_dir: dir.map(|(d, l)| d * l),
        })
        .prop_filter("pointing away from the grasp axis", |i| {
            let e1 = (i.thumb - i.index).normalize();
            let d = i.index_dir.unwrap_or(DVec3::NEG_Z).normalize();
            e1.cross(d).length() > 0.3f64.sin()
        })
}

fn finger() -> impl Strategy<Value = FingerShape> {
    (
        -1.0..1.5f64,
        -0.05..0.08f64,
        -std::f64::consts::PI..std::f64::consts::PI,
        -0.05..0.05f64,
    )
        .prop_map(|(sigma, rho, phi, z)| FingerShape { sigma, rho, phi, z })
}

fn shape() -> impl Strategy<Value = HandShape> {
    prop::collection::vec(finger(), 1..=MAX_FINGERS)
        .prop_map(|f| HandShape::from_fingers(&f).expect("1..=MAX_FINGERS fingers"))
}

fn wrenches() -> impl Strategy<Value = [Wrench; MAX_FINGERS]> {
    prop::array::uniform6(
        (vec3(10.0), vec3(0.5)).prop_map(|(force, torque)| Wrench { force, torque }),
    )
}

fn params(scale: f64) -> GrasperParams {
    GrasperParams {
        scale,
        ..Default::default()
    }
}

/// `u` as a 6-vector (thumb xyz, index xyz) and back.
fn displaced(i: &FingertipInput, du: &[f64; INPUT_DIM], t: f64) -> FingertipInput {
    FingertipInput {
        thumb: i.thumb + t * DVec3::new(du[0], du[1], du[2]),
        index: i.index + t * DVec3::new(du[3], du[4], du[5]),
        index_dir: i.index_dir,
    }
}

/// The tracker update the pipeline makes for this hand: a one-finger hand rides on the index
/// alone (`GrasperTracker::update_single`), every other hand on the two-finger grasper.
fn track(t: &mut GrasperTracker, i: &FingertipInput, shape: &HandShape) -> GrasperUpdate {
    if shape.n == 1 {
        t.update_single(i)
    } else {
        t.update(i)
    }
}

/// Reference fingertips through a copy of `tracker`, so held state is respected.
fn tips(tracker: &GrasperTracker, i: &FingertipInput, shape: &HandShape) -> [Pose; MAX_FINGERS] {
    let mut t = *tracker;
    let up = track(&mut t, i, shape);
    let mut out = [Pose::IDENTITY; MAX_FINGERS];
    reference_tips(&up.grasper, shape, &mut out);
    out
}

/// Central differences of every fingertip's position and rotation along `du`.
fn fd_motion(
    tracker: &GrasperTracker,
    i: &FingertipInput,
    shape: &HandShape,
    du: &[f64; INPUT_DIM],
    eps: f64,
) -> [(DVec3, DVec3); MAX_FINGERS] {
    let plus = tips(tracker, &displaced(i, du, eps), shape);
    let minus = tips(tracker, &displaced(i, du, -eps), shape);
    let mut out = [(DVec3::ZERO, DVec3::ZERO); MAX_FINGERS];
    for k in 0..shape.n {
        out[k] = (
            (plus[k].translation - minus[k].translation) / (2.0 * eps),
            rotation_difference(plus[k].rotation, minus[k].rotation) / (2.0 * eps),
        );
    }
    out
}

fn setup(
    i: &FingertipInput,
    scale: f64,
    shape: &HandShape,
) -> (GrasperTracker, GrasperUpdate, GraspJacobian) {
    let tracker = GrasperTracker::new(params(scale));
    let up = {
        let mut t = tracker;
        track(&mut t, i, shape)
    };
    (tracker, up, jacobian(i, &up, shape))
}

fn unit6(v: [f64; INPUT_DIM]) -> [f64; INPUT_DIM] {
    let n = v.iter().map(|x| x * x).sum::<f64>().sqrt().max(1e-3);
    v.map(|x| x / n)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// Eq 12 is virtual work: the power the device forces do on any input motion equals the
    /// power the fingertip wrenches do on the resulting fingertip motion.
    #[test]
    fn virtual_work_matches_finite_differences(
        i in input(), shape in shape(), w in wrenches(), scale in 0.5..4.0f64,
        du in prop::array::uniform6(-1.0..1.0f64),
    ) {
        let du = unit6(du);
        let (tracker, up, j) = setup(&i, scale, &shape);
        prop_assert_eq!(up.held, None);
        let [fa, fb] = device_forces(&j, &w[..shape.n]);
        let lhs = fa.dot(DVec3::new(du[0], du[1], du[2])) + fb.dot(DVec3::new(du[3], du[4], du[5]));
        let motion = fd_motion(&tracker, &i, &shape, &du, EPS);
        let (mut rhs, mut mag) = (0.0, 0.0);
        for k in 0..shape.n {
            let (dp, dw) = motion[k];
            rhs += w[k].force.dot(dp) + w[k].torque.dot(dw);
            mag += w[k].force.length() * dp.length() + w[k].torque.length() * dw.length();
        }
        prop_assert!((lhs - rhs).abs() <= 1e-6 * mag + 1e-12,
            "f_u·δu = {lhs}, Σ f·δp + τ·δω = {rhs} (scale {mag})");
    }

    /// Every column of J (linear per finger, shared angular) against central differences.
    #[test]
    fn jacobian_columns_match_finite_differences(
        i in input(), shape in shape(), scale in 0.5..4.0f64,
    ) {
        let (tracker, _, j) = setup(&i, scale, &shape);
        for c in 0..INPUT_DIM {
            let mut du = [0.0; INPUT_DIM];
            du[c] = 1.0;
            let motion = fd_motion(&tracker, &i, &shape, &du, EPS);
            for (k, &(dp, dw)) in motion.iter().enumerate().take(shape.n) {
                let lin = j.linear[k][c];
                prop_assert!((lin - dp).length() <= 1e-6 * (1.0 + dp.length()),
                    "finger {k} col {c}: J {lin:?} vs FD {dp:?}");
                let ang = j.angular[c];
                prop_assert!((ang - dw).length() <= 1e-6 * (1.0 + dw.length()),
                    "finger {k} col {c}: J_ω {ang:?} vs FD {dw:?}");
            }
        }
    }

    /// Pure translation of both inputs moves the grasper by s times the motion, so the net
    /// device force is exactly s Σ f_i whatever the shape, torques or rotation terms.
    #[test]
    fn net_device_force_is_scaled_net_fingertip_force(
        i in input(), shape in shape(), w in wrenches(), scale in 0.5..4.0f64,
    ) {
        let (_, _, j) = setup(&i, scale, &shape);
        let [fa, fb] = device_forces(&j, &w[..shape.n]);
        let net: DVec3 = w[..shape.n].iter().map(|w| w.force).sum();
        prop_assert!((fa + fb - scale * net).length() <= 1e-12 * (1.0 + scale * net.length()));
    }

    /// Held rotation (tips closer than `min_aperture`, or pointing along the grasp axis): J is
    /// the derivative of the mapping actually applied, with no rotational terms.
    #[test]
    fn held_jacobian_matches_held_mapping(
        i in input(), shape in shape(), scale in 0.5..4.0f64, along in any::<bool>(),
        r_small in 3e-4..9e-4f64, w in wrenches(),
        du in prop::array::uniform6(-1.0..1.0f64),
    ) {
        // The held (degenerate) two-finger frame: a one-finger hand has no grasp axis to
        // degenerate (its own J is checked against differences in `grasp::feedback`).
        prop_assume!(shape.n >= 2);
        let du = unit6(du);
        let mut tracker = GrasperTracker::new(params(scale));
        tracker.update(&i);
        let e1 = (i.thumb - i.index).normalize();
        let centre = 0.5 * (i.thumb + i.index);
        let held_input = if along {
            // Gimbal pointing 1° off the grasp axis: below the 5° default.
            let off = e1.any_orthonormal_vector();
            FingertipInput { index_dir: Some(e1 + 0.0175 * off), ..i }
        } else {
            FingertipInput { thumb: centre + 0.5 * r_small * e1, index: centre - 0.5 * r_small * e1, ..i }
        };
        let up = {
            let mut t = tracker;
            t.update(&held_input)
        };
        let want = if along { Degeneracy::PointingAlongAxis } else { Degeneracy::CoincidentTips };
        prop_assert_eq!(up.held, Some(want));
        let j = jacobian(&held_input, &up, &shape);
        prop_assert!(j.angular.iter().all(|v| *v == DVec3::ZERO));
        // A smaller step: the aperture's curvature is 1/r with r down to 0.3 mm here, so
        // truncation is ~(ε/r)²; the step also stays well inside the held region.
        let motion = fd_motion(&tracker, &held_input, &shape, &du, 1e-7);
        let (mut lhs, mut rhs, mut mag) = (0.0, 0.0, 0.0);
        let [fa, fb] = device_forces(&j, &w[..shape.n]);
        lhs += fa.dot(DVec3::new(du[0], du[1], du[2])) + fb.dot(DVec3::new(du[3], du[4], du[5]));
        for k in 0..shape.n {
            let (dp, dw) = motion[k];
            prop_assert!(dw.length() < 1e-9, "held frame rotated: {dw:?}");
            let lin: DVec3 = (0..INPUT_DIM).map(|c| j.linear[k][c] * du[c]).sum();
            prop_assert!((lin - dp).length() <= 1e-6 * (1.0 + dp.length()),
                "finger {k}: J δu {lin:?} vs FD {dp:?}");
            rhs += w[k].force.dot(dp);
            mag += w[k].force.length() * dp.length();
        }
        prop_assert!((lhs - rhs).abs() <= 1e-6 * mag + 1e-12);
    }

    /// No wrench or input, however wild, makes the device force non-finite.
    #[test]
    fn device_forces_are_always_finite(
        i in input(), shape in shape(), scale in 0.5..4.0f64,
        fx in any::<f64>(), tz in any::<f64>(), k in 0..MAX_FINGERS,
    ) {
        let (_, _, j) = setup(&i, scale, &shape);
        let mut w = [Wrench { force: DVec3::X, torque: DVec3::Y }; MAX_FINGERS];
        w[k].force.x = fx;
        w[k].torque.z = tz;
        let f = device_forces(&j, &w);
        prop_assert!(f[0].is_finite() && f[1].is_finite());
        // Fewer wrenches than fingers is allowed too.
        let f = device_forces(&j, &w[..k]);
        prop_assert!(f[0].is_finite() && f[1].is_finite());
    }
}

/// Rough cost of one haptic tick's feedback (jacobian + device_forces) for a five-finger hand.
/// Run with `cargo test --release --test jacobian_matches_virtual_work -- --ignored
/// --nocapture` for representative numbers; debug builds are several times slower.
#[test]
#[ignore]
fn feedback_cost() {
    let i = FingertipInput {
        thumb: DVec3::new(0.03, -0.01, 0.02),
        index: DVec3::new(-0.02, 0.015, -0.01),
        index_dir: Some(DVec3::new(0.3, -0.4, -1.0)),
    };
    let shape = HandShape::circular(5).expect("5 fingers");
    let up = GrasperTracker::new(GrasperParams::default()).update(&i);
    let w = [Wrench {
        force: DVec3::new(0.1, -2.0, 0.5),
        torque: DVec3::new(0.01, 0.0, -0.02),
    }; 5];
    let iters = 200_000;
    let start = std::time::Instant::now();
    let mut acc = DVec3::ZERO;
    for k in 0..iters {
        let mut inp = i;
        inp.thumb.x += k as f64 * 1e-9;
        let j = jacobian(std::hint::black_box(&inp), &up, &shape);
        acc += device_forces(&j, std::hint::black_box(&w))[0];
    }
    let ns = start.elapsed().as_nanos() as f64 / iters as f64;
    println!("jacobian + device_forces: {ns:.0} ns per tick ({acc:?})");
}
