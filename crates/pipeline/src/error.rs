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
    /// A model could not be fitted (`fit = "landmarks"`): bad landmarks, or a fit that fails
    /// its bounds (the message names the region).
    #[error("model \"{model}\" ({}): fitting the reference model onto it failed: {message}", .target.display())]
    Fit {
        /// The model's name.
        model: String,
        /// Its file (the target of the fit).
        target: PathBuf,
        /// What went wrong.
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
    /// `psi finish` found parts missing, mismatched or corrupt (one line each, with the
    /// command that redoes them); nothing was written.
    #[error("{} in {}; nothing written:\n  {}", count(.problems.len()), .dir.display(), .problems.join("\n  "))]
    Finish {
        /// The output folder.
        dir: PathBuf,
        /// What is wrong, one line each.
        problems: Vec<String>,
    },
    /// Another psi run holds the output folder.
    #[error("{}", busy(.dir, .pids, *.same_run))]
    Busy {
        /// The output folder.
        dir: PathBuf,
        /// The holders' process ids, as the lock file records them.
        pids: Vec<u32>,
        /// Whether the holder runs the same config on the same inputs (a part of it holds the
        /// folder, and this run is not another part).
        same_run: bool,
    },
    /// The run was asked to stop (Ctrl-C, a termination signal) and stopped between frames.
    #[error(
        "interrupted after {written} frames were written; the folder has no manifest for them \
         (run again to write them all)"
    )]
    Interrupted {
        /// Frames written before it stopped.
        written: usize,
    },
    /// A worker thread failed unexpectedly.
    #[error("internal error: {0}")]
    Internal(String),
}

/// "1 problem", "3 problems".
fn count(n: usize) -> String {
    if n == 1 {
        "1 problem".into()
    } else {
        format!("{n} problems")
    }
}

/// The message of [`PipelineError::Busy`].
fn busy(dir: &std::path::Path, pids: &[u32], same_run: bool) -> String {
    let holders = match pids {
        [] => "another psi run".to_string(),
        [pid] => format!("another psi run (pid {pid})"),
        pids => {
            let pids: Vec<String> = pids.iter().map(u32::to_string).collect();
            format!("other psi runs (pids {})", pids.join(", "))
        }
    };
    let what = if same_run {
        "parts of this config (--shard, --frames) are writing there; a whole run waits until they end"
    } else {
        "two runs in one folder would mix their frames; wait for it to end or write elsewhere (--out)"
    };
    format!(
        "the output folder {} is in use by {holders}: {what}",
        dir.display()
    )
}

impl PipelineError {
    /// True for problems with the user's input or environment (bad config, bad mesh, failing
    /// command, a busy output folder, a missing or unwritable file); false for failures of psi or
    /// the machine (a worker that died, memory that ran out).
    pub fn is_user_error(&self) -> bool {
        match self {
            PipelineError::Internal(_) => false,
            PipelineError::Io(e) => !e.is_out_of_memory(),
            _ => true,
        }
    }
}
