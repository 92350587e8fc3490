//! Validated indexed triangle meshes (f64, metres).
//!
//! Every mesh that reaches a BVH went through [`TriMesh::new`], so the queries can assume
//! finite vertices, in-range indices and non-degenerate triangles. Open meshes are allowed
//! (a scanned object or a terrain patch is useful to touch) but reported, because the proxy's
//! inside/outside decisions are only exact on closed meshes.

use glam::DVec3;

/// Why a mesh was refused. Every message names the mesh's source (file name or generator).
#[derive(Debug, thiserror::Error)]
pub enum MeshError {
    #[error(
        "{source_name}: mesh has no triangles; export it with geometry, or check the object/mesh name"
    )]
    Empty { source_name: String },
    #[error(
        "{source_name}: vertex {index} is not finite ({value}); re-export the mesh without NaN/inf positions"
    )]
    NonFiniteVertex {
        source_name: String,
        index: usize,
        value: String,
    },
    #[error(
        "{source_name}: triangle {triangle} uses vertex {index} but the mesh has only {count} vertices; the file is corrupt or truncated"
    )]
    IndexOutOfRange {
        source_name: String,
        triangle: usize,
        index: u32,
        count: usize,
    },
    #[error(
        "{source_name}: {count} of {total} triangles are degenerate (zero area or repeated vertex, first is triangle {first}); clean the mesh (merge by distance, remove degenerate faces) and re-export"
    )]
    Degenerate {
        source_name: String,
        count: usize,
        total: usize,
        first: usize,
    },
    #[error("{path}: {message}")]
    Load { path: String, message: String },
}

/// An indexed triangle mesh with outward (counter-clockwise) winding.
#[derive(Clone, Debug)]
pub struct TriMesh {
    pub vertices: Vec<DVec3>,
    pub triangles: Vec<[u32; 3]>,
    /// Where the mesh came from (file path or generator), used in messages.
    pub source_name: String,
    /// Number of edges used by exactly one triangle (0 for a closed mesh).
    pub boundary_edges: usize,
    /// Number of edges used by more than two triangles (0 for a manifold mesh).
    pub nonmanifold_edges: usize,
}

/// Triangles whose area is below this (relative to the mesh's bounding box diagonal squared)
/// are degenerate: their normal is numerically meaningless.
const DEGENERATE_REL_AREA: f64 = 1e-14;

