//! Latency percentiles of `Gpr::predict` (eq 18) and `Gpr::add`, printed rather than
//! asserted: timings depend on the machine and profile. Ignored by default; run with
//! `CARGO_PROFILE_TEST_OPT_LEVEL=3 cargo test --test gpr_latency -- --ignored --nocapture`.

mod adapt_common;

use adapt_common::*;
use graspxr::grasp::adapt::{Gpr, Hyper};
use std::time::Instant;

fn percentiles(mut ns: Vec<u128>) -> (u128, u128, u128) {
    ns.sort_unstable();
    let at = |q: f64| ns[((ns.len() as f64 - 1.0) * q) as usize];
    (at(0.5), at(0.99), at(1.0))
}

#[test]
#[ignore = "timing report, run manually in an optimised profile"]
fn predict_and_add_latency() {
    let h = Hyper {
        length_scale: 0.03,
        sigma_f: 0.1,
        sigma_n: 1e-3,
    };
    for m in [10usize, 100, 1000, 5000] {
        let mut rng = SplitMix(m as u64);
        let set = random_set(&mut rng, 5, m, 0.2, 0.05, h);
        let mut gpr = Gpr::from_set(&set).expect("build");
        let queries: Vec<_> = (0..20_000).map(|_| rng.vec3(0.12)).collect();
        let mut out = set.prior;
        let mut sink = 0.0;
        for &c in &queries[..2000] {
            gpr.predict(c, &mut out);
        }
        let mut ns = Vec::with_capacity(queries.len());
        for &c in &queries {
            let t = Instant::now();
            gpr.predict(c, &mut out);
            ns.push(t.elapsed().as_nanos());
            sink += out.fingers[1].phi;
        }
        let (p50, p99, max) = percentiles(ns);
        let mut vns = Vec::new();
        for &c in queries.iter().take(if m >= 5000 { 200 } else { 2000 }) {
            let t = Instant::now();
            sink += gpr.predict_with_variance(c, &mut out);
            vns.push(t.elapsed().as_nanos());
        }
        let (v50, v99, _) = percentiles(vns);
        println!(
            "m={m:5}: predict p50 {:.2} µs p99 {:.2} µs max {:.1} µs | with variance p50 {:.1} µs p99 {:.1} µs",
            p50 as f64 / 1e3,
            p99 as f64 / 1e3,
            max as f64 / 1e3,
            v50 as f64 / 1e3,
            v99 as f64 / 1e3
        );
        std::hint::black_box(sink);
    }
    let mut rng = SplitMix(99);
    let set = random_set(&mut rng, 5, 1050, 0.2, 0.05, h);
    let mut gpr = Gpr::with_capacity(set.prior, h, 1050).expect("empty");
    for s in &set.samples[..1000] {
        gpr.add(s).expect("add");
    }
    let mut ns = Vec::new();
    for s in &set.samples[1000..] {
        let t = Instant::now();
        gpr.add(s).expect("add");
        ns.push(t.elapsed().as_nanos());
    }
    let (a50, a99, _) = percentiles(ns);
    println!(
        "add at m≈1000: p50 {:.0} µs p99 {:.0} µs",
        a50 as f64 / 1e3,
        a99 as f64 / 1e3
    );
    let t = Instant::now();
    let full = Gpr::from_set(&set).expect("build");
    println!(
        "from-scratch build at m={}: {:.1} ms",
        full.len(),
        t.elapsed().as_secs_f64() * 1e3
    );
}
