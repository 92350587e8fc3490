//! The scene's rigid bodies in rapier3d (f64), stepped at the haptic rate.
//!
//! The RT tick (DESIGN §1) calls [`World::apply_load`] with `−f` of every fingertip proxy
//! (eq 10, Newton's third law) and then [`World::step`]; proxies read [`World::pose`] and
//! query [`SimObject::bvh`] in the object frame. So the calls the tick makes take `&self`
//! or touch only preallocated slots: no allocation in `apply_load`, `pose`, `velocity`,
//! `contact_force_between`.
//!
//! Choices that matter for haptics:
//! * Dynamic bodies never sleep. A sleeping body would stop reporting contact forces (the
//!   tap of Task 3 must show up on the very tick it happens) and wake up one step late;
//!   with a handful of bodies, keeping them awake costs microseconds.
//! * `length_unit` is 0.1 m: objects are centimetres across, and rapier scales its
//!   allowed penetration (0.1 mm here instead of 1 mm) and sleep thresholds with it.
//! * Rapier has one friction coefficient per collider; object–object contacts use the
//!   dynamic coefficient μd (the conservative one for a block sliding on a platform). The
//!   static/dynamic distinction and torsional friction matter at the fingertips, where the
//!   soft-finger proxies (§4.3) implement them exactly.

use super::SimError;
use super::assets::SceneAssets;
use super::scene::{BodyKind, Friction, Scene};
use super::shape::{from_r, to_r};
use crate::geom::MeshBvh;
use crate::math::Pose;
use glam::{DQuat, DVec3};
use rapier3d_f64::math::{Pose as RPose, Rotation as RRot, Vector as RVec};
use rapier3d_f64::prelude::{
    ColliderBuilder, ColliderHandle, PhysicsWorld, RigidBodyBuilder, RigidBodyHandle,
};
use std::sync::Arc;

/// Contact points a rapier manifold holds at most for graspxr's shapes (a box face clipped
/// against another gives up to 8), reserved per pair up front.
const CONTACTS_PER_MANIFOLD: usize = 16;

/// What the rest of the program knows about one object. Index order is the scene's:
/// index 0 is the ground ([`super::GROUND_INDEX`]), then the file's objects in order.
#[derive(Clone, Debug)]
pub struct SimObject {
    pub name: String,
    pub body: BodyKind,
    /// As declared (0 for fixed objects).
    pub mass_kg: f64,
    pub friction: Friction,
    pub restitution: f64,
    /// Exact surface in the object frame, for the proxies; shared with other threads.
    pub bvh: Arc<MeshBvh>,
    pub colour: [f32; 3],
}

/// Force and torque summed since the last step, world frame, torque about the centre of
/// mass.
#[derive(Clone, Copy, Default)]
struct Load {
    force: RVec,
    torque: RVec,
}

pub struct World {
    physics: PhysicsWorld,
    objects: Vec<SimObject>,
    handles: Vec<RigidBodyHandle>,
    colliders: Vec<Vec<ColliderHandle>>,
    initial: Vec<RPose>,
    loads: Vec<Load>,
    /// dt of the last step, to turn contact impulses into forces.
    last_dt: f64,
    assets: Arc<SceneAssets>,
}

impl World {
    /// Builds bodies, colliders and a proxy BVH per object. Allocates freely: call it off
    /// the RT thread and hand the result over. Builds the scene's geometry too; with the
    /// [`SceneAssets`] at hand (shared with the renderer), use [`Self::with_assets`].
    pub fn new(scene: &Scene) -> Result<World, SimError> {
        Self::with_assets(scene, SceneAssets::build(scene)?)
    }

