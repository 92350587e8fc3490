//! Procedural rigs per [`Morphology`]: skeleton, limits, wrist offset and a smooth skinned
//! mesh (one swept tube per finger with weights blended across the joints, rounded palm:
//! [`super::smooth_skin`]).
//!
//! Every rig is laid out in the grasper frame `g` (§4.1, eq 4) at its wrist offset, so the rest
//! pose is already a half-open grasp: each finger is *aimed* at its θ_d reference tip (eq 5–7)
//! for a 6 cm aperture, i.e. its base joint's rest orientation is chosen so that the rest-curled
//! finger points at that tip, with its flexion axis `e3 × u_i` (`u_i` = the finger's direction
//! `φ_i` in the grasp plane) so the pad curls toward the grasp axis. IK (§4.5) then only has
//! to open or close the fingers about that pose for apertures of ~2–12 cm.
//!
//! Bone frames: +Z distal, +Y dorsal (back of the finger), +X = Y × Z; +x rotation flexes.
//! `*-tip` joints are fixed and carry the `grasp::shape` pad frame (+Z pad normal, +Y toward
//! the knuckles) at the fingertip centre, so `tip_offset` is zero.
//!
//! | morphology | wrist in g (m) | wrist axes in g (X, Y dorsal, Z distal) | fingers × DoF joints |
//! |---|---|---|---|
//! | human | (0.045, 0, 0.11) | (−e2, (−sin τ, 0, cos τ), (−cos τ, 0, −sin τ)), τ = 0.7 | thumb CMC(2) MCP IP; 4 × MCP(2) PIP DIP |
//! | tripod, pinch | (0, 0, 0.09) | (e2, e1, −e3) | base yaw+pitch, 2 pitch |
//! | claw | (0, 0, 0.09) | (e2, e1, −e3) | base yaw+pitch, 1 pitch |
//! | finger | (0, 0, 0.09) | (e2, e1, −e3) | one index: base yaw+pitch, 2 pitch, on a palm stub |
//!
//! The finger's tip rests on the grasper origin (its θ_d has `σ = ρ = z = 0`, and a one-finger
//! grasper sits on the operator's index, `grasp::shape` "One finger"), its base 2 cm up the
//! `−e1` side and 7.5 cm back along `e3`, so the rest finger reaches forward and down with
//! its pad facing `e1` (world down).

use glam::{DMat3, DQuat, DVec3};

use super::rig::{FingerChain, HandRig, Joint, JointLimits, SkinnedMesh, pose_to_mat4};
use super::smooth_skin::{Limb, Slab, slab, sweep};
use crate::grasp::shape::{Morphology, local_tip};
use crate::math::Pose;

/// Aperture (m) at which the rest pose matches θ_d: the middle of the 2–12 cm working range.
pub const REST_APERTURE: f64 = 0.06;
/// Tilt τ of the human palm plane from the grasp plane (radians): the hand reaches down and
/// forward to the grasp, knuckles above the fingers' side of the grasp centre.
const HUMAN_TILT: f64 = 0.7;

/// Tip joint (pad frame) rotation in a bone frame: X_tip = −X, Y_tip = −Z (toward the
/// knuckles), Z_tip = −Y (pad normal, palmar).
fn pad_rotation() -> DQuat {
    DQuat::from_mat3(&DMat3::from_cols(DVec3::NEG_X, DVec3::NEG_Z, DVec3::NEG_Y)).normalize()
}

/// One finger, all positions in the wrist frame W (= mesh space).
struct FingerSpec {
    /// Joint names, base first, tip last (`lengths.len() + 1` names, plus a leading carpal
    /// name when `carpal` is set).
    names: Vec<String>,
    /// A fixed metacarpal joint at this position, parent of the base (human fingers).
    carpal: Option<DVec3>,
    base: DVec3,
    lengths: Vec<f64>,
    /// Rest flexion of the joints after the base (`lengths.len() − 1`).
    curl: Vec<f64>,
    /// Limits of the DoF joints, relative to the rest orientation (`lengths.len()`).
    limits: Vec<JointLimits>,
    radius: f64,
}

impl HandRig {
    /// A procedural rig for `m` (dimensions and wrist offsets: module docs). Always valid:
    /// [`HandRig::validate`] passes and the skin is glTF-exportable.
    pub fn procedural(m: Morphology) -> HandRig {
        let (wrist_offset, specs) = match m {
            Morphology::Human => human(),
            Morphology::Tripod => robot(m, 0.03, 0.075, &[0.045, 0.035, 0.025], &[0.4, 0.3]),
            Morphology::Claw => robot(m, 0.025, 0.07, &[0.05, 0.04], &[0.5]),
            Morphology::Pinch => robot(m, 0.03, 0.075, &[0.045, 0.035, 0.025], &[0.4, 0.3]),
            Morphology::Finger => robot(m, 0.02, 0.075, &[0.045, 0.035, 0.025], &[0.4, 0.3]),
        };
        build(m, wrist_offset, &specs)
    }
}

