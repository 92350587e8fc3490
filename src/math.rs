//! Rigid transforms over glam's f64 types, shared by every module.
//!
//! Everything upstream of the GPU works in f64: a proxy sphere of 5 mm on a mesh with 0.2 mm
//! triangles must hold a penetration tolerance of 1e-6 m, which f32 cannot represent next to
//! world coordinates of a metre.

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

/// A rigid transform in SE(3): rotate, then translate.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    pub rotation: DQuat,
    pub translation: DVec3,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    pub const IDENTITY: Pose = Pose {
        rotation: DQuat::IDENTITY,
        translation: DVec3::ZERO,
    };

    pub fn new(rotation: DQuat, translation: DVec3) -> Self {
        Self {
            rotation,
            translation,
        }
    }

    pub fn from_translation(translation: DVec3) -> Self {
        Self {
            rotation: DQuat::IDENTITY,
            translation,
        }
    }

    /// Builds a pose from an orthonormal right-handed frame given as matrix columns.
    pub fn from_frame(axes: DMat3, translation: DVec3) -> Self {
        Self {
            rotation: DQuat::from_mat3(&axes).normalize(),
            translation,
        }
    }

    #[inline]
    pub fn transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation * p + self.translation
    }

    #[inline]
    pub fn transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation * v
    }

    #[inline]
    pub fn inverse_transform_point(&self, p: DVec3) -> DVec3 {
        self.rotation.inverse() * (p - self.translation)
    }

    #[inline]
    pub fn inverse_transform_vector(&self, v: DVec3) -> DVec3 {
        self.rotation.inverse() * v
    }

    #[inline]
    pub fn inverse(&self) -> Pose {
        let inv = self.rotation.inverse();
        Pose {
            rotation: inv,
            translation: -(inv * self.translation),
        }
    }

    /// `self * rhs`: apply `rhs` first, then `self` (frames compose left to right, as in eq 7).
    #[inline]
    pub fn mul_pose(&self, rhs: &Pose) -> Pose {
        Pose {
            rotation: (self.rotation * rhs.rotation).normalize(),
            translation: self.transform_point(rhs.translation),
        }
    }

    pub fn is_finite(&self) -> bool {
        self.rotation.is_finite() && self.translation.is_finite()
    }
}

/// Rotation vector (axis × angle, |angle| ≤ π) of the rotation that takes `from` to `to`,
/// expressed in the world frame: `to = exp(ω) · from`. This is the SO(3) "difference" that
/// the rotational half of the spring-damper of eq 10 acts on.
#[inline]
pub fn rotation_difference(to: DQuat, from: DQuat) -> DVec3 {
    let mut q = to * from.inverse();
    if q.w < 0.0 {
        q = -q;
    }
    let s = q.xyz().length();
    if s < 1e-12 {
        // Small-angle limit of 2·asin(s)/s · xyz.
        return 2.0 * q.xyz();
    }
    let angle = 2.0 * s.atan2(q.w);
    q.xyz() * (angle / s)
}

/// Splits `q` into a twist about the unit axis `axis` and the remaining swing, with
/// `q = twist * swing`. Returns `(twist_angle, swing)`; the soft-finger proxy limits only the
/// twist part (torsional friction about the contact normal, eq 8–9).
pub fn twist_swing(q: DQuat, axis: DVec3) -> (f64, DQuat) {
    let q = if q.w < 0.0 { -q } else { q };
    let proj = axis * q.xyz().dot(axis);
    let twist = DQuat::from_xyzw(proj.x, proj.y, proj.z, q.w);
    let len = twist.length();
    if len < 1e-12 {
        // 180° swing: no well-defined twist; treat it as zero.
        return (0.0, q);
    }
    let twist = twist / len;
    let angle = 2.0 * twist.xyz().dot(axis).atan2(twist.w);
    let swing = twist.inverse() * q;
    (angle, swing.normalize())
}

