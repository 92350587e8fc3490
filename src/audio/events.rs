//! Contact events for sound: per finger, the onset of a contact with an estimate of its
//! impact impulse, and the friction drive of a sliding contact.
//!
//! The extractor reads successive [`TickRecord`]s (every tick of a take, or the display
//! thread's snapshots at frame rate: it only needs the time between the two it compares).
//! Fed every tick it sees every onset and slip; fed snapshots it samples them, so a contact
//! shorter than a frame is missed and slips are heard where a snapshot lands on one.
//!
//! **Impact impulse.** The soft-finger proxy has no inertia and the force model adds no
//! damping at onset (see `grasp::force`), so the force in the first ticks of a contact says
//! little about how hard the finger hit. What a struck surface radiates follows the momentum
//! exchanged at impact, so the estimate is the classic two-body one:
//! `J = m_eff · v_n`, with `v_n` the approach speed of the *reference* fingertip h (the
//! operator's finger, not the proxy, which stops at the surface) relative to the touched
//! surface point, along the contact normal, over the interval that ended in contact; and
//! `m_eff = m_f m_o / (m_f + m_o)` the reduced mass of fingertip (`finger_mass_kg`, the
//! distal phalanx and pulp that move with the tip: ~15 g) and object (fixed scenery and
//! unknown objects count as infinitely heavy, so `m_eff = m_f`).
//!
//! **Slide drive.** Friction dissipates power `μ F_n v_t`; the sound a rubbing contact makes
//! is a roughly constant fraction of that power, so the drive is `F_n · v_t` (watts per unit
//! μ): the normal force on the fingertip (its wrench projected on the outward normal) times the
//! speed of the proxy over the surface, measured in the touched object's frame so a finger
//! that holds a moving object firmly does not "slide". The drive counts only on ticks the
//! friction model itself calls kinetic (`ProxyContact::sliding`): a stuck proxy still creeps
//! by tens of µm/s as it is re-projected onto a faceted surface under a firm grip, and in the
//! lift demo that creep covered 30–40 % of each finger's ticks (an audible hiss during a still
//! hold) while the model's slips covered 0.5–4 %. The flag flickers in stick-slip, which is what
//! rubbing sounds like; the level smoothing in `ContactAudio` turns it into roughness.

use crate::math::Pose;
use crate::record::{MAX_OBJECTS, TickRecord};
use crate::types::MAX_FINGERS;
use glam::DVec3;

/// How the extractor turns kinematics into impulses.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ExtractorParams {
    /// Effective mass of a fingertip at impact, kg: the distal phalanx and pulp that move with
    /// the tip (adult index fingertip: on the order of 10–20 g).
    pub finger_mass_kg: f64,
    /// Two records further apart than this (a pause, a scrub in review) are not compared:
    /// the next record starts afresh, as if it were the first.
    pub max_gap_s: f64,
}

impl Default for ExtractorParams {
    fn default() -> Self {
        Self {
            finger_mass_kg: 0.015,
            max_gap_s: 0.1,
        }
    }
}

/// A contact that began between the previous record and this one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Onset {
    /// Index of the touched object.
    pub object: usize,
    /// Approach speed of the reference fingertip along the inward normal, relative to the
    /// surface point, m/s (≥ 0). Zero when there was no previous record to compare with.
    pub approach_speed_mps: f64,
    /// Reduced mass of fingertip and object, kg.
    pub effective_mass_kg: f64,
    /// Estimated impact impulse `m_eff · v_n`, N·s.
    pub impulse_ns: f64,
}

/// The friction drive of one fingertip this record.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Slide {
    /// Normal force on the fingertip, N (≥ 0).
    pub normal_force_n: f64,
    /// Speed of the proxy over the surface, object frame, m/s (≥ 0).
    pub tangential_speed_mps: f64,
}

impl Slide {
    /// `F_n · v_t`, W per unit friction coefficient.
    pub fn drive_w(&self) -> f64 {
        self.normal_force_n * self.tangential_speed_mps
    }
}

/// What one finger did between the previous record and this one.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingerEvents {
    pub in_contact: bool,
    pub onset: Option<Onset>,
    /// Zero unless the finger was in contact with the same object in both records and the
    /// proxy slipped (dynamic friction) this record.
    pub slide: Slide,
    /// The finger left contact.
    pub released: bool,
}

/// Per-finger events of one record; entries past `n` are unused.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactEvents {
    pub time_s: f64,
    pub n: usize,
    pub fingers: [FingerEvents; MAX_FINGERS],
}

impl ContactEvents {
    pub fn fingers(&self) -> &[FingerEvents] {
        &self.fingers[..self.n]
    }
}

/// What the extractor keeps of the previous record (a few hundred bytes, `Copy`).
#[derive(Clone, Copy, Debug)]
struct Previous {
    time_s: f64,
    reference: [DVec3; MAX_FINGERS],
    compliant: [DVec3; MAX_FINGERS],
    contact_object: [Option<usize>; MAX_FINGERS],
    objects: [Pose; MAX_OBJECTS],
    object_count: usize,
}

/// Turns successive records into [`ContactEvents`]. Allocation-free.
#[derive(Clone, Debug)]
pub struct ContactEventExtractor {
    params: ExtractorParams,
    /// Object masses by index, kg; `INFINITY` for fixed or unknown objects.
    masses_kg: [f64; MAX_OBJECTS],
    prev: Option<Previous>,
}

