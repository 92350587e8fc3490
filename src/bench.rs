//! `graspxr bench`: per-update CPU-time figures for the grasp core.
//!
//! Timed with the calling thread's CPU clock (CLOCK_THREAD_CPUTIME_ID), because these shared
//! VMs show wall-clock gaps of > 1 ms many times a second that are not the code's doing; wall
//! time is reported beside it. The clock read itself costs a fraction of a microsecond here,
//! so its median cost (measured at start-up) is subtracted and reported as
//! `timer_overhead_us`.
//!
//! Every case runs on the calling thread only (one core), after a warm-up.

use crate::clock::thread_cpu_seconds;
use crate::geom::shapes::{self, ShapeError};
use crate::geom::{MeshBvh, TriMesh};
use crate::grasp::HandShape;
use crate::grasp::adapt::{AdaptError, FingerSample, FingerSamples, Gpr, Hyper, ShapingSample};
use crate::grasp::grasper::FingertipInput;
use crate::grasp::pipeline::{Pipeline, PipelineConfig};
use crate::grasp::proxy::{FingerProxy, ProxyObject, ProxyParams, penetration_depth};
use crate::grasp::shape::Morphology;
use crate::math::Pose;
use glam::DVec3;
use serde::Serialize;
use std::sync::Arc;
use std::time::Instant;

/// Haptic update rate the benchmark paths are sampled at.
pub const BENCH_RATE_HZ: f64 = 1000.0;

/// p50/p99/max of a set of samples, microseconds.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Percentiles {
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
    pub mean_us: f64,
    pub samples: usize,
}

impl Percentiles {
    /// From durations in seconds (sorted in place).
    pub fn from_seconds(samples: &mut [f64]) -> Self {
        if samples.is_empty() {
            return Self::default();
        }
        samples.sort_by(|a, b| a.total_cmp(b));
        let at = |q: f64| samples[((samples.len() - 1) as f64 * q).round() as usize] * 1e6;
        Self {
            p50_us: at(0.5),
            p99_us: at(0.99),
            p999_us: at(0.999),
            max_us: samples[samples.len() - 1] * 1e6,
            mean_us: samples.iter().sum::<f64>() / samples.len() as f64 * 1e6,
            samples: samples.len(),
        }
    }
}

/// Times `f` once per call with both clocks, subtracting the clock's own cost.
pub struct Timer {
    overhead_cpu: f64,
    pub cpu: Vec<f64>,
    pub wall: Vec<f64>,
}

impl Timer {
    pub fn new(capacity: usize) -> Self {
        let mut probe: Vec<f64> = (0..2001)
            .map(|_| {
                let a = thread_cpu_seconds();
                let b = thread_cpu_seconds();
                b - a
            })
            .collect();
        probe.sort_by(|a, b| a.total_cmp(b));
        Self {
            overhead_cpu: probe[probe.len() / 2],
            cpu: Vec::with_capacity(capacity),
            wall: Vec::with_capacity(capacity),
        }
    }

    pub fn overhead_us(&self) -> f64 {
        self.overhead_cpu * 1e6
    }

    #[inline]
    pub fn time<R>(&mut self, f: impl FnOnce() -> R) -> R {
        let w0 = Instant::now();
        let c0 = thread_cpu_seconds();
        let r = f();
        let c1 = thread_cpu_seconds();
        let w1 = w0.elapsed().as_secs_f64();
        self.cpu.push((c1 - c0 - self.overhead_cpu).max(0.0));
        self.wall.push(w1);
        r
    }

    pub fn cpu_stats(&mut self) -> Percentiles {
        Percentiles::from_seconds(&mut self.cpu)
    }

    pub fn wall_stats(&mut self) -> Percentiles {
        Percentiles::from_seconds(&mut self.wall)
    }
}

/// One proxy benchmark case (`proxy` in the JSON).
#[derive(Clone, Debug, Serialize)]
pub struct ProxyCase {
    pub mesh: String,
    pub triangles: usize,
    pub bvh_build_ms: f64,
    pub updates: usize,
    pub contact_fraction: f64,
    pub max_penetration_mm: f64,
    /// Thread CPU time per fingertip update.
    pub cpu: Percentiles,
    /// Wall-clock time per update (secondary: includes VM scheduling gaps).
    pub wall: Percentiles,
}

