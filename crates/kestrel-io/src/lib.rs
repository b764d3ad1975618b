//! Kestrel's edges: frame folders (PNG), `timestamps.csv`, `poses.jsonl`, pose lists and
//! `truth.jsonl`, simulator recordings ([`sim_recording`]), rig/body files from disk.
//!
//! Formats are specified in `shared/design.md`. Everything here reports problems as
//! [`IoError`] naming the file and what was expected; a corrupt frame is an error for that
//! frame only, so callers can mark the frame invalid and go on.

pub mod frames;
pub mod image_file;
pub mod jsonl;
pub mod sim_recording;

use std::path::{Path, PathBuf};

pub use frames::{FolderSource, FrameFolder, decode_png, load_png, write_png};
pub use image_file::{MAX_IMAGE_PIXELS, load_image, write_png_atomic};
pub use jsonl::{
    MarkerLine, PoseLine, PoseListEntry, TruthLine, TruthMarker, isometry_from_rows, parse_jsonl,
    read_jsonl, read_pose_list, rows, to_line,
};

/// Everything that can go wrong at Kestrel's file edges.
#[derive(Debug, thiserror::Error)]
pub enum IoError {
    /// A file or folder could not be read or written.
    #[error("{path}: {source}")]
    Fs {
        /// The path involved.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// A folder the format requires does not exist.
    #[error("{path}: missing {what}")]
    Missing {
        /// The path that should exist.
        path: PathBuf,
        /// What it should have been.
        what: String,
    },
    /// A file's content is not what the format says.
    #[error("{path}: {message}")]
    Format {
        /// The file.
        path: PathBuf,
        /// What was wrong, and what was expected.
        message: String,
    },
    /// A rig or body file is invalid.
    #[error(transparent)]
    Config(#[from] kestrel_config::ConfigError),
}

pub(crate) fn fs_err(path: &Path) -> impl FnOnce(std::io::Error) -> IoError + '_ {
    move |source| IoError::Fs {
        path: path.to_path_buf(),
        source,
    }
}

/// Reads and validates a `rig.toml`.
pub fn read_rig(path: &Path) -> Result<kestrel_types::Rig, IoError> {
    let text = std::fs::read_to_string(path).map_err(fs_err(path))?;
    Ok(kestrel_config::parse_rig(
        &text,
        &path.display().to_string(),
    )?)
}

/// Reads and validates a `body.toml`.
pub fn read_body(path: &Path) -> Result<kestrel_types::Body, IoError> {
    let text = std::fs::read_to_string(path).map_err(fs_err(path))?;
    Ok(kestrel_config::parse_body(
        &text,
        &path.display().to_string(),
    )?)
}

/// Writes `text` to `path` atomically: a temporary file beside it, then a rename, so a
/// failed run never leaves a half-written file behind.
pub fn write_atomic(path: &Path, text: &[u8]) -> Result<(), IoError> {
    let dir = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = dir.join(format!(".{name}.tmp-{}", std::process::id()));
    // Errors name the user's path, not the temporary file beside it.
    if let Err(e) = std::fs::write(&tmp, text) {
        let _ = std::fs::remove_file(&tmp);
        return Err(fs_err(path)(e));
    }
    std::fs::rename(&tmp, path).map_err(|e| {
        let _ = std::fs::remove_file(&tmp);
        fs_err(path)(e)
    })
}

#[cfg(test)]
mod tests;
