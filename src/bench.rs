//! `graspxr bench`: per-update work-time figures for the grasp core.
//!
//! Each update is timed with the time-stamp counter and cross-checked in batches against the
//! calling thread's CPU clock, so that neither the clock's cost (a CPU-clock read is a
//! system call on these VMs, as long as the work) nor preemption (these shared VMs show
//! wall-clock gaps of > 1 ms many times a second) lands in the figures: see [`timer`]. Each
//! case reports its measured timer overhead and how many updates were flagged as preempted.
//!
//! Every case runs on the calling thread only (one core), after a warm-up.

mod timer;

pub use timer::{BATCH, ClockInfo, Percentiles, Timer, Timing};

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

/// One proxy benchmark case (`proxy` in the JSON).
#[derive(Clone, Debug, Serialize)]
pub struct ProxyCase {
    pub mesh: String,
    pub triangles: usize,
    pub bvh_build_ms: f64,
    pub updates: usize,
    pub contact_fraction: f64,
    pub max_penetration_mm: f64,
    /// Work time per fingertip update (counter-timed, preempted updates left out).
    pub cpu: Percentiles,
    /// Counter time of every update (secondary: includes VM scheduling gaps).
    pub wall: Percentiles,
    pub timing: Timing,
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
        timing: timer.timing(),
    })
}

/// The standard proxy cases: the paper's concave Task 4 objects (the 10 cm hourglass at ~100k
/// and ~1M triangles, the 5 cm chess pawn, whose neck is narrower than the fingertip, at
/// ~100k) and an 8 cm icosphere at ~1k, 10k, 100k and 1M triangles. `hourglass` is the 100k
/// hourglass (the name scripts read).
pub fn standard_proxy_meshes() -> Result<Vec<(String, TriMesh)>, ShapeError> {
    let mut out = vec![
        (
            "hourglass".to_string(),
            shapes::hourglass_with_triangles(100_000)?,
        ),
        (
            "hourglass-1M".to_string(),
            shapes::hourglass_with_triangles(1_000_000)?,
        ),
        (
            "pawn-100k".to_string(),
            shapes::pawn_with_triangles(100_000)?,
        ),
    ];
    for (label, f) in [("1k", 7u32), ("10k", 22), ("100k", 71), ("1M", 224)] {
        out.push((format!("icosphere-{label}"), shapes::icosphere(0.04, f)?));
    }
    Ok(out)
}

/// Everything `graspxr bench --json` prints.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    /// What timed each update: `"tsc"` (or `"monotonic"` where quanta falls back), always
    /// cross-checked against the thread CPU clock.
    pub clock: &'static str,
    pub clock_info: ClockInfo,
    /// Which code paths ran (CPU features found at run time, kernel variants).
    pub build: BuildInfo,
    /// Median cost of one counter read, µs (each case has its own in `timing`).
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

/// What the binary was built for and what the CPU it runs on offers (`build`). Kernels
/// that dispatch on CPU features at run time say which path they took here.
#[derive(Clone, Debug, Serialize)]
pub struct BuildInfo {
    pub target_arch: &'static str,
    pub profile: &'static str,
    /// SIMD features the binary was compiled to assume (`-C target-feature`/`target-cpu`).
    pub compiled_features: Vec<&'static str>,
    /// SIMD features the CPU reports at run time.
    pub cpu_features: Vec<&'static str>,
    /// The proxy's closest-point and sweep kernels: scalar f64 with FMA where compiled in.
    pub proxy_kernel: &'static str,
    /// GPR predict's kernel row and axpy pass: `"x86-64-v4"` (AVX-512) or `"x86-64-v3"`
    /// (AVX2+FMA), both chosen at run time, or `"baseline"`.
    pub gpr_kernel: &'static str,
}

impl BuildInfo {
    pub fn detect() -> Self {
        let mut compiled = Vec::new();
        let mut cpu = Vec::new();
        macro_rules! probe {
            ($($f:tt),*) => {$(
                if cfg!(target_feature = $f) {
                    compiled.push($f);
                }
                #[cfg(target_arch = "x86_64")]
                if std::arch::is_x86_feature_detected!($f) {
                    cpu.push($f);
                }
            )*};
        }
        probe!("sse4.2", "avx", "avx2", "fma", "avx512f");
        Self {
            target_arch: std::env::consts::ARCH,
            profile: if cfg!(debug_assertions) {
                "debug"
            } else {
                "release"
            },
            compiled_features: compiled,
            cpu_features: cpu,
            proxy_kernel: "scalar-f64",
            gpr_kernel: crate::grasp::adapt::simd_path(),
        }
    }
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
    pub timing: Timing,
}

