//! Triangle meshes and the exact sphere/point–mesh queries the proxies need.
//!
//! `mesh` holds validated indexed triangle meshes; `shapes` generates closed procedural
//! meshes at any resolution; `load` reads OBJ and glTF/GLB files; `bvh` builds an obvhs BVH
//! per mesh and adds the queries obvhs lacks (closest point, sphere overlap, swept sphere).

pub mod bvh;
pub mod load;
pub mod mesh;
pub mod query;
pub mod shapes;

pub use bvh::MeshBvh;
pub use mesh::{MeshError, TriMesh};
