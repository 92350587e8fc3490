//! The frame description: everything one frame draws, built from snapshot data only
//! (a `TickRecord`, the scene's meshes and materials, the rig and its IK'd pose), so the
//! renderer never touches `sim` or `rt` internals (DESIGN §2).

use super::environment::Environment;
use super::material::Material;
use super::uniforms::Light;
use crate::hand::{HandPose, HandRig, IkSolver, WristMode};
use crate::math::Pose;
use crate::record::TickRecord;
use glam::{DVec3, Mat4, Quat, Vec3};

/// A mesh uploaded to the renderer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct MeshId(pub(crate) usize);

/// The unit shapes overlays are drawn with (see [`super::mesh::MeshData`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Primitive {
    /// Radius 1 about the origin.
    Sphere,
    /// Radius 1, y from 0 to 1.
    Cylinder,
    /// Base radius 1 at y = 0, apex at y = 1.
    Cone,
}

/// What an overlay shows; each kind has a fixed colour ([`colours`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OverlayKind {
    /// Reference fingertips h_i (eq 7), translucent.
    Ghost,
    /// Soft-finger proxies = compliant fingertips h̃_i (eq 8–9).
    Proxy,
    /// Contact force on the fingertip, f_i (eq 10), from the contact point.
    ForceArrow,
    /// The grasper frame g (eq 4): e1 red, e2 green, e3 blue.
    GrasperFrame,
    /// The static friction cone at a contact (half angle atan μs), translucent.
    FrictionCone,
}

/// Overlay colours, linear RGBA. Proxy and arrow colours are pure so tests can find
/// their pixels exactly (an sRGB encode maps 0 and 1 to 0 and 255).
pub mod colours {
    pub const PROXY: [f32; 4] = [1.0, 0.0, 1.0, 1.0];
    pub const FORCE_ARROW: [f32; 4] = [1.0, 1.0, 0.0, 1.0];
    pub const GHOST: [f32; 4] = [0.9, 0.95, 1.0, 0.35];
    pub const AXES: [[f32; 4]; 3] = [
        [0.85, 0.08, 0.08, 1.0],
        [0.08, 0.75, 0.08, 1.0],
        [0.08, 0.15, 0.85, 1.0],
    ];
    pub const FRICTION_CONE: [f32; 4] = [0.2, 0.75, 1.0, 0.22];
    /// The ghost reference hand (posed on the reference tips h, eq 5–7): a cool blue,
    /// drawn at [`GHOST_HAND_ALPHA`] over everything opaque.
    pub const GHOST_HAND: [f32; 3] = [0.35, 0.62, 1.0];
    pub const GHOST_HAND_ALPHA: f32 = 0.35;
    /// Take B of an A/B comparison: its hand's and objects' base colours are pulled
    /// [`COMPARE_B_MIX`] of the way towards this amber, so B reads as "the other take".
    pub const COMPARE_B: [f32; 3] = [1.0, 0.55, 0.12];
    pub const COMPARE_B_MIX: f32 = 0.45;
    /// The hand is pulled towards this by the GPR confidence.
    pub const CONFIDENCE_TINT: [f32; 3] = [0.1, 0.8, 0.25];
}

/// Which layers to draw; every one can be switched at run time.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Layers {
    pub scene: bool,
    pub hand: bool,
    pub shadows: bool,
    pub ghosts: bool,
    pub proxies: bool,
    pub force_arrows: bool,
    pub grasper_frame: bool,
    pub friction_cones: bool,
    pub confidence_tint: bool,
    /// A second, translucent hand posed by IK on the reference tips h (eq 5–7) beside the
    /// compliant one (h̃, eq 8–9): drawn by [`FrameDesc::build_takes`] only (review), off
    /// by default so [`FrameDesc::build`]'s frames are unchanged.
    pub ghost_hand: bool,
}

impl Default for Layers {
    fn default() -> Self {
        Self {
            scene: true,
            hand: true,
            shadows: true,
            ghosts: true,
            proxies: true,
            force_arrows: true,
            grasper_frame: false,
            friction_cones: false,
            confidence_tint: true,
            ghost_hand: false,
        }
    }
}

impl Layers {
    /// Every layer on.
    pub fn all() -> Self {
        Self {
            grasper_frame: true,
            friction_cones: true,
            ghost_hand: true,
            ..Self::default()
        }
    }

