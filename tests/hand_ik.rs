//! §4.5 IK on the procedural rigs: fingertips land on the θ_d reference tips (eq 5–7) within
//! 1 mm, limits hold, unreachable targets stay finite, smooth paths give smooth poses, and a
//! free wrist never does worse than a fixed one.

use glam::{DQuat, DVec3};
use graspxr::grasp::MAX_FINGERS;
use graspxr::grasp::grasper::Grasper;
use graspxr::grasp::shape::{Morphology, reference_tips};
use graspxr::hand::{HandPose, HandRig, IkSolver, WristMode};
use graspxr::math::Pose;

/// Small deterministic generator (xorshift), so failures reproduce.
struct Rng(u64);
impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.next()
    }
    fn pose(&mut self) -> Pose {
        let axis = DVec3::new(
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
            self.range(-1.0, 1.0),
        )
        .normalize_or(DVec3::X);
        Pose::new(
            DQuat::from_axis_angle(axis, self.range(0.0, std::f64::consts::PI)),
            DVec3::new(
                self.range(-0.5, 0.5),
                self.range(0.5, 1.5),
                self.range(-0.5, 0.5),
            ),
        )
    }
}

fn targets(m: Morphology, pose: Pose, aperture: f64) -> [Pose; MAX_FINGERS] {
    let g = Grasper {
        pose,
        aperture,
        pointing: DVec3::NEG_Z,
    };
    let mut out = [Pose::IDENTITY; MAX_FINGERS];
    reference_tips(&g, &m.default_shape(), &mut out);
    out
}

fn assert_within_limits(rig: &HandRig, pose: &HandPose) {
    for (j, joint) in rig.joints.iter().enumerate() {
        let a = pose.angles[j];
        assert!(a.is_finite());
        assert!(
            joint.limits.contains(a, 1e-9),
            "{} {a:?} {:?}",
            joint.name,
            joint.limits
        );
    }
}

#[test]
fn fingertips_reach_reference_tips_within_1mm() {
    let mut rng = Rng(0x5eed_1234_abcd);
    for m in Morphology::ALL {
        let rig = HandRig::procedural(m);
        let n = m.fingers();
        let mut worst = 0.0f64;
        let mut iters = 0;
        for _ in 0..6 {
            let g = rng.pose();
            // A fresh solver per grasper pose (cold start), then the aperture sweep warm-starts.
            let mut ik = IkSolver::new(&rig);
            for step in 0..=14 {
                let r = 0.03 + 0.005 * step as f64;
                let tips = targets(m, g, r);
                let res = ik.solve(&rig, &g, &tips[..n], WristMode::Fixed);
                assert_within_limits(&rig, &res.pose);
                for (f, tip) in tips.iter().take(n).enumerate() {
                    let e = res.tip_error_m[f];
                    let direct =
                        (rig.fingertip_world(&res.pose, f).translation - tip.translation).length();
                    assert!((e - direct).abs() < 1e-9, "reported {e} vs {direct}");
                    assert!(e <= 1e-3, "{m} finger {f} aperture {r}: error {e}");
                    worst = worst.max(e);
                }
                iters = iters.max(res.iterations);
            }
        }
        println!(
            "{m}: worst tip error {:.3} mm, max iterations {iters}",
            worst * 1e3
        );
    }
}

#[test]
fn unreachable_targets_stay_finite_and_report_error() {
    for m in Morphology::ALL {
        let rig = HandRig::procedural(m);
        let n = m.fingers();
        let g = Pose::from_translation(DVec3::new(0.0, 1.0, 0.0));
        let mut tips = targets(m, g, 0.06);
        for t in tips.iter_mut().take(n) {
            t.translation += DVec3::new(2.0, 0.0, 0.0);
        }
        for mode in [WristMode::Fixed, WristMode::Free] {
            let mut ik = IkSolver::new(&rig);
            let res = ik.solve(&rig, &g, &tips[..n], mode);
            assert!(res.pose.wrist.is_finite());
            assert!(res.pose.rotations.iter().all(|q| q.is_finite()));
            assert_within_limits(&rig, &res.pose);
            for f in 0..n {
                assert!(
                    res.tip_error_m[f].is_finite() && res.tip_error_m[f] > 1.5,
                    "{m} {mode:?}"
                );
            }
        }
        // Non-finite targets are held and reported as infinite error, not NaN.
        let mut ik = IkSolver::new(&rig);
        let mut bad = targets(m, g, 0.06);
        bad[0].translation.x = f64::NAN;
        let res = ik.solve(&rig, &g, &bad[..n], WristMode::Free);
        assert!(res.tip_error_m[0].is_infinite() && res.tip_error_m[1] < 1e-3);
        assert!(res.pose.angles.iter().all(|a| a.is_finite()));
    }
}