/// Aims, in W, a finger's base frame: the rest-curled tip points from `base` at `target` and
/// the flexion axis is as close to `flex_hint` as that allows.
fn aim(spec: &FingerSpec, target: DVec3, flex_hint: DVec3) -> DQuat {
    let tip_local = chain_tip_local(spec);
    let c_loc = tip_local.normalize();
    let c = (target - spec.base).normalize();
    let mut x = flex_hint - c * flex_hint.dot(c);
    if x.length_squared() < 1e-12 {
        x = c.any_orthonormal_vector();
    }
    let x = x.normalize();
    let f_loc = DMat3::from_cols(DVec3::X, c_loc, DVec3::X.cross(c_loc));
    let f_w = DMat3::from_cols(x, c, x.cross(c));
    DQuat::from_mat3(&(f_w * f_loc.transpose())).normalize()
}

/// The pad centre's offset from the last joint: slightly palmar, one radius short of the end.
fn pad_offset(spec: &FingerSpec) -> DVec3 {
    let l = spec.lengths.last().copied().unwrap_or(0.0);
    DVec3::new(0.0, -0.3 * spec.radius, (l - spec.radius).max(0.5 * l))
}

/// Tip position in the base frame with all angles zero (planar in Y–Z).
fn chain_tip_local(spec: &FingerSpec) -> DVec3 {
    let mut frame = Pose::IDENTITY;
    let n = spec.lengths.len();
    for k in 0..n - 1 {
        frame = frame.mul_pose(&Pose::new(
            DQuat::from_rotation_x(spec.curl[k]),
            DVec3::new(0.0, 0.0, spec.lengths[k]),
        ));
    }
    frame.transform_point(pad_offset(spec))
}

fn webxr_names(finger: &str, with_intermediate: bool) -> Vec<String> {
    let mut v = vec![
        format!("{finger}-metacarpal"),
        format!("{finger}-phalanx-proximal"),
    ];
    if with_intermediate {
        v.push(format!("{finger}-phalanx-intermediate"));
    }
    v.push(format!("{finger}-phalanx-distal"));
    v.push(format!("{finger}-tip"));
    v
}

/// Human right hand (finger order of `Morphology::Human`), WebXR joint names: 25 joints.
/// The human wrist pose in g (module docs); imported skins start from it too.
pub fn human_wrist_offset() -> Pose {
    let (s, c) = HUMAN_TILT.sin_cos();
    let axes = DMat3::from_cols(
        DVec3::NEG_Y,
        DVec3::new(-s, 0.0, c),
        DVec3::new(-c, 0.0, -s),
    );
    Pose::from_frame(axes, DVec3::new(0.045, 0.0, 0.11))
}

fn human() -> (Pose, Vec<FingerSpec>) {
    let wrist = human_wrist_offset();
    let mcp = |spread| JointLimits::flex_spread(-0.9, 1.2, spread);
    let finger = |name: &str, carpal: [f64; 3], base: [f64; 3], l: [f64; 3], r, spread| {
        FingerSpec {
            names: webxr_names(name, true),
            carpal: Some(DVec3::from(carpal)),
            base: DVec3::from(base),
            lengths: l.to_vec(),
            curl: vec![0.5, 0.3],
            // PIP 0…1.9 and DIP −0.1…1.4 anatomically, less the rest curl.
            limits: vec![
                mcp(spread),
                JointLimits::hinge(-0.5, 1.4),
                JointLimits::hinge(-0.4, 1.1),
            ],
            radius: r,
        }
    };
    let thumb = FingerSpec {
        // The thumb's metacarpal joint is its CMC, a DoF joint: no separate carpal.
        names: webxr_names("thumb", false),
        carpal: None,
        base: DVec3::new(0.024, -0.018, 0.028),
        lengths: vec![0.050, 0.034, 0.028],
        curl: vec![0.25, 0.25],
        limits: vec![
            JointLimits::flex_spread(-0.8, 0.8, 0.6),
            JointLimits::hinge(-0.25, 0.8),
            JointLimits::hinge(-0.45, 1.1),
        ],
        radius: 0.0100,
    };
    let specs = vec![
        thumb,
        finger(
            "index-finger",
            [0.010, 0.0, 0.005],
            [0.024, 0.0, 0.085],
            [0.043, 0.025, 0.020],
            0.0085,
            0.35,
        ),
        finger(
            "middle-finger",
            [0.002, 0.0, 0.005],
            [0.004, 0.0, 0.088],
            [0.046, 0.028, 0.021],
            0.0088,
            0.35,
        ),
        finger(
            "ring-finger",
            [-0.008, 0.0, 0.005],
            [-0.014, -0.002, 0.082],
            [0.043, 0.026, 0.020],
            0.0082,
            0.35,
        ),
        finger(
            "pinky-finger",
            [-0.016, 0.0, 0.005],
            [-0.030, -0.006, 0.071],
            [0.037, 0.021, 0.019],
            0.0075,
            0.45,
        ),
    ];
    (wrist, specs)
}

