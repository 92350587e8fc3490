//! Surfaces of revolution about +Y, and the cylinder and capsule built on them.

use super::{ShapeError, check_positive, invalid};
use crate::geom::TriMesh;
use glam::DVec3;
use std::f64::consts::{FRAC_PI_2, TAU};

/// Rings of a lathe are regular `segments`-gons; more than this is never useful.
const MAX_SEGMENTS: u32 = 1 << 16;

/// Revolves a profile polyline of `(radius, y)` points about +Y into `segments` wedges.
///
/// The profile must start and end on the axis (`radius == 0`): those two points become
/// single pole vertices, which is what makes the surface closed without a separate cap.
/// Interior points must be off the axis (a pinch would make a non-manifold vertex ring),
/// and consecutive points must differ. Either direction (bottom→top or top→bottom) is
/// accepted; the winding is chosen from the sign of the enclosed volume so it is always
/// outward. A self-intersecting profile is not detected.
pub fn lathe(profile: &[(f64, f64)], segments: u32) -> Result<TriMesh, ShapeError> {
    let name = format!(
        "procedural:lathe(points={},segments={segments})",
        profile.len()
    );
    lathe_named("lathe", profile, segments, name)
}

/// [`lathe`] with the shape name used in messages and `source_name`.
pub(crate) fn lathe_named(
    shape: &'static str,
    profile: &[(f64, f64)],
    segments: u32,
    source_name: String,
) -> Result<TriMesh, ShapeError> {
    if !(3..=MAX_SEGMENTS).contains(&segments) {
        return Err(invalid(
            shape,
            format!("segments must be in 3..={MAX_SEGMENTS}, got {segments}"),
        ));
    }
    let profile = oriented_profile(shape, profile)?;
    let (vertices, triangles) = revolve(&profile, segments);
    Ok(TriMesh::new(vertices, triangles, source_name)?)
}

/// Checks the profile and returns it running bottom→top (positive enclosed volume).
fn oriented_profile(
    shape: &'static str,
    profile: &[(f64, f64)],
) -> Result<Vec<(f64, f64)>, ShapeError> {
    if profile.len() < 3 {
        return Err(invalid(
            shape,
            format!(
                "a profile needs at least 3 points (pole, rim, pole), got {}",
                profile.len()
            ),
        ));
    }
    if let Some((i, p)) = profile
        .iter()
        .enumerate()
        .find(|(_, p)| !(p.0.is_finite() && p.1.is_finite()))
    {
        return Err(invalid(
            shape,
            format!("profile point {i} ({}, {}) is not finite", p.0, p.1),
        ));
    }
    if let Some((i, p)) = profile.iter().enumerate().find(|(_, p)| p.0 < 0.0) {
        return Err(invalid(
            shape,
            format!("profile point {i} has negative radius {}", p.0),
        ));
    }
    let last = profile.len() - 1;
    if profile[0].0 != 0.0 || profile[last].0 != 0.0 {
        return Err(invalid(
            shape,
            "the profile must start and end on the axis (radius 0)",
        ));
    }
    if let Some(i) = (1..last).find(|&i| profile[i].0 == 0.0) {
        return Err(invalid(
            shape,
            format!(
                "interior profile point {i} lies on the axis; split the shape into two lathes instead"
            ),
        ));
    }
    if let Some(i) = (1..profile.len()).find(|&i| profile[i] == profile[i - 1]) {
        return Err(invalid(
            shape,
            format!("profile points {} and {i} coincide", i - 1),
        ));
    }
    let volume = lathe_volume(profile, 3);
    if volume == 0.0 || !volume.is_finite() {
        return Err(invalid(shape, "the profile encloses no area"));
    }
    let mut p = profile.to_vec();
    if volume < 0.0 {
        p.reverse();
    }
    Ok(p)
}

/// Exact volume of the lathe mesh (not of the smooth solid): each band between two rings
/// is a frustum of a regular `segments`-gon pyramid, `k·Δy/3·(r₀² + r₀r₁ + r₁²)` with
/// `k = segments/2 · sin(2π/segments)`. Positive when the profile runs bottom→top.
///
/// Tests compare the mesh against this to separate construction errors from the expected
/// polygonal discretisation error.
pub fn lathe_volume(profile: &[(f64, f64)], segments: u32) -> f64 {
    let s = f64::from(segments);
    let k = s / 2.0 * (TAU / s).sin();
    let sum: f64 = profile
        .windows(2)
        .map(|w| {
            let ((r0, y0), (r1, y1)) = (w[0], w[1]);
            (y1 - y0) / 3.0 * (r0 * r0 + r0 * r1 + r1 * r1)
        })
        .sum();
    k * sum
}

