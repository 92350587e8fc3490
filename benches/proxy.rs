//! Criterion benches of the geometry queries and the proxy update (the same path as
//! `graspxr bench`, measured by criterion's wall-clock statistics).

use criterion::{Criterion, criterion_group, criterion_main};
use glam::DVec3;
use graspxr::bench::reference_path;
use graspxr::geom::{MeshBvh, shapes};
use graspxr::grasp::proxy::{FingerProxy, ProxyObject, ProxyParams};
use graspxr::math::Pose;
use std::hint::black_box;
use std::sync::Arc;

fn proxy(c: &mut Criterion) {
    let mut group = c.benchmark_group("proxy_update");
    for (label, f) in [("1k", 7u32), ("100k", 71)] {
        let bvh = Arc::new(MeshBvh::build(shapes::icosphere(0.04, f).unwrap()).unwrap());
        let path = reference_path(&bvh, 0.005, 5.0);
        let objects = vec![ProxyObject::new(bvh, Pose::IDENTITY)];
        let mut finger = FingerProxy::new(ProxyParams::default());
        let mut i = 0usize;
        group.bench_function(format!("icosphere-{label}"), |b| {
            b.iter(|| {
                i = (i + 1) % path.len();
                black_box(finger.update(&Pose::from_translation(path[i]), &objects))
            })
        });
    }
    group.finish();
}

fn queries(c: &mut Criterion) {
    let bvh = MeshBvh::build(shapes::icosphere(0.04, 71).unwrap()).unwrap();
    let p = DVec3::new(0.03, 0.02, 0.02).normalize() * 0.045;
    let hint = bvh.closest_point(p, 1.0, None).map(|h| h.triangle);
    c.bench_function("closest_point_100k_cold", |b| {
        b.iter(|| black_box(bvh.closest_point(black_box(p), 1.0, None)))
    });
    c.bench_function("closest_point_100k_hinted", |b| {
        b.iter(|| black_box(bvh.closest_point(black_box(p), 0.0051, hint)))
    });
    c.bench_function("sweep_sphere_100k", |b| {
        b.iter(|| black_box(bvh.sweep_sphere(black_box(p), DVec3::new(-1e-4, 0.0, 0.0), 0.005)))
    });
    c.bench_function("bvh_build_100k", |b| {
        b.iter_batched(
            || shapes::icosphere(0.04, 71).unwrap(),
            |m| black_box(MeshBvh::build(m).unwrap()),
            criterion::BatchSize::LargeInput,
        )
    });
}

criterion_group!(benches, proxy, queries);
criterion_main!(benches);
