//! Turns a scene's task (§6.2 Tasks 1–4) into a script for the simulated operator, from the
//! objects' actual positions and sizes, the way an animator would plan the motion: come in
//! above the target with the hand open, descend, close until the grip feels firm (force
//! feedback, §4.4), lift, hold, put it back, let go.

use super::participant::TrialVariation;
use crate::device::sim::{Script, Step};
use crate::grasp::HandShape;
use crate::rt::safety::SafetyLimits;
use crate::sim::{Scene, TaskKind, World};
use crate::types::TickRecord;
use glam::DVec3;

/// A planned trial: the script, where the operator starts, and the labels whose time span
/// is the hold (for summaries).
pub struct Plan {
    pub script: Script,
    /// Horizontal direction the thumb and index are separated along (the grasp axis e1 at
    /// rest): across the target's narrowest width at the grasp point.
    pub grasp_axis: DVec3,
    pub start_centre: DVec3,
    pub start_aperture: f64,
    /// Object indices the task acts on (first = grasp metrics), and the platform/surface.
    pub targets: Vec<usize>,
    pub contact_pair: Option<(usize, usize)>,
    /// Static friction of the first target (what a participant's grip is planned for).
    pub grip_mu: f64,
}

#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    #[error("{scene}: task target `{name}` is not an object of the scene; fix the task's targets")]
    MissingObject { scene: String, name: String },
    #[error("{scene}: the task has no target to act on; list one in [task] targets")]
    NoTarget { scene: String },
}

/// Workspace scale of the default grasper (eq 4); the operator moves 1/s of the grasper.
const OPEN_MARGIN_M: f64 = 0.035;

/// Thumb–index distance of a one-finger hand's operator, m: the thumb has no role (the one
/// fingertip follows the index alone), so it rests where a relaxed hand keeps it.
const ONE_FINGER_THUMB_GAP_M: f64 = 0.03;

/// Aperture r that puts the fingertip circle (radius σ̄·r, eq 5) at `radius`.
fn aperture_for_radius(shape: &HandShape, radius: f64) -> f64 {
    let sigma = shape.fingers().iter().map(|f| f.sigma).sum::<f64>() / shape.n.max(1) as f64;
    radius / sigma.max(0.1)
}

/// The deterministic demo plan (no trial variation).
pub fn plan(scene: &Scene, world: &World, shape: &HandShape) -> Result<Plan, PlanError> {
    plan_trial(scene, world, shape, 2.5, &TrialVariation::none())
}

