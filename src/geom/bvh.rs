//! One BVH per mesh (built by obvhs) and the proximity queries obvhs does not have.
//!
//! obvhs builds a good binary tree fast (PLOC); its traversals are ray/AABB/point in f32.
//! A haptic proxy needs something else: "closest point within d", "everything within r" and
//! "first contact of a moving sphere", exact in f64 and allocation-free, run thousands of times
//! a second on the real-time thread. So the build copies obvhs's topology into a compact node
//! array whose boxes are recomputed from the f64 triangles and rounded outward (conservative
//! despite f32 storage), reorders the triangles into leaf order (no indirection in the hot
//! loop), and precomputes angle-weighted pseudo-normals (Bærentzen & Aanæs 2005) so the sign
//! of a closest-point query is an exact inside/outside test on closed meshes.
//!
//! All traversals are depth-first with a fixed-size stack, nearest child first, pruned by the
//! best distance (or time of impact) found so far; a triangle hint from the previous tick
//! (warm start) makes the first bound tight.
//!
//! Why the extra bounds: a fingertip resting on a surface is *tangent* to it, so every box
//! near the contact is within a hair of the best distance, and axis-aligned boxes of a tilted
//! or curved patch bulge toward the centre by up to half their size. Each node small enough
//! to be a surface patch (≤ [`CYL_MAX_TRIS`] triangles) therefore also carries a thin
//! cylinder along its mean normal (half-thickness τ, radius ρ) holding all its vertices, and
//! each triangle a disc in its own plane: the distance to a cylinder, `√((|h|−τ)₊² +
//! (l−ρ)₊²)` with `h`/`l` the normal/lateral offsets, separates the neighbours of the contact
//! point that a box or sphere cannot, so a query near a surface visits a handful of
//! triangles. The bounds only prune what is certainly farther than the best so far, so
//! results are the same as without them.
//!
//! A [`Neighbourhood`] is the temporal-coherence cache the proxies keep between ticks: the
//! few subtrees that hold every triangle within a radius of a point. A query whose whole
//! reach lies inside that ball can start from those subtrees instead of the root.

use super::mesh::{EdgeGroups, MeshError, TriMesh, UnionFind};
use super::query::{Feature, closest_point_on_triangle, sweep_sphere_triangle};
use glam::{DVec3, Vec3A};
use obvhs::{BvhBuildParams, bvh2::builder::build_bvh2_from_tris, triangle::Triangle};
use std::time::Duration;

/// Deepest tree the fixed traversal stacks accept (PLOC trees are ~2·log2(n) deep).
const MAX_DEPTH: usize = 120;
/// Stack size of a traversal: the depth plus the subtrees a [`Neighbourhood`] seeds it with.
const STACK: usize = MAX_DEPTH + NEIGHBOURHOOD_NODES;
/// Nodes with at most this many triangles get a cylinder bound (bigger ones are not flat).
pub const CYL_MAX_TRIS: u32 = 512;
/// Most subtrees one [`Neighbourhood`] holds.
pub const NEIGHBOURHOOD_NODES: usize = 48;

/// Relative and absolute inflation of the cylinder/disc bounds: covers the rounding of the
/// f64 arithmetic that evaluates them (≲ 1e-15 m here), so pruning stays conservative.
const INFLATE_REL: f64 = 1e-9;
const INFLATE_ABS: f64 = 1e-12;

static NEXT_BVH_ID: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

#[derive(Clone, Copy, Debug)]
struct Node {
    min: [f32; 3],
    /// Leaf: index of the first triangle (leaf order). Inner: index of the left child; the
    /// right child follows it.
    first: u32,
    max: [f32; 3],
    /// Number of triangles; 0 for an inner node.
    count: u32,
}

impl Node {
    #[inline(always)]
    fn dist2(&self, p: DVec3) -> f64 {
        let mut d2 = 0.0;
        for k in 0..3 {
            let lo = self.min[k] as f64;
            let hi = self.max[k] as f64;
            let v = p[k];
            let e = if v < lo {
                lo - v
            } else if v > hi {
                v - hi
            } else {
                0.0
            };
            d2 += e * e;
        }
        d2
    }

    /// Entry parameter of the ray `o + t·d` into the box grown by `r`, or `INFINITY`.
    #[inline(always)]
    fn ray_enter(&self, o: DVec3, inv_d: DVec3, r: f64) -> f64 {
        let mut t0: f64 = 0.0;
        let mut t1: f64 = f64::INFINITY;
        for k in 0..3 {
            let lo = self.min[k] as f64 - r;
            let hi = self.max[k] as f64 + r;
            let (a, b) = ((lo - o[k]) * inv_d[k], (hi - o[k]) * inv_d[k]);
            let (a, b) = if a < b { (a, b) } else { (b, a) };
            // NaN (0·inf when the ray lies on a slab plane) must not prune: treat as inside.
            if a > t0 {
                t0 = a;
            }
            if b < t1 {
                t1 = b;
            }
        }
        if t0 <= t1 { t0 } else { f64::INFINITY }
    }
}

/// Triangle data in leaf order, hot part only (vertices and unit normal).
#[derive(Clone, Copy, Debug)]
struct Tri {
    v: [DVec3; 3],
    n: DVec3,
}

/// A solid cylinder (axis `n`, unit; half-height `tau` along it, radius `rho` across it,
/// centred at `c`) containing a node's triangles. `tau = rho = ∞` for nodes too big or too
/// curved to have a useful one (the bound is then 0).
#[derive(Clone, Copy, Debug)]
struct Cyl {
    c: DVec3,
    n: DVec3,
    rho: f64,
    tau: f64,
}

impl Cyl {
    const NONE: Cyl = Cyl {
        c: DVec3::ZERO,
        n: DVec3::Z,
        rho: f64::INFINITY,
        tau: f64::INFINITY,
    };

    /// Squared distance from `p` to the cylinder (exact for a solid cylinder: the axial and
    /// radial gaps are independent).
    #[inline(always)]
    fn dist2(&self, p: DVec3) -> f64 {
        let v = p - self.c;
        let h = v.dot(self.n);
        let l2 = (v.length_squared() - h * h).max(0.0);
        let a = (h.abs() - self.tau).max(0.0);
        let b = (l2.sqrt() - self.rho).max(0.0);
        a * a + b * b
    }

    /// The tightest cylinder around `points` along `n`, inflated for rounding.
    fn around(c: DVec3, n: DVec3, points: impl Iterator<Item = DVec3>) -> Cyl {
        let (mut rho, mut tau) = (0.0f64, 0.0f64);
        for q in points {
            let v = q - c;
            let h = v.dot(n);
            tau = tau.max(h.abs());
            rho = rho.max((v.length_squared() - h * h).max(0.0).sqrt());
        }
        Cyl {
            c,
            n,
            rho: rho * (1.0 + INFLATE_REL) + INFLATE_ABS,
            tau: tau * (1.0 + INFLATE_REL) + INFLATE_ABS,
        }
    }
}

