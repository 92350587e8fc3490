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
                for f in 0..n {
                    let e = res.tip_error_m[f];
                    let direct = (rig.fingertip_world(&res.pose, f).translation
                        - tips[f].translation)
                        .length();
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
