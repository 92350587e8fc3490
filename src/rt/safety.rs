//! Force safety at the device boundary: a haptic arm must never jerk a finger.
//!
//! Every force the loop sends passes through [`ForceLimiter`]: non-finite values become zero
//! (and are counted), magnitudes are clamped, and changes are slew-rate limited so a contact
//! that appears between two ticks ramps in over milliseconds instead of kicking. Zeroing
//! (fault, stall, shutdown) bypasses the slew limit: removing force is always safe.

use glam::DVec3;

#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SafetyLimits {
    /// Largest force per fingertip, N.
    pub max_force_n: f64,
    /// Largest change of force per fingertip, N/s.
    pub max_rate_n_per_s: f64,
    /// A tick arriving later than this after the previous one is a stall: forces go to zero
    /// and ramp back in through the slew limit.
    pub watchdog_s: f64,
}

impl Default for SafetyLimits {
    fn default() -> Self {
        Self {
            max_force_n: 10.0,
            max_rate_n_per_s: 500.0,
            watchdog_s: 0.005,
        }
    }
}

#[derive(Clone, Debug)]
pub struct ForceLimiter {
    pub limits: SafetyLimits,
    last: [DVec3; 2],
    nonfinite: u64,
    clamped: u64,
}

impl ForceLimiter {
    pub fn new(limits: SafetyLimits) -> Self {
        Self {
            limits,
            last: [DVec3::ZERO; 2],
            nonfinite: 0,
            clamped: 0,
        }
    }

    /// The forces to send this tick for the requested `forces`, `dt` after the last tick.
    pub fn limit(&mut self, forces: [DVec3; 2], dt: f64) -> [DVec3; 2] {
        let max_step = if dt.is_finite() && dt > 0.0 {
            self.limits.max_rate_n_per_s * dt
        } else {
            0.0
        };
        for (last, f) in self.last.iter_mut().zip(forces) {
            let f = if f.is_finite() {
                f
            } else {
                self.nonfinite += 1;
                DVec3::ZERO
            };
            let clamped = f.clamp_length_max(self.limits.max_force_n);
            if clamped != f {
                self.clamped += 1;
            }
            let step = (clamped - *last).clamp_length_max(max_step);
            *last += step;
        }
        self.last
    }

    /// Removes all force at once (and makes the next forces ramp in from zero).
    pub fn zero(&mut self) -> [DVec3; 2] {
        self.last = [DVec3::ZERO; 2];
        self.last
    }

    pub fn last(&self) -> [DVec3; 2] {
        self.last
    }

    pub fn nonfinite_events(&self) -> u64 {
        self.nonfinite
    }

    pub fn clamp_events(&self) -> u64 {
        self.clamped
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clamps_magnitude_rate_and_non_finite() {
        let mut l = ForceLimiter::new(SafetyLimits {
            max_force_n: 5.0,
            max_rate_n_per_s: 1000.0,
            watchdog_s: 0.005,
        });
        let dt = 1e-3;
        // A 100 N step request ramps at 1 N per tick and stops at 5 N.
        let mut f = [DVec3::ZERO; 2];
        for i in 1..=10 {
            f = l.limit([DVec3::X * 100.0, DVec3::ZERO], dt);
            assert!((f[0].length() - (i as f64).min(5.0)).abs() < 1e-12);
        }
        assert!((f[0].length() - 5.0).abs() < 1e-12);
        let f = l.limit([DVec3::NAN, DVec3::Y], dt);
        assert!(
            (f[0].length() - 4.0).abs() < 1e-12,
            "ramps down toward zero"
        );
        assert_eq!(l.nonfinite_events(), 1);
        assert_eq!(l.zero(), [DVec3::ZERO; 2]);
        let f = l.limit([DVec3::X * 3.0, DVec3::ZERO], dt);
        assert!(
            (f[0].length() - 1.0).abs() < 1e-12,
            "ramps back in after zeroing"
        );
    }
}
