//! Every file format of psi.
//!
//! One crate owns the formats, so that nothing else in psi depends on a PLY, EXR or image
//! library. Meshes come from Blender, MeshLab, Maya and scanning tools; psi reads what they
//! write and writes what they open.
//!
//! # Reading meshes
//!
//! [`read_mesh`] reads PLY, OBJ and OFF, choosing by extension (`.ply`, `.obj`, `.off`, any
//! case) and by content when the extension is unknown. A strong magic wins over the extension:
//! a PLY file named `.obj` is read as PLY (with a note), while a `.ply` file that does not start
//! with `ply` is an [`ErrorKind::UnknownFormat`] error. [`read_mesh_from_bytes`] is the same
//! entry point on bytes in memory (the fuzz targets use it). The result is a [`LoadedMesh`]:
//!
//! - `mesh`: a [`TriMesh`], with the **vertex order of the file, exactly**: no welding, no
//!   reordering, no dropping of unreferenced vertices (vertex `i` is the correspondence
//!   between models).
//! - `attributes`: the [`Attributes`] that outputs inherit (see below).
//! - `format`: which [`Format`] was read.
//! - `notes`: what a user should know, e.g. `1234 polygons fan-triangulated into 2468
//!   triangles`, `element 'edge' (12 items) skipped`.
//!
//! **Polygons** with more than three corners are fan-triangulated, the same way in every
//! model and every format: corners `(a, b, c, d, …)` give `(a, b, c), (a, c, d), …` (the split
//! used to make `ict-facekit/derived-head-tri`). The note says how many.
//!
//! **PLY**: ascii, binary little- and big-endian; any scalar type for `x y z`; face lists
//! named `vertex_indices` or `vertex_index` with any integer count and index type; other
//! elements (edges, materials) are skipped with a note, `tristrips` is refused (it would lose
//! faces). Every other *scalar* vertex property is kept as a typed [`Column`]; scalar face
//! properties too (one value per triangle). `nx ny nz` are not kept: normals are recomputed.
//! **OBJ**: `v` (also `v x y z r g b`), `vt`, `vn`, `f` with `v`, `v/vt`, `v//vn` and
//! `v/vt/vn` corners and negative (relative) indices, comments, CRLF, `o`/`g`/`s`/`usemtl`/
//! `mtllib`; other statements (`l`, `p`, curves) are skipped with a note. **OFF**: `OFF`,
//! `COFF`, `NOFF`, `STOFF` (values after `x y z` and after a face's indices are skipped with a
//! note), comments; binary OFF and `4OFF`/`nOFF` are refused.
//!
//! # Writing meshes
//!
//! Writers take a *new shape* (positions of another frame), the reference's faces and the
//! reference's [`Attributes`]: [`write_ply`] (binary little-endian by default, ascii on
//! request, `float` positions by default, `double` on request; faces always as `property list
//! uchar int vertex_indices`, which MeshLab requires), [`write_obj`] (the reference's UVs and
//! groups, `v/vt/vn` corners), [`write_off`] and [`write_mesh`] (by extension). Carried values
//! go out unchanged; normals are recomputed from the new positions (written when the reference
//! had normals): per vertex with [`psi_mesh::vertex_normals`] for PLY, per `vn` entry of the
//! reference's layout for OBJ ([`NormalCorners`], so hard edges stay hard). A binary PLY that is
//! read and written again is identical bit for bit; an ascii one reads back to the same values
//! (numbers are written with the shortest digits that read back exactly).
//!
//! Every file psi writes goes through [`write_atomic`] (or [`AtomicFile`], for files written
//! piece by piece over a run): a temporary file in the destination folder, renamed into place
//! once complete, so a reader never sees half a file.
//!
//! # Images
//!
//! [`write_exr_rgbaz`] writes one frame as a single-part scanline EXR with channels `R G B A Z`,
//! all `f32` (the layout tev, DJV and OpenImageIO agree on); [`read_exr_channels`] reads any
//! EXR back for checks. [`write_png_rgba8`] writes 8-bit sRGB RGBA, [`write_gif`] an animated,
//! looping preview. [`read_png_rgba8`] and [`read_gif_frames`] read them back for tests.
//!
//! # Errors
//!
//! Every failure is an [`IoError`] that names the file, the line (text) or element index
//! (binary) and what is wrong, with a [`kind`](IoError::kind) to match on:
//! `meshes/cat1.ply: line 14: vertex 3: "1.0e" is not a number`. Header counts are checked
//! against the file size before anything is allocated: a count the file cannot hold is
//! [`ErrorKind::CountTooLarge`] (for text, even at two bytes a line; for binary PLY, when the
//! claim needs more than twice the bytes there are; a smaller shortfall is a cut-off file,
//! reported as [`ErrorKind::Truncated`] at the element where the data ends), and buffers are
//! sized by the smaller of the claim and what the file's bytes can hold, so memory stays a
//! small multiple of the file size and never follows a header's claim. No input makes psi panic: the readers index nothing unchecked, and each one has a
//! fuzz target (`fuzz/` at the workspace root).
//!
//! # Why not ply-rs-bw
//!
//! ply-rs-bw 4.0.1 was measured first, with a scratch program on a 1000 × 1000 grid
//! (1,000,000 vertices, 1,996,002 triangles, float `x y z`, `list uchar int`): 0.24 s
//! binary, 0.72–0.89 s ascii, and huge header counts do not exhaust memory (it caps
//! preallocation at 65,536 items). Speed was not the problem; errors were: a binary error
//! carries only a "line" that adds the header's line count to the element index, with the rest
//! in free text; ascii parse errors are PEG grammar messages (`error at 1:7: expected one of
//! ['-'|'+'], ['0'..='9']`); a vertex line with more values than the header declares (`1 2 3
//! 4` for `x y z`) is accepted silently; and it reads from `Read`, so error kinds would have
//! come from parsing its messages. The reader in `ply.rs` (about 1,000 lines with its
//! writer) reads from a byte slice, the same path for files and fuzzing, locates every error,
//! and on the benchmark's 1M-vertex mesh loads binary in 0.10 s and ascii in 0.38 s
//! (`benches/io.rs`).

