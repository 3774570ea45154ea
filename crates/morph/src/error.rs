//! Why an interpolator could not be built or a frame computed.

use psi_mesh::Mismatch;
use psi_ops::SolveError;

/// Why an interpolator could not be built or a frame computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MorphError {
    /// Fewer than one model.
    #[error("no models given")]
    NoModels,
    /// A model does not share the first model's connectivity.
    #[error("model '{model}' does not correspond to '{reference}': {mismatch}")]
    Mismatch {
        /// The offending model's index.
        index: usize,
        /// The offending model's name.
        model: String,
        /// The first model's name.
        reference: String,
        /// What differs.
        mismatch: Mismatch,
    },
    /// An index names no model.
    #[error("{what} {index} names no model (there are {count})")]
    NoSuchModel {
        /// Which role the index had ("domain", "source", …).
        what: &'static str,
        /// The index given.
        index: usize,
        /// Number of models.
        count: usize,
    },
    /// Per-vertex values or weights of the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    WrongLength {
        /// What was given.
        what: &'static str,
        /// Expected count.
        expected: usize,
        /// Given count.
        got: usize,
    },
    /// A value of a frame spec is not finite.
    #[error("{what} is not finite")]
    NonFiniteInput {
        /// What was given.
        what: &'static str,
    },
    /// A rig frame lists the base (model 0) among its targets.
    #[error(
        "a rig frame's targets are models 1 and up; the base (model 0) has no weight of its own"
    )]
    RigBase,
    /// A rig frame lists a target twice.
    #[error("rig target {index} is listed twice")]
    RepeatedTarget {
        /// The target's model index.
        index: usize,
    },
    /// The solver failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The result has a non-finite coordinate (an extreme stretch).
    #[error("the solve produced a non-finite position at vertex {vertex}")]
    NonFiniteResult {
        /// First offending vertex.
        vertex: usize,
    },
}

impl MorphError {
    /// [`MorphError::NoSuchModel`] unless `index` names one of `count` models.
    pub(crate) fn check_model(
        what: &'static str,
        index: usize,
        count: usize,
    ) -> Result<(), MorphError> {
        if index < count {
            Ok(())
        } else {
            Err(MorphError::NoSuchModel { what, index, count })
        }
    }
}
