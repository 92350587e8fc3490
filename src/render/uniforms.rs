//! Byte layouts shared with `shaders/common.wgsl`: the per-frame uniform block and the
//! 96-byte per-draw push constants. Written by hand (little-endian f32s) to avoid a
//! derive dependency; the offsets are checked by a unit test against the WGSL layout.

use super::camera::View;
use glam::{Mat4, Vec3, Vec4};

/// Bytes of the `Frame` uniform block.
pub const FRAME_BYTES: usize = 288;
/// The most joints one hand has; the `joints` storage buffer holds
/// [`super::frame::MAX_HANDS`] hands of this many.
pub const MAX_JOINTS: usize = 64;

/// The scene's single directional light (DESIGN: one key light with a shadow map).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Light {
    /// Unit direction towards the light.
    pub direction: Vec3,
    /// Linear RGB irradiance.
    pub colour: Vec3,
    pub ambient: Vec3,
    /// Centre and half size of the region the shadow map covers (metres).
    pub shadow_centre: Vec3,
    pub shadow_half_size: f32,
}

impl Default for Light {
    fn default() -> Self {
        Self {
            direction: Vec3::new(0.35, 1.0, 0.45).normalize(),
            colour: Vec3::splat(2.6),
            ambient: Vec3::splat(0.22),
            shadow_centre: Vec3::new(0.0, 0.05, 0.0),
            shadow_half_size: 0.35,
        }
    }
}

impl Light {
    /// Orthographic light view-projection over the shadow region (Vulkan clip space).
    pub fn view_proj(&self) -> Mat4 {
        let h = self.shadow_half_size;
        let eye = self.shadow_centre + self.direction * (4.0 * h);
        let up = if self.direction.y.abs() > 0.99 {
            Vec3::Z
        } else {
            Vec3::Y
        };
        let view = glam::camera::rh::view::look_at_mat4(eye, self.shadow_centre, up);
        let proj = glam::camera::rh::proj::vulkan::orthographic(-h, h, -h, h, 0.0, 8.0 * h);
        proj * view
    }
}

fn put_mat(out: &mut Vec<u8>, m: &Mat4) {
    for x in m.to_cols_array() {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

fn put_vec(out: &mut Vec<u8>, v: Vec4) {
    for x in v.to_array() {
        out.extend_from_slice(&x.to_le_bytes());
    }
}

/// The `Frame` block: up to two views (a mono frame repeats its view), light, tint.
pub fn frame_bytes(views: &[View], light: &Light, shadows: bool, tint: Vec3, out: &mut Vec<u8>) {
    out.clear();
    for i in 0..2 {
        let v = views[i.min(views.len() - 1)];
        put_mat(out, &v.view_proj());
        put_vec(out, v.eye.extend(1.0));
    }
    put_mat(out, &light.view_proj());
    put_vec(
        out,
        light
            .direction
            .normalize()
            .extend(if shadows { 1.0 } else { 0.0 }),
    );
    put_vec(out, light.colour.extend(1.0));
    put_vec(out, light.ambient.extend(1.0));
    put_vec(out, tint.extend(1.0));
    debug_assert_eq!(out.len(), FRAME_BYTES);
}

/// One draw's push constants.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DrawPush {
    pub model: Mat4,
    pub base_colour: [f32; 4],
    pub metallic: f32,
    pub roughness: f32,
    /// 0..1: how far the colour is pulled towards the frame's tint colour.
    pub tint: f32,
    /// Skinned draws: index of the draw's first joint matrix in the `joints` buffer (hand k
    /// of a frame starts at k · [`MAX_JOINTS`]). Sent as an f32 (exact below 2^24).
    pub joint_base: u32,
}

impl DrawPush {
    pub fn bytes(&self) -> [u8; 96] {
        let mut out = [0u8; 96];
        let mut vals = [0f32; 24];
        vals[..16].copy_from_slice(&self.model.to_cols_array());
        vals[16..20].copy_from_slice(&self.base_colour);
        vals[20] = self.metallic;
        vals[21] = self.roughness;
        vals[22] = self.tint;
        vals[23] = self.joint_base as f32;
        for (i, v) in vals.iter().enumerate() {
            out[i * 4..i * 4 + 4].copy_from_slice(&v.to_le_bytes());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_block_has_the_wgsl_size() {
        let v = View {
            view: Mat4::IDENTITY,
            proj: Mat4::IDENTITY,
            eye: Vec3::ZERO,
        };
        let mut out = Vec::new();
        frame_bytes(&[v], &Light::default(), true, Vec3::ONE, &mut out);
        assert_eq!(out.len(), FRAME_BYTES);
        // The light's w (shadows on) sits after two views (160) and a matrix (64).
        assert_eq!(f32::from_le_bytes(out[236..240].try_into().unwrap()), 1.0);
    }
}
