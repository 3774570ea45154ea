//! `manifest.json`: what a run read and wrote, with content hashes.

use std::ops::Range;
use std::path::{Path, PathBuf};

use psi_config::Plan;
use psi_io::Encoded;
use serde::{Deserialize, Serialize};

use crate::load::Input;

/// The manifest of a run of the whole sequence.
pub(crate) const MANIFEST: &str = "manifest.json";

/// The manifest of a partial run of the frames numbered `frames`.
pub(crate) fn partial_manifest_name(frames: &Range<usize>) -> PathBuf {
    PathBuf::from(format!(
        "manifest.frames-{}-{}.json",
        frames.start, frames.end
    ))
}

/// The name of a run: its config's file stem.
pub(crate) fn run_name(plan: &Plan) -> String {
    plan.config_path
        .file_stem()
        .map_or_else(|| "psi".to_string(), |s| s.to_string_lossy().into_owned())
}

/// One written file.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub(crate) struct FileEntry {
    /// Path relative to the output folder, with `/` separators.
    pub(crate) path: PathBuf,
    /// Size in bytes.
    pub(crate) bytes: usize,
    /// BLAKE3 hash of the content, hex.
    pub(crate) blake3: String,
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
    /// The landmarks file of a model fitted on load (`fit = "marks.txt"`).
    #[serde(skip_serializing_if = "Option::is_none")]
    landmarks: Option<ConfigEntry>,
}

#[derive(Debug, Serialize)]
struct ConfigEntry {
    path: String,
    blake3: String,
}

/// The manifest of a run: psi's version, the config's hash, every input's hash (with a fitted
/// model's landmarks file, and a rig's take), the frames
/// and every written file with its hash. Its bytes depend only on the inputs and the selected
/// frames, never on the number of threads.
#[derive(Debug, Serialize)]
pub(crate) struct Manifest<'a> {
    psi_version: &'static str,
    config: ConfigEntry,
    inputs: Vec<InputEntry<'a>>,
    /// The take of weight curves of a rig sequence (`[sequence] curves`), as it was read.
    #[serde(skip_serializing_if = "Option::is_none")]
    curves: Option<ConfigEntry>,
    frame_count: usize,
    frames: [usize; 2],
    files: &'a [FileEntry],
}

impl<'a> Manifest<'a> {
    /// The manifest of a run of `plan` over the frames numbered `frames` that wrote `files`.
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
                    landmarks: i.fit.as_ref().map(|f| ConfigEntry {
                        path: f.landmarks.display().to_string(),
                        blake3: f.landmarks_blake3.clone(),
                    }),
                })
                .collect(),
            curves: plan.sequence.curves().map(|c| ConfigEntry {
                path: c.take.path().display().to_string(),
                blake3: c.take.blake3().to_string(),
            }),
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
