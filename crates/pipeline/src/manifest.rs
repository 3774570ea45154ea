//! `manifest.json`: what a run read and wrote, with content hashes.

use std::ops::Range;
use std::path::{Path, PathBuf};

use psi_config::Plan;
use psi_io::Encoded;
use serde::Serialize;

use crate::load::Input;

/// One written file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub(crate) struct FileEntry {
    /// Path relative to the output folder, with `/` separators.
    pub(crate) path: PathBuf,
    /// Size in bytes.
    pub(crate) bytes: usize,
    /// BLAKE3 hash of the content, hex.
    pub blake3: String,
}

impl FileEntry {
    /// The entry of a file with this content.
    pub(crate) fn new(path: &Path, content: &Encoded) -> Self {
        Self {
            path: path.to_path_buf(),
            bytes: content.len(),
            blake3: content.blake3().to_hex().to_string(),
        }
    }
}

#[derive(Debug, Serialize)]
struct InputEntry<'a> {
    name: &'a str,
    path: String,
    blake3: &'a str,
}

#[derive(Debug, Serialize)]
struct ConfigEntry {
    path: String,
    blake3: String,
}

/// The manifest of a run: psi's version, the config's hash, every input's hash, the frames
/// and every written file with its hash. Its bytes depend only on the inputs and the selected
/// frames, never on the number of threads.
#[derive(Debug, Serialize)]
pub(crate) struct Manifest<'a> {
    psi_version: &'static str,
    config: ConfigEntry,
    inputs: Vec<InputEntry<'a>>,
    frame_count: usize,
    frames: [usize; 2],
    files: &'a [FileEntry],
}

impl<'a> Manifest<'a> {
    /// The manifest of a run of `plan` over `frames` that wrote `files`.
    pub(crate) fn new(
        plan: &Plan,
        config_text: &str,
        inputs: &'a [Input],
        frames: &Range<usize>,
        files: &'a [FileEntry],
    ) -> Self {
        Self {
            psi_version: env!("CARGO_PKG_VERSION"),
            config: ConfigEntry {
                path: plan.config_path.display().to_string(),
                blake3: blake3::hash(config_text.as_bytes()).to_hex().to_string(),
            },
            inputs: inputs
                .iter()
                .map(|i| InputEntry {
                    name: &i.name,
                    path: i.path.display().to_string(),
                    blake3: &i.hash,
                })
                .collect(),
            frame_count: plan.sequence.frames,
            frames: [frames.start, frames.end],
            files,
        }
    }

    /// Pretty JSON with a final newline.
    pub(crate) fn to_json(&self) -> Vec<u8> {
        let mut bytes = serde_json::to_vec_pretty(self).unwrap_or_default();
        bytes.push(b'\n');
        bytes
    }
}
