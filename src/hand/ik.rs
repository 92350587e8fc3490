//! Full hand pose from the compliant fingertips (§4.5): "a base wrist transform is defined
//! which is offset some distance from the origin of the grasper frame g and each finger is
//! modeled as an articulated chain connected to this wrist and using the fingertip as a target
//! end effector. By constraining the motion of the wrist, it is possible to produce animations
//! that switch between gross wrist and fine finger motions."
//!
//! Method: damped least squares on each chain's Jacobian, joint angles clamped to their
//! limits with an active set (a joint pressed against a limit leaves the system, so the others
//! take over instead of the solve stalling). Targets are the fingertip positions of `h̃_i`;
//! the pad orientation of `h̃_i` (eq 5's `gR`) is a weak secondary objective, weighted so that
//! a 1 rad pad error counts like [`IkParams::orientation_weight`] metres. When position and
//! orientation conflict, a final position-only pass restores the ≤ 1 mm accuracy.
//!
//! Every solve starts from the previous solution (warm start): the per-frame problem is a
//! small correction (the human hand along a smooth path: 8.4 iterations per frame warm, 12 cold,
//! most of them the orientation phase) and consecutive poses along a smooth
//! target path change smoothly; a fresh solve could jump to another local solution (a flip).
//!
//! [`WristMode::Free`] adds the wrist's 6 DoF to one joint system over all fingers, regularised
//! toward `grasper · wrist_offset` (and clamped to a small displacement), so the wrist only
//! moves when the fingers alone cannot reach.
//!
//! Buffers live in the solver; [`IkSolver::solve_into`] allocates nothing once warm.

use glam::{DQuat, DVec3};

use super::rig::{HandPose, HandRig, JointLimits, joint_rotation};
use crate::grasp::MAX_FINGERS;
use crate::math::{Pose, rotation_difference};

/// How the wrist is placed (§4.5, "constraining the motion of the wrist").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum WristMode {
    /// Wrist at `grasper · wrist_offset`: only the fingers move.
    #[default]
    Fixed,
    /// The wrist may translate/rotate away from `grasper · wrist_offset` (regularised, clamped
    /// to [`IkParams::max_wrist_shift`] / [`IkParams::max_wrist_turn`]) to help the fingers reach.
    Free,
}

/// Tuning of the solver. The defaults give ≤ 1 mm wherever reachable.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct IkParams {
    /// Iteration cap per finger (Fixed) or for the joint system (Free).
    pub max_iterations: u32,
    /// Position error (m) below which a chain counts as converged.
    pub tolerance: f64,
    /// Metres per radian of pad orientation error; 0 disables the secondary objective.
    pub orientation_weight: f64,
    /// Base damping λ (m) of the least-squares step; grows with the error (λ + 0.1·|e|) so
    /// unreachable targets give short, stable steps instead of oscillation.
    pub damping: f64,
    /// Largest joint angle change per iteration (rad).
    pub max_step: f64,
    /// Free wrist: weight of the wrist displacement (metres of tip error per metre of shift).
    pub wrist_shift_weight: f64,
    /// Free wrist: metres of tip error per radian of wrist rotation.
    pub wrist_turn_weight: f64,
    pub max_wrist_shift: f64,
    pub max_wrist_turn: f64,
    /// Tip error (m) above which a stalled warm solve is retried from mid-limits.
    pub restart_error: f64,
}

impl Default for IkParams {
    fn default() -> Self {
        Self {
            max_iterations: 40,
            tolerance: 2e-5,
            orientation_weight: 0.004,
            damping: 1e-3,
            max_step: 0.25,
            wrist_shift_weight: 0.05,
            wrist_turn_weight: 0.01,
            max_wrist_shift: 0.08,
            max_wrist_turn: 0.8,
            restart_error: 5e-4,
        }
    }
}

/// One solve's output.
#[derive(Clone, Debug, PartialEq)]
pub struct IkResult {
    pub pose: HandPose,
    /// Per finger position error |tip − target| (m); 0 for fingers beyond the rig or the
    /// targets, `f64::INFINITY` for a non-finite target (that finger is held).
    pub tip_error_m: [f64; MAX_FINGERS],
    /// Iterations used (the maximum over the fingers in Fixed mode).
    pub iterations: u32,
}

