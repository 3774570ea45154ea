//! The Poisson solver: factor once per domain mesh, then solve many right-hand sides.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::supernodal::SymbolicSupernodalCholesky;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Par, Side};
use glam::DVec3;
use nalgebra_sparse::CscMatrix;
use psi_mesh::{Components, TriMesh};

use crate::{FaceGeometry, cotan_laplacian};

/// How the linear systems are solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolverKind {
    /// Sparse Cholesky with a fill-reducing (AMD) ordering, factored once; every solve is two
    /// triangular sweeps. The default.
    Cholesky,
    /// Jacobi-preconditioned conjugate gradient, for meshes whose factor would not fit in memory.
    /// Iterates until every vertex's Jacobi-scaled residual `|r_i| / L_ii` (a length) is at most
    /// `tolerance` times the bounding-box diagonal of the domain mesh.
    ConjugateGradient {
        /// Stopping tolerance, relative to the bounding-box diagonal.
        tolerance: f64,
        /// Iteration cap; reaching it is an error.
        max_iterations: usize,
    },
}

/// Why a [`PoissonSolver`] could not be built or a solve failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SolveError {
    /// An anchor names a vertex the domain does not have.
    #[error("anchor vertex {vertex} is out of range (the domain has {vertex_count} vertices)")]
    AnchorOutOfRange {
        /// The anchor as given.
        vertex: u32,
        /// Number of vertices of the domain.
        vertex_count: usize,
    },
    /// The Cholesky factorization met a non-positive pivot: the reduced Laplacian is not
    /// numerically positive definite (nearly degenerate faces on the domain mesh).
    #[error(
        "the Laplacian of the domain mesh is not numerically positive definite \
         (pivot {index}); the domain has nearly degenerate faces"
    )]
    NotPositiveDefinite {
        /// Index of the failing pivot in the reduced, permuted system.
        index: usize,
    },
    /// Memory for the factorization could not be allocated.
    #[error("out of memory while factoring the Laplacian ({0})")]
    OutOfMemory(String),
    /// Conjugate gradient did not reach the tolerance.
    #[error(
        "conjugate gradient stopped after {iterations} iterations with residual {residual:e} \
         (wanted {wanted:e})"
    )]
    NotConverged {
        /// Iterations made.
        iterations: usize,
        /// Jacobi-scaled residual reached (a length).
        residual: f64,
        /// Residual asked for (a length).
        wanted: f64,
    },
}

/// What a solve achieved.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SolveStats {
    /// Largest Jacobi-scaled residual `|b − L x|_i / L_ii` over the free vertices and the
    /// columns solved: a length, to compare with the bounding-box diagonal.
    pub residual: f64,
    /// Conjugate-gradient iterations (summed over the columns); 0 for Cholesky.
    pub iterations: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Role {
    /// Unknown of the reduced system, with its index there.
    Free(u32),
    /// Kept at the value the caller supplies (an anchor or an automatic pin), with its index
    /// among the fixed vertices.
    Fixed(u32),
    /// On no active face: not part of the system at all.
    Unused,
}

#[derive(Debug)]
enum Backend {
    Cholesky(Box<Factor>),
    Cg {
        tolerance: f64,
        max_iterations: usize,
    },
}

/// The Poisson solver of a domain mesh, in the precompute/solve shape of libigl's
/// `min_quad_with_fixed`: [`PoissonSolver::new`] assembles the cotangent Laplacian `L` and
/// factors it once; [`PoissonSolver::solve`] then solves `L X = B` for any number of
/// right-hand-side columns, with some vertices held at given values.
///
/// **Fixed vertices.** The energy ignores translation, so every connected component of the
/// active faces needs at least one vertex with a given value. Components that contain an
/// *anchor* (a vertex named at construction) are held by their anchors. Every other component is
/// *pinned* at its lowest vertex ([`PoissonSolver::pins`]); the caller translates such a
/// component afterwards (the barycenter rule), which makes the result independent of the pinned
/// vertex. Vertices on no active face (unreferenced, or only on degenerate faces) are not part of
/// the system: [`PoissonSolver::solve`] leaves their values as given.
///
/// The solver is `Send + Sync`; [`PoissonSolver::solve`] takes `&self`, so frames can be solved
/// from many threads at once. It always runs single-threaded inside (the pipeline runs frames on
/// worker threads), and it is deterministic: the same input gives the same bits.
#[derive(Debug)]
pub struct PoissonSolver {
    n: usize,
    diagonal: f64,
    role: Vec<Role>,
    free: Vec<u32>,
    fixed: Vec<u32>,
    pins: Vec<u32>,
    components: Components,
    /// Whether each component holds an anchor.
    anchored: Vec<bool>,
    l_ff: CscMatrix<f64>,
    l_fa: CscMatrix<f64>,
    diag_ff: Vec<f64>,
    backend: Backend,
}