    /// Bodies and colliders over geometry built already: no mesh, BVH or convex
    /// decomposition is made here, so every world of a scene (trials, the live loop) shares
    /// one build. `assets` must have been built from `scene` (one entry per object).
    pub fn with_assets(scene: &Scene, assets: Arc<SceneAssets>) -> Result<World, SimError> {
        if assets.len() != scene.objects.len() {
            return Err(SimError::AssetsMismatch {
                scene: scene.source.display().to_string(),
                objects: scene.objects.len(),
                assets: assets.source.clone(),
                built: assets.len(),
            });
        }
        let mut physics = PhysicsWorld::new();
        physics.gravity = to_r(scene.gravity);
        physics.integration_parameters.length_unit = 0.1;
        let mut world = World {
            physics,
            objects: Vec::with_capacity(scene.objects.len()),
            handles: Vec::with_capacity(scene.objects.len()),
            colliders: Vec::with_capacity(scene.objects.len()),
            initial: Vec::with_capacity(scene.objects.len()),
            loads: vec![Load::default(); scene.objects.len()],
            last_dt: 1e-3,
            assets: assets.clone(),
        };
        for (spec, geometry) in scene.objects.iter().zip(assets.objects()) {
            let wrap = |e: SimError| SimError::Object {
                scene: scene.source.display().to_string(),
                object: spec.name.clone(),
                source: Box::new(e),
            };
            let shapes = geometry
                .colliders
                .iter()
                .map(|(offset, shape)| (to_rpose(*offset), shape.clone()));
            let bvh = geometry.bvh.clone();
            let pose = to_rpose(spec.pose);
            let builder = match spec.body {
                BodyKind::Dynamic => RigidBodyBuilder::dynamic().can_sleep(false),
                BodyKind::Fixed => RigidBodyBuilder::fixed(),
            };
            let handle = world.physics.insert_body(builder.pose(pose));
            // Uniform density giving exactly the declared mass over the collider volume.
            let volume: f64 = shapes
                .clone()
                .map(|(_, s)| s.mass_properties(1.0).mass())
                .sum();
            let density = match spec.body {
                BodyKind::Dynamic if volume > 0.0 => spec.mass_kg / volume,
                BodyKind::Dynamic => {
                    return Err(wrap(SimError::Collider(
                        "the shape has no volume, so no mass can be given to it".to_owned(),
                    )));
                }
                BodyKind::Fixed => 0.0,
            };
            let mut handles = Vec::with_capacity(geometry.colliders.len());
            for (offset, shape) in shapes {
                let collider = ColliderBuilder::new(shape)
                    .position(offset)
                    .density(density)
                    .friction(spec.friction.dynamic_mu)
                    .restitution(spec.restitution);
                handles.push(world.physics.insert_collider(collider, Some(handle)));
            }
            let p = &mut world.physics;
            if let Some(rb) = p.bodies.get_mut(handle) {
                rb.recompute_mass_properties_from_colliders(&p.colliders);
            }
            world.objects.push(SimObject {
                name: spec.name.clone(),
                body: spec.body,
                mass_kg: spec.mass_kg,
                friction: spec.friction,
                restitution: spec.restitution,
                bvh,
                colour: spec.colour,
            });
            world.handles.push(handle);
            world.colliders.push(handles);
            world.initial.push(pose);
        }
        world.reserve_contact_buffers();
        Ok(world)
    }

    /// Gives rapier room, at build, for every contact pair the scene's colliders can form,
    /// so the real-time tick never grows a buffer when objects meet or part (lift-off,
    /// placing; vendor/rapier3d-f64/VENDORED.md). Bounded by the scene: colliders of
    /// different bodies, not both fixed. Changes nothing rapier computes.
    fn reserve_contact_buffers(&mut self) {
        let movable: Vec<(usize, bool)> = self
            .colliders
            .iter()
            .zip(&self.objects)
            .map(|(c, o)| (c.len(), o.body == BodyKind::Dynamic))
            .collect();
        let mut pairs = 0;
        for (i, &(ni, di)) in movable.iter().enumerate() {
            for &(nj, dj) in &movable[i + 1..] {
                if di || dj {
                    pairs += ni * nj;
                }
            }
        }
        self.physics.reserve(pairs, CONTACTS_PER_MANIFOLD);
    }

