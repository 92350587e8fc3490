//! Synthesised 26-joint hands (XR_EXT_hand_tracking, XR_HAND_JOINT_SET_DEFAULT_EXT).
//!
//! A nominal adult hand (palm ~9 cm) is laid out in the wrist's joint frame (+Y = back of
//! the hand, -Z = towards the fingertips, as OpenXR defines joint frames). When a script
//! gives `thumb_tip` / `index_tip`, that tip is placed *exactly* there and the finger's
//! intermediate joints are spread along a bent chain (a quadratic curve leaving the
//! metacarpal along its bone, about as long as the nominal finger), which is what grasp
//! tests need: the two tips are the paper's input u (eq 1), the rest only has to look right.

use crate::pose::Pose;
use crate::script::{Hand, HandSample};
use glam::{DMat3, DQuat, DVec3};

pub(crate) const JOINT_COUNT: usize = 26;
const PALM: usize = 0;
const WRIST: usize = 1;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Finger {
    Thumb,
    Index,
    Middle,
    Ring,
    Little,
}

impl Finger {
    const ALL: [Finger; 5] = [
        Finger::Thumb,
        Finger::Index,
        Finger::Middle,
        Finger::Ring,
        Finger::Little,
    ];

    /// Joint indices of this finger, metacarpal first, tip last.
    fn joints(self) -> &'static [usize] {
        match self {
            Finger::Thumb => &[2, 3, 4, 5],
            Finger::Index => &[6, 7, 8, 9, 10],
            Finger::Middle => &[11, 12, 13, 14, 15],
            Finger::Ring => &[16, 17, 18, 19, 20],
            Finger::Little => &[21, 22, 23, 24, 25],
        }
    }

    pub(crate) fn tip_joint(self) -> usize {
        *self.joints().last().expect("fingers have joints")
    }
}

/// A joint's pose in STAGE and its radius.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Joint {
    pub(crate) pose: Pose,
    pub(crate) radius: f64,
}

/// +1 when the thumb is on the joint frame's +X side (left hand), -1 for the right hand.
fn thumb_side(hand: Hand) -> f64 {
    match hand {
        Hand::Left => 1.0,
        Hand::Right => -1.0,
    }
}

/// Nominal joint positions of one finger in the wrist frame.
fn nominal_chain(hand: Hand, f: Finger) -> Vec<DVec3> {
    let s = thumb_side(hand);
    if f == Finger::Thumb {
        return vec![
            DVec3::new(s * 0.020, -0.010, -0.020),
            DVec3::new(s * 0.045, -0.020, -0.045),
            DVec3::new(s * 0.060, -0.028, -0.075),
            DVec3::new(s * 0.068, -0.032, -0.100),
        ];
    }
    let (lat, palm, segs) = match f {
        Finger::Index => (0.022, 0.085, [0.042, 0.025, 0.022]),
        Finger::Middle => (0.0, 0.090, [0.046, 0.028, 0.023]),
        Finger::Ring => (-0.020, 0.085, [0.043, 0.027, 0.022]),
        _ => (-0.038, 0.078, [0.034, 0.019, 0.020]),
    };
    let mut out = vec![
        DVec3::new(s * lat * 0.5, 0.0, -0.015),
        DVec3::new(s * lat, 0.0, -palm),
    ];
    let dir = DVec3::new(0.0, -0.15, -1.0).normalize();
    for l in segs {
        let last = *out.last().expect("non-empty");
        out.push(last + dir * l);
    }
    out
}

/// The nominal (relaxed, straight-ish) tip of a finger for a given wrist pose.
pub(crate) fn nominal_tip(hand: Hand, f: Finger, wrist: &Pose) -> DVec3 {
    wrist.transform_point(*nominal_chain(hand, f).last().expect("non-empty"))
}

fn bezier(m: DVec3, c: DVec3, t: DVec3, u: f64) -> DVec3 {
    m * (1.0 - u) * (1.0 - u) + c * (2.0 * u * (1.0 - u)) + t * (u * u)
}

const SAMPLES: usize = 64;

fn curve_length(m: DVec3, c: DVec3, t: DVec3) -> f64 {
    (0..SAMPLES)
        .map(|i| {
            let (a, b) = (i as f64 / SAMPLES as f64, (i + 1) as f64 / SAMPLES as f64);
            (bezier(m, c, t, b) - bezier(m, c, t, a)).length()
        })
        .sum()
}

/// Re-lays a chain so that it starts at the nominal metacarpal and ends exactly at `tip`.
fn bend_chain(nominal: &[DVec3], tip: DVec3) -> Vec<DVec3> {
    let m = nominal[0];
    let seg: Vec<f64> = nominal.windows(2).map(|w| (w[1] - w[0]).length()).collect();
    let total: f64 = seg.iter().sum();
    let dir0 = (nominal[1] - m).normalize();
    let chord = (tip - m).length();
    // Longer control arm → more bend; find the arm whose curve is about the finger's length.
    let (mut lo, mut hi) = (0.0, 2.0 * total);
    let mut arm = chord * 0.5;
    if chord < total {
        for _ in 0..30 {
            arm = 0.5 * (lo + hi);
            if curve_length(m, m + dir0 * arm, tip) > total {
                hi = arm
            } else {
                lo = arm
            }
        }
    }
    let c = m + dir0 * arm;
    // Arc-length table, then joints at the nominal fractions.
    let pts: Vec<DVec3> = (0..=SAMPLES)
        .map(|i| bezier(m, c, tip, i as f64 / SAMPLES as f64))
        .collect();
    let mut cum = vec![0.0];
    for w in pts.windows(2) {
        cum.push(cum.last().expect("non-empty") + (w[1] - w[0]).length());
    }
    let len = *cum.last().expect("non-empty");
    let mut out = vec![m];
    let mut acc = 0.0;
    for l in &seg[..seg.len() - 1] {
        acc += l;
        let target = acc / total * len;
        let k = cum
            .iter()
            .position(|&c| c >= target)
            .unwrap_or(SAMPLES)
            .max(1);
        let a = if cum[k] > cum[k - 1] {
            (target - cum[k - 1]) / (cum[k] - cum[k - 1])
        } else {
            0.0
        };
        out.push(pts[k - 1].lerp(pts[k], a));
    }
    out.push(tip);
    out
}