impl PoissonSolver {
    /// Assembles and factors the Poisson system of `domain` (whose per-face quantities are
    /// `geometry`), holding `anchors` fixed and pinning one vertex in every component without an
    /// anchor.
    pub fn new(
        domain: &TriMesh,
        geometry: &FaceGeometry,
        anchors: &[u32],
        kind: SolverKind,
    ) -> Result<Self, SolveError> {
        let n = domain.vertex_count();
        if let Some(&vertex) = anchors.iter().find(|&&a| a as usize >= n) {
            return Err(SolveError::AnchorOutOfRange {
                vertex,
                vertex_count: n,
            });
        }
        let active: Vec<[u32; 3]> = domain
            .faces()
            .iter()
            .enumerate()
            .filter(|(f, _)| geometry.is_active(*f))
            .map(|(_, t)| *t)
            .collect();
        let components = Components::new(n, &active);
        let mut anchored = vec![false; components.count()];
        let mut is_fixed = vec![false; n];
        for &a in anchors {
            if !components.is_isolated(a as usize) {
                anchored[components.labels()[a as usize] as usize] = true;
                is_fixed[a as usize] = true;
            }
        }
        let pins: Vec<u32> = components
            .representatives()
            .into_iter()
            .filter(|&v| !anchored[components.labels()[v as usize] as usize])
            .collect();
        for &p in &pins {
            is_fixed[p as usize] = true;
        }
        let mut role = Vec::with_capacity(n);
        let (mut free, mut fixed) = (Vec::new(), Vec::new());
        for v in 0..n {
            role.push(if components.is_isolated(v) {
                Role::Unused
            } else if is_fixed[v] {
                fixed.push(v as u32);
                Role::Fixed(fixed.len() as u32 - 1)
            } else {
                free.push(v as u32);
                Role::Free(free.len() as u32 - 1)
            });
        }
        let l = cotan_laplacian(geometry, domain.faces(), n);
        let (l_ff, l_fa) = split(&l, &role, free.len(), fixed.len());
        drop(l);
        let diag_ff: Vec<f64> = (0..free.len())
            .map(|c| l_ff.get_entry(c, c).map_or(0.0, |e| e.into_value()))
            .collect();
        let backend = match kind {
            SolverKind::Cholesky => Backend::Cholesky(Box::new(Factor::new(&l_ff)?)),
            SolverKind::ConjugateGradient {
                tolerance,
                max_iterations,
            } => Backend::Cg {
                tolerance,
                max_iterations,
            },
        };
        Ok(Self {
            n,
            diagonal: domain.bbox_diagonal(),
            role,
            free,
            fixed,
            pins,
            components,
            anchored,
            l_ff,
            l_fa,
            diag_ff,
            backend,
        })
    }

    /// Number of vertices of the domain.
    pub fn vertex_count(&self) -> usize {
        self.n
    }

    /// Connected components of the active faces (vertices on no active face are components of
    /// their own, see [`Components::is_isolated`]).
    pub fn components(&self) -> &Components {
        &self.components
    }

    /// True when component `c` holds an anchor (so it must not be translated afterwards).
    pub fn is_anchored(&self, c: usize) -> bool {
        self.anchored[c]
    }

    /// The automatically pinned vertices, one per component without an anchor.
    pub fn pins(&self) -> &[u32] {
        &self.pins
    }