/// A degree of freedom: joint index and local axis (0 = x flex, 1 = y spread, 2 = z twist).
#[derive(Clone, Copy, Debug)]
struct Dof {
    joint: usize,
    axis: usize,
}

/// Warm-started IK for one rig (§4.5).
#[derive(Clone, Debug)]
pub struct IkSolver {
    params: IkParams,
    pose: HandPose,
    /// Free-mode wrist relative to the base wrist `grasper · wrist_offset`.
    wrist_rel: Pose,
    worlds: Vec<Pose>,
    dofs: Vec<Dof>,
    /// `dofs[finger_dofs[i]..finger_dofs[i + 1]]` belong to finger i.
    finger_dofs: Vec<usize>,
    a: Vec<f64>,
    b: Vec<f64>,
    /// Per-DoF Jacobian columns (3 position rows, 3 orientation rows) for one finger.
    cols: Vec<[DVec3; 2]>,
    locked: Vec<bool>,
    /// Joint limits, copied from the rig (per joint).
    limits: Vec<JointLimits>,
    joint_count: usize,
    /// One chain's angles, kept while a restart is tried.
    saved_angles: Vec<DVec3>,
}

impl IkSolver {
    pub fn new(rig: &HandRig) -> Self {
        Self::with_params(rig, IkParams::default())
    }

    pub fn with_params(rig: &HandRig, params: IkParams) -> Self {
        let mut dofs = Vec::new();
        let mut finger_dofs = vec![0];
        for chain in &rig.fingers {
            for &j in &chain.joints {
                let lim = rig.joints.get(j).map(|jt| jt.limits);
                for axis in 0..3 {
                    if lim.is_some_and(|l| l.is_free(axis)) {
                        dofs.push(Dof { joint: j, axis });
                    }
                }
            }
            finger_dofs.push(dofs.len());
        }
        let n = dofs.len() + 6;
        let joints = rig.joints.len();
        Self {
            params,
            pose: rig.rest_pose(&Pose::IDENTITY),
            wrist_rel: Pose::IDENTITY,
            worlds: Vec::with_capacity(joints),
            dofs,
            finger_dofs,
            a: vec![0.0; n * n],
            b: vec![0.0; n],
            cols: vec![[DVec3::ZERO; 2]; n],
            locked: vec![false; n],
            limits: rig.joints.iter().map(|j| j.limits).collect(),
            joint_count: joints,
            saved_angles: vec![
                DVec3::ZERO;
                rig.fingers
                    .iter()
                    .map(|c| c.joints.len())
                    .max()
                    .unwrap_or(0)
            ],
        }
    }

    pub fn params(&self) -> &IkParams {
        &self.params
    }

    /// The last solution (the warm start of the next solve).
    pub fn pose(&self) -> &HandPose {
        &self.pose
    }

    /// Forgets the warm start: the next solve starts from the rest pose.
    pub fn reset(&mut self) {
        self.pose.angles.fill(DVec3::ZERO);
        self.pose.rotations.fill(DQuat::IDENTITY);
        self.wrist_rel = Pose::IDENTITY;
    }

    /// Solves for fingertips `tips` (world, one per finger in rig order) with the grasper at
    /// `grasper`. Never panics; a rig other than the one the solver was made for resets it.
    pub fn solve(
        &mut self,
        rig: &HandRig,
        grasper: &Pose,
        tips: &[Pose],
        mode: WristMode,
    ) -> IkResult {
        let mut out = IkResult {
            pose: self.pose.clone(),
            tip_error_m: [0.0; MAX_FINGERS],
            iterations: 0,
        };
        self.solve_into(rig, grasper, tips, mode, &mut out);
        out
    }

