//! One haptic update: eq 1–18 composed, allocation-free after construction.
//!
//! input u → grasper (eq 1–4) → θ from the GPR of the nearest object with samples (eq 14,
//! 18) → reference tips h (eq 5–7) → soft-finger proxies h̃ (eq 8–9) → fingertip wrenches f
//! (eq 10) and object loads −f → device forces f_u = Jᵀf (eq 11–12).
//!
//! The pipeline owns the proxies' view of the scene (mesh BVHs and object poses), not the
//! physics: the caller steps its own simulation with [`PipelineOutput::loads`] and writes the
//! resulting poses back with [`Pipeline::set_object_pose`] before the next update. That keeps
//! `grasp` free of any physics engine, and lets the same update run against recorded object
//! trajectories (retargeting, §6.1).

use super::adapt::{self, Gpr, ShapingSample};
use super::feedback::{self, GraspJacobian};
use super::force::{ForceParams, ObjectLoad, SpringDamper};
use super::grasper::{FingertipInput, GrasperParams, GrasperTracker};
use super::proxy::{FingerProxy, ProxyObject, ProxyParams, SurfaceFriction};
use super::shape::reference_tips;
use super::{HandShape, MAX_FINGERS};
use crate::geom::MeshBvh;
use crate::math::Pose;
pub use crate::types::PipelineOutput;
use glam::DVec3;
use std::sync::Arc;

/// Everything tunable about one update.
#[derive(Clone, Copy, Debug)]
pub struct PipelineConfig {
    pub grasper: GrasperParams,
    pub proxy: ProxyParams,
    pub force: ForceParams,
    /// θ_d: the hand's default shape, and the GPR's prior mean.
    pub default_shape: HandShape,
    /// Use the per-object GPR models (§5); off = always θ_d.
    pub adaptation: bool,
    /// Also compute the GPR variance each update (the UI's confidence tint). Costs O(m²).
    pub confidence: bool,
    /// Adaptation as *pre*shaping (§5: "modulates the grasp shape … during reaching, before
    /// object contact"): once a finger touches the adapting object, θ stays what it was at
    /// that touch until every finger has let go. Without it θ follows the context during the
    /// hold, and the hold feeds back on itself (force moves the object, which moves the
    /// context, which changes the shape and the force).
    pub preshape: bool,
}

impl PipelineConfig {
    pub fn new(default_shape: HandShape) -> Self {
        Self {
            grasper: GrasperParams::default(),
            proxy: ProxyParams::default(),
            force: ForceParams::default(),
            default_shape,
            adaptation: true,
            confidence: false,
            preshape: true,
        }
    }
}

/// The composed update. Construct, add objects (and optional GPR models), then call
/// [`Pipeline::update`] once per haptic tick.
pub struct Pipeline {
    config: PipelineConfig,
    tracker: GrasperTracker,
    proxies: [FingerProxy; MAX_FINGERS],
    forces: SpringDamper,
    objects: Vec<ProxyObject>,
    models: Vec<Option<Gpr>>,
    jacobian: GraspJacobian,
    out: PipelineOutput,
    /// Preshaping: the object whose touch froze θ, and that θ.
    frozen: Option<(usize, HandShape)>,
}

impl Pipeline {
    pub fn new(config: PipelineConfig) -> Self {
        Self {
            tracker: GrasperTracker::new(config.grasper),
            proxies: std::array::from_fn(|_| FingerProxy::new(config.proxy)),
            forces: SpringDamper::new(config.force),
            objects: Vec::new(),
            models: Vec::new(),
            jacobian: GraspJacobian::zero(config.default_shape.n),
            out: PipelineOutput::empty(config.default_shape),
            frozen: None,
            config,
        }
    }

    pub fn config(&self) -> &PipelineConfig {
        &self.config
    }

