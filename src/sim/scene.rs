//! Validated scenes: the objects of one of the paper's tasks (§6.2) and what to do with them.
//!
//! A scene comes from a TOML file (schema: `assets/scenes/README.md`). Everything a user can
//! get wrong is reported as one line `file:line:col: what is wrong; how to fix it`, because
//! scene files are edited by hand between study sessions and a panic or a vague message
//! would cost a session. [`Scene::from_toml`] never panics.
//!
//! The ground is always object 0 ([`GROUND_INDEX`], named [`GROUND_NAME`]): a fixed, thin box
//! whose top face is `y = 0`. It is a real object with a mesh (not an infinite plane) so the
//! soft-finger proxies can touch it like anything else, e.g. to scratch it (Task 2).

use super::schema::{RawFriction, RawGround, RawObject, RawScene, RawShape, RawTask, RawTaskKind};
use crate::math::Pose;
use crate::types::{HandShape, Morphology};
use glam::{DQuat, DVec3, EulerRot};
use std::path::{Path, PathBuf};
use toml::Spanned;

/// Index of the implicit ground in [`Scene::objects`] (and in `World::objects`).
pub const GROUND_INDEX: usize = 0;
/// Reserved object name of the ground.
pub const GROUND_NAME: &str = "ground";

/// Why a scene file was refused. Every message is one line starting with the file name.
#[derive(Debug, thiserror::Error)]
pub enum SceneError {
    #[error("{path}: cannot read the scene file ({message}); check the path")]
    Read { path: String, message: String },
    /// TOML syntax or schema (unknown field, wrong type, missing field).
    #[error("{path}:{line}:{column}: {message}")]
    Syntax {
        path: String,
        line: usize,
        column: usize,
        message: String,
    },
    /// The file parses but describes something impossible; `location` is `file:line:col`
    /// when the offending value is known, else just `file`.
    #[error("{location}: {message}")]
    Invalid { location: String, message: String },
}

/// Whether the physics moves an object. Fixed objects (ground, platforms, slabs) are still
/// touched by fingertips and still report contact forces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BodyKind {
    Dynamic,
    Fixed,
}

/// Coulomb friction of an object's surface against fingertips and other objects.
///
/// The soft-finger proxy (§4.3) distinguishes sticking (`static_mu`) from sliding
/// (`dynamic_mu`) and resists twist about the normal with `torsional · μ` (dimensionless,
/// as `grasp::proxy::ProxyParams::torsion`). Rapier has one coefficient, so rigid–rigid
/// contacts use `dynamic_mu` (see `sim::world`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Friction {
    pub static_mu: f64,
    pub dynamic_mu: f64,
    pub torsional: f64,
}

impl Friction {
    /// Default for objects: high enough that two soft fingertips hold a 300 g block at
    /// moderate grip force (Task 1 lifts 100 g and 300 g blocks).
    pub const OBJECT: Friction = Friction {
        static_mu: 0.9,
        dynamic_mu: 0.7,
        torsional: 0.5,
    };
    /// Default for the ground: a table top.
    pub const GROUND: Friction = Friction {
        static_mu: 0.6,
        dynamic_mu: 0.5,
        torsional: 0.5,
    };
}

/// A primitive or mesh, in the part's frame. Lengths in metres.
#[derive(Clone, Debug, PartialEq)]
pub enum ShapeSpec {
    /// Centred box.
    Box {
        half_extents: DVec3,
    },
    Sphere {
        radius: f64,
    },
    /// Along local Y; total height `2·(half_height + radius)`.
    Capsule {
        radius: f64,
        half_height: f64,
    },
    /// Along local Y; total height `2·half_height`.
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    /// The paper's concave hourglass (Task 4): 10 cm tall, centred, 4 cm waist, 8 cm ends.
    Hourglass,
    /// The chess pawn (Task 4): ~5 cm tall, standing on local `y = 0`.
    Pawn,
    /// A mesh file (OBJ, glTF, GLB); `path` is already resolved against the scene file's
    /// folder; vertices are multiplied by `scale`.
    Mesh {
        path: PathBuf,
        scale: f64,
    },
}

/// One shape of a compound object, placed in the object's frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Part {
    pub shape: ShapeSpec,
    pub offset: Pose,
}

