//! Axis-aligned box with every face split into an N×N grid.

use super::{ShapeError, check_positive, invalid};
use crate::geom::TriMesh;
use glam::DVec3;
use std::collections::HashMap;

/// A box centred on the origin, `12·n²` triangles and `6·n² + 2` vertices.
///
/// The faces are subdivided (instead of two triangles per face) so that contact tests can
/// put many triangles under a fingertip, and so BVH benchmarks can scale a box like any
/// other shape. Vertices are keyed by their integer lattice coordinate `(i, j, k) ∈
/// [0, n]³`, which makes the edges and corners shared between faces identical without
/// comparing floats.
pub fn boxed(half_extents: DVec3, subdivisions: u32) -> Result<TriMesh, ShapeError> {
    const SHAPE: &str = "box";
    for (name, v) in [
        ("half_extents.x", half_extents.x),
        ("half_extents.y", half_extents.y),
        ("half_extents.z", half_extents.z),
    ] {
        check_positive(SHAPE, name, v)?;
    }
    if subdivisions == 0 || subdivisions > 4096 {
        return Err(invalid(
            SHAPE,
            format!("subdivisions must be in 1..=4096, got {subdivisions}"),
        ));
    }
    let n = subdivisions;
    let mut builder = LatticeBuilder::new(half_extents, n);
    for axis in 0..3 {
        for positive in [false, true] {
            builder.face(axis, positive);
        }
    }
    let name = format!(
        "procedural:box(h=[{},{},{}],n={n})",
        half_extents.x, half_extents.y, half_extents.z
    );
    Ok(TriMesh::new(builder.vertices, builder.triangles, name)?)
}

struct LatticeBuilder {
    half: DVec3,
    n: u32,
    index: HashMap<[u32; 3], u32>,
    vertices: Vec<DVec3>,
    triangles: Vec<[u32; 3]>,
}

impl LatticeBuilder {
    fn new(half: DVec3, n: u32) -> Self {
        let faces = 6 * (n as usize).pow(2);
        Self {
            half,
            n,
            index: HashMap::with_capacity(faces + 2),
            vertices: Vec::with_capacity(faces + 2),
            triangles: Vec::with_capacity(2 * faces),
        }
    }

    /// Lattice coordinate → vertex id; the position is a function of the integers only.
    fn vertex(&mut self, key: [u32; 3]) -> u32 {
        if let Some(&id) = self.index.get(&key) {
            return id;
        }
        let n = f64::from(self.n);
        let coord = |i: u32, h: f64| (2.0 * f64::from(i) - n) / n * h;
        let p = DVec3::new(
            coord(key[0], self.half.x),
            coord(key[1], self.half.y),
            coord(key[2], self.half.z),
        );
        let id = self.vertices.len() as u32;
        self.vertices.push(p);
        self.index.insert(key, id);
        id
    }

    /// One face, normal along `±axis`. The in-face axes `(u, v)` are the cyclic successors
    /// of `axis`, so `u × v = +axis`; the negative face reverses the winding.
    fn face(&mut self, axis: usize, positive: bool) {
        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
        let side = if positive { self.n } else { 0 };
        let key = |i: u32, j: u32| {
            let mut k = [0u32; 3];
            k[axis] = side;
            k[u] = i;
            k[v] = j;
            k
        };
        for i in 0..self.n {
            for j in 0..self.n {
                let p00 = self.vertex(key(i, j));
                let p10 = self.vertex(key(i + 1, j));
                let p11 = self.vertex(key(i + 1, j + 1));
                let p01 = self.vertex(key(i, j + 1));
                if positive {
                    self.triangles.push([p00, p10, p11]);
                    self.triangles.push([p00, p11, p01]);
                } else {
                    self.triangles.push([p00, p11, p10]);
                    self.triangles.push([p00, p01, p11]);
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_counts_and_exact_volume() {
        for n in [1u32, 2, 5, 16] {
            let h = DVec3::new(0.03, 0.02, 0.05);
            let m = boxed(h, n).unwrap();
            let n = n as usize;
            assert_eq!(m.triangles.len(), 12 * n * n);
            assert_eq!(m.vertices.len(), 6 * n * n + 2);
            assert!(m.is_closed());
            let exact = 8.0 * h.x * h.y * h.z;
            assert!((m.signed_volume() - exact).abs() < 1e-12 * exact, "n={n}");
            assert_eq!(m.bounds(), (-h, h));
        }
    }

    #[test]
    fn bad_box_parameters_are_errors() {
        assert!(boxed(DVec3::new(0.0, 1.0, 1.0), 1).is_err());
        assert!(boxed(DVec3::new(f64::NAN, 1.0, 1.0), 1).is_err());
        let e = boxed(DVec3::ONE, 0).unwrap_err().to_string();
        assert!(e.contains("subdivisions"), "{e}");
    }
}
