//! The correspondence energy of Sumner & Popović (2004), §5, with the vertices as the only
//! unknowns, and its sparse least-squares solve.
//!
//! Each active face `T` gets the deformation gradient
//! `J_T(X) = Σ_c x_c ⊗ ∇φ_c + d_T ⊗ n_T`: the hat-function gradients `∇φ_c` and unit normal
//! `n_T` of the aligned source face (psi-ops' [`FaceGeometry`]) carry the face's edges, and the
//! *normal column* `d_T` says where the source normal goes. Sumner & Popović make that column
//! an unknown (a fourth vertex per face, so three unknowns per source vertex). Here it is
//! taken from the previous round's positions: the deformed face's unit normal scaled by
//! `√(A'_T / A_T)` (where Sumner's fourth vertex lies when the face's map is a rotation and a
//! stretch; the aligned source's own normal in the first round). So `J_T` is exactly `R` for a
//! rigid motion `R`, row `a` of `J_T` (coordinate `a`) is `Σ_c x_c[a] ∇φ_c` plus a constant,
//! and the three coordinates share one matrix whose unknowns are the vertices alone.
//!
//! Energy terms, each a sum of squares:
//! - smoothness, `w_S Σ ‖J_T − J_U‖²_F` over pairs of faces that share an edge (it couples the
//!   four vertices of the pair: the matrix has a 2-ring stencil);
//! - identity, `w_I Σ ‖J_T − I‖²_F`;
//! - per-vertex position terms (landmarks, closest points, a tiny pull to the previous
//!   positions), `Σ w_v ‖ṽ_v − c_v‖²`: diagonal entries only.
//!
//! The normal columns enter only the right-hand side. So the smoothness and identity part of
//! the normal equations' matrix `K` is assembled once, and the rounds only add diagonal
//! weights: the fill-reducing ordering and the symbolic factorization (faer's, AMD) are
//! computed once, and each round is a numeric Cholesky factorization (none when the diagonal
//! weights repeat) and one solve with three columns.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, Mat, Par, Side};
use psi_mesh::{DVec3, EdgeTopology};
use psi_ops::FaceGeometry;

/// Marks a vertex that is not an unknown (on no active face).
const NONE: u32 = u32::MAX;

/// Why a round's solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SystemError {
    /// Memory for the factorization could not be allocated.
    #[error("out of memory for the fit's factorization ({0})")]
    OutOfMemory(String),
    /// The factorization met a non-positive pivot.
    #[error("the fit's normal equations are not numerically positive definite (pivot {0})")]
    NotPositiveDefinite(usize),
    /// The solve gave a value that is not finite.
    #[error("the fit's solve gave a non-finite position")]
    NonFinite,
}

/// One active face of the source: its unknowns and its aligned geometry.
struct Face {
    /// The unknowns of its corners.
    vars: [u32; 3],
    /// The hat-function gradients of its corners on the aligned source.
    gradients: [DVec3; 3],
    /// Its unit normal on the aligned source.
    normal: DVec3,
    /// Twice its area on the aligned source.
    double_area: f64,
}

/// The energy's terms over the active faces.
struct Energy {
    /// Per active face.
    faces: Vec<Face>,
    /// Pairs of active faces that share an edge (indices into `faces`).
    pairs: Vec<[u32; 2]>,
    /// `(w_S, w_I)`.
    weights: (f64, f64),
    /// Number of unknowns per coordinate.
    unknowns: usize,
}

/// The assembled system of one source mesh.
pub(crate) struct Deformation {
    /// Per source vertex: its unknown, or [`NONE`].
    vertex_var: Vec<u32>,
    /// Per active face: the source face index.
    face_ids: Vec<u32>,
    energy: Energy,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// The smoothness and identity part of `K`, lower triangle.
    base: Vec<f64>,
    /// Index of each unknown's diagonal entry in the values.
    diagonal: Vec<usize>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    /// The diagonal weights `factor` was computed with, if any.
    factored: Option<Vec<f64>>,
    values: Vec<f64>,
    par: Par,
}

