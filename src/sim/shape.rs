//! One [`ShapeSpec`] becomes two geometries: an exact triangle mesh for the fingertip
//! proxies and cheaper convex pieces for rapier's rigid-body contacts.
//!
//! The split exists because the two consumers want different things. The soft-finger
//! proxies (§4.3) must feel the real surface, concavities included (the hourglass waist,
//! the pawn's neck), so they get the full mesh in a BVH. Rigid-body contact between objects
//! only has to keep a block on a platform or a pawn on the table, and rapier is fastest
//! and most robust with primitives and convex pieces.
//!
//! Meshes here are in the part's frame; `sim::assets` moves them into the object frame.

use super::SimError;
use super::scene::ShapeSpec;
use crate::geom::shapes::{self, ShapeError};
use crate::geom::{TriMesh, load::load_mesh};
use glam::DVec3;
use rapier3d_f64::math::Vector as RVec;
use rapier3d_f64::prelude::SharedShape;
use std::f64::consts::TAU;

/// Target triangle edge for procedural proxy meshes: fine enough that a 5 mm fingertip
/// spans a few triangles, coarse enough that BVH builds stay in milliseconds.
const TRIANGLE_EDGE_M: f64 = 0.01;
/// Box subdivisions are capped: the ground (2 m) only needs its flat top.
const MAX_BOX_SUBDIVISIONS: u32 = 32;
/// Wedges of the lathe collider pieces (hourglass, pawn); the proxy mesh is finer.
const COLLIDER_SEGMENTS: usize = 24;
/// Thickness of the stabilising disc under a lathe's flat caps (see `lathe_pieces`).
const FOOT_THICKNESS_M: f64 = 1e-3;
/// Relative volume gap under which a loaded mesh counts as convex (its own hull).
const CONVEX_VOLUME_TOLERANCE: f64 = 1e-3;

/// The proxy mesh of one shape, in the part frame.
pub fn proxy_mesh(shape: &ShapeSpec) -> Result<TriMesh, SimError> {
    let generated: Result<TriMesh, ShapeError> = match shape {
        ShapeSpec::Box { half_extents } => {
            let n = (2.0 * half_extents.max_element() / TRIANGLE_EDGE_M).ceil();
            shapes::boxed(*half_extents, (n as u32).clamp(1, MAX_BOX_SUBDIVISIONS))
        }
        ShapeSpec::Sphere { radius } => shapes::icosphere(*radius, 8),
        ShapeSpec::Capsule {
            radius,
            half_height,
        } => shapes::capsule(*radius, *half_height, 32, 8),
        ShapeSpec::Cylinder {
            radius,
            half_height,
        } => shapes::cylinder(*radius, *half_height, 32, 4),
        ShapeSpec::Hourglass => shapes::hourglass(48, 64),
        ShapeSpec::Pawn => shapes::pawn(48, 96),
        ShapeSpec::Mesh { path, scale } => {
            let mut mesh = load_mesh(path).map_err(SimError::Mesh)?;
            for v in &mut mesh.vertices {
                *v *= *scale;
            }
            return Ok(mesh);
        }
    };
    generated.map_err(SimError::Shape)
}

/// Rapier shapes for one part (in the part frame). `mesh` is the part's proxy mesh, used
/// for loaded meshes only.
pub fn collider_shapes(shape: &ShapeSpec, mesh: &TriMesh) -> Result<Vec<SharedShape>, SimError> {
    Ok(match shape {
        ShapeSpec::Box { half_extents: h } => vec![SharedShape::cuboid(h.x, h.y, h.z)],
        ShapeSpec::Sphere { radius } => vec![SharedShape::ball(*radius)],
        ShapeSpec::Capsule {
            radius,
            half_height,
        } => vec![SharedShape::capsule_y(*half_height, *radius)],
        ShapeSpec::Cylinder {
            radius,
            half_height,
        } => vec![SharedShape::cylinder(*half_height, *radius)],
        ShapeSpec::Hourglass => {
            lathe_pieces(&shapes::hourglass_profile(24).map_err(SimError::Shape)?)?
        }
        ShapeSpec::Pawn => lathe_pieces(&shapes::pawn_profile(32).map_err(SimError::Shape)?)?,
        ShapeSpec::Mesh { .. } => vec![mesh_collider(mesh)?],
    })
}