/// Robotic hands: finger bases on a circle of radius `base_r` at the θ_d angles, `height`
/// above the grasp plane; each finger a base yaw+pitch joint and `lengths.len() − 1` pitch joints.
fn robot(
    m: Morphology,
    base_r: f64,
    height: f64,
    lengths: &[f64],
    curl: &[f64],
) -> (Pose, Vec<FingerSpec>) {
    let wrist = Pose::from_frame(
        DMat3::from_cols(DVec3::Y, DVec3::X, DVec3::NEG_Z),
        DVec3::new(0.0, 0.0, 0.09),
    );
    let shape = m.default_shape();
    let specs = shape
        .fingers()
        .iter()
        .zip(m.finger_names())
        .map(|(f, name)| {
            let base_g = DVec3::new(base_r * f.phi.cos(), base_r * f.phi.sin(), height);
            let mut names = vec![format!("{name}-base")];
            names.extend((1..lengths.len()).map(|k| format!("{name}-link{k}")));
            names.push(format!("{name}-tip"));
            let mut limits = vec![JointLimits::flex_spread(-1.2, 1.2, 0.6)];
            limits.extend((1..lengths.len()).map(|_| JointLimits::hinge(-1.0, 1.5)));
            FingerSpec {
                names,
                carpal: None,
                base: wrist.inverse_transform_point(base_g),
                lengths: lengths.to_vec(),
                curl: curl.to_vec(),
                limits,
                radius: 0.009,
            }
        })
        .collect();
    (wrist, specs)
}

/// Assembles joints (parents first), chains and mesh from the finger specs.
fn build(m: Morphology, wrist_offset: Pose, specs: &[FingerSpec]) -> HandRig {
    let shape = m.default_shape();
    let to_w = wrist_offset.inverse();
    let mut joints = vec![Joint {
        name: "wrist".into(),
        parent: None,
        rest: Pose::IDENTITY,
        limits: JointLimits::FIXED,
    }];
    let mut world = vec![Pose::IDENTITY];
    let mut fingers = Vec::with_capacity(specs.len());
    let mut mesh = SkinnedMesh::default();
    let pad_rot = pad_rotation();
    for (spec, f) in specs.iter().zip(shape.fingers()) {
        let target = to_w.transform_point(local_tip(REST_APERTURE, f).translation);
        let u = DVec3::new(f.phi.cos(), f.phi.sin(), 0.0);
        let hint = to_w.transform_vector(DVec3::Z.cross(u));
        let base_rot = aim(spec, target, hint);
        let mut names = spec.names.iter();
        let mut chain = Vec::new();
        let mut parent = 0;
        // The finger's skin: one tube from the carpus (human) or the base through every
        // joint to the end of the last bone (smooth_skin).
        let mut limb = Limb {
            points: Vec::new(),
            joints: Vec::new(),
            root: 0,
            radii: Vec::new(),
            side: base_rot * DVec3::X,
            flatten: if m == Morphology::Human { 1.12 } else { 1.0 },
            tip_dome: if m == Morphology::Human { 0.8 } else { 0.7 },
        };
        if let Some(carpal) = spec.carpal {
            // Metacarpal: fixed, from the carpus toward the knuckle, flexion axis as the finger's.
            let z = (spec.base - carpal).normalize();
            let x0 = base_rot * DVec3::X;
            let x = (x0 - z * x0.dot(z)).normalize();
            let w = Pose::from_frame(DMat3::from_cols(x, z.cross(x), z), carpal);
            let name = names.next().map_or("metacarpal", |s| s.as_str());
            parent = push(&mut joints, &mut world, name, 0, w, JointLimits::FIXED);
            limb.points.push(carpal);
            limb.joints.push(parent);
            limb.radii.push(spec.radius * 1.05);
        }
        let mut w = Pose::new(base_rot, spec.base);
        let n = spec.lengths.len();
        for k in 0..n {
            let name = names.next().map_or("joint", |s| s.as_str());
            let j = push(&mut joints, &mut world, name, parent, w, spec.limits[k]);
            chain.push(j);
            limb.points.push(w.translation);
            limb.joints.push(j);
            limb.radii.push(spec.radius * (1.0 - 0.08 * k as f64));
            if k + 1 < n {
                w = w.mul_pose(&Pose::new(
                    DQuat::from_rotation_x(spec.curl[k]),
                    DVec3::new(0.0, 0.0, spec.lengths[k]),
                ));
            } else {
                limb.points
                    .push(w.transform_point(DVec3::new(0.0, 0.0, spec.lengths[k])));
                limb.radii.push(spec.radius * (1.0 - 0.08 * k as f64) * 0.9);
            }
            parent = j;
        }
        sweep(&mut mesh, &limb);
        let tip_w = w.mul_pose(&Pose::new(pad_rot, pad_offset(spec)));
        let name = names.next().map_or("tip", |s| s.as_str());
        let tip = push(
            &mut joints,
            &mut world,
            name,
            parent,
            tip_w,
            JointLimits::FIXED,
        );
        chain.push(tip);
        fingers.push(FingerChain {
            name: spec
                .names
                .last()
                .map_or("finger", |s| s.trim_end_matches("-tip"))
                .to_owned(),
            joints: chain,
            tip_offset: DVec3::ZERO,
            tip_rotation: DQuat::IDENTITY,
        });
    }
    palm(&mut mesh, m, specs);
    mesh.inverse_bind = world.iter().map(|w| pose_to_mat4(&w.inverse())).collect();
    HandRig {
        morphology: m,
        joints,
        wrist: 0,
        fingers,
        wrist_offset,
        mesh,
    }
}