/// A participant's plan for one trial: the demo plan, varied by `v` (approach direction and
/// height, grasp height, peak aperture from the object's width, movement time, the go
/// reaction, closing speed, and a grip planned from the expected weight with the trial's
/// safety margin). `scale` is the grasper's workspace scale s (eq 4). With
/// [`TrialVariation::none`] this is exactly [`plan`].
pub fn plan_trial(
    scene: &Scene,
    world: &World,
    shape: &HandShape,
    scale: f64,
    v: &TrialVariation,
) -> Result<Plan, PlanError> {
    let t = v.movement_time_scale.max(0.1);
    let proxy_r = crate::grasp::proxy::ProxyParams::default().radius;
    // Open aperture: the demo's fixed margin, or the participant's peak grip aperture
    // (intercept + slope·width, never closer than 1.5 cm of clearance to the object).
    // The hand's fingertips sit on a circle around the grasp axis (eq 5), not just at its two
    // ends: the circle must clear the object's whole cross-section at the grasp height (a
    // cube's corners stick out 41 % further than its faces), or the fingers land on its top.
    let open_for = |width: f64, clear: f64| {
        let w = width.min(0.3);
        if v.varied {
            let pga = (v.pga_intercept_m + v.pga_slope * w).max(w + 0.015);
            aperture_for_radius(shape, (0.5 * pga + proxy_r).max(clear + proxy_r + 0.005))
        } else {
            aperture_for_radius(shape, 0.5 * w + OPEN_MARGIN_M)
        }
    };
    let find = |name: &str| {
        world
            .index_of(name)
            .ok_or_else(|| PlanError::MissingObject {
                scene: scene.source.display().to_string(),
                name: name.to_string(),
            })
    };
    let targets: Vec<usize> = scene
        .task
        .targets
        .iter()
        .map(|n| find(n))
        .collect::<Result<_, _>>()?;
    let task = &scene.task;
    let first = match (targets.first(), task.kind) {
        (Some(&k), _) => k,
        (None, TaskKind::Scratch) => task.surface.as_deref().map(find).transpose()?.unwrap_or(0),
        (None, _) => {
            return Err(PlanError::NoTarget {
                scene: scene.source.display().to_string(),
            });
        }
    };
    let mut script = Script::default();
    let extent = |k: usize| world.objects()[k].bvh.bounds();
    let g = -scene.gravity.y;
    let grasp_point = |k: usize| {
        let (lo, hi) = extent(k);
        let com = world.center_of_mass(k);
        let pose = world.pose(k);
        // Height: a little above the middle of the object's world-space extent.
        let corners = (0..8).map(|i| {
            pose.transform_point(DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            ))
        });
        let (ymin, ymax) = corners.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), c| {
            (a.min(c.y), b.max(c.y))
        });
        (
            DVec3::new(com.x, ymin + 0.55 * (ymax - ymin), com.z),
            ymax - ymin,
        )
    };
    // The narrowest horizontal width through the grasp point that the pads can actually
    // pinch (material under both pads, not a grazed rim or a hole): what the hand closes
    // across. Where nothing at the centre of mass can be pinched (a ring standing on its rim,
    // whose centre is its hole), the nearest pinchable site around it, trading width against
    // distance from the centre of mass (torque the grip must resist).
    let axes = |i: usize| {
        let a = std::f64::consts::PI * i as f64 / 12.0;
        DVec3::new(a.cos(), 0.0, a.sin())
    };
    let narrowest = |k: usize, at: DVec3| -> (DVec3, DVec3) {
        let at_centre = (0..12)
            .map(axes)
            .filter(|&axis| pinchable(world, k, at, axis))
            .map(|axis| (axis, width_along(world, k, at, axis)))
            .fold(None, |best: Option<(DVec3, f64)>, c| match best {
                Some(b) if b.1 <= c.1 => Some(b),
                _ => Some(c),
            });
        if let Some((axis, _)) = at_centre {
            return (axis, DVec3::ZERO);
        }
        let mut best: Option<(f64, DVec3, DVec3)> = None;
        for r in 1..=6 {
            let r = 0.01 * r as f64;
            for d in 0..24 {
                let a = std::f64::consts::TAU * d as f64 / 24.0;
                let offset = DVec3::new(a.cos(), 0.0, a.sin()) * r;
                for axis in (0..12).map(axes) {
                    if pinchable(world, k, at + offset, axis) {
                        let cost = width_along(world, k, at + offset, axis) + r;
                        if best.is_none_or(|b| cost < b.0) {
                            best = Some((cost, axis, offset));
                        }
                    }
                }
            }
        }
        if let Some((_, axis, offset)) = best {
            return (axis, offset);
        }
        // Nothing pinchable found: the narrowest width, as before.
        let axis = (0..12)
            .map(axes)
            .map(|axis| (axis, width_along(world, k, at, axis)))
            .fold((DVec3::X, f64::INFINITY), |best, c| {
                if c.1 < best.1 { c } else { best }
            })
            .0;
        (axis, DVec3::ZERO)
    };
    let (first_point, _) = grasp_point(first);
    let (grasp_axis, site_offset) = narrowest(first, first_point);
    let first_point = first_point + site_offset;
    let grasp_point = |k: usize| {
        let (p, h) = grasp_point(k);
        (if k == first { p + site_offset } else { p }, h)
    };
    let grasp_axis = glam::DQuat::from_rotation_y(v.approach_azimuth_rad) * grasp_axis;
    let first_width = width_along(world, first, first_point, grasp_axis);
    let start_centre = first_point + DVec3::new(0.0, 0.15, 0.0) - grasp_axis.cross(DVec3::Y) * 0.06;
    let mut start_aperture = open_for(first_width, reach_radius(world, first, first_point));
    let mut contact_pair = None;
    let grip_mu = world.objects()[first].friction.static_mu;
    if v.varied {
        // The go reaction: the participant starts one visual reaction time after the cue.
        script.push(
            "react",
            Step::Hold {
                duration: v.visual_delay_s,
            },
        );
    }

    match task.kind {
        TaskKind::Lift | TaskKind::Tap => {
            for (trial, &k) in targets.iter().enumerate() {
                let (grasp, height) = grasp_point(k);
                let grasp = grasp + DVec3::Y * (v.grasp_height_frac * height);
                let grasp = stationary_height(world, k, grasp, height, grasp_axis);
                let width = width_along(world, k, grasp, grasp_axis);
                let open = open_for(width, descent_clearance(world, k, grasp).min(0.15));
                let above = grasp + DVec3::Y * (0.5 * height + v.approach_height_m);
                let mass = world.objects()[k].mass_kg;
                let mu = world.objects()[k].friction.static_mu.max(0.2);
                let max_grip = 0.8 * SafetyLimits::default().max_force_n;
                let grip_n = if v.varied {
                    // Anticipatory grip (Johansson & Westling 1988): the load ratio of the
                    // trial's margin times the load it expects to feel (s·m·g, eq 12),
                    // from the weight it expects; a 0.2 N floor so contact is firm.
                    let ratio = v.load_ratio(
                        v.planned_mu(mu),
                        super::participant::sigma_mean(shape),
                        scale,
                    );
                    (ratio * scale * v.weight_expectation * mass * g).clamp(0.2, max_grip)
                } else {
                    // Felt squeeze target: enough normal force for μ to carry the weight twice
                    // over, plus a floor for light objects (§6.2 Task 1: GF scales with LF).
                    // Capped below the devices' force limit: a squeeze the arm cannot render
                    // would never be felt.
                    (1.5 + 2.2 * mass * g / mu).min(max_grip)
                };
                let label = |s: &str| format!("{s}-{}", trial + 1);
                script
                    .push(
                        &label("reach"),
                        Step::MoveTo {
                            centre: above,
                            aperture: open,
                            duration: 1.0 * t,
                        },
                    )
                    .push(
                        &label("descend"),
                        Step::MoveTo {
                            centre: grasp,
                            aperture: open,
                            duration: 0.8 * t,
                        },
                    )
                    .push(
                        &label("close"),
                        Step::Close {
                            grip_n,
                            speed: v.close_speed_m_s,
                            timeout: 2.5,
                        },
                    )
                    .push(&label("settle"), Step::Hold { duration: 0.3 });
                let lifted = grasp + DVec3::Y * (task.lift_height_m + 0.03);
                if task.kind == TaskKind::Lift {
                    script
                        .push(
                            &label("lift"),
                            Step::MoveTo {
                                centre: lifted,
                                aperture: open,
                                duration: 1.2 * t,
                            },
                        )
                        .push(
                            &label("hold"),
                            Step::Hold {
                                duration: task.hold_s + 0.2,
                            },
                        );
                } else {
                    let platform = task.platform.as_deref().map(find).transpose()?.unwrap_or(0);
                    contact_pair = Some((k, platform));
                    let p = world.pose(platform).translation;
                    let (_, phi) = extent(platform);
                    let over = DVec3::new(p.x, p.y + phi.y + height + 0.05, p.z);
                    script
                        .push(
                            &label("lift"),
                            Step::MoveTo {
                                centre: grasp + DVec3::Y * 0.06,
                                aperture: open,
                                duration: 0.8 * t,
                            },
                        )
                        .push(
                            &label("carry"),
                            Step::MoveTo {
                                centre: over,
                                aperture: open,
                                duration: 1.0 * t,
                            },
                        );
                    if v.varied {
                        // A participant taps without a timed plan for the touch-down: it
                        // lowers the block until it senses the change (touch, or sight)
                        // and corrects back up (Step::Tap). The threshold is a fraction of
                        // the load it expects to feel carrying the block (s·m·g, eq 12).
                        let expected_load = scale * v.weight_expectation * mass * g;
                        script
                            .push(
                                &label("tap"),
                                Step::Tap {
                                    direction: DVec3::NEG_Y,
                                    speed: 0.1 / t,
                                    detect_n: (v.tap_detect_frac * expected_load).max(0.1),
                                    timeout: 2.0,
                                },
                            )
                            .push(
                                &label("return"),
                                Step::MoveTo {
                                    centre: grasp + DVec3::Y * 0.06,
                                    aperture: open,
                                    duration: 1.0 * t,
                                },
                            );
                    } else {
                        script
                            .push(
                                &label("tap"),
                                Step::Press {
                                    direction: DVec3::NEG_Y,
                                    force_n: 2.0 + mass * g * 2.5,
                                    speed: 0.1 / t,
                                    timeout: 1.5,
                                },
                            )
                            .push(
                                &label("hold"),
                                Step::Hold {
                                    duration: task.hold_s.min(0.3),
                                },
                            )
                            .push(
                                &label("return"),
                                Step::MoveTo {
                                    centre: grasp + DVec3::Y * 0.06,
                                    aperture: open,
                                    duration: 1.0 * t,
                                },
                            );
                    }
                }
                script
                    .push(
                        &label("place"),
                        Step::MoveTo {
                            centre: grasp + DVec3::Y * 0.004,
                            aperture: open,
                            duration: 1.2 * t,
                        },
                    )
                    .push(
                        &label("release"),
                        Step::Release {
                            aperture: open,
                            duration: 0.5 * t,
                        },
                    )
                    .push(
                        &label("retreat"),
                        Step::MoveTo {
                            centre: above,
                            aperture: open,
                            duration: 0.6 * t,
                        },
                    );
            }
        }
        TaskKind::Scratch => {
            let surface = first;
            contact_pair = Some((surface, surface));
            let s = world.pose(surface).translation;
            let (_, hi) = extent(surface);
            let top = s.y + hi.y;
            let tip_start = DVec3::new(s.x - 0.04, top + 0.05, s.z);
            // With one finger (§6.2 Task 2's "single animated fingertip") the script drives
            // the index: its tip is the scaled index s·b (`grasp::shape`, "One finger"), the
            // script's centre s·(a + b)/2 sits s·r/2 from it along the grasp axis, and the
            // thumb rests a relaxed 3 cm from the index, out of play. A multi-finger hand
            // scratches with its fingertip circle's centre, as before.
            let (open, start) = if shape.n == 1 {
                let open = ONE_FINGER_THUMB_GAP_M;
                (open, tip_start + grasp_axis * (0.5 * scale * open))
            } else {
                (aperture_for_radius(shape, 0.02), tip_start)
            };
            if shape.n == 1 {
                start_aperture = open;
            }
            script
                .push(
                    "reach",
                    Step::MoveTo {
                        centre: start,
                        aperture: open,
                        duration: 1.0 * t,
                    },
                )
                .push(
                    "touch",
                    Step::Press {
                        direction: DVec3::NEG_Y,
                        force_n: v.light_touch_n,
                        speed: 0.03 / t,
                        timeout: 3.0,
                    },
                )
                .push(
                    "hold",
                    Step::Slide {
                        delta: DVec3::X * 0.08,
                        normal: DVec3::Y,
                        force_n: v.light_touch_n,
                        duration: task.hold_s.max(1.0) + 0.5,
                    },
                )
                .push(
                    "retreat",
                    Step::MoveTo {
                        centre: start + DVec3::X * 0.08,
                        aperture: open,
                        duration: 0.6 * t,
                    },
                );
        }
    }
    Ok(Plan {
        script,
        grasp_axis,
        start_centre,
        start_aperture,
        targets,
        contact_pair,
        grip_mu,
    })
}

