//! Smooth skinned meshes for the procedural rigs: each finger one continuous swept tube
//! through its joints, the palm one rounded slab, so the hand bends like a skin instead of
//! a stack of rigid boxes.
//!
//! Why one tube per finger and blended weights: a mesh cut at every joint (a rigid part per
//! bone) opens a crack or an interpenetration as soon as the joint bends, which an animator
//! reads as a placeholder. Here a vertex near joint `k` (within about one radius of it) is
//! weighted between the bones on either side with a smoothstep that is 50/50 on the joint
//! itself, so linear blend skinning (glTF, four influences) folds the skin round the knuckle.
//! Rings are tilted through the bisector of the two bones at a bent rest joint, so the
//! rest-curled fingers of [`super::procedural`] do not self-intersect either.

use glam::DVec3;

use super::rig::SkinnedMesh;

/// Sides of a finger tube's cross-section.
const SIDES: usize = 16;
/// Rings per bone.
const RINGS_PER_BONE: usize = 6;
/// Rings of a domed end cap (the pole is one more vertex).
const CAP_RINGS: usize = 4;

/// A limb to sweep (a finger): bind-pose points in mesh space and the joint each bone
/// follows.
pub(super) struct Limb {
    /// `points[k] → points[k + 1]` is bone `k`.
    pub points: Vec<DVec3>,
    /// The joint bone `k` follows (its origin is `points[k]`).
    pub joints: Vec<usize>,
    /// The joint the limb hangs from (the wrist): the start blends into it.
    pub root: usize,
    /// Radius at each point.
    pub radii: Vec<f64>,
    /// The bones' flexion axis (+X of the procedural bone frames) at bind: the
    /// cross-section's reference, the same along a finger, so the tube does not twist.
    pub side: DVec3,
    /// Width / thickness of the cross-section (> 1: wider than thick, as a human finger).
    pub flatten: f64,
    /// Length of the rounded tip beyond the last point, in radii.
    pub tip_dome: f64,
}

fn smoothstep(x: f64) -> f64 {
    let x = x.clamp(0.0, 1.0);
    x * x * (3.0 - 2.0 * x)
}

