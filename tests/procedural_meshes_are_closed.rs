//! Every procedural shape, at several resolutions, must be a closed, manifold,
//! outward-wound genus-0 surface with the volume the geometry predicts.

use glam::DVec3;
use graspxr::geom::TriMesh;
use graspxr::geom::shapes::{self, HOURGLASS_VOLUME};
use std::collections::HashSet;
use std::f64::consts::PI;

/// Asserts closure, manifoldness and V − E + F = 2, and returns the signed volume.
fn assert_closed_sphere_like(m: &TriMesh) -> f64 {
    assert_eq!(m.boundary_edges, 0, "{}: boundary edges", m.source_name);
    assert_eq!(
        m.nonmanifold_edges, 0,
        "{}: non-manifold edges",
        m.source_name
    );
    let mut edges = HashSet::with_capacity(m.triangles.len() * 3 / 2);
    let mut directed = HashSet::with_capacity(m.triangles.len() * 3);
    for t in &m.triangles {
        for k in 0..3 {
            let (a, b) = (t[k], t[(k + 1) % 3]);
            edges.insert((a.min(b), a.max(b)));
            // Consistent orientation: each directed edge appears once.
            assert!(
                directed.insert((a, b)),
                "{}: edge {a}->{b} used twice in the same direction",
                m.source_name
            );
        }
    }
    let euler = m.vertices.len() as i64 - edges.len() as i64 + m.triangles.len() as i64;
    assert_eq!(euler, 2, "{}: Euler characteristic", m.source_name);
    let used: HashSet<u32> = m.triangles.iter().flatten().copied().collect();
    assert_eq!(
        used.len(),
        m.vertices.len(),
        "{}: unused vertices",
        m.source_name
    );
    let v = m.signed_volume();
    assert!(
        v > 0.0,
        "{}: volume {v} not positive (inward winding?)",
        m.source_name
    );
    v
}

/// `k = s/2 · sin(2π/s)`: area of a regular s-gon inscribed in the unit circle.
fn polygon_factor(s: u32) -> f64 {
    let s = f64::from(s);
    s / 2.0 * (2.0 * PI / s).sin()
}

const R: f64 = 0.04;

#[test]
fn icosphere_is_closed_on_the_sphere_with_documented_counts() {
    let sphere = 4.0 / 3.0 * PI * R.powi(3);
    for (f, tris) in [
        (1u32, 20usize),
        (2, 80),
        (7, 980),
        (22, 9680),
        (71, 100_820),
    ] {
        let m = shapes::icosphere(R, f).unwrap();
        assert_eq!(m.triangles.len(), tris);
        assert_eq!(m.vertices.len(), tris / 2 + 2);
        assert_eq!(m.source_name, format!("procedural:icosphere(r=0.04,f={f})"));
        let worst = m
            .vertices
            .iter()
            .map(|v| (v.length() - R).abs())
            .fold(0.0, f64::max);
        assert!(worst < 1e-12, "f={f}: vertex off the sphere by {worst}");
        let v = assert_closed_sphere_like(&m);
        // An inscribed polyhedron loses volume ~ 9ρ²/8r² ≈ 0.544/f² for equal triangles
        // (measured 0.39/f² at f=1 → 0.555/f² at f=71).
        let deficit = (sphere - v) / sphere * f64::from(f * f);
        assert!(
            (0.35..0.6).contains(&deficit),
            "f={f}: deficit·f² = {deficit}"
        );
    }
}

#[test]
fn icosphere_with_a_million_triangles() {
    let t = std::time::Instant::now();
    let m = shapes::icosphere(R, 224).unwrap();
    let elapsed = t.elapsed();
    println!(
        "icosphere f=224: {} triangles in {elapsed:?} (incl. validation)",
        m.triangles.len()
    );
    assert_eq!(m.triangles.len(), 1_003_520);
    assert_eq!(m.vertices.len(), 501_762);
    assert!(m.is_closed());
    assert!(m.vertices.iter().all(|v| (v.length() - R).abs() < 1e-12));
    let deficit = (4.0 / 3.0 * PI * R.powi(3) - m.signed_volume()) / (4.0 / 3.0 * PI * R.powi(3));
    assert!((deficit * 224.0 * 224.0 - 0.555).abs() < 0.01, "{deficit}");
    let m = shapes::icosphere_with_triangles(R, 1_000_000).unwrap();
    assert_eq!(m.triangles.len(), 1_003_520);
}

#[test]
fn box_is_closed_with_exact_volume() {
    let h = DVec3::new(0.05, 0.02, 0.03);
    for n in [1u32, 3, 10, 40] {
        let m = shapes::boxed(h, n).unwrap();
        assert_eq!(m.triangles.len(), 12 * (n * n) as usize);
        let v = assert_closed_sphere_like(&m);
        let exact = 8.0 * h.x * h.y * h.z;
        assert!((v - exact).abs() <= 1e-12 * exact, "n={n}: {v} vs {exact}");
    }
}