/// A surface of revolution as a stack of frusta, one per profile segment.
///
/// Each band between two profile points is convex, and together they are the (polygonal)
/// solid exactly, concave waist included, which VHACD would only approximate and take
/// seconds to find. Flat bands (caps) carry no volume and are skipped.
fn lathe_pieces(profile: &[(f64, f64)]) -> Result<Vec<SharedShape>, SimError> {
    let ring = |(r, y): (f64, f64), out: &mut Vec<RVec>| {
        if r <= 1e-12 {
            out.push(RVec::new(0.0, y, 0.0));
        } else {
            out.extend((0..COLLIDER_SEGMENTS).map(|k| {
                let a = TAU * k as f64 / COLLIDER_SEGMENTS as f64;
                RVec::new(r * a.cos(), y, r * a.sin())
            }));
        }
    };
    let mut pieces = Vec::new();
    let mut points = Vec::with_capacity(2 * COLLIDER_SEGMENTS);
    for w in profile.windows(2) {
        if (w[1].1 - w[0].1).abs() < 1e-9 || (w[0].0 <= 1e-12 && w[1].0 <= 1e-12) {
            continue;
        }
        points.clear();
        ring(w[0], &mut points);
        ring(w[1], &mut points);
        if let Some(hull) = SharedShape::convex_hull(&points) {
            pieces.push(hull);
        }
    }
    // Flat end caps also get a thin exact disc just inside the solid. The hull of a
    // polygon ring triangulates the cap, and rapier's face-based manifold then picks one
    // triangle: a pawn on the table rocks and creeps (measured: ~2 rad/s, 5 mm in 2 s).
    // A cylinder's cap is one face, so resting contact is stable.
    let reversed: Vec<(f64, f64)> = profile.iter().rev().copied().collect();
    for (run, below) in [(profile, false), (reversed.as_slice(), true)] {
        let Some(&(r_axis, yc)) = run.first() else {
            continue;
        };
        // The cap may be resampled into several points: find where it meets the side.
        let k = run.iter().take_while(|p| (p.1 - yc).abs() < 1e-9).count();
        if r_axis > 1e-12 || k < 2 || k >= run.len() {
            continue;
        }
        let ((r0, y0), (r1, y1)) = (run[k - 1], run[k]);
        let t = FOOT_THICKNESS_M.min((y1 - y0).abs());
        let r = r0.min(r0 + (r1 - r0) * t / (y1 - y0).abs());
        if r <= 1e-12 {
            continue;
        }
        let centre = if below { yc - 0.5 * t } else { yc + 0.5 * t };
        let disc = SharedShape::cylinder(0.5 * t, r);
        let at = rapier3d_f64::math::Pose::from_translation(RVec::new(0.0, centre, 0.0));
        pieces.push(SharedShape::compound(vec![(at, disc)]));
    }
    if pieces.is_empty() {
        return Err(SimError::Collider(
            "lathe profile produced no solid pieces".to_owned(),
        ));
    }
    Ok(pieces)
}

/// A loaded mesh: its exact hull when the mesh is convex (same volume as the hull), else
/// parry's VHACD decomposition.
fn mesh_collider(mesh: &TriMesh) -> Result<SharedShape, SimError> {
    let points: Vec<RVec> = mesh.vertices.iter().map(|v| to_r(*v)).collect();
    let hull = SharedShape::convex_hull(&points).ok_or_else(|| {
        SimError::Collider(format!(
            "{}: the mesh is flat or degenerate, so it has no convex hull; use a solid mesh",
            mesh.source_name
        ))
    })?;
    let hull_volume = hull.mass_properties(1.0).mass();
    let volume = mesh.signed_volume().abs();
    if mesh.is_closed() && (hull_volume - volume).abs() <= CONVEX_VOLUME_TOLERANCE * hull_volume {
        return Ok(hull);
    }
    Ok(SharedShape::convex_decomposition(&points, &mesh.triangles))
}

/// glam 0.34 → rapier's glam 0.33.
pub(crate) fn to_r(v: DVec3) -> RVec {
    RVec::from_array(v.to_array())
}

/// rapier's glam 0.33 → glam 0.34.
pub(crate) fn from_r(v: RVec) -> DVec3 {
    DVec3::from_array(v.to_array())
}