/// The subtrees of one BVH that hold every triangle within `radius` of `centre`: the
/// temporal-coherence cache of a proxy (see [`MeshBvh::neighbourhood`]). Plain data, no
/// heap: a proxy keeps it inline and rebuilds it in place.
#[derive(Clone, Copy, Debug)]
pub struct Neighbourhood {
    bvh: u64,
    centre: DVec3,
    radius: f64,
    len: usize,
    nodes: [u32; NEIGHBOURHOOD_NODES],
}

impl Neighbourhood {
    pub fn centre(&self) -> DVec3 {
        self.centre
    }

    pub fn radius(&self) -> f64 {
        self.radius
    }

    /// Number of subtrees held.
    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Whether every point within `reach` of `p` lies in this neighbourhood's ball on `bvh`:
    /// then every triangle a query at `p` bounded by `reach` can find is in its subtrees.
    pub fn covers(&self, bvh: &MeshBvh, p: DVec3, reach: f64) -> bool {
        self.bvh == bvh.id && (p - self.centre).length() + reach <= self.radius
    }

    fn roots(&self) -> &[u32] {
        &self.nodes[..self.len]
    }
}

/// Pseudo-normals per triangle, used only once a query has found its closest feature.
#[derive(Clone, Copy, Debug)]
struct TriNormals {
    /// Edge k joins vertex k and k+1. f32: these only decide a sign and a push-out
    /// direction, and at a million triangles f64 would double the largest array of the build.
    edge: [[f32; 3]; 3],
    vertex: [[f32; 3]; 3],
}

/// Result of a closest-point query.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClosestPoint {
    pub point: DVec3,
    pub distance: f64,
    /// Triangle in leaf order; pass it back as the next query's hint.
    pub triangle: u32,
    /// Outward pseudo-normal of the feature the point lies on. `(p - point)·normal < 0`
    /// means the query point is inside a closed mesh.
    pub normal: DVec3,
}

impl ClosestPoint {
    /// Distance with sign: negative inside (exact for closed meshes).
    pub fn signed_distance(&self, p: DVec3) -> f64 {
        if (p - self.point).dot(self.normal) < 0.0 {
            -self.distance
        } else {
            self.distance
        }
    }
}

/// First contact of a swept sphere.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SweepHit {
    /// Fraction of the displacement travelled before contact, in [0, 1].
    pub t: f64,
    pub triangle: u32,
}

/// A mesh plus its BVH and precomputed query data. Immutable once built, so it can be shared
/// (`Arc`) between the real-time thread and everyone else.
#[derive(Clone, Debug)]
pub struct MeshBvh {
    /// Identifies this tree (clones share it: same data) for [`Neighbourhood::covers`].
    id: u64,
    nodes: Vec<Node>,
    /// Per node, parallel to `nodes`.
    cyls: Vec<Cyl>,
    tris: Vec<Tri>,
    /// In-plane bounding disc (centre, radius) per triangle, leaf order; the plane is the
    /// triangle's (`Tri::n`). The centre/radius alone are a bounding sphere (a 3-flop
    /// rejection), the disc a tight bound for the tangent queries of a resting fingertip.
    spheres: Vec<[f64; 4]>,
    /// Largest distance of any vertex from its own triangle's plane through the disc centre
    /// (rounding only), the discs' half-thickness.
    disc_tau: f64,
    normals: Vec<TriNormals>,
    /// Leaf-order triangle → triangle index in `mesh`.
    original: Vec<u32>,
    mesh: TriMesh,
    depth: usize,
    build_time: Duration,
}

thread_local! {
    /// BVH builds started on this thread (see [`MeshBvh::builds_on_this_thread`]).
    static BUILDS: std::cell::Cell<usize> = const { std::cell::Cell::new(0) };
}

impl MeshBvh {
    /// How many BVHs this thread has started building. Per thread, so a test can count the
    /// builds one call makes (each scene's meshes are meant to be built once per process,
    /// `sim::SceneAssets`) while other tests build in parallel.
    pub fn builds_on_this_thread() -> usize {
        BUILDS.with(std::cell::Cell::get)
    }

    /// Builds the BVH. Off the real-time path: ~15–30 ms per 100k triangles.
    pub fn build(mesh: TriMesh) -> Result<Self, MeshError> {
        BUILDS.with(|b| b.set(b.get() + 1));
        let start = std::time::Instant::now();
        let nt = mesh.triangles.len();
        let f32 = |v: DVec3| Vec3A::new(v.x as f32, v.y as f32, v.z as f32);
        let mut f32_tris: Vec<Triangle> = (0..nt)
            .map(|t| {
                let [a, b, c] = mesh.triangle(t);
                Triangle {
                    v0: f32(a),
                    v1: f32(b),
                    v2: f32(c),
                }
            })
            .collect();
        // obvhs maps each primitive's box centre into [0, 1] of the total box for its Morton
        // codes, and a centre exactly on the box's upper face (a lathe's flat top cap, a box's
        // top face) comes out as 2^21 and wraps to 0 in 21 bits: the top then sorts in with
        // the bottom, and PLOC pairs triangles 10 cm apart into nodes whose boxes span the
        // object (measured: most nodes a hourglass query visited were such). One point just
        // beyond the upper corner keeps every real centre below 1; it is dropped from the
        // copied topology.
        let (lo, hi) = mesh
            .vertices
            .iter()
            .fold((DVec3::INFINITY, DVec3::NEG_INFINITY), |(l, h), v| {
                (l.min(*v), h.max(*v))
            });
        let pad = hi + DVec3::splat((hi - lo).max_element().max(1e-6) * 1e-3);
        f32_tris.push(Triangle {
            v0: f32(pad),
            v1: f32(pad),
            v2: f32(pad),
        });
        let dummy = nt as u32;
        let mut params = BvhBuildParams::fast_build();
        params.max_prims_per_leaf = 4;
        let bvh = build_bvh2_from_tris(&f32_tris, params, &mut Duration::default());
        drop(f32_tris);
        let only_dummy = |i: u32| {
            let n = &bvh.nodes[i as usize];
            n.prim_count == 1 && bvh.primitive_indices[n.first_index as usize] == dummy
        };

        let mut original = Vec::with_capacity(nt);
        let mut nodes = Vec::with_capacity(bvh.nodes.len());
        // Copy the topology, re-laying leaves so their triangles are contiguous.
        let mut depth = 0usize;
        let mut stack: Vec<(u32, usize, usize)> = vec![(0, 0, 0)]; // (src node, dst node, depth)
        nodes.push(Node {
            min: [0.0; 3],
            first: 0,
            max: [0.0; 3],
            count: 0,
        });
        while let Some((src, dst, d)) = stack.pop() {
            depth = depth.max(d);
            let s = &bvh.nodes[src as usize];
            if s.prim_count > 0 {
                let first = original.len() as u32;
                for k in 0..s.prim_count {
                    let t = bvh.primitive_indices[(s.first_index + k) as usize];
                    if t != dummy {
                        original.push(t);
                    }
                }
                nodes[dst].first = first;
                nodes[dst].count = original.len() as u32 - first;
            } else if only_dummy(s.first_index) {
                // The padding point's leaf: its sibling takes the parent's place.
                stack.push((s.first_index + 1, dst, d));
            } else if only_dummy(s.first_index + 1) {
                stack.push((s.first_index, dst, d));
            } else {
                let left = nodes.len();
                nodes.push(nodes[dst]);
                nodes.push(nodes[dst]);
                nodes[dst].first = left as u32;
                nodes[dst].count = 0;
                stack.push((s.first_index, left, d + 1));
                stack.push((s.first_index + 1, left + 1, d + 1));
            }
        }
        if depth + 2 > MAX_DEPTH {
            return Err(MeshError::Load {
                path: mesh.source_name.clone(),
                message: format!(
                    "BVH depth {depth} exceeds {MAX_DEPTH}; the mesh is pathologically distributed (remesh it)"
                ),
            });
        }
        if original.len() != mesh.triangles.len() {
            return Err(MeshError::Load {
                path: mesh.source_name.clone(),
                message: "BVH build lost triangles; report this mesh as a bug".into(),
            });
        }

        let tris: Vec<Tri> = original
            .iter()
            .map(|&t| {
                let v = mesh.triangle(t as usize);
                let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
                Tri { v, n }
            })
            .collect();
        let normals = pseudo_normals(&mesh, &original);
        let mut disc_tau = 0.0f64;
        let spheres = tris
            .iter()
            .map(|t| {
                let c = (t.v[0] + t.v[1] + t.v[2]) / 3.0;
                let cyl = Cyl::around(c, t.n, t.v.iter().copied());
                disc_tau = disc_tau.max(cyl.tau);
                [c.x, c.y, c.z, cyl.rho]
            })
            .collect();
        let node_count = nodes.len();
        let mut out = Self {
            id: NEXT_BVH_ID.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            nodes,
            cyls: vec![Cyl::NONE; node_count],
            tris,
            spheres,
            disc_tau,
            normals,
            original,
            mesh,
            depth,
            build_time: Duration::ZERO,
        };
        out.refit(0);
        out.fit_cylinders(0);
        out.build_time = start.elapsed();
        Ok(out)
    }