    /// Adds a touchable object; returns its index. Not for the real-time path (allocates).
    pub fn add_object(&mut self, bvh: Arc<MeshBvh>, pose: Pose) -> usize {
        self.add_object_with_friction(bvh, pose, None)
    }

    /// Adds an object whose surface has its own pad friction (scene files give one per object).
    pub fn add_object_with_friction(
        &mut self,
        bvh: Arc<MeshBvh>,
        pose: Pose,
        friction: Option<SurfaceFriction>,
    ) -> usize {
        let mut object = ProxyObject::new(bvh, pose);
        object.friction = friction;
        self.objects.push(object);
        self.models.push(None);
        self.objects.len() - 1
    }

    pub fn objects(&self) -> &[ProxyObject] {
        &self.objects
    }

    /// Replaces an object's proxy mesh with another of the same shape in the same frame (a
    /// finer tessellation: `bench --loop` feels the 100k-triangle hourglass while rapier keeps
    /// the scene's colliders). `false` for an unknown object. Not for the real-time path: it
    /// drops the old BVH.
    pub fn set_object_mesh(&mut self, object: usize, bvh: Arc<MeshBvh>) -> bool {
        match self.objects.get_mut(object) {
            Some(o) => {
                o.bvh = bvh;
                true
            }
            None => false,
        }
    }

    /// Writes back an object's pose after the physics step (the proxies touching it follow).
    pub fn set_object_pose(&mut self, object: usize, pose: Pose) {
        if let Some(o) = self.objects.get_mut(object)
            && pose.is_finite()
        {
            o.set_pose(pose);
        }
    }

    /// Installs (or replaces) an object's GPR model; returns the previous one so it can be
    /// dropped off the real-time thread.
    pub fn set_model(&mut self, object: usize, model: Option<Gpr>) -> Option<Gpr> {
        match self.models.get_mut(object) {
            Some(slot) => std::mem::replace(slot, model),
            None => model,
        }
    }

    pub fn model(&self, object: usize) -> Option<&Gpr> {
        self.models.get(object).and_then(|m| m.as_ref())
    }

    pub fn set_adaptation(&mut self, on: bool) {
        self.config.adaptation = on;
    }

    /// Replaces θ_d (the shaping controls). Must keep the finger count.
    pub fn set_default_shape(&mut self, shape: HandShape) -> bool {
        if shape.n != self.config.default_shape.n {
            return false;
        }
        self.config.default_shape = shape;
        true
    }

    pub fn output(&self) -> &PipelineOutput {
        &self.out
    }

    /// Forgets contacts and force history (e.g. after a teleport or a device fault).
    pub fn reset(&mut self) {
        for p in &mut self.proxies {
            p.reset();
        }
        self.forces.reset();
        self.frozen = None;
    }

