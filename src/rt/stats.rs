//! Loop statistics that the real-time thread can keep without allocating: fixed-bucket
//! histograms (1 µs resolution) that percentiles are read from off-thread.

use super::alloc_count::AllocCounts;
use serde::Serialize;

/// Durations in µs, 1 µs buckets up to `BUCKETS` µs, plus an overflow count and exact max.
#[derive(Clone, Copy, Debug)]
pub struct Histogram {
    buckets: [u32; Self::BUCKETS],
    overflow: u32,
    count: u64,
    sum_us: f64,
    max_us: f64,
}

impl Default for Histogram {
    fn default() -> Self {
        Self {
            buckets: [0; Self::BUCKETS],
            overflow: 0,
            count: 0,
            sum_us: 0.0,
            max_us: 0.0,
        }
    }
}

/// Percentiles read from a histogram, µs.
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct Summary {
    pub count: u64,
    pub mean_us: f64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

impl Histogram {
    pub const BUCKETS: usize = 4096;

    #[inline]
    pub fn record_s(&mut self, seconds: f64) {
        let us = (seconds * 1e6).max(0.0);
        if !us.is_finite() {
            return;
        }
        let b = us as usize;
        if b < Self::BUCKETS {
            self.buckets[b] += 1;
        } else {
            self.overflow += 1;
        }
        self.count += 1;
        self.sum_us += us;
        self.max_us = self.max_us.max(us);
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// Percentiles in one pass over the buckets up to the largest value seen (a few hundred
    /// at kHz periods), so the real-time thread can publish them every few hundred ticks.
    pub fn summary(&self) -> Summary {
        if self.count == 0 {
            return Summary::default();
        }
        let rank = |q: f64| ((self.count as f64 - 1.0) * q).round() as u64;
        let ranks = [rank(0.5), rank(0.99), rank(0.999)];
        // Bucket centres; a rank in the overflow is reported as the exact max.
        let mut at = [self.max_us; 3];
        let mut next = 0;
        let mut seen = 0u64;
        let last = (self.max_us as usize).min(Self::BUCKETS - 1);
        for (b, &n) in self.buckets[..=last].iter().enumerate() {
            seen += n as u64;
            while next < 3 && seen > ranks[next] {
                at[next] = b as f64 + 0.5;
                next += 1;
            }
            if next == 3 {
                break;
            }
        }
        Summary {
            count: self.count,
            mean_us: self.sum_us / self.count as f64,
            p50_us: at[0],
            p99_us: at[1],
            p999_us: at[2],
            max_us: self.max_us,
        }
    }
}

/// Everything the loop measures about itself.
#[derive(Clone, Copy, Debug, Default)]
pub struct LoopStats {
    pub ticks: u64,
    /// Ticks whose work ended after the next deadline.
    pub overruns: u64,
    /// Ticks that arrived later than the watchdog allows (forces were zeroed).
    pub stalls: u64,
    /// Wall-clock period between tick starts.
    pub period_wall: Histogram,
    /// |period − nominal| on the wall clock.
    pub jitter_wall: Histogram,
    /// |period − nominal| on the thread CPU clock is meaningless (CPU time excludes sleep);
    /// instead the tick's own CPU time is kept.
    pub update_cpu: Histogram,
    /// The tick's own wall time.
    pub update_wall: Histogram,
    /// Ticks on which a model swap waited for room in the `retired` ring (nobody drained
    /// it): the new model stays in the loop's command slot until the old one can go back.
    pub model_waits: u64,
}

impl LoopStats {
    /// What the loop publishes while it runs: a few hundred bytes instead of the ~66 kB of
    /// histograms (those come back whole when the loop is joined).
    pub fn summary(&self, heap: Option<AllocCounts>) -> LoopSummary {
        LoopSummary {
            ticks: self.ticks,
            overruns: self.overruns,
            stalls: self.stalls,
            model_waits: self.model_waits,
            period_wall: self.period_wall.summary(),
            jitter_wall: self.jitter_wall.summary(),
            update_cpu: self.update_cpu.summary(),
            update_wall: self.update_wall.summary(),
            heap,
        }
    }
}

/// The loop's figures as published while it runs ([`LoopStats::summary`]).
#[derive(Clone, Copy, Debug, Default, Serialize)]
pub struct LoopSummary {
    pub ticks: u64,
    pub overruns: u64,
    pub stalls: u64,
    pub model_waits: u64,
    pub period_wall: Summary,
    pub jitter_wall: Summary,
    pub update_cpu: Summary,
    pub update_wall: Summary,
    /// Heap operations on the real-time thread since its loop started; `None` when the
    /// counting allocator ([`super::alloc_count`]) is not installed.
    pub heap: Option<AllocCounts>,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_from_buckets() {
        let mut h = Histogram::default();
        for i in 0..1000 {
            h.record_s(i as f64 * 1e-6);
        }
        let s = h.summary();
        assert_eq!(s.count, 1000);
        assert!((s.p50_us - 500.5).abs() <= 1.0, "{s:?}");
        assert!((s.p99_us - 989.5).abs() <= 1.0);
        assert!((s.max_us - 999.0).abs() < 1e-9);
        assert!((s.p999_us - 998.5).abs() <= 1.0);
        assert!((s.mean_us - 499.5).abs() < 1e-9);
    }

    #[test]
    fn ranks_in_the_overflow_report_the_max() {
        let mut h = Histogram::default();
        for _ in 0..10 {
            h.record_s(10e-6);
        }
        for _ in 0..990 {
            h.record_s(0.5);
        }
        let s = h.summary();
        assert_eq!(s.p50_us, 500_000.0);
        assert_eq!(Histogram::default().summary().count, 0);
        let mut low = Histogram::default();
        for _ in 0..999 {
            low.record_s(3e-6);
        }
        low.record_s(0.01);
        let s = low.summary();
        assert_eq!((s.p50_us, s.p99_us, s.p999_us), (3.5, 3.5, 3.5));
        assert_eq!(s.max_us, 10_000.0);
    }
}
