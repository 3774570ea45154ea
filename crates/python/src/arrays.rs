//! NumPy arrays in and out.
//!
//! Inputs are any array-like (NumPy arrays, lists, tuples, anything `numpy.asarray` takes). A
//! float64 NumPy array is read where it lies, C-contiguous or strided; any other input is
//! first converted by NumPy. Every reader checks the shape and names the argument in its
//! [`InputError`](crate::errors::InputError). Outputs are new, C-contiguous NumPy arrays.

use numpy::ndarray::Array2;
use numpy::{
    AllowTypeChange, PyArray2, PyArrayDescrMethods, PyArrayLikeDyn, PyUntypedArray,
    PyUntypedArrayMethods,
};
use psi_mesh::DVec3;
use pyo3::prelude::*;

use crate::errors::input;

/// `(5, 4)`, `(7,)`: a shape as Python prints it.
fn shape_text(shape: &[usize]) -> String {
    match shape {
        [one] => format!("({one},)"),
        _ => {
            let dims: Vec<String> = shape.iter().map(usize::to_string).collect();
            format!("({})", dims.join(", "))
        }
    }
}

/// `obj` as float64 values with their shape (converted by NumPy unless it is float64 already).
fn floats<'py>(
    obj: &Bound<'py, PyAny>,
    what: &str,
) -> PyResult<PyArrayLikeDyn<'py, f64, AllowTypeChange>> {
    obj.extract::<PyArrayLikeDyn<'py, f64, AllowTypeChange>>()
        .map_err(|e| input(format!("{what}: not an array of numbers ({e})")))
}

/// The values of a float64 array, in place when it is C-contiguous (`as_slice` also accepts
/// Fortran order, whose memory order is not C order).
fn c_order<'a>(array: &'a PyArrayLikeDyn<'_, f64, AllowTypeChange>) -> Option<&'a [f64]> {
    if array.is_c_contiguous() {
        array.as_slice().ok()
    } else {
        None
    }
}

/// The values of a float64 array in C order.
fn flat(array: &PyArrayLikeDyn<'_, f64, AllowTypeChange>) -> Vec<f64> {
    match c_order(array) {
        Some(values) => values.to_vec(),
        None => array.as_array().iter().copied().collect(),
    }
}

