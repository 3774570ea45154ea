//! The psi pipeline: from a [`Plan`](psi_config::Plan) to files on disk.
//!
//! The stages of the design card, in order:
//!
//! ```text
//! load → correspondence check → transform extraction → multi-model blending
//!      → deformation composition → Poisson solve → export
//! ```
//!
//! The first three are per-model work and run once, in [`prepare`]; the last four are per-frame
//! work and stream through [`Prepared::run`] on worker threads. Output is byte-identical for
//! any number of threads and any split of the frames into shards.
//!
//! # One frame, file by file
//!
//! 1. `psi-config`, `lib.rs` and `plan.rs`: the TOML file becomes a validated
//!    [`Plan`](psi_config::Plan) (every name ↔ value table and every default is there; errors
//!    name file, line and key).
//! 2. `load.rs`: every input file is read once (`psi-io`), hashed, and checked against the
//!    reference model's connectivity.
//! 3. `runtime.rs`, `prepare`: the models become a [`psi_morph::Interpolator`], which extracts
//!    the per-face transforms of the pairs the sequence reads ([`psi_morph::FrameSpec::pairs`])
//!    and factors the domain's Laplacian once (`psi-ops`, `solver/`). Region memberships and
//!    their rules come from `regions.rs`.
//! 4. `schedule.rs`: for frame `i` at time `t`, the `Blender` says what the frame
//!    mixes (a key sequence, possibly local, or a weighted blend) and the composer adds the
//!    edit: a [`psi_morph::FrameSpec`].
//! 5. `runtime.rs`, `Prepared::run`: a producer sends groups of frames to the workers over a
//!    bounded channel (a panel of 8 for a key sequence, four panels for a blend or a rig); a
//!    worker hands its group's specs to the interpolator (`psi-morph`: `spec.rs` validates,
//!    `field.rs` builds each face's target gradient, `panel.rs` with `assembly.rs` (two-model
//!    frames) and `weighted.rs` (blends and rigs) assemble the right-hand sides side by side,
//!    `psi-ops` `solver/` sweeps them through the factor, `translation.rs` places the result).
//! 6. `export.rs`: on the same worker, each exporter turns the solved frame into encoded files
//!    (meshes through `psi-io`'s `MeshEncoder`, previews through `psi-render`), hashed as they
//!    are encoded. The metrics row comes first, from the frame's panel as the interpolator
//!    solved it (`Exporter::panel`, `psi-metrics`' `Metrics::panel`: every frame of the panel
//!    in one pass, with the normals the fields ask for).
//! 7. `runtime.rs`, the writer: frames arrive over a second bounded channel, are put back in
//!    frame order and written atomically.
//! 8. `sequence.rs`: after the last frame, the files of the whole sequence (contact sheet,
//!    GIF, `metrics.csv`, `report.png`, the animation files) are made from the frames as
//!    written, read back one at a time; `manifest.rs` writes the manifest last. [`finish`]
//!    (`finish.rs`) does the same for a folder that a farm's shards filled, once it has checked
//!    their parts.

#![deny(missing_docs)]

mod check;
mod cleanup;
mod error;
mod export;
mod finish;
mod fit;
mod load;
mod lock;
mod manifest;
mod regions;
mod runtime;
mod schedule;
mod sequence;

pub use check::{CheckReport, LargeTurns, MeshCheck, ModelRange, check, check_inputs};
pub use error::PipelineError;
pub use finish::{FinishReport, finish};
pub use fit::FitCheck;
pub use runtime::{Prepared, RunReport, Selection, Update, prepare};
pub use sequence::planned_files;

/// Where the pipeline reports progress and warnings (a progress bar, plain lines, or nothing).
pub trait Reporter: Sync {
    /// A warning about the input (shown once, before frames are computed).
    fn warn(&self, message: &str);
    /// `total` frames are about to be computed.
    fn begin(&self, total: usize);
    /// The frame numbered `number` (`[output] first_frame` + its index) is written.
    fn frame(&self, number: usize);
    /// Every frame is written.
    fn end(&self);
    /// True once the run should stop (Ctrl-C): the runtime stops between frames, writes no
    /// manifest, and returns [`PipelineError::Interrupted`].
    fn cancelled(&self) -> bool {
        false
    }
}

/// A [`Reporter`] that says nothing.
pub struct Silent;

impl Reporter for Silent {
    fn warn(&self, _message: &str) {}
    fn begin(&self, _total: usize) {}
    fn frame(&self, _index: usize) {}
    fn end(&self) {}
}
