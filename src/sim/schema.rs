//! The scene file as written (TOML), before validation.
//!
//! These types mirror `assets/scenes/README.md` field by field. They are kept apart from
//! the validated [`super::scene::Scene`] so that serde does the syntax and schema checks
//! (`deny_unknown_fields` catches a misspelt `mas_kg` with its line and column) while the
//! semantic checks (positive mass, known hands, targets that exist) live in one place and
//! can say how to fix the file. Fields whose *values* are checked later are `Spanned`, so
//! those messages can point at the line too.

use serde::Deserialize;
use toml::Spanned;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawScene {
    pub name: String,
    #[serde(default)]
    pub description: String,
    pub hands: Spanned<Vec<Spanned<String>>>,
    pub gravity: Option<[f64; 3]>,
    pub ground: Option<RawGround>,
    #[serde(default, rename = "object")]
    pub objects: Vec<RawObject>,
    pub task: RawTask,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawGround {
    pub half_size_m: Option<Spanned<[f64; 2]>>,
    pub thickness_m: Option<Spanned<f64>>,
    pub friction: Option<RawFriction>,
    pub restitution: Option<Spanned<f64>>,
    pub colour: Option<[f32; 3]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawObject {
    pub name: Spanned<String>,
    #[serde(default)]
    pub body: RawBody,
    pub mass_kg: Option<Spanned<f64>>,
    #[serde(default)]
    pub position: [f64; 3],
    #[serde(default)]
    pub rotation_deg: [f64; 3],
    pub colour: Option<[f32; 3]>,
    pub friction: Option<RawFriction>,
    pub restitution: Option<Spanned<f64>>,
    /// Shorthand for a single part at the object's origin.
    pub shape: Option<RawShape>,
    #[serde(default, rename = "part")]
    pub parts: Vec<RawPart>,
}

#[derive(Debug, Default, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawBody {
    #[default]
    Dynamic,
    Fixed,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPart {
    pub shape: RawShape,
    #[serde(default)]
    pub position: [f64; 3],
    #[serde(default)]
    pub rotation_deg: [f64; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "type", rename_all = "lowercase", deny_unknown_fields)]
pub(crate) enum RawShape {
    Box {
        half_extents: [f64; 3],
    },
    Sphere {
        radius: f64,
    },
    Capsule {
        radius: f64,
        half_height: f64,
    },
    Cylinder {
        radius: f64,
        half_height: f64,
    },
    Hourglass,
    Pawn,
    Mesh {
        path: String,
        #[serde(default = "one")]
        scale: f64,
    },
}

fn one() -> f64 {
    1.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawFriction {
    #[serde(rename = "static")]
    pub static_mu: Spanned<f64>,
    #[serde(rename = "dynamic")]
    pub dynamic_mu: Spanned<f64>,
    pub torsional: Option<Spanned<f64>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawTask {
    pub kind: RawTaskKind,
    #[serde(default)]
    pub targets: Vec<Spanned<String>>,
    pub lift_height_m: Option<Spanned<f64>>,
    pub hold_s: Option<Spanned<f64>>,
    pub surface: Option<Spanned<String>>,
    pub platform: Option<Spanned<String>>,
    #[serde(default)]
    pub preshape: Vec<RawPreshape>,
}

/// `[[task.preshape]]`: the animator's θ for one hand on this scene (eq 5–7 parameters).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(crate) struct RawPreshape {
    pub hand: Spanned<String>,
    pub phi_deg: Option<Spanned<Vec<f64>>>,
    pub sigma: Option<Spanned<Vec<f64>>>,
    pub rho_m: Option<Spanned<Vec<f64>>>,
    pub z_m: Option<Spanned<Vec<f64>>>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "lowercase")]
pub(crate) enum RawTaskKind {
    Lift,
    Scratch,
    Tap,
}
