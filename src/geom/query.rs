//! Exact point/sphere–triangle primitives in f64, the leaves of the BVH queries.
//!
//! The proxy's promise (the sphere never enters the mesh by more than 1e-6 m, fast motion
//! included) rests on these being exact, not sampled: the closest point returns the feature it
//! lies on so a pseudo-normal can decide inside/outside, and the sweep solves for the first
//! time the moving sphere touches the triangle's Minkowski sum with a ball (face slab, edge
//! cylinders, vertex spheres), which is convex and therefore entered exactly once.

use glam::DVec3;

/// Which part of a triangle a closest point lies on. Edge `k` joins vertex `k` and `k+1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Feature {
    Vertex(u8),
    Edge(u8),
    Face,
}

/// Closest point on triangle `abc` to `p` (Ericson, *Real-Time Collision Detection* §5.1.5),
/// with the feature it lies on.
#[inline]
pub fn closest_point_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> (DVec3, Feature) {
    let ab = b - a;
    let ac = c - a;
    let ap = p - a;
    let d1 = ab.dot(ap);
    let d2 = ac.dot(ap);
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = p - b;
    let d3 = ab.dot(bp);
    let d4 = ac.dot(bp);
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (a + ab * v, Feature::Edge(0));
    }
    let cp = p - c;
    let d5 = ab.dot(cp);
    let d6 = ac.dot(cp);
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (a + ac * w, Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (b + (c - b) * w, Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    let v = vb * denom;
    let w = vc * denom;
    (a + ab * v + ac * w, Feature::Face)
}

/// First parameter `t ∈ [0, t_max]` at which a sphere of radius `r` moving from `o` along
/// `d` (position `o + t·d`) touches triangle `abc` with unit normal `n`, while approaching it.
///
/// A sphere that already overlaps the triangle at `t = 0` reports `Some(0)` only when the
/// motion brings it closer: a proxy resting exactly on the surface may slide along it or
/// leave it, but never push further in.
pub fn sweep_sphere_triangle(
    o: DVec3,
    d: DVec3,
    r: f64,
    tri: &[DVec3; 3],
    n: DVec3,
    t_max: f64,
) -> Option<f64> {
    let [a, b, c] = *tri;
    let (cp, _) = closest_point_on_triangle(o, a, b, c);
    let sep = o - cp;
    let dist2 = sep.length_squared();
    if dist2 < r * r {
        return (d.dot(sep) < 0.0).then_some(0.0);
    }
    let nn = d.length_squared();
    if nn == 0.0 {
        return None;
    }
    // The centre travels at most |d|·t_max: a triangle farther than that plus r is out of
    // reach. This cheap test rejects most candidates a loose BVH box lets through.
    let reach = r + nn.sqrt() * t_max;
    if dist2 > reach * reach {
        return None;
    }

    // Face slab: the offset plane on the origin's side, if the motion approaches it.
    let s0 = (o - a).dot(n);
    let dn = d.dot(n);
    let side = if s0 >= 0.0 { 1.0 } else { -1.0 };
    if dn * side < 0.0 {
        let t = (side * r - s0) / dn;
        if (0.0..=t_max).contains(&t) {
            let q = o + d * t - n * (side * r);
            if point_in_triangle(q, a, b, c, n) {
                // The Minkowski sum is convex: a face crossing while approaching is the entry.
                return Some(t);
            }
        }
    }

    let mut best = f64::INFINITY;
    for (p0, p1) in [(a, b), (b, c), (c, a)] {
        if let Some(t) = ray_cylinder(o, d, p0, p1, r) {
            best = best.min(t);
        }
    }
    for v in [a, b, c] {
        if let Some(t) = ray_sphere(o, d, nn, v, r) {
            best = best.min(t);
        }
    }
    (best <= t_max).then_some(best)
}

#[inline]
fn point_in_triangle(q: DVec3, a: DVec3, b: DVec3, c: DVec3, n: DVec3) -> bool {
    (b - a).cross(q - a).dot(n) >= 0.0
        && (c - b).cross(q - b).dot(n) >= 0.0
        && (a - c).cross(q - c).dot(n) >= 0.0
}

/// Entry of the ray `o + t·d` into the finite cylinder of radius `r` around segment p0–p1
/// (Ericson §5.3.7 without end caps: the vertex spheres cover those).
#[inline]
fn ray_cylinder(o: DVec3, d: DVec3, p0: DVec3, p1: DVec3, r: f64) -> Option<f64> {
    let e = p1 - p0;
    let m = o - p0;
    let dd = e.dot(e);
    let md = m.dot(e);
    let nd = d.dot(e);
    let nn = d.dot(d);
    let mn = m.dot(d);
    let a = dd * nn - nd * nd;
    let k = m.dot(m) - r * r;
    let c = dd * k - md * md;
    if a <= 1e-30 * dd * nn || c <= 0.0 {
        // Parallel to the edge, or starting inside the infinite cylinder: the vertex
        // spheres and the face slab decide.
        return None;
    }
    let b = dd * mn - nd * md;
    let disc = b * b - a * c;
    if disc < 0.0 || b >= 0.0 {
        return None;
    }
    let t = (-b - disc.sqrt()) / a;
    if t < 0.0 {
        return None;
    }
    let s = md + t * nd;
    (0.0..=dd).contains(&s).then_some(t)
}

#[inline]
fn ray_sphere(o: DVec3, d: DVec3, nn: f64, centre: DVec3, r: f64) -> Option<f64> {
    let m = o - centre;
    let b = m.dot(d);
    let c = m.dot(m) - r * r;
    if c <= 0.0 || b >= 0.0 {
        return None;
    }
    let disc = b * b - nn * c;
    if disc < 0.0 {
        return None;
    }
    Some((-b - disc.sqrt()) / nn)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> ([DVec3; 3], DVec3) {
        (
            [
                DVec3::new(0.0, 0.0, 0.0),
                DVec3::new(1.0, 0.0, 0.0),
                DVec3::new(0.0, 1.0, 0.0),
            ],
            DVec3::Z,
        )
    }

    #[test]
    fn closest_point_features() {
        let [a, b, c] = tri().0;
        let (p, f) = closest_point_on_triangle(DVec3::new(0.2, 0.2, 1.0), a, b, c);
        assert_eq!(f, Feature::Face);
        assert!((p - DVec3::new(0.2, 0.2, 0.0)).length() < 1e-15);
        let (p, f) = closest_point_on_triangle(DVec3::new(-1.0, -1.0, 0.3), a, b, c);
        assert_eq!((p, f), (a, Feature::Vertex(0)));
        let (p, f) = closest_point_on_triangle(DVec3::new(0.5, -2.0, 0.0), a, b, c);
        assert_eq!(f, Feature::Edge(0));
        assert!((p - DVec3::new(0.5, 0.0, 0.0)).length() < 1e-15);
        let (_, f) = closest_point_on_triangle(DVec3::new(1.0, 1.0, 0.0), a, b, c);
        assert_eq!(f, Feature::Edge(1));
    }

    #[test]
    fn sweep_hits_face_edge_and_vertex_at_exact_distance() {
        let (t3, n) = tri();
        let r = 0.1;
        // Face: straight down onto the interior.
        let t = sweep_sphere_triangle(
            DVec3::new(0.2, 0.2, 1.0),
            DVec3::new(0.0, 0.0, -2.0),
            r,
            &t3,
            n,
            1.0,
        )
        .unwrap();
        assert!((t - 0.45).abs() < 1e-14);
        // Edge: moving toward edge 0 from -y in the triangle's plane.
        let t = sweep_sphere_triangle(
            DVec3::new(0.5, -1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            r,
            &t3,
            n,
            1.0,
        )
        .unwrap();
        assert!((t - 0.9).abs() < 1e-12);
        // Vertex: moving toward vertex a along the diagonal from outside.
        let o = DVec3::new(-1.0, -1.0, 0.0);
        let d = DVec3::new(1.0, 1.0, 0.0);
        let t = sweep_sphere_triangle(o, d, r, &t3, n, 1.0).unwrap();
        let hit = o + d * t;
        assert!((hit.length() - r).abs() < 1e-12);
        // Parallel to the face just above the contact distance: no hit.
        assert!(
            sweep_sphere_triangle(
                DVec3::new(-0.5, 0.2, 0.1 + 1e-9),
                DVec3::new(2.0, 0.0, 0.0),
                r,
                &t3,
                n,
                1.0
            )
            .is_none()
        );
    }

    #[test]
    fn resting_sphere_may_leave_but_not_push_in() {
        let (t3, n) = tri();
        let o = DVec3::new(0.2, 0.2, 0.1 - 1e-12);
        assert_eq!(
            sweep_sphere_triangle(o, DVec3::new(0.0, 0.0, -0.1), 0.1, &t3, n, 1.0),
            Some(0.0)
        );
        assert_eq!(
            sweep_sphere_triangle(o, DVec3::new(0.0, 0.0, 0.1), 0.1, &t3, n, 1.0),
            None
        );
    }
}