#![deny(missing_docs)]

mod atomic;
mod attributes;
mod encode;
mod error;
mod hash;
mod image_io;
mod obj;
mod off;
mod ply;
mod text;

pub use atomic::{AtomicFile, write_atomic, write_atomic_bytes};
pub use attributes::{
    Attributes, Column, NormalCorners, ObjStatement, Property, ScalarType, TexCoords,
};
pub use encode::{Encoded, MeshEncoder};
pub use error::{ErrorKind, IoError, Location};
pub use image_io::{
    ExrImage, RgbaFrame, encode_exr_rgbaz, encode_gif, encode_png_rgba8, read_exr_channels,
    read_gif_frames, read_png_rgba8, write_exr_rgbaz, write_gif, write_png_rgba8,
};
pub use ply::PlyOptions;
pub use psi_mesh::{DVec3, TriMesh};

use std::io::Write;
use std::path::Path;

/// The three mesh formats psi reads.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum FileKind {
    /// Stanford PLY.
    Ply,
    /// Wavefront OBJ.
    Obj,
    /// Object File Format.
    Off,
}

impl FileKind {
    /// The kind named by a path's extension (`.ply`, `.obj`, `.off`, any case).
    pub fn from_path(path: &Path) -> Option<Self> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        match ext.as_str() {
            "ply" => Some(FileKind::Ply),
            "obj" => Some(FileKind::Obj),
            "off" => Some(FileKind::Off),
            _ => None,
        }
    }

    /// The kind that the first bytes of a file show: `ply` magic, an OFF keyword, or OBJ
    /// statements.
    pub(crate) fn sniff(bytes: &[u8]) -> Option<Self> {
        if bytes.starts_with(b"ply\n") || bytes.starts_with(b"ply\r\n") {
            return Some(FileKind::Ply);
        }
        let head = bytes.get(..bytes.len().min(4096)).unwrap_or_default();
        let mut saw_obj = false;
        for line in head.split(|&b| b == b'\n') {
            let line = line.trim_ascii();
            if line.is_empty() || line.starts_with(b"#") {
                continue;
            }
            let word = text::tokens(line).next().unwrap_or_default();
            if off::is_off_keyword(word) && !saw_obj {
                return Some(FileKind::Off);
            }
            match word {
                b"v" | b"vt" | b"vn" | b"f" | b"o" | b"g" | b"mtllib" | b"usemtl" | b"s" => {
                    saw_obj = true;
                }
                _ => return saw_obj.then_some(FileKind::Obj),
            }
        }
        saw_obj.then_some(FileKind::Obj)
    }

    /// The usual extension, without a dot.
    pub fn extension(self) -> &'static str {
        match self {
            FileKind::Ply => "ply",
            FileKind::Obj => "obj",
            FileKind::Off => "off",
        }
    }
}

/// The exact format a mesh was read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Format {
    /// PLY, `format ascii 1.0`.
    PlyAscii,
    /// PLY, `format binary_little_endian 1.0`.
    PlyBinaryLittleEndian,
    /// PLY, `format binary_big_endian 1.0`.
    PlyBinaryBigEndian,
    /// Wavefront OBJ.
    Obj,
    /// OFF.
    Off,
}

impl Format {
    /// The file kind.
    pub fn kind(self) -> FileKind {
        match self {
            Format::PlyAscii | Format::PlyBinaryLittleEndian | Format::PlyBinaryBigEndian => {
                FileKind::Ply
            }
            Format::Obj => FileKind::Obj,
            Format::Off => FileKind::Off,
        }
    }
}

