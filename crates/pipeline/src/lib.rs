//! The psi pipeline: from a [`Plan`](psi_config::Plan) to files on disk.
//!
//! The stages of the design card, in order:
//!
//! ```text
//! load → correspondence check → transform extraction → multi-model blending
//!      → deformation composition → Poisson solve → export
//! ```
//!
//! The first three are per-model work and run once, in [`prepare`]: every input is read
//! ([`load`]), hashed and checked against the reference; the interpolator extracts the per-face
//! transforms of the pairs the sequence uses and factors the domain's Laplacian. The last four
//! are per-frame work and stream through [`Prepared::run`]: a [`schedule::Blender`] decides what
//! each frame mixes (a key sequence, possibly local, or a weighted blend), a
//! [`schedule::Composer`] adds the edit, the interpolator solves, and the
//! [`export::Exporter`]s encode files. The runtime ([`runtime`]) owns the threads and the
//! bounded channels; components never see them. Output is byte-identical for any number of
//! threads and any split of the frames into shards.

#![deny(missing_docs)]

mod check;
mod error;
mod export;
mod load;
mod manifest;
mod regions;
mod runtime;
mod schedule;

pub use check::{CheckReport, LargeTurns, MeshCheck, ModelRange, check};
pub use error::PipelineError;
pub use runtime::{Prepared, RunReport, Selection, Update, prepare};

/// Where the pipeline reports progress and warnings (a progress bar, plain lines, or nothing).
pub trait Reporter: Sync {
    /// A warning about the input (shown once, before frames are computed).
    fn warn(&self, message: &str);
    /// `total` frames are about to be computed.
    fn begin(&self, total: usize);
    /// Frame `index` is written.
    fn frame(&self, index: usize);
    /// Every frame is written.
    fn end(&self);
}

/// A [`Reporter`] that says nothing.
pub struct Silent;

impl Reporter for Silent {
    fn warn(&self, _message: &str) {}
    fn begin(&self, _total: usize) {}
    fn frame(&self, _index: usize) {}
    fn end(&self) {}
}