    /// Fits each small node's cylinder along its area-weighted mean normal; returns the
    /// node's triangle range (leaf order keeps every subtree contiguous) and normal sum.
    fn fit_cylinders(&mut self, root: usize) -> (u32, u32, DVec3, f64) {
        let node = self.nodes[root];
        let (first, end, sum, area) = if node.count > 0 {
            let (mut sum, mut area) = (DVec3::ZERO, 0.0);
            for t in &self.tris[node.first as usize..(node.first + node.count) as usize] {
                let a = (t.v[1] - t.v[0]).cross(t.v[2] - t.v[0]).length();
                sum += t.n * a;
                area += a;
            }
            (node.first, node.first + node.count, sum, area)
        } else {
            let (f0, e0, s0, a0) = self.fit_cylinders(node.first as usize);
            let (f1, e1, s1, a1) = self.fit_cylinders(node.first as usize + 1);
            (f0.min(f1), e0.max(e1), s0 + s1, a0 + a1)
        };
        // A patch whose normals mostly agree (|Σ a·n| ≥ ½ Σ a) is flat enough that a
        // cylinder along the mean normal is thinner than its box.
        if end - first <= CYL_MAX_TRIS
            && sum.length() >= 0.5 * area
            && let Some(n) = sum.try_normalize()
        {
            let (lo, hi) = (self.nodes[root].min, self.nodes[root].max);
            let c = (DVec3::from(lo.map(f64::from)) + DVec3::from(hi.map(f64::from))) * 0.5;
            let tris = &self.tris[first as usize..end as usize];
            self.cyls[root] = Cyl::around(c, n, tris.iter().flat_map(|t| t.v));
        }
        (first, end, sum, area)
    }

    /// Squared lower bound on the distance from `p` to node `i`'s triangles: the box, and
    /// the cylinder where the box alone does not already exceed `limit2`.
    #[inline(always)]
    fn node_dist2(&self, i: u32, p: DVec3, limit2: f64) -> f64 {
        let b = self.nodes[i as usize].dist2(p);
        if b > limit2 {
            return b;
        }
        b.max(self.cyls[i as usize].dist2(p))
    }

    /// Squared lower bound on the distance from `p` to one (leaf-order) triangle: its disc.
    #[inline(always)]
    fn disc_dist2(&self, t: &Tri, s: &[f64; 4], p: DVec3) -> f64 {
        let v = p - DVec3::new(s[0], s[1], s[2]);
        let h = v.dot(t.n);
        let l2 = (v.length_squared() - h * h).max(0.0);
        let a = (h.abs() - self.disc_tau).max(0.0);
        let b = (l2.sqrt() - s[3]).max(0.0);
        a * a + b * b
    }