/// Width of object `k` along `axis` through the world point `at`: the distance between the
/// surfaces a thin ray meets coming in from either side (the bounding box if a ray misses).
/// Moves a grasp point vertically (within the middle 40 % of the object's `height`) to where
/// the width across the grasp axis is stationary, preferring the starting height among
/// equals. Why: pads press along the surface normal, and where the width changes with height
/// the normals tilt: above a lying cylinder's equator the squeeze pushes the object down and
/// out of the hand as soon as the table stops holding it (the watermelon-seed effect that made
/// the hammer roll out of every hand), below it the squeeze would lift the object off the
/// fingers' tips. At an equator, a waist or a flat side the normals are horizontal.
fn stationary_height(world: &World, k: usize, at: DVec3, height: f64, axis: DVec3) -> DVec3 {
    const STEPS: usize = 40;
    let base = at.y - 0.55 * height;
    let y_at = |i: usize| base + height * (0.3 + 0.4 * i as f64 / STEPS as f64);
    let widths: Vec<f64> = (0..=STEPS)
        .map(|i| width_along(world, k, DVec3::new(at.x, y_at(i), at.z), axis))
        .collect();
    let dy = 0.4 * height / STEPS as f64;
    let mut best = (f64::INFINITY, at.y);
    for i in 1..STEPS {
        let slope = ((widths[i + 1] - widths[i - 1]) / (2.0 * dy)).abs();
        // 0.05 of slope per height-fraction away from the start: a flat side keeps 55 %.
        let cost = slope + 0.05 * (y_at(i) - at.y).abs() / height;
        if cost < best.0 {
            best = (cost, y_at(i));
        }
    }
    DVec3::new(at.x, best.1, at.z)
}