    /// Parses `+name,-name,…` over the defaults (names as the fields; `all`, `none`).
    pub fn parse(s: &str) -> Result<Self, String> {
        let mut l = Self::default();
        for tok in s.split(',').map(str::trim).filter(|t| !t.is_empty()) {
            let (on, name) = match tok.as_bytes()[0] {
                b'-' => (false, &tok[1..]),
                b'+' => (true, &tok[1..]),
                _ => (true, tok),
            };
            let f = match name.replace('-', "_").as_str() {
                "all" => {
                    l = if on {
                        Self::all()
                    } else {
                        Self {
                            scene: false,
                            hand: false,
                            shadows: false,
                            ghosts: false,
                            proxies: false,
                            force_arrows: false,
                            grasper_frame: false,
                            friction_cones: false,
                            confidence_tint: false,
                            ghost_hand: false,
                        }
                    };
                    continue;
                }
                "scene" => &mut l.scene,
                "hand" => &mut l.hand,
                "shadows" => &mut l.shadows,
                "ghosts" => &mut l.ghosts,
                "proxies" => &mut l.proxies,
                "force_arrows" | "arrows" => &mut l.force_arrows,
                "grasper_frame" | "frame" => &mut l.grasper_frame,
                "friction_cones" | "cones" => &mut l.friction_cones,
                "confidence_tint" | "tint" => &mut l.confidence_tint,
                "ghost_hand" => &mut l.ghost_hand,
                other => {
                    return Err(format!(
                        "unknown layer `{other}`; layers: scene, hand, shadows, ghosts, proxies, arrows, frame, cones, tint, ghost-hand, all"
                    ));
                }
            };
            *f = on;
        }
        Ok(l)
    }
}

/// A rigid scene object as the renderer knows it.
#[derive(Clone, Debug)]
pub struct SceneObject {
    pub mesh: MeshId,
    pub material: Material,
    /// Static friction against the fingertip pad, for the friction cone overlay.
    pub mu_static: f64,
    /// Whether it is drawn into the shadow map. The ground, lowest of all, shadows nothing
    /// and would cost the shadow pass a full-map fill (half of a lavapipe frame).
    pub casts_shadow: bool,
    /// The scene's ground (its top face is y = 0). Whoever builds the binding says which
    /// object it is, since the renderer never reads the simulation: both takes of an A/B
    /// comparison share it, so take B leaves it out; with an [`Environment`] the table top
    /// takes its place and it is not drawn.
    pub ground: bool,
}

/// What stays fixed over a take: the objects' meshes and materials, the hand rig, and
/// overlay scales.
#[derive(Clone, Debug)]
pub struct SceneBinding {
    /// Index = object index of the take's records.
    pub objects: Vec<SceneObject>,
    pub rig: Option<HandRig>,
    /// Fingertip proxy sphere radius, metres (`grasp::proxy::ProxyParams::radius`).
    pub proxy_radius: f64,
    /// Force arrow length per newton, metres (1 cm/N: a 3 N grip is a 3 cm arrow).
    pub arrow_m_per_n: f64,
    pub light: Light,
}

#[derive(Clone, Copy, Debug)]
pub struct ObjectDraw {
    pub mesh: MeshId,
    pub model: Mat4,
    pub material: Material,
    pub casts_shadow: bool,
}

#[derive(Clone, Copy, Debug)]
pub struct OverlayDraw {
    pub kind: OverlayKind,
    pub primitive: Primitive,
    pub model: Mat4,
    pub colour: [f32; 4],
}

/// The most skinned hands one frame draws: [`FrameDesc::hand`] plus
/// [`FrameDesc::extra_hands`] (A, A's ghost, B, B's ghost). Further hands are not drawn.
pub const MAX_HANDS: usize = 4;

/// How far take B of an A/B comparison is drawn from take A: 0.40 m along world +X, wider
/// than any stock scene's objects spread (x from −0.12 to +0.10 m), so the two takes sit side
/// by side on the same (shared) ground without overlapping.
pub const COMPARE_OFFSET_M: f64 = 0.40;

/// [`COMPARE_OFFSET_M`] as a world translation.
pub fn compare_offset() -> DVec3 {
    DVec3::new(COMPARE_OFFSET_M, 0.0, 0.0)
}

#[derive(Clone, Debug)]
pub struct HandDraw {
    /// Joint world matrix · inverse bind matrix, per joint (linear blend skinning).
    pub joint_matrices: Vec<Mat4>,
    pub material: Material,
    /// 0..1 pull towards [`colours::CONFIDENCE_TINT`].
    pub tint: f32,
    /// Opacity. 1: opaque, drawn with the scene (depth written, shadow cast). Below 1:
    /// drawn after all opaque geometry, alpha-blended, depth-tested without depth writes,
    /// back faces culled, no shadow (the ghost hand).
    pub alpha: f32,
}

