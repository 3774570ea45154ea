//! The cotangent Laplacian.

use nalgebra_sparse::{CooMatrix, CscMatrix};

use crate::FaceGeometry;

/// The cotangent Laplacian of a domain mesh: an `n × n` sparse symmetric matrix with
/// `L_ij = Σ_T A_T ∇φ_i·∇φ_j = −½ (cot α_ij + cot β_ij)` for an edge `ij` (paper Eq. 5) and
/// `L_ii = −Σ_{j≠i} L_ij`.
///
/// Sign convention: **positive** semi-definite (`xᵀ L x = Σ_T A_T |∇x|² ≥ 0`). Its null space
/// holds the functions that are constant on each connected component of the active faces, so
/// `L · 1 = 0`. It equals `Div ∘ Grad` for the operators of [`FaceGeometry`]: for a vertex
/// function `u`, `(L u)_i` is the divergence ([`FaceGeometry::divergence`]) of its gradient
/// field. Inactive (degenerate) faces contribute nothing; a vertex without an active face has an
/// empty row and column. Entries are stored for every pair of vertices sharing an active face,
/// diagonal included, with duplicates summed.
pub(crate) fn cotan_laplacian(
    geometry: &FaceGeometry,
    faces: &[[u32; 3]],
    vertex_count: usize,
) -> CscMatrix<f64> {
    let mut coo = CooMatrix::new(vertex_count, vertex_count);
    for (f, tri) in faces.iter().enumerate() {
        let a = geometry.areas()[f];
        if a == 0.0 {
            continue;
        }
        let g = &geometry.gradients()[f];
        for r in 0..3 {
            for c in 0..3 {
                coo.push(tri[r] as usize, tri[c] as usize, a * g[r].dot(g[c]));
            }
        }
    }
    CscMatrix::from(&coo)
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::{DMat3, DVec3};
    use psi_mesh::{TriMesh, shapes};

    fn dense_get(l: &CscMatrix<f64>, i: usize, j: usize) -> f64 {
        l.get_entry(i, j).map_or(0.0, |e| e.into_value())
    }

    #[test]
    fn matches_the_cotangent_formula_and_annihilates_constants() {
        let m = shapes::torus(2.0, 0.6, 10, 7);
        let g = FaceGeometry::new(&m);
        let l = cotan_laplacian(&g, m.faces(), m.vertex_count());
        // Explicit cotangent weights.
        let mut expect = vec![std::collections::HashMap::<usize, f64>::new(); m.vertex_count()];
        for (f, &tri) in m.faces().iter().enumerate() {
            let p = m.corners(f);
            for k in 0..3 {
                let (i, j) = ((k + 1) % 3, (k + 2) % 3);
                let (u, v) = (p[i] - p[k], p[j] - p[k]);
                let cot = u.dot(v) / u.cross(v).length();
                let (vi, vj) = (tri[i] as usize, tri[j] as usize);
                *expect[vi].entry(vj).or_default() -= 0.5 * cot;
                *expect[vj].entry(vi).or_default() -= 0.5 * cot;
            }
        }
        for (i, row) in expect.iter().enumerate() {
            let mut diag = 0.0;
            for (&j, &w) in row {
                assert!((dense_get(&l, i, j) - w).abs() < 1e-12);
                diag -= w;
            }
            assert!((dense_get(&l, i, i) - diag).abs() < 1e-12);
        }
        // L · 1 = 0.
        for col in 0..m.vertex_count() {
            let s: f64 = l.col(col).values().iter().sum();
            assert!(s.abs() < 1e-12);
        }
    }

    #[test]
    fn equals_divergence_of_gradient() {
        let m = shapes::icosphere(2);
        let g = FaceGeometry::new(&m);
        let l = cotan_laplacian(&g, m.faces(), m.vertex_count());
        // Three vertex functions at once: the coordinates of a smooth non-linear map.
        let x: Vec<DVec3> = m
            .positions()
            .iter()
            .map(|p| DVec3::new(p.x * p.y, p.z.sin(), p.x + p.y * p.y))
            .collect();
        let grads: Vec<DMat3> = g.jacobians(m.faces(), &x);
        let div = g.divergence(m.faces(), &grads, m.vertex_count());
        for i in 0..m.vertex_count() {
            let mut lx = DVec3::ZERO;
            let col = l.col(i);
            for (&j, &w) in col.row_indices().iter().zip(col.values()) {
                lx += w * x[j];
            }
            assert!((lx - div[i]).length() < 1e-12, "vertex {i}");
        }
    }

    #[test]
    fn positive_semi_definite_on_random_vectors() {
        let m = shapes::bar(7, 5, 0.3, 2.0, true);
        let g = FaceGeometry::new(&m);
        let l = cotan_laplacian(&g, m.faces(), m.vertex_count());
        let mut seed = 7u64;
        for _ in 0..20 {
            let x: Vec<f64> = (0..m.vertex_count())
                .map(|_| {
                    seed = seed
                        .wrapping_mul(6364136223846793005)
                        .wrapping_add(1442695040888963407);
                    (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
                })
                .collect();
            let mut q = 0.0;
            for c in 0..m.vertex_count() {
                let col = l.col(c);
                for (&r, &w) in col.row_indices().iter().zip(col.values()) {
                    q += x[r] * w * x[c];
                }
            }
            assert!(q >= -1e-12);
        }
    }

    #[test]
    fn vertex_without_active_face_has_an_empty_column() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::splat(3.0)];
        let m = TriMesh::try_new(p, vec![[0, 1, 2]]).unwrap();
        let g = FaceGeometry::new(&m);
        let l = cotan_laplacian(&g, m.faces(), m.vertex_count());
        assert_eq!(l.col(3).nnz(), 0);
    }
}
