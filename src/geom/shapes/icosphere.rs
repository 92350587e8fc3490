//! Class-I geodesic sphere: an icosahedron whose faces are split into `f²` triangles.

use super::{ShapeError, check_positive, invalid};
use crate::geom::TriMesh;
use glam::DVec3;

/// Largest frequency accepted: 20·4096² ≈ 3.4e8 triangles is already far past memory.
const MAX_FREQUENCY: u32 = 4096;

/// A sphere of `20·f²` triangles and `10·f² + 2` vertices, all exactly at `radius`.
///
/// Geodesic subdivision (rather than latitude/longitude) keeps triangles nearly equal in
/// size, so contact resolution does not depend on where the hand touches. Vertex ids are
/// computed arithmetically from combinatorial keys — icosahedron corner, `(edge a<b, k)`,
/// `(face, i, j)` — and edge points are always interpolated from the lower-numbered
/// corner, so the two faces sharing an edge reference one vertex with one position.
pub fn icosphere(radius: f64, frequency: u32) -> Result<TriMesh, ShapeError> {
    check_positive("icosphere", "radius", radius)?;
    if frequency == 0 || frequency > MAX_FREQUENCY {
        return Err(invalid(
            "icosphere",
            format!("frequency must be in 1..={MAX_FREQUENCY}, got {frequency}"),
        ));
    }
    let ico = Icosahedron::new();
    let layout = Layout::new(frequency);
    let vertices = layout.vertices(&ico, radius);
    let triangles = layout.triangles(&ico);
    let name = format!("procedural:icosphere(r={radius},f={frequency})");
    Ok(TriMesh::new(vertices, triangles, name)?)
}

/// The frequency whose `20·f²` triangle count is nearest `approx_tris` (at least 1).
pub fn icosphere_frequency_for(approx_tris: usize) -> u32 {
    let f = (approx_tris as f64 / 20.0).sqrt().round();
    (f as u32).clamp(1, MAX_FREQUENCY)
}

/// An icosphere with about `approx_tris` triangles, for benchmarks that sweep mesh size.
pub fn icosphere_with_triangles(radius: f64, approx_tris: usize) -> Result<TriMesh, ShapeError> {
    icosphere(radius, icosphere_frequency_for(approx_tris))
}

/// Unit icosahedron with outward-wound faces and a sorted list of its 30 edges.
struct Icosahedron {
    corners: [DVec3; 12],
    faces: Vec<[u32; 3]>,
    edges: Vec<(u32, u32)>,
}

impl Icosahedron {
    fn new() -> Self {
        let phi = (1.0 + 5f64.sqrt()) / 2.0;
        let mut corners = [DVec3::ZERO; 12];
        let mut n = 0;
        for a in [-1.0, 1.0] {
            for b in [-phi, phi] {
                corners[n] = DVec3::new(0.0, a, b).normalize();
                corners[n + 1] = DVec3::new(a, b, 0.0).normalize();
                corners[n + 2] = DVec3::new(b, 0.0, a).normalize();
                n += 3;
            }
        }
        // Faces are the mutually adjacent triples; deriving them (instead of a literal
        // table) makes a winding typo impossible.
        let edge2 = corners[0]
            .distance_squared(corners[1])
            .min(corners[0].distance_squared(corners[2]));
        let adjacent =
            |i: usize, j: usize| (corners[i].distance_squared(corners[j]) - edge2).abs() < 1e-9;
        let mut faces = Vec::with_capacity(20);
        let mut edges = Vec::with_capacity(30);
        for i in 0..12 {
            for j in i + 1..12 {
                if !adjacent(i, j) {
                    continue;
                }
                edges.push((i as u32, j as u32));
                for k in j + 1..12 {
                    if adjacent(i, k) && adjacent(j, k) {
                        let (a, b, c) = (corners[i], corners[j], corners[k]);
                        let outward = (b - a).cross(c - a).dot(a + b + c) > 0.0;
                        let (i, j, k) = (i as u32, j as u32, k as u32);
                        faces.push(if outward { [i, j, k] } else { [i, k, j] });
                    }
                }
            }
        }
        debug_assert_eq!((faces.len(), edges.len()), (20, 30));
        Self {
            corners,
            faces,
            edges,
        }
    }

    fn edge_index(&self, a: u32, b: u32) -> usize {
        let key = (a.min(b), a.max(b));
        // 30 sorted entries: a binary search is cheaper than a hash map here.
        self.edges
            .binary_search(&key)
            .unwrap_or_else(|_| unreachable!("not an icosahedron edge"))
    }
}

/// Where each combinatorial class of vertex lives in the vertex array:
/// `[12 corners | 30 edges × (f−1) | 20 faces × (f−1)(f−2)/2]`.
struct Layout {
    f: u32,
}

impl Layout {
    fn new(f: u32) -> Self {
        Self { f }
    }

    fn per_edge(&self) -> usize {
        self.f as usize - 1
    }