    /// True when vertex `v` is on at least one active face (so the solve computes it, or holds it
    /// as an anchor or pin).
    pub fn is_used(&self, v: usize) -> bool {
        self.role[v] != Role::Unused
    }

    /// True when vertex `v` is an unknown of the solve (neither fixed nor unused).
    pub fn is_free(&self, v: usize) -> bool {
        matches!(self.role[v], Role::Free(_))
    }

    /// Number of unknowns of the reduced system.
    pub fn unknowns(&self) -> usize {
        self.free.len()
    }

    /// Stored entries of the Cholesky factor (0 for conjugate gradient).
    pub fn factor_nonzeros(&self) -> usize {
        match &self.backend {
            Backend::Cholesky(factor) => factor.values.len(),
            Backend::Cg { .. } => 0,
        }
    }

    /// Solves `L X = B` for several frames at once.
    ///
    /// `b[f]` is frame `f`'s right-hand side, one 3-vector per vertex: the divergence of its
    /// target gradient field ([`FaceGeometry::divergence`]). On input `x[f]` holds the values of
    /// the fixed vertices (anchors and pins) and, for conjugate gradient, the starting guess of
    /// the free ones (a warm start, e.g. the previous frame). On return the free vertices hold the
    /// solution; fixed and unused vertices are left as given. Returns what each frame's solve
    /// achieved.
    ///
    /// With Cholesky, frames are solved [`FRAMES_PER_PANEL`] at a time in one pass over the
    /// factor, and each frame's result is the same bits whether it is solved alone or with
    /// others.
    ///
    /// # Panics
    /// If `b` and `x` differ in length or a frame does not have one value per vertex.
    pub fn solve(
        &self,
        b: &[Vec<DVec3>],
        x: &mut [Vec<DVec3>],
    ) -> Result<Vec<SolveStats>, SolveError> {
        assert_eq!(b.len(), x.len(), "one solution per right-hand side");
        for (bf, xf) in b.iter().zip(x.iter()) {
            assert_eq!(bf.len(), self.n, "b must have one value per vertex");
            assert_eq!(xf.len(), self.n, "x must have one value per vertex");
        }
        let mut stats = Vec::with_capacity(b.len());
        match &self.backend {
            Backend::Cholesky(factor) => {
                for (bs, xs) in b
                    .chunks(FRAMES_PER_PANEL)
                    .zip(x.chunks_mut(FRAMES_PER_PANEL))
                {
                    stats.extend(match bs.len() {
                        1 => self.solve_panel::<3>(factor, bs, xs),
                        2 => self.solve_panel::<6>(factor, bs, xs),
                        3 => self.solve_panel::<9>(factor, bs, xs),
                        _ => self.solve_panel::<{ 3 * FRAMES_PER_PANEL }>(factor, bs, xs),
                    });
                }
            }
            Backend::Cg {
                tolerance,
                max_iterations,
            } => {
                let wanted = tolerance * self.diagonal;
                for (bf, xf) in b.iter().zip(x.iter_mut()) {
                    let mut frame = SolveStats::default();
                    for c in 0..3 {
                        let mut rhs: Vec<f64> =
                            self.free.iter().map(|&v| bf[v as usize][c]).collect();
                        for (a, &v) in self.fixed.iter().enumerate() {
                            let lc = self.l_fa.col(a);
                            for (&i, &w) in lc.row_indices().iter().zip(lc.values()) {
                                rhs[i] -= w * xf[v as usize][c];
                            }
                        }
                        let mut sol: Vec<f64> =
                            self.free.iter().map(|&v| xf[v as usize][c]).collect();
                        let (iterations, residual) =
                            self.conjugate_gradient(&rhs, &mut sol, wanted, *max_iterations);
                        if residual > wanted {
                            return Err(SolveError::NotConverged {
                                iterations,
                                residual,
                                wanted,
                            });
                        }
                        for (i, &v) in self.free.iter().enumerate() {
                            xf[v as usize][c] = sol[i];
                        }
                        frame.iterations += iterations;
                        frame.residual = frame.residual.max(residual);
                    }
                    stats.push(frame);
                }
            }
        }
        Ok(stats)
    }

