//! Clocks the timing code shares (the real-time loop, the renderer's frame timing, the
//! benchmarks). A leaf: it imports nothing from the crate.

/// Reads the calling thread's CPU clock (CLOCK_THREAD_CPUTIME_ID) in seconds.
///
/// Tick and frame times are measured on this clock rather than the wall clock because the
/// shared VMs these figures come from show wall-clock gaps of > 1 ms many times a second that
/// are not the code's doing. A vDSO call: it neither allocates nor blocks, so the real-time
/// thread may read it.
pub fn thread_cpu_seconds() -> f64 {
    match nix::time::clock_gettime(nix::time::ClockId::CLOCK_THREAD_CPUTIME_ID) {
        Ok(ts) => ts.tv_sec() as f64 + ts.tv_nsec() as f64 * 1e-9,
        Err(_) => 0.0,
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn thread_cpu_clock_advances_with_work() {
        let a = super::thread_cpu_seconds();
        let mut x = 0u64;
        while super::thread_cpu_seconds() - a < 1e-3 {
            x = std::hint::black_box(x.wrapping_add(1));
        }
        assert!(x > 0);
        assert!(super::thread_cpu_seconds() >= a + 1e-3);
    }
}
