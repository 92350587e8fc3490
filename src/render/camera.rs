//! Cameras: look-at, perspective in Vulkan's clip space, and stereo eye pairs.
//!
//! Vulkan's clip space has +Y down and depth in [0, 1]: glam's `camera::rh::proj::vulkan`
//! projections target exactly that, so world +Y (glTF up) is up in the image with no
//! negative viewport. Stereo eyes are parallel (no toe-in), offset by ±IPD/2 along the
//! camera's right axis, as a headset's views are; the OpenXR path will hand its own
//! per-eye poses and FOVs to the same [`View`].

use glam::{Mat4, Vec3};
use std::str::FromStr;

/// One rendered view: what the shaders get per view index.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    pub view: Mat4,
    pub proj: Mat4,
    pub eye: Vec3,
}

impl View {
    pub fn view_proj(&self) -> Mat4 {
        self.proj * self.view
    }

    /// Where world point `p` lands in a `width × height` image (pixel centres at +0.5),
    /// or `None` behind the eye.
    pub fn project(&self, p: Vec3, width: u32, height: u32) -> Option<glam::Vec2> {
        let c = self.view_proj() * p.extend(1.0);
        if c.w <= 0.0 {
            return None;
        }
        let ndc = c.truncate() / c.w;
        Some(glam::Vec2::new(
            (ndc.x * 0.5 + 0.5) * width as f32,
            (ndc.y * 0.5 + 0.5) * height as f32,
        ))
    }
}

/// A look-at camera with a vertical field of view.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Camera {
    pub eye: Vec3,
    pub target: Vec3,
    pub up: Vec3,
    pub fov_y_deg: f32,
    pub near: f32,
    pub far: f32,
    /// Interpupillary distance for stereo, metres (63 mm: the adult mean).
    pub ipd: f32,
}

impl Default for Camera {
    /// Looking at a tabletop task from the front, slightly above: the shipped scenes' objects
    /// sit within ±0.15 m of the origin, are up to 0.1 m tall and are lifted up to 0.1 m.
    fn default() -> Self {
        Self {
            eye: Vec3::new(0.0, 0.27, 0.42),
            target: Vec3::new(0.0, 0.10, 0.0),
            up: Vec3::Y,
            fov_y_deg: 45.0,
            near: 0.01,
            far: 10.0,
            ipd: 0.063,
        }
    }
}

/// Right-handed view space to Vulkan clip space (Y down, depth [0, 1]).
pub fn vulkan_perspective(fov_y_rad: f32, aspect: f32, near: f32, far: f32) -> Mat4 {
    glam::camera::rh::proj::vulkan::perspective(fov_y_rad, aspect, near, far)
}

impl Camera {
    fn right(&self) -> Vec3 {
        (self.target - self.eye)
            .cross(self.up)
            .normalize_or(Vec3::X)
    }

    /// The mono view for an image of `aspect` = width / height.
    pub fn mono(&self, aspect: f32) -> View {
        self.view_from(self.eye, aspect)
    }

    /// Left and right eye views (layer 0 = left).
    pub fn stereo(&self, aspect: f32) -> [View; 2] {
        let half = self.right() * (self.ipd * 0.5);
        [
            self.view_from(self.eye - half, aspect),
            self.view_from(self.eye + half, aspect),
        ]
    }

    /// Mono (1 view) or stereo (2 views).
    pub fn views(&self, aspect: f32, stereo: bool) -> Vec<View> {
        if stereo {
            self.stereo(aspect).to_vec()
        } else {
            vec![self.mono(aspect)]
        }
    }

    fn view_from(&self, eye: Vec3, aspect: f32) -> View {
        // Parallel eyes: each looks along the centre line, not at the target. glam wants
        // unit vectors here (an unnormalised direction scales view depth).
        let dir = (self.target - self.eye).normalize();
        View {
            view: glam::camera::rh::view::look_to_mat4(eye, dir, self.up.normalize()),
            proj: vulkan_perspective(self.fov_y_deg.to_radians(), aspect, self.near, self.far),
            eye,
        }
    }
}

/// Why a `--camera` string was refused.
#[derive(Debug, thiserror::Error)]
#[error(
    "--camera `{0}`: {1}; use a preset (front, side, top, close) or `eye=x,y,z;target=x,y,z;fov=deg[;ipd=m]`"
)]
pub struct CameraParseError(String, String);

impl FromStr for Camera {
    type Err = CameraParseError;

