//! What a reference model carries to every output besides its shape.

use crate::error::{ErrorKind, IoError};
use std::path::Path;

/// A PLY scalar type.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScalarType {
    /// `char` / `int8`.
    I8,
    /// `uchar` / `uint8`.
    U8,
    /// `short` / `int16`.
    I16,
    /// `ushort` / `uint16`.
    U16,
    /// `int` / `int32`.
    I32,
    /// `uint` / `uint32`.
    U32,
    /// `float` / `float32`.
    F32,
    /// `double` / `float64`.
    F64,
}

impl ScalarType {
    /// Size of one value in a binary file, in bytes.
    pub fn size(self) -> usize {
        match self {
            ScalarType::I8 | ScalarType::U8 => 1,
            ScalarType::I16 | ScalarType::U16 => 2,
            ScalarType::I32 | ScalarType::U32 | ScalarType::F32 => 4,
            ScalarType::F64 => 8,
        }
    }

    /// The name written in PLY headers (`uchar`, `float`, …), the one MeshLab expects.
    pub fn ply_name(self) -> &'static str {
        match self {
            ScalarType::I8 => "char",
            ScalarType::U8 => "uchar",
            ScalarType::I16 => "short",
            ScalarType::U16 => "ushort",
            ScalarType::I32 => "int",
            ScalarType::U32 => "uint",
            ScalarType::F32 => "float",
            ScalarType::F64 => "double",
        }
    }

    /// Parses a PLY type name, in either spelling (`uchar` or `uint8`).
    pub fn from_ply_name(name: &str) -> Option<Self> {
        Some(match name {
            "char" | "int8" => ScalarType::I8,
            "uchar" | "uint8" => ScalarType::U8,
            "short" | "int16" => ScalarType::I16,
            "ushort" | "uint16" => ScalarType::U16,
            "int" | "int32" => ScalarType::I32,
            "uint" | "uint32" => ScalarType::U32,
            "float" | "float32" => ScalarType::F32,
            "double" | "float64" => ScalarType::F64,
            _ => return None,
        })
    }

    /// Whether the type holds integers.
    pub fn is_integer(self) -> bool {
        !matches!(self, ScalarType::F32 | ScalarType::F64)
    }
}

/// One column of typed values: a scalar PLY property for every vertex (or every triangle).
#[derive(Debug, Clone, PartialEq)]
pub enum Column {
    /// `char` values.
    I8(Vec<i8>),
    /// `uchar` values.
    U8(Vec<u8>),
    /// `short` values.
    I16(Vec<i16>),
    /// `ushort` values.
    U16(Vec<u16>),
    /// `int` values.
    I32(Vec<i32>),
    /// `uint` values.
    U32(Vec<u32>),
    /// `float` values.
    F32(Vec<f32>),
    /// `double` values.
    F64(Vec<f64>),
}

impl Column {
    /// An empty column of type `ty` with room for `capacity` values.
    pub fn with_capacity(ty: ScalarType, capacity: usize) -> Self {
        match ty {
            ScalarType::I8 => Column::I8(Vec::with_capacity(capacity)),
            ScalarType::U8 => Column::U8(Vec::with_capacity(capacity)),
            ScalarType::I16 => Column::I16(Vec::with_capacity(capacity)),
            ScalarType::U16 => Column::U16(Vec::with_capacity(capacity)),
            ScalarType::I32 => Column::I32(Vec::with_capacity(capacity)),
            ScalarType::U32 => Column::U32(Vec::with_capacity(capacity)),
            ScalarType::F32 => Column::F32(Vec::with_capacity(capacity)),
            ScalarType::F64 => Column::F64(Vec::with_capacity(capacity)),
        }
    }

    /// The type of the values.
    pub fn scalar_type(&self) -> ScalarType {
        match self {
            Column::I8(_) => ScalarType::I8,
            Column::U8(_) => ScalarType::U8,
            Column::I16(_) => ScalarType::I16,
            Column::U16(_) => ScalarType::U16,
            Column::I32(_) => ScalarType::I32,
            Column::U32(_) => ScalarType::U32,
            Column::F32(_) => ScalarType::F32,
            Column::F64(_) => ScalarType::F64,
        }
    }

