//! What the animated hand is: its morphology and its shape θ (eq 6), as plain data.
//!
//! Finger 0 is the thumb at `φ = 0` in every morphology with two or more fingers; the others
//! follow in the order and handedness that `grasp::shape` documents (its eq 5–7 place them in
//! the grasper frame). The one-finger morphology ([`Morphology::Finger`]) has no thumb: its
//! only finger is the index, placed on the operator's index fingertip (`grasp::shape`, "One
//! finger").

use std::f64::consts::{PI, TAU};
use std::str::FromStr;

use serde::{Deserialize, Serialize};

/// Most fingers any morphology has. Fixed so per-tick state lives in arrays, not `Vec`s,
/// and the real-time update never allocates.
pub const MAX_FINGERS: usize = 6;

/// Shaping parameters θ_i = (σ_i, ρ_i, φ_i, z_i) of one fingertip (eq 6).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct FingerShape {
    /// Aperture scale σ_i: how far the fingertip's radius follows the input aperture r.
    pub sigma: f64,
    /// Radial offset ρ_i in metres, added to σ_i r.
    pub rho: f64,
    /// Angle φ_i in the grasp plane, radians, measured from the grasp axis e1 (thumb side).
    pub phi: f64,
    /// Offset z_i along e3 (out of the grasp plane), metres.
    pub z: f64,
}

/// θ for a whole hand: `n` fingers, the rest of the array unused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HandShape {
    pub n: usize,
    pub fingers: [FingerShape; MAX_FINGERS],
}

impl HandShape {
    /// Builds a shape from a slice of 1..=MAX_FINGERS fingers; `None` when out of range.
    pub fn from_fingers(fingers: &[FingerShape]) -> Option<Self> {
        if fingers.is_empty() || fingers.len() > MAX_FINGERS {
            return None;
        }
        let mut out = [FingerShape::default(); MAX_FINGERS];
        out[..fingers.len()].copy_from_slice(fingers);
        Some(Self {
            n: fingers.len(),
            fingers: out,
        })
    }

    pub fn fingers(&self) -> &[FingerShape] {
        &self.fingers[..self.n]
    }

    pub fn fingers_mut(&mut self) -> &mut [FingerShape] {
        &mut self.fingers[..self.n]
    }
}

impl HandShape {
    /// Default circular grasp θ_d (§4.1) with `n` fingers, `2 ≤ n ≤ MAX_FINGERS`: thumb at
    /// `φ = 0`, the others evenly spaced at `φ_k = 2π − 2πk/n` (index first, see the module docs
    /// for the order), `σ = ½` so the fingertip circle's diameter equals the input aperture and
    /// the thumb and opposing tips sit where the user's fingers are; `ρ = z = 0`. `None` otherwise.
    pub fn circular(n: usize) -> Option<Self> {
        if !(2..=MAX_FINGERS).contains(&n) {
            return None;
        }
        let mut fingers = [FingerShape::default(); MAX_FINGERS];
        for (k, f) in fingers.iter_mut().take(n).enumerate() {
            *f = FingerShape {
                sigma: 0.5,
                rho: 0.0,
                phi: if k == 0 {
                    0.0
                } else {
                    TAU - TAU * k as f64 / n as f64
                },
                z: 0.0,
            };
        }
        Some(Self { n, fingers })
    }
}

/// Animated hand morphologies with a default grasp shape each.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Morphology {
    /// Five-fingered anthropomorphic (right) hand.
    Human,
    /// Three evenly spaced fingers.
    Tripod,
    /// One thumb opposing two close fingers.
    Claw,
    /// Two opposing fingers, a plain pinch.
    Pinch,
    /// One fingertip (the index) on the operator's index: touching and scratching surfaces
    /// (§6.2 Task 2: "using a single animated fingertip"). It cannot grasp.
    Finger,
}