/// GPR prediction at one sample count (`gpr`).
#[derive(Clone, Debug, Serialize)]
pub struct GprCase {
    pub m: usize,
    /// Mean only (what the tick uses every update).
    pub predict: Percentiles,
    /// Mean and variance (the UI's confidence).
    pub predict_with_variance: Percentiles,
    pub predict_timing: Timing,
    pub predict_with_variance_timing: Timing,
}

/// Incremental sample add (`gpr_add`).
#[derive(Clone, Debug, Serialize)]
pub struct GprAddCase {
    pub m: usize,
    pub add: Percentiles,
    pub timing: Timing,
}

impl Report {
    fn new(overhead_us: f64) -> Self {
        let clock_info = ClockInfo::detect();
        Self {
            clock: clock_info.source,
            clock_info,
            build: BuildInfo::detect(),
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
            "Work time per update ({} counter{}, overhead {:.3} µs subtracted; preempted updates left out)",
            self.clock,
            if self.clock_info.stable {
                ""
            } else {
                " (UNSTABLE against the OS clock)"
            },
            self.timer_overhead_us
        );
        let _ = writeln!(
            s,
            "{:<22} {:>9} {:>8} {:>8} {:>8} {:>8} {:>9} {:>9} {:>6}",
            "proxy case",
            "tris",
            "p50 µs",
            "p99 µs",
            "max µs",
            "contact",
            "pen mm",
            "bvh ms",
            "preem"
        );
        for c in &self.proxy {
            let _ = writeln!(
                s,
                "{:<22} {:>9} {:>8.2} {:>8.2} {:>8.1} {:>7.0}% {:>9.2e} {:>9.1} {:>6}{}",
                c.mesh,
                c.triangles,
                c.cpu.p50_us,
                c.cpu.p99_us,
                c.cpu.max_us,
                c.contact_fraction * 100.0,
                c.max_penetration_mm,
                c.bvh_build_ms,
                c.timing.preempted_updates,
                if c.timing.timer_overhead_over_10pct {
                    "  (timer > 10 % of p50)"
                } else {
                    ""
                }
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
            predict_timing: t_mean.timing(),
            predict_with_variance_timing: t_var.timing(),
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
            timing: t_add.timing(),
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
        timing: timer.timing(),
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

/// The standard proxy cases whose name contains `filter` (all for `""`); `quick` skips the
/// 1M-triangle meshes.
pub fn run_proxy(
    seconds: f64,
    filter: &str,
    quick: bool,
    progress: bool,
) -> Result<Report, BenchError> {
    let mut report = Report::new(Timer::new(0).overhead_us());
    for (name, mesh) in standard_proxy_meshes()? {
        if !name.contains(filter) || (quick && mesh.triangles.len() > 200_000) {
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
    Ok(report)
}

/// Every case: proxy on the standard meshes, tick, GPR. `quick` shortens runs and skips the
/// largest sizes (CI smoke run). `progress` prints each case's name to stderr as it starts.
pub fn run_all(seconds: f64, quick: bool, progress: bool) -> Result<Report, BenchError> {
    let mut report = run_proxy(seconds, "", quick, progress)?;
    if progress {
        eprintln!("bench: whole tick…");
    }
    report.tick = Some(bench_tick(seconds, 1000)?);
    if progress {
        eprintln!("bench: GPR…");
    }
    let gpr = run_gpr(quick)?;
    report.gpr = gpr.gpr;
    report.gpr_add = gpr.gpr_add;
    Ok(report)
}

/// Only the GPR cases (`bench --gpr`): predict at m = 10, 100, 1000, 5000 (`quick`: up to
/// 1000, fewer queries) and incremental add at m = 1000.
pub fn run_gpr(quick: bool) -> Result<Report, BenchError> {
    let mut report = Report::new(Timer::new(0).overhead_us());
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geom::bvh::{
        ABLATE_CAPSULE_SPHERE, ABLATE_DISC, ABLATE_NODE_DISC, ABLATE_SEEDS, exact_sweep_tests,
        set_ablated, work_counters,
    };

    /// Exact sphere–triangle sweep tests per update on the pawn benchmark path (the groove
    /// under the collar is its worst case), with parts of the sweep turned off: every
    /// variant must give bit-identical proxy poses, and with everything on the worst
    /// updates must run a fraction of the exact tests the plain descent runs. Counts, not
    /// times: the same on every machine.
    #[test]
    fn proxy_pawn_groove_sweeps_run_few_exact_tests_and_agree() {
        let bvh = Arc::new(MeshBvh::build(shapes::pawn_with_triangles(100_000).unwrap()).unwrap());
        let params = ProxyParams {
            radius: 0.005,
            mu_static: 0.5,
            mu_dynamic: 0.4,
            ..ProxyParams::default()
        };
        let path = reference_path(&bvh, params.radius, 3.0);
        let objects = vec![ProxyObject::new(bvh, Pose::IDENTITY)];
        let run = |bits: u32| {
            set_ablated(bits);
            let mut proxy = FingerProxy::new(params);
            let mut counts = Vec::with_capacity(path.len());
            let mut poses = Vec::with_capacity(path.len());
            let mut max_pen: f64 = 0.0;
            for p in &path {
                let before = exact_sweep_tests();
                let pose = proxy.update(&Pose::from_translation(*p), &objects);
                counts.push(exact_sweep_tests() - before);
                poses.push(pose.translation);
                max_pen = max_pen.max(penetration_depth(pose.translation, params.radius, &objects));
            }
            set_ablated(0);
            let total: u64 = counts.iter().sum();
            counts.sort_unstable();
            let q = |f: f64| counts[((counts.len() - 1) as f64 * f) as usize];
            (
                (q(0.5), q(0.99), *counts.last().unwrap(), total),
                poses,
                max_pen,
            )
        };
        let all = ABLATE_SEEDS | ABLATE_CAPSULE_SPHERE | ABLATE_DISC | ABLATE_NODE_DISC;
        // Where the worst updates spend their work, everything on.
        let mut work = vec![Vec::new(); 4];
        let mut proxy = FingerProxy::new(params);
        for p in &path {
            let before = work_counters();
            proxy.update(&Pose::from_translation(*p), &objects);
            let after = work_counters();
            for (w, (a, b)) in work.iter_mut().zip(after.iter().zip(before)) {
                w.push(a - b);
            }
        }
        for (k, name) in [
            "sweep nodes",
            "sweep leaf triangles",
            "closest nodes",
            "closest exact",
        ]
        .iter()
        .enumerate()
        {
            let w = &mut work[k];
            w.sort_unstable();
            let q = |f: f64| w[((w.len() - 1) as f64 * f) as usize];
            println!(
                "{name} per update: p50 {} p99 {} max {} total {}",
                q(0.5),
                q(0.99),
                w.last().unwrap(),
                w.iter().sum::<u64>()
            );
        }
        let (fast, fast_poses, fast_pen) = run(0);
        let (plain, plain_poses, _) = run(all);
        println!(
            "exact tests per update (p50, p99, max, total): all on {fast:?}; all off {plain:?}"
        );
        for (name, bit) in [
            ("seeds", ABLATE_SEEDS),
            ("capsule vs bounding sphere", ABLATE_CAPSULE_SPHERE),
            ("capsule vs disc", ABLATE_DISC),
            ("capsule vs node cylinder", ABLATE_NODE_DISC),
        ] {
            let (without, poses, _) = run(bit);
            let (only, only_poses, _) = run(all & !bit);
            println!("  without {name}: {without:?}; only {name}: {only:?}");
            assert_eq!(poses, fast_poses, "without {name}");
            assert_eq!(only_poses, fast_poses, "only {name}");
        }
        assert_eq!(plain_poses, fast_poses);
        assert_eq!(fast_pen, 0.0);
        // The measured counts (debug and release take the same path): all on, p99 / max.
        assert!(fast.1 * 3 <= plain.1, "p99 {fast:?} vs plain {plain:?}");
        assert!(fast.2 * 3 <= plain.2, "max {fast:?} vs plain {plain:?}");
    }
}