    /// [`Self::solve`] into a reused result (allocation-free once `out.pose` has the capacity).
    pub fn solve_into(
        &mut self,
        rig: &HandRig,
        grasper: &Pose,
        tips: &[Pose],
        mode: WristMode,
        out: &mut IkResult,
    ) {
        if rig.joints.len() != self.joint_count || self.finger_dofs.len() != rig.fingers.len() + 1 {
            *self = Self::with_params(rig, self.params);
        }
        if grasper.is_finite() {
            let base = grasper.mul_pose(&rig.wrist_offset);
            self.pose.wrist = match mode {
                WristMode::Fixed => {
                    self.wrist_rel = Pose::IDENTITY;
                    base
                }
                WristMode::Free => base.mul_pose(&self.wrist_rel),
            };
        }
        rig.joint_world_poses(&self.pose, &mut self.worlds);
        out.tip_error_m = [0.0; MAX_FINGERS];
        let nf = rig.fingers.len().min(tips.len()).min(MAX_FINGERS);
        let mut iterations = 0;
        let tips = &tips[..nf];
        for (f, tip) in tips.iter().enumerate() {
            if tip.is_finite() {
                iterations = iterations.max(self.solve_finger(rig, f, tip));
            }
        }
        if mode == WristMode::Free && grasper.is_finite() {
            let base = grasper.mul_pose(&rig.wrist_offset);
            let need =
                tips.iter().enumerate().any(|(f, t)| {
                    t.is_finite() && self.tip_error(rig, f, t) > self.params.tolerance
                }) || self.wrist_rel.translation.length() > 1e-6
                    || self.wrist_rel.rotation.angle_between(DQuat::IDENTITY) > 1e-6;
            if need {
                iterations += self.solve_free(rig, &base, tips);
                // Tidy each finger with the wrist where it ended (cheap when already converged).
                for (f, tip) in tips.iter().enumerate() {
                    if tip.is_finite() {
                        self.solve_finger(rig, f, tip);
                    }
                }
            }
        }
        for (f, tip) in tips.iter().enumerate() {
            out.tip_error_m[f] = if tip.is_finite() {
                self.tip_error(rig, f, tip)
            } else {
                f64::INFINITY
            };
        }
        out.iterations = iterations;
        out.pose.wrist = self.pose.wrist;
        out.pose.angles.clone_from(&self.pose.angles);
        out.pose.rotations.clone_from(&self.pose.rotations);
    }

    fn tip_error(&self, rig: &HandRig, f: usize, target: &Pose) -> f64 {
        rig.fingertip_from_worlds(&self.worlds, f)
            .map_or(0.0, |t| (t.translation - target.translation).length())
    }

    /// Recomputes world poses of `joints` (each after its parent) from the current angles.
    fn fk_joints(&mut self, rig: &HandRig, joints: &[usize]) {
        for &j in joints {
            let joint = &rig.joints[j];
            let parent = joint.parent.map_or(self.pose.wrist, |p| self.worlds[p]);
            let local = Pose::new(
                joint.rest.rotation * self.pose.rotations[j],
                joint.rest.translation,
            );
            self.worlds[j] = parent.mul_pose(&local);
        }
    }

    /// World axis of a DoF at the current angles (exact derivative of `R_y R_x R_z`).
    fn dof_axis(&self, rig: &HandRig, d: Dof) -> DVec3 {
        let joint = &rig.joints[d.joint];
        let parent = joint.parent.map_or(self.pose.wrist, |p| self.worlds[p]);
        let base = parent.rotation * joint.rest.rotation;
        let a = self.pose.angles[d.joint];
        match d.axis {
            0 => base * (DQuat::from_rotation_y(a.y) * DVec3::X),
            1 => base * DVec3::Y,
            _ => self.worlds[d.joint].rotation * DVec3::Z,
        }
    }

    /// Tip residual: position error and weighted pad orientation error.
    fn residual(&self, rig: &HandRig, f: usize, target: &Pose, w_o: f64) -> (Pose, DVec3, DVec3) {
        let tip = rig
            .fingertip_from_worlds(&self.worlds, f)
            .unwrap_or(self.pose.wrist);
        let e_p = target.translation - tip.translation;
        let e_o = if w_o > 0.0 {
            rotation_difference(target.rotation, tip.rotation) * w_o
        } else {
            DVec3::ZERO
        };
        (tip, e_p, e_o)
    }

