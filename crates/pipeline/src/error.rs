//! What can stop a run.

use std::path::PathBuf;

use psi_config::ConfigErrors;
use psi_io::IoError;
use psi_mesh::Mismatch;
use psi_morph::MorphError;

/// Why a run or a check failed.
///
/// [`PipelineError::is_user_error`] separates problems with the user's input (exit code 1) from
/// failures of psi or the machine (exit code 2).
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// The configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigErrors),
    /// A file could not be read or written.
    #[error(transparent)]
    Io(#[from] IoError),
    /// Two models do not share one connectivity.
    #[error("{} does not correspond to the reference model {}: {mismatch}", .other.display(), .reference.display())]
    Mismatch {
        /// The reference model's file.
        reference: PathBuf,
        /// The other model's file.
        other: PathBuf,
        /// What differs.
        mismatch: Mismatch,
    },
    /// A region's selection is invalid.
    #[error("region \"{region}\": {message}")]
    Region {
        /// The region's name.
        region: String,
        /// What is wrong (with the file and line where there is one).
        message: String,
    },
    /// The interpolation failed.
    #[error(transparent)]
    Morph(#[from] MorphError),
    /// A preview could not be rendered.
    #[error("rendering a preview failed: {0}")]
    Render(#[from] psi_render::RenderError),
    /// The `command` exporter's program failed.
    #[error("the command for frame {frame} ({program}) {status}")]
    Command {
        /// The frame whose file was passed.
        frame: usize,
        /// The program run.
        program: String,
        /// What happened ("exited with status 3", "could not start: …").
        status: String,
    },
    /// A rig's take could not be read (it changed after it was checked).
    #[error(transparent)]
    Curves(#[from] psi_curves::CurveError),
    /// The frame selection (`--frames`, `--shard`) does not fit the sequence.
    #[error("{0}")]
    Selection(String),
    /// A worker thread failed unexpectedly.
    #[error("internal error: {0}")]
    Internal(String),
}

impl PipelineError {
    /// True for problems with the user's input or environment (bad config, bad mesh, failing
    /// command); false for internal failures.
    pub fn is_user_error(&self) -> bool {
        !matches!(self, PipelineError::Internal(_))
    }
}