#[derive(Clone, Debug, PartialEq)]
pub struct ObjectSpec {
    pub name: String,
    pub body: BodyKind,
    /// One rigid body made of all parts (a hammer is a handle and a head).
    pub parts: Vec<Part>,
    /// Total mass (dynamic objects); 0 for fixed objects, which have no mass.
    pub mass_kg: f64,
    pub friction: Friction,
    pub restitution: f64,
    /// Initial pose of the object frame in the world.
    pub pose: Pose,
    /// Linear RGB in [0, 1]. Task 1 tells the mass by colour and size before contact.
    pub colour: [f32; 3],
}

/// The paper's tasks (§6.2). Task 4 (hourglass, pawn) is a `Lift` with adaptive shaping.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TaskKind {
    /// Grasp, lift to `lift_height_m`, hold `hold_s`, put back (Tasks 1 and 4).
    Lift,
    /// Scratch `surface` as lightly as possible with one fingertip for at least `hold_s`
    /// (Task 2).
    Scratch,
    /// Grasp a target and tap it once on `platform` (Task 3).
    Tap,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Task {
    pub kind: TaskKind,
    /// Dynamic objects to act on, in trial order (Task 1 alternates 100 g and 300 g).
    pub targets: Vec<String>,
    /// Height to lift to, above the start (default 0.10 m).
    pub lift_height_m: f64,
    /// Lift: time to hold at height; scratch: minimum contact duration (default 1 s, the
    /// paper's "at least 1 second").
    pub hold_s: f64,
    /// Scratch: the object to scratch.
    pub surface: Option<String>,
    /// Tap: the fixed object to tap on.
    pub platform: Option<String>,
    /// Authored pre-shapes θ per hand (`[[task.preshape]]`); hands without one use θ_d.
    pub preshapes: Vec<(Morphology, HandShape)>,
}

