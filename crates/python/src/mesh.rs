//! `psi.read_mesh`, `psi.write_mesh` and the `psi.Mesh` they share.

use std::path::PathBuf;

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{PyArray1, PyArray2, PyArray3, PyArrayDescrMethods, PyUntypedArray};
use psi_io::{Attributes, Column, LoadedMesh, PlyOptions, Property};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays;
use crate::errors::{input, io, no_panic};

/// A triangle mesh read from a file: its positions and faces as NumPy arrays, what else the
/// file carried (UVs, colours, PLY properties, OBJ groups) and what the reader noted.
///
/// Vertex order is the file's, exactly: vertex ``i`` of one model is vertex ``i`` of the
/// others. Polygons are fan-triangulated (corners ``a b c d`` give ``a b c`` and ``a c d``).
/// Pass a mesh to ``Interpolator`` as a model, or to ``write_mesh(..., like=mesh)`` to carry
/// its UVs, colours, properties and groups to a new shape.
#[pyclass(frozen, module = "psi", name = "Mesh")]
pub struct Mesh {
    /// The file, as given.
    path: PathBuf,
    /// What the reader produced (its positions are those of `vertices` when read).
    pub loaded: LoadedMesh,
    vertices: Py<PyArray2<f64>>,
    faces: Py<PyArray2<i64>>,
}

impl Mesh {
    /// The name used in messages: the file as given.
    pub fn name(&self) -> String {
        self.path.display().to_string()
    }

    /// The vertex array (which the user may have changed in place since reading).
    pub fn vertices<'py>(&self, py: Python<'py>) -> &Bound<'py, PyArray2<f64>> {
        self.vertices.bind(py)
    }

    /// The face array (which the user may have changed in place since reading).
    pub fn faces<'py>(&self, py: Python<'py>) -> &Bound<'py, PyArray2<i64>> {
        self.faces.bind(py)
    }
}

#[pymethods]
impl Mesh {
    /// Vertex positions, ``(n, 3)`` float64, in file order.
    #[getter(vertices)]
    fn get_vertices(&self, py: Python<'_>) -> Py<PyArray2<f64>> {
        self.vertices.clone_ref(py)
    }

    /// Triangles, ``(m, 3)`` int64 vertex indices, counter-clockwise seen from outside.
    #[getter(faces)]
    fn get_faces(&self, py: Python<'_>) -> Py<PyArray2<i64>> {
        self.faces.clone_ref(py)
    }

    /// Per-vertex texture coordinates, ``(n, 2)`` float64, when the file stores them per
    /// vertex (PLY ``s t``, ``u v``, ``texture_u texture_v``); else ``None``. OBJ ``vt``
    /// coordinates belong to face corners: see ``corner_uvs``.
    #[getter]
    fn uvs<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<f64>>> {
        let uvs = self.loaded.attributes.vertex_uvs()?;
        let values: Vec<f64> = uvs.iter().flatten().copied().collect();
        Array2::from_shape_vec((uvs.len(), 2), values)
            .ok()
            .map(|a| PyArray2::from_owned_array(py, a))
    }

    /// Texture coordinates of every triangle corner, ``(m, 3, 2)`` float64 (what Blender's UV
    /// layers and Houdini's vertex ``uv`` hold): OBJ ``vt`` entries, or per-vertex PLY UVs
    /// spread to the corners; NaN for corners the file gave none; ``None`` without UVs.
    #[getter]
    fn corner_uvs<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray3<f64>>> {
        let faces = self.loaded.mesh.faces();
        let mut values = Vec::with_capacity(faces.len() * 6);
        match (
            &self.loaded.attributes.texcoords,
            self.loaded.attributes.vertex_uvs(),
        ) {
            (Some(tc), _) => {
                for corners in &tc.corners {
                    for c in 0..3 {
                        let uv = corners.map_or([f64::NAN; 2], |k| {
                            let entry = &tc.values[k[c] as usize * tc.dim..][..tc.dim];
                            [entry[0], entry.get(1).copied().unwrap_or(0.0)]
                        });
                        values.extend(uv);
                    }
                }
            }
            (None, Some(uvs)) => {
                for tri in faces {
                    for &v in tri {
                        values.extend(uvs[v as usize]);
                    }
                }
            }
            (None, None) => return None,
        }
        Array3::from_shape_vec((faces.len(), 3, 2), values)
            .ok()
            .map(|a| PyArray3::from_owned_array(py, a))
    }