    /// Damped least squares on one chain with the wrist held; returns iterations used.
    /// One finger's solve from the warm start; if that stalls short of the target (a joint
    /// pinned at a limit on the wrong branch of a redundant chain: the warm start drifted to
    /// a configuration from which the target is only reachable around the limit), once more
    /// from the middle of the limits, keeping whichever lands closer. A restart can change the
    /// configuration between frames, but only when the warm solution is already failing.
    fn solve_finger(&mut self, rig: &HandRig, f: usize, target: &Pose) -> u32 {
        let mut it = self.solve_finger_from_current(rig, f, target);
        let before = self.tip_error(rig, f, target);
        if before <= self.params.restart_error {
            return it;
        }
        let chain = &rig.fingers[f].joints;
        for (k, &j) in chain.iter().enumerate() {
            self.saved_angles[k] = self.pose.angles[j];
            let lim = self.limits[j];
            self.pose.angles[j] = (lim.min + lim.max) * 0.5;
            self.pose.rotations[j] = joint_rotation(self.pose.angles[j]);
        }
        self.fk_joints(rig, chain);
        it += self.solve_finger_from_current(rig, f, target);
        if self.tip_error(rig, f, target) >= before {
            for (k, &j) in chain.iter().enumerate() {
                self.pose.angles[j] = self.saved_angles[k];
                self.pose.rotations[j] = joint_rotation(self.saved_angles[k]);
            }
            self.fk_joints(rig, chain);
        }
        it
    }

    fn solve_finger_from_current(&mut self, rig: &HandRig, f: usize, target: &Pose) -> u32 {
        let (lo, hi) = (self.finger_dofs[f], self.finger_dofs[f + 1]);
        let n = hi - lo;
        if n == 0 {
            return 0;
        }
        let chain = &rig.fingers[f].joints;
        let p = self.params;
        // Orientation phase first, then position-only polish (module docs).
        let mut polish = p.orientation_weight <= 0.0;
        let mut it = 0;
        while it < p.max_iterations {
            it += 1;
            let w_o = if polish { 0.0 } else { p.orientation_weight };
            let (tip, e_p, e_o) = self.residual(rig, f, target, w_o);
            let err = e_p.length();
            for k in 0..n {
                let d = self.dofs[lo + k];
                let axis = self.dof_axis(rig, d);
                let pj = self.worlds[d.joint].translation;
                self.cols[k] = [axis.cross(tip.translation - pj), axis * w_o];
            }
            let lambda = p.damping + 0.1 * err;
            let largest = self.dls_step(lo, n, e_p, e_o, lambda);
            if !largest.is_finite() {
                break;
            }
            let scale = self.step_scale(largest);
            let moved = self.apply_steps(lo, n, 0, scale);
            self.fk_joints(rig, chain);
            // The orientation phase ends when it stops moving (1e-5 rad) or after half the
            // budget; the polish ends at the tolerance.
            if polish {
                if err < p.tolerance || moved < 1e-9 {
                    break;
                }
            } else if moved < 1e-5 || it >= p.max_iterations / 2 {
                polish = true;
            }
        }
        it
    }

    /// Solves `(JᵀJ + λ²I) Δ = Jᵀe` for one finger's DoFs `lo..lo+n` (columns in `cols`), with
    /// DoFs pressed against a limit removed. Leaves Δ in `b[..n]`; returns its largest entry.
    fn dls_step(&mut self, lo: usize, n: usize, e_p: DVec3, e_o: DVec3, lambda: f64) -> f64 {
        for k in 0..n {
            let [cp, co] = self.cols[k];
            let g = cp.dot(e_p) + co.dot(e_o);
            self.locked[k] = self.at_limit_pushing(lo + k, g);
        }
        let a = &mut self.a[..n * n];
        let b = &mut self.b[..n];
        for r in 0..n {
            let [rp, ro] = self.cols[r];
            b[r] = if self.locked[r] {
                0.0
            } else {
                rp.dot(e_p) + ro.dot(e_o)
            };
            for c in 0..n {
                let [cp, co] = self.cols[c];
                a[r * n + c] = if self.locked[r] || self.locked[c] {
                    0.0
                } else {
                    rp.dot(cp) + ro.dot(co)
                };
            }
            a[r * n + r] += lambda * lambda;
        }
        if !cholesky_solve(a, b, n) {
            b.fill(0.0);
        }
        b.iter().fold(0.0f64, |m, v| m.max(v.abs()))
    }