/// A mesh as read from a file, with what outputs inherit from it.
#[derive(Debug, Clone, PartialEq)]
pub struct LoadedMesh {
    /// Positions (in file order) and triangles.
    pub mesh: TriMesh,
    /// What is carried to outputs.
    pub attributes: Attributes,
    /// The format read.
    pub format: Format,
    /// Facts a user should know (triangulation, skipped elements, ignored values).
    pub notes: Vec<String>,
}

/// What a parser produces before the mesh is assembled.
pub(crate) struct Parsed {
    pub positions: Vec<DVec3>,
    pub faces: Vec<[u32; 3]>,
    pub attributes: Attributes,
    pub format: Format,
    pub notes: Vec<String>,
}

/// The note about fan triangulation, if any polygon was split.
pub(crate) fn fan_note(polygons: usize, triangles: usize) -> Option<String> {
    (polygons > 0).then(|| {
        format!(
            "{polygons} polygons with more than 3 corners fan-triangulated ((a,b,c),(a,c,d),…): {triangles} triangles in all"
        )
    })
}

/// Collects triangles from polygons by fan triangulation.
pub(crate) struct Triangulator {
    faces: Vec<[u32; 3]>,
    split: usize,
    per_polygon: Option<Vec<u32>>,
}

impl Triangulator {
    /// `faces_hint` (already bounded by the file size) sizes the buffer; `per_polygon` keeps
    /// the number of triangles of each polygon (to spread face properties).
    pub fn new(faces_hint: usize, per_polygon: bool) -> Self {
        Self {
            faces: Vec::with_capacity(faces_hint),
            split: 0,
            per_polygon: per_polygon.then(|| Vec::with_capacity(faces_hint)),
        }
    }

    /// Adds a polygon (at least 3 corners, checked by the caller); on a triangle that repeats
    /// a vertex, returns that vertex.
    pub fn polygon(&mut self, corners: &[u32]) -> Result<(), u32> {
        let Some((&a, rest)) = corners.split_first() else {
            return Ok(());
        };
        let mut n = 0u32;
        for pair in rest.windows(2) {
            let [b, c] = *pair else { continue };
            if a == b || a == c {
                return Err(a);
            }
            if b == c {
                return Err(b);
            }
            self.faces.push([a, b, c]);
            n += 1;
        }
        if corners.len() > 3 {
            self.split += 1;
        }
        if let Some(p) = &mut self.per_polygon {
            p.push(n);
        }
        Ok(())
    }

    /// The triangles, the per-polygon triangle counts (when asked for and some polygon was
    /// split) and the note.
    pub fn finish(self) -> (Vec<[u32; 3]>, Option<Vec<u32>>, Option<String>) {
        let note = fan_note(self.split, self.faces.len());
        let per_polygon = self.per_polygon.filter(|_| self.split > 0);
        (self.faces, per_polygon, note)
    }
}

/// Reads a PLY, OBJ or OFF mesh.
///
/// The format comes from the extension, or from the content when the extension is unknown
/// (see the crate documentation). The whole file is read into memory first; every count in
/// it is checked against its size before anything else is allocated.
pub fn read_mesh(path: impl AsRef<Path>) -> Result<LoadedMesh, IoError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| IoError::from_io(path, "cannot read", e))?;
    read_mesh_from_bytes(&bytes, FileKind::from_path(path), path)
}

/// Reads a mesh from bytes in memory: what [`read_mesh`] does after reading the file.
///
/// `hint` is the kind the name suggests (`None`: decide by content); `name` is used in errors.
pub fn read_mesh_from_bytes(
    bytes: &[u8],
    hint: Option<FileKind>,
    name: impl AsRef<Path>,
) -> Result<LoadedMesh, IoError> {
    let name = name.as_ref();
    let sniffed = FileKind::sniff(bytes);
    let mut extra_note = None;
    let kind = match (hint, sniffed) {
        (Some(FileKind::Ply), _) => FileKind::Ply,
        (Some(h), Some(s @ (FileKind::Ply | FileKind::Off))) if h != s => {
            extra_note = Some(format!(
                "the content is {} despite the .{} name",
                s.extension().to_uppercase(),
                h.extension()
            ));
            s
        }
        (Some(h), _) => h,
        (None, Some(s)) => s,
        (None, None) => {
            return Err(IoError::new(
                name,
                ErrorKind::UnknownFormat,
                "unknown mesh format: not PLY, OBJ or OFF (by extension or content)",
            ));
        }
    };
    let parsed = match kind {
        FileKind::Ply => ply::parse(bytes),
        FileKind::Obj => obj::parse(bytes),
        FileKind::Off => off::parse(bytes),
    }
    .map_err(|e| e.with_path(name))?;
    let Parsed {
        positions,
        faces,
        attributes,
        format,
        mut notes,
    } = parsed;
    notes.extend(extra_note);
    if positions.is_empty() {
        return Err(IoError::new(
            name,
            ErrorKind::Empty,
            "the mesh has no vertex",
        ));
    }
    let mesh = TriMesh::try_new(positions, faces).map_err(|e| {
        // The parsers check everything TriMesh checks, with locations; this is a safety net.
        IoError::new(name, ErrorKind::Mismatch, format!("invalid mesh: {e}"))
    })?;
    Ok(LoadedMesh {
        mesh,
        attributes,
        format,
        notes,
    })
}