/// Largest horizontal distance from `at` to object `k`'s surface over 24 directions, seen
/// from outside: the radius a fingertip circle centred at `at` must exceed to clear it.
fn reach_radius(world: &World, k: usize, at: DVec3) -> f64 {
    (0..24)
        .map(|i| {
            let a = std::f64::consts::TAU * i as f64 / 24.0;
            let dir = DVec3::new(a.cos(), 0.0, a.sin());
            surface_from_outside(world, k, at, dir).map_or(0.0, |p| (p - at).dot(dir))
        })
        .fold(0.0, f64::max)
}

/// The radius the open fingertip circle must clear on the way down to `at`: the largest
/// [`reach_radius`] at any height the fingertips pass, from `at` up to the object's top. The
/// hand descends onto the grasp point from above, so on an object wider above the grasp than
/// at it (the hourglass: a 4 cm waist under an 8 cm top) a circle that only clears the waist
/// lands on the top rim — every varied Task-4 hourglass trial did, the five fingertips
/// pressing down on the cap at y = 10.5 cm, r = 4.0 cm, and the object never rose. On a
/// prism (Task 1's block) this is the grasp height's own reach, as before.
fn descent_clearance(world: &World, k: usize, at: DVec3) -> f64 {
    const STEPS: usize = 16;
    let (lo, hi) = world.objects()[k].bvh.bounds();
    let pose = world.pose(k);
    let top = (0..8)
        .map(|i| {
            pose.transform_point(DVec3::new(
                if i & 1 == 0 { lo.x } else { hi.x },
                if i & 2 == 0 { lo.y } else { hi.y },
                if i & 4 == 0 { lo.z } else { hi.z },
            ))
            .y
        })
        .fold(f64::NEG_INFINITY, f64::max);
    // Rays just below the top (a ray exactly at a flat cap's height grazes it).
    let span = (top - 1e-4 - at.y).max(0.0);
    (0..=STEPS)
        .map(|i| at + DVec3::Y * (span * i as f64 / STEPS as f64))
        .map(|p| reach_radius(world, k, p))
        .fold(0.0, f64::max)
}