    /// The subtrees holding every triangle within `radius` of `centre` (a proxy's
    /// temporal-coherence cache): descends from the root, drops every node certainly
    /// farther than `radius`, and keeps a node once it is a leaf or no larger than
    /// `radius` across. `None` when that takes more than [`NEIGHBOURHOOD_NODES`] subtrees
    /// (the caller then queries from the root).
    ///
    /// Why it is exact: every triangle within `radius` of `centre` has all its ancestors'
    /// bounds within `radius` too, so its root-to-leaf path is never dropped and meets a
    /// kept node. Hence for any query point `p` and reach `d` with `|p − centre| + d ≤
    /// radius` ([`Neighbourhood::covers`]), every triangle within `d` of `p` lies in a kept
    /// subtree, and a traversal from them finds what one from the root finds.
    pub fn neighbourhood(&self, centre: DVec3, radius: f64) -> Option<Neighbourhood> {
        if !(centre.is_finite() && radius.is_finite() && radius >= 0.0) {
            return None;
        }
        let mut hood = Neighbourhood {
            bvh: self.id,
            centre,
            radius,
            len: 0,
            nodes: [0; NEIGHBOURHOOD_NODES],
        };
        let grown = radius * (1.0 + INFLATE_REL) + INFLATE_ABS;
        let g2 = grown * grown;
        let mut stack = [0u32; MAX_DEPTH];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let ni = stack[sp];
            if self.node_dist2(ni, centre, g2) > g2 {
                continue;
            }
            let node = &self.nodes[ni as usize];
            let extent = (0..3)
                .map(|k| node.max[k] as f64 - node.min[k] as f64)
                .fold(0.0, f64::max);
            if node.count > 0 || extent <= radius {
                if hood.len == NEIGHBOURHOOD_NODES {
                    return None;
                }
                hood.nodes[hood.len] = ni;
                hood.len += 1;
            } else {
                stack[sp] = node.first;
                stack[sp + 1] = node.first + 1;
                sp += 2;
            }
        }
        Some(hood)
    }

    /// Recomputes boxes bottom-up from the f64 triangles, rounded outward to f32.
    fn refit(&mut self, root: usize) -> ([f32; 3], [f32; 3]) {
        let node = self.nodes[root];
        let (lo, hi) = if node.count > 0 {
            let mut lo = DVec3::INFINITY;
            let mut hi = DVec3::NEG_INFINITY;
            for t in &self.tris[node.first as usize..(node.first + node.count) as usize] {
                for v in t.v {
                    lo = lo.min(v);
                    hi = hi.max(v);
                }
            }
            (round_down(lo), round_up(hi))
        } else {
            let (l0, h0) = self.refit(node.first as usize);
            let (l1, h1) = self.refit(node.first as usize + 1);
            (
                [l0[0].min(l1[0]), l0[1].min(l1[1]), l0[2].min(l1[2])],
                [h0[0].max(h1[0]), h0[1].max(h1[1]), h0[2].max(h1[2])],
            )
        };
        self.nodes[root].min = lo;
        self.nodes[root].max = hi;
        (lo, hi)
    }

    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    pub fn triangle_count(&self) -> usize {
        self.tris.len()
    }

    pub fn depth(&self) -> usize {
        self.depth
    }

    pub fn build_time(&self) -> Duration {
        self.build_time
    }

    /// Bounding box of the whole mesh.
    pub fn bounds(&self) -> (DVec3, DVec3) {
        let r = &self.nodes[0];
        (
            DVec3::new(r.min[0] as f64, r.min[1] as f64, r.min[2] as f64),
            DVec3::new(r.max[0] as f64, r.max[1] as f64, r.max[2] as f64),
        )
    }

    /// Index in [`TriMesh::triangles`] of a leaf-order triangle returned by a query.
    pub fn original_triangle(&self, leaf_triangle: u32) -> u32 {
        self.original[leaf_triangle as usize]
    }

    /// Distance from `p` to the mesh's bounding box (0 inside it): a cheap broad phase.
    pub fn bounds_distance(&self, p: DVec3) -> f64 {
        self.nodes[0].dist2(p).sqrt()
    }

    /// Exact closest point on the mesh to `p`, if one lies within `max_distance`.
    /// `hint` (a triangle from an earlier query) seeds the bound so nearby queries visit
    /// only a handful of nodes.
    pub fn closest_point(
        &self,
        p: DVec3,
        max_distance: f64,
        hint: Option<u32>,
    ) -> Option<ClosestPoint> {
        self.closest_point_from(&[0], p, max_distance, hint)
    }

    /// [`Self::closest_point`], starting from `hood`'s subtrees when it covers the query
    /// (`p` and `max_distance`), else from the root. Same answer either way.
    pub fn closest_point_near(
        &self,
        hood: Option<&Neighbourhood>,
        p: DVec3,
        max_distance: f64,
        hint: Option<u32>,
    ) -> Option<ClosestPoint> {
        match hood {
            Some(h) if h.covers(self, p, max_distance) => {
                self.closest_point_from(h.roots(), p, max_distance, hint)
            }
            _ => self.closest_point_from(&[0], p, max_distance, hint),
        }
    }

    fn closest_point_from(
        &self,
        roots: &[u32],
        p: DVec3,
        max_distance: f64,
        hint: Option<u32>,
    ) -> Option<ClosestPoint> {
        let mut best2 = max_distance * max_distance;
        let mut best: Option<(u32, DVec3, Feature)> = None;
        if let Some(h) = hint.filter(|&h| (h as usize) < self.tris.len()) {
            let t = &self.tris[h as usize];
            let (q, f) = closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]);
            let d2 = (p - q).length_squared();
            if d2 <= best2 {
                best2 = d2;
                best = Some((h, q, f));
            }
        }
        let mut best_d = best2.sqrt();
        let mut stack = [(0u32, 0.0f64); STACK];
        let mut sp = 0usize;
        // Seed with the roots, nearest on top.
        for &r in roots {
            let d = self.node_dist2(r, p, best2);
            if d <= best2 {
                stack[sp] = (r, d);
                sp += 1;
            }
        }
        if let Some(near) = (0..sp).min_by(|&a, &b| stack[a].1.total_cmp(&stack[b].1)) {
            stack.swap(near, sp - 1);
        }
        while sp > 0 {
            sp -= 1;
            let (ni, nd2) = stack[sp];
            if nd2 > best2 {
                continue;
            }
            count_work(2);
            let node = &self.nodes[ni as usize];
            if node.count > 0 {
                for (tri, t, sph) in self.leaf(node) {
                    if sphere_beyond(sph, p, best_d)
                        || self.disc_dist2(t, sph, p) > best2 * (1.0 + INFLATE_REL)
                    {
                        continue;
                    }
                    count_work(3);
                    let (q, f) = closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]);
                    let d2 = (p - q).length_squared();
                    // Ties go to the lowest index: the same answer whatever the order.
                    if d2 < best2 || (d2 == best2 && best.is_none_or(|(b, _, _)| tri < b)) {
                        best2 = d2;
                        best_d = d2.sqrt();
                        best = Some((tri, q, f));
                    }
                }
            } else {
                let l = node.first;
                let dl = self.node_dist2(l, p, best2);
                let dr = self.node_dist2(l + 1, p, best2);
                let (near, dn, far, df) = if dl <= dr {
                    (l, dl, l + 1, dr)
                } else {
                    (l + 1, dr, l, dl)
                };
                if df <= best2 {
                    stack[sp] = (far, df);
                    sp += 1;
                }
                if dn <= best2 {
                    stack[sp] = (near, dn);
                    sp += 1;
                }
            }
        }
        best.map(|(t, q, f)| ClosestPoint {
            point: q,
            distance: best2.sqrt(),
            triangle: t,
            normal: self.feature_normal(t, f),
        })
    }

    /// Closest point on one (leaf-order) triangle, with its feature's pseudo-normal.
    pub fn closest_point_on(&self, triangle: u32, p: DVec3) -> ClosestPoint {
        let t = &self.tris[triangle as usize];
        let (q, f) = closest_point_on_triangle(p, t.v[0], t.v[1], t.v[2]);
        ClosestPoint {
            point: q,
            distance: (p - q).length(),
            triangle,
            normal: self.feature_normal(triangle, f),
        }
    }

    /// Signed distance to a closed mesh (negative inside), searched up to `max_distance`.
    pub fn signed_distance(&self, p: DVec3, max_distance: f64) -> Option<f64> {
        self.closest_point(p, max_distance, None)
            .map(|c| c.signed_distance(p))
    }

    /// Whether `p` is inside the (closed) mesh.
    pub fn contains(&self, p: DVec3) -> bool {
        self.closest_point(p, f64::INFINITY, None)
            .is_some_and(|c| c.signed_distance(p) < 0.0)
    }

    /// The triangles of a leaf: (leaf-order index, data, bounding sphere).
    #[inline(always)]
    fn leaf(&self, node: &Node) -> impl Iterator<Item = (u32, &Tri, &[f64; 4])> {
        let first = node.first as usize;
        let end = first + node.count as usize;
        self.tris[first..end]
            .iter()
            .zip(&self.spheres[first..end])
            .enumerate()
            .map(move |(k, (t, s))| ((first + k) as u32, t, s))
    }

    #[inline]
    fn feature_normal(&self, t: u32, f: Feature) -> DVec3 {
        let n = &self.normals[t as usize];
        match f {
            Feature::Face => self.tris[t as usize].n,
            Feature::Edge(k) => DVec3::from(n.edge[k as usize].map(f64::from)),
            Feature::Vertex(k) => DVec3::from(n.vertex[k as usize].map(f64::from)),
        }
    }

    /// Calls `visit(triangle, closest)` for every triangle within `radius` of `centre`.
    /// Returns the number of triangles visited. Allocation-free.
    pub fn sphere_overlap(
        &self,
        centre: DVec3,
        radius: f64,
        mut visit: impl FnMut(u32, &ClosestPoint),
    ) -> usize {
        let r2 = radius * radius;
        let mut count = 0;
        let mut stack = [0u32; MAX_DEPTH];
        let mut sp = 1usize;
        while sp > 0 {
            sp -= 1;
            let node = &self.nodes[stack[sp] as usize];
            if node.dist2(centre) > r2 {
                continue;
            }
            if node.count > 0 {
                for (tri, t, _) in self.leaf(node) {
                    let (q, f) = closest_point_on_triangle(centre, t.v[0], t.v[1], t.v[2]);
                    let d2 = (centre - q).length_squared();
                    if d2 <= r2 {
                        count += 1;
                        visit(
                            tri,
                            &ClosestPoint {
                                point: q,
                                distance: d2.sqrt(),
                                triangle: tri,
                                normal: self.feature_normal(tri, f),
                            },
                        );
                    }
                }
            } else {
                stack[sp] = node.first;
                stack[sp + 1] = node.first + 1;
                sp += 2;
            }
        }
        count
    }

    /// First contact of a sphere of `radius` moving from `origin` by `displacement`
    /// (continuous collision: no tunnelling however fast the motion). A sphere already
    /// touching the surface reports `t = 0` only if the motion pushes further in.
    pub fn sweep_sphere(
        &self,
        origin: DVec3,
        displacement: DVec3,
        radius: f64,
    ) -> Option<SweepHit> {
        self.sweep_sphere_from(&[0], origin, displacement, radius, &[])
    }

    /// [`Self::sweep_sphere`], starting from `hood`'s subtrees when its ball holds the
    /// whole swept volume (within `|displacement| + radius` of `origin`), else from the
    /// root. Same answer either way.
    ///
    /// `seeds` (triangles the caller touched recently, any indices) are tested before the
    /// descent: a hit among them bounds the time of impact from the start, so the descent
    /// prunes everything entered later. They only tighten a bound on what the full
    /// traversal would find anyway (ties still go to the lowest index), so they never
    /// change the answer; indices out of range are ignored.
    pub fn sweep_sphere_near(
        &self,
        hood: Option<&Neighbourhood>,
        origin: DVec3,
        displacement: DVec3,
        radius: f64,
        seeds: &[u32],
    ) -> Option<SweepHit> {
        match hood {
            Some(h) if h.covers(self, origin, displacement.length() + radius) => {
                self.sweep_sphere_from(h.roots(), origin, displacement, radius, seeds)
            }
            _ => self.sweep_sphere_from(&[0], origin, displacement, radius, seeds),
        }
    }

    /// The sweep proper. Why it is ordered and culled the way it is: a pad pressed into a
    /// groove (the pawn under its collar) is within a hair of hundreds of triangles, every
    /// one of which the sphere-around-segment bounds let through, while only the first
    /// contact matters. So the descent prunes by the best time of impact so far, seeded by
    /// `seeds` (a nearest-entry-first order was measured too: it saved no exact tests on
    /// the pawn path and was no faster), a surface patch's cylinder prunes whole nodes
    /// ([`capsule_misses_disc`]), and before
    /// the exact test each triangle must pass two cheap necessary conditions on the swept
    /// capsule (the segment truncated at the best time, grown by the radius): it reaches
    /// the triangle's bounding sphere, and it reaches the triangle's disc
    /// ([`capsule_misses_disc`]). Both only reject triangles the exact test would reject,
    /// so the answer is unchanged.
    fn sweep_sphere_from(
        &self,
        roots: &[u32],
        origin: DVec3,
        displacement: DVec3,
        radius: f64,
        seeds: &[u32],
    ) -> Option<SweepHit> {
        let len = displacement.length();
        if len.is_nan() || len <= 0.0 || !origin.is_finite() || !displacement.is_finite() {
            return None;
        }
        let inv_d = displacement.recip();
        let dd = len * len;
        let mut best_t = 1.0f64;
        let mut best_tri = u32::MAX;
        for &tri in seeds {
            if ablated(ABLATE_SEEDS) {
                break;
            }
            if tri as usize >= self.tris.len() {
                continue;
            }
            let t = &self.tris[tri as usize];
            count_exact_sweep();
            if let Some(th) = sweep_sphere_triangle(origin, displacement, radius, &t.v, t.n, best_t)
                && (th < best_t || best_tri == u32::MAX || (th == best_t && tri < best_tri))
            {
                best_t = th;
                best_tri = tri;
            }
        }
        // Culls are inflated like the node bounds: they must never reject what the exact
        // test, with its own rounding, would accept.
        let slack = |x: f64| x * (1.0 + INFLATE_REL) + INFLATE_ABS;
        let mut stack = [0u32; STACK];
        stack[..roots.len()].copy_from_slice(roots);
        let mut sp = roots.len();
        while sp > 0 {
            sp -= 1;
            let ni = stack[sp];
            count_work(0);
            // Two necessary conditions, each cheap: the node is within reach of the
            // (truncated) segment's midpoint, and its grown box is entered before the best
            // hit so far.
            let half = 0.5 * len * best_t;
            let mid = origin + displacement * (0.5 * best_t);
            let reach = radius + half;
            let reach2 = reach * reach;
            if self.node_dist2(ni, mid, reach2) > reach2 * (1.0 + INFLATE_REL) {
                continue;
            }
            if self.nodes[ni as usize].ray_enter(origin, inv_d, radius) > best_t {
                continue;
            }
            // A surface patch's cylinder is a thick disc: the capsule must reach it too.
            let cyl = &self.cyls[ni as usize];
            if !ablated(ABLATE_NODE_DISC)
                && cyl.rho.is_finite()
                && capsule_misses_disc(
                    origin,
                    displacement,
                    best_t,
                    &[cyl.c.x, cyl.c.y, cyl.c.z, cyl.rho],
                    cyl.n,
                    radius,
                    cyl.tau,
                )
            {
                continue;
            }
            let node = &self.nodes[ni as usize];
            if node.count > 0 {
                for (tri, t, sph) in self.leaf(node) {
                    count_work(1);
                    if sphere_beyond(sph, mid, reach)
                        || self.disc_dist2(t, sph, mid) > reach2 * (1.0 + INFLATE_REL)
                    {
                        continue;
                    }
                    // The capsule misses the bounding sphere: the centre's closest approach
                    // to the sphere's centre along the truncated segment is beyond r + ρ.
                    let w = DVec3::new(sph[0], sph[1], sph[2]) - origin;
                    let u = (w.dot(displacement) / dd).max(0.0).min(best_t);
                    let lim = slack(radius + sph[3] + self.disc_tau);
                    if !ablated(ABLATE_CAPSULE_SPHERE)
                        && (w - displacement * u).length_squared() > lim * lim
                    {
                        continue;
                    }
                    if !ablated(ABLATE_DISC)
                        && capsule_misses_disc(
                            origin,
                            displacement,
                            best_t,
                            sph,
                            t.n,
                            radius,
                            self.disc_tau,
                        )
                    {
                        continue;
                    }
                    count_exact_sweep();
                    if let Some(th) =
                        sweep_sphere_triangle(origin, displacement, radius, &t.v, t.n, best_t)
                        // Equal times go to the lowest index, so the answer does not depend
                        // on the traversal order (root, neighbourhood or seeds).
                        && (th < best_t || best_tri == u32::MAX || (th == best_t && tri < best_tri))
                    {
                        best_t = th;
                        best_tri = tri;
                    }
                }
            } else {
                stack[sp] = node.first;
                stack[sp + 1] = node.first + 1;
                sp += 2;
            }
        }
        (best_tri != u32::MAX).then_some(SweepHit {
            t: best_t,
            triangle: best_tri,
        })
    }
}