/// The benchmark's reference path around a mesh centred on the origin, axis +Y: it circles
/// the object at ~0.1 m/s, sweeps ±60 % of its height, and swings the fingertip sphere's
/// surface from 6 mm outside to 12 mm inside the object's surface, so that ~60 % of updates
/// are in contact. Surface points come from a thin ray (a swept sphere of 1 nm) cast inward
/// from a cylinder around the object, so concave profiles (the hourglass waist) are followed.
pub fn reference_path(bvh: &MeshBvh, radius: f64, seconds: f64) -> Vec<DVec3> {
    let (lo, hi) = bvh.bounds();
    let half_h = 0.5 * (hi.y - lo.y);
    let centre_y = 0.5 * (hi.y + lo.y);
    let reach = (hi.x.abs().max(lo.x.abs())).max(hi.z.abs().max(lo.z.abs())) * 1.5 + 0.02;
    let n = (seconds * BENCH_RATE_HZ) as usize;
    let dt = 1.0 / BENCH_RATE_HZ;
    let mut out = Vec::with_capacity(n);
    let mut last = DVec3::new(reach, centre_y, 0.0);
    let mut angle = 0.0f64;
    for i in 0..n {
        let t = i as f64 * dt;
        let y = centre_y + 0.6 * half_h * (2.0 * std::f64::consts::PI * t / 3.7).sin();
        let dir = DVec3::new(angle.cos(), 0.0, angle.sin());
        let probe = dir * reach + DVec3::Y * y;
        let hit = bvh
            .sweep_sphere(probe, -dir * reach, 1e-9)
            .map(|h| probe - dir * reach * h.t);
        let surface_radius = hit.map_or(0.03, |s| (s - DVec3::Y * y).length());
        // Advance the circling angle so the tangential speed is ~0.1 m/s at this radius.
        angle += 0.1 * dt / surface_radius.max(0.01);
        // Sphere-surface clearance: +6 mm … −12 mm, i.e. centre at clearance + radius.
        let clearance = -0.003 + 0.009 * (2.0 * std::f64::consts::PI * t / 0.5).sin();
        let point = match hit {
            Some(s) => {
                let normal = bvh.closest_point(s, 1e-3, None).map_or(dir, |c| c.normal);
                s + normal * (clearance + radius)
            }
            None => last,
        };
        last = point;
        out.push(point);
    }
    out
}

/// Runs the proxy case on one mesh. The mesh is used as given (centre it first).
pub fn bench_proxy(name: &str, mesh: TriMesh, seconds: f64) -> Result<ProxyCase, BenchError> {
    let triangles = mesh.triangles.len();
    let t0 = Instant::now();
    let bvh = Arc::new(MeshBvh::build(mesh)?);
    let bvh_build_ms = t0.elapsed().as_secs_f64() * 1e3;
    let params = ProxyParams {
        radius: 0.005,
        mu_static: 0.5,
        mu_dynamic: 0.4,
        ..ProxyParams::default()
    };
    let path = reference_path(&bvh, params.radius, seconds);
    let objects = vec![ProxyObject::new(bvh, Pose::IDENTITY)];
    let mut proxy = FingerProxy::new(params);
    // Warm-up: one pass over the first second.
    for p in path.iter().take(BENCH_RATE_HZ as usize) {
        proxy.update(&Pose::from_translation(*p), &objects);
    }
    proxy.reset();
    let mut timer = Timer::new(path.len());
    let mut contacts = 0usize;
    let mut max_pen: f64 = 0.0;
    for p in &path {
        let reference = Pose::from_translation(*p);
        let pose = timer.time(|| proxy.update(&reference, &objects));
        contacts += proxy.contact().is_some() as usize;
        max_pen = max_pen.max(penetration_depth(pose.translation, params.radius, &objects));
    }
    Ok(ProxyCase {
        mesh: name.to_string(),
        triangles,
        bvh_build_ms,
        updates: path.len(),
        contact_fraction: contacts as f64 / path.len().max(1) as f64,
        max_penetration_mm: max_pen * 1e3,
        cpu: timer.cpu_stats(),
        wall: timer.wall_stats(),
    })
}