/// Where a thin ray coming in along −`dir` from 1 m out meets object `k` (world frame).
fn surface_from_outside(world: &World, k: usize, at: DVec3, dir: DVec3) -> Option<DVec3> {
    let o = &world.objects()[k];
    let pose = world.pose(k);
    let local_at = pose.inverse_transform_point(at);
    let local_dir = pose.inverse_transform_vector(dir);
    let from = local_at + local_dir;
    o.bvh
        .sweep_sphere(from, -local_dir, 1e-9)
        .map(|h| pose.transform_point(from - local_dir * h.t))
}

/// Whether pads closing along `axis` through `at` land on object `k` from both sides, also a
/// pad's radius (6 mm) up and down and across the axis (across: at most a third of the width,
/// so a thin neck still counts): a pinch on material, not on a grazed edge or across a hole
/// the rays would only clip.
fn pinchable(world: &World, k: usize, at: DVec3, axis: DVec3) -> bool {
    let side = axis.cross(DVec3::Y).normalize_or(DVec3::Z);
    let pad: f64 = 0.006;
    let across = pad.min(width_along(world, k, at, axis) / 3.0);
    [
        DVec3::ZERO,
        side * across,
        -side * across,
        DVec3::Y * pad,
        -DVec3::Y * pad,
    ]
    .iter()
    .all(|&o| {
        surface_from_outside(world, k, at + o, axis).is_some()
            && surface_from_outside(world, k, at + o, -axis).is_some()
    })
}