impl Deformation {
    /// Assembles the system for the source with faces `faces` and the per-face geometry
    /// `geometry` of its aligned positions; the faces that geometry marks inactive (degenerate)
    /// take no part. `weights` are `(w_S, w_I)`.
    pub fn new(
        vertex_count: usize,
        faces: &[[u32; 3]],
        geometry: &FaceGeometry,
        weights: (f64, f64),
        par: Par,
    ) -> Result<Self, SystemError> {
        let mut vertex_var = vec![NONE; vertex_count];
        for (f, tri) in faces.iter().enumerate() {
            if geometry.is_active(f) {
                for &v in tri {
                    vertex_var[v as usize] = 0;
                }
            }
        }
        let mut unknowns = 0u32;
        for var in &mut vertex_var {
            if *var == 0 {
                *var = unknowns;
                unknowns += 1;
            }
        }
        let mut active_index = vec![NONE; faces.len()];
        let mut face_ids = Vec::new();
        let mut active = Vec::new();
        for (f, tri) in faces.iter().enumerate() {
            if !geometry.is_active(f) {
                continue;
            }
            active_index[f] = face_ids.len() as u32;
            face_ids.push(f as u32);
            active.push(Face {
                vars: tri.map(|v| vertex_var[v as usize]),
                gradients: geometry.gradients()[f],
                normal: geometry.normals()[f],
                double_area: 2.0 * geometry.areas()[f],
            });
        }
        let mut pairs = Vec::new();
        for edge in EdgeTopology::new(faces).edges() {
            let around: Vec<u32> = edge
                .faces
                .iter()
                .map(|&f| active_index[f as usize])
                .filter(|&i| i != NONE)
                .collect();
            for (i, &f) in around.iter().enumerate() {
                for &h in &around[i + 1..] {
                    pairs.push([f, h]);
                }
            }
        }
        let energy = Energy {
            faces: active,
            pairs,
            weights,
            unknowns: unknowns as usize,
        };
        let unknowns = energy.unknowns;
        let (col_ptr, row_idx) = energy.pattern();
        let mut base = vec![0.0; row_idx.len()];
        energy.for_each_term(|term| {
            for (i, &vi) in term.vars.iter().enumerate() {
                for (j, &vj) in term.vars.iter().enumerate() {
                    if vi < vj {
                        continue;
                    }
                    let (col, row) = (vj as usize, vi as usize);
                    let column = &row_idx[col_ptr[col]..col_ptr[col + 1]];
                    let at = column
                        .binary_search(&row)
                        .expect("the pattern holds every coupled pair");
                    base[col_ptr[col] + at] += term.weight * term.coeffs[i].dot(term.coeffs[j]);
                }
            }
        });
        let diagonal: Vec<usize> = (0..unknowns)
            .map(|c| {
                let column = &row_idx[col_ptr[c]..col_ptr[c + 1]];
                col_ptr[c]
                    + column
                        .binary_search(&c)
                        .expect("every unknown is on a term")
            })
            .collect();
        let structure =
            SymbolicSparseColMatRef::new_checked(unknowns, unknowns, &col_ptr, None, &row_idx);
        let symbolic = factorize_symbolic_cholesky(
            structure,
            Side::Lower,
            SymmetricOrdering::Amd,
            CholeskySymbolicParams::default(),
        )
        .map_err(|e| SystemError::OutOfMemory(format!("{e:?}")))?;
        let mut factor = Vec::new();
        factor
            .try_reserve_exact(symbolic.len_val())
            .map_err(|e| SystemError::OutOfMemory(e.to_string()))?;
        factor.resize(symbolic.len_val(), 0.0);
        Ok(Self {
            vertex_var,
            face_ids,
            energy,
            values: vec![0.0; base.len()],
            col_ptr,
            row_idx,
            base,
            diagonal,
            symbolic,
            factor,
            factored: None,
            par,
        })
    }

    /// Number of unknowns per coordinate.
    pub fn unknowns(&self) -> usize {
        self.energy.unknowns
    }

    /// Non-zeros of the Cholesky factor.
    pub fn factor_nonzeros(&self) -> usize {
        self.factor.len()
    }

    /// The unknown of source vertex `v`, if it has one.
    pub fn vertex_var(&self, v: usize) -> Option<usize> {
        let var = self.vertex_var[v];
        (var != NONE).then_some(var as usize)
    }

    /// The source faces that take part, in order.
    pub fn active_faces(&self) -> &[u32] {
        &self.face_ids
    }

    /// Per active face, the normal column `d_T` of its deformation gradient for the unknowns'
    /// positions `x`: the deformed unit normal scaled by `√(A'_T / A_T)`, zero for a face that
    /// collapsed.
    pub fn normal_columns(&self, x: &[DVec3]) -> Vec<DVec3> {
        self.energy.normal_columns(x)
    }

