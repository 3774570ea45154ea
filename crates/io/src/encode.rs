//! Mesh files of many shapes of one mesh: what does not depend on the positions is encoded once.

use std::io::{self, Write};
use std::path::Path;
use std::sync::Arc;

use psi_mesh::DVec3;

use crate::attributes::Attributes;
use crate::error::{ErrorKind, IoError};
use crate::hash::{self, SharedTree, Span};
use crate::{FileKind, PlyOptions, obj, off, ply};

/// One part of a mesh file, in file order.
pub(crate) enum Part {
    /// Bytes that are the same for every shape (a header, the faces, texture coordinates).
    Fixed(Arc<[u8]>),
    /// The vertex block of a shape.
    Vertices,
    /// The OBJ `vn` lines of a shape.
    Normals,
}

/// Where a shape's recomputed normals come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Normals {
    /// None are written.
    None,
    /// One per vertex ([`psi_mesh::vertex_normals`]).
    Vertex,
    /// One per `vn` entry of the reference's OBJ layout ([`crate::NormalCorners`]).
    Layout,
}

/// Encodes new shapes of one mesh (its faces and the attributes its reference model carries)
/// as files of one format.
///
/// [`MeshEncoder::new`] checks the faces and the attributes once and encodes the parts of the
/// file that do not depend on the positions: a PLY file's header and face block, an OBJ file's
/// comments, texture coordinates and faces with their groups, an OFF file's counts and faces.
/// [`MeshEncoder::encode`] then encodes one shape's vertex block (and recomputed normals) and
/// returns the file as [`Encoded`] pieces that share the fixed parts. The bytes are those of
/// [`write_ply`](crate::write_ply), [`write_obj`](crate::write_obj) and
/// [`write_off`](crate::write_off), which go through this type.
pub struct MeshEncoder {
    kind: FileKind,
    options: PlyOptions,
    vertex_count: usize,
    faces: Vec<[u32; 3]>,
    attributes: Attributes,
    normals: Normals,
    parts: Vec<Part>,
    /// The hashes of the fixed parts' subtrees, when every file has the same length.
    tree: Option<Arc<SharedTree>>,
}

impl MeshEncoder {
    /// An encoder of shapes of `vertex_count` vertices with these `faces` and the reference's
    /// `attributes` in format `kind`; `options` apply to PLY. An error (named `<memory>`) when
    /// the vertices do not fit the file's 32-bit indices, a face refers past the vertices, or
    /// the attributes do not fit the mesh.
    pub fn new(
        kind: FileKind,
        vertex_count: usize,
        faces: &[[u32; 3]],
        attributes: &Attributes,
        options: PlyOptions,
    ) -> Result<Self, IoError> {
        Self::named(
            Path::new(MEMORY),
            kind,
            vertex_count,
            faces,
            attributes,
            options,
        )
    }

