//! The abstract grasper of §4.1 (eq 1–4): two tracked fingertips become one rigid frame `g`
//! and a scalar aperture `r`.
//!
//! Why a frame rather than two points: the animated hand has more fingers than the user has
//! tracked, so the inputs are first reduced to "where is the grasp, which way does it face, how
//! open is it", and the fingers are then arrayed inside that frame by [`super::shape`].
//!
//! Frame (eq 4), all in the world frame:
//! * `e1 = (a_p − b_p)/|a_p − b_p|`: the *grasp axis*, from the index toward the thumb;
//! * `e2 = (e1 × d)/|e1 × d|`, with `d` the index pointing direction (`b_e1` of eq 1, from a
//!   gimbal, or [`GrasperParams::index_hint`] without one);
//! * `e3 = e1 × e2`. Since `d` lies in the `e1`–`e3` plane with `d·e3 = −|e1 × d|`, `e3`
//!   points *against* the fingers, toward the knuckles. `e1`–`e2` is the *grasp plane*.
//!
//! Degenerate inputs never produce NaN; [`GrasperTracker`] holds the last valid state instead and
//! says so in [`GrasperUpdate::held`], because the feedback Jacobian
//! ([`super::feedback::jacobian`]) must know the frame did not move.

use glam::{DMat3, DQuat, DVec3};
use serde::{Deserialize, Serialize};

use crate::math::Pose;
pub use crate::types::{Degeneracy, FingertipInput, Grasper};

/// Tuning of the grasper. Non-finite or out-of-range values are replaced by the defaults
/// in [`GrasperTracker::new`], so no parameter value can make the update panic or emit NaN.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct GrasperParams {
    /// Workspace scale `s` of eq 4 (the paper uses 2.5): device motion is magnified so a small
    /// desktop workspace covers the scene. The aperture (eq 3) is *not* scaled, as in the paper,
    /// so the hand's size does not change with `s`.
    pub scale: f64,
    /// Pointing direction `d` used for `e2` when the input has no gimbal. Default: forward,
    /// −Z (the user faces −Z with +Y up). Why forward and not "fingers down" (−Y): the common
    /// pen-like pinch has the thumb below the index, i.e. a near-vertical grasp axis, which
    /// would be parallel to −Y and leave `e2` undefined exactly in the most frequent pose;
    /// the grasp axis of a pinch is almost never along the forearm, so −Z stays well
    /// conditioned. Normalised on use; zero or non-finite falls back to −Z.
    pub index_hint: DVec3,
    /// Below this aperture (metres) the fingertips count as coincident and the rotation is held.
    /// Default 1 mm: with ~0.1 mm tracking noise, a shorter axis would jitter by more than 5°.
    pub min_aperture: f64,
    /// Smallest angle (radians) between the pointing direction and the grasp axis for which `e2`
    /// is trusted. Default 5°: the frame's twist rate grows like `cot(angle)/r` (see
    /// [`super::feedback`]), so closer to the singularity small hand motions spin the hand.
    pub min_axis_angle: f64,
}

impl Default for GrasperParams {
    fn default() -> Self {
        Self {
            scale: 2.5,
            index_hint: DVec3::NEG_Z,
            min_aperture: 1e-3,
            min_axis_angle: 5f64.to_radians(),
        }
    }
}

impl GrasperParams {
    /// Replaces unusable values by defaults, so the update can trust every field.
    fn sanitized(self) -> Self {
        let d = Self::default();
        let hint = self.index_hint.normalize_or_zero();
        Self {
            scale: if self.scale.is_finite() {
                self.scale
            } else {
                d.scale
            },
            index_hint: if hint == DVec3::ZERO || !hint.is_finite() {
                d.index_hint
            } else {
                hint
            },
            // A floor keeps `(a − b)/r` well away from division by (sub)normal numbers.
            min_aperture: if self.min_aperture.is_finite() {
                self.min_aperture.max(MIN_APERTURE_FLOOR)
            } else {
                d.min_aperture
            },
            min_axis_angle: if self.min_axis_angle.is_finite() {
                self.min_axis_angle.clamp(0.0, std::f64::consts::FRAC_PI_2)
            } else {
                d.min_axis_angle
            },
        }
    }
}

/// The grasp axis `e1` of a one-finger hand (world −Y): with no second fingertip there is no
/// `(a − b)/r`, and the finger's pad (which faces `+e1` at `φ = π`, eq 5) should face the way
/// a person presses a surface they scratch: down.
pub const SINGLE_FINGER_AXIS: DVec3 = DVec3::NEG_Y;

/// Aperture below which `(a − b)/r` is never formed, whatever `min_aperture` says.
const MIN_APERTURE_FLOOR: f64 = 1e-12;
/// `|e1 × d|` below which `e2` is never formed, whatever `min_axis_angle` says.
const MIN_SIN_FLOOR: f64 = 1e-9;

