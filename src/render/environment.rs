//! A place for the scene: a table of real size whose top is the scene's ground (y = 0, the
//! scene contract), standing on the stage floor, in a simple room with its lighting.
//!
//! Why: in a headset the scene's ground alone is a slab floating at table height in a void,
//! which gives the eye no scale and no floor to stand on; a table the size of a desk, legs
//! down to the floor the user stands on, tiles of a known size and walls make the distances
//! of the grasp readable at a glance. It is a frame description switch
//! ([`super::FrameDesc::environment`]) so the headset turns it on and every other view (the
//! desktop window, `graspxr render`, golden images) stays as it was.
//!
//! Cost (the frame budget): a fixed handful of draws (room, table top, four legs) with no
//! allocation while recording, drawn after the opaque scene and hand so the depth test
//! rejects the covered room pixels before shading; the room's shader is Lambert plus a sky/
//! floor ambient with no shadow lookup, and casts no shadow (the shadow pass is unchanged).
//! Only the table top takes the scene's lit, shadowed shading, so objects and the hand
//! still cast their contact shadows on it.

use super::mesh::{MeshData, Vertex};
use super::renderer::{DrawContext, GpuMesh, MainFormat};
use super::scene_pass::rigid_layout;
use super::uniforms::DrawPush;
use crate::gpu::pipeline::PipelineLayout;
use crate::gpu::recorder::Recorder;
use crate::gpu::shader::ShaderModule;
use crate::gpu::{GpuContext, GpuError, Pipeline, vk};
use crate::math::Pose;
use glam::{DVec3, Mat4, Quat, Vec3};

/// The room, table and floor drawn round the scene (module docs).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Environment {
    /// Where the stage (tracking space) sits in the world: world = `world_from_stage` ·
    /// stage, as the headset's colocation says. The floor is the stage's y = 0 plane.
    pub world_from_stage: Pose,
    pub table: Table,
    /// Room half extents along the stage's x and z (m), centred on the stage origin.
    pub room_half_m: [f32; 2],
    pub room_height_m: f32,
}

/// A four-legged table; its top face is the scene's ground (world y = 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Table {
    /// Centre of the top in world x, z (m).
    pub centre_xz: [f32; 2],
    /// Width (world x) and depth (world z) of the top (m).
    pub size_m: [f32; 2],
    pub top_thickness_m: f32,
    /// Square legs' side (m), inset from the corners by [`Self::leg_inset_m`].
    pub leg_m: f32,
    pub leg_inset_m: f32,
}

impl Default for Table {
    /// A 1.4 × 0.8 m desk under the scene's objects (they sit near the world origin; take B
    /// of a comparison 0.40 m along +x), its near edge 0.25 m in front of them, towards the
    /// animator at the stage origin.
    fn default() -> Self {
        Self {
            centre_xz: [0.05, -0.15],
            size_m: [1.4, 0.8],
            top_thickness_m: 0.03,
            leg_m: 0.05,
            leg_inset_m: 0.06,
        }
    }
}

/// The 5 m × 5 m room's half extents and its height (m).
const ROOM_HALF_M: [f32; 2] = [2.5, 2.5];
const ROOM_HEIGHT_M: f32 = 2.7;

impl Environment {
    /// The default room and table for a stage placed by `world_from_stage`.
    pub fn stage(world_from_stage: Pose) -> Self {
        Self {
            world_from_stage,
            table: Table::default(),
            room_half_m: ROOM_HALF_M,
            room_height_m: ROOM_HEIGHT_M,
        }
    }

    /// World height of the stage floor under world point (x, z): the stage's y = 0 plane.
    pub fn floor_y(&self, x: f64, z: f64) -> f64 {
        let p = self.world_from_stage.translation;
        let n = self.world_from_stage.rotation * DVec3::Y;
        if n.y.abs() < 1e-6 {
            return p.y;
        }
        p.y - (n.x * (x - p.x) + n.z * (z - p.z)) / n.y
    }