    /// [`MeshEncoder::new`] with errors naming `path`.
    pub(crate) fn named(
        path: &Path,
        kind: FileKind,
        vertex_count: usize,
        faces: &[[u32; 3]],
        attributes: &Attributes,
        options: PlyOptions,
    ) -> Result<Self, IoError> {
        if i32::try_from(vertex_count).is_err() {
            return Err(IoError::new(
                path,
                ErrorKind::Mismatch,
                format!("{vertex_count} vertices do not fit the 32-bit indices of the file"),
            ));
        }
        if let Some((f, tri)) = faces
            .iter()
            .enumerate()
            .find(|(_, t)| t.iter().any(|&i| i as usize >= vertex_count))
        {
            return Err(IoError::new(
                path,
                ErrorKind::Mismatch,
                format!("triangle {f} {tri:?} refers past the {vertex_count} vertices"),
            ));
        }
        attributes.check_fits(path, vertex_count, faces.len())?;
        let normals = match kind {
            FileKind::Obj if attributes.normal_corners.is_some() => Normals::Layout,
            FileKind::Ply | FileKind::Obj if attributes.has_normals => Normals::Vertex,
            _ => Normals::None,
        };
        let with_normals = normals != Normals::None;
        let parts = match kind {
            FileKind::Ply => ply::layout(vertex_count, faces, with_normals, attributes, options),
            FileKind::Obj => obj::layout(faces, with_normals, attributes),
            FileKind::Off => off::layout(vertex_count, faces),
        };
        let tree = match kind {
            FileKind::Ply => ply::vertex_block_len(vertex_count, with_normals, attributes, options)
                .and_then(|len| {
                    let spans: Vec<Span<'_>> = parts
                        .iter()
                        .map(|part| match part {
                            Part::Fixed(bytes) => Span::Shared(bytes),
                            Part::Vertices | Part::Normals => Span::Own(len),
                        })
                        .collect();
                    SharedTree::new(&spans).map(Arc::new)
                }),
            FileKind::Obj | FileKind::Off => None,
        };
        Ok(Self {
            kind,
            options,
            vertex_count,
            faces: faces.to_vec(),
            attributes: attributes.clone(),
            normals,
            parts,
            tree,
        })
    }

    /// The format written.
    pub fn kind(&self) -> FileKind {
        self.kind
    }

    /// The file of the shape `positions` (one per vertex, in vertex order). An error (named
    /// `<memory>`) when their number is not the encoder's or a coordinate is not finite.
    pub fn encode(&self, positions: &[DVec3]) -> Result<Encoded, IoError> {
        self.encode_named(Path::new(MEMORY), positions)
    }

    /// [`MeshEncoder::encode`] with errors naming `path`.
    pub(crate) fn encode_named(
        &self,
        path: &Path,
        positions: &[DVec3],
    ) -> Result<Encoded, IoError> {
        if positions.len() != self.vertex_count {
            return Err(IoError::new(
                path,
                ErrorKind::Mismatch,
                format!(
                    "{} positions for a mesh of {} vertices",
                    positions.len(),
                    self.vertex_count
                ),
            ));
        }
        if let Some((i, p)) = positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
            return Err(IoError::new(
                path,
                ErrorKind::NonFinite,
                format!("refusing to write vertex {i} with a non-finite coordinate {p}"),
            ));
        }
        let normals = match self.normals {
            Normals::None => None,
            Normals::Vertex => Some(psi_mesh::vertex_normals(positions, &self.faces)),
            Normals::Layout => self
                .attributes
                .normal_corners
                .as_ref()
                .map(|layout| obj::layout_normals(positions, &self.faces, layout)),
        };
        let pieces = self
            .parts
            .iter()
            .map(|part| match part {
                Part::Fixed(bytes) => Piece::Shared(bytes.clone()),
                Part::Vertices => {
                    let mut out = Vec::new();
                    match self.kind {
                        FileKind::Ply => ply::vertices(
                            &mut out,
                            positions,
                            normals.as_deref(),
                            &self.attributes,
                            self.options,
                        ),
                        FileKind::Obj => obj::vertices(&mut out, positions, &self.attributes),
                        FileKind::Off => off::vertices(&mut out, positions),
                    }
                    Piece::Owned(out)
                }
                Part::Normals => {
                    let mut out = Vec::new();
                    obj::normals(&mut out, normals.as_deref().unwrap_or_default());
                    Piece::Owned(out)
                }
            })
            .collect();
        Ok(Encoded {
            pieces,
            tree: self.tree.clone(),
        })
    }
}

/// The name of errors about data in memory.
const MEMORY: &str = "<memory>";

/// One piece of an [`Encoded`] file.
#[derive(Debug, Clone)]
enum Piece {
    /// Shared with every file of the same encoder.
    Shared(Arc<[u8]>),
    /// This file's own.
    Owned(Vec<u8>),
}

