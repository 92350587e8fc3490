//! Contact forces: the spring-damper in SE(3) of eq 10.
//!
//! f_i = C(h̃_i − h_i) + B(ḣ̃_i − ḣ_i) on the fingertip; the object it touches receives −f_i at
//! the contact point. The paper's point about C (200 N/m, far softer than the 1000 N/m a
//! single-point haptic surface would use) is that soft fingers make multi-finger grasps stable:
//! the reference may sink centimetres into the object before the grip gets firm.
//!
//! Damping acts only while a finger stays in contact over consecutive ticks: at contact onset
//! and release h̃ jumps relative to h, and differentiating that jump would kick the finger.

use super::{MAX_FINGERS, Wrench};
use crate::math::{Pose, rotation_difference};

pub use crate::types::ObjectLoad;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ForceParams {
    /// Linear stiffness C, N/m (paper: 200).
    pub stiffness: f64,
    /// Linear damping B, N·s/m.
    pub damping: f64,
    /// Rotational stiffness, N·m/rad. Default C·r² for a 5 mm pad: the torque a pad of that
    /// radius with linear stiffness C resists twisting with.
    pub rot_stiffness: f64,
    /// Rotational damping, N·m·s/rad.
    pub rot_damping: f64,
}

impl Default for ForceParams {
    fn default() -> Self {
        Self {
            stiffness: 200.0,
            damping: 0.5,
            rot_stiffness: 200.0 * 0.005 * 0.005,
            rot_damping: 0.0,
        }
    }
}

#[derive(Clone, Copy, Debug, Default)]
struct Previous {
    reference: Pose,
    compliant: Pose,
    in_contact: bool,
}

/// Per-finger eq 10 with the state needed for the damping term.
#[derive(Clone, Debug)]
pub struct SpringDamper {
    pub params: ForceParams,
    prev: [Option<Previous>; MAX_FINGERS],
}

impl SpringDamper {
    pub fn new(params: ForceParams) -> Self {
        Self {
            params,
            prev: [None; MAX_FINGERS],
        }
    }

    pub fn reset(&mut self) {
        self.prev = [None; MAX_FINGERS];
    }

    /// Wrench on fingertip `i` for this tick. `in_contact` says whether the proxy touches
    /// anything (eq 9's case split); without contact h̃ = h and the wrench is zero.
    pub fn wrench(
        &mut self,
        i: usize,
        compliant: &Pose,
        reference: &Pose,
        in_contact: bool,
        dt: f64,
    ) -> Wrench {
        let p = &self.params;
        let mut force = (compliant.translation - reference.translation) * p.stiffness;
        let mut torque =
            rotation_difference(compliant.rotation, reference.rotation) * p.rot_stiffness;
        if let Some(prev) = self.prev[i]
            && in_contact
            && prev.in_contact
            && dt > 0.0
        {
            let v_c = (compliant.translation - prev.compliant.translation) / dt;
            let v_r = (reference.translation - prev.reference.translation) / dt;
            force += (v_c - v_r) * p.damping;
            let w_c = rotation_difference(compliant.rotation, prev.compliant.rotation) / dt;
            let w_r = rotation_difference(reference.rotation, prev.reference.rotation) / dt;
            torque += (w_c - w_r) * p.rot_damping;
        }
        self.prev[i] = Some(Previous {
            reference: *reference,
            compliant: *compliant,
            in_contact,
        });
        if !in_contact || !force.is_finite() || !torque.is_finite() {
            return Wrench::default();
        }
        Wrench { force, torque }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DQuat, DVec3};

    #[test]
    fn force_is_linear_in_penetration_and_zero_without_contact() {
        let mut sd = SpringDamper::new(ForceParams::default());
        let proxy = Pose::from_translation(DVec3::new(0.0, 0.01, 0.0));
        for depth in [0.001, 0.002, 0.004, 0.02] {
            sd.reset();
            let reference = Pose::from_translation(DVec3::new(0.0, 0.01 - depth, 0.0));
            let w = sd.wrench(0, &proxy, &reference, true, 1e-3);
            assert!((w.force - DVec3::Y * 200.0 * depth).length() < 1e-12);
            assert_eq!(w.torque, DVec3::ZERO);
        }
        let w = sd.wrench(1, &proxy, &Pose::IDENTITY, false, 1e-3);
        assert_eq!(w, Wrench::default());
    }

    #[test]
    fn damping_opposes_relative_velocity_only_in_sustained_contact() {
        let mut sd = SpringDamper::new(ForceParams::default());
        let proxy = Pose::IDENTITY;
        let r0 = Pose::from_translation(DVec3::new(0.0, -0.001, 0.0));
        let r1 = Pose::from_translation(DVec3::new(0.0, -0.002, 0.0));
        let w0 = sd.wrench(0, &proxy, &r0, true, 1e-3);
        assert!((w0.force.y - 0.2).abs() < 1e-12);
        // Reference moving in at 1 m/s: damping adds B·1 m/s outward.
        let w1 = sd.wrench(0, &proxy, &r1, true, 1e-3);
        assert!((w1.force.y - (0.4 + 0.5)).abs() < 1e-9, "{:?}", w1.force);
    }

    #[test]
    fn twist_gives_restoring_torque() {
        let mut sd = SpringDamper::new(ForceParams::default());
        let proxy = Pose::IDENTITY;
        let reference = Pose::new(DQuat::from_rotation_y(0.1), DVec3::ZERO);
        let w = sd.wrench(0, &proxy, &reference, true, 1e-3);
        // The fingertip is twisted back toward the proxy: about −Y.
        assert!((w.torque - DVec3::new(0.0, -0.1 * 200.0 * 25e-6, 0.0)).length() < 1e-12);
    }
}
