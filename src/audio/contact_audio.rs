//! [`ContactAudio`]: contact events → kira sounds, on any kira backend.
//!
//! One looping friction sound per finger plays from the first slide on, silent (−60 dB, which
//! kira renders as exact zero) whenever the finger is not sliding; its level follows the slide
//! drive through kira volume tweens, which smooth the tick-to-tick force ripple. Each onset
//! plays a one-shot click. Fingers are spread across the stereo field, thumb left.
//!
//! kira's commands take effect at the start of the backend's next processing block, so the
//! timing resolution is one block: the live cpal path has its device buffer (~10 ms), the
//! offline renderer processes one block per record (a tick: < 1 ms).

use super::events::{ContactEventExtractor, ContactEvents};
use super::synth::{self, click_level_db, slide_level_db, slide_playback_rate};
use super::{AudioError, AudioParams};
use crate::record::TickRecord;
use crate::types::MAX_FINGERS;
use kira::backend::{Backend, DefaultBackend};
use kira::sound::static_sound::{StaticSoundData, StaticSoundHandle, StaticSoundSettings};
use kira::{AudioManager, AudioManagerSettings, Decibels, Panning, PlaybackRate, Tween};
use std::fmt::Display;
use std::sync::Arc;
use std::time::Duration;

/// Sample rate the sounds are synthesized at when the backend's is unknown (cpal): kira
/// resamples them to the device's rate.
pub const LIVE_SYNTH_RATE: u32 = 48_000;

/// Friction level changes smaller than this are not sent (each send restarts a tween).
const LEVEL_STEP_DB: f32 = 0.25;

/// The sounding part: absent in a silent instance.
struct Voices<B: Backend> {
    manager: AudioManager<B>,
    clicks: [StaticSoundData; MAX_FINGERS],
    friction: [StaticSoundData; MAX_FINGERS],
    /// Friction loops, started at each finger's first slide.
    loops: [Option<StaticSoundHandle>; MAX_FINGERS],
    /// Level last sent to each loop, dB.
    sent_db: [f32; MAX_FINGERS],
}

/// Contact and friction sounds for one hand, driven by [`TickRecord`]s.
pub struct ContactAudio<B: Backend = DefaultBackend> {
    params: AudioParams,
    extractor: ContactEventExtractor,
    voices: Option<Voices<B>>,
    clicks_played: u64,
}

impl ContactAudio<DefaultBackend> {
    /// Contact audio on the default sound card; with none (or any backend failure), one
    /// warning and a silent instance.
    pub fn live(params: AudioParams) -> Self {
        Self::new_or_silent(Default::default(), LIVE_SYNTH_RATE, params)
    }
}

impl<B: Backend> ContactAudio<B> {
    /// A silent instance: it still extracts events (for UI and tests) but makes no sound.
    pub fn silent(params: AudioParams) -> Self {
        Self {
            params,
            extractor: ContactEventExtractor::new(params.extractor),
            voices: None,
            clicks_played: 0,
        }
    }

    /// Contact audio on backend `B`, with the sounds synthesized at `synth_rate` Hz (the
    /// backend's rate when known, so kira need not resample).
    pub fn with_backend(
        settings: B::Settings,
        synth_rate: u32,
        params: AudioParams,
    ) -> Result<Self, AudioError>
    where
        B::Error: Display,
    {
        if !(8_000..=192_000).contains(&synth_rate) {
            return Err(AudioError::SampleRate(synth_rate));
        }
        let manager = AudioManager::<B>::new(AudioManagerSettings {
            capacities: Default::default(),
            main_track_builder: Default::default(),
            internal_buffer_size: 128,
            backend_settings: settings,
        })
        .map_err(|e| AudioError::Backend(e.to_string()))?;
        let data = |frames: Vec<kira::Frame>| StaticSoundData {
            sample_rate: synth_rate,
            frames: Arc::from(frames),
            settings: StaticSoundSettings::new(),
            slice: None,
        };
        let clicks = std::array::from_fn(|i| data(synth::click_frames(synth_rate, i)));
        let friction = std::array::from_fn(|i| {
            data(synth::friction_frames(synth_rate, i))
                .loop_region(..)
                .volume(Decibels::SILENCE)
        });
        Ok(Self {
            params,
            extractor: ContactEventExtractor::new(params.extractor),
            voices: Some(Voices {
                manager,
                clicks,
                friction,
                loops: std::array::from_fn(|_| None),
                sent_db: [Decibels::SILENCE.0; MAX_FINGERS],
            }),
            clicks_played: 0,
        })
    }