/// The bytes of one file, in pieces: those every frame shares are not copied. Make one from
/// [`MeshEncoder::encode`] or from bytes (`Encoded::from(vec)`).
#[derive(Debug, Clone)]
pub struct Encoded {
    pieces: Vec<Piece>,
    /// The hashes of the shared pieces' subtrees, from the encoder.
    tree: Option<Arc<SharedTree>>,
}

impl Encoded {
    /// The pieces, in file order.
    pub fn pieces(&self) -> impl Iterator<Item = &[u8]> {
        self.pieces.iter().map(|p| match p {
            Piece::Shared(bytes) => &bytes[..],
            Piece::Owned(bytes) => &bytes[..],
        })
    }

    /// The file's size in bytes.
    pub fn len(&self) -> usize {
        self.pieces().map(<[u8]>::len).sum()
    }

    /// Whether the file is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Writes the pieces in order.
    pub fn write_to(&self, w: &mut dyn Write) -> io::Result<()> {
        self.pieces().try_for_each(|p| w.write_all(p))
    }

    /// The BLAKE3 hash of the file. The shared pieces of a binary PLY frame (its face block)
    /// are not hashed again: their subtrees' chaining values were computed by the encoder.
    pub fn blake3(&self) -> blake3::Hash {
        let pieces: Vec<&[u8]> = self.pieces().collect();
        hash::hash(&pieces, self.tree.as_deref())
    }

    /// The file as one vector.
    pub fn to_vec(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.len());
        self.pieces().for_each(|p| out.extend_from_slice(p));
        out
    }
}

impl From<Vec<u8>> for Encoded {
    fn from(bytes: Vec<u8>) -> Self {
        Self {
            pieces: vec![Piece::Owned(bytes)],
            tree: None,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Column, Property};

    #[test]
    fn frames_hash_and_encode_like_whole_files() {
        let grid = psi_mesh::shapes::grid(60, 40);
        let mut attributes = Attributes::default();
        attributes.face_properties.push(Property {
            name: "quality".into(),
            values: Column::F32((0..grid.face_count()).map(|f| f as f32).collect()),
        });
        for kind in [FileKind::Ply, FileKind::Obj, FileKind::Off] {
            for (ascii, double) in [(false, false), (false, true), (true, false)] {
                let options = PlyOptions { ascii, double };
                let attributes = match kind {
                    FileKind::Ply => attributes.clone(),
                    _ => Attributes::default(),
                };
                let encoder = MeshEncoder::new(
                    kind,
                    grid.vertex_count(),
                    grid.faces(),
                    &attributes,
                    options,
                )
                .unwrap();
                let cached = kind == FileKind::Ply && !ascii;
                assert_eq!(encoder.tree.is_some(), cached, "{kind:?} {options:?}");
                for shift in [0.0, 0.25] {
                    let positions: Vec<DVec3> = grid
                        .positions()
                        .iter()
                        .map(|p| *p + shift * DVec3::new(p.y, p.z * p.x, 1.0))
                        .collect();
                    let file = encoder.encode(&positions).unwrap();
                    let mut whole = Vec::new();
                    crate::encode_mesh(
                        &mut whole,
                        kind,
                        &positions,
                        grid.faces(),
                        &attributes,
                        options,
                    )
                    .unwrap();
                    assert_eq!(file.to_vec(), whole, "{kind:?} {options:?}");
                    assert_eq!(file.len(), whole.len());
                    assert_eq!(file.blake3(), blake3::hash(&whole), "{kind:?} {options:?}");
                }
                let short = encoder.encode(&grid.positions()[1..]).unwrap_err();
                assert_eq!(short.kind(), ErrorKind::Mismatch);
            }
        }
        assert!(
            MeshEncoder::new(
                FileKind::Ply,
                3,
                &[[0, 1, 3]],
                &Attributes::default(),
                PlyOptions::default()
            )
            .is_err()
        );
    }
}
