//! Rigid poses in f64 (script evaluation and space algebra); f32 only at the API boundary.

use glam::{DQuat, DVec3};
use openxr_sys as xr;

/// A rigid transform: `p_world = q * p_local + p`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Pose {
    pub(crate) p: DVec3,
    pub(crate) q: DQuat,
}

impl Pose {
    pub(crate) const IDENTITY: Pose = Pose {
        p: DVec3::ZERO,
        q: DQuat::IDENTITY,
    };

    pub(crate) fn new(p: DVec3, q: DQuat) -> Self {
        Pose { p, q }
    }

    /// `self ∘ other`: `other` expressed in `self`'s frame, brought to the parent frame.
    pub(crate) fn mul(&self, other: &Pose) -> Pose {
        Pose {
            p: self.p + self.q * other.p,
            q: (self.q * other.q).normalize(),
        }
    }

    pub(crate) fn inverse(&self) -> Pose {
        let qi = self.q.inverse();
        Pose {
            p: -(qi * self.p),
            q: qi,
        }
    }

    pub(crate) fn transform_point(&self, v: DVec3) -> DVec3 {
        self.p + self.q * v
    }

    pub(crate) fn lerp(&self, other: &Pose, a: f64) -> Pose {
        Pose {
            p: self.p.lerp(other.p, a),
            q: self.q.slerp(other.q, a).normalize(),
        }
    }

    pub(crate) fn from_xr(p: &xr::Posef) -> Pose {
        Pose {
            p: DVec3::new(
                p.position.x as f64,
                p.position.y as f64,
                p.position.z as f64,
            ),
            q: DQuat::from_xyzw(
                p.orientation.x as f64,
                p.orientation.y as f64,
                p.orientation.z as f64,
                p.orientation.w as f64,
            ),
        }
    }

    pub(crate) fn to_xr(self) -> xr::Posef {
        let q = self.q.normalize();
        xr::Posef {
            orientation: xr::Quaternionf {
                x: q.x as f32,
                y: q.y as f32,
                z: q.z as f32,
                w: q.w as f32,
            },
            position: xr::Vector3f {
                x: self.p.x as f32,
                y: self.p.y as f32,
                z: self.p.z as f32,
            },
        }
    }

    /// JSON for captures: `{"position":[x,y,z],"orientation":[x,y,z,w]}`.
    pub(crate) fn to_json(self) -> serde_json::Value {
        serde_json::json!({
            "position": [self.p.x, self.p.y, self.p.z],
            "orientation": [self.q.x, self.q.y, self.q.z, self.q.w],
        })
    }
}

/// An XrPosef from the app is valid when its quaternion is unit length (spec: within 1%).
pub(crate) fn xr_pose_valid(p: &xr::Posef) -> bool {
    let o = &p.orientation;
    let n = (o.x * o.x + o.y * o.y + o.z * o.z + o.w * o.w).sqrt();
    n.is_finite() && (n - 1.0).abs() < 0.01
}

/// Orientation whose -Z looks from `eye` to `target`, +Y as close to world up as possible.
pub(crate) fn look_at(eye: DVec3, target: DVec3) -> DQuat {
    let fwd = (target - eye).normalize_or_zero();
    if fwd == DVec3::ZERO {
        return DQuat::IDENTITY;
    }
    let up_hint = if fwd.cross(DVec3::Y).length_squared() < 1e-12 {
        DVec3::Z
    } else {
        DVec3::Y
    };
    let z = -fwd;
    let x = up_hint.cross(z).normalize();
    let y = z.cross(x);
    DQuat::from_mat3(&glam::DMat3::from_cols(x, y, z)).normalize()
}

/// Removes pitch and roll: keeps only the rotation about +Y (LOCAL space's definition).
pub(crate) fn yaw_only(q: DQuat) -> DQuat {
    let f = q * DVec3::NEG_Z;
    let f = if f.x.abs() + f.z.abs() < 1e-9 {
        q * DVec3::Y * -f.y.signum()
    } else {
        f
    };
    let yaw = (-f.x).atan2(-f.z);
    DQuat::from_rotation_y(yaw)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn look_at_points_minus_z_at_target() {
        let q = look_at(DVec3::new(0.0, 1.6, 0.5), DVec3::new(0.0, 0.9, -0.2));
        let f = q * DVec3::NEG_Z;
        let want = (DVec3::new(0.0, 0.9, -0.2) - DVec3::new(0.0, 1.6, 0.5)).normalize();
        assert!((f - want).length() < 1e-12);
        assert!((q * DVec3::X).y.abs() < 1e-12, "no roll");
    }

    #[test]
    fn yaw_only_removes_pitch() {
        let q = DQuat::from_rotation_y(0.7) * DQuat::from_rotation_x(-0.5);
        let y = yaw_only(q);
        assert!(y.angle_between(DQuat::from_rotation_y(0.7)) < 1e-9);
    }

    #[test]
    fn inverse_round_trips() {
        let a = Pose::new(DVec3::new(1.0, 2.0, 3.0), DQuat::from_rotation_z(0.3));
        let b = a.mul(&a.inverse());
        assert!(b.p.length() < 1e-12 && b.q.angle_between(DQuat::IDENTITY) < 1e-9);
    }
}
