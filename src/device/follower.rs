//! A critically damped second-order follower: turns a target that moves in steps (a frame-rate
//! stream read by a kHz loop, a list of waypoints) into motion that is continuous in position
//! and velocity. Why second order: a first-order lag is continuous in position but its
//! velocity jumps with every target step, and the proxies' damping (eq 10's B term) turns a
//! velocity jump into a force jump; critical damping settles fastest without overshoot, so
//! the followed fingertip never passes through the target into an object.

/// `N` independent channels following their goals with time constant `tau_s`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Follower<const N: usize> {
    /// Followed values.
    pub x: [f64; N],
    /// Their rates, units per second.
    pub v: [f64; N],
    tau_s: f64,
}

impl<const N: usize> Follower<N> {
    /// Longest `dt` integrated in one call; a stalled caller must not spin through seconds of
    /// substeps (and after a stall the follower simply resumes from where it was).
    pub const MAX_DT_S: f64 = 0.1;

    /// At rest at `x`. A non-positive or non-finite `tau_s` becomes 10 ms.
    pub fn new(x: [f64; N], tau_s: f64) -> Self {
        Self {
            x,
            v: [0.0; N],
            tau_s: if tau_s.is_finite() && tau_s > 0.0 {
                tau_s
            } else {
                0.01
            },
        }
    }

    pub fn time_constant_s(&self) -> f64 {
        self.tau_s
    }

    /// Jumps to `x` at rest (first sample, reset).
    pub fn snap(&mut self, x: [f64; N]) {
        self.x = x;
        self.v = [0.0; N];
    }

    /// Stops where it is (held pose: nothing keeps moving while the target is unknown).
    pub fn halt(&mut self) {
        self.v = [0.0; N];
    }

    /// Advances `dt` seconds toward `goal` (non-finite goal channels hold). Semi-implicit Euler
    /// of `x'' = w²(goal − x) − 2w x'` in substeps of at most τ/4, stable for any `dt`.
    pub fn step(&mut self, goal: [f64; N], dt: f64) {
        if !(dt.is_finite() && dt > 0.0) {
            return;
        }
        let w = 1.0 / self.tau_s;
        let h_max = 0.25 * self.tau_s;
        let mut left = dt.min(Self::MAX_DT_S);
        while left > 0.0 {
            let h = left.min(h_max);
            for ((x, v), g) in self.x.iter_mut().zip(&mut self.v).zip(goal) {
                if g.is_finite() {
                    let a = w * w * (g - *x) - 2.0 * w * *v;
                    *v += a * h;
                    *x += *v * h;
                }
            }
            left -= h;
        }
    }

    /// Largest |goal − x| over the channels.
    pub fn distance_to(&self, goal: &[f64; N]) -> f64 {
        self.x
            .iter()
            .zip(goal)
            .map(|(x, g)| (g - x).abs())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_step_is_followed_without_overshoot_or_velocity_jump() {
        let mut f = Follower::new([0.0], 0.01);
        let dt = 1e-3;
        let mut prev_v = 0.0f64;
        let mut max_dv = 0.0f64;
        for _ in 0..200 {
            f.step([1.0], dt);
            assert!(f.x[0] <= 1.0 + 1e-9, "overshoot {}", f.x[0]);
            max_dv = max_dv.max((f.v[0] - prev_v).abs());
            prev_v = f.v[0];
        }
        assert!((f.x[0] - 1.0).abs() < 1e-4, "{}", f.x[0]);
        // The velocity rises over several steps instead of jumping to 1/τ at once.
        assert!(max_dv < 0.3 / 0.01, "{max_dv}");
    }
}