/// Writes a PLY file: `positions` (a new shape), the reference's `faces` and `attributes`.
///
/// Binary little-endian unless `options.ascii`; `float` positions unless `options.double`;
/// normals (`nx ny nz`, recomputed) when the reference had them; then the carried vertex
/// properties in the reference's order; faces as `property list uchar int vertex_indices`,
/// then the carried face properties. Written atomically ([`write_atomic`]).
pub fn write_ply(
    path: impl AsRef<Path>,
    positions: &[DVec3],
    faces: &[[u32; 3]],
    attributes: &Attributes,
    options: PlyOptions,
) -> Result<(), IoError> {
    write_kind(
        path.as_ref(),
        FileKind::Ply,
        positions,
        faces,
        attributes,
        options,
    )
}

/// Writes an OBJ file: `positions`, the reference's `faces` and `attributes`.
///
/// Header comments, `v` (with colours when the reference had them), the reference's `vt`
/// table (or PLY per-vertex UVs), normals when the reference had them, and the triangles with
/// the reference's `mtllib`/`o`/`g`/`s`/`usemtl` statements where they were. Corners are `v`,
/// `v/vt`, `v//vn` or `v/vt/vn` with the reference's indices. Normals keep the reference's
/// layout ([`NormalCorners`]: split normals stay split) with values recomputed from the new
/// positions; a PLY reference gets one normal per vertex. Written atomically. The `.mtl` file
/// named by `mtllib` is not copied.
pub fn write_obj(
    path: impl AsRef<Path>,
    positions: &[DVec3],
    faces: &[[u32; 3]],
    attributes: &Attributes,
) -> Result<(), IoError> {
    let options = PlyOptions::default();
    write_kind(
        path.as_ref(),
        FileKind::Obj,
        positions,
        faces,
        attributes,
        options,
    )
}

/// Writes an OFF file (positions and triangles only). Written atomically.
pub fn write_off(
    path: impl AsRef<Path>,
    positions: &[DVec3],
    faces: &[[u32; 3]],
) -> Result<(), IoError> {
    let (none, options) = (Attributes::default(), PlyOptions::default());
    write_kind(
        path.as_ref(),
        FileKind::Off,
        positions,
        faces,
        &none,
        options,
    )
}

/// Writes a mesh in the format its extension names (`.ply`, `.obj`, `.off`); `options` apply
/// to PLY.
pub fn write_mesh(
    path: impl AsRef<Path>,
    positions: &[DVec3],
    faces: &[[u32; 3]],
    attributes: &Attributes,
    options: PlyOptions,
) -> Result<(), IoError> {
    let path = path.as_ref();
    let kind = FileKind::from_path(path).ok_or_else(|| {
        IoError::new(
            path,
            ErrorKind::UnknownFormat,
            "cannot tell the mesh format from the extension (use .ply, .obj or .off)",
        )
    })?;
    write_kind(path, kind, positions, faces, attributes, options)
}

/// Encodes a mesh into any writer instead of a file (tests, fuzzing, benchmarks); errors are
/// named `<memory>`. For many shapes of one mesh, [`MeshEncoder`] encodes what they share once.
pub fn encode_mesh(
    w: &mut dyn Write,
    kind: FileKind,
    positions: &[DVec3],
    faces: &[[u32; 3]],
    attributes: &Attributes,
    options: PlyOptions,
) -> Result<(), IoError> {
    let encoded =
        MeshEncoder::new(kind, positions.len(), faces, attributes, options)?.encode(positions)?;
    encoded
        .write_to(w)
        .map_err(|e| IoError::from_io("<memory>", "cannot write", e))
}

/// Checks the arguments and writes `path` atomically in format `kind`.
fn write_kind(
    path: &Path,
    kind: FileKind,
    positions: &[DVec3],
    faces: &[[u32; 3]],
    attributes: &Attributes,
    options: PlyOptions,
) -> Result<(), IoError> {
    let encoded = MeshEncoder::named(path, kind, positions.len(), faces, attributes, options)?
        .encode_named(path, positions)?;
    write_atomic(path, |w| encoded.write_to(w))
}