/// Appends a joint at world (W) pose `w` under `parent`; returns its index.
fn push(
    joints: &mut Vec<Joint>,
    world: &mut Vec<Pose>,
    name: &str,
    parent: usize,
    w: Pose,
    limits: JointLimits,
) -> usize {
    let rest = world[parent].inverse().mul_pose(&w);
    joints.push(Joint {
        name: name.to_owned(),
        parent: Some(parent),
        rest,
        limits,
    });
    world.push(w);
    joints.len() - 1
}

/// The palm as rounded slabs skinned to the wrist (a palm is rigid): for the human hand a
/// slab from the wrist to the knuckle row, the thenar pad under the thumb and a short wrist;
/// for the robots a disc holding the finger bases and a wrist flange.
fn palm(mesh: &mut SkinnedMesh, m: Morphology, specs: &[FingerSpec]) {
    let axes = [DVec3::X, DVec3::Y, DVec3::Z];
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for s in specs
        .iter()
        .filter(|s| m != Morphology::Human || s.carpal.is_some())
    {
        lo = lo.min(s.base - DVec3::splat(s.radius));
        hi = hi.max(s.base + DVec3::splat(s.radius));
    }
    let slabs = match m {
        Morphology::Human => {
            // Knuckle row at hi.z less a radius: the finger tubes leave the rounded front.
            let (z0, z1) = (-0.012, hi.z - 0.006);
            let x_mid = 0.5 * (lo.x + hi.x);
            vec![
                Slab {
                    centre: DVec3::new(x_mid, -0.002, 0.5 * (z0 + z1)),
                    axes,
                    half: [0.5 * (hi.x - lo.x), 0.0125, 0.5 * (z1 - z0)],
                    e_section: 0.45,
                    e_ends: 0.55,
                    taper: 0.82,
                    joint: 0,
                },
                // Thenar eminence: the ball of the thumb.
                Slab {
                    centre: DVec3::new(hi.x - 0.014, -0.008, 0.028),
                    axes,
                    half: [0.015, 0.011, 0.026],
                    e_section: 0.9,
                    e_ends: 0.8,
                    taper: 1.0,
                    joint: 0,
                },
                Slab {
                    centre: DVec3::new(x_mid, -0.002, -0.018),
                    axes,
                    half: [0.026, 0.016, 0.026],
                    e_section: 0.8,
                    e_ends: 0.6,
                    taper: 1.0,
                    joint: 0,
                },
            ]
        }
        _ => {
            let r = 0.5 * (hi.x - lo.x).max(hi.y - lo.y);
            vec![
                Slab {
                    centre: DVec3::new(0.0, 0.0, 0.008),
                    axes,
                    half: [r, r, 0.014],
                    e_section: 1.0,
                    e_ends: 0.3,
                    taper: 1.0,
                    joint: 0,
                },
                Slab {
                    centre: DVec3::new(0.0, 0.0, -0.022),
                    axes,
                    half: [0.6 * r, 0.6 * r, 0.024],
                    e_section: 1.0,
                    e_ends: 0.25,
                    taper: 1.0,
                    joint: 0,
                },
            ]
        }
    };
    for s in &slabs {
        slab(mesh, s);
    }
}