    /// Solves up to [`FRAMES_PER_PANEL`] frames as one row-major panel of `W = 3 · frames`
    /// columns in the factor's order.
    fn solve_panel<const W: usize>(
        &self,
        factor: &Factor,
        b: &[Vec<DVec3>],
        x: &mut [Vec<DVec3>],
    ) -> Vec<SolveStats> {
        let nf = self.free.len();
        let mut panel = vec![[0.0; W]; nf];
        for (i, &v) in self.free.iter().enumerate() {
            let row = &mut panel[factor.position[i]];
            for (f, bf) in b.iter().enumerate() {
                row[3 * f..3 * f + 3].copy_from_slice(&bf[v as usize].to_array());
            }
        }
        for (a, &v) in self.fixed.iter().enumerate() {
            let lc = self.l_fa.col(a);
            for (&i, &w) in lc.row_indices().iter().zip(lc.values()) {
                let row = &mut panel[factor.position[i]];
                for (f, xf) in x.iter().enumerate() {
                    let value = xf[v as usize].to_array();
                    for c in 0..3 {
                        row[3 * f + c] -= w * value[c];
                    }
                }
            }
        }
        let rhs = panel.clone();
        factor.solve_in_place(&mut panel);
        let residual = self.scaled_residual(&rhs, &panel, &factor.position);
        for (i, &v) in self.free.iter().enumerate() {
            let row = &panel[factor.position[i]];
            for (f, xf) in x.iter_mut().enumerate() {
                xf[v as usize] = DVec3::new(row[3 * f], row[3 * f + 1], row[3 * f + 2]);
            }
        }
        (0..b.len())
            .map(|f| SolveStats {
                residual: residual[3 * f..3 * f + 3]
                    .iter()
                    .copied()
                    .fold(0.0, f64::max),
                iterations: 0,
            })
            .collect()
    }

    /// `y = L_ff x`.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for (c, &xc) in x.iter().enumerate() {
            let col = self.l_ff.col(c);
            for (&r, &w) in col.row_indices().iter().zip(col.values()) {
                y[r] += w * xc;
            }
        }
    }

    /// Per column, the largest `|rhs − L_ff x|_i / L_ii`, for rows stored at `position[i]`
    /// (the factor's order).
    fn scaled_residual<const W: usize>(
        &self,
        rhs: &[[f64; W]],
        x: &[[f64; W]],
        position: &[usize],
    ) -> [f64; W] {
        let mut r = rhs.to_vec();
        for j in 0..self.free.len() {
            let xj = &x[position[j]];
            let col = self.l_ff.col(j);
            for (&i, &w) in col.row_indices().iter().zip(col.values()) {
                axpy(&mut r[position[i]], w, xj);
            }
        }
        let mut worst = [0.0f64; W];
        for (i, d) in self.diag_ff.iter().enumerate() {
            for (m, v) in worst.iter_mut().zip(&r[position[i]]) {
                *m = m.max((v / d).abs());
            }
        }
        worst
    }

    /// Jacobi-preconditioned CG on `L_ff x = rhs`, from the given `x`. Returns the iterations and
    /// the final Jacobi-scaled residual.
    fn conjugate_gradient(
        &self,
        rhs: &[f64],
        x: &mut [f64],
        wanted: f64,
        max_iterations: usize,
    ) -> (usize, f64) {
        let nf = x.len();
        let mut r = vec![0.0; nf];
        self.apply(x, &mut r);
        for (ri, bi) in r.iter_mut().zip(rhs) {
            *ri = bi - *ri;
        }
        let scaled_max = |r: &[f64]| {
            r.iter()
                .zip(&self.diag_ff)
                .map(|(r, d)| (r / d).abs())
                .fold(0.0, f64::max)
        };
        let mut z: Vec<f64> = r.iter().zip(&self.diag_ff).map(|(r, d)| r / d).collect();
        let mut p = z.clone();
        let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let mut q = vec![0.0; nf];
        let mut residual = scaled_max(&r);
        let mut it = 0;
        while residual > wanted && it < max_iterations {
            self.apply(&p, &mut q);
            let pq: f64 = p.iter().zip(&q).map(|(a, b)| a * b).sum();
            if pq <= 0.0 {
                break;
            }
            let alpha = rz / pq;
            for i in 0..nf {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                z[i] = r[i] / self.diag_ff[i];
            }
            let rz_next: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            let beta = rz_next / rz;
            rz = rz_next;
            for i in 0..nf {
                p[i] = z[i] + beta * p[i];
            }
            residual = scaled_max(&r);
            it += 1;
        }
        (it, residual)
    }
}