/// Appends `limb` to `mesh` as one closed tube with domed ends (module docs).
pub(super) fn sweep(mesh: &mut SkinnedMesh, limb: &Limb) {
    let n_bones = limb.joints.len();
    debug_assert_eq!(limb.points.len(), n_bones + 1);
    debug_assert_eq!(limb.radii.len(), n_bones + 1);
    if n_bones == 0 {
        return;
    }
    let p = &limb.points;
    let dirs: Vec<DVec3> = (0..n_bones)
        .map(|k| (p[k + 1] - p[k]).normalize_or(DVec3::Z))
        .collect();
    let lens: Vec<f64> = (0..n_bones).map(|k| (p[k + 1] - p[k]).length()).collect();
    // Tangent at each point: the bisector of the bones meeting there.
    let tangent_at = |k: usize| -> DVec3 {
        match k {
            0 => dirs[0],
            k if k == n_bones => dirs[n_bones - 1],
            k => (dirs[k - 1] + dirs[k]).normalize_or(dirs[k]),
        }
    };
    // Blend half-width at each joint point: about a radius, never past a bone's middle.
    let blend: Vec<f64> = (0..=n_bones)
        .map(|k| {
            let mut h = 0.9 * limb.radii[k];
            if k > 0 {
                h = h.min(0.45 * lens[k - 1]);
            }
            if k < n_bones {
                h = h.min(0.45 * lens[k]);
            }
            h.max(1e-6)
        })
        .collect();
    // (joints, weights) of a point at parameter t of bone k.
    let weights = |k: usize, t: f64| -> ([u16; 4], [f32; 4]) {
        let own = limb.joints[k];
        let prev = if k == 0 {
            limb.root
        } else {
            limb.joints[k - 1]
        };
        let a = t * lens[k];
        let b = (1.0 - t) * lens[k];
        let wp = 0.5 * (1.0 - smoothstep(a / blend[k]));
        let wn = if k + 1 < n_bones {
            0.5 * (1.0 - smoothstep(b / blend[k + 1]))
        } else {
            0.0
        };
        let next = if k + 1 < n_bones {
            limb.joints[k + 1]
        } else {
            own
        };
        let (wp, wn) = (wp as f32, wn as f32);
        (
            [own as u16, prev as u16, next as u16, own as u16],
            [1.0 - wp - wn, wp, wn, 0.0],
        )
    };

    let first = mesh.positions.len() as u32;
    let mut rings = 0usize;
    // One ring of SIDES vertices round `centre` facing `axis`.
    let mut ring = |mesh: &mut SkinnedMesh,
                    centre: DVec3,
                    axis: DVec3,
                    r: f64,
                    lean: f64,
                    (js, ws): ([u16; 4], [f32; 4])| {
        let x0 = limb.side - axis * limb.side.dot(axis);
        let bx = x0.normalize_or(axis.any_orthonormal_vector());
        let by = axis.cross(bx);
        let (rx, ry) = (r * limb.flatten.sqrt(), r / limb.flatten.sqrt());
        for s in 0..SIDES {
            let ang = std::f64::consts::TAU * s as f64 / SIDES as f64;
            let (sn, cs) = ang.sin_cos();
            let radial = bx * (cs * rx) + by * (sn * ry);
            // Normal of an ellipse: gradient of (x/rx)² + (y/ry)².
            let nr = (bx * (cs / rx) + by * (sn / ry)).normalize();
            let n = (nr * (1.0 - lean * lean).max(0.0).sqrt() + axis * lean).normalize();
            mesh.positions.push((centre + radial).as_vec3().to_array());
            mesh.normals.push(n.as_vec3().to_array());
            mesh.joints.push(js);
            mesh.weights.push(ws);
        }
        rings += 1;
    };

    // Start dome (from its pole side inward), then the bones, then the tip dome.
    let start_axis = tangent_at(0);
    let r0 = limb.radii[0];
    let start_pole = first;
    mesh.positions
        .push((p[0] - start_axis * (0.6 * r0)).as_vec3().to_array());
    mesh.normals.push((-start_axis).as_vec3().to_array());
    let w0 = weights(0, 0.0);
    mesh.joints.push(w0.0);
    mesh.weights.push(w0.1);
    for c in 1..=CAP_RINGS {
        let phi = std::f64::consts::FRAC_PI_2 * (1.0 - c as f64 / (CAP_RINGS + 1) as f64);
        let back = (0.6 * r0) * phi.sin();
        ring(
            mesh,
            p[0] - start_axis * back,
            start_axis,
            r0 * phi.cos(),
            -phi.sin(),
            w0,
        );
    }
    for k in 0..n_bones {
        for i in 0..RINGS_PER_BONE {
            let t = i as f64 / RINGS_PER_BONE as f64;
            let centre = p[k].lerp(p[k + 1], t);
            // Tilt from the bisector at the joint to the bone's own direction mid-bone and on
            // to the next bisector, so rings never cross at a bent joint.
            let axis = if t < 0.5 {
                tangent_at(k).lerp(dirs[k], smoothstep(t / 0.5))
            } else {
                dirs[k].lerp(tangent_at(k + 1), smoothstep((t - 0.5) / 0.5))
            }
            .normalize_or(dirs[k]);
            // Slimmer mid-phalanx, fuller over the joints.
            let r = (limb.radii[k] + (limb.radii[k + 1] - limb.radii[k]) * t)
                * (1.0 - 0.05 * (std::f64::consts::PI * t).sin());
            ring(mesh, centre, axis, r, 0.0, weights(k, t));
        }
    }
    let end_axis = tangent_at(n_bones);
    let rn = limb.radii[n_bones];
    let wl = weights(n_bones - 1, 1.0);
    ring(mesh, p[n_bones], end_axis, rn, 0.0, wl);
    let dome = limb.tip_dome * rn;
    for c in 1..=CAP_RINGS {
        let phi = std::f64::consts::FRAC_PI_2 * c as f64 / (CAP_RINGS + 1) as f64;
        ring(
            mesh,
            p[n_bones] + end_axis * (dome * phi.sin()),
            end_axis,
            rn * phi.cos(),
            phi.sin(),
            wl,
        );
    }
    let end_pole = mesh.positions.len() as u32;
    mesh.positions
        .push((p[n_bones] + end_axis * dome).as_vec3().to_array());
    mesh.normals.push(end_axis.as_vec3().to_array());
    mesh.joints.push(wl.0);
    mesh.weights.push(wl.1);

    // Triangles: ring r's side s is first + 1 + r·SIDES + s.
    let idx = |r: usize, s: usize| first + 1 + (r * SIDES + s % SIDES) as u32;
    for s in 0..SIDES {
        mesh.indices
            .extend_from_slice(&[start_pole, idx(0, s + 1), idx(0, s)]);
    }
    for r in 0..rings - 1 {
        for s in 0..SIDES {
            let (a0, a1, b0, b1) = (idx(r, s), idx(r, s + 1), idx(r + 1, s), idx(r + 1, s + 1));
            mesh.indices.extend_from_slice(&[a0, a1, b1, a0, b1, b0]);
        }
    }
    for s in 0..SIDES {
        mesh.indices
            .extend_from_slice(&[end_pole, idx(rings - 1, s), idx(rings - 1, s + 1)]);
    }
}