    /// Presets, or `key=value` pairs separated by `;` over the default camera:
    /// `eye=0,0.3,0.5;target=0,0.05,0;fov=40;ipd=0.063`.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let err = |why: &str| CameraParseError(s.to_string(), why.to_string());
        let mut cam = Camera::default();
        match s.trim() {
            "" | "front" => return Ok(cam),
            "side" => {
                cam.eye = Vec3::new(0.36, 0.16, 0.0);
                return Ok(cam);
            }
            "top" => {
                cam.eye = Vec3::new(0.0, 0.42, 0.02);
                cam.up = Vec3::NEG_Z;
                return Ok(cam);
            }
            "close" => {
                cam.eye = Vec3::new(0.0, 0.13, 0.18);
                cam.target = Vec3::new(0.0, 0.05, 0.0);
                return Ok(cam);
            }
            _ => {}
        }
        for part in s.split(';').map(str::trim).filter(|p| !p.is_empty()) {
            let (k, v) = part
                .split_once('=')
                .ok_or_else(|| err(&format!("`{part}` is not key=value")))?;
            let nums: Vec<f32> = v
                .split(',')
                .map(|x| x.trim().parse::<f32>())
                .collect::<Result<_, _>>()
                .map_err(|_| err(&format!("`{v}` is not a number list")))?;
            if nums.iter().any(|x| !x.is_finite()) {
                return Err(err("numbers must be finite"));
            }
            let vec3 = || {
                (nums.len() == 3)
                    .then(|| Vec3::new(nums[0], nums[1], nums[2]))
                    .ok_or_else(|| err(&format!("{k} needs three numbers x,y,z")))
            };
            let scalar = || {
                (nums.len() == 1)
                    .then(|| nums[0])
                    .ok_or_else(|| err(&format!("{k} needs one number")))
            };
            match k.trim() {
                "eye" => cam.eye = vec3()?,
                "target" => cam.target = vec3()?,
                "up" => cam.up = vec3()?,
                "fov" => cam.fov_y_deg = scalar()?,
                "ipd" => cam.ipd = scalar()?,
                other => return Err(err(&format!("unknown key `{other}`"))),
            }
        }
        if !(1.0..=170.0).contains(&cam.fov_y_deg) {
            return Err(err("fov must be in 1..170 degrees"));
        }
        if (cam.target - cam.eye).length() < 1e-4 {
            return Err(err("eye and target coincide"));
        }
        if (cam.target - cam.eye)
            .normalize()
            .cross(cam.up.normalize_or_zero())
            .length()
            < 1e-4
        {
            return Err(err("up is parallel to the view direction"));
        }
        Ok(cam)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn target_projects_to_image_centre_and_up_is_up() {
        let cam = Camera::default();
        let v = cam.mono(16.0 / 9.0);
        // Pinhole check: a 10 cm bar across the view at the target's distance d spans
        // f·0.1/d pixels, f = (h/2)/tan(fov/2).
        let d = (cam.target - cam.eye).length();
        let right = (cam.target - cam.eye).cross(cam.up).normalize();
        let a = v.project(cam.target - right * 0.05, 640, 360).unwrap();
        let b = v.project(cam.target + right * 0.05, 640, 360).unwrap();
        let f = 180.0 / (cam.fov_y_deg.to_radians() * 0.5).tan();
        assert!(((b - a).length() - f * 0.1 / d).abs() < 0.01, "{a} {b}");
        let c = v.project(cam.target, 640, 360).unwrap();
        assert!(
            (c.x - 320.0).abs() < 1e-3 && (c.y - 180.0).abs() < 1e-3,
            "{c}"
        );
        // A point above the target is higher in the image (smaller row).
        let above = v.project(cam.target + Vec3::Y * 0.05, 640, 360).unwrap();
        assert!(above.y < c.y - 10.0, "{above} vs {c}");
    }

    #[test]
    fn stereo_eyes_are_ipd_apart_and_left_is_left() {
        let cam = Camera::default();
        let [l, r] = cam.stereo(1.0);
        assert!(((r.eye - l.eye).length() - cam.ipd).abs() < 1e-6);
        // The target appears further right in the left eye's image.
        let pl = l.project(cam.target, 100, 100).unwrap();
        let pr = r.project(cam.target, 100, 100).unwrap();
        assert!(pl.x > pr.x, "{pl} {pr}");
    }

    #[test]
    fn camera_strings_parse_and_bad_ones_say_why() {
        let c: Camera = "eye=0,0.3,0.5;target=0,0.05,0;fov=40".parse().unwrap();
        assert_eq!(c.eye, Vec3::new(0.0, 0.3, 0.5));
        assert_eq!(c.fov_y_deg, 40.0);
        assert!("top".parse::<Camera>().is_ok());
        let e = "eye=1,2".parse::<Camera>().unwrap_err().to_string();
        assert!(e.contains("three numbers"), "{e}");
        assert!("zoom=3".parse::<Camera>().is_err());
    }
}