#[test]
fn smooth_target_path_gives_smooth_joint_angles() {
    for m in Morphology::ALL {
        let rig = HandRig::procedural(m);
        let n = m.fingers();
        let mut ik = IkSolver::new(&rig);
        let mut prev: Option<HandPose> = None;
        let mut prev_tips: Option<[Pose; MAX_FINGERS]> = None;
        let mut worst = 0.0f64;
        for k in 0..200 {
            let t = k as f64 / 199.0;
            // Grasper sweeps 10 cm and turns 0.6 rad while the aperture opens from 3 to 10 cm.
            let g = Pose::new(
                DQuat::from_rotation_y(0.6 * t) * DQuat::from_rotation_x(0.3),
                DVec3::new(0.1 * t, 1.0, 0.02 * (6.0 * t).sin()),
            );
            let tips = targets(m, g, 0.03 + 0.07 * t);
            if let Some(p) = prev_tips {
                for f in 0..n {
                    assert!((tips[f].translation - p[f].translation).length() < 2e-3);
                }
            }
            let res = ik.solve(&rig, &g, &tips[..n], WristMode::Fixed);
            assert!(
                res.tip_error_m[..n].iter().all(|&e| e <= 1e-3),
                "{m} frame {k}"
            );
            if let Some(p) = &prev {
                for (a, b) in res.pose.angles.iter().zip(&p.angles) {
                    worst = worst.max((*a - *b).abs().max_element());
                }
            }
            prev = Some(res.pose);
            prev_tips = Some(tips);
        }
        println!("{m}: max per-frame joint change {worst:.4} rad");
        assert!(worst < 0.2, "{m}: {worst}");
    }
}

#[test]
fn free_wrist_never_worse_and_reaches_further() {
    let mut rng = Rng(0xfeed_beef);
    for m in Morphology::ALL {
        let rig = HandRig::procedural(m);
        let n = m.fingers();
        let mut gained = 0.0f64;
        for trial in 0..8 {
            let g = rng.pose();
            // Targets pushed out of the fixed-wrist workspace: a 3–6 cm shift along −e3.
            let shift = g.rotation * DVec3::new(0.0, 0.0, -0.03 - 0.004 * trial as f64);
            let mut tips = targets(m, g, 0.06);
            for t in tips.iter_mut().take(n) {
                t.translation += shift;
            }
            let fixed = IkSolver::new(&rig).solve(&rig, &g, &tips[..n], WristMode::Fixed);
            let mut ik = IkSolver::new(&rig);
            let mut free = ik.solve(&rig, &g, &tips[..n], WristMode::Free);
            for _ in 0..3 {
                free = ik.solve(&rig, &g, &tips[..n], WristMode::Free);
            }
            let worst = |r: &graspxr::hand::IkResult| {
                r.tip_error_m[..n].iter().cloned().fold(0.0, f64::max)
            };
            assert!(
                worst(&free) <= worst(&fixed) + 1e-4,
                "{m}: free {} fixed {}",
                worst(&free),
                worst(&fixed)
            );
            assert_within_limits(&rig, &free.pose);
            gained = gained.max(worst(&fixed) - worst(&free));
            // The wrist moved only a little.
            let base = g.mul_pose(&rig.wrist_offset);
            assert!((free.pose.wrist.translation - base.translation).length() <= 0.08 + 1e-9);
        }
        println!("{m}: free wrist gains up to {:.1} mm", gained * 1e3);
        assert!(gained > 5e-3, "{m}: free wrist never helped");
    }
}

/// Warm starting is what makes per-frame IK cheap: along a smooth path each solve is a small
/// correction (speed itself is measured by the benchmarks, not here).
#[test]
fn warm_solves_along_a_path_take_fewer_iterations_than_cold() {
    let rig = HandRig::procedural(Morphology::Human);
    let frames = 300;
    let mut mean = [0.0f64; 2];
    for (slot, warm) in [(0, true), (1, false)] {
        let mut ik = IkSolver::new(&rig);
        let mut total = 0u32;
        for k in 0..frames {
            let t = k as f64 / frames as f64;
            let g = Pose::new(
                DQuat::from_rotation_y(0.5 * t),
                DVec3::new(0.05 * t, 1.0, 0.0),
            );
            let tips = targets(Morphology::Human, g, 0.04 + 0.04 * t);
            if !warm {
                ik.reset();
            }
            let res = ik.solve(&rig, &g, &tips[..5], WristMode::Fixed);
            assert!(res.tip_error_m[..5].iter().all(|&e| e <= 1e-3), "frame {k}");
            if k > 0 {
                total += res.iterations;
            }
        }
        mean[slot] = total as f64 / (frames - 1) as f64;
    }
    println!(
        "human: {:.2} iterations per frame warm, {:.2} cold",
        mean[0], mean[1]
    );
    assert!(mean[0] < 0.8 * mean[1], "{mean:?}");
}