/// Vertices `[pole₀ | ring 1 | … | ring m−2 | pole₁]`; triangles `2·s·(m−2)`.
fn revolve(profile: &[(f64, f64)], segments: u32) -> (Vec<DVec3>, Vec<[u32; 3]>) {
    let m = profile.len();
    let s = segments as usize;
    let mut vertices = Vec::with_capacity(2 + s * (m - 2));
    vertices.push(DVec3::new(0.0, profile[0].1, 0.0));
    for &(r, y) in &profile[1..m - 1] {
        for k in 0..s {
            let theta = TAU * k as f64 / s as f64;
            vertices.push(DVec3::new(r * theta.cos(), y, r * theta.sin()));
        }
    }
    vertices.push(DVec3::new(0.0, profile[m - 1].1, 0.0));
    let top = (vertices.len() - 1) as u32;
    // Vertex of profile point `i` at angle step `k` (poles ignore k).
    let id = |i: usize, k: usize| -> u32 {
        match i {
            0 => 0,
            _ if i == m - 1 => top,
            _ => (1 + (i - 1) * s + k % s) as u32,
        }
    };
    let mut triangles = Vec::with_capacity(2 * s * (m - 2));
    for i in 0..m - 1 {
        for k in 0..s {
            // Profile direction × angular direction points outward for a bottom→top
            // profile with θ turning from +X towards +Z.
            let (a, b, c, d) = (id(i, k), id(i + 1, k), id(i + 1, k + 1), id(i, k + 1));
            if i != m - 2 {
                triangles.push([a, b, c]);
            }
            if i != 0 {
                triangles.push([a, c, d]);
            }
        }
    }
    (vertices, triangles)
}

