//! Field-by-field little-endian encoding of one [`TickRecord`] (format version 1).
//!
//! Written by hand rather than by serde/bincode so the byte layout is a documented contract
//! (`docs/formats/take.md`, "Frame encoding") that does not move when a Rust struct is
//! reordered, and so every f64 is stored as its exact bits: a take reads back bit-identical.
//! Per-finger and per-object entries past `n` / `object_count` are not stored; they read
//! back as the pipeline's empty values (identity poses, zero vectors, `None`).

use crate::grasp::force::ObjectLoad;
use crate::grasp::grasper::{Degeneracy, FingertipInput, Grasper};
use crate::grasp::pipeline::PipelineOutput;
use crate::grasp::proxy::ProxyContact;
use crate::grasp::{FingerShape, HandShape, MAX_FINGERS, Wrench};
use crate::math::Pose;
use crate::record::{MAX_OBJECTS, TickRecord};
use glam::{DQuat, DVec3};

/// Why a record cannot be encoded (the format stores counts in a byte, indices in a u32).
pub(crate) fn check_record(r: &TickRecord) -> Result<(), String> {
    if r.output.n > MAX_FINGERS || r.output.theta.n > MAX_FINGERS {
        return Err(format!(
            "tick {}: finger count {} (θ {}) exceeds {MAX_FINGERS}",
            r.tick, r.output.n, r.output.theta.n
        ));
    }
    if r.object_count > MAX_OBJECTS {
        return Err(format!(
            "tick {}: object count {} exceeds {MAX_OBJECTS}",
            r.tick, r.object_count
        ));
    }
    let n = r.output.n;
    let too_big = |i: usize| u32::try_from(i).is_err();
    if r.output.adapted_object.is_some_and(too_big)
        || r.output.contacts[..n]
            .iter()
            .flatten()
            .any(|c| too_big(c.object))
        || r.output.loads[..n]
            .iter()
            .flatten()
            .any(|l| too_big(l.object))
    {
        return Err(format!("tick {}: object index does not fit in u32", r.tick));
    }
    Ok(())
}

/// Appends the encoding of `r`. Call [`check_record`] first: counts are clamped here only so
/// that a bad record can never index out of bounds.
pub(crate) fn encode(r: &TickRecord, out: &mut Vec<u8>) {
    let mut w = Enc(out);
    w.u64(r.tick);
    w.f64(r.time_s);
    w.u32(u32::from(r.phase));
    w.vec(r.input.thumb);
    w.vec(r.input.index);
    w.opt_vec(r.input.index_dir);
    let o = &r.output;
    let n = o.n.min(MAX_FINGERS);
    w.u8(n as u8);
    w.pose(&o.grasper.pose);
    w.f64(o.grasper.aperture);
    w.vec(o.grasper.pointing);
    w.u8(match o.held {
        None => 0,
        Some(Degeneracy::NonFinite) => 1,
        Some(Degeneracy::CoincidentTips) => 2,
        Some(Degeneracy::PointingAlongAxis) => 3,
    });
    let tn = o.theta.n.min(MAX_FINGERS);
    w.u8(tn as u8);
    for f in &o.theta.fingers[..tn] {
        w.f64(f.sigma);
        w.f64(f.rho);
        w.f64(f.phi);
        w.f64(f.z);
    }
    w.opt_index(o.adapted_object);
    w.f64(o.confidence);
    for i in 0..n {
        w.pose(&o.reference[i]);
        w.pose(&o.compliant[i]);
        match &o.contacts[i] {
            None => w.u8(0),
            Some(c) => {
                w.u8(1 | (c.sliding as u8) << 1 | (c.twisting as u8) << 2);
                w.u32(c.object as u32);
                w.vec(c.normal);
                w.vec(c.point);
                w.f64(c.depth);
            }
        }
        w.vec(o.wrenches[i].force);
        w.vec(o.wrenches[i].torque);
        match &o.loads[i] {
            None => w.u8(0),
            Some(l) => {
                w.u8(1);
                w.u32(l.object as u32);
                w.vec(l.force);
                w.vec(l.torque);
                w.vec(l.point);
            }
        }
    }
    w.vec(o.device_forces[0]);
    w.vec(o.device_forces[1]);
    w.vec(r.applied_forces[0]);
    w.vec(r.applied_forces[1]);
    let m = r.object_count.min(MAX_OBJECTS);
    w.u8(m as u8);
    for p in &r.objects[..m] {
        w.pose(p);
    }
}