/// A rounded slab (superellipsoid) skinned to one joint: the palm.
pub(super) struct Slab {
    pub centre: DVec3,
    /// Unit axes: width, thickness, length (right-handed).
    pub axes: [DVec3; 3],
    /// Half extents along the axes.
    pub half: [f64; 3],
    /// Cross-section squareness (1: ellipse, → 0: rectangle) and end roundness.
    pub e_section: f64,
    pub e_ends: f64,
    /// Width at the −length end relative to the +length end (a palm narrows to the wrist).
    pub taper: f64,
    pub joint: usize,
}

fn spow(v: f64, e: f64) -> f64 {
    v.signum() * v.abs().powf(e)
}

/// Appends `slab` as a closed superellipsoid with smooth (face-averaged) normals.
pub(super) fn slab(mesh: &mut SkinnedMesh, slab: &Slab) {
    const LON: usize = 24;
    const LAT: usize = 12;
    let first = mesh.positions.len() as u32;
    let [ax, ay, az] = slab.axes;
    let [hx, hy, hz] = slab.half;
    let point = |lat: usize, lon: usize| -> DVec3 {
        let phi = -std::f64::consts::FRAC_PI_2 + std::f64::consts::PI * lat as f64 / LAT as f64;
        let theta = std::f64::consts::TAU * lon as f64 / LON as f64;
        let c = spow(phi.cos(), slab.e_ends);
        let z = spow(phi.sin(), slab.e_ends);
        let w = 1.0 + (slab.taper - 1.0) * 0.5 * (1.0 - z);
        let x = c * spow(theta.cos(), slab.e_section) * w;
        let y = c * spow(theta.sin(), slab.e_section);
        slab.centre + ax * (x * hx) + ay * (y * hy) + az * (z * hz)
    };
    // Poles, then LAT − 1 rings of LON.
    let mut pos = vec![point(0, 0)];
    for lat in 1..LAT {
        for lon in 0..LON {
            pos.push(point(lat, lon));
        }
    }
    pos.push(point(LAT, 0));
    let south = 0u32;
    let north = (pos.len() - 1) as u32;
    let idx = |lat: usize, lon: usize| 1 + ((lat - 1) * LON + lon % LON) as u32;
    let mut tris = Vec::new();
    // (x, y, z) = (width, thickness, length) is right-handed and θ runs x → y, φ runs
    // −z → +z; these windings face outward.
    for lon in 0..LON {
        tris.push([south, idx(1, lon + 1), idx(1, lon)]);
        tris.push([north, idx(LAT - 1, lon), idx(LAT - 1, lon + 1)]);
    }
    for lat in 1..LAT - 1 {
        for lon in 0..LON {
            let (a0, a1, b0, b1) = (
                idx(lat, lon),
                idx(lat, lon + 1),
                idx(lat + 1, lon),
                idx(lat + 1, lon + 1),
            );
            tris.push([a0, a1, b1]);
            tris.push([a0, b1, b0]);
        }
    }
    let mut normals = vec![DVec3::ZERO; pos.len()];
    for t in &tris {
        let [a, b, c] = t.map(|i| pos[i as usize]);
        let n = (b - a).cross(c - a);
        for &i in t {
            normals[i as usize] += n;
        }
    }
    for (p, n) in pos.iter().zip(&normals) {
        let n = n.normalize_or((*p - slab.centre).normalize_or(ay));
        mesh.positions.push(p.as_vec3().to_array());
        mesh.normals.push(n.as_vec3().to_array());
        mesh.joints.push([slab.joint as u16; 4]);
        mesh.weights.push([1.0, 0.0, 0.0, 0.0]);
    }
    mesh.indices
        .extend(tris.iter().flatten().map(|&i| first + i));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Signed volume and whether every edge is shared by exactly two triangles (closed).
    fn closed_volume(m: &SkinnedMesh) -> (f64, bool) {
        use std::collections::HashMap;
        let mut edges: HashMap<(u32, u32), i32> = HashMap::new();
        let mut v = 0.0;
        for t in m.indices.chunks(3) {
            let [a, b, c] =
                [t[0], t[1], t[2]].map(|i| DVec3::from(m.positions[i as usize].map(f64::from)));
            v += a.dot(b.cross(c)) / 6.0;
            for k in 0..3 {
                let (i, j) = (t[k], t[(k + 1) % 3]);
                *edges.entry((i.min(j), i.max(j))).or_default() += 1;
            }
        }
        (v, edges.values().all(|&n| n == 2))
    }

    #[test]
    fn a_swept_finger_is_closed_outward_and_blends_at_its_joints() {
        let mut m = SkinnedMesh::default();
        let limb = Limb {
            points: vec![
                DVec3::ZERO,
                DVec3::new(0.0, 0.0, 0.04),
                DVec3::new(0.0, -0.01, 0.065),
                DVec3::new(0.0, -0.02, 0.085),
            ],
            joints: vec![1, 2, 3],
            root: 0,
            radii: vec![0.009, 0.0085, 0.008, 0.0075],
            side: DVec3::X,
            flatten: 1.1,
            tip_dome: 0.8,
        };
        sweep(&mut m, &limb);
        let (v, closed) = closed_volume(&m);
        assert!(closed, "open tube");
        // About a cylinder of radius 8.5 mm over its 9 cm: 2e-5 m³.
        assert!(v > 1.2e-5 && v < 3.0e-5, "volume {v}");
        for (js, ws) in m.joints.iter().zip(&m.weights) {
            assert!((ws.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            assert!(ws.iter().all(|w| (0.0..=1.0).contains(w)), "{js:?} {ws:?}");
        }
        // The ring on the first joint (after the start cap: pole + 4 rings + 6 rings) is split
        // 50/50 between the two bones there.
        let at_joint = 1 + (CAP_RINGS + RINGS_PER_BONE) * SIDES;
        assert_eq!(m.joints[at_joint][..2], [2, 1]);
        assert!((m.weights[at_joint][0] - 0.5).abs() < 1e-6);
        assert!((m.weights[at_joint][1] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn a_slab_is_closed_and_outward() {
        let mut m = SkinnedMesh::default();
        slab(
            &mut m,
            &Slab {
                centre: DVec3::ZERO,
                axes: [DVec3::X, DVec3::Y, DVec3::Z],
                half: [0.04, 0.012, 0.05],
                e_section: 0.4,
                e_ends: 0.6,
                taper: 0.8,
                joint: 0,
            },
        );
        let (v, closed) = closed_volume(&m);
        assert!(closed);
        // Between the inscribed ellipsoid and the box.
        let boxed = 8.0 * 0.04 * 0.012 * 0.05;
        assert!(v > 0.4 * boxed && v < boxed, "volume {v} of box {boxed}");
    }
}
