//! The correspondence energy of Sumner & Popović (2004), §5, and its sparse least-squares solve.
//!
//! Unknowns, per coordinate: the deformed position of every source vertex on an active face,
//! and one *fourth vertex* per active face, `v4 = v1 + (e1 × e2) / √|e1 × e2|`, which makes the
//! face's affine map a full 3 × 3 matrix, linear in the unknowns: `T = [ṽ2 − ṽ1, ṽ3 − ṽ1,
//! ṽ4 − ṽ1] · V⁻¹` with `V` the same frame of the undeformed face. Row `a` of `T` (coordinate
//! `a`) is `Σ_k x_k g_k` over the face's four unknowns, with constant vectors `g_k` from `V⁻¹`,
//! so the three coordinates share one matrix and differ only in their right-hand sides.
//!
//! Energy terms, each a sum of squares:
//! - smoothness, `w_S Σ ‖T_f − T_h‖²_F` over pairs of faces that share an edge;
//! - identity, `w_I Σ ‖T_f − I‖²_F`;
//! - per-vertex position terms (landmarks, closest points, a tiny pull to the previous
//!   positions), `Σ w_v ‖ṽ_v − c_v‖²`: diagonal entries only.
//!
//! The normal equations `K x = b` (3 right-hand sides) have the same non-zero pattern in every
//! round: the smoothness and identity part of `K` is assembled once, the rounds only add
//! diagonal weights. So the fill-reducing ordering and the symbolic factorization (faer's, AMD)
//! are computed once, and each round is a numeric Cholesky factorization and one solve with
//! three columns.

use faer::dyn_stack::{MemBuffer, MemStack, StackReq};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, LltRef, SymbolicCholesky, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, Mat, Par, Side};
use glam::DMat3;
use psi_mesh::{DVec3, EdgeTopology};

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

/// The assembled system of one source mesh.
pub(crate) struct Deformation {
    /// Per source vertex: its unknown, or [`NONE`].
    vertex_var: Vec<u32>,
    /// Per active face: the source face index.
    faces: Vec<u32>,
    /// Per active face: its unknowns (three corners, then its fourth vertex).
    face_vars: Vec<[u32; 4]>,
    /// Number of unknowns per coordinate.
    unknowns: usize,
    col_ptr: Vec<usize>,
    row_idx: Vec<usize>,
    /// The smoothness and identity part of `K`, lower triangle.
    base: Vec<f64>,
    /// Index of each unknown's diagonal entry in the values.
    diagonal: Vec<usize>,
    /// The identity term's right-hand side, per unknown (one component per coordinate).
    identity_rhs: Vec<DVec3>,
    symbolic: SymbolicCholesky<usize>,
    factor: Vec<f64>,
    /// The diagonal weights `factor` was computed with, if any.
    factored: Option<Vec<f64>>,
    values: Vec<f64>,
    par: Par,
}