#[cfg(test)]
thread_local! {
    /// Exact sphere–triangle sweep tests run on this thread (test builds only: the
    /// real-time path carries no counter).
    static EXACT_SWEEPS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
    /// Other work counters (test builds only): sweep nodes popped, sweep leaf triangles
    /// looked at, closest-point nodes popped, exact closest-point triangle tests.
    static WORK: std::cell::Cell<[u64; 4]> = const { std::cell::Cell::new([0; 4]) };
}

/// Exact sweep tests run on this thread so far (test builds only).
#[cfg(test)]
pub(crate) fn exact_sweep_tests() -> u64 {
    EXACT_SWEEPS.with(std::cell::Cell::get)
}

/// The [`WORK`] counters so far (test builds only).
#[cfg(test)]
pub(crate) fn work_counters() -> [u64; 4] {
    WORK.with(std::cell::Cell::get)
}

#[inline(always)]
fn count_work(_k: usize) {
    #[cfg(test)]
    WORK.with(|c| {
        let mut w = c.get();
        w[_k] += 1;
        c.set(w);
    });
}

// Test builds only: turn parts of the sweep off (bits below) to measure what each one
// saves; the answer must not change with any of them off.
#[cfg(test)]
thread_local! {
    static ABLATE: std::cell::Cell<u32> = const { std::cell::Cell::new(0) };
}
#[cfg(test)]
pub(crate) const ABLATE_SEEDS: u32 = 1;
#[cfg(test)]
pub(crate) const ABLATE_CAPSULE_SPHERE: u32 = 4;
#[cfg(test)]
pub(crate) const ABLATE_DISC: u32 = 8;
#[cfg(test)]
pub(crate) const ABLATE_NODE_DISC: u32 = 16;
#[cfg(not(test))]
const ABLATE_SEEDS: u32 = 0;
#[cfg(not(test))]
const ABLATE_CAPSULE_SPHERE: u32 = 0;
#[cfg(not(test))]
const ABLATE_DISC: u32 = 0;
#[cfg(not(test))]
const ABLATE_NODE_DISC: u32 = 0;

