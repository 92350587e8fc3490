//! Contact audio (kira): a click per contact onset scaled by the impact impulse, and a
//! friction sound per sliding finger scaled by normal force × tangential speed.
//!
//! Like the renderer, audio reads snapshot types only ([`TickRecord`]s): it runs on a
//! consumer of the real-time loop (display thread, review, offline render), never on it.
//!
//! - [`events`]: successive records → per-finger onsets (impulse) and slide drive.
//! - [`synth`]: the sounds, synthesized in code, and the drive → level maps.
//! - [`ContactAudio`]: owns a kira `AudioManager<B>` generic over the backend: the sound card
//!   through cpal when live, [`offline::OfflineBackend`] for tests and `graspxr audio`. With
//!   no sound card it logs one warning and stays silent: audio never stops a session.
//! - [`offline`]: the offline backend and whole-take rendering to WAV.
//! - [`playback`]: feeding recorded records to live audio at their own pace.

pub mod contact_audio;
pub mod events;
pub mod offline;
pub mod playback;
pub mod synth;

pub use contact_audio::ContactAudio;
pub use events::{
    ContactEventExtractor, ContactEvents, ExtractorParams, FingerEvents, Onset, Slide,
};
pub use offline::{
    FingerStats, OfflineBackend, OfflineRender, OfflineSettings, render_records, write_wav,
};

#[cfg(doc)]
use crate::record::TickRecord;

/// Everything tunable about contact audio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AudioParams {
    pub extractor: ExtractorParams,
    /// Impulses below this make no click, N·s (15 g at 1.3 mm/s: a barely-felt touch).
    pub click_impulse_floor_ns: f64,
    /// Impulse of a full-scale click, N·s (15 g at 0.67 m/s: a firm tap).
    pub click_impulse_full_ns: f64,
    /// Level of a click at the floor impulse, dB.
    pub click_floor_db: f64,
    /// Slide drive `F_n · v_t` of a full-scale friction sound, W (1 N at 0.2 m/s).
    pub slide_drive_full_w: f64,
    /// Friction sound below this level is silent, dB (so 10⁻⁵ of the full drive).
    pub slide_floor_db: f64,
    /// Time constant of the friction level's smoothing, s: long enough to hide tick-to-tick
    /// force ripple (zipper noise), short enough that a slide's start and stop stay crisp.
    pub smoothing_s: f64,
}

impl Default for AudioParams {
    fn default() -> Self {
        Self {
            extractor: ExtractorParams::default(),
            click_impulse_floor_ns: 2e-5,
            click_impulse_full_ns: 1e-2,
            click_floor_db: -42.0,
            slide_drive_full_w: 0.2,
            slide_floor_db: -50.0,
            smoothing_s: 0.02,
        }
    }
}

#[derive(Debug, thiserror::Error)]
pub enum AudioError {
    #[error("audio backend: {0}")]
    Backend(String),
    #[error("sample rate {0} Hz: give a rate between 8000 and 192000 Hz")]
    SampleRate(u32),
    #[error("{path}: cannot write WAV: {source}")]
    Wav {
        path: String,
        #[source]
        source: hound::Error,
    },
    #[error("no records to render")]
    Empty,
}