#[test]
fn cylinder_is_closed_with_polygonal_prism_volume() {
    let (r, hh) = (0.03, 0.05);
    for (s, rings) in [(3u32, 1u32), (8, 2), (32, 5), (128, 20)] {
        let m = shapes::cylinder(r, hh, s, rings).unwrap();
        assert_eq!(m.triangles.len(), (2 * s * (3 * rings - 1)) as usize);
        let v = assert_closed_sphere_like(&m);
        let prism = polygon_factor(s) * r * r * 2.0 * hh;
        assert!((v - prism).abs() < 1e-12 * prism, "s={s}: {v} vs {prism}");
        let smooth = PI * r * r * 2.0 * hh;
        let rel = (smooth - v) / smooth;
        assert!(
            rel > 0.0 && rel < (2.0 * PI / f64::from(s)).powi(2) / 6.0,
            "s={s}: {rel}"
        );
        let (lo, hi) = m.bounds();
        assert_eq!((lo.y, hi.y, hi.x), (-hh, hh, r));
    }
}

#[test]
fn capsule_is_closed_and_near_analytic_volume() {
    let (r, hh) = (0.02, 0.03);
    for (half, s, rings) in [(hh, 8u32, 2u32), (hh, 32, 8), (hh, 64, 16), (0.0, 48, 12)] {
        let m = shapes::capsule(r, half, s, rings).unwrap();
        let v = assert_closed_sphere_like(&m);
        let exact = PI * r * r * 2.0 * half + 4.0 / 3.0 * PI * r.powi(3);
        // The mesh is inscribed, and every facet's plane is at least r·cos(π/s)·cos(π/4n)
        // from the axis segment, so it contains the capsule shrunk by that factor.
        let shrink = (PI / f64::from(s)).cos() * (PI / 4.0 / f64::from(rings)).cos();
        let bound = 1.0 - shrink.powi(3);
        let rel = (exact - v) / exact;
        assert!(
            rel > 0.0 && rel < bound,
            "s={s} rings={rings}: {rel} vs {bound}"
        );
        let (lo, hi) = m.bounds();
        assert_eq!((lo.y, hi.y), (-half - r, half + r));
    }
}

#[test]
fn hourglass_is_closed_with_the_papers_volume() {
    for (s, points) in [(16u32, 12usize), (64, 50), (256, 200)] {
        let m = shapes::hourglass(s, points).unwrap();
        assert_eq!(m.triangles.len(), 2 * s as usize * (points - 2));
        let v = assert_closed_sphere_like(&m);
        let profile = shapes::hourglass_profile(points).unwrap();
        let lathe = shapes::lathe_volume(&profile, s);
        assert!(
            (v - lathe).abs() < 1e-12 * lathe,
            "mesh {v} vs frustum sum {lathe}"
        );
        // Undo the s-gon factor; what is left is the profile's chord error. Chords of a
        // convex r(y) lie outside it (over-estimate), by about r''Δ²/12 in radius.
        let revolved = lathe / polygon_factor(s) * PI;
        let rel = (revolved - HOURGLASS_VOLUME) / HOURGLASS_VOLUME;
        let step = profile
            .windows(2)
            .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
            .fold(0.0, f64::max);
        let r2 = 2.0 * 0.02 / 0.05f64.powi(2);
        let bound = r2 * step * step / (6.0 * 0.02);
        assert!(
            rel > 0.0 && rel < bound,
            "s={s} points={points}: {rel} vs {bound}"
        );
        let (lo, hi) = m.bounds();
        assert_eq!((lo.y, hi.y, hi.x), (-0.05, 0.05, 0.04));
    }
    assert!((HOURGLASS_VOLUME - 2.345_722e-4).abs() < 1e-9);
    let m = shapes::hourglass_with_triangles(100_000).unwrap();
    assert!(m.is_closed());
    assert!(
        (m.triangles.len() as f64 / 100_000.0 - 1.0).abs() < 0.02,
        "{}",
        m.triangles.len()
    );
}

#[test]
fn pawn_is_closed_about_5cm_and_converges() {
    let mut volumes = Vec::new();
    for (s, points) in [(12u32, 16usize), (48, 60), (128, 200), (256, 400)] {
        let m = shapes::pawn(s, points).unwrap();
        assert_eq!(m.triangles.len(), 2 * s as usize * (points - 2));
        let v = assert_closed_sphere_like(&m);
        let lathe = shapes::lathe_volume(&shapes::pawn_profile(points).unwrap(), s);
        assert!((v - lathe).abs() < 1e-12 * lathe);
        let (lo, hi) = m.bounds();
        assert_eq!((lo.y, hi.y), (0.0, 0.05));
        assert!((0.012..0.0127).contains(&hi.x), "{}", hi.x);
        volumes.push(v / polygon_factor(s) * PI);
    }
    // ≈ 9.0 cm³; successive refinements agree to better than 0.5 %.
    let last = volumes[volumes.len() - 1];
    assert!((8.9e-6..9.1e-6).contains(&last), "{last}");
    assert!(((volumes[2] - last) / last).abs() < 5e-3, "{volumes:?}");
}

#[test]
fn lathe_accepts_any_resampled_profile() {
    let raw = [
        (0.0, 0.0),
        (0.01, 0.0),
        (0.02, 0.01),
        (0.005, 0.03),
        (0.0, 0.03),
    ];
    for points in [3usize, 5, 17, 100] {
        let p = shapes::resample_profile(&raw, points).unwrap();
        assert_eq!(p.len(), points);
        let m = shapes::lathe(&p, 24).unwrap();
        assert_eq!(m.triangles.len(), 2 * 24 * (points - 2));
        assert_closed_sphere_like(&m);
    }
}