    /// The geometry the world was built over (shared with whoever else draws or touches it).
    pub fn assets(&self) -> &Arc<SceneAssets> {
        &self.assets
    }

    pub fn objects(&self) -> &[SimObject] {
        &self.objects
    }

    pub fn index_of(&self, name: &str) -> Option<usize> {
        self.objects.iter().position(|o| o.name == name)
    }

    /// Object frame in the world (the frame of [`SimObject::bvh`]); identity for a bad index.
    pub fn pose(&self, i: usize) -> Pose {
        match self.body(i) {
            Some(rb) => from_rpose(rb.position()),
            None => Pose::IDENTITY,
        }
    }

    /// (linear velocity of the centre of mass, angular velocity), world frame.
    pub fn velocity(&self, i: usize) -> (DVec3, DVec3) {
        match self.body(i) {
            Some(rb) => (from_r(rb.linvel()), from_r(rb.angvel())),
            None => (DVec3::ZERO, DVec3::ZERO),
        }
    }

    /// Centre of mass in the world frame.
    pub fn center_of_mass(&self, i: usize) -> DVec3 {
        self.body(i)
            .map_or(DVec3::ZERO, |rb| from_r(rb.center_of_mass()))
    }

    /// Mass rapier actually simulates (0 for fixed bodies): equals the declared mass.
    pub fn simulated_mass_kg(&self, i: usize) -> f64 {
        match (self.body(i), self.objects.get(i)) {
            (Some(rb), Some(o)) if o.body == BodyKind::Dynamic => rb.mass(),
            _ => 0.0,
        }
    }

    /// Adds a force acting at `point` plus a free torque (world frame, N and N·m) to the
    /// load of the next [`Self::step`]. Fixed bodies, bad indices and non-finite values are
    /// ignored: a NaN from one fingertip must not poison the whole simulation.
    pub fn apply_load(&mut self, i: usize, force: DVec3, torque: DVec3, point: DVec3) {
        if !(force.is_finite() && torque.is_finite() && point.is_finite()) {
            return;
        }
        let Some(rb) = self.body(i) else { return };
        if !rb.is_dynamic() {
            return;
        }
        let com = from_r(rb.center_of_mass());
        let load = &mut self.loads[i];
        load.force += to_r(force);
        load.torque += to_r(torque + (point - com).cross(force));
    }

    /// Advances by `dt` seconds (fixed step of the RT clock) with the accumulated loads,
    /// then clears them. Non-finite or non-positive `dt` does nothing.
    pub fn step(&mut self, dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let p = &mut self.physics;
        for (&h, load) in self.handles.iter().zip(&self.loads) {
            if load.force == RVec::ZERO && load.torque == RVec::ZERO {
                continue;
            }
            if let Some(rb) = p.bodies.get_mut(h) {
                rb.add_force(load.force, true);
                rb.add_torque(load.torque, true);
            }
        }
        p.integration_parameters.dt = dt;
        p.integration_parameters.num_solver_iterations = solver_substeps(dt);
        p.step();
        for (&h, load) in self.handles.iter().zip(self.loads.iter_mut()) {
            if load.force == RVec::ZERO && load.torque == RVec::ZERO {
                continue;
            }
            if let Some(rb) = p.bodies.get_mut(h) {
                rb.reset_forces(false);
                rb.reset_torques(false);
            }
            *load = Load::default();
        }
        self.last_dt = dt;
    }

    /// Total normal contact force (N) between objects `a` and `b` during the last step,
    /// from rapier's contact impulses (impulse / dt). 0 if they do not touch.
    pub fn contact_force_between(&self, a: usize, b: usize) -> f64 {
        let (Some(ca), Some(cb)) = (self.colliders.get(a), self.colliders.get(b)) else {
            return 0.0;
        };
        let mut impulse = 0.0;
        for &c1 in ca {
            for &c2 in cb {
                if let Some(pair) = self.physics.contact_pair(c1, c2) {
                    impulse += pair.total_impulse_magnitude();
                }
            }
        }
        impulse / self.last_dt
    }

