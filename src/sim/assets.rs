//! The geometry of a scene, built once per scene and shared.
//!
//! Every object needs three things that are slow to make and never change: its validated
//! proxy mesh (loaded, scaled, parts merged), that mesh's BVH for the soft-finger proxies'
//! exact queries (§4.3), and rapier collider pieces (primitives, lathe frusta, a convex hull
//! or a VHACD decomposition, which takes seconds for a scanned mesh). The rapier world, the
//! grasp pipeline and the renderer all want them, and a live session with a window used to
//! build them twice (a second `World` only to upload meshes). [`SceneAssets::build`] makes
//! them once; the result sits behind an `Arc`, [`World::with_assets`](super::World::with_assets)
//! builds rapier bodies from it (cheap: shapes are reference-counted), the pipeline receives
//! the same `Arc<MeshBvh>` per object, and the app turns it into the renderer's mesh list.

use super::SimError;
use super::scene::Scene;
use super::shape::{collider_shapes, proxy_mesh};
use crate::geom::{MeshBvh, TriMesh};
use crate::math::Pose;
use rapier3d_f64::prelude::SharedShape;
use std::cell::Cell;
use std::sync::Arc;
use std::sync::atomic::{AtomicUsize, Ordering};

/// One object's geometry, in the object frame.
#[derive(Clone)]
pub struct ObjectAssets {
    /// The exact surface (validated, parts merged) and its BVH: what the proxies touch and
    /// what the renderer draws ([`MeshBvh::mesh`]).
    pub bvh: Arc<MeshBvh>,
    /// Rigid-body contact geometry: each piece with its part's offset in the object frame.
    pub colliders: Vec<(Pose, SharedShape)>,
}

impl ObjectAssets {
    pub fn mesh(&self) -> &TriMesh {
        self.bvh.mesh()
    }
}

impl std::fmt::Debug for ObjectAssets {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ObjectAssets")
            .field("mesh", &self.bvh.mesh().source_name)
            .field("triangles", &self.bvh.mesh().triangles.len())
            .field("colliders", &self.colliders.len())
            .finish()
    }
}

/// Every object's [`ObjectAssets`], in scene index order (index 0 the ground).
#[derive(Debug)]
pub struct SceneAssets {
    /// The scene file they were built from (for error messages).
    pub source: String,
    objects: Vec<ObjectAssets>,
}

static BUILDS: AtomicUsize = AtomicUsize::new(0);
thread_local! {
    static THREAD_BUILDS: Cell<usize> = const { Cell::new(0) };
}

impl SceneAssets {
    /// Builds every object's mesh, BVH and colliders. Allocates and may take seconds (VHACD
    /// of a scanned mesh): call it once per scene, off the real-time thread, and share it.
    pub fn build(scene: &Scene) -> Result<Arc<SceneAssets>, SimError> {
        let source = scene.source.display().to_string();
        let mut objects = Vec::with_capacity(scene.objects.len());
        for spec in &scene.objects {
            let wrap = |e: SimError| SimError::Object {
                scene: source.clone(),
                object: spec.name.clone(),
                source: Box::new(e),
            };
            let mut meshes = Vec::with_capacity(spec.parts.len());
            let mut colliders = Vec::new();
            for part in &spec.parts {
                let mesh = proxy_mesh(&part.shape).map_err(wrap)?;
                for s in collider_shapes(&part.shape, &mesh).map_err(wrap)? {
                    colliders.push((part.offset, s));
                }
                meshes.push((part.offset, mesh));
            }
            let mesh = merge(meshes, &spec.name).map_err(wrap)?;
            let bvh = Arc::new(MeshBvh::build(mesh).map_err(|e| wrap(SimError::Mesh(e)))?);
            BUILDS.fetch_add(1, Ordering::Relaxed);
            THREAD_BUILDS.with(|b| b.set(b.get() + 1));
            objects.push(ObjectAssets { bvh, colliders });
        }
        Ok(Arc::new(SceneAssets { source, objects }))
    }

    /// Index = the scene's object index.
    pub fn objects(&self) -> &[ObjectAssets] {
        &self.objects
    }

    pub fn len(&self) -> usize {
        self.objects.len()
    }

    pub fn is_empty(&self) -> bool {
        self.objects.is_empty()
    }

    /// Objects built by [`Self::build`] in this process so far.
    pub fn objects_built() -> usize {
        BUILDS.load(Ordering::Relaxed)
    }

    /// Objects built by [`Self::build`] on this thread so far: what a test counts, since
    /// other tests of the same binary build on their own threads meanwhile.
    pub fn objects_built_on_this_thread() -> usize {
        THREAD_BUILDS.with(Cell::get)
    }
}

/// All parts' meshes in the object frame, as one mesh (parts are separate closed shells).
fn merge(mut meshes: Vec<(Pose, TriMesh)>, name: &str) -> Result<TriMesh, SimError> {
    if let [(offset, _)] = meshes.as_slice()
        && *offset == Pose::IDENTITY
        && let Some((_, mesh)) = meshes.pop()
    {
        return Ok(mesh);
    }
    let mut vertices = Vec::new();
    let mut triangles = Vec::new();
    for (offset, m) in meshes {
        let base = vertices.len() as u32;
        vertices.extend(m.vertices.iter().map(|&v| offset.transform_point(v)));
        triangles.extend(m.triangles.iter().map(|t| t.map(|k| k + base)));
    }
    TriMesh::new(vertices, triangles, format!("compound:{name}")).map_err(SimError::Mesh)
}