/// Half-spread of the human four-finger arc around `φ = π`, inner and outer pairs (radians).
/// ≈0.5 rad between neighbouring fingertips: about a fingertip width apart on a 4–8 cm grasp.
const HUMAN_INNER: f64 = 0.25;
const HUMAN_OUTER: f64 = 0.75;
/// Half-spread of the claw's two opposing fingers around `φ = π`.
const CLAW_SPREAD: f64 = 0.5;

impl Morphology {
    pub const ALL: [Morphology; 5] = [
        Morphology::Human,
        Morphology::Tripod,
        Morphology::Claw,
        Morphology::Pinch,
        Morphology::Finger,
    ];

    pub fn fingers(self) -> usize {
        self.finger_names().len()
    }

    pub fn name(self) -> &'static str {
        match self {
            Morphology::Human => "human",
            Morphology::Tripod => "tripod",
            Morphology::Claw => "claw",
            Morphology::Pinch => "pinch",
            Morphology::Finger => "finger",
        }
    }

    /// Finger names in shape order (index `i` here is finger `i` of [`Self::default_shape`]).
    pub fn finger_names(self) -> &'static [&'static str] {
        match self {
            Morphology::Human => &["thumb", "index", "middle", "ring", "little"],
            Morphology::Tripod | Morphology::Claw => &["thumb", "index", "middle"],
            Morphology::Pinch => &["thumb", "index"],
            Morphology::Finger => &["index"],
        }
    }

    /// Default θ_d for the morphology (σ = ½, ρ = z = 0 throughout, thumb at φ = 0):
    /// * human: index, middle, ring, little at `π + 0.75, π + 0.25, π − 0.25, π − 0.75`: an
    ///   arc opposite the thumb, centred on the index input (φ = π), ≈0.5 rad apart;
    /// * tripod: `0, 4π/3, 2π/3` (= [`HandShape::circular`]`(3)`);
    /// * claw: `0, π + 0.5, π − 0.5`, one opposing two;
    /// * pinch: `0, π` (= `circular(2)`), the two tips exactly on the user's fingertips;
    /// * finger: one tip at `φ = π` with `σ = 0`: on the operator's index itself (a single
    ///   finger has no aperture to follow; `grasp::shape`, "One finger").
    pub fn default_shape(self) -> HandShape {
        let phis: &[f64] = match self {
            Morphology::Human => &[
                0.0,
                PI + HUMAN_OUTER,
                PI + HUMAN_INNER,
                PI - HUMAN_INNER,
                PI - HUMAN_OUTER,
            ],
            // Same arithmetic as `circular(3)`, so the two agree bit for bit.
            Morphology::Tripod => &[0.0, TAU - TAU / 3.0, TAU - TAU * 2.0 / 3.0],
            Morphology::Claw => &[0.0, PI + CLAW_SPREAD, PI - CLAW_SPREAD],
            Morphology::Pinch | Morphology::Finger => &[0.0, PI],
        };
        // The finger keeps the pinch's index (φ = π) alone.
        let phis = if self == Morphology::Finger {
            &phis[1..]
        } else {
            phis
        };
        let sigma = if self == Morphology::Finger { 0.0 } else { 0.5 };
        let mut fingers = [FingerShape::default(); MAX_FINGERS];
        for (f, &phi) in fingers.iter_mut().zip(phis) {
            *f = FingerShape {
                sigma,
                rho: 0.0,
                phi,
                z: 0.0,
            };
        }
        HandShape {
            n: phis.len(),
            fingers,
        }
    }
}

impl std::fmt::Display for Morphology {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// A morphology name that is none of human, tripod, claw, pinch, finger.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("unknown morphology {0:?} (expected human, tripod, claw, pinch or finger)")]
pub struct UnknownMorphology(pub String);

impl FromStr for Morphology {
    type Err = UnknownMorphology;

    /// Case-insensitive, surrounding whitespace ignored.
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let t = s.trim();
        Self::ALL
            .into_iter()
            .find(|m| m.name().eq_ignore_ascii_case(t))
            .ok_or_else(|| UnknownMorphology(s.to_owned()))
    }
}