/// Resamples a polyline to `points` points evenly spaced by arc length, keeping both ends.
///
/// Lets any profile be meshed at any resolution; corners of the input between samples are
/// cut, so resample pieces separately when a sharp corner (e.g. a flat cap's rim) matters.
pub fn resample_profile(
    profile: &[(f64, f64)],
    points: usize,
) -> Result<Vec<(f64, f64)>, ShapeError> {
    const SHAPE: &str = "resample_profile";
    if points < 2 || profile.len() < 2 {
        return Err(invalid(
            SHAPE,
            format!(
                "need at least 2 input and 2 output points, got {} and {points}",
                profile.len()
            ),
        ));
    }
    if profile
        .iter()
        .any(|p| !(p.0.is_finite() && p.1.is_finite()))
    {
        return Err(invalid(SHAPE, "profile has a non-finite point"));
    }
    let seg_len = |w: &[(f64, f64)]| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
    let cumulative: Vec<f64> = std::iter::once(0.0)
        .chain(profile.windows(2).scan(0.0, |acc, w| {
            *acc += seg_len(w);
            Some(*acc)
        }))
        .collect();
    let total = cumulative[cumulative.len() - 1];
    if !(total > 0.0 && total.is_finite()) {
        return Err(invalid(SHAPE, "profile has zero length"));
    }
    let mut out = Vec::with_capacity(points);
    let mut seg = 0;
    for n in 0..points {
        if n == points - 1 {
            out.push(profile[profile.len() - 1]);
            break;
        }
        let target = total * n as f64 / (points - 1) as f64;
        while seg + 2 < cumulative.len() && cumulative[seg + 1] < target {
            seg += 1;
        }
        let span = cumulative[seg + 1] - cumulative[seg];
        let t = if span > 0.0 {
            ((target - cumulative[seg]) / span).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (profile[seg], profile[seg + 1]);
        out.push((a.0 + (b.0 - a.0) * t, a.1 + (b.1 - a.1) * t));
    }
    // Interpolation must not push a point off the axis side or create repeats at ends.
    out[0] = profile[0];
    Ok(out)
}

/// A closed cylinder along Y, `2·segments·(3·rings − 1)` triangles.
///
/// The flat caps get `rings` concentric rings (not a single fan) so that a fingertip on a
/// cap sees triangles of the same size as on the side, at every resolution.
pub fn cylinder(
    radius: f64,
    half_height: f64,
    segments: u32,
    rings: u32,
) -> Result<TriMesh, ShapeError> {
    check_positive("cylinder", "radius", radius)?;
    check_positive("cylinder", "half_height", half_height)?;
    check_rings("cylinder", rings)?;
    let n = f64::from(rings);
    let mut profile = Vec::with_capacity(3 * rings as usize + 1);
    profile.extend((0..=rings).map(|j| (radius * f64::from(j) / n, -half_height)));
    profile.extend((1..=rings).map(|j| (radius, half_height * (2.0 * f64::from(j) / n - 1.0))));
    profile.extend((1..=rings).map(|j| (radius * f64::from(rings - j) / n, half_height)));
    let name =
        format!("procedural:cylinder(r={radius},h={half_height},s={segments},rings={rings})");
    lathe_named("cylinder", &profile, segments, name)
}

/// A capsule along Y: a cylinder of half-height `half_height` (0 gives a sphere) with
/// hemispherical ends, total height `2·(half_height + radius)`.
///
/// Each hemisphere has `rings` latitude bands; the straight part gets as many bands as
/// keep its spacing close to the hemispheres' (at least one), so refinement is uniform.
pub fn capsule(
    radius: f64,
    half_height: f64,
    segments: u32,
    rings: u32,
) -> Result<TriMesh, ShapeError> {
    check_positive("capsule", "radius", radius)?;
    if !(half_height.is_finite() && half_height >= 0.0) {
        return Err(invalid(
            "capsule",
            format!("half_height must be finite and ≥ 0, got {half_height}"),
        ));
    }
    check_rings("capsule", rings)?;
    let n = f64::from(rings);
    let band = FRAC_PI_2 * radius / n;
    let straight = if half_height > 0.0 {
        ((2.0 * half_height / band).round() as u32).clamp(1, 1 << 20)
    } else {
        0
    };
    let mut profile = vec![(0.0, -half_height - radius)];
    for j in 1..=rings {
        let phi = -FRAC_PI_2 + FRAC_PI_2 * f64::from(j) / n;
        profile.push((radius * phi.cos(), -half_height + radius * phi.sin()));
    }
    for j in 1..=straight {
        profile.push((
            radius,
            half_height * (2.0 * f64::from(j) / f64::from(straight) - 1.0),
        ));
    }
    for j in 1..rings {
        let phi = FRAC_PI_2 * f64::from(j) / n;
        profile.push((radius * phi.cos(), half_height + radius * phi.sin()));
    }
    profile.push((0.0, half_height + radius));
    let name = format!("procedural:capsule(r={radius},h={half_height},s={segments},rings={rings})");
    lathe_named("capsule", &profile, segments, name)
}

fn check_rings(shape: &'static str, rings: u32) -> Result<(), ShapeError> {
    if (1..=1 << 16).contains(&rings) {
        Ok(())
    } else {
        Err(invalid(
            shape,
            format!("rings must be in 1..=65536, got {rings}"),
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lathe_mesh_volume_matches_frustum_formula_either_direction() {
        let profile = [(0.0, -1.0), (0.5, -0.8), (1.0, 0.0), (0.3, 0.9), (0.0, 1.0)];
        let reversed: Vec<_> = profile.iter().rev().copied().collect();
        for p in [&profile[..], &reversed[..]] {
            let m = lathe(p, 12).unwrap();
            assert!(m.is_closed());
            assert_eq!(m.triangles.len(), 2 * 12 * 3);
            let v = m.signed_volume();
            assert!((v - lathe_volume(&profile, 12)).abs() < 1e-12, "{v}");
        }
    }

    #[test]
    fn invalid_profiles_are_errors_not_panics() {
        let cases: Vec<(Vec<(f64, f64)>, &str)> = vec![
            (vec![(0.0, 0.0), (0.0, 1.0)], "at least 3"),
            (vec![(0.0, 0.0), (-1.0, 0.5), (0.0, 1.0)], "negative radius"),
            (vec![(0.0, 0.0), (f64::NAN, 0.5), (0.0, 1.0)], "not finite"),
            (
                vec![(0.0, 0.0), (1.0, 0.5), (0.0, 0.7), (1.0, 0.8), (0.0, 1.0)],
                "on the axis",
            ),
            (vec![(0.1, 0.0), (1.0, 0.5), (0.0, 1.0)], "start and end"),
            (
                vec![(0.0, 0.0), (1.0, 0.5), (1.0, 0.5), (0.0, 1.0)],
                "coincide",
            ),
            (vec![(0.0, 0.0), (1.0, 0.0), (0.0, 0.0)], "no area"),
            (
                vec![(0.0, 0.0), (1.0, 0.0), (2.0, 0.0), (0.0, 0.0)],
                "no area",
            ),
        ];
        for (p, want) in cases {
            let e = lathe(&p, 8).unwrap_err().to_string();
            assert!(e.contains(want), "{p:?}: {e}");
        }
        assert!(lathe(&[(0.0, 0.0), (1.0, 0.5), (0.0, 1.0)], 2).is_err());
    }

    #[test]
    fn resample_is_even_and_keeps_ends() {
        let p = [(0.0, 0.0), (1.0, 0.0), (1.0, 3.0)];
        let r = resample_profile(&p, 5).unwrap();
        assert_eq!(
            r,
            vec![(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (1.0, 2.0), (1.0, 3.0)]
        );
        assert!(resample_profile(&p, 1).is_err());
        assert!(resample_profile(&[(1.0, 1.0), (1.0, 1.0)], 4).is_err());
    }
}