/// Decodes one record from the front of `buf`, advancing it. `None` when the bytes run out
/// or hold an impossible value (a count past the maximum, an unknown flag): the caller then
/// treats the whole chunk as corrupt.
pub(crate) fn decode(buf: &mut &[u8]) -> Option<TickRecord> {
    let mut d = Dec(buf);
    let tick = d.u64()?;
    let time_s = d.f64()?;
    let phase = u16::try_from(d.u32()?).ok()?;
    let input = FingertipInput {
        thumb: d.vec()?,
        index: d.vec()?,
        index_dir: d.opt_vec()?,
    };
    let n = d.count(MAX_FINGERS)?;
    let grasper = Grasper {
        pose: d.pose()?,
        aperture: d.f64()?,
        pointing: d.vec()?,
    };
    let held = match d.u8()? {
        0 => None,
        1 => Some(Degeneracy::NonFinite),
        2 => Some(Degeneracy::CoincidentTips),
        3 => Some(Degeneracy::PointingAlongAxis),
        _ => return None,
    };
    let tn = d.count(MAX_FINGERS)?;
    let mut theta = HandShape {
        n: tn,
        fingers: [FingerShape::default(); MAX_FINGERS],
    };
    for f in &mut theta.fingers[..tn] {
        *f = FingerShape {
            sigma: d.f64()?,
            rho: d.f64()?,
            phi: d.f64()?,
            z: d.f64()?,
        };
    }
    let adapted_object = d.opt_index()?;
    let confidence = d.f64()?;
    let mut reference = [Pose::IDENTITY; MAX_FINGERS];
    let mut compliant = [Pose::IDENTITY; MAX_FINGERS];
    let mut contacts = [None; MAX_FINGERS];
    let mut wrenches = [Wrench::default(); MAX_FINGERS];
    let mut loads = [None; MAX_FINGERS];
    for i in 0..n {
        reference[i] = d.pose()?;
        compliant[i] = d.pose()?;
        contacts[i] = match d.u8()? {
            0 => None,
            flags if flags & !7 == 0 && flags & 1 == 1 => Some(ProxyContact {
                object: d.u32()? as usize,
                normal: d.vec()?,
                point: d.vec()?,
                depth: d.f64()?,
                sliding: flags & 2 != 0,
                twisting: flags & 4 != 0,
            }),
            _ => return None,
        };
        wrenches[i] = Wrench {
            force: d.vec()?,
            torque: d.vec()?,
        };
        loads[i] = match d.u8()? {
            0 => None,
            1 => Some(ObjectLoad {
                object: d.u32()? as usize,
                force: d.vec()?,
                torque: d.vec()?,
                point: d.vec()?,
            }),
            _ => return None,
        };
    }
    let device_forces = [d.vec()?, d.vec()?];
    let applied_forces = [d.vec()?, d.vec()?];
    let object_count = d.count(MAX_OBJECTS)?;
    let mut objects = [Pose::IDENTITY; MAX_OBJECTS];
    for p in &mut objects[..object_count] {
        *p = d.pose()?;
    }
    Some(TickRecord {
        tick,
        time_s,
        phase,
        input,
        output: PipelineOutput {
            n,
            grasper,
            held,
            theta,
            adapted_object,
            confidence,
            reference,
            compliant,
            contacts,
            wrenches,
            loads,
            device_forces,
        },
        applied_forces,
        object_count,
        objects,
    })
}

struct Enc<'a>(&'a mut Vec<u8>);

impl Enc<'_> {
    fn u8(&mut self, v: u8) {
        self.0.push(v);
    }
    fn u32(&mut self, v: u32) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn u64(&mut self, v: u64) {
        self.0.extend_from_slice(&v.to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.0.extend_from_slice(&v.to_bits().to_le_bytes());
    }
    fn vec(&mut self, v: DVec3) {
        self.f64(v.x);
        self.f64(v.y);
        self.f64(v.z);
    }
    fn opt_vec(&mut self, v: Option<DVec3>) {
        match v {
            None => self.u8(0),
            Some(v) => {
                self.u8(1);
                self.vec(v);
            }
        }
    }
    fn opt_index(&mut self, v: Option<usize>) {
        match v {
            None => self.u8(0),
            Some(i) => {
                self.u8(1);
                self.u32(i as u32);
            }
        }
    }
    /// Quaternion x, y, z, w, then translation x, y, z.
    fn pose(&mut self, p: &Pose) {
        let q = p.rotation;
        self.f64(q.x);
        self.f64(q.y);
        self.f64(q.z);
        self.f64(q.w);
        self.vec(p.translation);
    }
}

