//! Triangle meshes that share one connectivity.
//!
//! Poisson Shape Interpolation works on several *models* of one object: the same faces, the same
//! vertex order, different positions. This crate holds the data and the checks that every other
//! crate of psi relies on:
//!
//! - [`TriMesh`]: `f64` positions and `[u32; 3]` faces. Construction validates what the
//!   mathematics needs (indices in range, finite coordinates) and nothing more: vertex order is
//!   sacred, so no vertex is ever welded, dropped or renumbered.
//! - [`Components`]: connected components over the faces (each one gets its own pinned vertex in
//!   the Poisson solve, so that eyes and teeth do not drift).
//! - [`EdgeTopology`]: undirected edges with their incident faces, boundary loops and
//!   non-manifold edges.
//! - [`Adjacency`]: vertices joined by edges or faces joined by manifold edges, in compressed
//!   rows, with shortest edge paths ([`Adjacency::distances`], the falloff of regions) and a
//!   spanning-tree traversal ([`Adjacency::spanning_order`], the rotation branches).
//! - [`ValidationReport`]: what `psi check` prints about a mesh.
//! - [`check_correspondence`]: do two models share one connectivity?
//! - [`shapes`]: procedural meshes (icosphere, bar, torus) for tests, examples and benchmarks.
//!
//! Connectivity and geometry are kept apart where it matters: [`Components`], [`EdgeTopology`]
//! and [`Adjacency`] read the faces only, so they are computed once per domain and reused for every
//! model.

#![deny(missing_docs)]

use std::sync::Arc;

mod components;
mod correspondence;
mod graph;
mod report;
pub mod shapes;
mod topology;

pub use components::Components;
pub use correspondence::{Mismatch, check_correspondence};
pub use glam::DVec3;
pub use graph::Adjacency;
pub use report::ValidationReport;
pub use topology::{EdgeTopology, TopoEdge};

/// Why a [`TriMesh`] could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MeshError {
    /// A face refers to a vertex that does not exist.
    #[error("face {face} refers to vertex {index}, but there are only {vertex_count} vertices")]
    IndexOutOfRange {
        /// Index of the offending face.
        face: usize,
        /// The out-of-range vertex index.
        index: u32,
        /// Number of vertices in the mesh.
        vertex_count: usize,
    },
    /// A vertex coordinate is NaN or infinite.
    #[error("vertex {vertex} has a non-finite coordinate ({x}, {y}, {z})")]
    NonFinite {
        /// Index of the offending vertex.
        vertex: usize,
        /// x coordinate as read.
        x: f64,
        /// y coordinate as read.
        y: f64,
        /// z coordinate as read.
        z: f64,
    },
    /// A face uses one vertex twice, so it spans no triangle at all.
    #[error("face {face} uses vertex {index} more than once")]
    RepeatedCorner {
        /// Index of the offending face.
        face: usize,
        /// The repeated vertex index.
        index: u32,
    },
    /// Positions for another model do not match this mesh's vertex count.
    #[error("expected {expected} vertices, found {found}")]
    VertexCountMismatch {
        /// Vertex count of the mesh whose faces are shared.
        expected: usize,
        /// Vertex count supplied.
        found: usize,
    },
    /// The mesh has more vertices than a `u32` face index can address.
    #[error("{0} vertices do not fit 32-bit face indices")]
    TooManyVertices(usize),
}

/// A triangle mesh: `f64` positions and faces as triples of vertex indices.
///
/// Invariants, checked by [`TriMesh::try_new`]: every face index is below the vertex count,
/// no face repeats a vertex, and every coordinate is finite. Vertices that no face uses are
/// allowed (they are kept, in place, because the vertex order carries the correspondence between
/// models).
///
/// A mesh never changes once built, and its positions and faces are shared: a clone costs two
/// reference counts, and the meshes made by [`TriMesh::with_positions`] share the face list of
/// the mesh they came from (which [`check_correspondence`] then recognises at once).
#[derive(Debug, Clone, PartialEq)]
pub struct TriMesh {
    positions: Arc<Vec<DVec3>>,
    faces: Arc<Vec<[u32; 3]>>,
}

impl TriMesh {
    /// Builds a mesh, checking the invariants listed on [`TriMesh`].
    ///
    /// Reports the first problem found (lowest vertex, then lowest face).
    pub fn try_new(positions: Vec<DVec3>, faces: Vec<[u32; 3]>) -> Result<Self, MeshError> {
        if u32::try_from(positions.len()).is_err() {
            return Err(MeshError::TooManyVertices(positions.len()));
        }
        check_finite(&positions)?;
        let n = positions.len();
        for (face, tri) in faces.iter().enumerate() {
            if let Some(&index) = tri.iter().find(|&&i| i as usize >= n) {
                return Err(MeshError::IndexOutOfRange {
                    face,
                    index,
                    vertex_count: n,
                });
            }
            if tri[0] == tri[1] || tri[0] == tri[2] {
                return Err(MeshError::RepeatedCorner {
                    face,
                    index: tri[0],
                });
            }
            if tri[1] == tri[2] {
                return Err(MeshError::RepeatedCorner {
                    face,
                    index: tri[1],
                });
            }
        }
        Ok(Self {
            positions: Arc::new(positions),
            faces: Arc::new(faces),
        })
    }

    /// The vertex positions, in file order.
    pub fn positions(&self) -> &[DVec3] {
        &self.positions
    }

    /// The faces: indices into [`TriMesh::positions`], counter-clockwise seen from outside.
    pub fn faces(&self) -> &[[u32; 3]] {
        &self.faces
    }

