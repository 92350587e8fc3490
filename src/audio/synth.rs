//! The two contact sounds, synthesized in code (no asset files), and the maps from physical
//! drive to playback level.
//!
//! - Click: a struck fingertip on a hard surface is a short broadband transient (the nail and
//!   pad) followed by a few milliseconds of ringing. Modelled as a 1 ms noise burst plus a
//!   damped sinusoid (τ = 3 ms), 30 ms long, each finger at its own pitch so simultaneous
//!   onsets stay distinguishable.
//! - Friction: rubbing is band-limited noise whose level follows the dissipated power.
//!   Modelled as white noise through a band-pass biquad (one centre frequency per finger),
//!   one second long and crossfaded end-to-start so it loops without a seam.
//!
//! Noise comes from a seeded xorshift generator, so every render of a take is bit-identical.

use super::AudioParams;
use kira::Frame;

/// Click length, s: 10 time constants of the ringing (−87 dB).
pub const CLICK_S: f64 = 0.03;
/// Length of the friction loop, s.
pub const FRICTION_LOOP_S: f64 = 1.0;
/// RMS of the friction loop at 0 dB (leaves headroom for several fingers and clicks).
pub const FRICTION_RMS: f32 = 0.2;
/// Peak of a click at 0 dB.
pub const CLICK_PEAK: f32 = 0.9;

/// Ringing frequency of finger `i`'s click, Hz (thumb lowest).
pub fn click_hz(finger: usize) -> f64 {
    1800.0 + 350.0 * finger as f64
}

/// Centre frequency of finger `i`'s friction band, Hz.
pub fn friction_hz(finger: usize) -> f64 {
    900.0 + 300.0 * finger as f64
}

/// xorshift64*: deterministic noise without a dependency.
struct Noise(u64);

impl Noise {
    fn new(seed: u64) -> Self {
        Self(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1)
    }
    /// Uniform in [−1, 1).
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        let u = self.0.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11;
        u as f64 / (1u64 << 52) as f64 - 1.0
    }
}

/// RBJ band-pass biquad (constant 0 dB peak gain), direct form I.
struct BandPass {
    b0: f64,
    b2: f64,
    a1: f64,
    a2: f64,
    x: [f64; 2],
    y: [f64; 2],
}

impl BandPass {
    fn new(sample_rate: f64, centre_hz: f64, q: f64) -> Self {
        let w0 = std::f64::consts::TAU * centre_hz.min(0.45 * sample_rate) / sample_rate;
        let alpha = w0.sin() / (2.0 * q);
        let a0 = 1.0 + alpha;
        Self {
            b0: alpha / a0,
            b2: -alpha / a0,
            a1: -2.0 * w0.cos() / a0,
            a2: (1.0 - alpha) / a0,
            x: [0.0; 2],
            y: [0.0; 2],
        }
    }
    fn process(&mut self, x: f64) -> f64 {
        let y = self.b0 * x + self.b2 * self.x[1] - self.a1 * self.y[0] - self.a2 * self.y[1];
        self.x = [x, self.x[0]];
        self.y = [y, self.y[0]];
        y
    }
}

fn mono(samples: impl Iterator<Item = f32>) -> Vec<Frame> {
    samples.map(|s| Frame::new(s, s)).collect()
}

/// Finger `finger`'s click at `sample_rate`, peak [`CLICK_PEAK`].
pub fn click_frames(sample_rate: u32, finger: usize) -> Vec<Frame> {
    let sr = f64::from(sample_rate);
    let len = (CLICK_S * sr).round() as usize;
    let mut noise = Noise::new(0xC11C + finger as u64);
    let mut bright = BandPass::new(sr, 5000.0, 0.5);
    let w = std::f64::consts::TAU * click_hz(finger) / sr;
    let raw: Vec<f64> = (0..len)
        .map(|k| {
            let t = k as f64 / sr;
            let burst = bright.process(noise.next()) * (-t / 0.001).exp();
            // A 0.2 ms rise keeps the very first sample from being a full-scale step.
            let rise = (t / 0.0002).min(1.0);
            rise * (0.6 * (w * k as f64).sin() * (-t / 0.003).exp() + 0.8 * burst)
        })
        .collect();
    let peak = raw.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-12);
    mono(raw.iter().map(|x| (x / peak) as f32 * CLICK_PEAK))
}

