//! Procedural meshes of psi-mesh (`psi.shapes`): corresponding models to try psi without files,
//! and the shapes of psi's own tests and benchmarks.

use numpy::PyArray2;
use psi_mesh::{TriMesh, shapes};
use pyo3::prelude::*;

use crate::arrays;
use crate::errors::input;

type Vertices<'py> = Bound<'py, PyArray2<f64>>;
type Faces<'py> = Bound<'py, PyArray2<i64>>;

fn arrays_of<'py>(py: Python<'py>, mesh: &TriMesh) -> (Vertices<'py>, Faces<'py>) {
    (
        arrays::positions_array(py, mesh.positions()),
        arrays::faces_array(py, mesh.faces()),
    )
}

/// A round bar along +x from ``x = 0`` to ``x = length``: ``around`` vertices per ring,
/// ``along + 1`` rings; ``capped`` closes both ends with a fan around a centre vertex (the last
/// two vertices), making a closed surface with a volume. Returns ``(vertices, faces)``.
#[pyfunction]
#[pyo3(signature = (around, along, radius, length, capped = true))]
pub fn bar(
    py: Python<'_>,
    around: u32,
    along: u32,
    radius: f64,
    length: f64,
    capped: bool,
) -> PyResult<(Vertices<'_>, Faces<'_>)> {
    if around < 3 || along < 1 {
        return Err(input("bar: needs around >= 3 and along >= 1"));
    }
    Ok(arrays_of(
        py,
        &shapes::bar(around, along, radius, length, capped),
    ))
}

/// The vertices of a bar made by ``bar`` bent in the x-y plane so that its far end turns by
/// ``angle`` radians, the bend spread evenly along its length; cross sections stay rigid, so the
/// volume is kept.
#[pyfunction]
pub fn bend_bar<'py>(
    py: Python<'py>,
    vertices: &Bound<'py, PyAny>,
    faces: &Bound<'py, PyAny>,
    length: f64,
    angle: f64,
) -> PyResult<Vertices<'py>> {
    let positions = arrays::positions(vertices, "vertices")?;
    let faces = arrays::faces(faces, positions.len())?;
    let mesh = TriMesh::try_new(positions, faces).map_err(|e| input(e.to_string()))?;
    Ok(arrays::positions_array(
        py,
        shapes::bend_bar(&mesh, length, angle).positions(),
    ))
}

/// A torus around the z axis, ``nu`` segments around the axis and ``nv`` around the tube:
/// ``(vertices, faces)``.
#[pyfunction]
pub fn torus(
    py: Python<'_>,
    major: f64,
    minor: f64,
    nu: u32,
    nv: u32,
) -> PyResult<(Vertices<'_>, Faces<'_>)> {
    if nu < 3 || nv < 3 {
        return Err(input("torus: needs nu >= 3 and nv >= 3"));
    }
    Ok(arrays_of(py, &shapes::torus(major, minor, nu, nv)))
}

/// psi's benchmark pair ``(torus, twisted, faces)``: a torus of about ``vertices`` vertices and
/// the same torus twisted about the x axis (a non-rigid deformation with large rotations).
#[pyfunction]
pub fn twisted_torus(py: Python<'_>, vertices: usize) -> (Vertices<'_>, Vertices<'_>, Faces<'_>) {
    let (a, b) = shapes::twisted_torus(vertices);
    let (va, faces) = arrays_of(py, &a);
    (va, arrays::positions_array(py, b.positions()), faces)
}

/// A unit icosphere with ``10 · 4^subdivisions + 2`` vertices: ``(vertices, faces)``.
#[pyfunction]
pub fn icosphere(py: Python<'_>, subdivisions: u32) -> PyResult<(Vertices<'_>, Faces<'_>)> {
    if subdivisions > 10 {
        return Err(input(
            "icosphere: at most 10 subdivisions (10 million vertices)",
        ));
    }
    Ok(arrays_of(py, &shapes::icosphere(subdivisions)))
}

/// Registers the functions in `m`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(bar, m)?)?;
    m.add_function(wrap_pyfunction!(bend_bar, m)?)?;
    m.add_function(wrap_pyfunction!(torus, m)?)?;
    m.add_function(wrap_pyfunction!(twisted_torus, m)?)?;
    m.add_function(wrap_pyfunction!(icosphere, m)?)?;
    Ok(())
}