    /// Number of values.
    pub fn len(&self) -> usize {
        match self {
            Column::I8(v) => v.len(),
            Column::U8(v) => v.len(),
            Column::I16(v) => v.len(),
            Column::U16(v) => v.len(),
            Column::I32(v) => v.len(),
            Column::U32(v) => v.len(),
            Column::F32(v) => v.len(),
            Column::F64(v) => v.len(),
        }
    }

    /// Whether the column holds no value.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Value `i` converted to `f64` (exact for every type); `None` past the end.
    pub fn get_f64(&self, i: usize) -> Option<f64> {
        Some(match self {
            Column::I8(v) => f64::from(*v.get(i)?),
            Column::U8(v) => f64::from(*v.get(i)?),
            Column::I16(v) => f64::from(*v.get(i)?),
            Column::U16(v) => f64::from(*v.get(i)?),
            Column::I32(v) => f64::from(*v.get(i)?),
            Column::U32(v) => f64::from(*v.get(i)?),
            Column::F32(v) => f64::from(*v.get(i)?),
            Column::F64(v) => *v.get(i)?,
        })
    }

    /// The column with every value repeated as `counts` says (value `i` `counts[i]` times).
    pub(crate) fn repeat_each(&self, counts: &[u32]) -> Column {
        fn rep<T: Copy>(v: &[T], counts: &[u32]) -> Vec<T> {
            let mut out = Vec::with_capacity(counts.iter().map(|&c| c as usize).sum());
            for (&x, &c) in v.iter().zip(counts) {
                out.extend(std::iter::repeat_n(x, c as usize));
            }
            out
        }
        match self {
            Column::I8(v) => Column::I8(rep(v, counts)),
            Column::U8(v) => Column::U8(rep(v, counts)),
            Column::I16(v) => Column::I16(rep(v, counts)),
            Column::U16(v) => Column::U16(rep(v, counts)),
            Column::I32(v) => Column::I32(rep(v, counts)),
            Column::U32(v) => Column::U32(rep(v, counts)),
            Column::F32(v) => Column::F32(rep(v, counts)),
            Column::F64(v) => Column::F64(rep(v, counts)),
        }
    }
}

/// A named scalar PLY property: one typed value per vertex (or per triangle).
#[derive(Debug, Clone, PartialEq)]
pub struct Property {
    /// The property name as in the header (`red`, `s`, `quality`, …).
    pub name: String,
    /// The values, in vertex (or triangle) order.
    pub values: Column,
}

/// An OBJ grouping statement (`o`, `g`, `s`, `usemtl`, `mtllib`), kept with its position.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ObjStatement {
    /// Index of the first triangle the statement applies to (the number of triangles before
    /// it in the file); the triangle count when it follows the last face.
    pub before_face: usize,
    /// The statement as written, keyword included, without comment and surrounding spaces
    /// (`usemtl M_Face`).
    pub text: String,
}

/// OBJ texture coordinates: the `vt` table and, per triangle, which entries its corners use.
#[derive(Debug, Clone, PartialEq)]
pub struct TexCoords {
    /// Components per entry (1 to 3: `u`, `u v` or `u v w`); entries with fewer components
    /// were padded with zeros.
    pub dim: usize,
    /// The `vt` entries, flattened: entry `i` is `values[i * dim .. (i + 1) * dim]`.
    pub values: Vec<f64>,
    /// Per triangle, the `vt` index of each corner; `None` for a face written without.
    pub corners: Vec<Option<[u32; 3]>>,
}

impl TexCoords {
    /// Number of `vt` entries.
    pub fn len(&self) -> usize {
        self.values.len().checked_div(self.dim).unwrap_or(0)
    }