#[cfg(test)]
pub(crate) fn set_ablated(bits: u32) {
    ABLATE.with(|a| a.set(bits));
}

#[cfg(test)]
#[inline(always)]
fn ablated(bit: u32) -> bool {
    ABLATE.with(|a| a.get() & bit != 0)
}

#[cfg(not(test))]
#[inline(always)]
const fn ablated(_bit: u32) -> bool {
    false
}

#[inline(always)]
fn count_exact_sweep() {
    #[cfg(test)]
    EXACT_SWEEPS.with(|c| c.set(c.get() + 1));
}

/// Whether a sphere of radius `r` moving from `o` to `o + d·t_max` certainly never touches
/// what lies inside the disc `s` (centre, radius ρ; plane normal `n`) thickened by `tau`
/// on either side: a triangle's in-plane disc, or a surface patch's cylinder ([`Cyl`]).
///
/// Why: in a groove the pad slides a hair above the planes of hundreds of neighbouring
/// triangles, and a sphere bound around the capsule lets them all through, while the pad can
/// only touch a triangle where its centre is within r of the plane, and there only within
/// ρ + √(r² − h²) laterally of the disc centre (h its height above the plane). So: clip the
/// segment to the slab |height| ≤ r + τ, take the smallest height h on that piece and the
/// closest lateral approach to the centre on it; the triangle is out of reach if that
/// approach exceeds ρ + √(r² − (h − τ)₊²). Every quantity is a bound taken the safe way, and
/// the comparisons are inflated like the node bounds, so nothing the exact test would
/// accept is rejected.
#[inline(always)]
fn capsule_misses_disc(
    o: DVec3,
    d: DVec3,
    t_max: f64,
    s: &[f64; 4],
    n: DVec3,
    r: f64,
    tau: f64,
) -> bool {
    let c = DVec3::new(s[0], s[1], s[2]);
    let w0 = o - c;
    let s0 = w0.dot(n);
    let dn = d.dot(n);
    let half = r * (1.0 + INFLATE_REL) + INFLATE_ABS + tau;
    // The piece [ta, tb] of [0, t_max] where the height is within ±half.
    let (ta, tb) = if dn.abs() > 1e-300 {
        let (a, b) = ((-half - s0) / dn, (half - s0) / dn);
        let (a, b) = if a < b { (a, b) } else { (b, a) };
        (a.max(0.0), b.min(t_max))
    } else if s0.abs() <= half {
        (0.0, t_max)
    } else {
        return true;
    };
    // NaN-safe: only a clearly empty piece rejects.
    if ta > tb {
        return true;
    }
    let (sa, sb) = (s0 + dn * ta, s0 + dn * tb);
    let h = if (sa <= 0.0) != (sb <= 0.0) {
        0.0
    } else {
        sa.abs().min(sb.abs())
    };
    let h = (h - tau).max(0.0);
    // Lateral offset from the centre, linear in t: v(t) = v0 + e·t.
    let v0 = w0 - n * s0;
    let e = d - n * dn;
    let ee = e.length_squared();
    let u = if ee > 0.0 {
        (-(v0.dot(e)) / ee).max(ta).min(tb)
    } else {
        ta
    };
    let lateral2 = (v0 + e * u).length_squared();
    let allow = s[3] + (r * r - h * h).max(0.0).sqrt();
    let allow = allow * (1.0 + INFLATE_REL) + INFLATE_ABS;
    lateral2 > allow * allow
}