    /// Per-vertex colours, ``(n, 4)`` uint8 RGBA (PLY ``red green blue [alpha]``, OBJ
    /// ``v x y z r g b``), or ``None``.
    #[getter]
    fn colors<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyArray2<u8>>> {
        let colors = self.loaded.attributes.vertex_colors_rgba8()?;
        let values: Vec<u8> = colors.iter().flatten().copied().collect();
        Array2::from_shape_vec((colors.len(), 4), values)
            .ok()
            .map(|a| PyArray2::from_owned_array(py, a))
    }

    /// The PLY vertex properties other than positions and normals (``quality``, colours,
    /// UVs, …), by name, each a one-dimensional array of the file's type.
    #[getter]
    fn properties<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let dict = PyDict::new(py);
        for p in &self.loaded.attributes.vertex_properties {
            dict.set_item(&p.name, column_array(py, &p.values))?;
        }
        Ok(dict)
    }

    /// What the reader noted: triangulated polygons, skipped elements, ignored values.
    #[getter]
    fn notes(&self) -> Vec<String> {
        self.loaded.notes.clone()
    }

    /// The format read: ``"ply-ascii"``, ``"ply-binary-le"``, ``"ply-binary-be"``, ``"obj"``
    /// or ``"off"``.
    #[getter]
    fn format(&self) -> &'static str {
        match self.loaded.format {
            psi_io::Format::PlyAscii => "ply-ascii",
            psi_io::Format::PlyBinaryLittleEndian => "ply-binary-le",
            psi_io::Format::PlyBinaryBigEndian => "ply-binary-be",
            psi_io::Format::Obj => "obj",
            psi_io::Format::Off => "off",
        }
    }

    /// The file the mesh was read from.
    #[getter]
    fn path(&self) -> PathBuf {
        self.path.clone()
    }

    fn __repr__(&self) -> String {
        format!(
            "<psi.Mesh {:?}: {} vertices, {} faces>",
            self.name(),
            self.loaded.mesh.vertex_count(),
            self.loaded.mesh.face_count()
        )
    }
}

/// A typed property column as a NumPy array of its own type.
fn column_array<'py>(py: Python<'py>, column: &Column) -> Bound<'py, PyAny> {
    fn array<'py, T: numpy::Element + Clone>(py: Python<'py>, v: &[T]) -> Bound<'py, PyAny> {
        PyArray1::from_owned_array(py, Array1::from(v.to_vec())).into_any()
    }
    match column {
        Column::I8(v) => array(py, v),
        Column::U8(v) => array(py, v),
        Column::I16(v) => array(py, v),
        Column::U16(v) => array(py, v),
        Column::I32(v) => array(py, v),
        Column::U32(v) => array(py, v),
        Column::F32(v) => array(py, v),
        Column::F64(v) => array(py, v),
    }
}

/// Reads a PLY, OBJ or OFF mesh.
///
/// The format comes from the extension (``.ply``, ``.obj``, ``.off``), or from the content
/// when the extension is unknown. Raises ``InputError`` naming the file, the line or element
/// and what is wrong when the file is malformed, and ``OSError`` when it cannot be read.
#[pyfunction]
pub fn read_mesh(py: Python<'_>, path: PathBuf) -> PyResult<Mesh> {
    let loaded = py.detach(|| no_panic(|| psi_io::read_mesh(&path).map_err(io)))?;
    let vertices = arrays::positions_array(py, loaded.mesh.positions()).unbind();
    let faces = arrays::faces_array(py, loaded.mesh.faces()).unbind();
    Ok(Mesh {
        path,
        loaded,
        vertices,
        faces,
    })
}