/// Finger `finger`'s friction loop at `sample_rate`, RMS [`FRICTION_RMS`], seamless when
/// looped.
pub fn friction_frames(sample_rate: u32, finger: usize) -> Vec<Frame> {
    let sr = f64::from(sample_rate);
    let len = (FRICTION_LOOP_S * sr).round() as usize;
    let fade = (0.02 * sr).round() as usize;
    let mut noise = Noise::new(0xF71C + finger as u64);
    let mut bp = BandPass::new(sr, friction_hz(finger), 0.8);
    // Let the filter settle, then take len + fade samples.
    for _ in 0..(0.05 * sr) as usize {
        bp.process(noise.next());
    }
    let raw: Vec<f64> = (0..len + fade).map(|_| bp.process(noise.next())).collect();
    // Crossfade the tail into the head (equal power: the two halves are uncorrelated noise).
    let mut out: Vec<f64> = raw[..len].to_vec();
    for k in 0..fade {
        let a = (k as f64 + 0.5) / fade as f64 * std::f64::consts::FRAC_PI_2;
        out[k] = out[k] * a.sin() + raw[len + k] * a.cos();
    }
    let rms = (out.iter().map(|x| x * x).sum::<f64>() / len as f64)
        .sqrt()
        .max(1e-12);
    let gain = f64::from(FRICTION_RMS) / rms;
    mono(out.iter().map(|x| (x * gain) as f32))
}

/// Playback level of a click for impact impulse `impulse_ns`, dB; `None` below the floor.
///
/// Logarithmic in the impulse: `click_impulse_floor_ns` maps to `click_floor_db`,
/// `click_impulse_full_ns` to 0 dB, louder impulses clamp at 0 dB. With the defaults this is
/// about 15 dB per decade of impulse (amplitude ∝ J^0.78): slightly compressed against the
/// physical 20 dB per decade so that gentle touches remain audible next to firm taps.
pub fn click_level_db(params: &AudioParams, impulse_ns: f64) -> Option<f32> {
    let (lo, hi) = (params.click_impulse_floor_ns, params.click_impulse_full_ns);
    if !(impulse_ns.is_finite() && impulse_ns >= lo && hi > lo) {
        return None;
    }
    let x = ((impulse_ns / lo).ln() / (hi / lo).ln()).min(1.0);
    Some((params.click_floor_db * (1.0 - x)) as f32)
}

/// Playback level of the friction loop for slide drive `drive_w` (`F_n · v_t`), dB; `None`
/// (silent) below the floor.
///
/// The sound's power is proportional to the drive (radiated power a fixed fraction of the
/// friction power), i.e. 10 dB per decade, with `slide_drive_full_w` at 0 dB and clamped
/// above it.
pub fn slide_level_db(params: &AudioParams, drive_w: f64) -> Option<f32> {
    if !(drive_w.is_finite() && drive_w > 0.0 && params.slide_drive_full_w > 0.0) {
        return None;
    }
    let db = (10.0 * (drive_w / params.slide_drive_full_w).log10()).min(0.0);
    (db >= params.slide_floor_db).then_some(db as f32)
}

/// Playback rate of the friction loop at tangential speed `v_mps`: faster rubbing sounds
/// brighter (its spectrum scales with speed). 1.0 at rest, 1.6 at 0.3 m/s and above.
pub fn slide_playback_rate(v_mps: f64) -> f64 {
    (1.0 + 2.0 * v_mps.max(0.0)).min(1.6)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn click_is_short_and_normalised() {
        let f = click_frames(48_000, 1);
        assert_eq!(f.len(), 1440);
        let peak = f.iter().fold(0.0f32, |m, x| m.max(x.left.abs()));
        assert!((peak - CLICK_PEAK).abs() < 1e-6);
        // The last millisecond has rung out.
        let tail = f[f.len() - 48..]
            .iter()
            .fold(0.0f32, |m, x| m.max(x.left.abs()));
        assert!(tail < 1e-3 * CLICK_PEAK, "tail {tail}");
    }

    #[test]
    fn friction_loop_has_its_rms_and_no_seam() {
        let f = friction_frames(48_000, 0);
        let rms = (f.iter().map(|x| x.left * x.left).sum::<f32>() / f.len() as f32).sqrt();
        assert!((rms - FRICTION_RMS).abs() < 1e-3, "rms {rms}");
        // The jump across the loop point is no larger than a typical sample-to-sample step.
        let steps: Vec<f32> = f
            .windows(2)
            .map(|w| (w[1].left - w[0].left).abs())
            .collect();
        let mean_step = steps.iter().sum::<f32>() / steps.len() as f32;
        let seam = (f[0].left - f[f.len() - 1].left).abs();
        assert!(
            seam < 4.0 * mean_step,
            "seam {seam} vs mean step {mean_step}"
        );
    }

    #[test]
    fn levels_are_monotonic_and_clamped() {
        let p = AudioParams::default();
        assert_eq!(click_level_db(&p, p.click_impulse_floor_ns * 0.5), None);
        let a = click_level_db(&p, 1e-4).unwrap();
        let b = click_level_db(&p, 1e-3).unwrap();
        assert!(a < b && b < 0.0);
        assert_eq!(click_level_db(&p, 1.0), Some(0.0));
        let s1 = slide_level_db(&p, 0.01).unwrap();
        let s2 = slide_level_db(&p, 0.1).unwrap();
        assert!((s2 - s1 - 10.0).abs() < 1e-4);
        assert_eq!(slide_level_db(&p, 0.0), None);
        assert_eq!(slide_level_db(&p, 100.0), Some(0.0));
    }
}
