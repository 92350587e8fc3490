//! Synthetic takes shared by the take tests: varied, deterministic records.
#![allow(dead_code)]

use glam::{DQuat, DVec3};
use graspxr::grasp::force::ObjectLoad;
use graspxr::grasp::grasper::{Degeneracy, FingertipInput, Grasper};
use graspxr::grasp::pipeline::PipelineOutput;
use graspxr::grasp::proxy::ProxyContact;
use graspxr::grasp::{FingerShape, HandShape, MAX_FINGERS, Wrench};
use graspxr::math::Pose;
use graspxr::record::{MAX_OBJECTS, TickRecord};
use graspxr::take::{TakeHeader, TakeObject};

pub const RATE_HZ: f64 = 1500.0;
pub const FINGERS: usize = 5;
pub const OBJECTS: usize = 3;

/// xorshift64*: deterministic, no dependency, good enough for varied test data.
pub struct Rng(pub u64);

impl Rng {
    pub fn u64(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
    /// Uniform in [-1, 1), with full-precision mantissas so any lossy encoding shows.
    pub fn f(&mut self) -> f64 {
        (self.u64() >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
    pub fn v(&mut self) -> DVec3 {
        DVec3::new(self.f(), self.f(), self.f())
    }
    pub fn chance(&mut self, p: f64) -> bool {
        (self.f() + 1.0) * 0.5 < p
    }
    pub fn pose(&mut self) -> Pose {
        let q = DQuat::from_xyzw(self.f(), self.f(), self.f(), self.f() + 2.0).normalize();
        Pose::new(q, self.v() * 0.5)
    }
}

pub fn header() -> TakeHeader {
    let mut h = TakeHeader::new("unit-test", "human", FINGERS, RATE_HZ);
    h.objects = vec![
        TakeObject {
            name: "cube".into(),
            mass_kg: 0.1,
            fixed: false,
            mesh: None,
        },
        TakeObject {
            name: "mug handle".into(),
            mass_kg: 0.25,
            fixed: false,
            mesh: None,
        },
        TakeObject {
            name: "table".into(),
            mass_kg: 0.0,
            fixed: true,
            mesh: None,
        },
    ];
    h.notes = "synthetic".into();
    h.created_unix_s = 1_780_000_000.25;
    h
}

/// Tick `tick` of a synthetic take: random values everywhere the format stores something,
/// the pipeline's empty values in the unused array entries (which the format does not store).
pub fn record(rng: &mut Rng, tick: u64) -> TickRecord {
    let n = FINGERS;
    let mut theta = HandShape {
        n,
        fingers: [FingerShape::default(); MAX_FINGERS],
    };
    for f in &mut theta.fingers[..n] {
        *f = FingerShape {
            sigma: rng.f(),
            rho: rng.f(),
            phi: rng.f(),
            z: rng.f(),
        };
    }
    let mut reference = [Pose::IDENTITY; MAX_FINGERS];
    let mut compliant = [Pose::IDENTITY; MAX_FINGERS];
    let mut contacts = [None; MAX_FINGERS];
    let mut wrenches = [Wrench::default(); MAX_FINGERS];
    let mut loads = [None; MAX_FINGERS];
    for i in 0..n {
        reference[i] = rng.pose();
        compliant[i] = rng.pose();
        if rng.chance(0.5) {
            let object = (rng.u64() % OBJECTS as u64) as usize;
            contacts[i] = Some(ProxyContact {
                object,
                normal: rng.v().normalize(),
                point: rng.v(),
                depth: rng.f().abs() * 1e-3,
                sliding: rng.chance(0.3),
                twisting: rng.chance(0.3),
            });
            loads[i] = Some(ObjectLoad {
                object,
                force: rng.v(),
                torque: rng.v(),
                point: rng.v(),
            });
        }
        wrenches[i] = Wrench {
            force: rng.v() * 5.0,
            torque: rng.v() * 0.01,
        };
    }
    let held = match rng.u64() % 5 {
        0 => Some(Degeneracy::NonFinite),
        1 => Some(Degeneracy::CoincidentTips),
        2 => Some(Degeneracy::PointingAlongAxis),
        _ => None,
    };
    let mut objects = [Pose::IDENTITY; MAX_OBJECTS];
    for p in &mut objects[..OBJECTS] {
        *p = rng.pose();
    }
    TickRecord {
        tick,
        time_s: tick as f64 / RATE_HZ,
        phase: (tick / 1000) as u16,
        input: FingertipInput {
            thumb: rng.v(),
            index: rng.v(),
            index_dir: rng.chance(0.5).then(|| rng.v()),
        },
        output: PipelineOutput {
            n,
            grasper: Grasper {
                pose: rng.pose(),
                aperture: rng.f().abs() * 0.1,
                pointing: rng.v(),
            },
            held,
            theta,
            adapted_object: rng
                .chance(0.5)
                .then(|| (rng.u64() % OBJECTS as u64) as usize),
            confidence: rng.f().abs(),
            reference,
            compliant,
            contacts,
            wrenches,
            loads,
            device_forces: [rng.v(), rng.v()],
        },
        applied_forces: [rng.v(), rng.v()],
        object_count: OBJECTS,
        objects,
    }
}

pub fn records(count: usize, seed: u64) -> Vec<TickRecord> {
    let mut rng = Rng(seed | 1);
    (0..count as u64).map(|t| record(&mut rng, t)).collect()
}

/// Field-by-field equality, bit for bit: `Debug` prints every field of every array entry,
/// and f64 `Debug` is shortest-round-trip, so equal strings mean equal bits (no NaNs here).
pub fn same(a: &TickRecord, b: &TickRecord) -> bool {
    format!("{a:?}") == format!("{b:?}")
}

/// A fresh path under the target directory's tmp folder (removed first if left over).
pub fn temp_path(name: &str) -> std::path::PathBuf {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("take-tests");
    std::fs::create_dir_all(&dir).expect("create test dir");
    let p = dir.join(name);
    let _ = std::fs::remove_file(&p);
    p
}

/// The human morphology's finger names, in θ order (what CSV column names use).
pub fn finger_names() -> &'static [&'static str] {
    graspxr::grasp::shape::Morphology::Human.finger_names()
}

/// Tick `tick` of a plausible take: smooth motion, contacts held for long stretches, a
/// static table, no adaptation. Random mantissas (as in [`record`]) are incompressible;
/// this is what size measurements should use.
pub fn smooth_record(tick: u64) -> TickRecord {
    let t = tick as f64 / RATE_HZ;
    let mut rng = Rng(1);
    let mut r = record(&mut rng, tick);
    let wave = |f: f64, p: f64| {
        DVec3::new(
            (t * f + p).sin(),
            (t * f * 0.7 + p).cos(),
            0.3 * (t * f * 1.3).sin(),
        ) * 0.05
    };
    r.input = FingertipInput {
        thumb: wave(2.0, 0.0),
        index: wave(2.0, 1.0),
        index_dir: None,
    };
    r.output.held = None;
    r.output.adapted_object = None;
    r.output.confidence = 0.0;
    r.output.grasper.pose = Pose::new(DQuat::from_rotation_y(t), wave(1.0, 0.5));
    for i in 0..FINGERS {
        let p = Pose::new(DQuat::from_rotation_z(t + i as f64), wave(1.5, i as f64));
        r.output.reference[i] = p;
        r.output.compliant[i] = p;
        let touching = (t * 0.5 + i as f64 * 0.1).fract() < 0.6;
        r.output.contacts[i] = touching.then(|| ProxyContact {
            object: 0,
            normal: DVec3::Y,
            point: p.translation,
            depth: 1e-4 * (1.0 + (t * 7.0).sin()),
            sliding: false,
            twisting: false,
        });
        let f = if touching {
            wave(3.0, i as f64) * 20.0
        } else {
            DVec3::ZERO
        };
        r.output.wrenches[i] = Wrench {
            force: f,
            torque: DVec3::ZERO,
        };
        r.output.loads[i] = touching.then(|| ObjectLoad {
            object: 0,
            force: -f,
            torque: DVec3::ZERO,
            point: p.translation,
        });
    }
    r.output.device_forces = [wave(3.0, 0.0), wave(3.0, 2.0)];
    r.applied_forces = r.output.device_forces;
    r.objects[0] = Pose::new(DQuat::from_rotation_x(t * 0.3), wave(0.5, 0.0));
    r.objects[1] = Pose::from_translation(DVec3::new(0.3, 0.0, 0.0));
    r.objects[2] = Pose::IDENTITY;
    r
}