impl Default for HandDraw {
    fn default() -> Self {
        Self {
            joint_matrices: Vec::new(),
            material: Material::skin(),
            tint: 0.0,
            alpha: 1.0,
        }
    }
}

impl HandDraw {
    /// Refills `joint_matrices` for `pose` of `rig`.
    pub fn set_pose(&mut self, rig: &HandRig, pose: &HandPose) {
        let mut worlds = Vec::with_capacity(rig.joints.len());
        rig.joint_world_poses(pose, &mut worlds);
        self.joint_matrices.clear();
        self.joint_matrices.extend(
            worlds
                .iter()
                .zip(&rig.mesh.inverse_bind)
                .map(|(w, ib)| mat(w) * *ib),
        );
    }

    /// Whether it is drawn with the translucent hands.
    pub fn translucent(&self) -> bool {
        self.alpha < 1.0
    }
}

/// One frame to draw.
#[derive(Clone, Debug, Default)]
pub struct FrameDesc {
    pub objects: Vec<ObjectDraw>,
    /// The hand (opaque unless its `alpha` says otherwise).
    pub hand: Option<HandDraw>,
    /// More skinned hands of the same rig mesh (the ghost reference hand, take B's hands),
    /// each with its own joint matrices, tint and alpha; at most [`MAX_HANDS`] with `hand`.
    pub extra_hands: Vec<HandDraw>,
    pub overlays: Vec<OverlayDraw>,
    pub light: Light,
    pub shadows: bool,
    /// Linear RGBA background.
    pub clear_colour: [f32; 4],
    /// The room and table round the scene (the headset switches it on); `None` draws the
    /// scene alone on the clear colour. [`Self::build`] keeps it as set: it is a property
    /// of the view, not of the record.
    pub environment: Option<Environment>,
}

impl FrameDesc {
    /// Every hand drawn, in joint-buffer order (`hand` first): the renderer gives hand k the
    /// joint matrices at k · `MAX_JOINTS`.
    pub fn hands(&self) -> impl Iterator<Item = &HandDraw> {
        self.hand
            .iter()
            .chain(self.extra_hands.iter())
            .take(MAX_HANDS)
    }
}

/// IK for each hand a review frame draws, one solver per hand (A, A's ghost, B, B's
/// ghost) so each warm-starts from its own previous pose; remade when the rig changes.
/// [`WristMode::Fixed`] as the live session's hand pose: the wrist sits
/// on the grasper frame g (eq 4), the fingers reach for the given tips.
#[derive(Default)]
pub struct HandPosers {
    /// (morphology, joints) of the rig the solvers were made for.
    rig: Option<(crate::types::Morphology, usize)>,
    solvers: Vec<IkSolver>,
}

/// Which tips a hand is posed on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Tips {
    /// Compliant fingertips h̃ (eq 8–9): where the fingers stopped on the surface.
    Compliant,
    /// Reference fingertips h (eq 5–7): where the shaping commanded them.
    Reference,
}

impl HandPosers {
    /// The IK'd pose for hand `slot` (0..MAX_HANDS) of `rig` on `record`'s `tips`.
    fn pose(&mut self, slot: usize, rig: &HandRig, record: &TickRecord, tips: Tips) -> HandPose {
        let key = (rig.morphology, rig.joints.len());
        if self.rig != Some(key) {
            self.rig = Some(key);
            self.solvers.clear();
        }
        while self.solvers.len() <= slot {
            self.solvers.push(IkSolver::new(rig));
        }
        let out = &record.output;
        let tips = match tips {
            Tips::Compliant => &out.compliant[..out.n],
            Tips::Reference => &out.reference[..out.n],
        };
        self.solvers[slot]
            .solve(rig, &out.grasper.pose, tips, WristMode::Fixed)
            .pose
    }
}

/// Pulls an RGB colour `mix` of the way towards `to`.
fn towards(c: [f32; 4], to: [f32; 3], mix: f32) -> [f32; 4] {
    [
        c[0] + (to[0] - c[0]) * mix,
        c[1] + (to[1] - c[1]) * mix,
        c[2] + (to[2] - c[2]) * mix,
        c[3],
    ]
}

/// Below this a force is not drawn (an arrow shorter than 0.1 mm is noise).
const MIN_ARROW_N: f64 = 0.01;

fn mat(p: &Pose) -> Mat4 {
    crate::hand::rig::pose_to_mat4(p)
}