    /// Every draw of the environment, no allocation: (surface, model matrix, base colour).
    /// Legs that would not reach down to the floor (a floor above the table) are left out.
    pub fn draws(&self) -> impl Iterator<Item = (Surface, Mat4, [f32; 4])> + '_ {
        let t = &self.table;
        let [cx, cz] = t.centre_xz;
        let [w, d] = t.size_m;
        let top = Mat4::from_scale_rotation_translation(
            Vec3::new(0.5 * w, 0.5 * t.top_thickness_m, 0.5 * d),
            Quat::IDENTITY,
            Vec3::new(cx, -0.5 * t.top_thickness_m, cz),
        );
        let room = crate::hand::rig::pose_to_mat4(&self.world_from_stage)
            * Mat4::from_scale(Vec3::new(
                self.room_half_m[0],
                self.room_height_m,
                self.room_half_m[1],
            ));
        let legs = [(-1.0f32, -1.0f32), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)]
            .into_iter()
            .filter_map(move |(sx, sz)| {
                let x = cx + sx * (0.5 * w - t.leg_inset_m);
                let z = cz + sz * (0.5 * d - t.leg_inset_m);
                let bottom = self.floor_y(x as f64, z as f64) as f32;
                let under = -t.top_thickness_m;
                (under - bottom > 0.01).then(|| {
                    Mat4::from_scale_rotation_translation(
                        Vec3::new(0.5 * t.leg_m, 0.5 * (under - bottom), 0.5 * t.leg_m),
                        Quat::IDENTITY,
                        Vec3::new(x, 0.5 * (under + bottom), z),
                    )
                })
            });
        [
            (Surface::Room, room, colours::ROOM),
            (Surface::Wood, top, colours::TABLE_TOP),
        ]
        .into_iter()
        .chain(legs.map(|m| (Surface::Metal, m, colours::TABLE_LEG)))
    }
}

/// How a draw of the environment is shaded (`shaders/environment.wgsl`, sent as the draw's
/// tint parameter).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Surface {
    /// The room seen from inside: tiled floor, walls with a skirting board, ceiling; Lambert
    /// and sky/floor ambient, no shadow lookup.
    Room = 0,
    /// Table top: the scene's lit, shadowed shading with a faint wood grain.
    Wood = 1,
    /// Table legs: lit, satin metal.
    Metal = 2,
}

/// Linear base colours of the environment.
pub mod colours {
    /// Multiplied by the room shader's per-surface colours (floor tiles, walls, ceiling).
    pub const ROOM: [f32; 4] = [1.0, 1.0, 1.0, 1.0];
    /// A mid oak: light enough that the scene's objects and the hand read against it.
    pub const TABLE_TOP: [f32; 4] = [0.42, 0.27, 0.15, 1.0];
    pub const TABLE_LEG: [f32; 4] = [0.30, 0.31, 0.33, 1.0];
}

/// A cube from −1 to 1 in x and z and `y0` to 1 in y (0: a scale of the room's height puts
/// its floor at the origin), each face cut into `n × n` quads with face normals; `inward`
/// winds and faces it for a viewer inside.
///
/// Why cut the faces: with each face two triangles, lavapipe's multiview drew the room's and
/// the table top's huge triangles wrongly in the second view (the right eye lost them and
/// the left eye got a stray patch of floor), apparently where they are clipped. Cut into
/// small quads they are drawn in both eyes; on lavapipe a small wedge of the room can still
/// go missing at a corner of the second view when the room's corner is close (unresolved;
/// mono frames and the first view are exact).
fn cube(y0: f32, inward: bool, n: u32) -> MeshData {
    let mut m = MeshData::default();
    let n = n.max(1);
    for axis in 0..3 {
        for sign in [-1.0f32, 1.0] {
            let mut normal = Vec3::ZERO;
            normal[axis] = sign;
            let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
            let base = m.vertices.len() as u32;
            for j in 0..=n {
                for i in 0..=n {
                    let (cu, cv) = (
                        -1.0 + 2.0 * i as f32 / n as f32,
                        -1.0 + 2.0 * j as f32 / n as f32,
                    );
                    let mut p = Vec3::ZERO;
                    p[axis] = sign;
                    p[u] = cu;
                    p[v] = cv;
                    p.y = y0 + (p.y + 1.0) * 0.5 * (1.0 - y0);
                    m.vertices.push(Vertex {
                        position: p.to_array(),
                        normal: (if inward { -normal } else { normal }).to_array(),
                        uv: [0.5 * (cu + 1.0), 0.5 * (cv + 1.0)],
                    });
                }
            }
            // (u, v, axis) is right-handed, so CCW in (u, v) faces +axis.
            let flip = (sign > 0.0) == inward;
            let at = |i: u32, j: u32| base + j * (n + 1) + i;
            for j in 0..n {
                for i in 0..n {
                    let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
                    if flip {
                        m.indices.extend_from_slice(&[a, c, b, a, d, c]);
                    } else {
                        m.indices.extend_from_slice(&[a, b, c, a, c, d]);
                    }
                }
            }
        }
    }
    m
}

/// The unit cube −1…1 on every axis, outward, faces cut in 16 × 16 (the table top spans the
/// whole view from a standing user's eyes; see [`cube`]).
fn centred_cube() -> MeshData {
    cube(-1.0, false, 16)
}