impl Task {
    /// θ for `hand` on this task: the scene's pre-shape, else the morphology's θ_d. It is also
    /// the prior mean of adaptation (eq 18), so GPR shaping starts from it.
    pub fn shape_for(&self, hand: Morphology) -> HandShape {
        self.preshapes
            .iter()
            .find(|(m, _)| *m == hand)
            .map_or_else(|| hand.default_shape(), |(_, s)| *s)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Scene {
    pub name: String,
    pub description: String,
    /// The file it was read from (messages and relative paths).
    pub source: PathBuf,
    /// Hand morphologies this scene is meant for; the first is the default.
    pub hands: Vec<Morphology>,
    /// m/s², default `(0, −9.81, 0)`.
    pub gravity: DVec3,
    /// Object 0 is the ground ([`GROUND_INDEX`]); the file's objects follow in file order.
    pub objects: Vec<ObjectSpec>,
    pub task: Task,
}

const DEFAULT_COLOUR: [f32; 3] = [0.7, 0.7, 0.7];
const GROUND_COLOUR: [f32; 3] = [0.35, 0.37, 0.4];
const GROUND_HALF_SIZE_M: [f64; 2] = [1.0, 1.0];
const GROUND_THICKNESS_M: f64 = 0.05;

impl Scene {
    /// Reads and validates a scene file.
    pub fn load(path: &Path) -> Result<Scene, SceneError> {
        let text = std::fs::read_to_string(path).map_err(|e| SceneError::Read {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Scene::from_toml(&text, path)
    }

    /// Parses and validates scene text; `origin` names the file in messages and anchors
    /// relative mesh paths.
    pub fn from_toml(text: &str, origin: &Path) -> Result<Scene, SceneError> {
        let raw: RawScene = toml::from_str(text).map_err(|e| {
            let (line, column) = e.span().map(|s| line_col(text, s.start)).unwrap_or((1, 1));
            SceneError::Syntax {
                path: origin.display().to_string(),
                line,
                column,
                message: one_line(e.message()),
            }
        })?;
        Checker { text, origin }.scene(raw)
    }

    /// Index of the object called `name` (the ground is `"ground"`, index 0).
    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// The default hand (the first listed).
    pub fn default_hand(&self) -> Morphology {
        self.hands[0]
    }
}

/// 1-based line and column (in characters) of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[start..].chars().count() + 1)
}

fn one_line(s: &str) -> String {
    s.split_whitespace().collect::<Vec<_>>().join(" ")
}

/// Builds validated values, turning every problem into a located [`SceneError::Invalid`].
struct Checker<'a> {
    text: &'a str,
    origin: &'a Path,
}

type Check<T> = Result<T, SceneError>;

impl Checker<'_> {
    fn at(&self, span: Option<usize>, message: impl Into<String>) -> SceneError {
        let file = self.origin.display();
        let location = match span {
            Some(offset) => {
                let (l, c) = line_col(self.text, offset);
                format!("{file}:{l}:{c}")
            }
            None => file.to_string(),
        };
        SceneError::Invalid {
            location,
            message: message.into(),
        }
    }

    fn scene(&self, raw: RawScene) -> Check<Scene> {
        let hands = self.hands(&raw.hands)?;
        let gravity = DVec3::from_array(raw.gravity.unwrap_or([0.0, -9.81, 0.0]));
        if !gravity.is_finite() {
            return Err(self.at(None, "gravity must be three finite numbers in m/s²"));
        }
        let mut objects = vec![self.ground(raw.ground.as_ref())?];
        for o in &raw.objects {
            let spec = self.object(o)?;
            if objects.iter().any(|p: &ObjectSpec| p.name == spec.name) {
                return Err(self.at(
                    Some(o.name.span().start),
                    format!(
                        "object name `{}` is used twice (`ground` is reserved for the implicit ground); give each object a unique name",
                        spec.name
                    ),
                ));
            }
            objects.push(spec);
        }
        let task = self.task(&raw.task, &objects)?;
        Ok(Scene {
            name: raw.name,
            description: raw.description,
            source: self.origin.to_path_buf(),
            hands,
            gravity,
            objects,
            task,
        })
    }

    fn hands(&self, raw: &Spanned<Vec<Spanned<String>>>) -> Check<Vec<Morphology>> {
        if raw.get_ref().is_empty() {
            return Err(self.at(
                Some(raw.span().start),
                "`hands` is empty; list at least one of human, tripod, claw, pinch, finger (the first is the default)",
            ));
        }
        let mut hands = Vec::new();
        for h in raw.get_ref() {
            let m: Morphology = h.get_ref().parse().map_err(|_| {
                self.at(
                    Some(h.span().start),
                    format!(
                        "unknown hand `{}`; use one of human, tripod, claw, pinch, finger",
                        h.get_ref()
                    ),
                )
            })?;
            if hands.contains(&m) {
                return Err(self.at(
                    Some(h.span().start),
                    format!("hand `{}` is listed twice; list each once", m.name()),
                ));
            }
            hands.push(m);
        }
        Ok(hands)
    }

    fn ground(&self, raw: Option<&RawGround>) -> Check<ObjectSpec> {
        let (half, thickness, friction, restitution, colour) = match raw {
            None => (
                GROUND_HALF_SIZE_M,
                GROUND_THICKNESS_M,
                Friction::GROUND,
                0.0,
                GROUND_COLOUR,
            ),
            Some(g) => {
                let half = match &g.half_size_m {
                    Some(h) => {
                        let v = *h.get_ref();
                        if !v.iter().all(|x| x.is_finite() && *x > 0.0) {
                            return Err(self.at(
                                Some(h.span().start),
                                "ground.half_size_m must be two positive lengths in metres (x, z)",
                            ));
                        }
                        v
                    }
                    None => GROUND_HALF_SIZE_M,
                };
                let thickness = match &g.thickness_m {
                    Some(t) => self.positive(t, "ground.thickness_m", "metres")?,
                    None => GROUND_THICKNESS_M,
                };
                (
                    half,
                    thickness,
                    self.friction(g.friction.as_ref(), Friction::GROUND)?,
                    self.restitution(g.restitution.as_ref())?,
                    self.colour(g.colour, GROUND_COLOUR, None)?,
                )
            }
        };
        let h = DVec3::new(half[0], 0.5 * thickness, half[1]);
        Ok(ObjectSpec {
            name: GROUND_NAME.to_owned(),
            body: BodyKind::Fixed,
            parts: vec![Part {
                shape: ShapeSpec::Box { half_extents: h },
                offset: Pose::IDENTITY,
            }],
            mass_kg: 0.0,
            friction,
            restitution,
            // Top face at y = 0.
            pose: Pose::from_translation(DVec3::new(0.0, -h.y, 0.0)),
            colour,
        })
    }

    fn object(&self, o: &RawObject) -> Check<ObjectSpec> {
        let name = o.name.get_ref().trim().to_owned();
        let here = Some(o.name.span().start);
        if name.is_empty() {
            return Err(self.at(here, "object name is empty; give the object a name"));
        }
        let body = match o.body {
            super::schema::RawBody::Dynamic => BodyKind::Dynamic,
            super::schema::RawBody::Fixed => BodyKind::Fixed,
        };
        let mass_kg = match (body, &o.mass_kg) {
            (BodyKind::Dynamic, Some(m)) => self.positive(m, "mass_kg", "kilograms")?,
            (BodyKind::Dynamic, None) => {
                return Err(self.at(
                    here,
                    format!("dynamic object `{name}` needs `mass_kg` (kilograms, > 0)"),
                ));
            }
            (BodyKind::Fixed, Some(m)) => {
                return Err(self.at(
                    Some(m.span().start),
                    format!(
                        "fixed object `{name}` cannot have a mass; remove `mass_kg` or set `body = \"dynamic\"`"
                    ),
                ));
            }
            (BodyKind::Fixed, None) => 0.0,
        };
        let pose = self.pose(o.position, o.rotation_deg, here, &name)?;
        let mut parts = Vec::new();
        match (&o.shape, o.parts.is_empty()) {
            (Some(s), true) => parts.push(Part {
                shape: self.shape(s, here, &name)?,
                offset: Pose::IDENTITY,
            }),
            (None, false) => {
                for p in &o.parts {
                    parts.push(Part {
                        shape: self.shape(&p.shape, here, &name)?,
                        offset: self.pose(p.position, p.rotation_deg, here, &name)?,
                    });
                }
            }
            (Some(_), false) => {
                return Err(self.at(
                    here,
                    format!(
                        "object `{name}` has both `shape` and `[[object.part]]`; use `shape` for one shape or parts for a compound, not both"
                    ),
                ));
            }
            (None, true) => {
                return Err(self.at(
                    here,
                    format!(
                        "object `{name}` has no shape; add `shape = {{ type = \"box\", half_extents = [...] }}` or `[[object.part]]` tables"
                    ),
                ));
            }
        }
        Ok(ObjectSpec {
            name,
            body,
            parts,
            mass_kg,
            friction: self.friction(o.friction.as_ref(), Friction::OBJECT)?,
            restitution: self.restitution(o.restitution.as_ref())?,
            pose,
            colour: self.colour(o.colour, DEFAULT_COLOUR, here)?,
        })
    }

    fn pose(
        &self,
        position: [f64; 3],
        rotation_deg: [f64; 3],
        here: Option<usize>,
        name: &str,
    ) -> Check<Pose> {
        let t = DVec3::from_array(position);
        let r = DVec3::from_array(rotation_deg);
        if !t.is_finite() || !r.is_finite() {
            return Err(self.at(
                here,
                format!("object `{name}`: position and rotation_deg must be finite numbers"),
            ));
        }
        let r = r * (std::f64::consts::PI / 180.0);
        Ok(Pose::new(
            DQuat::from_euler(EulerRot::XYZ, r.x, r.y, r.z).normalize(),
            t,
        ))
    }

    fn shape(&self, s: &RawShape, here: Option<usize>, name: &str) -> Check<ShapeSpec> {
        let bad = |what: &str| {
            self.at(
                here,
                format!("object `{name}`: {what} must be a positive finite length in metres"),
            )
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        Ok(match s {
            RawShape::Box { half_extents } => {
                if !half_extents.iter().all(|&v| pos(v)) {
                    return Err(bad("every box half_extents value"));
                }
                ShapeSpec::Box {
                    half_extents: DVec3::from_array(*half_extents),
                }
            }
            RawShape::Sphere { radius } => {
                if !pos(*radius) {
                    return Err(bad("sphere radius"));
                }
                ShapeSpec::Sphere { radius: *radius }
            }
            RawShape::Capsule {
                radius,
                half_height,
            } => {
                if !(pos(*radius) && half_height.is_finite() && *half_height >= 0.0) {
                    return Err(bad("capsule radius (and half_height ≥ 0)"));
                }
                ShapeSpec::Capsule {
                    radius: *radius,
                    half_height: *half_height,
                }
            }
            RawShape::Cylinder {
                radius,
                half_height,
            } => {
                if !pos(*radius) || !pos(*half_height) {
                    return Err(bad("cylinder radius and half_height"));
                }
                ShapeSpec::Cylinder {
                    radius: *radius,
                    half_height: *half_height,
                }
            }
            RawShape::Hourglass => ShapeSpec::Hourglass,
            RawShape::Pawn => ShapeSpec::Pawn,
            RawShape::Mesh { path, scale } => {
                if !pos(*scale) {
                    return Err(self.at(
                        here,
                        format!("object `{name}`: mesh scale must be a positive finite number"),
                    ));
                }
                let dir = self.origin.parent().unwrap_or(Path::new(""));
                let full = dir.join(path);
                if !full.is_file() {
                    return Err(self.at(
                        here,
                        format!(
                            "object `{name}`: mesh file {} not found; mesh paths are relative to the scene file's folder",
                            full.display()
                        ),
                    ));
                }
                ShapeSpec::Mesh {
                    path: full,
                    scale: *scale,
                }
            }
        })
    }

    fn positive(&self, v: &Spanned<f64>, what: &str, unit: &str) -> Check<f64> {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(self.at(
                Some(v.span().start),
                format!("{what} must be a positive finite number of {unit}, got {x}"),
            ))
        }
    }

    fn friction(&self, raw: Option<&RawFriction>, default: Friction) -> Check<Friction> {
        let Some(f) = raw else {
            return Ok(default);
        };
        let s = *f.static_mu.get_ref();
        let d = *f.dynamic_mu.get_ref();
        let t = f
            .torsional
            .as_ref()
            .map_or(default.torsional, |t| *t.get_ref());
        let ok = |x: f64| x.is_finite() && x >= 0.0;
        if !ok(s) || !ok(d) || !ok(t) {
            return Err(self.at(
                Some(f.static_mu.span().start),
                "friction coefficients must be finite and ≥ 0",
            ));
        }
        if d > s {
            return Err(self.at(
                Some(f.dynamic_mu.span().start),
                format!(
                    "dynamic friction {d} exceeds static friction {s}; sliding friction must not exceed sticking friction"
                ),
            ));
        }
        Ok(Friction {
            static_mu: s,
            dynamic_mu: d,
            torsional: t,
        })
    }

    fn restitution(&self, raw: Option<&Spanned<f64>>) -> Check<f64> {
        let Some(r) = raw else {
            return Ok(0.0);
        };
        let x = *r.get_ref();
        if (0.0..=1.0).contains(&x) {
            Ok(x)
        } else {
            Err(self.at(
                Some(r.span().start),
                format!("restitution must be in [0, 1], got {x}"),
            ))
        }
    }

    fn colour(
        &self,
        raw: Option<[f32; 3]>,
        default: [f32; 3],
        here: Option<usize>,
    ) -> Check<[f32; 3]> {
        let c = raw.unwrap_or(default);
        if c.iter().all(|x| (0.0..=1.0).contains(x)) {
            Ok(c)
        } else {
            Err(self.at(here, "colour must be three numbers in [0, 1] (linear RGB)"))
        }
    }

    fn task(&self, t: &RawTask, objects: &[ObjectSpec]) -> Check<Task> {
        let kind = match t.kind {
            RawTaskKind::Lift => TaskKind::Lift,
            RawTaskKind::Scratch => TaskKind::Scratch,
            RawTaskKind::Tap => TaskKind::Tap,
        };
        let find = |n: &Spanned<String>, role: &str| -> Check<&ObjectSpec> {
            objects
                .iter()
                .find(|o| o.name == *n.get_ref())
                .ok_or_else(|| {
                    let names: Vec<&str> = objects.iter().map(|o| o.name.as_str()).collect();
                    self.at(
                        Some(n.span().start),
                        format!(
                            "task {role} `{}` is not an object of this scene; use one of: {}",
                            n.get_ref(),
                            names.join(", ")
                        ),
                    )
                })
        };
        let mut targets = Vec::new();
        for n in &t.targets {
            let o = find(n, "target")?;
            if o.body != BodyKind::Dynamic {
                return Err(self.at(
                    Some(n.span().start),
                    format!(
                        "task target `{}` is fixed; targets are moved by the hand, so they must be dynamic",
                        o.name
                    ),
                ));
            }
            targets.push(o.name.clone());
        }
        if kind != TaskKind::Scratch && targets.is_empty() {
            return Err(self.at(
                None,
                "the lift/tap task needs `targets = [\"object name\", ...]` naming dynamic objects",
            ));
        }
        let surface = match (&t.surface, kind) {
            (Some(s), _) => Some(find(s, "surface")?.name.clone()),
            (None, TaskKind::Scratch) => {
                return Err(self.at(
                    None,
                    "a scratch task needs `surface = \"object name\"` (the ground works too)",
                ));
            }
            (None, _) => None,
        };
        let platform = match (&t.platform, kind) {
            (Some(p), _) => {
                let o = find(p, "platform")?;
                if o.body != BodyKind::Fixed {
                    return Err(self.at(
                        Some(p.span().start),
                        format!(
                            "tap platform `{}` must be a fixed object; set `body = \"fixed\"` on it",
                            o.name
                        ),
                    ));
                }
                Some(o.name.clone())
            }
            (None, TaskKind::Tap) => {
                return Err(self.at(
                    None,
                    "a tap task needs `platform = \"object name\"` (a fixed object to tap on)",
                ));
            }
            (None, _) => None,
        };
        let lift_height_m = match &t.lift_height_m {
            Some(h) => self.positive(h, "task.lift_height_m", "metres")?,
            None => 0.10,
        };
        let hold_s = match &t.hold_s {
            Some(h) if h.get_ref().is_finite() && *h.get_ref() >= 0.0 => *h.get_ref(),
            Some(h) => {
                return Err(self.at(
                    Some(h.span().start),
                    "task.hold_s must be a finite number of seconds ≥ 0",
                ));
            }
            None => 1.0,
        };
        let mut preshapes: Vec<(Morphology, HandShape)> = Vec::new();
        for p in &t.preshape {
            let here = Some(p.hand.span().start);
            let hand: Morphology = p.hand.get_ref().parse().map_err(|_| {
                self.at(
                    here,
                    format!(
                        "unknown hand `{}` in task.preshape; use one of human, tripod, claw, pinch, finger",
                        p.hand.get_ref()
                    ),
                )
            })?;
            if preshapes.iter().any(|(m, _)| *m == hand) {
                return Err(self.at(
                    here,
                    format!("two task.preshape entries for `{hand}`; keep one"),
                ));
            }
            let mut shape = hand.default_shape();
            let n = shape.n;
            let fields: [(&Option<Spanned<Vec<f64>>>, &str); 4] = [
                (&p.phi_deg, "phi_deg"),
                (&p.sigma, "sigma"),
                (&p.rho_m, "rho_m"),
                (&p.z_m, "z_m"),
            ];
            for (k, (field, name)) in fields.into_iter().enumerate() {
                let Some(v) = field else { continue };
                let values = v.get_ref();
                if values.len() != n || values.iter().any(|x| !x.is_finite()) {
                    return Err(self.at(
                        Some(v.span().start),
                        format!(
                            "task.preshape.{name} for `{hand}` needs {n} finite numbers (one per finger: {}), got {}",
                            hand.finger_names().join(", "),
                            values.len()
                        ),
                    ));
                }
                if k == 1 && values.iter().any(|&x| x <= 0.0) {
                    return Err(self.at(
                        Some(v.span().start),
                        "task.preshape.sigma must be positive (the share of the aperture each fingertip moves)",
                    ));
                }
                for (f, &x) in shape.fingers.iter_mut().zip(values) {
                    match k {
                        0 => f.phi = x.to_radians(),
                        1 => f.sigma = x,
                        2 => f.rho = x,
                        _ => f.z = x,
                    }
                }
            }
            preshapes.push((hand, shape));
        }
        Ok(Task {
            kind,
            targets,
            lift_height_m,
            hold_s,
            surface,
            platform,
            preshapes,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const MIN: &str = r#"
name = "t"
hands = ["pinch"]
[[object]]
name = "b"
mass_kg = 0.1
position = [0, 0.05, 0]
shape = { type = "box", half_extents = [0.025, 0.025, 0.025] }
[task]
kind = "lift"
targets = ["b"]
"#;

    #[test]
    fn minimal_scene_gets_defaults_and_ground_first() {
        let s = Scene::from_toml(MIN, Path::new("m.toml")).unwrap();
        assert_eq!(s.objects.len(), 2);
        assert_eq!(s.objects[GROUND_INDEX].name, GROUND_NAME);
        assert_eq!(s.objects[1].friction, Friction::OBJECT);
        assert_eq!(s.gravity, DVec3::new(0.0, -9.81, 0.0));
        assert_eq!(s.task.lift_height_m, 0.10);
        assert_eq!(s.default_hand(), Morphology::Pinch);
    }

    #[test]
    fn line_col_counts_characters() {
        assert_eq!(line_col("ab\ncdé\nx", 8), (3, 1));
        assert_eq!(line_col("ab\ncd", 4), (2, 2));
        assert_eq!(line_col("", 10), (1, 1));
    }

    #[test]
    fn rotation_is_xyz_euler_in_degrees() {
        let text = MIN.replace("position = [0, 0.05, 0]", "rotation_deg = [0, 90, 0]");
        let s = Scene::from_toml(&text, Path::new("m.toml")).unwrap();
        let x = s.objects[1].pose.transform_vector(DVec3::X);
        assert!((x - DVec3::new(0.0, 0.0, -1.0)).length() < 1e-12, "{x}");
    }
}
