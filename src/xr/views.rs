//! From the runtime's eyes to the renderer's [`View`]s, and poses between OpenXR and ours.
//!
//! OpenXR gives each eye a pose in the reference space and an asymmetric field of view
//! (four half-angles, up positive). The renderer wants a world → eye matrix and a Vulkan
//! clip-space projection (+Y down, depth 0 at near, 1 at far). The scene's world frame sits
//! in the stage by `world_from_stage` (the virtual table), so both eyes are mapped through
//! it; with scale 1 the rendered hand lands on the tracked fingers.

use crate::math::Pose;
use crate::render::View;
use glam::{DQuat, DVec3, Mat4, Vec4};
use openxr as xr;

pub fn pose_from_xr(p: &xr::Posef) -> Pose {
    let q = DQuat::from_xyzw(
        p.orientation.x as f64,
        p.orientation.y as f64,
        p.orientation.z as f64,
        p.orientation.w as f64,
    );
    // Runtimes hand out unit quaternions to float precision; renormalise so f64 maths
    // downstream (IK, grasper frames) sees exact rotations.
    let q = if q.length_squared() > 0.0 {
        q.normalize()
    } else {
        DQuat::IDENTITY
    };
    Pose::new(
        q,
        DVec3::new(
            p.position.x as f64,
            p.position.y as f64,
            p.position.z as f64,
        ),
    )
}

pub fn pose_to_xr(p: &Pose) -> xr::Posef {
    let q = p.rotation;
    let t = p.translation;
    xr::Posef {
        orientation: xr::Quaternionf {
            x: q.x as f32,
            y: q.y as f32,
            z: q.z as f32,
            w: q.w as f32,
        },
        position: xr::Vector3f {
            x: t.x as f32,
            y: t.y as f32,
            z: t.z as f32,
        },
    }
}

/// The asymmetric-frustum projection of `fov` into Vulkan clip space (right-handed view
/// space looking down −Z; clip +Y down; depth 0 at `near`, 1 at `far`).
pub fn projection(fov: &xr::Fovf, near: f32, far: f32) -> Mat4 {
    let (l, r) = (fov.angle_left.tan(), fov.angle_right.tan());
    let (u, d) = (fov.angle_up.tan(), fov.angle_down.tan());
    let a = -far / (far - near);
    let b = -far * near / (far - near);
    Mat4::from_cols(
        Vec4::new(2.0 / (r - l), 0.0, 0.0, 0.0),
        Vec4::new(0.0, -2.0 / (u - d), 0.0, 0.0),
        Vec4::new((r + l) / (r - l), -(u + d) / (u - d), a, -1.0),
        Vec4::new(0.0, 0.0, b, 0.0),
    )
}

/// One eye as the renderer's view: `eye_in_stage` from xrLocateViews, the scene placed in
/// the stage by `world_from_stage`.
pub fn render_view(
    eye_in_stage: &Pose,
    fov: &xr::Fovf,
    world_from_stage: &Pose,
    near: f32,
    far: f32,
) -> View {
    let eye_world = world_from_stage.mul_pose(eye_in_stage);
    let m = eye_world.inverse();
    let view = Mat4::from_rotation_translation(m.rotation.as_quat(), m.translation.as_vec3());
    View {
        view,
        proj: projection(fov, near, far),
        eye: eye_world.translation.as_vec3(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn symmetric_fov_matches_the_look_at_cameras_projection() {
        let half = 0.6f32;
        let fov = xr::Fovf {
            angle_left: -half,
            angle_right: half,
            angle_up: half,
            angle_down: -half,
        };
        let ours = projection(&fov, 0.01, 10.0);
        let theirs = crate::render::camera::vulkan_perspective(2.0 * half, 1.0, 0.01, 10.0);
        for (a, b) in ours.to_cols_array().iter().zip(theirs.to_cols_array()) {
            assert!((a - b).abs() < 1e-5, "{ours:?} vs {theirs:?}");
        }
    }

    #[test]
    fn asymmetric_fov_puts_its_edges_on_the_image_edges() {
        let fov = xr::Fovf {
            angle_left: -0.9,
            angle_right: 0.5,
            angle_up: 0.7,
            angle_down: -0.4,
        };
        let p = projection(&fov, 0.05, 20.0);
        let at = |x: f32, y: f32| {
            let c = p * Vec4::new(x, y, -1.0, 1.0);
            (c.x / c.w, c.y / c.w, c.z / c.w)
        };
        // The left edge direction lands on x = −1, the top edge (up) on y = −1 (Vulkan).
        assert!((at(fov.angle_left.tan(), 0.0).0 + 1.0).abs() < 1e-5);
        assert!((at(fov.angle_right.tan(), 0.0).0 - 1.0).abs() < 1e-5);
        assert!((at(0.0, fov.angle_up.tan()).1 + 1.0).abs() < 1e-5);
        assert!((at(0.0, fov.angle_down.tan()).1 - 1.0).abs() < 1e-5);
        let near = p * Vec4::new(0.0, 0.0, -0.05, 1.0);
        let far = p * Vec4::new(0.0, 0.0, -20.0, 1.0);
        assert!((near.z / near.w).abs() < 1e-6);
        assert!((far.z / far.w - 1.0).abs() < 1e-5);
    }

    #[test]
    fn a_point_ahead_of_the_eye_projects_to_the_centre_through_the_placement() {
        let world_from_stage = Pose::from_translation(DVec3::new(0.0, -0.8, 0.35));
        let eye = Pose::new(DQuat::from_rotation_y(0.3), DVec3::new(0.1, 1.6, 0.4));
        let fov = xr::Fovf {
            angle_left: -0.7,
            angle_right: 0.7,
            angle_up: 0.7,
            angle_down: -0.7,
        };
        let v = render_view(&eye, &fov, &world_from_stage, 0.01, 10.0);
        let ahead_stage = eye.transform_point(DVec3::new(0.0, 0.0, -0.5));
        let ahead_world = world_from_stage.transform_point(ahead_stage).as_vec3();
        let px = v.project(ahead_world, 200, 100).expect("in front");
        assert!(
            (px.x - 100.0).abs() < 1e-3 && (px.y - 50.0).abs() < 1e-3,
            "{px:?}"
        );
    }
}