impl Deformation {
    /// Assembles the system for the source with vertex positions `positions` (already aligned
    /// to the target) and faces `faces`, of which `active[f]` take part (the others are
    /// degenerate). `weights` are `(w_S, w_I)`.
    pub fn new(
        positions: &[DVec3],
        faces: &[[u32; 3]],
        active: &[bool],
        (smoothness, identity): (f64, f64),
        par: Par,
    ) -> Result<Self, SystemError> {
        let mut vertex_var = vec![NONE; positions.len()];
        for (tri, _) in faces.iter().zip(active).filter(|(_, a)| **a) {
            for &v in tri {
                vertex_var[v as usize] = 0;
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
        let mut face_list = Vec::new();
        let mut face_vars = Vec::new();
        let mut coefficients = Vec::new();
        for (f, tri) in faces.iter().enumerate() {
            if !active[f] {
                continue;
            }
            active_index[f] = face_list.len() as u32;
            face_list.push(f as u32);
            let [a, b, c] = tri.map(|v| vertex_var[v as usize]);
            face_vars.push([a, b, c, unknowns]);
            unknowns += 1;
            let inverse = frame(tri.map(|v| positions[v as usize])).inverse();
            let rows = [inverse.row(0), inverse.row(1), inverse.row(2)];
            coefficients.push([-(rows[0] + rows[1] + rows[2]), rows[0], rows[1], rows[2]]);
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
        let unknowns = unknowns as usize;
        let terms = Terms {
            face_vars: &face_vars,
            coefficients: &coefficients,
            pairs: &pairs,
            weights: (smoothness, identity),
        };
        let (col_ptr, row_idx) = terms.pattern(unknowns);
        let mut base = vec![0.0; row_idx.len()];
        terms.for_each(|vars, coeffs, weight| {
            for (i, &vi) in vars.iter().enumerate() {
                for (j, &vj) in vars.iter().enumerate() {
                    if vi < vj {
                        continue;
                    }
                    let (col, row) = (vj as usize, vi as usize);
                    let column = &row_idx[col_ptr[col]..col_ptr[col + 1]];
                    let at = column
                        .binary_search(&row)
                        .expect("the pattern holds every coupled pair");
                    base[col_ptr[col] + at] += weight * coeffs[i].dot(coeffs[j]);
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
        let mut identity_rhs = vec![DVec3::ZERO; unknowns];
        for (vars, g) in face_vars.iter().zip(&coefficients) {
            for k in 0..4 {
                identity_rhs[vars[k] as usize] += identity * g[k];
            }
        }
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
            faces: face_list,
            face_vars,
            unknowns,
            values: vec![0.0; base.len()],
            col_ptr,
            row_idx,
            base,
            diagonal,
            identity_rhs,
            symbolic,
            factor,
            factored: None,
            par,
        })
    }

    /// Number of unknowns per coordinate.
    pub fn unknowns(&self) -> usize {
        self.unknowns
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
        &self.faces
    }

    /// The starting values of the unknowns: the vertices where they are, each fourth vertex
    /// off its face as in the module documentation.
    pub fn initial(&self, positions: &[DVec3], faces: &[[u32; 3]]) -> Vec<DVec3> {
        let mut x = vec![DVec3::ZERO; self.unknowns];
        for (v, &var) in self.vertex_var.iter().enumerate() {
            if var != NONE {
                x[var as usize] = positions[v];
            }
        }
        for (i, &f) in self.faces.iter().enumerate() {
            let corners = faces[f as usize].map(|v| positions[v as usize]);
            x[self.face_vars[i][3] as usize] = corners[0] + frame(corners).z_axis;
        }
        x
    }

    /// Solves one round: `K` plus `weights[u]` on each unknown's diagonal, with right-hand side
    /// the identity term plus `targets[u]` (already multiplied by the weight). Returns the
    /// positions of all unknowns. The numeric factorization is redone only when `weights`
    /// differ from the previous round's (a round that repeats the weight and matches the same
    /// vertices costs one solve).
    pub fn solve(&mut self, weights: &[f64], targets: &[DVec3]) -> Result<Vec<DVec3>, SystemError> {
        let n = self.unknowns;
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
        let mut rhs = Mat::<f64>::from_fn(n, 3, |u, a| {
            (self.identity_rhs[u] + targets[u]).to_array()[a]
        });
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

    /// Per active face, whether the solved affine map `T` reverses orientation (`det T ≤ 0`):
    /// the face turned over against the way its neighbourhood carries the source.
    pub fn flipped(&self, x: &[DVec3]) -> Vec<bool> {
        self.face_vars
            .iter()
            .map(|vars| {
                let [a, b, c, q] = vars.map(|v| x[v as usize]);
                (q - a).dot((b - a).cross(c - a)) <= 0.0
            })
            .collect()
    }
}

/// `V = [e1, e2, (e1 × e2) / √|e1 × e2|]` of a face.
fn frame([a, b, c]: [DVec3; 3]) -> DMat3 {
    let (e1, e2) = (b - a, c - a);
    let cross = e1.cross(e2);
    DMat3::from_cols(e1, e2, cross / cross.length().sqrt())
}

/// The energy's terms: one identity term per active face and one smoothness term per pair.
struct Terms<'a> {
    face_vars: &'a [[u32; 4]],
    coefficients: &'a [[DVec3; 4]],
    pairs: &'a [[u32; 2]],
    weights: (f64, f64),
}

impl Terms<'_> {
    /// Calls `visit(unknowns, coefficient vectors, weight)` for every term; a smoothness term's
    /// unknowns are those of both faces, shared ones merged (coefficients `g_f − g_h`).
    fn for_each(&self, mut visit: impl FnMut(&[u32], &[DVec3], f64)) {
        let (smoothness, identity) = self.weights;
        for (vars, g) in self.face_vars.iter().zip(self.coefficients) {
            visit(vars, g, identity);
        }
        let mut vars = Vec::with_capacity(8);
        let mut coeffs = Vec::with_capacity(8);
        for &[f, h] in self.pairs {
            vars.clear();
            coeffs.clear();
            let (f, h) = (f as usize, h as usize);
            vars.extend_from_slice(&self.face_vars[f]);
            coeffs.extend_from_slice(&self.coefficients[f]);
            for (k, &v) in self.face_vars[h].iter().enumerate() {
                let g = -self.coefficients[h][k];
                match vars.iter().position(|&u| u == v) {
                    Some(i) => coeffs[i] += g,
                    None => {
                        vars.push(v);
                        coeffs.push(g);
                    }
                }
            }
            visit(&vars, &coeffs, smoothness);
        }
    }

    /// The lower-triangular pattern of `K` (compressed columns, rows sorted): an entry for
    /// every pair of unknowns that share a term.
    fn pattern(&self, unknowns: usize) -> (Vec<usize>, Vec<usize>) {
        // Unknown → terms, then each column is the union of its terms' unknowns below it.
        let mut count = vec![0usize; unknowns + 1];
        self.for_each(|vars, _, _| {
            for &v in vars {
                count[v as usize + 1] += 1;
            }
        });
        for i in 0..unknowns {
            count[i + 1] += count[i];
        }
        let mut fill = count.clone();
        let mut incidence = vec![0u32; count[unknowns]];
        let mut term = 0u32;
        self.for_each(|vars, _, _| {
            for &v in vars {
                incidence[fill[v as usize]] = term;
                fill[v as usize] += 1;
            }
            term += 1;
        });
        let mut term_vars: Vec<[u32; 8]> = Vec::with_capacity(term as usize);
        self.for_each(|vars, _, _| {
            let mut t = [NONE; 8];
            t[..vars.len()].copy_from_slice(vars);
            term_vars.push(t);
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
