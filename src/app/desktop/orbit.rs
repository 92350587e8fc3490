//! The desktop camera: orbit about a target (right drag), pan (middle drag), zoom
//! (ctrl+wheel), and the view basis the mouse device moves the hand in, so a drag moves the
//! hand across the screen by the same amount the cursor moves, whatever the camera does.

use glam::{DVec3, Vec3};

use crate::device::mouse::ViewBasis;

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Orbit {
    pub target: DVec3,
    /// Azimuth about +Y, radians (0 = camera on +Z looking toward −Z).
    pub yaw: f64,
    /// Elevation, radians (positive = above the target).
    pub pitch: f64,
    pub distance: f64,
    pub fov_y_deg: f64,
}

impl Default for Orbit {
    /// A tabletop view from the front and above (the shipped scenes sit around the origin).
    fn default() -> Self {
        Self {
            target: DVec3::new(0.0, 0.08, 0.0),
            yaw: 0.0,
            pitch: 0.38,
            distance: 0.5,
            fov_y_deg: 45.0,
        }
    }
}

impl Orbit {
    /// Radians of orbit per pixel of right drag.
    pub const ORBIT_PER_PIXEL: f64 = 0.005;

    pub fn eye(&self) -> DVec3 {
        let (sy, cy) = self.yaw.sin_cos();
        let (sp, cp) = self.pitch.sin_cos();
        self.target + DVec3::new(sy * cp, sp, cy * cp) * self.distance
    }

    pub fn forward(&self) -> DVec3 {
        (self.target - self.eye()).normalize_or(DVec3::NEG_Z)
    }

    pub fn orbit(&mut self, dx_px: f64, dy_px: f64) {
        if dx_px.is_finite() && dy_px.is_finite() {
            self.yaw -= dx_px * Self::ORBIT_PER_PIXEL;
            self.pitch = (self.pitch + dy_px * Self::ORBIT_PER_PIXEL).clamp(-1.45, 1.45);
        }
    }

    /// Moves the target (and camera) in the view plane by a drag of `(dx, dy)` pixels.
    pub fn pan(&mut self, dx_px: f64, dy_px: f64, height_px: f64) {
        let b = self.view_basis(height_px);
        let d = (-b.right * dx_px + b.up * dy_px) * b.metres_per_pixel;
        if d.is_finite() {
            self.target += d;
        }
    }

    /// `lines` notches: positive zooms in.
    pub fn zoom(&mut self, lines: f64) {
        if lines.is_finite() {
            self.distance = (self.distance * 0.9f64.powf(lines)).clamp(0.05, 5.0);
        }
    }

    /// Camera right/up/forward and metres per pixel at the target's depth.
    pub fn view_basis(&self, height_px: f64) -> ViewBasis {
        let forward = self.forward();
        let right = forward.cross(DVec3::Y).normalize_or(DVec3::X);
        let up = right.cross(forward);
        let h = height_px.max(1.0);
        ViewBasis {
            right,
            up,
            forward,
            metres_per_pixel: 2.0 * self.distance * (self.fov_y_deg.to_radians() * 0.5).tan() / h,
        }
    }

    /// eye, target, up in f32 for the renderer's camera.
    pub fn look_at(&self) -> (Vec3, Vec3, Vec3) {
        (self.eye().as_vec3(), self.target.as_vec3(), Vec3::Y)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn basis_is_orthonormal_and_a_pixel_spans_the_view_height() {
        let mut o = Orbit::default();
        o.orbit(120.0, -40.0);
        let b = o.view_basis(600.0);
        assert!(b.right.dot(b.up).abs() < 1e-12 && b.right.dot(b.forward).abs() < 1e-12);
        assert!((b.up.length() - 1.0).abs() < 1e-12);
        // 600 px of drag cover the visible height at the target's distance.
        let visible = 2.0 * o.distance * (o.fov_y_deg.to_radians() / 2.0).tan();
        assert!((b.metres_per_pixel * 600.0 - visible).abs() < 1e-12);
        assert!(((o.eye() - o.target).length() - o.distance).abs() < 1e-12);
    }

    #[test]
    fn pan_moves_the_target_with_the_cursor_and_zoom_is_bounded() {
        let mut o = Orbit::default();
        let b = o.view_basis(500.0);
        let t0 = o.target;
        o.pan(100.0, 0.0, 500.0);
        // Dragging the scene right moves the camera's target left.
        assert!(((t0 - o.target).dot(b.right) - 100.0 * b.metres_per_pixel).abs() < 1e-12);
        for _ in 0..200 {
            o.zoom(1.0);
        }
        assert_eq!(o.distance, 0.05);
        o.orbit(0.0, 1e6);
        assert!(o.pitch <= 1.45);
        o.orbit(f64::NAN, 0.0);
        assert!(o.yaw.is_finite());
    }
}