impl TriMesh {
    /// Validates and builds a mesh. Open or non-manifold meshes are accepted with a
    /// `log::warn!`; NaN/inf vertices, out-of-range indices, degenerate triangles and empty
    /// meshes are errors.
    pub fn new(
        vertices: Vec<DVec3>,
        triangles: Vec<[u32; 3]>,
        source_name: impl Into<String>,
    ) -> Result<Self, MeshError> {
        let source_name = source_name.into();
        if triangles.is_empty() || vertices.is_empty() {
            return Err(MeshError::Empty { source_name });
        }
        if let Some((index, v)) = vertices.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(MeshError::NonFiniteVertex {
                source_name,
                index,
                value: format!("{v}"),
            });
        }
        let count = vertices.len();
        for (t, tri) in triangles.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= count) {
                return Err(MeshError::IndexOutOfRange {
                    source_name,
                    triangle: t,
                    index,
                    count,
                });
            }
        }
        let (lo, hi) = vertices
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            });
        let diag2 = (hi - lo).length_squared().max(f64::MIN_POSITIVE);
        let mut degenerate = 0usize;
        let mut first = usize::MAX;
        for (t, tri) in triangles.iter().enumerate() {
            if is_degenerate(&vertices, tri, diag2) {
                degenerate += 1;
                first = first.min(t);
            }
        }
        if degenerate > 0 {
            return Err(MeshError::Degenerate {
                source_name,
                count: degenerate,
                total: triangles.len(),
                first,
            });
        }
        let (boundary_edges, nonmanifold_edges) = edge_stats(&triangles, vertices.len());
        if boundary_edges > 0 {
            log::warn!(
                "{source_name}: mesh is open ({boundary_edges} boundary edges); proxies can touch it, but inside/outside is only exact on closed meshes"
            );
        }
        if nonmanifold_edges > 0 {
            log::warn!(
                "{source_name}: {nonmanifold_edges} edges are shared by more than two triangles"
            );
        }
        Ok(Self {
            vertices,
            triangles,
            source_name,
            boundary_edges,
            nonmanifold_edges,
        })
    }

    pub fn is_closed(&self) -> bool {
        self.boundary_edges == 0 && self.nonmanifold_edges == 0
    }

    pub fn triangle(&self, t: usize) -> [DVec3; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Axis-aligned bounds `(min, max)`.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        self.vertices
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &v| {
                (lo.min(v), hi.max(v))
            })
    }

    /// Signed volume by the divergence theorem; positive for a closed mesh wound outward.
    pub fn signed_volume(&self) -> f64 {
        self.triangles
            .iter()
            .map(|&[a, b, c]| {
                let (a, b, c) = (
                    self.vertices[a as usize],
                    self.vertices[b as usize],
                    self.vertices[c as usize],
                );
                a.dot(b.cross(c)) / 6.0
            })
            .sum()
    }

    /// Flips every connected component whose signed volume is negative (wound inside-out) and
    /// returns how many were flipped. Only for closed meshes: there, an inverted shell would
    /// make inside/outside (and the proxy's push-out) point the wrong way. Assets with one
    /// shell of several exported inside-out are common (the shared chess pawn has one).
    pub fn orient_components_outward(&mut self) -> usize {
        if !self.is_closed() {
            return 0;
        }
        let mut uf = UnionFind::new(self.vertices.len());
        for t in &self.triangles {
            uf.union(t[0] as usize, t[1] as usize);
            uf.union(t[0] as usize, t[2] as usize);
        }
        let mut volume = vec![0.0f64; self.vertices.len()];
        let roots: Vec<usize> = self
            .triangles
            .iter()
            .map(|t| uf.find(t[0] as usize))
            .collect();
        for (t, &root) in self.triangles.iter().zip(&roots) {
            let [a, b, c] = t.map(|i| self.vertices[i as usize]);
            volume[root] += a.dot(b.cross(c)) / 6.0;
        }
        let flipped = volume.iter().filter(|&&v| v < 0.0).count();
        for (t, &root) in self.triangles.iter_mut().zip(&roots) {
            if volume[root] < 0.0 {
                t.swap(1, 2);
            }
        }
        if flipped > 0 {
            log::warn!(
                "{}: {flipped} inside-out shell(s) flipped to face outward",
                self.source_name
            );
        }
        flipped
    }

    /// Uniformly scales and translates the mesh so its bounding box is centred on the origin
    /// and its largest extent is `size` metres (used by `graspxr bench --mesh`).
    pub fn fit_to_size(&mut self, size: f64) {
        let (lo, hi) = self.bounds();
        let centre = (lo + hi) * 0.5;
        let extent = (hi - lo).max_element().max(f64::MIN_POSITIVE);
        let k = size / extent;
        for v in &mut self.vertices {
            *v = (*v - centre) * k;
        }
    }
}

/// Zero-area (relative to the bounding diagonal) or repeated-vertex triangle.
fn is_degenerate(vertices: &[DVec3], &[a, b, c]: &[u32; 3], diag2: f64) -> bool {
    let (a, b, c) = (
        vertices[a as usize],
        vertices[b as usize],
        vertices[c as usize],
    );
    let area2 = (b - a).cross(c - a).length_squared();
    area2 <= (DEGENERATE_REL_AREA * diag2).powi(2) || a == b || b == c || a == c
}

/// Removes degenerate triangles (as [`TriMesh::new`] defines them) and returns how many went.
/// Mesh loading does this for every file (scanned assets carry a few slivers).
pub fn remove_degenerate(vertices: &[DVec3], triangles: &mut Vec<[u32; 3]>) -> usize {
    let (lo, hi) = vertices
        .iter()
        .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(lo, hi), &v| {
            (lo.min(v), hi.max(v))
        });
    let diag2 = (hi - lo).length_squared().max(f64::MIN_POSITIVE);
    let before = triangles.len();
    triangles.retain(|t| {
        t.iter().all(|&i| (i as usize) < vertices.len()) && !is_degenerate(vertices, t, diag2)
    });
    before - triangles.len()
}

/// Minimal union-find (path halving) over dense indices.
pub(crate) struct UnionFind(Vec<u32>);

impl UnionFind {
    pub(crate) fn new(n: usize) -> Self {
        Self((0..n as u32).collect())
    }

    pub(crate) fn find(&mut self, mut x: usize) -> usize {
        while self.0[x] as usize != x {
            let up = self.0[self.0[x] as usize];
            self.0[x] = up;
            x = up as usize;
        }
        x
    }

    pub(crate) fn union(&mut self, a: usize, b: usize) {
        let (ra, rb) = (self.find(a), self.find(b));
        if ra != rb {
            self.0[ra.max(rb)] = ra.min(rb) as u32;
        }
    }
}

/// Counts boundary (used once) and non-manifold (used > 2 times) undirected edges.
fn edge_stats(triangles: &[[u32; 3]], vertex_count: usize) -> (usize, usize) {
    let groups = EdgeGroups::new(triangles, vertex_count);
    let (mut boundary, mut nonmanifold) = (0, 0);
    for g in groups.iter() {
        match g.len() {
            1 => boundary += 1,
            2 => {}
            _ => nonmanifold += 1,
        }
    }
    (boundary, nonmanifold)
}