/// Writes a mesh in the format its extension names (``.ply``, ``.obj`` or ``.off``).
///
/// ``vertices`` ``(n, 3)`` and ``faces`` ``(m, 3)`` give the shape. ``like`` is a mesh read with
/// ``read_mesh`` whose UVs, colours, PLY properties, OBJ groups and normal layout the file
/// carries (normals are recomputed from ``vertices``); it must have the same vertex and face
/// counts. ``uvs`` ``(n, 2)`` and ``colors`` ``(n, 3)`` or ``(n, 4)`` (uint8, or floats in
/// 0…1) replace those of ``like``. PLY is binary little-endian with float positions unless
/// ``ascii`` or ``double``. The file is written to a temporary name and renamed into place, so
/// no reader ever sees half a file.
#[pyfunction]
#[pyo3(signature = (path, vertices, faces, *, like = None, uvs = None, colors = None, ascii = false, double = false))]
#[allow(clippy::too_many_arguments)]
pub fn write_mesh(
    py: Python<'_>,
    path: PathBuf,
    vertices: &Bound<'_, PyAny>,
    faces: &Bound<'_, PyAny>,
    like: Option<PyRef<'_, Mesh>>,
    uvs: Option<&Bound<'_, PyAny>>,
    colors: Option<&Bound<'_, PyAny>>,
    ascii: bool,
    double: bool,
) -> PyResult<()> {
    let positions = arrays::positions(vertices, "vertices")?;
    let n = positions.len();
    let faces = arrays::faces(faces, n)?;
    let mut attributes = like.map_or_else(Attributes::default, |m| m.loaded.attributes.clone());
    if let Some(uvs) = uvs {
        set_uvs(&mut attributes, &arrays::rows(uvs, "uvs", 2)?, n)?;
    }
    if let Some(colors) = colors {
        set_colors(&mut attributes, colors, n)?;
    }
    let options = PlyOptions { ascii, double };
    py.detach(|| {
        no_panic(|| psi_io::write_mesh(&path, &positions, &faces, &attributes, options).map_err(io))
    })
}

/// Replaces the UVs of `attributes` by per-vertex `s t` properties.
fn set_uvs(attributes: &mut Attributes, uvs: &[Vec<f64>], n: usize) -> PyResult<()> {
    if uvs.len() != n {
        return Err(input(format!(
            "uvs: expected {n} rows (one per vertex), got {}",
            uvs.len()
        )));
    }
    const UV_NAMES: [&str; 8] = [
        "s",
        "t",
        "u",
        "v",
        "texture_u",
        "texture_v",
        "texture_s",
        "texture_t",
    ];
    attributes
        .vertex_properties
        .retain(|p| !UV_NAMES.contains(&p.name.as_str()));
    attributes.texcoords = None;
    for (name, c) in [("s", 0), ("t", 1)] {
        attributes.vertex_properties.push(Property {
            name: name.into(),
            values: Column::F32(uvs.iter().map(|uv| uv[c] as f32).collect()),
        });
    }
    Ok(())
}

/// Replaces the colours of `attributes`: PLY `red green blue [alpha]` and OBJ vertex colours.
fn set_colors(attributes: &mut Attributes, colors: &Bound<'_, PyAny>, n: usize) -> PyResult<()> {
    let array = numpy::get_array_module(colors.py())?.call_method1("asarray", (colors,))?;
    let integer = array
        .cast::<PyUntypedArray>()
        .map(|a| numpy::PyUntypedArrayMethods::dtype(a).kind())
        .is_ok_and(|k| k == b'u' || k == b'i');
    let columns = match array.getattr("shape")?.extract::<Vec<usize>>()?.as_slice() {
        [_, 4] => 4,
        _ => 3,
    };
    let rows = arrays::rows(&array, "colors", columns)?;
    if rows.len() != n {
        return Err(input(format!(
            "colors: expected {n} rows (one per vertex), got {}",
            rows.len()
        )));
    }
    let unit = |x: f64| if integer { x / 255.0 } else { x };
    if let Some((v, _)) = rows
        .iter()
        .enumerate()
        .find(|(_, c)| c.iter().any(|&x| !(0.0..=1.0).contains(&unit(x))))
    {
        return Err(input(format!(
            "colors: vertex {v} has {:?}, outside 0…255 for integers or 0…1 for floats",
            rows[v]
        )));
    }
    const NAMES: [&str; 4] = ["red", "green", "blue", "alpha"];
    attributes
        .vertex_properties
        .retain(|p| !NAMES.contains(&p.name.as_str()));
    for (c, name) in NAMES.iter().enumerate().take(columns) {
        attributes.vertex_properties.push(Property {
            name: (*name).into(),
            values: Column::U8(
                rows.iter()
                    .map(|row| (unit(row[c]) * 255.0).round() as u8)
                    .collect(),
            ),
        });
    }
    attributes.vertex_colors = Some(
        rows.iter()
            .map(|row| [unit(row[0]), unit(row[1]), unit(row[2])])
            .collect(),
    );
    Ok(())
}