    /// Solves one round: `K` plus `weights[u]` on each unknown's diagonal, with the normal
    /// columns `columns` (one per active face, see [`Self::normal_columns`]) and the position
    /// terms' right-hand side `targets[u]` (already multiplied by the weight). Returns the
    /// positions of all unknowns. The numeric factorization is redone only when `weights`
    /// differ from the previous round's.
    pub fn solve(
        &mut self,
        columns: &[DVec3],
        weights: &[f64],
        targets: &[DVec3],
    ) -> Result<Vec<DVec3>, SystemError> {
        let n = self.energy.unknowns;
        let scratch = StackReq::any_of(&[
            self.symbolic
                .factorize_numeric_llt_scratch::<f64>(self.par, Default::default()),
            self.symbolic.solve_in_place_scratch::<f64>(3, self.par),
        ]);
        let mut buffer =
            MemBuffer::try_new(scratch).map_err(|e| SystemError::OutOfMemory(format!("{e:?}")))?;
        let stack = MemStack::new(&mut buffer);
        if self.factored.as_deref() != Some(weights) {
            self.factored = None;
            self.values.copy_from_slice(&self.base);
            for (u, &w) in weights.iter().enumerate() {
                self.values[self.diagonal[u]] += w;
            }
            let structure =
                SymbolicSparseColMatRef::new_checked(n, n, &self.col_ptr, None, &self.row_idx);
            let matrix = SparseColMatRef::new(structure, &self.values);
            self.symbolic
                .factorize_numeric_llt(
                    &mut self.factor,
                    matrix,
                    Side::Lower,
                    LltRegularization::default(),
                    self.par,
                    stack,
                    Default::default(),
                )
                .map_err(|e| match e {
                    LltError::NonPositivePivot { index } => SystemError::NotPositiveDefinite(index),
                })?;
            self.factored = Some(weights.to_vec());
        }
        let rhs = self.energy.rhs(columns);
        let mut rhs = Mat::<f64>::from_fn(n, 3, |u, a| (rhs[u] + targets[u]).to_array()[a]);
        let llt = LltRef::new(&self.symbolic, &self.factor);
        llt.solve_in_place_with_conj(Conj::No, rhs.as_mut(), self.par, stack);
        let x: Vec<DVec3> = (0..n)
            .map(|u| DVec3::new(rhs[(u, 0)], rhs[(u, 1)], rhs[(u, 2)]))
            .collect();
        if x.iter().all(|p| p.is_finite()) {
            Ok(x)
        } else {
            Err(SystemError::NonFinite)
        }
    }

    /// Per active face, whether it turned over: its deformed normal points away from where the
    /// maps of its edge neighbours (with their normal columns from the same positions) carry
    /// its source normal, `(e1' × e2') · Σ_U J_U n_T ≤ 0`. A face without neighbours never
    /// counts.
    pub fn flipped(&self, x: &[DVec3]) -> Vec<bool> {
        self.energy.flipped(x)
    }
}

impl Energy {
    /// See [`Deformation::normal_columns`].
    fn normal_columns(&self, x: &[DVec3]) -> Vec<DVec3> {
        self.faces
            .iter()
            .map(|face| {
                let [a, b, c] = face.vars.map(|v| x[v as usize]);
                let cross = (b - a).cross(c - a);
                let scale = (cross.length() * face.double_area).sqrt();
                if scale > 0.0 {
                    cross / scale
                } else {
                    DVec3::ZERO
                }
            })
            .collect()
    }

    /// The smoothness and identity terms' right-hand side for the normal columns `columns`:
    /// a term `w Σ_a ‖Σ_k x_k[a] c_k + C_a‖²` contributes `−w C c_k` to unknown `k`.
    fn rhs(&self, columns: &[DVec3]) -> Vec<DVec3> {
        let mut rhs = vec![DVec3::ZERO; self.unknowns];
        self.for_each_term(|term| {
            for (&v, &c) in term.vars.iter().zip(term.coeffs) {
                let mut constant = DVec3::ZERO;
                for &(face, sign) in term.faces {
                    constant +=
                        sign * c.dot(self.faces[face as usize].normal) * columns[face as usize];
                }
                if term.identity {
                    constant -= c;
                }
                rhs[v as usize] -= term.weight * constant;
            }
        });
        rhs
    }