/// Splits the full Laplacian into the free-free block and the free-fixed block.
fn split(
    l: &CscMatrix<f64>,
    role: &[Role],
    nf: usize,
    na: usize,
) -> (CscMatrix<f64>, CscMatrix<f64>) {
    let (mut ff_ptr, mut ff_idx, mut ff_val) = (vec![0usize], Vec::new(), Vec::new());
    let (mut fa_ptr, mut fa_idx, mut fa_val) = (vec![0usize], Vec::new(), Vec::new());
    for (j, col_role) in role.iter().enumerate() {
        let (ptr, idx, val) = match col_role {
            Role::Free(_) => (&mut ff_ptr, &mut ff_idx, &mut ff_val),
            Role::Fixed(_) => (&mut fa_ptr, &mut fa_idx, &mut fa_val),
            Role::Unused => continue,
        };
        // Keep the rows of free unknowns, renumbered.
        let col = l.col(j);
        for (&i, &w) in col.row_indices().iter().zip(col.values()) {
            if let Role::Free(fi) = role[i] {
                idx.push(fi as usize);
                val.push(w);
            }
        }
        ptr.push(idx.len());
    }
    // Free and fixed indices grow with the vertex index, so rows stay sorted within a column.
    let ff = CscMatrix::try_from_csc_data(nf, nf, ff_ptr, ff_idx, ff_val)
        .expect("a sub-block of a valid CSC matrix is valid");
    let fa = CscMatrix::try_from_csc_data(nf, na, fa_ptr, fa_idx, fa_val)
        .expect("a sub-block of a valid CSC matrix is valid");
    (ff, fa)
}

/// A supernodal Cholesky factor `P L_ff Pᵀ = L Lᵀ` (faer's, with AMD ordering), and triangular
/// sweeps for many right-hand sides at once.
///
/// faer factors; the two triangular sweeps are our own. They keep the right-hand sides
/// row-major (the columns of one unknown side by side, in fixed-size arrays), so every entry of
/// `L` is read once per sweep and applied to all columns with contiguous arithmetic the compiler
/// vectorises. Measured on a 25k-vertex Laplacian (1.65M factor entries, best of 20): faer's own
/// solve took 3.8 ms for 3 columns and 30 ms for 48; these sweeps 3.2 ms and 29 ms, without the
/// layout conversions faer's column-major interface would add on top.
#[derive(Debug)]
struct Factor {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    /// `position[i]`: the row of unknown `i` in the permuted system.
    position: Vec<usize>,
}

impl Factor {
    /// Symbolic (AMD) and numeric factorization of the free-free block, always supernodal.
    fn new(l_ff: &CscMatrix<f64>) -> Result<Self, SolveError> {
        let nf = l_ff.nrows();
        let structure = SymbolicSparseColMatRef::new_checked(
            nf,
            nf,
            l_ff.col_offsets(),
            None,
            l_ff.row_indices(),
        );
        let matrix = SparseColMatRef::new(structure, l_ff.values());
        let oom = |e: faer::sparse::FaerError| SolveError::OutOfMemory(format!("{e:?}"));
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let symbolic =
            factorize_symbolic_cholesky(structure, Side::Lower, SymmetricOrdering::Amd, params)
                .map_err(oom)?;
        let mut values = Vec::new();
        values
            .try_reserve_exact(symbolic.len_val())
            .map_err(|e| SolveError::OutOfMemory(e.to_string()))?;
        values.resize(symbolic.len_val(), 0.0);
        let mut buf = MemBuffer::try_new(
            symbolic.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|e| SolveError::OutOfMemory(format!("{e:?}")))?;
        symbolic
            .factorize_numeric_llt(
                &mut values,
                matrix,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(|e| match e {
                LltError::NonPositivePivot { index } => SolveError::NotPositiveDefinite { index },
            })?;
        let position = match symbolic.perm() {
            Some(perm) => perm.arrays().1.to_vec(),
            None => (0..nf).collect(),
        };
        Ok(Self {
            symbolic,
            values,
            position,
        })
    }

    fn supernodal(&self) -> &SymbolicSupernodalCholesky<usize> {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s,
            SymbolicCholeskyRaw::Simplicial(_) => {
                unreachable!("the factorization is forced to be supernodal")
            }
        }
    }