    /// [`ContactAudio::with_backend`], or — when the backend cannot start (no sound card) —
    /// one `log::warn!` line and a silent instance. Audio is never worth failing a session for.
    pub fn new_or_silent(settings: B::Settings, synth_rate: u32, params: AudioParams) -> Self
    where
        B::Error: Display,
    {
        match Self::with_backend(settings, synth_rate, params) {
            Ok(a) => a,
            Err(e) => {
                log::warn!("contact audio off ({e}); continuing without sound");
                Self::silent(params)
            }
        }
    }

    pub fn is_silent(&self) -> bool {
        self.voices.is_none()
    }

    pub fn params(&self) -> &AudioParams {
        &self.params
    }

    /// Clicks started so far.
    pub fn clicks_played(&self) -> u64 {
        self.clicks_played
    }

    /// Object masses in index order, for the impact impulse (see [`super::events`]).
    pub fn set_object_masses(&mut self, masses_kg: &[f64]) {
        self.extractor.set_object_masses(masses_kg);
    }

    /// The backend, for the offline renderer to pull frames; `None` when silent.
    pub fn backend_mut(&mut self) -> Option<&mut B> {
        self.voices.as_mut().map(|v| v.manager.backend_mut())
    }

    /// Feeds the next record (every tick, or snapshots at frame rate): plays clicks for
    /// onsets and retargets each finger's friction level. Returns the events it acted on.
    pub fn update(&mut self, record: &TickRecord) -> ContactEvents {
        let events = self.extractor.update(record);
        let Some(v) = self.voices.as_mut() else {
            return events;
        };
        let n = events.n;
        let tween = Tween {
            duration: Duration::from_secs_f64(self.params.smoothing_s.max(0.0)),
            ..Default::default()
        };
        for (i, ev) in events.fingers().iter().enumerate() {
            let pan = Panning(if n > 1 {
                (-0.6 + 1.2 * i as f64 / (n - 1) as f64) as f32
            } else {
                0.0
            });
            if let Some(db) = ev
                .onset
                .and_then(|o| click_level_db(&self.params, o.impulse_ns))
            {
                let click = v.clicks[i].volume(Decibels(db)).panning(pan);
                // A full sound table (128 overlapping clicks) drops this click, nothing more.
                if v.manager.play(click).is_ok() {
                    self.clicks_played += 1;
                }
            }
            let target = slide_level_db(&self.params, ev.slide.drive_w());
            let target_db = target.unwrap_or(Decibels::SILENCE.0);
            if (target_db - v.sent_db[i]).abs() < LEVEL_STEP_DB {
                continue;
            }
            if v.loops[i].is_none() {
                if target.is_none() {
                    continue;
                }
                match v.manager.play(v.friction[i].panning(pan)) {
                    Ok(h) => v.loops[i] = Some(h),
                    Err(_) => continue,
                }
            }
            if let Some(h) = v.loops[i].as_mut() {
                h.set_volume(Decibels(target_db), tween);
                if target.is_some() {
                    let rate = slide_playback_rate(ev.slide.tangential_speed_mps);
                    h.set_playback_rate(PlaybackRate(rate), tween);
                }
                v.sent_db[i] = target_db;
            }
        }
        events
    }
}
