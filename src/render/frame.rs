//! The frame description: everything one frame draws, built from snapshot data only
//! (a `TickRecord`, the scene's meshes and materials, the rig and its IK'd pose), so the
//! renderer never touches `sim` or `rt` internals (DESIGN §2).

use super::material::Material;
use super::uniforms::Light;
use crate::hand::{HandPose, HandRig};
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
        }
    }
}

impl Layers {
    /// Every layer on.
    pub fn all() -> Self {
        Self {
            grasper_frame: true,
            friction_cones: true,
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
                other => {
                    return Err(format!(
                        "unknown layer `{other}`; layers: scene, hand, shadows, ghosts, proxies, arrows, frame, cones, tint, all"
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

#[derive(Clone, Debug, Default)]
pub struct HandDraw {
    /// Joint world matrix · inverse bind matrix, per joint (linear blend skinning).
    pub joint_matrices: Vec<Mat4>,
    pub material: Material,
    /// 0..1 pull towards [`colours::CONFIDENCE_TINT`].
    pub tint: f32,
}

/// One frame to draw.
#[derive(Clone, Debug, Default)]
pub struct FrameDesc {
    pub objects: Vec<ObjectDraw>,
    pub hand: Option<HandDraw>,
    pub overlays: Vec<OverlayDraw>,
    pub light: Light,
    pub shadows: bool,
    /// Linear RGBA background.
    pub clear_colour: [f32; 4],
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
        self.light = binding.light;
        self.shadows = layers.shadows;
        self.clear_colour = [0.030, 0.035, 0.045, 1.0];
        if layers.scene {
            for (i, o) in binding.objects.iter().enumerate().take(record.object_count) {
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
        self.hand = match (layers.hand, &binding.rig, hand_pose) {
            (true, Some(rig), Some(pose)) => {
                let mut hand = self.hand.take().unwrap_or_default();
                let mut worlds = Vec::with_capacity(rig.joints.len());
                rig.joint_world_poses(pose, &mut worlds);
                hand.joint_matrices.clear();
                hand.joint_matrices.extend(
                    worlds
                        .iter()
                        .zip(&rig.mesh.inverse_bind)
                        .map(|(w, ib)| mat(w) * *ib),
                );
                hand.material = Material::skin();
                hand.tint = if layers.confidence_tint {
                    (out.confidence.clamp(0.0, 1.0) * 0.7) as f32
                } else {
                    0.0
                };
                Some(hand)
            }
            _ => None,
        };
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
    }
}