    fn at_limit_pushing(&self, dof: usize, gradient: f64) -> bool {
        let d = self.dofs[dof];
        let a = self.pose.angles[d.joint][d.axis];
        let lim = &self.limits[d.joint];
        (a >= lim.max[d.axis] - 1e-12 && gradient > 0.0)
            || (a <= lim.min[d.axis] + 1e-12 && gradient < 0.0)
    }

    /// Applies `b[off..off + n]` to DoFs `lo..lo + n` (scaled to `max_step`), clamps to the
    /// limits and refreshes the rotations; returns the largest change actually applied.
    fn apply_steps(&mut self, lo: usize, n: usize, off: usize, scale: f64) -> f64 {
        let mut moved = 0.0f64;
        for k in 0..n {
            let d = self.dofs[lo + k];
            let lim = self.limits[d.joint];
            let a = &mut self.pose.angles[d.joint];
            let old = a[d.axis];
            a[d.axis] = (old + self.b[off + k] * scale).clamp(lim.min[d.axis], lim.max[d.axis]);
            moved = moved.max((a[d.axis] - old).abs());
        }
        for k in 0..n {
            let j = self.dofs[lo + k].joint;
            self.pose.rotations[j] = joint_rotation(self.pose.angles[j]);
        }
        moved
    }

    /// Step scale keeping the largest entry of a step within `max_step`.
    fn step_scale(&self, largest: f64) -> f64 {
        if largest > self.params.max_step {
            self.params.max_step / largest
        } else {
            1.0
        }
    }