    /// One haptic update with the two fingertip inputs and the tick length `dt` (s).
    pub fn update(&mut self, input: &FingertipInput, dt: f64) -> &PipelineOutput {
        let n = self.config.default_shape.n;
        // One finger: the tip rides on the index alone (`shape` module docs, "One finger").
        let update = if n == 1 {
            self.tracker.update_single(input)
        } else {
            self.tracker.update(input)
        };
        let grasper = update.grasper;
        self.out.n = n;
        self.out.grasper = grasper;
        self.out.held = update.held;

        // θ (eq 14, 18): the nearest object that has samples shapes the hand.
        // Preshaping: θ stays frozen while any finger still touches the object that froze it
        // (the contacts are last update's).
        let touching = |k: usize, out: &PipelineOutput| {
            out.contacts[..n]
                .iter()
                .any(|c| c.is_some_and(|c| c.object == k))
        };
        if !(self.config.adaptation && self.config.preshape)
            || self.frozen.is_some_and(|(k, _)| !touching(k, &self.out))
        {
            self.frozen = None;
        }
        let confidence = self.out.confidence;
        self.out.theta = self.config.default_shape;
        self.out.adapted_object = None;
        self.out.confidence = 0.0;
        if let Some((k, theta)) = self.frozen {
            self.out.theta = theta;
            self.out.adapted_object = Some(k);
            self.out.confidence = confidence;
        } else if self.config.adaptation {
            let mut best: Option<(usize, f64)> = None;
            for (k, (o, m)) in self.objects.iter().zip(&self.models).enumerate() {
                if m.as_ref().is_some_and(|m| !m.is_empty()) {
                    let local = o.pose.inverse_transform_point(grasper.pose.translation);
                    let d = o.bvh.bounds_distance(local);
                    if best.is_none_or(|(_, bd)| d < bd) {
                        best = Some((k, d));
                    }
                }
            }
            if let Some((k, _)) = best
                && let Some(model) = self.models[k].as_mut()
            {
                let c = adapt::context_of(&self.objects[k].pose, &grasper.pose);
                if self.config.confidence {
                    let var = model.predict_with_variance(c, &mut self.out.theta);
                    self.out.confidence = model.confidence(var);
                } else {
                    model.predict(c, &mut self.out.theta);
                }
                self.out.adapted_object = Some(k);
            }
        }

        // Reference tips (eq 5–7), proxies (eq 8–9), wrenches (eq 10).
        reference_tips(&grasper, &self.out.theta, &mut self.out.reference[..n]);
        for i in 0..n {
            let reference = self.out.reference[i];
            let compliant = self.proxies[i].update(&reference, &self.objects);
            let contact = self.proxies[i].contact().copied();
            let w = self
                .forces
                .wrench(i, &compliant, &reference, contact.is_some(), dt);
            self.out.compliant[i] = compliant;
            self.out.contacts[i] = contact;
            self.out.wrenches[i] = w;
            self.out.loads[i] = contact.map(|c| ObjectLoad {
                object: c.object,
                force: -w.force,
                torque: -w.torque,
                point: c.point,
            });
        }

        if self.config.adaptation
            && self.config.preshape
            && self.frozen.is_none()
            && let Some(k) = self.out.adapted_object
            && touching(k, &self.out)
        {
            self.frozen = Some((k, self.out.theta));
        }

        // Device forces (eq 11–12).
        self.jacobian = feedback::jacobian(input, &update, &self.out.theta);
        let f_u = feedback::device_forces(&self.jacobian, &self.out.wrenches[..n]);
        self.out.device_forces = if f_u.iter().all(|f| f.is_finite()) {
            f_u
        } else {
            [DVec3::ZERO; 2]
        };
        &self.out
    }

    /// A shaping sample (eq 14–15) from the current compliant pose, for the object the hand
    /// touches most (or `object` if given). Off the real-time path: the caller adds it to a
    /// sample set and hands a rebuilt model back with [`Pipeline::set_model`].
    pub fn shaping_sample(
        &self,
        object: Option<usize>,
    ) -> Result<(usize, ShapingSample), SampleError> {
        let n = self.out.n;
        let contacts = &self.out.contacts[..n];
        let touched = object.or_else(|| {
            contacts
                .iter()
                .flatten()
                .map(|c| c.object)
                .max_by_key(|&k| contacts.iter().flatten().filter(|c| c.object == k).count())
        });
        let Some(k) = touched.filter(|&k| k < self.objects.len()) else {
            return Err(SampleError::NoContact);
        };
        let tips: [DVec3; MAX_FINGERS] = std::array::from_fn(|i| self.out.compliant[i].translation);
        let sample = adapt::take_sample(
            &self.objects[k].pose,
            &self.out.grasper.pose,
            &tips[..n],
            &self.config.default_shape,
        )?;
        Ok((k, sample))
    }
}

/// Why no shaping sample could be taken.
#[derive(Debug, thiserror::Error)]
pub enum SampleError {
    #[error(
        "no fingertip touches an object; close the hand on the object before adding a shaping sample"
    )]
    NoContact,
    #[error(transparent)]
    Adapt(#[from] adapt::AdaptError),
}