/// The standard proxy cases: the paper's hourglass and an 8 cm icosphere at ~1k, 10k, 100k
/// and 1M triangles.
pub fn standard_proxy_meshes() -> Result<Vec<(String, TriMesh)>, ShapeError> {
    let mut out = vec![(
        "hourglass".to_string(),
        shapes::hourglass_with_triangles(100_000)?,
    )];
    for (label, f) in [("1k", 7u32), ("10k", 22), ("100k", 71), ("1M", 224)] {
        out.push((format!("icosphere-{label}"), shapes::icosphere(0.04, f)?));
    }
    Ok(out)
}

/// Everything `graspxr bench --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub clock: &'static str,
    pub timer_overhead_us: f64,
    pub rate_hz: f64,
    pub proxy: Vec<ProxyCase>,
    pub bvh_build_ms: std::collections::BTreeMap<String, f64>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tick: Option<TickCase>,
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub gpr: Vec<GprCase>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gpr_add: Option<GprAddCase>,
}

/// The whole pipeline update (`tick`).
#[derive(Clone, Debug, Serialize)]
pub struct TickCase {
    pub fingers: usize,
    pub triangles: usize,
    pub gpr_samples: usize,
    pub updates: usize,
    pub contact_fraction: f64,
    pub max_penetration_mm: f64,
    pub cpu: Percentiles,
    pub wall: Percentiles,
}

/// GPR prediction at one sample count (`gpr`).
#[derive(Clone, Debug, Serialize)]
pub struct GprCase {
    pub m: usize,
    /// Mean only (what the tick uses every update).
    pub predict: Percentiles,
    /// Mean and variance (the UI's confidence).
    pub predict_with_variance: Percentiles,
}

/// Incremental sample add (`gpr_add`).
#[derive(Clone, Debug, Serialize)]
pub struct GprAddCase {
    pub m: usize,
    pub add: Percentiles,
}

impl Report {
    fn new(overhead_us: f64) -> Self {
        Self {
            clock: "thread_cputime",
            timer_overhead_us: overhead_us,
            rate_hz: BENCH_RATE_HZ,
            proxy: Vec::new(),
            bvh_build_ms: Default::default(),
            tick: None,
            gpr: Vec::new(),
            gpr_add: None,
        }
    }

    pub fn mesh_only(case: ProxyCase) -> Self {
        let mut r = Self::new(Timer::new(0).overhead_us());
        r.bvh_build_ms.insert(case.mesh.clone(), case.bvh_build_ms);
        r.proxy.push(case);
        r
    }

    /// A human-readable table of the same figures.
    pub fn table(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(
            s,
            "CPU time per update (thread clock, timer overhead {:.3} µs subtracted)",
            self.timer_overhead_us
        );
        let _ = writeln!(
            s,
            "{:<22} {:>9} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9}",
            "proxy case", "tris", "p50 µs", "p99 µs", "max µs", "contact", "pen mm", "bvh ms"
        );
        for c in &self.proxy {
            let _ = writeln!(
                s,
                "{:<22} {:>9} {:>8.2} {:>8.2} {:>8.1} {:>7.0}% {:>9.2e} {:>9.1}",
                c.mesh,
                c.triangles,
                c.cpu.p50_us,
                c.cpu.p99_us,
                c.cpu.max_us,
                c.contact_fraction * 100.0,
                c.max_penetration_mm,
                c.bvh_build_ms
            );
        }
        if let Some(t) = &self.tick {
            let _ = writeln!(
                s,
                "tick ({} fingers, {} tris, GPR m={}): p50 {:.2} µs, p99 {:.2} µs, max {:.1} µs, contact {:.0}%",
                t.fingers,
                t.triangles,
                t.gpr_samples,
                t.cpu.p50_us,
                t.cpu.p99_us,
                t.cpu.max_us,
                t.contact_fraction * 100.0
            );
        }
        for g in &self.gpr {
            let _ = writeln!(
                s,
                "gpr m={:<5} predict p50 {:.2} µs p99 {:.2} µs | with variance p50 {:.2} µs p99 {:.2} µs",
                g.m,
                g.predict.p50_us,
                g.predict.p99_us,
                g.predict_with_variance.p50_us,
                g.predict_with_variance.p99_us
            );
        }
        if let Some(a) = &self.gpr_add {
            let _ = writeln!(
                s,
                "gpr add at m={}: p50 {:.1} µs p99 {:.1} µs",
                a.m, a.add.p50_us, a.add.p99_us
            );
        }
        s
    }
}

