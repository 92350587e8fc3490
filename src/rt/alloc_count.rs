//! Proof that the real-time thread never touches the heap: a global allocator that counts
//! the allocations and frees made on threads marked real-time, in every build.
//!
//! The binary installs [`RtAllocCounter`] with `#[global_allocator]` (src/main.rs), and so do
//! the test binaries that assert on it. The real-time thread marks itself when its loop
//! starts ([`set_counting`]) and reads its own counts ([`thread_counts`]); every other thread
//! pays one thread-local load and a branch per heap operation, nothing more: the flag and the
//! counts are const-initialised thread-locals without destructors (no lazy set-up, which
//! would itself allocate inside the allocator), and no atomic is written except once, on the
//! very first allocation, to note that the counter is installed.
//!
//! A library user who keeps the system allocator gets `None` from [`thread_counts`] (and
//! "not counted" in reports), never a count of 0 that nothing measured.
//!
//! This is the one file outside the Vulkan/OpenXR/device-FFI modules with `unsafe`: a global
//! allocator is an `unsafe` trait whose methods forward to the system allocator (malloc).

#![allow(unsafe_code)]
#![deny(clippy::undocumented_unsafe_blocks)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::atomic::{AtomicBool, Ordering};

/// Heap operations counted on one thread. A `realloc` counts as one allocation and one free
/// (it may move the block, and either half is what the real-time thread must not do).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct AllocCounts {
    pub allocations: u64,
    pub frees: u64,
}

impl AllocCounts {
    pub fn is_zero(&self) -> bool {
        self.allocations == 0 && self.frees == 0
    }

    /// The operations counted since `earlier` (an earlier reading on the same thread).
    pub fn since(self, earlier: AllocCounts) -> AllocCounts {
        AllocCounts {
            allocations: self.allocations - earlier.allocations,
            frees: self.frees - earlier.frees,
        }
    }
}

/// The counting allocator: the system allocator plus per-thread counts on marked threads.
pub struct RtAllocCounter;

struct ThreadState {
    counting: Cell<bool>,
    allocations: Cell<u64>,
    frees: Cell<u64>,
}

thread_local! {
    static STATE: ThreadState = const {
        ThreadState {
            counting: Cell::new(false),
            allocations: Cell::new(0),
            frees: Cell::new(0),
        }
    };
}

static INSTALLED: AtomicBool = AtomicBool::new(false);
static TRACE: AtomicBool = AtomicBool::new(false);

#[inline(always)]
fn note(allocations: u64, frees: u64) {
    if !INSTALLED.load(Ordering::Relaxed) {
        INSTALLED.store(true, Ordering::Relaxed);
    }
    // `try_with`: a const thread-local without a destructor is never torn down, but a heap
    // operation during thread exit must not be able to panic inside the allocator.
    let _ = STATE.try_with(|s| {
        if s.counting.get() {
            s.allocations.set(s.allocations.get() + allocations);
            s.frees.set(s.frees.get() + frees);
            if TRACE.load(Ordering::Relaxed) {
                // Not counted, and not traced again: the trace itself allocates.
                s.counting.set(false);
                let bt = std::backtrace::Backtrace::force_capture();
                eprintln!("rt heap: +{allocations} alloc, +{frees} free\n{bt}");
                drop(bt);
                s.counting.set(true);
            }
        }
    });
}

// SAFETY: every method forwards its arguments unchanged to `System`, which upholds the
// `GlobalAlloc` contract; the counting beside it never allocates, unwinds or touches the
// returned memory.
unsafe impl GlobalAlloc for RtAllocCounter {
    #[inline]
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note(1, 0);
        // SAFETY: the caller's contract for `alloc` (non-zero size) is passed on as is.
        unsafe { System.alloc(layout) }
    }

    #[inline]
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note(1, 0);
        // SAFETY: as for `alloc`.
        unsafe { System.alloc_zeroed(layout) }
    }

    #[inline]
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note(0, 1);
        // SAFETY: `ptr` was allocated by this allocator (i.e. by `System`) with `layout`.
        unsafe { System.dealloc(ptr, layout) }
    }

    #[inline]
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note(1, 1);
        // SAFETY: `ptr`/`layout` came from this allocator and `new_size` obeys the caller's
        // contract, passed on as is.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

/// Whether [`RtAllocCounter`] is the process's global allocator (it has seen an allocation;
/// any Rust program has made one before it can ask).
pub fn installed() -> bool {
    INSTALLED.load(Ordering::Relaxed)
}

/// Diagnostic: print a backtrace to stderr for every heap operation counted from now on, to
/// find what allocated on a counted thread. It breaks the real-time rule while on (it
/// allocates and does I/O), so only tests and investigations turn it on.
pub fn trace_to_stderr(on: bool) {
    TRACE.store(on, Ordering::Relaxed);
}

/// Starts (or stops) counting the calling thread's heap operations. The real-time thread
/// turns it on as its loop starts and off when the loop has returned.
pub fn set_counting(on: bool) {
    STATE.with(|s| s.counting.set(on));
}

/// Everything counted on the calling thread so far, or `None` when the counting allocator
/// is not installed.
pub fn thread_counts() -> Option<AllocCounts> {
    installed().then(|| {
        STATE.with(|s| AllocCounts {
            allocations: s.allocations.get(),
            frees: s.frees.get(),
        })
    })
}

/// Runs `f` on the calling thread as if it were the real-time thread and returns what it
/// allocated and freed (`None`: the counting allocator is not installed). Offline tests of
/// the tick use it to hold the tick to the real-time rule.
pub fn measure<R>(f: impl FnOnce() -> R) -> (R, Option<AllocCounts>) {
    let was = STATE.with(|s| s.counting.replace(true));
    let before = thread_counts();
    let r = f();
    let after = thread_counts();
    STATE.with(|s| s.counting.set(was));
    (r, after.zip(before).map(|(a, b)| a.since(b)))
}
