//! Loop statistics that the real-time thread can keep without allocating: fixed-bucket
//! histograms (1 µs resolution) that percentiles are read from off-thread.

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

    fn quantile(&self, q: f64) -> f64 {
        if self.count == 0 {
            return 0.0;
        }
        let rank = ((self.count as f64 - 1.0) * q).round() as u64;
        let mut seen = 0u64;
        for (b, &n) in self.buckets.iter().enumerate() {
            seen += n as u64;
            if seen > rank {
                // Bucket centre.
                return b as f64 + 0.5;
            }
        }
        self.max_us
    }

    pub fn summary(&self) -> Summary {
        Summary {
            count: self.count,
            mean_us: if self.count > 0 {
                self.sum_us / self.count as f64
            } else {
                0.0
            },
            p50_us: self.quantile(0.5),
            p99_us: self.quantile(0.99),
            p999_us: self.quantile(0.999),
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
    /// Replaced GPR models that could not be handed back (the `retired` ring was full and
    /// undrained) and were leaked instead of freed on the real-time thread.
    pub leaked_models: u64,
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
    }
}
