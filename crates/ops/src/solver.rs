//! The Poisson solver: factor once per domain mesh, then solve many right-hand sides.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::cholesky::{
    LltRef, SymbolicCholesky, SymmetricOrdering, factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Conj, Mat, Par, Side};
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
    Cholesky {
        symbolic: Box<SymbolicCholesky<usize>>,
        values: Vec<f64>,
    },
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
            SolverKind::Cholesky => factor(&l_ff)?,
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
            Backend::Cholesky { values, .. } => values.len(),
            Backend::Cg { .. } => 0,
        }
    }

    /// Solves `L X = B` for `k` columns.
    ///
    /// `b` and `x` are `n × k`, column-major (column `c` is `[c·n, (c+1)·n)`), with `n` the
    /// vertex count; `b` is the divergence of the target gradient field
    /// ([`FaceGeometry::divergence`]), one column per coordinate (and per frame in a batch).
    /// On input `x` holds the values of the fixed vertices (anchors and pins) and, for conjugate
    /// gradient, the starting guess of the free ones (a warm start, e.g. the previous frame). On
    /// return the free vertices hold the solution; fixed and unused vertices are left as given.
    ///
    /// Several frames' columns in one call read the factor once for all of them.
    ///
    /// # Panics
    /// If `b` or `x` is not `n × k`.
    pub fn solve(&self, b: &[f64], x: &mut [f64], k: usize) -> Result<SolveStats, SolveError> {
        assert_eq!(b.len(), self.n * k, "b must be n × k");
        assert_eq!(x.len(), self.n * k, "x must be n × k");
        let nf = self.free.len();
        // Reduced right-hand side: b_f − L_fa x_a, column by column.
        let mut rhs = Mat::<f64>::zeros(nf, k);
        for c in 0..k {
            let (bc, xc) = (&b[c * self.n..][..self.n], &x[c * self.n..][..self.n]);
            let mut col = rhs.col_mut(c);
            for (i, &v) in self.free.iter().enumerate() {
                col[i] = bc[v as usize];
            }
            for (a, &v) in self.fixed.iter().enumerate() {
                let value = xc[v as usize];
                let lc = self.l_fa.col(a);
                for (&i, &w) in lc.row_indices().iter().zip(lc.values()) {
                    col[i] -= w * value;
                }
            }
        }
        let mut stats = SolveStats::default();
        match &self.backend {
            Backend::Cholesky { symbolic, values } => {
                let mut solution = rhs.clone();
                let mut buf =
                    MemBuffer::try_new(symbolic.solve_in_place_scratch::<f64>(k, Par::Seq))
                        .map_err(|e| SolveError::OutOfMemory(format!("{e:?}")))?;
                LltRef::new(symbolic, values).solve_in_place_with_conj(
                    Conj::No,
                    solution.as_mut(),
                    Par::Seq,
                    MemStack::new(&mut buf),
                );
                for c in 0..k {
                    let col = solution.col(c);
                    let xc = &mut x[c * self.n..][..self.n];
                    for (i, &v) in self.free.iter().enumerate() {
                        xc[v as usize] = col[i];
                    }
                    stats.residual = stats.residual.max(self.scaled_residual(rhs.col(c), col));
                }
            }
            Backend::Cg {
                tolerance,
                max_iterations,
            } => {
                let wanted = tolerance * self.diagonal;
                for c in 0..k {
                    let xc = &mut x[c * self.n..][..self.n];
                    let mut xf: Vec<f64> = self.free.iter().map(|&v| xc[v as usize]).collect();
                    let (iterations, residual) =
                        self.conjugate_gradient(rhs.col(c), &mut xf, wanted, *max_iterations);
                    if residual > wanted {
                        return Err(SolveError::NotConverged {
                            iterations,
                            residual,
                            wanted,
                        });
                    }
                    for (i, &v) in self.free.iter().enumerate() {
                        xc[v as usize] = xf[i];
                    }
                    stats.iterations += iterations;
                    stats.residual = stats.residual.max(residual);
                }
            }
        }
        Ok(stats)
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

    /// Largest `|rhs − L_ff x|_i / L_ii`.
    fn scaled_residual(&self, rhs: faer::ColRef<'_, f64>, x: faer::ColRef<'_, f64>) -> f64 {
        let xs: Vec<f64> = x.iter().copied().collect();
        let mut y = vec![0.0; xs.len()];
        self.apply(&xs, &mut y);
        y.iter()
            .zip(rhs.iter())
            .zip(&self.diag_ff)
            .map(|((y, r), d)| ((r - y) / d).abs())
            .fold(0.0, f64::max)
    }

    /// Jacobi-preconditioned CG on `L_ff x = rhs`, from the given `x`. Returns the iterations and
    /// the final Jacobi-scaled residual.
    fn conjugate_gradient(
        &self,
        rhs: faer::ColRef<'_, f64>,
        x: &mut [f64],
        wanted: f64,
        max_iterations: usize,
    ) -> (usize, f64) {
        let nf = x.len();
        let mut r = vec![0.0; nf];
        self.apply(x, &mut r);
        for (ri, bi) in r.iter_mut().zip(rhs.iter()) {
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
        let col = l.col(j);
        let rows = col.row_indices().iter().zip(col.values());
        match col_role {
            Role::Free(_) => {
                for (&i, &w) in rows {
                    if let Role::Free(fi) = role[i] {
                        ff_idx.push(fi as usize);
                        ff_val.push(w);
                    }
                }
                ff_ptr.push(ff_idx.len());
            }
            Role::Fixed(_) => {
                for (&i, &w) in rows {
                    if let Role::Free(fi) = role[i] {
                        fa_idx.push(fi as usize);
                        fa_val.push(w);
                    }
                }
                fa_ptr.push(fa_idx.len());
            }
            Role::Unused => {}
        }
    }
    // Free and fixed indices grow with the vertex index, so rows stay sorted within a column.
    let ff = CscMatrix::try_from_csc_data(nf, nf, ff_ptr, ff_idx, ff_val)
        .expect("a sub-block of a valid CSC matrix is valid");
    let fa = CscMatrix::try_from_csc_data(nf, na, fa_ptr, fa_idx, fa_val)
        .expect("a sub-block of a valid CSC matrix is valid");
    (ff, fa)
}

/// Symbolic (AMD) and numeric Cholesky factorization of the free-free block.
fn factor(l_ff: &CscMatrix<f64>) -> Result<Backend, SolveError> {
    let nf = l_ff.nrows();
    let structure =
        SymbolicSparseColMatRef::new_checked(nf, nf, l_ff.col_offsets(), None, l_ff.row_indices());
    let matrix = SparseColMatRef::new(structure, l_ff.values());
    let oom = |e: faer::sparse::FaerError| SolveError::OutOfMemory(format!("{e:?}"));
    let symbolic = factorize_symbolic_cholesky(
        structure,
        Side::Lower,
        SymmetricOrdering::Amd,
        Default::default(),
    )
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
    Ok(Backend::Cholesky {
        symbolic: Box::new(symbolic),
        values,
    })
}