/// Result of one [`GrasperTracker::update`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrasperUpdate {
    pub grasper: Grasper,
    /// `None` when eq 3–4 were evaluated in full; otherwise what was held and why.
    pub held: Option<Degeneracy>,
    /// Workspace scale `s` that placed the grasper; the feedback Jacobian (eq 11) needs it.
    pub scale: f64,
}

/// Evaluates eq 3–4 frame after frame, holding the last valid state through degenerate input.
///
/// Before the first valid rotation the fallback frame is built from `e1 = +X` and the pointing
/// hint (the identity with the default −Z hint; the identity outright if the hint is along X),
/// at the origin with zero aperture, so even a first frame of NaN yields a usable grasper.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GrasperTracker {
    params: GrasperParams,
    last: Grasper,
    has_valid_rotation: bool,
}

impl GrasperTracker {
    pub fn new(params: GrasperParams) -> Self {
        let params = params.sanitized();
        let rotation =
            frame_rotation(DVec3::X, params.index_hint, MIN_SIN_FLOOR).unwrap_or(DQuat::IDENTITY);
        Self {
            params,
            last: Grasper {
                pose: Pose::new(rotation, DVec3::ZERO),
                aperture: 0.0,
                pointing: params.index_hint,
            },
            has_valid_rotation: false,
        }
    }

    /// The parameters in use, after sanitising.
    pub fn params(&self) -> &GrasperParams {
        &self.params
    }

    /// The most recent grasper (the fallback before any update).
    pub fn last(&self) -> &Grasper {
        &self.last
    }

    /// Whether any update so far produced a rotation from eq 4 (rather than the fallback).
    pub fn has_valid_rotation(&self) -> bool {
        self.has_valid_rotation
    }

    /// Eq 3–4 for one input frame. Allocation-free, never panics, never returns non-finite
    /// values.
    pub fn update(&mut self, input: &FingertipInput) -> GrasperUpdate {
        let p = &self.params;
        let a = input.thumb;
        let b = input.index;
        let dir_finite = input.index_dir.is_none_or(|d| d.is_finite());
        let diff = a - b;
        let aperture = diff.length();
        let position = 0.5 * p.scale * (a + b);
        let all_finite = a.is_finite()
            && b.is_finite()
            && dir_finite
            && aperture.is_finite()
            && position.is_finite();
        if !all_finite {
            return self.result(Some(Degeneracy::NonFinite));
        }

        self.last.pose.translation = position;
        self.last.aperture = aperture;
        if aperture < p.min_aperture {
            return self.result(Some(Degeneracy::CoincidentTips));
        }

        // The gimbal's direction may have any length; zero means "no usable direction".
        let pointing = match input.index_dir {
            Some(d) => d.normalize_or_zero(),
            None => p.index_hint,
        };
        let e1 = diff / aperture;
        let min_sin = p.min_axis_angle.sin().max(MIN_SIN_FLOOR);
        let Some(rotation) = frame_rotation(e1, pointing, min_sin) else {
            return self.result(Some(Degeneracy::PointingAlongAxis));
        };
        self.accept_rotation(rotation, pointing)
    }

    /// The grasper of a one-finger hand (`grasp::shape`, "One finger"): eq 4 with the grasp
    /// axis fixed to [`SINGLE_FINGER_AXIS`] (world down) instead of `(a − b)/r`, the origin on
    /// the scaled index `s·b` instead of the scaled midpoint, and no aperture (`r = 0`), so
    /// nothing of it depends on the thumb. The pointing direction still gives `e2`, `e3`
    /// (gimbal or hint); pointing straight down holds the rotation like
    /// [`Degeneracy::PointingAlongAxis`]. Allocation-free, never panics or returns non-finite
    /// values.
    pub fn update_single(&mut self, input: &FingertipInput) -> GrasperUpdate {
        let p = &self.params;
        let b = input.index;
        let position = p.scale * b;
        if !(b.is_finite() && position.is_finite() && input.index_dir.is_none_or(|d| d.is_finite()))
        {
            return self.result(Some(Degeneracy::NonFinite));
        }
        self.last.pose.translation = position;
        self.last.aperture = 0.0;
        let pointing = match input.index_dir {
            Some(d) => d.normalize_or_zero(),
            None => p.index_hint,
        };
        let min_sin = p.min_axis_angle.sin().max(MIN_SIN_FLOOR);
        let Some(rotation) = frame_rotation(SINGLE_FINGER_AXIS, pointing, min_sin) else {
            if !self.has_valid_rotation {
                // Before any usable direction: down-facing from the (always usable) hint
                // or, were the hint vertical too, forward.
                self.last.pose.rotation = frame_rotation(SINGLE_FINGER_AXIS, p.index_hint, min_sin)
                    .or_else(|| frame_rotation(SINGLE_FINGER_AXIS, DVec3::NEG_Z, min_sin))
                    .unwrap_or(DQuat::IDENTITY);
            }
            return self.result(Some(Degeneracy::PointingAlongAxis));
        };
        self.accept_rotation(rotation, pointing)
    }