    /// Number of vertices.
    pub fn vertex_count(&self) -> usize {
        self.positions.len()
    }

    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.faces.len()
    }

    /// The three corner positions of face `f`.
    ///
    /// # Panics
    /// If `f` is not a face index.
    pub fn corners(&self, f: usize) -> [DVec3; 3] {
        let [a, b, c] = self.faces[f];
        [
            self.positions[a as usize],
            self.positions[b as usize],
            self.positions[c as usize],
        ]
    }

    /// A mesh with the same faces and other positions (another model of the same object).
    ///
    /// Fails if the count differs or a coordinate is not finite.
    pub fn with_positions(&self, positions: Vec<DVec3>) -> Result<Self, MeshError> {
        if positions.len() != self.positions.len() {
            return Err(MeshError::VertexCountMismatch {
                expected: self.positions.len(),
                found: positions.len(),
            });
        }
        check_finite(&positions)?;
        Ok(Self {
            positions: Arc::new(positions),
            faces: Arc::clone(&self.faces),
        })
    }

    /// True when `other` holds this mesh's face list itself (not a copy of it): a clone, or a
    /// mesh made by [`TriMesh::with_positions`].
    pub(crate) fn shares_faces(&self, other: &TriMesh) -> bool {
        Arc::ptr_eq(&self.faces, &other.faces)
    }

    /// `(p1 − p0) × (p2 − p0)` of face `f`: its normal scaled by twice its area.
    ///
    /// # Panics
    /// If `f` is not a face index.
    pub fn face_cross(&self, f: usize) -> DVec3 {
        face_cross(&self.positions, self.faces[f])
    }

    /// Smooth unit vertex normals, see [`vertex_normals`].
    pub fn vertex_normals(&self) -> Vec<DVec3> {
        vertex_normals(&self.positions, &self.faces)
    }

    /// The axis-aligned bounds `(min, max)` of the positions; `None` for a mesh without vertices.
    pub fn bounds(&self) -> Option<(DVec3, DVec3)> {
        bounds_of(&self.positions)
    }

    /// Length of the bounding-box diagonal (0 for an empty mesh). Tolerances in psi are fractions
    /// of this length.
    pub fn bbox_diagonal(&self) -> f64 {
        self.bounds().map_or(0.0, |(lo, hi)| (hi - lo).length())
    }
}

/// `(p1 − p0) × (p2 − p0)` of the triangle `face` of `positions`: its normal scaled by twice its
/// area. For positions that are not a [`TriMesh`] (frames, blends).
///
/// # Panics
/// If an index of `face` is out of range.
pub fn face_cross(positions: &[DVec3], face: [u32; 3]) -> DVec3 {
    let [a, b, c] = face.map(|v| positions[v as usize]);
    (b - a).cross(c - a)
}

/// Smooth unit vertex normals of `positions` with `faces`: the area-weighted sum of the normals
/// of the faces around each vertex ([`face_cross`]), normalised. A vertex without faces (or
/// whose faces cancel) gets the zero vector.
///
/// # Panics
/// If a face index is out of range.
pub fn vertex_normals(positions: &[DVec3], faces: &[[u32; 3]]) -> Vec<DVec3> {
    let mut normals = vec![DVec3::ZERO; positions.len()];
    for &tri in faces {
        let n = face_cross(positions, tri);
        for v in tri {
            normals[v as usize] += n;
        }
    }
    for n in &mut normals {
        *n = n.normalize_or_zero();
    }
    normals
}

/// The first vertex with a non-finite coordinate, as an error.
fn check_finite(positions: &[DVec3]) -> Result<(), MeshError> {
    match positions.iter().enumerate().find(|(_, p)| !p.is_finite()) {
        Some((vertex, p)) => Err(MeshError::NonFinite {
            vertex,
            x: p.x,
            y: p.y,
            z: p.z,
        }),
        None => Ok(()),
    }
}

/// Axis-aligned bounds `(min, max)` of a point set; `None` when it is empty.
pub fn bounds_of(points: &[DVec3]) -> Option<(DVec3, DVec3)> {
    let first = *points.first()?;
    Some(
        points
            .iter()
            .fold((first, first), |(lo, hi), &p| (lo.min(p), hi.max(p))),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tri() -> Vec<DVec3> {
        vec![DVec3::ZERO, DVec3::X, DVec3::Y]
    }

    #[test]
    fn rejects_out_of_range_index() {
        let err = TriMesh::try_new(tri(), vec![[0, 1, 3]]).unwrap_err();
        assert_eq!(
            err,
            MeshError::IndexOutOfRange {
                face: 0,
                index: 3,
                vertex_count: 3
            }
        );
    }

    #[test]
    fn rejects_non_finite_and_repeated_corner() {
        let mut p = tri();
        p[2].z = f64::NAN;
        assert!(matches!(
            TriMesh::try_new(p, vec![[0, 1, 2]]),
            Err(MeshError::NonFinite { vertex: 2, .. })
        ));
        assert_eq!(
            TriMesh::try_new(tri(), vec![[0, 1, 1]]).unwrap_err(),
            MeshError::RepeatedCorner { face: 0, index: 1 }
        );
    }

    #[test]
    fn vertex_normals_of_a_flat_grid_point_up() {
        let g = shapes::grid(3, 3);
        for n in g.vertex_normals() {
            assert!((n - DVec3::Z).length() < 1e-15);
        }
        assert!((g.face_cross(0).length() - 2.0 / 9.0 / 2.0).abs() < 1e-15);
    }

    #[test]
    fn keeps_unreferenced_vertices_in_place() {
        let mut p = tri();
        p.push(DVec3::splat(5.0));
        let m = TriMesh::try_new(p, vec![[0, 1, 2]]).unwrap();
        assert_eq!(m.vertex_count(), 4);
        assert_eq!(m.positions()[3], DVec3::splat(5.0));
        assert!((m.bbox_diagonal() - 75f64.sqrt()).abs() < 1e-12);
    }
}
