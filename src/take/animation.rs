//! A take as skeletal animation: the hand pose q (§4.5) solved by IK for each exported frame
//! from the compliant fingertips h̃, and the objects' pose tracks, written as glTF.
//!
//! IK belongs to the consumers of records (DESIGN §1), so it runs here, at export, never on
//! the real-time thread.

use super::TakeError;
use super::format::Take;
use crate::hand::ik::{IkSolver, WristMode};
use crate::hand::rig::{HandPose, HandRig};
use crate::record::TickRecord;
use crate::sim::World;
use crate::types::Morphology;
use std::path::Path;

/// IK per exported frame (60 fps) and the glTF export of hand and objects.
pub fn export_animation(
    take: &Take,
    hand: Morphology,
    world: &World,
    path: &Path,
) -> Result<(), TakeError> {
    export_animation_with_rig(
        take,
        &HandRig::procedural(hand),
        WristMode::Fixed,
        world,
        path,
    )
}

/// [`export_animation`] with any rig, e.g. an imported glTF skin ([`HandRig::from_gltf`]),
/// whose proportions may need the free wrist (`hand::wrist_fit` docs).
pub fn export_animation_with_rig(
    take: &Take,
    rig: &HandRig,
    wrist: WristMode,
    world: &World,
    path: &Path,
) -> Result<(), TakeError> {
    let rig = rig.clone();
    let frames = hand_frames_with(take, &rig, 60.0, wrist);
    let tracks: Vec<crate::take::export_gltf::ObjectTrack> = world
        .objects()
        .iter()
        .enumerate()
        .map(|(i, o)| {
            let poses = sample(take, 60.0)
                .map(|r| (r.time_s, r.objects[i]))
                .collect();
            (o.name.clone(), o.bvh.mesh(), poses)
        })
        .collect();
    crate::take::export_gltf::export_glb(path, &rig, &frames, &tracks)?;
    Ok(())
}

/// Records at `fps` (nearest previous tick).
fn sample(take: &Take, fps: f64) -> impl Iterator<Item = &TickRecord> {
    let mut next = 0.0;
    take.frames.iter().filter(move |r| {
        if r.time_s + 1e-9 >= next {
            next += 1.0 / fps;
            true
        } else {
            false
        }
    })
}

/// The hand pose q (§4.5) for each exported frame, from the compliant fingertips.
pub fn hand_frames(take: &Take, rig: &HandRig, fps: f64) -> Vec<(f64, HandPose)> {
    hand_frames_with(take, rig, fps, WristMode::Fixed)
}

/// [`hand_frames`] with a chosen wrist mode.
pub fn hand_frames_with(
    take: &Take,
    rig: &HandRig,
    fps: f64,
    wrist: WristMode,
) -> Vec<(f64, HandPose)> {
    let mut ik = IkSolver::new(rig);
    sample(take, fps)
        .map(|r| {
            let out = &r.output;
            let tips = &out.compliant[..out.n];
            let mut result = ik.solve(rig, &out.grasper.pose, tips, wrist);
            // The free wrist converges over a few warm solves; export can afford them.
            for _ in 0..8 {
                if wrist == WristMode::Fixed
                    || result.tip_error_m[..out.n].iter().all(|&e| e <= 5e-4)
                {
                    break;
                }
                result = ik.solve(rig, &out.grasper.pose, tips, wrist);
            }
            // Still short by more than a millimetre: the warm start may have drifted into a
            // configuration that cannot reach (wrist and fingers both at odds); a cold solve
            // from the rest pose may find the reachable one. Keep whichever lands closer.
            let worst = |e: &[f64]| e.iter().cloned().fold(0.0, f64::max);
            if worst(&result.tip_error_m[..out.n]) > 1e-3 {
                let mut cold = IkSolver::new(rig);
                let mut alt = cold.solve(rig, &out.grasper.pose, tips, wrist);
                for _ in 0..16 {
                    alt = cold.solve(rig, &out.grasper.pose, tips, wrist);
                }
                if worst(&alt.tip_error_m[..out.n]) < worst(&result.tip_error_m[..out.n]) {
                    ik = cold;
                    result = alt;
                }
            }
            (r.time_s, result.pose)
        })
        .collect()
}