/// Edge slots `3·t + k` (the edge from corner k to corner k+1 of triangle t) grouped by
/// undirected edge. Built with a counting sort on the smaller vertex index and a scan of each
/// (short) bucket: linear time, several times faster than sorting or hashing 3M edges.
pub(crate) struct EdgeGroups {
    slots: Vec<u32>,
    starts: Vec<u32>,
}

impl EdgeGroups {
    pub(crate) fn new(triangles: &[[u32; 3]], vertex_count: usize) -> Self {
        let ends = |slot: usize| {
            let t = &triangles[slot / 3];
            let (a, b) = (t[slot % 3], t[(slot % 3 + 1) % 3]);
            (a.min(b), a.max(b))
        };
        let n = 3 * triangles.len();
        let mut bucket = vec![0u32; vertex_count + 1];
        for slot in 0..n {
            bucket[ends(slot).0 as usize + 1] += 1;
        }
        for v in 0..vertex_count {
            bucket[v + 1] += bucket[v];
        }
        let mut fill = bucket.clone();
        let mut slots = vec![0u32; n];
        for slot in 0..n {
            let lo = ends(slot).0 as usize;
            slots[fill[lo] as usize] = slot as u32;
            fill[lo] += 1;
        }
        let mut starts = Vec::with_capacity(n / 2 + 1);
        for v in 0..vertex_count {
            let run = &mut slots[bucket[v] as usize..bucket[v + 1] as usize];
            run.sort_unstable_by_key(|&s| ends(s as usize).1);
            let base = bucket[v] as usize;
            for i in 0..run.len() {
                if i == 0 || ends(run[i] as usize).1 != ends(run[i - 1] as usize).1 {
                    starts.push((base + i) as u32);
                }
            }
        }
        starts.push(n as u32);
        Self { slots, starts }
    }

    /// Each group: the slots sharing one undirected edge.
    pub(crate) fn iter(&self) -> impl Iterator<Item = &[u32]> {
        self.starts
            .windows(2)
            .map(|w| &self.slots[w[0] as usize..w[1] as usize])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let v = vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
        ];
        let t = vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]];
        (v, t)
    }

    #[test]
    fn closed_tetra_is_valid_and_outward() {
        let (v, t) = tetra();
        let m = TriMesh::new(v, t, "tetra").unwrap();
        assert!(m.is_closed());
        assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-12);
    }

    #[test]
    fn bad_meshes_are_refused_with_the_source_named() {
        let (mut v, t) = tetra();
        v[2].y = f64::NAN;
        let e = TriMesh::new(v, t.clone(), "nan.obj")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("nan.obj: vertex 2 is not finite"), "{e}");

        let (v, mut t) = tetra();
        t[1][2] = 9;
        let e = TriMesh::new(v, t, "idx.obj").unwrap_err().to_string();
        assert!(e.contains("idx.obj") && e.contains("vertex 9"), "{e}");

        let (v, mut t) = tetra();
        t[0] = [0, 0, 1];
        let e = TriMesh::new(v, t, "deg.obj").unwrap_err().to_string();
        assert!(e.contains("1 of 4 triangles are degenerate"), "{e}");

        let e = TriMesh::new(vec![], vec![], "empty.glb")
            .unwrap_err()
            .to_string();
        assert!(e.starts_with("empty.glb: mesh has no triangles"), "{e}");
    }

    #[test]
    fn inside_out_shells_are_flipped_and_degenerates_can_be_dropped() {
        // Two tetrahedra; the second is wound inward.
        let (mut v, mut t) = tetra();
        let off = DVec3::new(3.0, 0.0, 0.0);
        v.extend(tetra().0.iter().map(|p| *p + off));
        t.extend(
            tetra()
                .1
                .iter()
                .map(|tri| [tri[0] + 4, tri[2] + 4, tri[1] + 4]),
        );
        let mut m = TriMesh::new(v.clone(), t.clone(), "two").unwrap();
        assert!((m.signed_volume() - 0.0).abs() < 1e-12);
        assert_eq!(m.orient_components_outward(), 1);
        assert!((m.signed_volume() - 2.0 / 6.0).abs() < 1e-12);

        t.push([0, 0, 1]);
        assert_eq!(remove_degenerate(&v, &mut t), 1);
        assert!(TriMesh::new(v, t, "cleaned").is_ok());
    }

    #[test]
    fn open_meshes_are_accepted() {
        let (v, mut t) = tetra();
        t.pop();
        let m = TriMesh::new(v, t, "open").unwrap();
        assert_eq!(m.boundary_edges, 3);
        assert!(!m.is_closed());
    }
}
