//! Per-face quantities of a domain mesh: areas, normals, hat-function gradients, Jacobians.

use glam::{DMat3, DVec3};
use psi_mesh::TriMesh;

/// Areas, unit normals and hat-function gradients of every face of a domain mesh.
///
/// For face `T = (i, j, k)` with area `A_T` and unit normal `n_T`, the gradient of the hat
/// function of corner `i` is `∇φ_i = n_T × (p_k − p_j) / (2 A_T)` (and cyclic): the opposite
/// edge turned by 90° in the face plane. The three gradients of a face sum to zero.
///
/// Faces that are degenerate on the domain (see [`TriMesh::degenerate_faces`]) are *inactive*:
/// their area and gradients are stored as zero, so they drop out of every operator built from
/// this geometry (Laplacian, divergence, energy). [`FaceGeometry::inactive_faces`] names them.
#[derive(Debug, Clone)]
pub struct FaceGeometry {
    areas: Vec<f64>,
    normals: Vec<DVec3>,
    gradients: Vec<[DVec3; 3]>,
    inactive: Vec<u32>,
}

impl FaceGeometry {
    /// Computes the per-face quantities of `domain`.
    pub fn new(domain: &TriMesh) -> Self {
        let inactive = domain.degenerate_faces();
        let mut is_inactive = vec![false; domain.face_count()];
        for &f in &inactive {
            is_inactive[f as usize] = true;
        }
        let m = domain.face_count();
        let mut areas = Vec::with_capacity(m);
        let mut normals = Vec::with_capacity(m);
        let mut gradients = Vec::with_capacity(m);
        for (f, &skip) in is_inactive.iter().enumerate() {
            let [pi, pj, pk] = domain.corners(f);
            let cross = domain.face_cross(f);
            let double_area = cross.length();
            if skip {
                areas.push(0.0);
                normals.push(DVec3::ZERO);
                gradients.push([DVec3::ZERO; 3]);
                continue;
            }
            let n = cross / double_area;
            areas.push(0.5 * double_area);
            normals.push(n);
            gradients.push([
                n.cross(pk - pj) / double_area,
                n.cross(pi - pk) / double_area,
                n.cross(pj - pi) / double_area,
            ]);
        }
        Self {
            areas,
            normals,
            gradients,
            inactive,
        }
    }

    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.areas.len()
    }

    /// Area of every face (0 for inactive faces).
    pub fn areas(&self) -> &[f64] {
        &self.areas
    }

    /// Unit normal of every face (zero for inactive faces).
    pub fn normals(&self) -> &[DVec3] {
        &self.normals
    }

    /// Hat-function gradients of the three corners of every face, in corner order.
    pub fn gradients(&self) -> &[[DVec3; 3]] {
        &self.gradients
    }

    /// Faces left out of the energy because they are degenerate on the domain, in increasing
    /// order.
    pub fn inactive_faces(&self) -> &[u32] {
        &self.inactive
    }

    /// True when face `f` takes part in the energy.
    pub fn is_active(&self, f: usize) -> bool {
        self.areas[f] > 0.0
    }

    /// The Jacobian `J_T(X) = Σ_c x_c ⊗ ∇φ_c` of the embedding `positions` on face `f` (row `a`
    /// is the gradient of coordinate `a`). It maps the domain face's edges to the embedding's
    /// edges and the domain normal to zero.
    ///
    /// `corners` are the face's vertex indices, which index `positions`.
    pub fn jacobian(&self, f: usize, corners: [u32; 3], positions: &[DVec3]) -> DMat3 {
        let g = &self.gradients[f];
        let x = corners.map(|c| positions[c as usize]);
        // Column b of Σ x_c ⊗ g_c is Σ x_c g_c[b].
        DMat3::from_cols(
            x[0] * g[0].x + x[1] * g[1].x + x[2] * g[2].x,
            x[0] * g[0].y + x[1] * g[1].y + x[2] * g[2].y,
            x[0] * g[0].z + x[1] * g[1].z + x[2] * g[2].z,
        )
    }

    /// The Jacobians of the embedding `positions` on every face of `faces` (the domain's faces).
    pub fn jacobians(&self, faces: &[[u32; 3]], positions: &[DVec3]) -> Vec<DMat3> {
        faces
            .iter()
            .enumerate()
            .map(|(f, &tri)| self.jacobian(f, tri, positions))
            .collect()
    }

    /// The discrete divergence of a per-face matrix field: `b_i = Σ_{T ∋ i} A_T G_T ∇φ_i|_T`,
    /// one 3-vector per vertex (paper Eq. 4). This is the right-hand side of the Poisson
    /// equation `L X = B` whose solution `X` has face Jacobians closest to `G` in the
    /// area-weighted least-squares sense.
    ///
    /// # Panics
    /// If `fields.len()` is not the face count or a face index is not below `vertex_count`.
    pub fn divergence(
        &self,
        faces: &[[u32; 3]],
        fields: &[DMat3],
        vertex_count: usize,
    ) -> Vec<DVec3> {
        assert_eq!(fields.len(), self.face_count(), "one matrix per face");
        let mut b = vec![DVec3::ZERO; vertex_count];
        for (f, tri) in faces.iter().enumerate() {
            let a = self.areas[f];
            if a == 0.0 {
                continue;
            }
            let g = fields[f] * a;
            for (c, &v) in tri.iter().enumerate() {
                b[v as usize] += g * self.gradients[f][c];
            }
        }
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use psi_mesh::shapes;

    #[test]
    fn gradients_of_a_linear_function_are_constant() {
        let m = shapes::icosphere(2);
        let g = FaceGeometry::new(&m);
        let a = DVec3::new(0.3, -1.2, 2.0);
        for (f, &[i, j, k]) in m.faces().iter().enumerate() {
            let p = m.positions();
            let u = |v: u32| a.dot(p[v as usize]);
            let grad = u(i) * g.gradients()[f][0]
                + u(j) * g.gradients()[f][1]
                + u(k) * g.gradients()[f][2];
            // The gradient of a linear function is its projection onto the face plane.
            let n = g.normals()[f];
            let expect = a - n * a.dot(n);
            assert!(
                (grad - expect).length() < 1e-12,
                "face {f}: {grad} vs {expect}"
            );
            let sum: DVec3 = g.gradients()[f].iter().sum();
            assert!(sum.length() < 1e-12);
        }
    }

    #[test]
    fn jacobian_of_the_domain_itself_projects_onto_the_face() {
        let m = shapes::torus(2.0, 0.7, 12, 8);
        let g = FaceGeometry::new(&m);
        for (f, &tri) in m.faces().iter().enumerate() {
            let j = g.jacobian(f, tri, m.positions());
            let n = g.normals()[f];
            let proj = DMat3::IDENTITY - DMat3::from_cols(n * n.x, n * n.y, n * n.z);
            assert!((j - proj).abs().to_cols_array().iter().all(|d| *d < 1e-12));
        }
    }

    #[test]
    fn degenerate_faces_are_inactive() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(2.0, 0.0, 0.0)];
        let m = TriMesh::try_new(p, vec![[0, 1, 2], [0, 1, 3]]).unwrap();
        let g = FaceGeometry::new(&m);
        assert_eq!(g.inactive_faces(), &[1]);
        assert!(g.is_active(0) && !g.is_active(1));
        assert_eq!(g.areas()[1], 0.0);
    }
}
