//! Takes: crash-safe recording of the real-time loop's [`TickRecord`]s, reading them back,
//! and exporting them (CSV for analysis, GLB for review in any glTF viewer).
//!
//! A take file is append-only: a versioned header, then self-checking chunks of about one
//! second of frames each, each `fsync`ed as it is written. A crash, a kill or a full disk
//! therefore costs at most the chunk being assembled, and a reader recovers every complete
//! chunk before the damage (see `docs/formats/take.md` for the byte layout).
//!
//! The real-time thread never touches the file: it pushes records into an SPSC ring and the
//! [`Recorder`] thread drains the ring into a [`TakeWriter`].
//!
//! Retargeting (§6.1) is being written separately and will live beside these modules.

pub mod animation;
mod codec;
pub mod export_csv;
pub mod export_gltf;
pub mod format;
pub mod recorder;
pub mod samples_file;

pub use export_csv::{DEFAULT_CSV_RATE_HZ, csv_columns, export_csv};
pub use export_gltf::{ObjectTrack, export_glb};
pub use format::{FORMAT_VERSION, MAGIC, Take, TakeOptions, TakeReader, TakeWriter};
pub use recorder::{
    Recorder, RecorderEvent, RecorderStats, SessionRecorder, TakeFlusher, TakeOpener,
};

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

#[cfg(doc)]
use crate::record::TickRecord;

/// Everything about a take that is constant over it: what was recorded and how to read it.
/// Stored once, as JSON, so it can grow fields without a binary format change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TakeHeader {
    /// Scene name (the scene file's stem).
    pub scene: String,
    /// Hand model name (a morphology name such as `"human"`, or an imported rig's name).
    pub hand: String,
    /// Number of animated fingers n.
    pub fingers: usize,
    /// Nominal tick rate of the loop, Hz. Also the default chunk size (one second).
    pub rate_hz: f64,
    /// Objects in index order: `TickRecord::objects[i]` is the pose of `objects[i]`.
    pub objects: Vec<TakeObject>,
    /// Wall-clock creation time, seconds since the Unix epoch.
    pub created_unix_s: f64,
    /// `CARGO_PKG_VERSION` of the graspxr that wrote the take.
    pub graspxr_version: String,
    /// Free text (participant, condition, ...).
    #[serde(default)]
    pub notes: String,
}

/// One object of the scene, as the take refers to it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TakeObject {
    pub name: String,
    pub mass_kg: f64,
    /// Static scenery (table, fixture) rather than a dynamic body.
    pub fixed: bool,
    /// Mesh file that replaced the scene's shape for this object (a retargeted take, §6.1),
    /// absolute; export, replay and further retargeting rebuild the object from it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mesh: Option<std::path::PathBuf>,
}

impl TakeHeader {
    /// A header stamped with this build's version and the current wall-clock time.
    pub fn new(scene: &str, hand: &str, fingers: usize, rate_hz: f64) -> Self {
        let created_unix_s = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs_f64())
            .unwrap_or(0.0);
        Self {
            scene: scene.to_owned(),
            hand: hand.to_owned(),
            fingers,
            rate_hz,
            objects: Vec::new(),
            created_unix_s,
            graspxr_version: env!("CARGO_PKG_VERSION").to_owned(),
            notes: String::new(),
        }
    }
}

/// Why a take could not be written, read or exported. Every message is one line that names
/// the file and says what to do about it.
#[derive(Debug, thiserror::Error)]
pub enum TakeError {
    #[error("{path}: {source} (check the path exists and is readable)")]
    Read {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: cannot write: {source} (check free disk space and permissions)")]
    Write {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: already exists; takes are never overwritten, choose a new name or delete it")]
    Exists { path: PathBuf },
    #[error("{path}: not a graspxr take ({reason}); pass a .take file written by graspxr")]
    NotATake { path: PathBuf, reason: String },
    #[error(
        "{path}: take format version {found} is newer than this graspxr reads (up to {supported}); upgrade graspxr"
    )]
    NewerVersion {
        path: PathBuf,
        found: u32,
        supported: u32,
    },
    #[error("{path}: take header is corrupt ({reason}); no frames can be recovered without it")]
    CorruptHeader { path: PathBuf, reason: String },
    #[error("{path}: {reason}")]
    InvalidInput { path: PathBuf, reason: String },
    #[error("recorder thread for {path} panicked; the take holds every chunk written before it")]
    RecorderPanicked { path: PathBuf },
    /// The live session's recorder thread is gone: it ended after a failure it reported
    /// then (a write error on its take), or it panicked.
    #[error(
        "the session's recorder thread has stopped (its error was reported when it happened); restart the session to record again"
    )]
    RecorderStopped,
}