/// Fingertip targets a rig can certainly reach: forward kinematics of a smooth joint path
/// inside the limits. IK with the wrist fixed must track them to 1 mm; this is the "wherever
/// reachable" of §4.5 for rigs whose proportions do not match θ_d (imported skins).
fn track_reachable_path(rig: &HandRig, seed: u64) -> f64 {
    let mut rng = Rng(seed);
    let n = rig.fingers.len();
    let g = rng.pose();
    let wrist = g.mul_pose(&rig.wrist_offset);
    let mid: Vec<DVec3> = rig
        .joints
        .iter()
        .map(|j| (j.limits.min + j.limits.max) * 0.5)
        .collect();
    let amp: Vec<DVec3> = rig
        .joints
        .iter()
        .map(|j| (j.limits.max - j.limits.min) * 0.4)
        .collect();
    let phase: Vec<DVec3> = rig
        .joints
        .iter()
        .map(|_| {
            DVec3::new(
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
                rng.range(0.0, 6.3),
            )
        })
        .collect();
    let mut ik = IkSolver::new(rig);
    // Start the solver on the path's first pose's neighbourhood, as a take does after its
    // first frames.
    let mut worst = 0.0f64;
    for k in 0..150 {
        let t = k as f64 / 149.0 * std::f64::consts::TAU;
        let angles: Vec<DVec3> = (0..rig.joints.len())
            .map(|j| {
                let s = DVec3::new(
                    (t + phase[j].x).sin(),
                    (t + phase[j].y).sin(),
                    (t + phase[j].z).sin(),
                );
                rig.joints[j].limits.clamp(mid[j] + amp[j] * s)
            })
            .collect();
        let truth = HandPose::from_angles(wrist, angles);
        let tips: Vec<Pose> = (0..n).map(|f| rig.fingertip_world(&truth, f)).collect();
        let res = ik.solve(rig, &g, &tips, WristMode::Fixed);
        assert_within_limits(rig, &res.pose);
        if k >= 3 {
            worst = worst.max(res.tip_error_m[..n].iter().cloned().fold(0.0, f64::max));
        }
    }
    worst
}

#[test]
fn reachable_targets_are_tracked_within_1mm() {
    for m in Morphology::ALL {
        let rig = HandRig::procedural(m);
        let worst = track_reachable_path(&rig, 0x1234_5678 + m.fingers() as u64);
        println!(
            "{m}: worst tip error on a reachable path {:.3} mm",
            worst * 1e3
        );
        assert!(worst <= 1e-3, "{m}: {worst}");
    }
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/hands");
    for side in ["left", "right"] {
        let rig =
            HandRig::from_gltf(&dir.join(format!("generic-hand-{side}.glb"))).expect("import");
        for seed in [1u64, 2, 3] {
            let worst = track_reachable_path(&rig, 0xabcd_0000 + seed);
            println!(
                "{side} hand seed {seed}: worst tip error {:.3} mm",
                worst * 1e3
            );
            assert!(worst <= 1e-3, "{side} seed {seed}: {worst}");
        }
    }
}

/// The imported WebXR hand's proportions are not θ_d's: its wrist offset is fitted on import
/// so θ_d's reference tips are reachable over the middle of the aperture range with the wrist
/// fixed, and over most of it with the wrist free (the guessed offset missed by 30–36 mm).
#[test]
fn imported_hand_wrist_offset_is_fitted_to_theta_d() {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("assets/hands/generic-hand-right.glb");
    let rig = HandRig::from_gltf(&path).expect("import");
    let g = Pose::from_translation(DVec3::new(0.0, 1.0, 0.0));
    for mode in [WristMode::Fixed, WristMode::Free] {
        let mut ik = IkSolver::new(&rig);
        let mut rows = Vec::new();
        for k in 0..=12 {
            let r = 0.09 - 0.005 * k as f64;
            let tips = targets(Morphology::Human, g, r);
            let mut res = ik.solve(&rig, &g, &tips[..5], mode);
            for _ in 0..2 {
                res = ik.solve(&rig, &g, &tips[..5], mode);
            }
            let worst = res.tip_error_m[..5].iter().cloned().fold(0.0, f64::max);
            rows.push((r, worst));
        }
        println!(
            "{mode:?}: {:?}",
            rows.iter()
                .map(|(r, e)| format!("{:.0}mm:{:.1}", r * 1e3, e * 1e3))
                .collect::<Vec<_>>()
        );
        let mid = rows
            .iter()
            .filter(|(r, _)| (0.05..=0.055 + 1e-9).contains(r));
        for (r, e) in mid {
            assert!(*e <= 1e-3, "{mode:?} aperture {r}: {e}");
        }
        let all = rows.iter().map(|(_, e)| *e).fold(0.0, f64::max);
        let bound = if mode == WristMode::Free { 3e-3 } else { 10e-3 };
        assert!(all <= bound, "{mode:?}: worst {all}");
    }
}