struct Dec<'a, 'b>(&'b mut &'a [u8]);

impl Dec<'_, '_> {
    fn bytes<const N: usize>(&mut self) -> Option<[u8; N]> {
        let (head, rest) = self.0.split_first_chunk::<N>()?;
        *self.0 = rest;
        Some(*head)
    }
    fn u8(&mut self) -> Option<u8> {
        self.bytes::<1>().map(|b| b[0])
    }
    fn u32(&mut self) -> Option<u32> {
        self.bytes().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Option<u64> {
        self.bytes().map(u64::from_le_bytes)
    }
    fn f64(&mut self) -> Option<f64> {
        self.u64().map(f64::from_bits)
    }
    fn count(&mut self, max: usize) -> Option<usize> {
        let c = self.u8()? as usize;
        (c <= max).then_some(c)
    }
    fn vec(&mut self) -> Option<DVec3> {
        Some(DVec3::new(self.f64()?, self.f64()?, self.f64()?))
    }
    fn opt_vec(&mut self) -> Option<Option<DVec3>> {
        match self.u8()? {
            0 => Some(None),
            1 => Some(Some(self.vec()?)),
            _ => None,
        }
    }
    fn opt_index(&mut self) -> Option<Option<usize>> {
        match self.u8()? {
            0 => Some(None),
            1 => Some(Some(self.u32()? as usize)),
            _ => None,
        }
    }
    fn pose(&mut self) -> Option<Pose> {
        let rotation = DQuat::from_xyzw(self.f64()?, self.f64()?, self.f64()?, self.f64()?);
        Some(Pose {
            rotation,
            translation: self.vec()?,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn empty_record(n: usize, m: usize) -> TickRecord {
        let shape = HandShape::from_fingers(&vec![FingerShape::default(); n]).unwrap();
        TickRecord {
            tick: 3,
            time_s: 0.002,
            phase: 3,
            input: FingertipInput {
                thumb: DVec3::X,
                index: DVec3::Y,
                index_dir: None,
            },
            output: {
                let mut o = PipelineOutput::empty(shape);
                o.grasper.aperture = 0.05;
                o
            },
            applied_forces: [DVec3::ZERO; 2],
            object_count: m,
            objects: [Pose::IDENTITY; MAX_OBJECTS],
        }
    }

    /// The size formula in docs/formats/take.md ("Frame encoding").
    #[test]
    fn frame_size_matches_the_documented_formula() {
        for (n, m) in [(2, 0), (5, 3), (6, 16)] {
            let mut out = Vec::new();
            encode(&empty_record(n, m), &mut out);
            assert_eq!(out.len(), 266 + 162 * n + 56 * m + 32 * n, "n {n} m {m}");
            let mut slice = &out[..];
            let back = decode(&mut slice).expect("decodes");
            assert!(slice.is_empty());
            assert_eq!(format!("{back:?}"), format!("{:?}", empty_record(n, m)));
        }
    }

    #[test]
    fn impossible_values_are_rejected_not_misread() {
        let mut out = Vec::new();
        encode(&empty_record(2, 1), &mut out);
        let n_at = 8 + 8 + 4 + 24 + 24 + 1;
        let held_at = n_at + 1 + 56 + 8 + 24;
        for (at, value) in [(n_at, 7u8), (held_at, 4), (n_at - 1, 2)] {
            let mut bad = out.clone();
            bad[at] = value;
            assert!(decode(&mut &bad[..]).is_none(), "byte {at} = {value}");
        }
        for cut in 0..out.len() {
            assert!(decode(&mut &out[..cut]).is_none());
        }
        let mut r = empty_record(2, 1);
        r.object_count = MAX_OBJECTS + 1;
        assert!(check_record(&r).is_err());
    }
}
