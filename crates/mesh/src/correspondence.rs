//! Do two models share one connectivity?

use crate::TriMesh;

/// How two models fail to correspond vertex for vertex.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Mismatch {
    /// Different numbers of vertices.
    #[error("vertex counts differ: {reference} against {other}")]
    VertexCount {
        /// Vertex count of the reference model.
        reference: usize,
        /// Vertex count of the other model.
        other: usize,
    },
    /// Different numbers of faces.
    #[error("face counts differ: {reference} against {other}")]
    FaceCount {
        /// Face count of the reference model.
        reference: usize,
        /// Face count of the other model.
        other: usize,
    },
    /// The first face whose vertex triple differs.
    #[error("face {face} differs: {reference:?} against {other:?}")]
    Face {
        /// Index of the first differing face.
        face: usize,
        /// Its vertex indices in the reference model.
        reference: [u32; 3],
        /// Its vertex indices in the other model.
        other: [u32; 3],
    },
}

/// Checks that `other` has the same vertex count and the same face array as `reference`
/// (at once when they share one face list, see [`TriMesh::with_positions`]).
///
/// Faces must match exactly, corner order included: a face that is merely rotated
/// (`[b, c, a]` for `[a, b, c]`) changes the per-face frames and is reported as different.
pub fn check_correspondence(reference: &TriMesh, other: &TriMesh) -> Result<(), Mismatch> {
    if reference.vertex_count() != other.vertex_count() {
        return Err(Mismatch::VertexCount {
            reference: reference.vertex_count(),
            other: other.vertex_count(),
        });
    }
    if reference.shares_faces(other) {
        return Ok(());
    }
    if let Some((face, (a, b))) = reference
        .faces()
        .iter()
        .zip(other.faces())
        .enumerate()
        .find(|(_, (a, b))| a != b)
    {
        return Err(Mismatch::Face {
            face,
            reference: *a,
            other: *b,
        });
    }
    if reference.face_count() != other.face_count() {
        return Err(Mismatch::FaceCount {
            reference: reference.face_count(),
            other: other.face_count(),
        });
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DVec3;

    fn mesh(faces: Vec<[u32; 3]>, n: usize) -> TriMesh {
        TriMesh::try_new(vec![DVec3::ZERO; n], faces).unwrap()
    }

    #[test]
    fn names_the_first_differing_face() {
        let a = mesh(vec![[0, 1, 2], [1, 2, 3]], 4);
        let b = mesh(vec![[0, 1, 2], [1, 3, 2]], 4);
        assert_eq!(
            check_correspondence(&a, &b).unwrap_err().to_string(),
            "face 1 differs: [1, 2, 3] against [1, 3, 2]"
        );
        assert_eq!(check_correspondence(&a, &a), Ok(()));
        let moved = a.with_positions(vec![DVec3::ONE; 4]).unwrap();
        assert_eq!(check_correspondence(&a, &moved), Ok(()));
    }

    #[test]
    fn counts() {
        let a = mesh(vec![[0, 1, 2]], 4);
        assert_eq!(
            check_correspondence(&a, &mesh(vec![[0, 1, 2]], 3)),
            Err(Mismatch::VertexCount {
                reference: 4,
                other: 3
            })
        );
        assert_eq!(
            check_correspondence(&a, &mesh(vec![[0, 1, 2], [1, 2, 3]], 4)),
            Err(Mismatch::FaceCount {
                reference: 1,
                other: 2
            })
        );
    }
}