    /// Takes a usable frame rotation as the grasper's. q and −q are the same rotation;
    /// staying in one hemisphere keeps the quaternion itself continuous for consumers that
    /// interpolate or difference it component-wise.
    fn accept_rotation(&mut self, rotation: DQuat, pointing: DVec3) -> GrasperUpdate {
        self.last.pose.rotation = if rotation.dot(self.last.pose.rotation) < 0.0 {
            -rotation
        } else {
            rotation
        };
        self.last.pointing = pointing;
        self.has_valid_rotation = true;
        self.result(None)
    }

    fn result(&self, held: Option<Degeneracy>) -> GrasperUpdate {
        GrasperUpdate {
            grasper: self.last,
            held,
            scale: self.params.scale,
        }
    }
}

/// `[e1 e2 e3]` of eq 4 from a unit grasp axis and a unit pointing direction; `None` when
/// `|e1 × d| < min_sin` (including `d = 0`), where `e2` is undefined or ill-conditioned.
fn frame_rotation(e1: DVec3, pointing: DVec3, min_sin: f64) -> Option<DQuat> {
    let v = e1.cross(pointing);
    let c = v.length();
    if c.is_nan() || c < min_sin {
        return None;
    }
    let e2 = v / c;
    // Re-orthonormalise: e1 is unit only to rounding, and from_mat3 assumes a rotation.
    let e3 = e1.cross(e2).normalize();
    let e1 = e2.cross(e3);
    let q = DQuat::from_mat3(&DMat3::from_cols(e1, e2, e3)).normalize();
    q.is_finite().then_some(q)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_fallback_is_identity() {
        let t = GrasperTracker::new(GrasperParams::default());
        assert_eq!(t.last().pose.rotation, DQuat::IDENTITY);
        assert!(!t.has_valid_rotation());
    }

    #[test]
    fn garbage_params_are_sanitized() {
        let t = GrasperTracker::new(GrasperParams {
            scale: f64::NAN,
            index_hint: DVec3::ZERO,
            min_aperture: f64::INFINITY,
            min_axis_angle: -3.0,
        });
        let p = t.params();
        assert_eq!(p.scale, 2.5);
        assert_eq!(p.index_hint, DVec3::NEG_Z);
        assert_eq!(p.min_aperture, 1e-3);
        assert_eq!(p.min_axis_angle, 0.0);
    }

    /// One finger: the origin is the scaled index whatever the thumb does, the pad axis is
    /// down, the aperture zero; a vertical pointing holds the rotation.
    #[test]
    fn single_finger_follows_the_index_alone() {
        let mut t = GrasperTracker::new(GrasperParams::default());
        let b = DVec3::new(0.01, 0.02, -0.03);
        for thumb in [
            DVec3::ZERO,
            DVec3::new(0.2, -0.1, 0.05),
            DVec3::splat(f64::NAN),
        ] {
            let up = t.update_single(&FingertipInput {
                thumb,
                index: b,
                index_dir: None,
            });
            assert_eq!(up.held, None);
            assert_eq!(up.grasper.pose.translation, 2.5 * b);
            assert_eq!(up.grasper.aperture, 0.0);
            let e1 = up.grasper.pose.rotation * DVec3::X;
            assert!((e1 - DVec3::NEG_Y).length() < 1e-12, "{e1:?}");
            let e2 = up.grasper.pose.rotation * DVec3::Y;
            assert!((e2 - DVec3::NEG_Y.cross(DVec3::NEG_Z)).length() < 1e-12);
        }
        let before = t.last().pose.rotation;
        let up = t.update_single(&FingertipInput {
            thumb: DVec3::ZERO,
            index: DVec3::ONE,
            index_dir: Some(DVec3::NEG_Y),
        });
        assert_eq!(up.held, Some(Degeneracy::PointingAlongAxis));
        assert_eq!(up.grasper.pose.rotation, before);
        assert_eq!(up.grasper.pose.translation, DVec3::splat(2.5));
        let up = t.update_single(&FingertipInput {
            thumb: DVec3::ZERO,
            index: DVec3::new(f64::INFINITY, 0.0, 0.0),
            index_dir: None,
        });
        assert_eq!(up.held, Some(Degeneracy::NonFinite));
        assert!(up.grasper.pose.is_finite());
    }

    #[test]
    fn hint_along_fallback_axis_gives_identity() {
        let t = GrasperTracker::new(GrasperParams {
            index_hint: DVec3::X,
            ..Default::default()
        });
        assert_eq!(t.last().pose.rotation, DQuat::IDENTITY);
        assert!(t.last().pose.is_finite());
    }
}