    fn per_face(&self) -> usize {
        let f = self.f as usize;
        (f - 1) * f.saturating_sub(2) / 2
    }

    fn edge_vertex(&self, edge: usize, k: u32) -> u32 {
        (12 + edge * self.per_edge() + (k as usize - 1)) as u32
    }

    /// Interior points `(i, j)` with `i, j ≥ 1`, `i + j ≤ f − 1`, numbered row by row.
    fn face_vertex(&self, face: usize, i: u32, j: u32) -> u32 {
        let f = self.f as usize;
        let (i, j) = (i as usize, j as usize);
        // Rows i' = 1..i hold f − 1 − i' points each.
        let before = (i - 1) * (f - 1) - (i - 1) * i / 2;
        (12 + 30 * self.per_edge() + face * self.per_face() + before + (j - 1)) as u32
    }

    /// Vertex id of lattice point `(i, j)` of `face`, whose barycentric weights are
    /// `(f − i − j, i, j)` on corners `(A, B, C)`.
    fn vertex_id(&self, ico: &Icosahedron, face: usize, i: u32, j: u32) -> u32 {
        let [a, b, c] = ico.faces[face];
        let wa = self.f - i - j;
        match (wa > 0, i > 0, j > 0) {
            (true, false, false) => a,
            (false, true, false) => b,
            (false, false, true) => c,
            (true, true, false) => self.edge_point(ico, (a, wa), (b, i)),
            (false, true, true) => self.edge_point(ico, (b, i), (c, j)),
            (true, false, true) => self.edge_point(ico, (a, wa), (c, j)),
            _ => self.face_vertex(face, i, j),
        }
    }

    /// An edge point is named by the edge's corners `lo < hi` and the weight `k` of `hi`,
    /// whichever face asks, matching how [`Layout::vertices`] interpolates it.
    fn edge_point(&self, ico: &Icosahedron, (p, wp): (u32, u32), (q, wq): (u32, u32)) -> u32 {
        let (lo, hi, k) = if p < q { (p, q, wq) } else { (q, p, wp) };
        self.edge_vertex(ico.edge_index(lo, hi), k)
    }

    fn vertices(&self, ico: &Icosahedron, radius: f64) -> Vec<DVec3> {
        let f = f64::from(self.f);
        let project = |p: DVec3| p.normalize() * radius;
        let total = 12 + 30 * self.per_edge() + 20 * self.per_face();
        let mut out = Vec::with_capacity(total);
        out.extend(ico.corners.iter().map(|&c| project(c)));
        for &(lo, hi) in &ico.edges {
            let (a, b) = (ico.corners[lo as usize], ico.corners[hi as usize]);
            for k in 1..self.f {
                let t = f64::from(k) / f;
                out.push(project(a * (1.0 - t) + b * t));
            }
        }
        for face in &ico.faces {
            let [a, b, c] = face.map(|v| ico.corners[v as usize]);
            for i in 1..self.f {
                for j in 1..self.f - i {
                    let (wb, wc) = (f64::from(i) / f, f64::from(j) / f);
                    out.push(project(a * (1.0 - wb - wc) + b * wb + c * wc));
                }
            }
        }
        debug_assert_eq!(out.len(), total);
        out
    }

    /// `f(f+1)/2` "up" and `f(f−1)/2` "down" triangles per face, both wound like the face.
    fn triangles(&self, ico: &Icosahedron) -> Vec<[u32; 3]> {
        let f = self.f;
        let mut out = Vec::with_capacity(20 * (f as usize).pow(2));
        for face in 0..ico.faces.len() {
            let id = |i, j| self.vertex_id(ico, face, i, j);
            for i in 0..f {
                for j in 0..f - i {
                    out.push([id(i, j), id(i + 1, j), id(i, j + 1)]);
                    if i + j + 2 <= f {
                        out.push([id(i + 1, j), id(i + 1, j + 1), id(i, j + 1)]);
                    }
                }
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn icosphere_counts_radius_and_closure() {
        for f in [1u32, 2, 3, 7] {
            let m = icosphere(0.04, f).unwrap();
            let f2 = (f * f) as usize;
            assert_eq!(m.triangles.len(), 20 * f2);
            assert_eq!(m.vertices.len(), 10 * f2 + 2);
            assert!(m.is_closed(), "f={f}");
            for v in &m.vertices {
                assert!((v.length() - 0.04).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn frequency_for_triangle_budget() {
        assert_eq!(icosphere_frequency_for(0), 1);
        assert_eq!(icosphere_frequency_for(100_000), 71);
        assert_eq!(icosphere_frequency_for(1_000_000), 224);
        assert_eq!(icosphere_frequency_for(10_000), 22);
    }

    #[test]
    fn bad_icosphere_parameters_are_errors() {
        assert!(icosphere(-1.0, 3).is_err());
        assert!(icosphere(1.0, 0).is_err());
        assert!(icosphere(f64::INFINITY, 3).is_err());
    }
}
