//! `Gpr::predict` / `predict_with_variance` run on the haptic thread and must not touch the
//! allocator once the model is built. A counting global allocator checks that; it only
//! counts on the thread that sets the flag, so the test harness's own allocations (other
//! threads, output capture) do not interfere.
//!
//! Counted with allocation-counter's counting global allocator, per thread.

mod adapt_common;

use adapt_common::*;
use graspxr::grasp::adapt::{Gpr, Hyper};

fn count_allocs(f: impl FnOnce()) -> u64 {
    allocation_counter::measure(f).count_total
}

#[test]
fn counter_sees_allocations() {
    // Guards against a vacuous pass: the counter must notice an ordinary Vec.
    let n = count_allocs(|| {
        let v: Vec<u64> = std::hint::black_box(vec![1, 2, 3]);
        drop(v);
    });
    assert!(n >= 1);
}

#[test]
fn predict_does_not_allocate() {
    let mut rng = SplitMix(21);
    // Built incrementally too: buffers grown by `add` must already cover predict's needs.
    let set = random_set(&mut rng, 5, 300, 0.2, 0.05, Hyper::default());
    let mut built = Gpr::from_set(&set).expect("build");
    let mut grown = Gpr::new(set.prior, set.hyper).expect("empty");
    for s in &set.samples {
        grown.add(s).expect("add");
    }
    let queries: Vec<_> = (0..200).map(|_| rng.vec3(0.15)).collect();
    let mut out = set.prior;
    let mut sink = 0.0;
    let n = count_allocs(|| {
        for &c in &queries {
            for g in [&mut built, &mut grown] {
                g.predict(c, &mut out);
                sink += out.fingers[0].rho;
                let var = g.predict_with_variance(c, &mut out);
                sink += g.confidence(var);
            }
        }
    });
    std::hint::black_box(sink);
    assert_eq!(n, 0, "{n} allocations during prediction");
}