/// Joint orientation: -Z along the bone (towards the tip), +Y towards the back of the hand.
fn bone_frame(along: DVec3, dorsal: DVec3) -> DQuat {
    let z = -along.normalize_or_zero();
    if z == DVec3::ZERO {
        return DQuat::IDENTITY;
    }
    let mut x = dorsal.cross(z);
    if x.length_squared() < 1e-12 {
        x = DVec3::X.cross(z);
    }
    let x = x.normalize();
    let y = z.cross(x);
    DQuat::from_mat3(&DMat3::from_cols(x, y, z)).normalize()
}

/// All 26 joints of a hand in STAGE, in XrHandJointEXT order.
pub(crate) fn joints(hand: Hand, s: &HandSample) -> [Joint; JOINT_COUNT] {
    let wrist = s.wrist;
    let inv = wrist.inverse();
    let mut out = [Joint {
        pose: wrist,
        radius: 0.010,
    }; JOINT_COUNT];
    out[PALM].pose = wrist.mul(&Pose::new(DVec3::new(0.0, 0.0, -0.0525), DQuat::IDENTITY));
    out[WRIST].pose = wrist;
    for f in Finger::ALL {
        let nominal = nominal_chain(hand, f);
        let target = match f {
            Finger::Thumb => s.thumb_tip,
            Finger::Index => s.index_tip,
            _ => None,
        };
        let local = match target {
            Some(t) => bend_chain(&nominal, inv.transform_point(t)),
            None => nominal,
        };
        let ids = f.joints();
        for (k, &id) in ids.iter().enumerate() {
            let along = if k + 1 < local.len() {
                local[k + 1] - local[k]
            } else {
                local[k] - local[k - 1]
            };
            let q = bone_frame(along, DVec3::Y);
            out[id] = Joint {
                pose: wrist.mul(&Pose::new(local[k], q)),
                radius: if k + 1 == ids.len() { 0.008 } else { 0.010 },
            };
        }
        // Exactly where the script says, not through a round trip of the wrist transform.
        if let Some(t) = target {
            out[f.tip_joint()].pose.p = t;
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::script::default_wrist_orientation;

    fn sample(hand: Hand, thumb: Option<DVec3>, index: Option<DVec3>) -> HandSample {
        HandSample {
            wrist: Pose::new(DVec3::new(0.05, 1.0, -0.1), default_wrist_orientation(hand)),
            thumb_tip: thumb,
            index_tip: index,
            tracked: true,
        }
    }

    #[test]
    fn tips_are_exactly_where_the_script_puts_them() {
        let thumb = DVec3::new(0.03, 0.98, -0.19);
        let index = DVec3::new(0.06, 0.98, -0.21);
        for hand in Hand::BOTH {
            let j = joints(hand, &sample(hand, Some(thumb), Some(index)));
            assert_eq!(j[Finger::Thumb.tip_joint()].pose.p, thumb);
            assert_eq!(j[Finger::Index.tip_joint()].pose.p, index);
        }
    }

    #[test]
    fn bent_chain_is_continuous_and_starts_at_the_metacarpal() {
        let s = sample(Hand::Right, None, Some(DVec3::new(0.06, 0.98, -0.17)));
        let bent = joints(Hand::Right, &s);
        let straight = joints(Hand::Right, &sample(Hand::Right, None, None));
        assert!(
            (bent[6].pose.p - straight[6].pose.p).length() < 1e-12,
            "metacarpal fixed"
        );
        for w in [6, 7, 8, 9, 10].windows(2) {
            let d = (bent[w[1]].pose.p - bent[w[0]].pose.p).length();
            assert!(d > 0.005 && d < 0.08, "segment {w:?} length {d}");
        }
    }

    #[test]
    fn default_right_hand_has_fingers_forward_and_thumb_up() {
        let j = joints(Hand::Right, &sample(Hand::Right, None, None));
        let wrist = j[WRIST].pose.p;
        assert!(j[15].pose.p.z < wrist.z - 0.15, "middle tip ahead (-Z)");
        // Palm facing -X (a handshake): the thumb is above the little finger.
        assert!(j[5].pose.p.y > j[25].pose.p.y + 0.03, "thumb up");
        assert_eq!(j[10].radius, 0.008);
        assert_eq!(j[7].radius, 0.010);
        for joint in &j {
            assert!((joint.pose.q.length() - 1.0).abs() < 1e-9);
        }
    }
}