    /// Whether the table is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// Which OBJ normal (`vn`) each triangle corner uses: the reference's normal layout (shared
/// or split normals, hard edges). Outputs keep the layout and recompute the values: each `vn`
/// entry becomes the area-weighted mean of the normals of the triangles whose corners use it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NormalCorners {
    /// Number of `vn` entries in the reference.
    pub count: usize,
    /// Per triangle, the `vn` index of each corner; `None` for a face written without.
    pub corners: Vec<Option<[u32; 3]>>,
}

/// Everything besides positions and faces that a reference model carries to every output.
///
/// Outputs are written with [`write_ply`](crate::write_ply) or [`write_obj`](crate::write_obj)
/// from new positions, the reference's faces and these attributes. Values are carried
/// unchanged; normals are not carried but recomputed from the new positions (written when
/// [`Attributes::has_normals`] says the reference had them).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Attributes {
    /// PLY scalar vertex properties other than `x y z` and `nx ny nz`, in header order
    /// (colours `red green blue alpha`, UVs `s t` / `u v` / `texture_u texture_v`, `quality`,
    /// …). Each column has one value per vertex.
    pub vertex_properties: Vec<Property>,
    /// PLY scalar face properties, one value per *triangle* (a fan-triangulated polygon
    /// gives its value to each of its triangles).
    pub face_properties: Vec<Property>,
    /// Whether the reference had normals (PLY `nx ny nz`; OBJ faces with `vn` corners).
    /// Outputs then get normals recomputed from their own positions.
    pub has_normals: bool,
    /// OBJ per-corner normal indices (values are recomputed, the layout is kept).
    pub normal_corners: Option<NormalCorners>,
    /// OBJ `vt` entries and per-corner indices.
    pub texcoords: Option<TexCoords>,
    /// OBJ per-vertex colours (`v x y z r g b`), when every vertex had them.
    pub vertex_colors: Option<Vec<[f64; 3]>>,
    /// OBJ `o`, `g`, `s`, `usemtl` and `mtllib` statements, in file order.
    pub obj_statements: Vec<ObjStatement>,
    /// Header comments (PLY `comment` and `obj_info` lines, OBJ and OFF `#` lines before the
    /// first data line), without the keyword or `#`. Licence notices travel with the data.
    pub comments: Vec<String>,
}

/// PLY names of per-vertex texture coordinates, in order of preference.
const UV_NAMES: [(&str, &str); 4] = [
    ("s", "t"),
    ("u", "v"),
    ("texture_u", "texture_v"),
    ("texture_s", "texture_t"),
];

impl Attributes {
    /// The vertex property called `name`.
    pub fn vertex_property(&self, name: &str) -> Option<&Property> {
        self.vertex_properties.iter().find(|p| p.name == name)
    }

    /// Per-vertex texture coordinates from PLY properties (`s t`, `u v`, `texture_u
    /// texture_v` or `texture_s texture_t`).
    pub fn vertex_uvs(&self) -> Option<Vec<[f64; 2]>> {
        UV_NAMES.iter().find_map(|(a, b)| {
            let u = &self.vertex_property(a)?.values;
            let v = &self.vertex_property(b)?.values;
            (0..u.len().min(v.len()))
                .map(|i| Some([u.get_f64(i)?, v.get_f64(i)?]))
                .collect()
        })
    }

    /// Per-vertex RGBA8 colours: PLY `red green blue [alpha]` (uchar, or float in 0..1) or OBJ
    /// `v x y z r g b` (0..1).
    pub fn vertex_colors_rgba8(&self) -> Option<Vec<[u8; 4]>> {
        fn to_u8(column: &Column, i: usize) -> Option<u8> {
            let x = column.get_f64(i)?;
            let x = if column.scalar_type().is_integer() {
                x
            } else {
                x * 255.0
            };
            Some(x.round().clamp(0.0, 255.0) as u8)
        }
        if let Some(colors) = &self.vertex_colors {
            return Some(
                colors
                    .iter()
                    .map(|c| {
                        let f = |x: f64| (x * 255.0).round().clamp(0.0, 255.0) as u8;
                        [f(c[0]), f(c[1]), f(c[2]), 255]
                    })
                    .collect(),
            );
        }
        let r = &self.vertex_property("red")?.values;
        let g = &self.vertex_property("green")?.values;
        let b = &self.vertex_property("blue")?.values;
        let a = self.vertex_property("alpha").map(|p| &p.values);
        (0..r.len())
            .map(|i| {
                let alpha = match a {
                    Some(a) => to_u8(a, i)?,
                    None => 255,
                };
                Some([to_u8(r, i)?, to_u8(g, i)?, to_u8(b, i)?, alpha])
            })
            .collect()
    }