/// An `(n, 3)` array of positions.
pub fn positions(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<DVec3>> {
    let array = floats(obj, what)?;
    let shape = array.shape();
    if shape.len() != 2 || shape[1] != 3 {
        return Err(input(format!(
            "{what}: expected an array of shape (n, 3), got shape {}",
            shape_text(shape)
        )));
    }
    let to_positions = |values: &[f64]| -> Vec<DVec3> {
        values
            .chunks_exact(3)
            .map(|p| DVec3::new(p[0], p[1], p[2]))
            .collect()
    };
    Ok(match c_order(&array) {
        Some(values) => to_positions(values),
        None => to_positions(&flat(&array)),
    })
}

/// A one-dimensional array of `len` values.
pub fn vector(obj: &Bound<'_, PyAny>, what: &str, len: usize) -> PyResult<Vec<f64>> {
    let array = floats(obj, what)?;
    if array.shape() != [len] {
        return Err(input(format!(
            "{what}: expected an array of shape ({len},), got shape {}",
            shape_text(array.shape())
        )));
    }
    Ok(flat(&array))
}

/// A two-dimensional array with `columns` columns, as its rows.
pub fn rows(obj: &Bound<'_, PyAny>, what: &str, columns: usize) -> PyResult<Vec<Vec<f64>>> {
    let array = floats(obj, what)?;
    let shape = array.shape();
    if shape.len() != 2 || shape[1] != columns {
        return Err(input(format!(
            "{what}: expected an array of shape (k, {columns}), got shape {}",
            shape_text(shape)
        )));
    }
    Ok(flat(&array)
        .chunks_exact(columns.max(1))
        .map(<[f64]>::to_vec)
        .collect())
}

/// A one-dimensional array of any length.
pub fn sequence(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<f64>> {
    let array = floats(obj, what)?;
    match array.shape() {
        [_] => Ok(flat(&array)),
        shape => Err(input(format!(
            "{what}: expected a one-dimensional array, got shape {}",
            shape_text(shape)
        ))),
    }
}

/// Integer values of any shape, with the shape; floats are refused rather than truncated.
fn integers(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<(Vec<usize>, Vec<i128>)> {
    let not_integers = |e: PyErr| input(format!("{what}: not an array of integers ({e})"));
    let array = numpy::get_array_module(obj.py())?
        .call_method1("asarray", (obj,))
        .map_err(not_integers)?;
    let array = array
        .cast::<PyUntypedArray>()
        .map_err(|e| not_integers(e.into()))?;
    let shape = array.shape().to_vec();
    let dtype = array.dtype();
    let values: Vec<i128> = match dtype.kind() {
        _ if array.len() == 0 => Vec::new(),
        // 64-bit unsigned values above i64::MAX would wrap in a cast to int64.
        b'u' if dtype.itemsize() == 8 => {
            let values = array
                .extract::<PyArrayLikeDyn<'_, u64, AllowTypeChange>>()
                .map_err(not_integers)?;
            values.as_array().iter().map(|&v| i128::from(v)).collect()
        }
        b'i' | b'u' => {
            let values = array
                .extract::<PyArrayLikeDyn<'_, i64, AllowTypeChange>>()
                .map_err(not_integers)?;
            values.as_array().iter().map(|&v| i128::from(v)).collect()
        }
        _ => {
            return Err(input(format!(
                "{what}: expected integer vertex indices, got dtype {}",
                dtype.str()?
            )));
        }
    };
    Ok((shape, values))
}

/// An `(m, 3)` array of integer vertex indices below `vertex_count`; an index that is
/// negative or past the vertices is reported with its face.
pub fn faces(obj: &Bound<'_, PyAny>, vertex_count: usize) -> PyResult<Vec<[u32; 3]>> {
    let (shape, indices) = integers(obj, "faces")?;
    if shape.len() != 2 || shape[1] != 3 {
        return Err(input(format!(
            "faces: expected an array of shape (m, 3), got shape {}",
            shape_text(&shape)
        )));
    }
    let mut faces = Vec::with_capacity(shape[0]);
    for (face, tri) in indices.chunks_exact(3).enumerate() {
        if let Some(&index) = tri.iter().find(|&&v| v < 0 || v >= vertex_count as i128) {
            return Err(input(format!(
                "face {face} refers to vertex {index}, but there are only {vertex_count} vertices"
            )));
        }
        faces.push([tri[0] as u32, tri[1] as u32, tri[2] as u32]);
    }
    Ok(faces)
}

/// A one-dimensional array of vertex ids (non-negative 32-bit integers; the library checks
/// them against the vertex count).
pub fn vertex_ids(obj: &Bound<'_, PyAny>, what: &str) -> PyResult<Vec<u32>> {
    let (shape, values) = integers(obj, what)?;
    if shape.len() != 1 {
        return Err(input(format!(
            "{what}: expected a one-dimensional array of vertex ids, got shape {}",
            shape_text(&shape)
        )));
    }
    values
        .iter()
        .map(|&v| u32::try_from(v).map_err(|_| input(format!("{what}: {v} is not a vertex id"))))
        .collect()
}

/// Positions as a new `(n, 3)` float64 array.
pub fn positions_array<'py>(py: Python<'py>, positions: &[DVec3]) -> Bound<'py, PyArray2<f64>> {
    let values: Vec<f64> = positions.iter().flat_map(|p| p.to_array()).collect();
    let array =
        Array2::from_shape_vec((positions.len(), 3), values).expect("three values per position");
    PyArray2::from_owned_array(py, array)
}

/// Faces as a new `(m, 3)` int64 array.
pub fn faces_array<'py>(py: Python<'py>, faces: &[[u32; 3]]) -> Bound<'py, PyArray2<i64>> {
    let values: Vec<i64> = faces.iter().flatten().map(|&v| i64::from(v)).collect();
    let array = Array2::from_shape_vec((faces.len(), 3), values).expect("three values per face");
    PyArray2::from_owned_array(py, array)
}

/// A new, uninitialised C-contiguous float64 array of this shape (`numpy.empty`), for results
/// written once in full.
pub fn empty<'py, D: numpy::ndarray::Dimension>(
    py: Python<'py>,
    shape: Vec<usize>,
) -> PyResult<Bound<'py, numpy::PyArray<f64, D>>> {
    let shape = pyo3::types::PyTuple::new(py, shape)?;
    let array = numpy::get_array_module(py)?.call_method1("empty", (shape,))?;
    Ok(array.cast_into::<numpy::PyArray<f64, D>>()?)
}
