//! The Python module `psi`: Poisson Shape Interpolation for Blender, Houdini, Maya and
//! notebooks.
//!
//! A thin layer over the library crates, compiled into the extension `psi._psi` (one abi3
//! wheel for CPython 3.9 and newer, built by maturin; `pip install ./crates/python`):
//!
//! - `mesh.rs`: `read_mesh`, `write_mesh` and `Mesh`, over psi-io.
//! - `interpolator.rs`: `Interpolator`, over psi-morph's interpolator, which keeps its
//!   factorization between calls; frames are solved without the GIL on worker threads.
//! - `run.rs`: `run` and `check`, over psi-config and psi-pipeline (what `psi run` and
//!   `psi check` do), returning dictionaries.
//! - `shapes.rs`: psi-mesh's procedural meshes (`psi.shapes`).
//! - `arrays.rs`: NumPy arrays in and out; `errors.rs`: `InputError`, `SolverError`, and no
//!   Rust panic ever reaching Python.
//!
//! The Python package around it (`python/psi`) re-exports these names and carries the type
//! stubs; the tests (`tests/`) run against the installed wheel with pytest.

mod arrays;
mod errors;
mod interpolator;
mod mesh;
mod run;
mod shapes;

use pyo3::prelude::*;

/// Raises a Rust panic, for the tests of the guard that turns panics into ``RuntimeError``.
#[pyfunction]
fn _panic_for_tests(message: &str) -> PyResult<()> {
    errors::no_panic(|| panic!("{message}"))
}

/// The compiled part of the `psi` package.
#[pymodule]
fn _psi(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add("InputError", py.get_type::<errors::InputError>())?;
    m.add("SolverError", py.get_type::<errors::SolverError>())?;
    m.add_class::<mesh::Mesh>()?;
    m.add_class::<interpolator::Interpolator>()?;
    m.add_function(wrap_pyfunction!(mesh::read_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(mesh::write_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(run::run, m)?)?;
    m.add_function(wrap_pyfunction!(run::check, m)?)?;
    m.add_function(wrap_pyfunction!(_panic_for_tests, m)?)?;
    shapes::register(m)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