    /// Checks that the attributes fit a mesh of `vertex_count` vertices and `face_count`
    /// triangles (writers call this before writing anything).
    pub(crate) fn check_fits(
        &self,
        path: &Path,
        vertex_count: usize,
        face_count: usize,
    ) -> Result<(), IoError> {
        let mismatch = |what: String| Err(IoError::new(path, ErrorKind::Mismatch, what));
        let reserved = |name: &str, face: bool| {
            if face {
                matches!(name, "vertex_indices" | "vertex_index")
            } else {
                matches!(name, "x" | "y" | "z")
                    || (self.has_normals && matches!(name, "nx" | "ny" | "nz"))
            }
        };
        for (face, props) in [
            (false, &self.vertex_properties),
            (true, &self.face_properties),
        ] {
            for (i, p) in props.iter().enumerate() {
                if p.name.is_empty()
                    || p.name.bytes().any(|b| b.is_ascii_whitespace())
                    || reserved(&p.name, face)
                    || props.iter().take(i).any(|q| q.name == p.name)
                {
                    return mismatch(format!(
                        "property name \"{}\" is empty, has white space, repeats or is reserved",
                        p.name
                    ));
                }
            }
        }
        for p in &self.vertex_properties {
            if p.values.len() != vertex_count {
                return mismatch(format!(
                    "vertex property '{}' has {} values for {vertex_count} vertices",
                    p.name,
                    p.values.len()
                ));
            }
        }
        for p in &self.face_properties {
            if p.values.len() != face_count {
                return mismatch(format!(
                    "face property '{}' has {} values for {face_count} triangles",
                    p.name,
                    p.values.len()
                ));
            }
        }
        if let Some(colors) = &self.vertex_colors
            && colors.len() != vertex_count
        {
            return mismatch(format!(
                "{} vertex colours for {vertex_count} vertices",
                colors.len()
            ));
        }
        if let Some(tc) = &self.texcoords {
            if !(1..=3).contains(&tc.dim) || tc.values.len() % tc.dim != 0 {
                return mismatch(format!(
                    "texture coordinates of dimension {} with {} values",
                    tc.dim,
                    tc.values.len()
                ));
            }
            if tc.corners.len() != face_count {
                return mismatch(format!(
                    "texture corners for {} triangles, mesh has {face_count}",
                    tc.corners.len()
                ));
            }
            let n = tc.len();
            if let Some(bad) = tc
                .corners
                .iter()
                .flatten()
                .flatten()
                .find(|&&i| i as usize >= n)
            {
                return mismatch(format!(
                    "texture corner index {bad} out of range ({n} entries)"
                ));
            }
        }
        if let Some(nc) = &self.normal_corners {
            if nc.corners.len() != face_count {
                return mismatch(format!(
                    "normal corners for {} triangles, mesh has {face_count}",
                    nc.corners.len()
                ));
            }
            let n = nc.count;
            if let Some(bad) = nc
                .corners
                .iter()
                .flatten()
                .flatten()
                .find(|&&i| i as usize >= n)
            {
                return mismatch(format!(
                    "normal corner index {bad} out of range ({n} entries)"
                ));
            }
        }
        if let Some(s) = self
            .obj_statements
            .iter()
            .find(|s| s.before_face > face_count)
        {
            return mismatch(format!(
                "statement '{}' placed before triangle {} of {face_count}",
                s.text, s.before_face
            ));
        }
        Ok(())
    }
}