/// A transform taking the unit primitive's +Y to `dir` with length `len`, radius `r`.
fn along(origin: DVec3, dir: DVec3, len: f64, r: f64) -> Mat4 {
    let d = dir.normalize_or(DVec3::Y).as_vec3();
    Mat4::from_scale_rotation_translation(
        Vec3::new(r as f32, len as f32, r as f32),
        Quat::from_rotation_arc(Vec3::Y, d),
        origin.as_vec3(),
    )
}

fn sphere(kind: OverlayKind, centre: DVec3, r: f64, colour: [f32; 4]) -> OverlayDraw {
    OverlayDraw {
        kind,
        primitive: Primitive::Sphere,
        model: Mat4::from_scale_rotation_translation(
            Vec3::splat(r as f32),
            Quat::IDENTITY,
            centre.as_vec3(),
        ),
        colour,
    }
}

/// Arrow from `origin` along `v` (metres): a shaft and a head, both in `colour`.
fn arrow(out: &mut Vec<OverlayDraw>, kind: OverlayKind, origin: DVec3, v: DVec3, colour: [f32; 4]) {
    let len = v.length();
    let head = (len * 0.3).min(0.008);
    let shaft = len - head;
    out.push(OverlayDraw {
        kind,
        primitive: Primitive::Cylinder,
        model: along(origin, v, shaft, 0.0012),
        colour,
    });
    out.push(OverlayDraw {
        kind,
        primitive: Primitive::Cone,
        model: along(origin + v.normalize() * shaft, v, head, 0.003),
        colour,
    });
}

impl FrameDesc {
    /// Fills `self` (reusing its vectors) with the frame for `record`. `hand_pose` is the
    /// IK'd hand (§4.5) for `binding.rig`; without it the hand is not drawn.
    pub fn build(
        &mut self,
        binding: &SceneBinding,
        record: &TickRecord,
        hand_pose: Option<&HandPose>,
        layers: &Layers,
    ) {
        self.objects.clear();
        self.overlays.clear();
        self.extra_hands.clear();
        self.light = binding.light;
        self.shadows = layers.shadows;
        self.clear_colour = [0.030, 0.035, 0.045, 1.0];
        self.hand = match (layers.hand, &binding.rig, hand_pose) {
            (true, Some(rig), Some(pose)) => {
                let mut hand = self.hand.take().unwrap_or_default();
                hand.set_pose(rig, pose);
                hand.material = Material::skin();
                hand.tint = confidence_tint(record, layers);
                hand.alpha = 1.0;
                Some(hand)
            }
            _ => None,
        };
        self.append_record(binding, record, layers, None);
    }

    /// The frame a review shows, IK included: take A's `a` (or the live record) with its
    /// hand on the compliant tips h̃ (eq 8–9); with `layers.ghost_hand`, a translucent cool
    /// ghost hand on the reference tips h (eq 5–7); and with `b`, take B's objects (not the
    /// shared ground), hand, ghost and overlays [`COMPARE_OFFSET_M`] along +X, tinted towards
    /// [`colours::COMPARE_B`]. `posers` keeps one IK solver per hand between frames.
    /// Without `b` and `ghost_hand` this is [`Self::build`] with the IK'd pose.
    pub fn build_takes(
        &mut self,
        binding: &SceneBinding,
        posers: &mut HandPosers,
        a: &TickRecord,
        b: Option<&TickRecord>,
        layers: &Layers,
    ) {
        let rig = binding.rig.as_ref().filter(|_| layers.hand);
        let pose_a = rig.map(|rig| posers.pose(0, rig, a, Tips::Compliant));
        self.build(binding, a, pose_a.as_ref(), layers);
        if let Some(rig) = rig {
            if layers.ghost_hand {
                let ghost = posers.pose(1, rig, a, Tips::Reference);
                self.push_hand(rig, &ghost, HandLook::Ghost, None);
            }
            if let Some(b) = b {
                let pose = posers.pose(2, rig, b, Tips::Compliant);
                self.push_hand(
                    rig,
                    &pose,
                    HandLook::TakeB(confidence_tint(b, layers)),
                    Some(compare_offset()),
                );
                if layers.ghost_hand {
                    let ghost = posers.pose(3, rig, b, Tips::Reference);
                    self.push_hand(rig, &ghost, HandLook::Ghost, Some(compare_offset()));
                }
            }
        }
        if let Some(b) = b {
            self.append_record(binding, b, layers, Some(compare_offset()));
        }
    }