/// Deterministic xorshift for benchmark inputs (reproducible across runs).
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }

    fn signed(&mut self) -> f64 {
        2.0 * self.next() - 1.0
    }
}

/// `m` random shaping samples on a shell around an 8 cm object: contexts within 2–8 cm of
/// its centre, shapes a few mm / a tenth of a radian away from θ_d.
pub fn random_samples(prior: &HandShape, m: usize, seed: u64) -> Vec<ShapingSample> {
    let mut rng = Rng(seed | 1);
    (0..m)
        .map(|_| {
            let dir = DVec3::new(rng.signed(), rng.signed(), rng.signed()).normalize_or(DVec3::Y);
            let context = dir * (0.02 + 0.06 * rng.next());
            let fingers: Vec<FingerSample> = prior
                .fingers()
                .iter()
                .map(|f| FingerSample {
                    rho: 0.005 * rng.signed(),
                    phi: f.phi + 0.1 * rng.signed(),
                    z: 0.005 * rng.signed(),
                })
                .collect();
            ShapingSample {
                context,
                fingers: FingerSamples::from_fingers(&fingers).expect("prior has 1..=6 fingers"),
            }
        })
        .collect()
}

/// GPR prediction cost at each sample count, and incremental add at `add_m`.
pub fn bench_gpr(
    ms: &[usize],
    add_m: usize,
    queries: usize,
) -> Result<(Vec<GprCase>, GprAddCase), AdaptError> {
    let prior = Morphology::Human.default_shape();
    let hyper = Hyper::default();
    let mut cases = Vec::new();
    for &m in ms {
        let samples = random_samples(&prior, m, 7 + m as u64);
        let mut model = Gpr::from_samples(prior, hyper, &samples)?;
        let mut rng = Rng(99);
        let points: Vec<DVec3> = (0..queries)
            .map(|_| DVec3::new(rng.signed(), rng.signed(), rng.signed()) * 0.08)
            .collect();
        let mut out = prior;
        for p in points.iter().take(1000) {
            model.predict(*p, &mut out);
        }
        let mut t_mean = Timer::new(queries);
        for p in &points {
            t_mean.time(|| model.predict(*p, &mut out));
        }
        // The variance is O(m²): cap its query count so m = 5000 takes seconds, not minutes.
        let var_queries = queries.min(10_000_000 / m.max(1)).max(100);
        let mut t_var = Timer::new(var_queries);
        for p in points.iter().take(var_queries) {
            t_var.time(|| model.predict_with_variance(*p, &mut out));
        }
        cases.push(GprCase {
            m,
            predict: t_mean.cpu_stats(),
            predict_with_variance: t_var.cpu_stats(),
        });
    }
    let adds = 200usize;
    let samples = random_samples(&prior, add_m + adds, 12345);
    let mut model = Gpr::from_samples(prior, hyper, &samples[..add_m])?;
    let mut t_add = Timer::new(adds);
    for s in &samples[add_m..] {
        t_add.time(|| model.add(s))?;
    }
    Ok((
        cases,
        GprAddCase {
            m: add_m,
            add: t_add.cpu_stats(),
        },
    ))
}

