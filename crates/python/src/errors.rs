//! The exceptions of the module and how psi's errors become them.
//!
//! - [`InputError`] (a `ValueError`): the input is at fault: an array of the wrong shape, a
//!   non-finite coordinate, a face index out of range, models that do not correspond, a bad
//!   config, a mesh file psi cannot read. The message is the one the command line prints.
//! - [`SolverError`] (a `RuntimeError`): the Poisson solve failed or produced a non-finite shape.
//! - `OSError`: the operating system refused to read or write a file.
//! - `RuntimeError`: an internal failure of psi, including a Rust panic, which never reaches
//!   Python as pyo3's `PanicException` (a `BaseException` that `except Exception` misses).

use std::panic::{AssertUnwindSafe, catch_unwind};

use psi_io::{ErrorKind, IoError};
use psi_morph::MorphError;
use psi_ops::SolveError;
use psi_pipeline::PipelineError;
use pyo3::PyErr;
use pyo3::exceptions::{PyOSError, PyRuntimeError};

pyo3::create_exception!(
    psi,
    InputError,
    pyo3::exceptions::PyValueError,
    "Bad input: an array of the wrong shape or with non-finite values, a face index out of range, \
models that do not share one connectivity, an invalid config, a mesh file psi cannot read. The \
message names the element and what is wrong, as the ``psi`` command line does."
);

pyo3::create_exception!(
    psi,
    SolverError,
    pyo3::exceptions::PyRuntimeError,
    "The Poisson solve failed (a non-positive pivot, conjugate gradient out of iterations) or \
produced a non-finite shape (an extreme stretch)."
);

/// An [`InputError`] with this message.
pub fn input(message: impl Into<String>) -> PyErr {
    InputError::new_err(message.into())
}

/// The exception for an interpolation error.
pub fn morph(e: MorphError) -> PyErr {
    match e {
        MorphError::Solve(SolveError::AnchorOutOfRange { .. }) => input(e.to_string()),
        MorphError::Solve(_) | MorphError::NonFiniteResult { .. } => {
            SolverError::new_err(e.to_string())
        }
        MorphError::NoModels
        | MorphError::Mismatch { .. }
        | MorphError::NoSuchModel { .. }
        | MorphError::WrongLength { .. }
        | MorphError::NonFiniteInput { .. }
        | MorphError::RigBase
        | MorphError::RepeatedTarget { .. } => input(e.to_string()),
    }
}

/// The exception for a file error: `OSError` when the system refused, else [`InputError`].
pub fn io(e: IoError) -> PyErr {
    if e.kind() == ErrorKind::Io {
        PyOSError::new_err(e.to_string())
    } else {
        input(e.to_string())
    }
}

/// The exception for a failed run or check, split as the command line splits its exit codes
/// (1: the input, 2: psi itself), with solver failures as [`SolverError`].
pub fn pipeline(e: PipelineError) -> PyErr {
    match e {
        PipelineError::Morph(e) => morph(e),
        PipelineError::Io(e) => io(e),
        PipelineError::Internal(_) => PyRuntimeError::new_err(e.to_string()),
        e => input(e.to_string()),
    }
}

/// Runs `f`, turning a panic into a `RuntimeError` that names the panic's message.
pub fn no_panic<T>(f: impl FnOnce() -> Result<T, PyErr>) -> Result<T, PyErr> {
    catch_unwind(AssertUnwindSafe(f)).unwrap_or_else(|payload| Err(panicked(payload.as_ref())))
}

/// The `RuntimeError` of a caught panic.
pub fn panicked(payload: &(dyn std::any::Any + Send)) -> PyErr {
    let message = payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "no message".into());
    PyRuntimeError::new_err(format!("internal error in psi (a Rust panic): {message}"))
}