    /// Teleports object `i` to `pose`, at rest (trial set-up, tests). Ignored for a bad
    /// index or a non-finite pose.
    pub fn set_pose(&mut self, i: usize, pose: Pose) {
        if !(pose.translation.is_finite() && pose.rotation.is_finite()) {
            return;
        }
        let Some(&h) = self.handles.get(i) else {
            return;
        };
        if let Some(rb) = self.physics.bodies.get_mut(h) {
            rb.set_position(
                to_rpose(Pose::new(pose.rotation.normalize(), pose.translation)),
                true,
            );
            if rb.is_dynamic() {
                rb.set_linvel(RVec::ZERO, true);
                rb.set_angvel(RVec::ZERO, true);
            }
        }
    }

    /// Puts every object back at its scene pose, at rest, with no pending loads.
    pub fn reset(&mut self) {
        let p = &mut self.physics;
        for ((&h, pose), load) in self
            .handles
            .iter()
            .zip(&self.initial)
            .zip(self.loads.iter_mut())
        {
            *load = Load::default();
            if let Some(rb) = p.bodies.get_mut(h) {
                rb.set_position(*pose, false);
                if rb.is_dynamic() {
                    rb.set_linvel(RVec::ZERO, false);
                    rb.set_angvel(RVec::ZERO, false);
                    rb.reset_forces(false);
                    rb.reset_torques(false);
                    rb.wake_up(true);
                }
            }
        }
    }

    fn body(&self, i: usize) -> Option<&rapier3d_f64::prelude::RigidBody> {
        self.physics.bodies.get(*self.handles.get(i)?)
    }
}

/// The longest solver substep (s): rapier's default 4 substeps at the 1500 Hz rate every
/// scene and test is validated at.
const MAX_SUBSTEP_S: f64 = 1.0 / 6000.0;
/// Rapier's default substep count, kept at and below 1500 Hz.
const MAX_SUBSTEPS: usize = 4;

/// Solver substeps for a step of `dt`: rapier's 4 at 1500 Hz and below (the behaviour every
/// scene is tested with, bit for bit), and above it just enough that no substep is longer
/// than a 1500 Hz one's (10 kHz: 1 substep of 100 µs instead of 4 of 25 µs). Substeps
/// exist to shorten the solver's time step (rapier's TGS-soft scheme); a fast haptic
/// rate already does that, and at 10 kHz the four substeps were half of the whole tick
/// (issue 12's profile).
fn solver_substeps(dt: f64) -> usize {
    ((dt / MAX_SUBSTEP_S - 1e-9).ceil() as usize).clamp(1, MAX_SUBSTEPS)
}

fn to_rpose(p: Pose) -> RPose {
    RPose::from_parts(to_r(p.translation), RRot::from_array(p.rotation.to_array()))
}

fn from_rpose(p: &RPose) -> Pose {
    Pose::new(
        DQuat::from_array(p.rotation.to_array()),
        from_r(p.translation),
    )
}

#[cfg(test)]
mod tests {
    use super::solver_substeps;

    #[test]
    fn substeps_keep_the_tested_rates_and_never_lengthen_a_substep() {
        // 1500 Hz and slower: rapier's default 4, exactly as every scene is tested.
        for rate in [60.0, 500.0, 1000.0, 1500.0] {
            assert_eq!(solver_substeps(1.0 / rate), 4, "{rate} Hz");
        }
        assert_eq!(solver_substeps(1.0 / 3000.0), 2);
        assert_eq!(solver_substeps(1.0 / 6000.0), 1);
        assert_eq!(solver_substeps(1.0 / 10_000.0), 1);
        // No substep longer than a 1500 Hz one's at any rate up to the loop's limit.
        for rate in (1500..=20_000).step_by(250) {
            let dt = 1.0 / rate as f64;
            let n = solver_substeps(dt);
            assert!(
                dt / n as f64 <= 1.0 / 6000.0 + 1e-15,
                "{rate} Hz: {n} substeps"
            );
        }
    }
}
