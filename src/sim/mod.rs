//! The simulated world of the paper's user study (§6.2): scenes read from TOML files and
//! their rigid bodies in rapier3d, which the fingertip forces of eq 10 push around.
//!
//! * [`scene`]: the file format (documented in `assets/scenes/README.md`) and its checks.
//! * [`assets`]: each object's mesh, BVH and colliders, built once per scene and shared by
//!   the world, the grasp pipeline and the renderer.
//! * [`shape`]: each shape as an exact proxy mesh and as rapier colliders.
//! * [`world`]: bodies, loads from the fingertips, the fixed step, contact forces.
//!
//! Object indices are shared by [`Scene::objects`] and [`World::objects`]; index 0 is
//! always the ground ([`GROUND_INDEX`]).

pub mod assets;
pub mod scene;
mod schema;
pub mod shape;
pub mod world;

pub use assets::{ObjectAssets, SceneAssets};
pub use scene::{
    BodyKind, Friction, GROUND_INDEX, GROUND_NAME, ObjectSpec, Part, Scene, SceneError, ShapeSpec,
    Task, TaskKind,
};
pub use world::{SimObject, World};

use crate::geom::MeshError;
use crate::geom::shapes::ShapeError;

/// Why a world could not be built from a (valid) scene.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    #[error("{scene}: object `{object}`: {source}")]
    Object {
        scene: String,
        object: String,
        source: Box<SimError>,
    },
    #[error(transparent)]
    Shape(ShapeError),
    #[error(transparent)]
    Mesh(MeshError),
    #[error("{0}")]
    Collider(String),
    #[error(
        "{scene}: {objects} objects, but the scene assets given ({assets}) hold {built}; build \
         the assets from this scene (SceneAssets::build)"
    )]
    AssetsMismatch {
        scene: String,
        objects: usize,
        assets: String,
        built: usize,
    },
}