    /// Appends a hand of `rig` in `pose` to [`Self::extra_hands`], moved by `offset`.
    fn push_hand(&mut self, rig: &HandRig, pose: &HandPose, look: HandLook, offset: Option<DVec3>) {
        let mut hand = HandDraw::default();
        hand.set_pose(rig, pose);
        if let Some(d) = offset {
            let t = Mat4::from_translation(d.as_vec3());
            for m in &mut hand.joint_matrices {
                *m = t * *m;
            }
        }
        match look {
            HandLook::Ghost => {
                let c = colours::GHOST_HAND;
                hand.material.base_colour = [c[0], c[1], c[2], 1.0];
                hand.alpha = colours::GHOST_HAND_ALPHA;
            }
            HandLook::TakeB(tint) => {
                hand.material.base_colour = towards(
                    hand.material.base_colour,
                    colours::COMPARE_B,
                    colours::COMPARE_B_MIX,
                );
                hand.tint = tint;
            }
        }
        self.extra_hands.push(hand);
    }

    /// Appends `record`'s objects and overlays. With `offset` (take B): moved by it, the
    /// ground left out (A's is shared) and object colours tinted towards B's.
    fn append_record(
        &mut self,
        binding: &SceneBinding,
        record: &TickRecord,
        layers: &Layers,
        offset: Option<DVec3>,
    ) {
        let (first_object, first_overlay) = (self.objects.len(), self.overlays.len());
        if layers.scene {
            for (i, o) in binding.objects.iter().enumerate().take(record.object_count) {
                if o.ground && (offset.is_some() || self.environment.is_some()) {
                    continue;
                }
                self.objects.push(ObjectDraw {
                    mesh: o.mesh,
                    model: mat(&record.objects[i]),
                    material: o.material,
                    casts_shadow: o.casts_shadow,
                });
            }
        }
        let out = &record.output;
        let n = out.n;
        let r = binding.proxy_radius;
        if layers.proxies {
            for p in &out.compliant[..n] {
                self.overlays
                    .push(sphere(OverlayKind::Proxy, p.translation, r, colours::PROXY));
            }
        }
        for i in 0..n {
            let Some(c) = out.contacts[i] else { continue };
            let f = out.wrenches[i].force;
            if layers.force_arrows && f.length() >= MIN_ARROW_N {
                arrow(
                    &mut self.overlays,
                    OverlayKind::ForceArrow,
                    c.point,
                    f * binding.arrow_m_per_n,
                    colours::FORCE_ARROW,
                );
            }
            if layers.friction_cones {
                let mu = binding.objects.get(c.object).map_or(0.5, |o| o.mu_static);
                let h = 0.015;
                // Apex at the contact, opening along the normal: the unit cone flipped.
                let m = along(c.point + c.normal * h, c.normal, h, h * mu)
                    * Mat4::from_scale(Vec3::new(1.0, -1.0, 1.0));
                self.overlays.push(OverlayDraw {
                    kind: OverlayKind::FrictionCone,
                    primitive: Primitive::Cone,
                    model: m,
                    colour: colours::FRICTION_CONE,
                });
            }
        }
        if layers.grasper_frame {
            let g = &out.grasper.pose;
            for (k, axis) in [DVec3::X, DVec3::Y, DVec3::Z].into_iter().enumerate() {
                let dir = g.rotation * axis;
                arrow(
                    &mut self.overlays,
                    OverlayKind::GrasperFrame,
                    g.translation,
                    dir * 0.03,
                    colours::AXES[k],
                );
            }
        }
        // Translucent overlays last (drawn after the opaque ones, without depth writes).
        if layers.ghosts {
            for p in &out.reference[..n] {
                self.overlays
                    .push(sphere(OverlayKind::Ghost, p.translation, r, colours::GHOST));
            }
        }
        if let Some(d) = offset {
            let t = Mat4::from_translation(d.as_vec3());
            for o in &mut self.objects[first_object..] {
                o.model = t * o.model;
                o.material.base_colour = towards(
                    o.material.base_colour,
                    colours::COMPARE_B,
                    colours::COMPARE_B_MIX,
                );
            }
            for o in &mut self.overlays[first_overlay..] {
                o.model = t * o.model;
            }
        }
    }
}

/// How an extra hand looks.
#[derive(Clone, Copy, Debug)]
enum HandLook {
    /// The ghost reference hand.
    Ghost,
    /// Take B's compliant hand, with this confidence tint.
    TakeB(f32),
}

/// The hand's pull towards the confidence colour for `record`.
fn confidence_tint(record: &TickRecord, layers: &Layers) -> f32 {
    if layers.confidence_tint {
        (record.output.confidence.clamp(0.0, 1.0) * 0.7) as f32
    } else {
        0.0
    }
}