/// The rigid transform `T` minimising `Σ |T·from_i − to_i|²` (Kabsch: SVD of the
/// cross-covariance, with the reflection case turned into the nearest rotation), and the RMS
/// residual in the units of the points. Used wherever two point sets name the same physical
/// points in two frames: a rig's fingertips vs θ_d's reference tips (the wrist offset of an
/// imported hand), haptic-device tips vs tracked controller tips (colocation calibration).
/// `None` for fewer than 3 pairs, non-finite points, or collinear points (rotation about their
/// line undetermined).
pub fn rigid_fit(from: &[DVec3], to: &[DVec3]) -> Option<(Pose, f64)> {
    let n = from.len();
    if n < 3 || to.len() != n || from.iter().chain(to).any(|p| !p.is_finite()) {
        return None;
    }
    let ca = from.iter().copied().sum::<DVec3>() / n as f64;
    let cb = to.iter().copied().sum::<DVec3>() / n as f64;
    let mut h = nalgebra::Matrix3::<f64>::zeros();
    for (a, b) in from.iter().zip(to) {
        let (a, b) = (*a - ca, *b - cb);
        h += nalgebra::Vector3::new(a.x, a.y, a.z)
            * nalgebra::Vector3::new(b.x, b.y, b.z).transpose();
    }
    let svd = h.svd(true, true);
    let (u, v_t) = (svd.u?, svd.v_t?);
    let s = svd.singular_values;
    // Rank < 2: the points are (nearly) collinear.
    if s[1] <= 1e-12 * s[0].max(1e-300) {
        return None;
    }
    let mut d = nalgebra::Matrix3::<f64>::identity();
    if (v_t.transpose() * u.transpose()).determinant() < 0.0 {
        d[(2, 2)] = -1.0;
    }
    let r = v_t.transpose() * d * u.transpose();
    let axes = DMat3::from_cols_array(&[
        r[(0, 0)],
        r[(1, 0)],
        r[(2, 0)],
        r[(0, 1)],
        r[(1, 1)],
        r[(2, 1)],
        r[(0, 2)],
        r[(1, 2)],
        r[(2, 2)],
    ]);
    let rotation = DQuat::from_mat3(&axes).normalize();
    let pose = Pose::new(rotation, cb - rotation * ca);
    let sq: f64 = from
        .iter()
        .zip(to)
        .map(|(a, b)| (pose.transform_point(*a) - *b).length_squared())
        .sum();
    Some((pose, (sq / n as f64).sqrt()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rigid_fit_recovers_a_known_transform() {
        let truth = Pose::new(
            DQuat::from_euler(glam::EulerRot::YXZ, 2.5, -0.4, 0.9),
            DVec3::new(0.3, -1.2, 0.05),
        );
        let from = [
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(0.1, 0.0, 0.0),
            DVec3::new(0.0, 0.2, 0.0),
            DVec3::new(0.0, 0.0, 0.3),
            DVec3::new(-0.1, 0.05, 0.07),
        ];
        let to: Vec<DVec3> = from.iter().map(|p| truth.transform_point(*p)).collect();
        let (fit, rms) = rigid_fit(&from, &to).expect("fit");
        assert!(rms < 1e-12, "{rms}");
        assert!((fit.translation - truth.translation).length() < 1e-12);
        assert!(fit.rotation.angle_between(truth.rotation) < 1e-12);
        // Planar points (a mirror image is also a perfect fit) still give a proper rotation.
        let planar = [DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.0), DVec3::ZERO];
        let to: Vec<DVec3> = planar.iter().map(|p| truth.transform_point(*p)).collect();
        let (fit, rms) = rigid_fit(&planar, &to).expect("planar fit");
        assert!(rms < 1e-12 && fit.rotation.angle_between(truth.rotation) < 1e-12);
        // Noise gives the RMS residual, and degenerate inputs refuse.
        let noisy: Vec<DVec3> = to
            .iter()
            .enumerate()
            .map(|(i, p)| *p + DVec3::splat(if i % 2 == 0 { 1e-3 } else { -1e-3 }))
            .collect();
        let (_, rms) = rigid_fit(&planar, &noisy).expect("noisy fit");
        assert!(rms > 1e-4 && rms < 2e-3, "{rms}");
        assert!(rigid_fit(&planar[..2], &to[..2]).is_none());
        let line = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        assert!(rigid_fit(&line, &line).is_none());
        assert!(rigid_fit(&[DVec3::NAN, DVec3::X, DVec3::Y], &planar[..3]).is_none());
    }

    #[test]
    fn pose_inverse_round_trips() {
        let p = Pose::new(
            DQuat::from_euler(glam::EulerRot::XYZ, 0.3, -1.1, 2.0),
            DVec3::new(0.1, -0.2, 0.3),
        );
        let x = DVec3::new(0.4, 0.5, -0.6);
        let back = p.inverse_transform_point(p.transform_point(x));
        assert!((back - x).length() < 1e-14);
        let id = p.mul_pose(&p.inverse());
        assert!(id.translation.length() < 1e-14);
        assert!(id.rotation.angle_between(DQuat::IDENTITY) < 1e-7);
    }

    #[test]
    fn rotation_difference_recovers_axis_angle() {
        let from = DQuat::from_rotation_y(0.4);
        let omega = DVec3::new(0.2, -0.5, 0.1);
        let to = DQuat::from_scaled_axis(omega) * from;
        let got = rotation_difference(to, from);
        assert!((got - omega).length() < 1e-12, "{got:?}");
    }

    #[test]
    fn twist_swing_recomposes() {
        let axis = DVec3::new(1.0, 2.0, -0.5).normalize();
        let q = DQuat::from_axis_angle(axis, 0.7) * DQuat::from_rotation_x(0.3);
        let (angle, swing) = twist_swing(q, axis);
        let back = DQuat::from_axis_angle(axis, angle) * swing;
        assert!(back.angle_between(q) < 1e-9);
        // The swing has no component about the axis.
        assert!(swing.xyz().dot(axis).abs() < 1e-12);
    }
}
