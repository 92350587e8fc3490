//! Import of glTF skins with WebXR/OpenXR hand-joint names (stub, filled below).

/// Why a rig could not be built from a file: one line naming the file and what is wrong.
#[derive(Debug, thiserror::Error)]
pub enum HandError {
    #[error("{path}: cannot read: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
    #[error("{path}: not a valid glTF/GLB: {msg}")]
    Parse { path: String, msg: String },
    #[error("{path}: {what}")]
    Invalid { path: String, what: String },
}
