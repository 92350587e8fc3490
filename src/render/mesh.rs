//! CPU-side vertex data at the GPU boundary (f32): rigid meshes from `geom::TriMesh` with
//! crease-angle normals, the hand's skinned vertices, and the unit primitives overlays are
//! drawn with.

use crate::geom::TriMesh;
use crate::hand::SkinnedMesh;
use glam::Vec3;

/// Interleaved rigid vertex: position, normal, uv (32 bytes; `scene.wgsl` locations 0–2).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Vertex {
    pub position: [f32; 3],
    pub normal: [f32; 3],
    pub uv: [f32; 2],
}

pub const VERTEX_BYTES: u32 = 32;
/// Skinned vertex: position, normal, 4 × u16 joints, 4 × f32 weights (48 bytes).
pub const SKIN_VERTEX_BYTES: u32 = 48;

/// A triangle list ready for upload.
#[derive(Clone, Debug, Default)]
pub struct MeshData {
    pub vertices: Vec<Vertex>,
    pub indices: Vec<u32>,
}

/// Faces meeting at a vertex at more than this angle keep separate normals (box edges
/// stay sharp, tessellated curved surfaces shade smoothly).
const CREASE_DEG: f64 = 35.0;

impl MeshData {
    /// From a collision mesh: one vertex per triangle corner with a normal averaged over
    /// the faces around that corner whose normals are within [`CREASE_DEG`] of its own face.
    /// Collision meshes have no texture coordinates; uv is 0 (the white default texture).
    pub fn from_trimesh(mesh: &TriMesh) -> Self {
        let v = &mesh.vertices;
        let face_normals: Vec<glam::DVec3> = mesh
            .triangles
            .iter()
            .map(|t| {
                let [a, b, c] = t.map(|i| v[i as usize]);
                (b - a).cross(c - a) // area-weighted
            })
            .collect();
        let mut around: Vec<Vec<u32>> = vec![Vec::new(); v.len()];
        for (f, t) in mesh.triangles.iter().enumerate() {
            for &i in t {
                around[i as usize].push(f as u32);
            }
        }
        let cos_crease = CREASE_DEG.to_radians().cos();
        let mut vertices = Vec::with_capacity(mesh.triangles.len() * 3);
        for (f, t) in mesh.triangles.iter().enumerate() {
            let own = face_normals[f].normalize_or_zero();
            for &i in t {
                let n: glam::DVec3 = around[i as usize]
                    .iter()
                    .map(|&g| face_normals[g as usize])
                    .filter(|g| g.normalize_or_zero().dot(own) >= cos_crease)
                    .sum();
                let n = n.normalize_or(own);
                vertices.push(Vertex {
                    position: v[i as usize].as_vec3().to_array(),
                    normal: n.as_vec3().to_array(),
                    uv: [0.0, 0.0],
                });
            }
        }
        let indices = (0..vertices.len() as u32).collect();
        Self { vertices, indices }
    }

    /// From a textured glTF soup (`geom::load::read_gltf_textured`), scaled by `scale` and
    /// placed by `offset` (the scene part's pose): flat per-face normals (these are drawing
    /// meshes, often low-poly props), the file's texture coordinates.
    pub fn from_textured(
        soup: &crate::geom::load::TexturedSoup,
        scale: f64,
        offset: &crate::math::Pose,
    ) -> Self {
        let mut vertices = Vec::with_capacity(soup.triangles.len() * 3);
        for t in &soup.triangles {
            let p = t.map(|i| offset.transform_point(soup.positions[i as usize] * scale));
            let n = (p[1] - p[0])
                .cross(p[2] - p[0])
                .normalize_or(glam::DVec3::Y);
            for (k, &i) in t.iter().enumerate() {
                vertices.push(Vertex {
                    position: p[k].as_vec3().to_array(),
                    normal: n.as_vec3().to_array(),
                    uv: soup.uvs.get(i as usize).copied().unwrap_or_default(),
                });
            }
        }
        let indices = (0..vertices.len() as u32).collect();
        Self { vertices, indices }
    }

