//! `Gpr::predict` / `predict_with_variance` run on the haptic thread and must not touch the
//! allocator once the model is built. A counting global allocator checks that; it only
//! counts on the thread that sets the flag, so the test harness's own allocations (other
//! threads, output capture) do not interfere.
//!
//! `GlobalAlloc` can only be implemented with `unsafe impl`; this test crate is the one
//! place the project needs it, and it only forwards to `System`.

mod adapt_common;

use adapt_common::*;
use graspxr::grasp::adapt::{Gpr, Hyper};
use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicUsize, Ordering};

struct Counting;

static ALLOCS: AtomicUsize = AtomicUsize::new(0);

thread_local! {
    static COUNTING: Cell<bool> = const { Cell::new(false) };
}

fn note() {
    if COUNTING.try_with(|c| c.get()).unwrap_or(false) {
        ALLOCS.fetch_add(1, Ordering::Relaxed);
    }
}

#[allow(unsafe_code)]
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc(layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: forwarded unchanged to the system allocator.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn count_allocs(f: impl FnOnce()) -> usize {
    let before = ALLOCS.load(Ordering::Relaxed);
    COUNTING.with(|c| c.set(true));
    f();
    COUNTING.with(|c| c.set(false));
    ALLOCS.load(Ordering::Relaxed) - before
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