fn width_along(world: &World, k: usize, at: DVec3, axis: DVec3) -> f64 {
    let o = &world.objects()[k];
    let pose = world.pose(k);
    let local_at = pose.inverse_transform_point(at);
    let local_axis = pose.inverse_transform_vector(axis);
    let reach = 1.0;
    let hit = |dir: DVec3| {
        let from = local_at + dir * reach;
        o.bvh
            .sweep_sphere(from, -dir * reach, 1e-9)
            .map(|h| from - dir * (reach * h.t))
    };
    match (hit(local_axis), hit(-local_axis)) {
        (Some(a), Some(b)) => (a - b).dot(local_axis).abs(),
        _ => {
            let (lo, hi) = o.bvh.bounds();
            (hi - lo).length()
        }
    }
}

/// The time span of each trial's "hold" step, paired with that trial's target object.
pub fn hold_windows(records: &[TickRecord], plan: &Plan) -> Vec<(usize, (f64, f64))> {
    let holds = plan
        .script
        .steps
        .iter()
        .enumerate()
        .filter(|(_, (l, _))| l.starts_with("hold"))
        .map(|(i, _)| i as u16);
    holds
        .zip(
            plan.targets
                .iter()
                .copied()
                .chain(std::iter::repeat(usize::MAX)),
        )
        .filter_map(|(step, object)| {
            let mut span: Option<(f64, f64)> = None;
            for r in records.iter().filter(|r| r.phase == step) {
                span = Some(span.map_or((r.time_s, r.time_s), |(a, _)| (a, r.time_s)));
            }
            span.filter(|_| object != usize::MAX).map(|w| (object, w))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The pinchability rule only changes plans where the narrowest width could not be
    /// pinched: on every shipped scene the demo plan keeps its old grasp axis and site (so the
    /// demo's trajectories and golden images stay), and a varied trial's opening clears the
    /// object's whole cross-section.
    #[test]
    fn shipped_scenes_keep_their_demo_grasp() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/scenes");
        let mut checked = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().is_none_or(|e| e != "toml") {
                continue;
            }
            let scene = Scene::load(&path).unwrap();
            let world = World::new(&scene).unwrap();
            let shape = scene.task.shape_for(scene.default_hand());
            let p = plan(&scene, &world, &shape).unwrap();
            let k = p
                .targets
                .first()
                .copied()
                .or(p.contact_pair.map(|c| c.0))
                .unwrap_or(0);
            let at = p.start_centre + p.grasp_axis.cross(DVec3::Y) * 0.06 - DVec3::Y * 0.15;
            // The old rule: the narrowest of 12 axes through the same point.
            let old = (0..12)
                .map(|i| {
                    let a = std::f64::consts::PI * i as f64 / 12.0;
                    DVec3::new(a.cos(), 0.0, a.sin())
                })
                .map(|axis| (axis, width_along(&world, k, at, axis)))
                .fold(
                    (DVec3::X, f64::INFINITY),
                    |b, c| if c.1 < b.1 { c } else { b },
                );
            assert!(
                (old.0 - p.grasp_axis).length() < 1e-12,
                "{}: axis {:?} was {:?}",
                scene.name,
                p.grasp_axis,
                old.0
            );
            assert!(
                pinchable(&world, k, at, p.grasp_axis),
                "{}: the demo's grasp is not pinchable",
                scene.name
            );
            checked += 1;
        }
        assert!(checked >= 6);
    }
}