impl ContactEventExtractor {
    pub fn new(params: ExtractorParams) -> Self {
        Self {
            params,
            masses_kg: [f64::INFINITY; MAX_OBJECTS],
            prev: None,
        }
    }

    pub fn params(&self) -> &ExtractorParams {
        &self.params
    }

    /// Object masses in index order (a take header's `mass_kg`); zero, negative or
    /// non-finite entries (fixed scenery) count as infinitely heavy.
    pub fn set_object_masses(&mut self, masses_kg: &[f64]) {
        self.masses_kg = [f64::INFINITY; MAX_OBJECTS];
        for (m, &given) in self.masses_kg.iter_mut().zip(masses_kg) {
            if given.is_finite() && given > 0.0 {
                *m = given;
            }
        }
    }

    /// Forgets the previous record: the next one is compared with nothing.
    pub fn reset(&mut self) {
        self.prev = None;
    }

    fn effective_mass(&self, object: usize) -> f64 {
        let m_f = self.params.finger_mass_kg;
        let m_o = self.masses_kg.get(object).copied().unwrap_or(f64::INFINITY);
        if m_o.is_infinite() {
            m_f
        } else {
            m_f * m_o / (m_f + m_o)
        }
    }

    /// Events between the previous record and `record`.
    pub fn update(&mut self, record: &TickRecord) -> ContactEvents {
        let out = &record.output;
        let n = out.n.min(MAX_FINGERS);
        let mut events = ContactEvents {
            time_s: record.time_s,
            n,
            fingers: [FingerEvents::default(); MAX_FINGERS],
        };
        let prev = self.prev.filter(|p| {
            let dt = record.time_s - p.time_s;
            dt > 0.0 && dt <= self.params.max_gap_s
        });
        let object_count = record.object_count.min(MAX_OBJECTS);
        for (i, ev) in events.fingers[..n].iter_mut().enumerate() {
            let contact = out.contacts[i].filter(|c| c.normal.is_finite() && c.point.is_finite());
            let before = prev.and_then(|p| p.contact_object[i]);
            // The last record seen, even across a gap: what the finger was touching.
            let last_seen = self.prev.and_then(|p| p.contact_object[i]);
            ev.in_contact = contact.is_some();
            ev.released = last_seen.is_some() && contact.is_none();
            let Some(c) = contact else { continue };
            let Some(p) = prev else {
                // Nothing to compare with (first record, or after a gap): a new contact is
                // reported with no impulse, since the impact was not seen happen.
                if last_seen != Some(c.object) {
                    ev.onset = Some(Onset {
                        object: c.object,
                        approach_speed_mps: 0.0,
                        effective_mass_kg: self.effective_mass(c.object),
                        impulse_ns: 0.0,
                    });
                }
                continue;
            };
            let dt = record.time_s - p.time_s;
            let now_pose = (c.object < object_count).then(|| record.objects[c.object]);
            let prev_pose = (c.object < p.object_count).then(|| p.objects[c.object]);
            if before != Some(c.object) {
                // Velocity of the surface point: where the object's motion over dt carried it.
                let surface_v = match (now_pose, prev_pose) {
                    (Some(now), Some(then)) => {
                        let local = now.inverse_transform_point(c.point);
                        (c.point - then.transform_point(local)) / dt
                    }
                    _ => DVec3::ZERO,
                };
                let tip_v = (out.reference[i].translation - p.reference[i]) / dt;
                let v_n = (-(tip_v - surface_v).dot(c.normal)).max(0.0);
                let v_n = if v_n.is_finite() { v_n } else { 0.0 };
                let m = self.effective_mass(c.object);
                ev.onset = Some(Onset {
                    object: c.object,
                    approach_speed_mps: v_n,
                    effective_mass_kg: m,
                    impulse_ns: m * v_n,
                });
                continue;
            }
            // Same object in both records: the proxy's motion over the surface, if it slipped.
            let (Some(now), Some(then), true) = (now_pose, prev_pose, c.sliding) else {
                continue;
            };
            let here = now.inverse_transform_point(out.compliant[i].translation);
            let there = then.inverse_transform_point(p.compliant[i]);
            let normal = now.inverse_transform_vector(c.normal).normalize_or_zero();
            let v = (here - there) / dt;
            let v_t = (v - normal * v.dot(normal)).length();
            let f_n = out.wrenches[i].force.dot(c.normal).max(0.0);
            if v_t.is_finite() && f_n.is_finite() {
                ev.slide = Slide {
                    normal_force_n: f_n,
                    tangential_speed_mps: v_t,
                };
            }
        }
        let mut next = Previous {
            time_s: record.time_s,
            reference: [DVec3::ZERO; MAX_FINGERS],
            compliant: [DVec3::ZERO; MAX_FINGERS],
            contact_object: [None; MAX_FINGERS],
            objects: record.objects,
            object_count,
        };
        for i in 0..n {
            next.reference[i] = out.reference[i].translation;
            next.compliant[i] = out.compliant[i].translation;
            next.contact_object[i] = out.contacts[i].map(|c| c.object);
        }
        self.prev = Some(next);
        events
    }
}