    /// See [`Deformation::flipped`].
    fn flipped(&self, x: &[DVec3]) -> Vec<bool> {
        let columns = self.normal_columns(x);
        // J_U n for face U and a unit vector n.
        let carry = |from: usize, normal: DVec3| -> DVec3 {
            let face = &self.faces[from];
            let mut image = columns[from] * face.normal.dot(normal);
            for (&v, g) in face.vars.iter().zip(&face.gradients) {
                image += x[v as usize] * g.dot(normal);
            }
            image
        };
        let mut carried = vec![DVec3::ZERO; self.faces.len()];
        for &[t, u] in &self.pairs {
            let (t, u) = (t as usize, u as usize);
            carried[t] += carry(u, self.faces[t].normal);
            carried[u] += carry(t, self.faces[u].normal);
        }
        self.faces
            .iter()
            .zip(&carried)
            .map(|(face, &carried)| {
                let [a, b, c] = face.vars.map(|v| x[v as usize]);
                carried != DVec3::ZERO && (b - a).cross(c - a).dot(carried) <= 0.0
            })
            .collect()
    }

    /// Calls `visit` for every term: one identity term per active face and one smoothness term
    /// per pair; a smoothness term's unknowns are those of both faces, shared ones merged
    /// (coefficients `∇φ^T_c − ∇φ^U_c`).
    fn for_each_term(&self, mut visit: impl FnMut(&Term<'_>)) {
        let (smoothness, identity) = self.weights;
        for (i, face) in self.faces.iter().enumerate() {
            visit(&Term {
                vars: &face.vars,
                coeffs: &face.gradients,
                faces: &[(i as u32, 1.0)],
                identity: true,
                weight: identity,
            });
        }
        let mut vars = Vec::with_capacity(6);
        let mut coeffs = Vec::with_capacity(6);
        for &[t, u] in &self.pairs {
            vars.clear();
            coeffs.clear();
            let (first, second) = (&self.faces[t as usize], &self.faces[u as usize]);
            vars.extend_from_slice(&first.vars);
            coeffs.extend_from_slice(&first.gradients);
            for (&v, &g) in second.vars.iter().zip(&second.gradients) {
                match vars.iter().position(|&w| w == v) {
                    Some(i) => coeffs[i] -= g,
                    None => {
                        vars.push(v);
                        coeffs.push(-g);
                    }
                }
            }
            visit(&Term {
                vars: &vars,
                coeffs: &coeffs,
                faces: &[(t, 1.0), (u, -1.0)],
                identity: false,
                weight: smoothness,
            });
        }
    }

    /// The lower-triangular pattern of `K` (compressed columns, rows sorted): an entry for
    /// every pair of unknowns that share a term.
    fn pattern(&self) -> (Vec<usize>, Vec<usize>) {
        let unknowns = self.unknowns;
        // Unknown → terms, then each column is the union of its terms' unknowns below it.
        let mut count = vec![0usize; unknowns + 1];
        self.for_each_term(|term| {
            for &v in term.vars {
                count[v as usize + 1] += 1;
            }
        });
        for i in 0..unknowns {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut incidence = vec![0u32; count[unknowns]];
        let mut term_vars: Vec<[u32; 6]> = Vec::new();
        self.for_each_term(|term| {
            let index = term_vars.len() as u32;
            let mut t = [NONE; 6];
            t[..term.vars.len()].copy_from_slice(term.vars);
            term_vars.push(t);
            for &v in term.vars {
                incidence[fill[v as usize]] = index;
                fill[v as usize] += 1;
            }
        });
        let mut col_ptr = Vec::with_capacity(unknowns + 1);
        let mut row_idx = Vec::new();
        col_ptr.push(0);
        let mut column = Vec::new();
        for c in 0..unknowns {
            column.clear();
            for &t in &incidence[count[c]..count[c + 1]] {
                column.extend(
                    term_vars[t as usize]
                        .iter()
                        .filter(|&&v| v != NONE && v as usize >= c)
                        .map(|&v| v as usize),
                );
            }
            column.sort_unstable();
            column.dedup();
            row_idx.extend_from_slice(&column);
            col_ptr.push(row_idx.len());
        }
        (col_ptr, row_idx)
    }
}

/// One term of the energy, `weight Σ_a ‖Σ_k x_k[a] coeffs_k + C_a‖²` with the constant
/// `C = Σ_(f, s) s d_f ⊗ n_f` over `faces`, minus `I` for an identity term.
struct Term<'a> {
    vars: &'a [u32],
    coeffs: &'a [DVec3],
    faces: &'a [(u32, f64)],
    identity: bool,
    weight: f64,
}