    /// Solves `L Lᵀ z = z` in place for the `W` columns of a row-major panel (row `r` is the
    /// unknown at position `r` of the factor's order), with the widest SIMD the CPU has. The
    /// arithmetic of a column does not depend on the other columns of the panel.
    fn solve_in_place<const W: usize>(&self, z: &mut [[f64; W]]) {
        pulp::Arch::new().dispatch(|| {
            self.forward(z);
            self.backward(z);
        });
    }

    /// `L y = z`, column by column (each column of a supernode is applied to the rows below it).
    #[inline(always)]
    fn forward<const W: usize>(&self, z: &mut [[f64; W]]) {
        let sn = self.supernodal();
        for s in 0..sn.n_supernodes() {
            let (start, end) = (sn.supernode_begin()[s], sn.supernode_end()[s]);
            let w = end - start;
            let pattern =
                &sn.row_idx()[sn.col_ptr_for_row_idx()[s]..sn.col_ptr_for_row_idx()[s + 1]];
            let ld = w + pattern.len();
            let block = &self.values[sn.col_ptr_for_val()[s]..sn.col_ptr_for_val()[s + 1]];
            // Dense triangle of the supernode, then its rows below as one block product.
            for j in 0..w {
                let col = &block[j * ld..][..ld];
                let d = col[j];
                let xj = z[start + j].map(|v| v / d);
                z[start + j] = xj;
                for i in j + 1..w {
                    axpy(&mut z[start + i], col[i], &xj);
                }
            }
            for (r, &row) in pattern.iter().enumerate() {
                let mut acc = [0.0; W];
                for j in 0..w {
                    let l = block[j * ld + w + r];
                    let x = &z[start + j];
                    for c in 0..W {
                        acc[c] += l * x[c];
                    }
                }
                let y = &mut z[row];
                for c in 0..W {
                    y[c] -= acc[c];
                }
            }
        }
    }

    /// `Lᵀ x = y`, column by column in reverse (each unknown gathers from the rows below it).
    #[inline(always)]
    fn backward<const W: usize>(&self, z: &mut [[f64; W]]) {
        let sn = self.supernodal();
        for s in (0..sn.n_supernodes()).rev() {
            let (start, end) = (sn.supernode_begin()[s], sn.supernode_end()[s]);
            let w = end - start;
            let pattern =
                &sn.row_idx()[sn.col_ptr_for_row_idx()[s]..sn.col_ptr_for_row_idx()[s + 1]];
            let ld = w + pattern.len();
            let block = &self.values[sn.col_ptr_for_val()[s]..sn.col_ptr_for_val()[s + 1]];
            for j in (0..w).rev() {
                let col = &block[j * ld..][..ld];
                let mut acc = z[start + j];
                for i in j + 1..w {
                    axpy(&mut acc, col[i], &z[start + i]);
                }
                for (&l, &row) in col[w..].iter().zip(pattern) {
                    axpy(&mut acc, l, &z[row]);
                }
                let d = col[j];
                z[start + j] = acc.map(|v| v / d);
            }
        }
    }
}

/// Frames solved together in one pass over the factor (3 columns each). Four frames make
/// panels of 12 columns, three AVX2 registers per row.
pub const FRAMES_PER_PANEL: usize = 4;

/// `y -= a x`.
#[inline(always)]
fn axpy<const W: usize>(y: &mut [f64; W], a: f64, x: &[f64; W]) {
    for c in 0..W {
        y[c] -= a * x[c];
    }
}