/// Whether the triangle inside bounding sphere `s` is certainly farther than `d` from `p`.
#[inline(always)]
fn sphere_beyond(s: &[f64; 4], p: DVec3, d: f64) -> bool {
    let (dx, dy, dz) = (p.x - s[0], p.y - s[1], p.z - s[2]);
    let lim = d + s[3];
    dx * dx + dy * dy + dz * dz > lim * lim
}

fn round_down(v: DVec3) -> [f32; 3] {
    v.to_array().map(|x| {
        let f = x as f32;
        if f as f64 > x { f.next_down() } else { f }
    })
}

fn round_up(v: DVec3) -> [f32; 3] {
    v.to_array().map(|x| {
        let f = x as f32;
        if (f as f64) < x { f.next_up() } else { f }
    })
}

/// Angle-weighted vertex normals and edge normals (sum of the two face normals), in leaf
/// order. On a closed manifold mesh these make `sign((p − q)·n)` an exact inside test.
///
/// Vertex normals are accumulated per *fan* (the triangles around a vertex connected through
/// shared edges), not per vertex index: real assets often weld two closed shells at a point
/// (a pawn's base ring and body), and summing both shells' normals there would make the
/// sign test misreport points outside as inside.
fn pseudo_normals(mesh: &TriMesh, original: &[u32]) -> Vec<TriNormals> {
    let nt = mesh.triangles.len();
    let face_n: Vec<DVec3> = (0..nt)
        .map(|t| {
            let [a, b, c] = mesh.triangle(t);
            (b - a).cross(c - a).normalize()
        })
        .collect();
    let to_f32 = |v: DVec3, fallback: DVec3| -> [f32; 3] {
        v.try_normalize().unwrap_or(fallback).as_vec3().to_array()
    };
    // Written in leaf order directly, so no second full-size array is needed.
    let mut leaf_of = vec![0u32; nt];
    for (leaf, &t) in original.iter().enumerate() {
        leaf_of[t as usize] = leaf as u32;
    }
    let mut out = vec![
        TriNormals {
            edge: [[0.0; 3]; 3],
            vertex: [[0.0; 3]; 3],
        };
        nt
    ];
    // Corner and edge slots are 3·t + k; edge slot 3·t + k joins corners k and k+1.
    let edges = EdgeGroups::new(&mesh.triangles, mesh.vertices.len());
    let mut fans = UnionFind::new(3 * nt);
    for group in edges.iter() {
        let sum: DVec3 = group.iter().map(|&slot| face_n[slot as usize / 3]).sum();
        let s0 = group[0] as usize;
        let a = mesh.triangles[s0 / 3][s0 % 3];
        let (a0, b0) = (s0, 3 * (s0 / 3) + (s0 % 3 + 1) % 3);
        for &slot in group {
            let slot = slot as usize;
            let t = slot / 3;
            out[leaf_of[t] as usize].edge[slot % 3] = to_f32(sum, face_n[t]);
            let (c0, c1) = (slot, 3 * t + (slot % 3 + 1) % 3);
            let (ca, cb) = if mesh.triangles[t][slot % 3] == a {
                (c0, c1)
            } else {
                (c1, c0)
            };
            fans.union(a0, ca);
            fans.union(b0, cb);
        }
    }
    // Angle-weighted sums per fan root, then each corner takes its fan's normal.
    let mut fan_n = vec![[0.0f64; 3]; 3 * nt];
    for (t, n) in face_n.iter().enumerate() {
        let p = mesh.triangle(t);
        for k in 0..3 {
            let e1 = (p[(k + 1) % 3] - p[k]).normalize();
            let e2 = (p[(k + 2) % 3] - p[k]).normalize();
            let w = *n * e1.dot(e2).clamp(-1.0, 1.0).acos();
            let root = fans.find(3 * t + k);
            let acc = &mut fan_n[root];
            acc[0] += w.x;
            acc[1] += w.y;
            acc[2] += w.z;
        }
    }
    for (t, n) in face_n.iter().enumerate() {
        for k in 0..3 {
            let root = fans.find(3 * t + k);
            out[leaf_of[t] as usize].vertex[k] = to_f32(DVec3::from(fan_n[root]), *n);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    /// A random triangle soup: BVH answers must equal brute force over all triangles.
    /// The earliest time of impact of a sphere swept along `d` over every triangle, tested
    /// one by one: what the BVH's sweeps must equal.
    fn brute_sweep(mesh: &TriMesh, o: DVec3, d: DVec3, r: f64) -> f64 {
        (0..mesh.triangles.len())
            .filter_map(|t| {
                let v = mesh.triangle(t);
                let n = (v[1] - v[0]).cross(v[2] - v[0]).normalize();
                sweep_sphere_triangle(o, d, r, &v, n, 1.0)
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn soup(seed: u64, n: usize) -> TriMesh {
        let mut s = seed | 1;
        let mut rnd = move || {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            (s >> 11) as f64 / (1u64 << 53) as f64
        };
        let mut v = Vec::new();
        let mut t = Vec::new();
        for i in 0..n {
            let c = DVec3::new(rnd(), rnd(), rnd()) * 0.1;
            for _ in 0..3 {
                v.push(c + DVec3::new(rnd() - 0.5, rnd() - 0.5, rnd() - 0.5) * 0.02);
            }
            t.push([3 * i as u32, 3 * i as u32 + 1, 3 * i as u32 + 2]);
        }
        TriMesh::new(v, t, "soup").unwrap()
    }

    /// Two cubes welded at one corner vertex (a non-manifold vertex, as in assets whose
    /// shells touch): points just outside near that vertex must still test as outside.
    #[test]
    fn welded_shells_keep_inside_outside_exact_at_the_shared_vertex() {
        let cube = |o: DVec3| -> (Vec<DVec3>, Vec<[u32; 3]>) {
            let v = (0..8)
                .map(|i| {
                    o + DVec3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64)
                })
                .collect();
            let t = vec![
                [0, 2, 3],
                [0, 3, 1],
                [4, 5, 7],
                [4, 7, 6],
                [0, 1, 5],
                [0, 5, 4],
                [2, 6, 7],
                [2, 7, 3],
                [0, 4, 6],
                [0, 6, 2],
                [1, 3, 7],
                [1, 7, 5],
            ];
            (v, t)
        };
        let (mut v, mut t) = cube(DVec3::ZERO);
        let (v2, t2) = cube(DVec3::ONE);
        // Vertex 7 of the first cube (1,1,1) is vertex 0 of the second: weld it.
        v.extend(v2[1..].iter().copied());
        t.extend(
            t2.iter()
                .map(|tri| tri.map(|i| if i == 0 { 7 } else { i + 7 })),
        );
        let bvh = MeshBvh::build(TriMesh::new(v, t, "welded").unwrap()).unwrap();
        for p in [
            DVec3::new(1.05, 0.95, 1.0),
            DVec3::new(1.1, 1.1, 0.9),
            DVec3::new(0.9, 1.1, 1.1),
        ] {
            assert!(!bvh.contains(p), "{p:?} reported inside");
        }
        assert!(bvh.contains(DVec3::splat(0.95)));
        assert!(bvh.contains(DVec3::splat(1.05)));
    }

    #[test]
    fn a_neighbourhood_covers_only_its_own_tree_and_ball() {
        let a = MeshBvh::build(soup(3, 200)).unwrap();
        let b = MeshBvh::build(soup(3, 200)).unwrap();
        let c = DVec3::splat(0.05);
        let hood = a.neighbourhood(c, 0.02).unwrap();
        assert!(hood.covers(&a, c, 0.02));
        assert!(hood.covers(&a.clone(), c + DVec3::X * 0.01, 0.0099));
        assert!(!hood.covers(&a, c + DVec3::X * 0.01, 0.0101));
        // Same triangles, different build: node indices need not mean the same thing.
        assert!(!hood.covers(&b, c, 0.001));
        assert!(a.neighbourhood(DVec3::NAN, 0.01).is_none());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn closest_point_equals_brute_force(seed in 1u64..u64::MAX, x in -0.05..0.15f64, y in -0.05..0.15f64, z in -0.05..0.15f64) {
            let mesh = soup(seed, 300);
            let bvh = MeshBvh::build(mesh.clone()).unwrap();
            let p = DVec3::new(x, y, z);
            let brute = (0..mesh.triangles.len())
                .map(|t| { let [a, b, c] = mesh.triangle(t); (p - closest_point_on_triangle(p, a, b, c).0).length() })
                .fold(f64::INFINITY, f64::min);
            let got = bvh.closest_point(p, f64::INFINITY, None).unwrap();
            prop_assert!((got.distance - brute).abs() < 1e-15, "{} vs {}", got.distance, brute);
            // A hint never changes the answer, and a bound below the answer finds nothing.
            let hinted = bvh.closest_point(p, f64::INFINITY, Some(7)).unwrap();
            prop_assert!((hinted.distance - brute).abs() < 1e-15);
            prop_assert!(bvh.closest_point(p, brute * 0.999, None).is_none());
        }

        #[test]
        fn sweep_equals_brute_force(seed in 1u64..u64::MAX, o in prop::array::uniform3(-0.05..0.15f64), d in prop::array::uniform3(-0.2..0.2f64), r in 0.001..0.01f64) {
            let mesh = soup(seed, 200);
            let bvh = MeshBvh::build(mesh.clone()).unwrap();
            let (o, d) = (DVec3::from_array(o), DVec3::from_array(d));
            let brute = brute_sweep(&mesh, o, d, r);
            let got = bvh.sweep_sphere(o, d, r).map_or(f64::INFINITY, |h| h.t);
            prop_assert!(got == brute || (got - brute).abs() < 1e-12, "{got} vs {brute}");
        }

        #[test]
        fn neighbourhood_queries_equal_root_queries(
            seed in 1u64..u64::MAX,
            c in prop::array::uniform3(-0.02..0.12f64),
            radius in 0.005..0.04f64,
            off in prop::array::uniform3(-1.0..1.0f64),
            frac in 0.0..1.0f64,
            d in prop::array::uniform3(-1.0..1.0f64),
            r in 0.001..0.008f64,
        ) {
            let bvh = MeshBvh::build(soup(seed, 400)).unwrap();
            let c = DVec3::from_array(c);
            let Some(hood) = bvh.neighbourhood(c, radius) else {
                return Ok(());
            };
            prop_assert!(hood.len() <= NEIGHBOURHOOD_NODES);
            // A query point and reach that the neighbourhood covers.
            let off = DVec3::from_array(off).clamp_length_max(1.0) * (radius * frac);
            let p = c + off;
            let reach = radius - off.length();
            prop_assert!(hood.covers(&bvh, p, reach * (1.0 - 1e-12)));
            let reach = reach * (1.0 - 1e-12);
            let near = bvh.closest_point_near(Some(&hood), p, reach, None);
            let root = bvh.closest_point(p, reach, None);
            prop_assert_eq!(near.map(|c| (c.triangle, c.distance)), root.map(|c| (c.triangle, c.distance)));
            // A sweep whose volume the ball holds.
            let sweep_len = (reach - r).max(0.0);
            let d = DVec3::from_array(d).clamp_length_max(1.0) * sweep_len;
            let near = bvh.sweep_sphere_near(Some(&hood), p, d, r, &[]);
            let root = bvh.sweep_sphere(p, d, r);
            prop_assert_eq!(near, root);
        }

        /// Seeds (recently touched triangles, some out of range) and every part of the
        /// sweep turned off in turn leave the answer equal to brute force.
        #[test]
        fn seeded_sweeps_equal_brute_force(seed in 1u64..u64::MAX, o in prop::array::uniform3(-0.05..0.15f64), d in prop::array::uniform3(-0.2..0.2f64), r in 0.001..0.01f64, seeds in prop::collection::vec(0u32..260, 0..6), bits in 0u32..32) {
            let mesh = soup(seed, 200);
            let bvh = MeshBvh::build(mesh.clone()).unwrap();
            let (o, d) = (DVec3::from_array(o), DVec3::from_array(d));
            let brute = brute_sweep(&mesh, o, d, r);
            set_ablated(bits);
            let seeded = bvh.sweep_sphere_near(None, o, d, r, &seeds);
            set_ablated(0);
            let plain = bvh.sweep_sphere(o, d, r);
            prop_assert_eq!(seeded, plain);
            let got = seeded.map_or(f64::INFINITY, |h| h.t);
            prop_assert!(got == brute || (got - brute).abs() < 1e-12, "{got} vs {brute}");
        }

        #[test]
        fn sphere_overlap_equals_brute_force(seed in 1u64..u64::MAX, c in prop::array::uniform3(-0.02..0.12f64), r in 0.001..0.03f64) {
            let mesh = soup(seed, 200);
            let bvh = MeshBvh::build(mesh.clone()).unwrap();
            let c = DVec3::from_array(c);
            let brute = (0..mesh.triangles.len())
                .filter(|&t| { let [a, b, cc] = mesh.triangle(t); (c - closest_point_on_triangle(c, a, b, cc).0).length() <= r })
                .count();
            let mut seen = 0;
            let n = bvh.sphere_overlap(c, r, |_, q| { assert!(q.distance <= r); seen += 1; });
            prop_assert_eq!(n, brute);
            prop_assert_eq!(seen, brute);
        }
    }
}