/// The whole pipeline: 5-finger human hand squeezing and releasing an 8 cm, ~100k-triangle
/// icosphere while the grasper wanders and rolls, with a 1000-sample GPR model on it.
pub fn bench_tick(seconds: f64, gpr_samples: usize) -> Result<TickCase, BenchError> {
    let shape = Morphology::Human.default_shape();
    let mesh = shapes::icosphere(0.04, 71)?;
    let triangles = mesh.triangles.len();
    let bvh = Arc::new(MeshBvh::build(mesh)?);
    let mut config = PipelineConfig::new(shape);
    config.adaptation = true;
    let mut pipeline = Pipeline::new(config);
    let object = pipeline.add_object(bvh, Pose::IDENTITY);
    let samples = random_samples(&shape, gpr_samples, 4242);
    pipeline.set_model(
        object,
        Some(Gpr::from_samples(shape, Hyper::default(), &samples)?),
    );
    let scale = config.grasper.scale;
    let n = (seconds * BENCH_RATE_HZ) as usize;
    let dt = 1.0 / BENCH_RATE_HZ;
    let inputs: Vec<FingertipInput> = (0..n)
        .map(|i| {
            let t = i as f64 * dt;
            // The grasper (s/2·(a+b) = s·centre) wanders ±1.5 cm around the object.
            let centre = DVec3::new(
                0.015 * (0.7 * t).sin(),
                0.010 * (0.5 * t).cos(),
                0.012 * (0.3 * t).sin(),
            ) / scale;
            // Aperture 4 … 11 cm: fingers on a 2–5.5 cm circle, the surface at 4 cm.
            let aperture = 0.075 + 0.035 * (2.0 * std::f64::consts::PI * t / 1.3).sin();
            let roll = 0.4 * (0.2 * t).sin();
            let axis = DVec3::new(roll.cos(), 0.0, roll.sin());
            FingertipInput {
                thumb: centre + axis * (0.5 * aperture),
                index: centre - axis * (0.5 * aperture),
                index_dir: None,
            }
        })
        .collect();
    for input in inputs.iter().take(BENCH_RATE_HZ as usize) {
        pipeline.update(input, dt);
    }
    pipeline.reset();
    let mut timer = Timer::new(n);
    let mut contacts = 0usize;
    let mut max_pen: f64 = 0.0;
    let radius = config.proxy.radius;
    for input in &inputs {
        let out = *timer.time(|| pipeline.update(input, dt));
        contacts += out.fingers_in_contact();
        for pose in &out.compliant[..out.n] {
            max_pen = max_pen.max(penetration_depth(
                pose.translation,
                radius,
                pipeline.objects(),
            ));
        }
    }
    Ok(TickCase {
        fingers: shape.n,
        triangles,
        gpr_samples,
        updates: n,
        contact_fraction: contacts as f64 / (n * shape.n).max(1) as f64,
        max_penetration_mm: max_pen * 1e3,
        cpu: timer.cpu_stats(),
        wall: timer.wall_stats(),
    })
}

/// Why the benchmark could not run.
#[derive(Debug, thiserror::Error)]
pub enum BenchError {
    #[error(transparent)]
    Mesh(#[from] crate::geom::MeshError),
    #[error(transparent)]
    Adapt(#[from] AdaptError),
    #[error(transparent)]
    Shape(#[from] ShapeError),
}

/// Every case: proxy on the standard meshes, tick, GPR. `quick` shortens runs and skips the
/// largest sizes (CI smoke run). `progress` prints each case's name to stderr as it starts.
pub fn run_all(seconds: f64, quick: bool, progress: bool) -> Result<Report, BenchError> {
    let mut report = Report::new(Timer::new(0).overhead_us());
    for (name, mesh) in standard_proxy_meshes()? {
        if quick && mesh.triangles.len() > 200_000 {
            continue;
        }
        if progress {
            eprintln!(
                "bench: proxy on {name} ({} triangles)…",
                mesh.triangles.len()
            );
        }
        let case = bench_proxy(&name, mesh, seconds)?;
        report.bvh_build_ms.insert(name, case.bvh_build_ms);
        report.proxy.push(case);
    }
    if progress {
        eprintln!("bench: whole tick…");
    }
    report.tick = Some(bench_tick(seconds, 1000)?);
    if progress {
        eprintln!("bench: GPR…");
    }
    let ms: &[usize] = if quick {
        &[10, 100, 1000]
    } else {
        &[10, 100, 1000, 5000]
    };
    let (gpr, add) = bench_gpr(ms, 1000, if quick { 2000 } else { 20000 })?;
    report.gpr = gpr;
    report.gpr_add = Some(add);
    Ok(report)
}
