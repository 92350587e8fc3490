//! Where the panel floats in the headset, and where a pointer or a fingertip touches it.
//!
//! The desktop panel (egui) is drawn into its own swapchain and shown as a quad layer, so
//! the compositor samples it at full resolution instead of the eye buffers resampling it.
//! It hangs to the left of the virtual table, turned toward the user. A controller's aim
//! ray (or the tracked index tip poking through its plane) is mapped to panel pixels and
//! fed to egui as pointer events: the same widgets, the same actions as on the desktop.

use crate::math::Pose;
use glam::{DQuat, DVec3};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanelQuad {
    /// Centre and orientation in the stage; the quad faces its local +Z.
    pub pose: Pose,
    /// Width and height, metres.
    pub size_m: [f64; 2],
    /// Swapchain pixels.
    pub pixels: [u32; 2],
}

impl Default for PanelQuad {
    /// 34 × 48 cm at 2000 px/m, left of the table (which sits 0.8 m high, 0.35 m ahead of
    /// the stage origin), turned 35° toward the user and leaned back 15°.
    fn default() -> Self {
        Self {
            pose: Pose::new(
                DQuat::from_rotation_y(35f64.to_radians())
                    * DQuat::from_rotation_x(-15f64.to_radians()),
                DVec3::new(-0.45, 1.12, -0.22),
            ),
            size_m: [0.34, 0.48],
            pixels: [680, 960],
        }
    }
}

/// A touch on the panel, in panel pixels (origin top left).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PanelHit {
    pub px: [f32; 2],
    /// Distance from the ray origin (or fingertip) to the panel, metres.
    pub distance_m: f64,
}

impl PanelQuad {
    /// Panel pixels of a point on (or near) the panel plane, if within the panel.
    fn pixels_of(&self, p_stage: DVec3) -> Option<[f32; 2]> {
        let local = self.pose.inverse_transform_point(p_stage);
        let (w, h) = (self.size_m[0], self.size_m[1]);
        if local.x.abs() > w / 2.0 || local.y.abs() > h / 2.0 {
            return None;
        }
        Some([
            ((local.x / w + 0.5) * self.pixels[0] as f64) as f32,
            ((0.5 - local.y / h) * self.pixels[1] as f64) as f32,
        ])
    }

    /// Where the aim ray of `aim` (its −Z axis, OpenXR's pointing direction) meets the
    /// panel's front face, within 3 m.
    pub fn ray_hit(&self, aim: &Pose) -> Option<PanelHit> {
        let o = aim.translation;
        let d = aim.transform_vector(DVec3::NEG_Z);
        let n = self.pose.transform_vector(DVec3::Z);
        let denom = d.dot(n);
        if denom >= -1e-6 {
            // Parallel, or coming from behind the panel.
            return None;
        }
        let t = (self.pose.translation - o).dot(n) / denom;
        if !(0.0..=3.0).contains(&t) {
            return None;
        }
        self.pixels_of(o + d * t)
            .map(|px| PanelHit { px, distance_m: t })
    }

    /// A fingertip touching the panel: within `depth_m` in front of or behind its plane.
    pub fn poke(&self, tip: DVec3, depth_m: f64) -> Option<PanelHit> {
        let local = self.pose.inverse_transform_point(tip);
        if local.z.abs() > depth_m {
            return None;
        }
        self.pixels_of(tip).map(|px| PanelHit {
            px,
            distance_m: local.z,
        })
    }

    /// The stage point at panel pixel `px` (tests aim a scripted ray at a widget with it).
    pub fn point_at_pixel(&self, px: [f32; 2]) -> DVec3 {
        let x = (px[0] as f64 / self.pixels[0] as f64 - 0.5) * self.size_m[0];
        let y = (0.5 - px[1] as f64 / self.pixels[1] as f64) * self.size_m[1];
        self.pose.transform_point(DVec3::new(x, y, 0.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_at_a_pixel_hits_that_pixel() {
        let q = PanelQuad::default();
        let target = q.point_at_pixel([170.0, 700.0]);
        let from = DVec3::new(0.2, 1.2, 0.3);
        // An aim pose at `from` whose −Z points at the target.
        let dir = (target - from).normalize();
        let rot = DQuat::from_rotation_arc(DVec3::NEG_Z, dir);
        let hit = q.ray_hit(&Pose::new(rot, from)).expect("hits");
        assert!(
            (hit.px[0] - 170.0).abs() < 0.01 && (hit.px[1] - 700.0).abs() < 0.01,
            "{hit:?}"
        );
        assert!((hit.distance_m - (target - from).length()).abs() < 1e-9);
        // Pointing away misses; from behind misses.
        assert!(
            q.ray_hit(&Pose::new(
                DQuat::from_rotation_arc(DVec3::NEG_Z, -dir),
                from
            ))
            .is_none()
        );
        let behind = target - q.pose.transform_vector(DVec3::Z) * 0.5;
        let rot_b = DQuat::from_rotation_arc(DVec3::NEG_Z, (target - behind).normalize());
        assert!(q.ray_hit(&Pose::new(rot_b, behind)).is_none());
    }

    #[test]
    fn a_fingertip_pokes_only_near_the_plane_and_inside_the_panel() {
        let q = PanelQuad::default();
        let p = q.point_at_pixel([340.0, 480.0]);
        let n = q.pose.transform_vector(DVec3::Z);
        let hit = q.poke(p + n * 0.004, 0.01).expect("poke");
        assert!((hit.px[0] - 340.0).abs() < 0.01 && (hit.px[1] - 480.0).abs() < 0.01);
        assert!(q.poke(p + n * 0.05, 0.01).is_none());
        let outside = q.point_at_pixel([-20.0, 480.0]);
        assert!(q.poke(outside, 0.01).is_none());
    }
}