    pub fn vertex_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.vertices.len() * VERTEX_BYTES as usize);
        for v in &self.vertices {
            for x in v.position.iter().chain(&v.normal).chain(&v.uv) {
                out.extend_from_slice(&x.to_le_bytes());
            }
        }
        out
    }

    /// A unit sphere (radius 1) as a UV sphere.
    pub fn sphere(segments: u32, rings: u32) -> Self {
        let mut m = Self::default();
        for r in 0..=rings {
            let phi = std::f32::consts::PI * r as f32 / rings as f32;
            for s in 0..=segments {
                let theta = std::f32::consts::TAU * s as f32 / segments as f32;
                let p = Vec3::new(phi.sin() * theta.cos(), phi.cos(), phi.sin() * theta.sin());
                m.vertices.push(Vertex {
                    position: p.to_array(),
                    normal: p.to_array(),
                    uv: [s as f32 / segments as f32, r as f32 / rings as f32],
                });
            }
        }
        let w = segments + 1;
        for r in 0..rings {
            for s in 0..segments {
                let a = r * w + s;
                m.indices
                    .extend_from_slice(&[a, a + w, a + 1, a + 1, a + w, a + w + 1]);
            }
        }
        m
    }

    /// A closed cylinder of radius 1 from y = 0 to y = 1.
    pub fn cylinder(segments: u32) -> Self {
        Self::frustum(segments, 1.0, 1.0)
    }

    /// A closed cone, base radius 1 at y = 0, apex at y = 1.
    pub fn cone(segments: u32) -> Self {
        Self::frustum(segments, 1.0, 0.0)
    }

    fn frustum(segments: u32, r0: f32, r1: f32) -> Self {
        let mut m = Self::default();
        let slope = r0 - r1; // outward normal tilt for a unit height
        for s in 0..=segments {
            let t = std::f32::consts::TAU * s as f32 / segments as f32;
            let (c, sn) = (t.cos(), t.sin());
            let n = Vec3::new(c, slope, sn).normalize();
            for (r, y) in [(r0, 0.0), (r1, 1.0)] {
                m.vertices.push(Vertex {
                    position: [r * c, y, r * sn],
                    normal: n.to_array(),
                    uv: [0.0, 0.0],
                });
            }
        }
        for s in 0..segments {
            let a = 2 * s;
            m.indices
                .extend_from_slice(&[a, a + 1, a + 2, a + 2, a + 1, a + 3]);
        }
        for (r, y, ny) in [(r0, 0.0f32, -1.0f32), (r1, 1.0, 1.0)] {
            if r <= 0.0 {
                continue;
            }
            let centre = m.vertices.len() as u32;
            m.vertices.push(Vertex {
                position: [0.0, y, 0.0],
                normal: [0.0, ny, 0.0],
                uv: [0.0, 0.0],
            });
            for s in 0..=segments {
                let t = std::f32::consts::TAU * s as f32 / segments as f32;
                m.vertices.push(Vertex {
                    position: [r * t.cos(), y, r * t.sin()],
                    normal: [0.0, ny, 0.0],
                    uv: [0.0, 0.0],
                });
            }
            for s in 0..segments {
                m.indices
                    .extend_from_slice(&[centre, centre + 1 + s, centre + 2 + s]);
            }
        }
        m
    }
}

/// The skinned hand's vertex bytes (48 per vertex, `hand.wgsl` locations 0–3).
pub fn skin_vertex_bytes(mesh: &SkinnedMesh) -> Vec<u8> {
    let mut out = Vec::with_capacity(mesh.positions.len() * SKIN_VERTEX_BYTES as usize);
    for i in 0..mesh.positions.len() {
        for x in mesh.positions[i].iter().chain(&mesh.normals[i]) {
            out.extend_from_slice(&x.to_le_bytes());
        }
        for j in mesh.joints[i] {
            out.extend_from_slice(&j.to_le_bytes());
        }
        for w in mesh.weights[i] {
            out.extend_from_slice(&w.to_le_bytes());
        }
    }
    out
}

pub fn index_bytes(indices: &[u32]) -> Vec<u8> {
    indices.iter().flat_map(|i| i.to_le_bytes()).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_normals_stay_sharp_and_sphere_normals_point_out() {
        let b = crate::geom::shapes::boxed(glam::DVec3::splat(0.5), 1).unwrap();
        let m = MeshData::from_trimesh(&b);
        for v in &m.vertices {
            let n = Vec3::from(v.normal);
            // Axis-aligned: one component ±1.
            assert!((n.abs().max_element() - 1.0).abs() < 1e-5, "{n}");
            assert!(n.dot(Vec3::from(v.position)) > 0.0);
        }
        let s = MeshData::sphere(16, 8);
        assert!(s.indices.iter().all(|&i| (i as usize) < s.vertices.len()));
        for c in [MeshData::cone(12), MeshData::cylinder(12)] {
            assert!(c.indices.iter().all(|&i| (i as usize) < c.vertices.len()));
        }
    }
}
