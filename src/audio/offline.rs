//! Offline rendering: a kira backend that produces frames only when asked, and whole-take
//! rendering to WAV.
//!
//! kira's own `MockBackend` renders into a buffer it keeps to itself; [`OfflineBackend`] keeps
//! the [`Renderer`] and hands the frames to the caller, so tests can measure them and
//! `graspxr audio` can write them. Rendering is driven by record time, not a clock: before
//! record k is fed to [`ContactAudio`], the output is rendered up to the sample of record k's
//! time, so what record k triggers starts at that sample (within one block).

use super::synth::slide_level_db;
use super::{AudioError, AudioParams, ContactAudio};
use crate::record::TickRecord;
use kira::backend::{Backend, Renderer};
use std::convert::Infallible;
use std::path::Path;

/// Settings of the [`OfflineBackend`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct OfflineSettings {
    pub sample_rate: u32,
}

impl Default for OfflineSettings {
    fn default() -> Self {
        Self {
            sample_rate: 48_000,
        }
    }
}

/// A kira backend with no device: [`OfflineBackend::render`] pulls frames on demand.
pub struct OfflineBackend {
    sample_rate: u32,
    renderer: Option<Renderer>,
}

impl OfflineBackend {
    pub fn sample_rate(&self) -> u32 {
        self.sample_rate
    }

    /// Renders `out.len() / 2` stereo frames (interleaved L, R) as one processing block:
    /// commands sent since the last call take effect at its first frame.
    pub fn render(&mut self, out: &mut [f32]) {
        match self.renderer.as_mut() {
            Some(r) => {
                r.on_start_processing();
                r.process(out, 2);
            }
            None => out.fill(0.0),
        }
    }
}

impl Backend for OfflineBackend {
    type Settings = OfflineSettings;
    type Error = Infallible;

    fn setup(
        settings: OfflineSettings,
        _internal_buffer_size: usize,
    ) -> Result<(Self, u32), Infallible> {
        Ok((
            Self {
                sample_rate: settings.sample_rate,
                renderer: None,
            },
            settings.sample_rate,
        ))
    }

    fn start(&mut self, renderer: Renderer) -> Result<(), Infallible> {
        self.renderer = Some(renderer);
        Ok(())
    }
}

/// A rendered take: interleaved stereo samples.
#[derive(Clone, Debug)]
pub struct OfflineRender {
    pub sample_rate: u32,
    /// Interleaved L, R.
    pub samples: Vec<f32>,
    /// Seconds of the take's time at sample 0.
    pub start_time_s: f64,
    pub clicks: u64,
    /// What each finger did over the take (index = finger).
    pub fingers: Vec<FingerStats>,
}

/// One finger's contact events over a rendered take.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FingerStats {
    pub onsets: u32,
    /// Largest impact impulse estimate, N·s.
    pub max_impulse_ns: f64,
    /// Time with an audible slide drive (above the friction floor), s.
    pub sliding_s: f64,
    /// Largest slide drive `F_n · v_t`, W.
    pub peak_drive_w: f64,
}

impl OfflineRender {
    pub fn frames(&self) -> usize {
        self.samples.len() / 2
    }

    pub fn duration_s(&self) -> f64 {
        self.frames() as f64 / f64::from(self.sample_rate)
    }

    /// The sample index of take time `t_s`.
    pub fn frame_at(&self, t_s: f64) -> usize {
        ((t_s - self.start_time_s) * f64::from(self.sample_rate))
            .round()
            .max(0.0) as usize
    }

    /// Mean power (L² + R²)/2 over take times [t0, t1).
    pub fn mean_power(&self, t0_s: f64, t1_s: f64) -> f64 {
        let (a, b) = (
            self.frame_at(t0_s).min(self.frames()),
            self.frame_at(t1_s).min(self.frames()),
        );
        if b <= a {
            return 0.0;
        }
        let sum: f64 = self.samples[2 * a..2 * b]
            .iter()
            .map(|&s| f64::from(s) * f64::from(s))
            .sum();
        sum / (2 * (b - a)) as f64
    }

    /// RMS over take times [t0, t1).
    pub fn rms(&self, t0_s: f64, t1_s: f64) -> f64 {
        self.mean_power(t0_s, t1_s).sqrt()
    }
}

/// Renders the contact audio of `records` (in time order) at `sample_rate`, plus `tail_s`
/// after the last record so the last click and friction fade ring out. `masses_kg` are the
/// objects' masses in index order (fixed scenery: 0).
pub fn render_records(
    records: &[TickRecord],
    masses_kg: &[f64],
    sample_rate: u32,
    tail_s: f64,
    params: AudioParams,
) -> Result<OfflineRender, AudioError> {
    let first = records.first().ok_or(AudioError::Empty)?;
    let mut audio = ContactAudio::<OfflineBackend>::with_backend(
        OfflineSettings { sample_rate },
        sample_rate,
        params,
    )?;
    audio.set_object_masses(masses_kg);
    let t0 = first.time_s;
    let rate = f64::from(sample_rate);
    let last = records.last().map_or(t0, |r| r.time_s);
    let total = (((last - t0) + tail_s.max(0.0)) * rate).round() as usize + 1;
    let mut samples = vec![0.0f32; 2 * total];
    let mut done = 0usize;
    let mut render_to = |audio: &mut ContactAudio<OfflineBackend>, frame: usize| {
        let frame = frame.min(total);
        if frame > done {
            if let Some(b) = audio.backend_mut() {
                b.render(&mut samples[2 * done..2 * frame]);
            }
            done = frame;
        }
    };
    let mut fingers = vec![FingerStats::default(); crate::types::MAX_FINGERS];
    let mut n = 0;
    let mut last_t = t0;
    for r in records {
        let at = ((r.time_s - t0) * rate).round().max(0.0) as usize;
        render_to(&mut audio, at);
        let events = audio.update(r);
        n = n.max(events.n);
        let dt = (r.time_s - last_t).max(0.0);
        last_t = r.time_s;
        for (s, ev) in fingers.iter_mut().zip(events.fingers()) {
            if let Some(o) = ev.onset {
                s.onsets += 1;
                s.max_impulse_ns = s.max_impulse_ns.max(o.impulse_ns);
            }
            let drive = ev.slide.drive_w();
            s.peak_drive_w = s.peak_drive_w.max(drive);
            if slide_level_db(&params, drive).is_some() {
                s.sliding_s += dt;
            }
        }
    }
    fingers.truncate(n);
    render_to(&mut audio, total);
    Ok(OfflineRender {
        sample_rate,
        samples,
        start_time_s: t0,
        clicks: audio.clicks_played(),
        fingers,
    })
}

/// Writes interleaved stereo `samples` as 16-bit PCM WAV.
pub fn write_wav(path: &Path, samples: &[f32], sample_rate: u32) -> Result<(), AudioError> {
    let err = |source| AudioError::Wav {
        path: path.display().to_string(),
        source,
    };
    let spec = hound::WavSpec {
        channels: 2,
        sample_rate,
        bits_per_sample: 16,
        sample_format: hound::SampleFormat::Int,
    };
    let mut w = hound::WavWriter::create(path, spec).map_err(err)?;
    for &s in samples {
        let v = (s.clamp(-1.0, 1.0) * f32::from(i16::MAX)).round() as i16;
        w.write_sample(v).map_err(err)?;
    }
    w.finalize().map_err(err)
}