    /// One joint damped-least-squares system over the wrist's 6 DoF (world translation, world
    /// rotation about the wrist) and every finger DoF, with the wrist regularised toward `base`.
    fn solve_free(&mut self, rig: &HandRig, base: &Pose, tips: &[Pose]) -> u32 {
        let p = self.params;
        let nd = self.dofs.len();
        let n = nd + 6;
        let mut it = 0;
        while it < p.max_iterations {
            it += 1;
            rig.joint_world_poses(&self.pose, &mut self.worlds);
            self.a[..n * n].fill(0.0);
            self.b[..n].fill(0.0);
            let wrist = self.pose.wrist;
            let mut worst = 0.0f64;
            for (f, target) in tips.iter().enumerate() {
                if !target.is_finite() {
                    continue;
                }
                let (tip, e_p, e_o) = self.residual(rig, f, target, p.orientation_weight);
                worst = worst.max(e_p.length());
                let (lo, hi) = (self.finger_dofs[f], self.finger_dofs[f + 1]);
                let r = tip.translation - wrist.translation;
                for k in 0..3 {
                    let e = DVec3::AXES[k];
                    self.cols[k] = [e, DVec3::ZERO];
                    self.cols[3 + k] = [e.cross(r), e * p.orientation_weight];
                }
                for k in lo..hi {
                    let d = self.dofs[k];
                    let axis = self.dof_axis(rig, d);
                    let pj = self.worlds[d.joint].translation;
                    self.cols[6 + k] = [
                        axis.cross(tip.translation - pj),
                        axis * p.orientation_weight,
                    ];
                }
                // Accumulate JᵀJ and Jᵀe over this finger's columns: wrist 0..6, own 6+lo..6+hi.
                let idx = (0..6).chain(6 + lo..6 + hi);
                for r in idx.clone() {
                    let [rp, ro] = self.cols[r];
                    self.b[r] += rp.dot(e_p) + ro.dot(e_o);
                    for c in idx.clone() {
                        let [cp, co] = self.cols[c];
                        self.a[r * n + c] += rp.dot(cp) + ro.dot(co);
                    }
                }
            }
            // Regularisation rows: w·(wrist − base) → 0.
            let d_t = wrist.translation - base.translation;
            let d_w = rotation_difference(wrist.rotation, base.rotation);
            let (wt2, wr2) = (p.wrist_shift_weight.powi(2), p.wrist_turn_weight.powi(2));
            for k in 0..3 {
                self.a[k * n + k] += wt2;
                self.b[k] -= wt2 * d_t[k];
                self.a[(3 + k) * n + 3 + k] += wr2;
                self.b[3 + k] -= wr2 * d_w[k];
            }
            for k in 0..nd {
                let locked = self.at_limit_pushing(k, self.b[6 + k]);
                if locked {
                    let r = 6 + k;
                    for c in 0..n {
                        self.a[r * n + c] = 0.0;
                        self.a[c * n + r] = 0.0;
                    }
                    self.b[r] = 0.0;
                }
            }
            let lambda = p.damping + 0.1 * worst;
            for k in 0..n {
                self.a[k * n + k] += lambda * lambda;
            }
            if !cholesky_solve(&mut self.a[..n * n], &mut self.b[..n], n) {
                break;
            }
            let largest = self.b[..n].iter().fold(0.0f64, |m, v| m.max(v.abs()));
            if !largest.is_finite() {
                break;
            }
            let scale = self.step_scale(largest);
            let dt = DVec3::new(self.b[0], self.b[1], self.b[2]) * scale;
            let dw = DVec3::new(self.b[3], self.b[4], self.b[5]) * scale;
            let mut w = Pose::new(
                (DQuat::from_scaled_axis(dw) * wrist.rotation).normalize(),
                wrist.translation + dt,
            );
            // Clamp the displacement from the base wrist ("small regularised motion").
            let shift = w.translation - base.translation;
            if shift.length() > p.max_wrist_shift {
                w.translation = base.translation + shift * (p.max_wrist_shift / shift.length());
            }
            let turn = rotation_difference(w.rotation, base.rotation);
            if turn.length() > p.max_wrist_turn {
                let clamped = turn * (p.max_wrist_turn / turn.length());
                w.rotation = (DQuat::from_scaled_axis(clamped) * base.rotation).normalize();
            }
            self.pose.wrist = w;
            let moved = self
                .apply_steps(0, nd, 6, scale)
                .max(dt.length())
                .max(dw.length());
            if moved < 1e-7 || worst < p.tolerance && moved < 1e-5 {
                break;
            }
        }
        self.wrist_rel = base.inverse().mul_pose(&self.pose.wrist);
        rig.joint_world_poses(&self.pose, &mut self.worlds);
        it
    }
}

/// In-place Cholesky solve of the SPD system `a x = b` (row-major `n × n`); `x` replaces `b`.
/// Returns false (leaving garbage) if `a` is not numerically positive definite.
fn cholesky_solve(a: &mut [f64], b: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut d = a[j * n + j];
        for k in 0..j {
            d -= a[j * n + k] * a[j * n + k];
        }
        if d.is_nan() || d <= 0.0 {
            return false;
        }
        let d = d.sqrt();
        a[j * n + j] = d;
        for i in j + 1..n {
            let mut s = a[i * n + j];
            for k in 0..j {
                s -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = s / d;
        }
    }
    for i in 0..n {
        let mut s = b[i];
        for k in 0..i {
            s -= a[i * n + k] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    for i in (0..n).rev() {
        let mut s = b[i];
        for k in i + 1..n {
            s -= a[k * n + i] * b[k];
        }
        b[i] = s / a[i * n + i];
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cholesky_solves_spd_system() {
        let mut a = vec![4.0, 1.0, 0.5, 1.0, 3.0, 0.2, 0.5, 0.2, 2.0];
        let orig = a.clone();
        let x = [0.3, -1.2, 2.0];
        let mut b: Vec<f64> = (0..3)
            .map(|r| (0..3).map(|c| orig[r * 3 + c] * x[c]).sum())
            .collect();
        assert!(cholesky_solve(&mut a, &mut b, 3));
        for k in 0..3 {
            assert!((b[k] - x[k]).abs() < 1e-12);
        }
        let mut bad = vec![0.0, 1.0, 1.0, 0.0];
        assert!(!cholesky_solve(&mut bad, &mut [1.0, 1.0], 2));
    }
}