/// The room box: floor at y = 0, ceiling at y = 1, walls at ±1 in x and z, facing in, its
/// faces cut in 20 × 20 (25 cm cells on the 5 m walls).
fn room_box() -> MeshData {
    cube(0.0, true, 20)
}

/// The environment's meshes (uploaded once with the renderer).
pub(crate) struct EnvironmentMeshes {
    pub room: GpuMesh,
    pub cube: GpuMesh,
}

impl EnvironmentMeshes {
    pub fn new(ctx: &GpuContext) -> Result<Self, GpuError> {
        Ok(Self {
            room: GpuMesh::upload(ctx, "room", &room_box())?,
            cube: GpuMesh::upload(ctx, "table part", &centred_cube())?,
        })
    }
}

/// The environment's pipeline for one main-pass format.
pub struct EnvironmentPass {
    pipeline: Pipeline,
}

impl EnvironmentPass {
    pub fn new(
        ctx: &GpuContext,
        layout: &PipelineLayout,
        fmt: &MainFormat,
    ) -> Result<Self, GpuError> {
        let shader = ShaderModule::embedded(ctx, "environment")?;
        let pipeline = fmt.pipeline(
            ctx,
            layout,
            &shader,
            &rigid_layout(),
            false,
            vk::CullModeFlags::BACK,
        )?;
        Ok(Self { pipeline })
    }

    /// Draws `env` (after the opaque scene, hands and overlays: see module docs).
    pub(crate) fn record(
        &self,
        rec: &mut Recorder,
        dc: &DrawContext,
        meshes: &EnvironmentMeshes,
        env: &Environment,
    ) {
        rec.bind_pipeline(&self.pipeline);
        rec.bind_sets(dc.layout, 0, &[dc.frame_set, dc.material_sets[0]]);
        for (surface, model, colour) in env.draws() {
            let (metallic, roughness) = match surface {
                Surface::Room => (0.0, 1.0),
                Surface::Wood => (0.0, 0.6),
                Surface::Metal => (0.8, 0.45),
            };
            let push = DrawPush {
                model,
                base_colour: colour,
                metallic,
                roughness,
                tint: surface as u32 as f32,
                joint_base: 0,
            };
            rec.push_constants(dc.layout, &push.bytes());
            match surface {
                Surface::Room => meshes.room.draw(rec),
                _ => meshes.cube.draw(rec),
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_table_stands_on_the_stage_floor_under_the_scene() {
        let env = Environment::stage(Pose::from_translation(DVec3::new(0.0, -0.80, 0.35)));
        let draws: Vec<_> = env.draws().collect();
        assert_eq!(draws.len(), 6, "room, top, four legs");
        let (_, top, _) = draws[1];
        // The top face is the scene's ground, y = 0.
        let top_face = top.transform_point3(Vec3::Y);
        assert!(top_face.y.abs() < 1e-6, "{top_face}");
        for (s, leg, _) in &draws[2..] {
            assert_eq!(*s, Surface::Metal);
            let foot = leg.transform_point3(Vec3::NEG_Y);
            let head = leg.transform_point3(Vec3::Y);
            assert!((foot.y + 0.80).abs() < 1e-5, "leg foot at {foot}");
            assert!((head.y + env.table.top_thickness_m).abs() < 1e-5);
        }
        // The room's floor is the stage floor.
        let (_, room, _) = draws[0];
        assert!((room.transform_point3(Vec3::ZERO).y + 0.80).abs() < 1e-6);
        assert!((room.transform_point3(Vec3::Y).y - (ROOM_HEIGHT_M - 0.80)).abs() < 1e-5);
    }

    #[test]
    fn a_floor_above_the_table_drops_the_legs() {
        let env = Environment::stage(Pose::from_translation(DVec3::new(0.0, 0.5, 0.0)));
        assert_eq!(env.draws().count(), 2);
    }

    #[test]
    fn the_room_faces_inward_and_the_cube_outward() {
        for (mesh, inward) in [(room_box(), true), (centred_cube(), false)] {
            for t in mesh.indices.chunks(3) {
                let [a, b, c] =
                    [t[0], t[1], t[2]].map(|i| Vec3::from(mesh.vertices[i as usize].position));
                let n = (b - a).cross(c - a);
                let centre =
                    (a + b + c) / 3.0 - Vec3::new(0.0, if inward { 0.5 } else { 0.0 }, 0.0);
                assert_eq!(n.dot(centre) < 0.0, inward, "{a} {b} {c}");
                let vn = Vec3::from(mesh.vertices[t[0] as usize].normal);
                assert!(vn.dot(n) > 0.0, "normal agrees with the winding");
            }
        }
    }
}
