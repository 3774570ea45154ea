//! The Poisson solver: factor once per domain mesh, then solve many right-hand sides.
//!
//! - this module: [`PoissonSolver`], its vertex roles (free, fixed, unused) and the blocks of `L`
//!   they give;
//! - [`layout`]: the layouts of a call's frames ([`Lanes`], [`FRAMES_PER_PANEL`]) and the
//!   row-major panels of the factor's sweeps;
//! - [`cholesky`]: the Cholesky backend, frames gathered into panels, swept, scattered and their
//!   residuals measured; [`factor`]: faer's supernodal factor of the free-free block;
//!   [`sweep`]: the two triangular sweeps over a panel;
//! - [`cg`]: the conjugate-gradient backend.

mod cg;
mod cholesky;
mod factor;
mod layout;
mod sweep;

use glam::DVec3;
use nalgebra_sparse::CscMatrix;
use psi_mesh::{Components, TriMesh};

use crate::{FaceGeometry, ScratchPool, cotan_laplacian};
use cg::Cg;
use cholesky::Cholesky;
use factor::Factor;
pub use layout::{Blends, DirectionLanes, FRAMES_PER_PANEL, Lanes, direction_lanes};
use layout::{Frames, FramesMut};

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

/// How the reduced system is solved.
#[derive(Debug)]
enum Backend {
    Cholesky(Box<Cholesky>),
    Cg(Cg),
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
    l_fa: CscMatrix<f64>,
    diag_ff: Vec<f64>,
    backend: Backend,
    /// The panels of earlier solves, for reuse.
    scratch: ScratchPool,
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
        Self::build(domain, geometry, anchors, kind, None)
    }

    /// The solver [`PoissonSolver::new`] builds for `domain` (with `geometry`, `anchors` and
    /// this solver's kind), bit for bit, reusing this solver's symbolic factorization (the
    /// fill-reducing ordering and the supernodes) when the new free-free block of `L` has the
    /// same pattern: the domain moved but kept its faces, which faces are degenerate and its
    /// fixed vertices. Only the numeric factorization is then redone. Any other domain is
    /// factored anew.
    pub fn refactor(
        &self,
        domain: &TriMesh,
        geometry: &FaceGeometry,
        anchors: &[u32],
    ) -> Result<Self, SolveError> {
        let old = match &self.backend {
            Backend::Cholesky(cholesky) => Some(&cholesky.factor),
            Backend::Cg(_) => None,
        };
        Self::build(domain, geometry, anchors, self.kind(), old)
    }

    /// [`PoissonSolver::new`], reusing the symbolic part of `old` where it fits.
    fn build(
        domain: &TriMesh,
        geometry: &FaceGeometry,
        anchors: &[u32],
        kind: SolverKind,
        old: Option<&Factor>,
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
        let diag_ff: Vec<f64> = (0..free.len())
            .map(|c| l_ff.get_entry(c, c).map_or(0.0, |e| e.into_value()))
            .collect();
        let backend = match kind {
            SolverKind::Cholesky => Backend::Cholesky(Box::new(Cholesky::new(
                &l, &l_ff, &role, &free, &diag_ff, old,
            )?)),
            SolverKind::ConjugateGradient {
                tolerance,
                max_iterations,
            } => Backend::Cg(Cg::new(l_ff, tolerance, max_iterations)),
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
            l_fa,
            diag_ff,
            backend,
            scratch: ScratchPool::default(),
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

    /// How this solver solves: the kind it was built with.
    pub fn kind(&self) -> SolverKind {
        match &self.backend {
            Backend::Cholesky(_) => SolverKind::Cholesky,
            Backend::Cg(cg) => SolverKind::ConjugateGradient {
                tolerance: cg.tolerance,
                max_iterations: cg.max_iterations,
            },
        }
    }

    /// Stored entries of the Cholesky factor (0 for conjugate gradient).
    pub fn factor_nonzeros(&self) -> usize {
        match &self.backend {
            Backend::Cholesky(cholesky) => cholesky.factor.nonzeros(),
            Backend::Cg(_) => 0,
        }
    }

    /// Solves `L X = B` for several frames at once.
    ///
    /// `b[f]` is frame `f`'s right-hand side, one 3-vector per vertex: the divergence of its
    /// target gradient field ([`FaceGeometry::divergence`]). On input `x[f]` holds the values of
    /// the fixed vertices (anchors and pins) and, for conjugate gradient, the starting guess of
    /// the free ones. On return the free vertices hold the solution; fixed and unused vertices
    /// are left as given. Returns what each frame's solve achieved.
    ///
    /// Each frame's result depends on that frame's `b` and `x` only: it is the same bits whether
    /// the frame is solved alone, with others, or side by side ([`PoissonSolver::solve_lanes`]).
    /// With Cholesky the frames go through the factor as many at a time as one pass takes (see
    /// [`FRAMES_PER_PANEL`]), read straight from these arrays; conjugate gradient solves them
    /// one after another.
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
        self.solve_frames(b, x, x.len())
    }

    /// Solves `L X = B` for the frames of one panel (at most [`FRAMES_PER_PANEL`]) side by side:
    /// `b[v][c][f]` and `x[v][c][f]` are coordinate `c` of vertex `v` in frame `f`, and lanes
    /// from `frames` on are ignored. This is the layout the assembly of several frames fills
    /// with whole SIMD vectors, one lane per frame, and the solution comes back in it.
    ///
    /// On input `x` holds the values of the fixed vertices (anchors and pins) in every frame's
    /// lane, and for conjugate gradient the starting guess of the free ones. On return the free
    /// vertices hold the solution; the lanes of fixed and unused vertices are left as given.
    /// With Cholesky the frames go through the factor in one pass (in two with AVX2 only, see
    /// [`FRAMES_PER_PANEL`]). Each frame's result and statistics are the same bits as from
    /// [`PoissonSolver::solve`], in any lane and with any number of frames.
    ///
    /// # Panics
    /// If `b` or `x` does not have one entry per vertex, or `frames` is not between 1 and
    /// [`FRAMES_PER_PANEL`].
    pub fn solve_lanes(
        &self,
        b: &[Lanes],
        x: &mut [Lanes],
        frames: usize,
    ) -> Result<Vec<SolveStats>, SolveError> {
        assert_eq!(b.len(), self.n, "b must have one entry per vertex");
        assert_eq!(x.len(), self.n, "x must have one entry per vertex");
        assert!(
            (1..=FRAMES_PER_PANEL).contains(&frames),
            "one to FRAMES_PER_PANEL frames per panel"
        );
        self.solve_frames(b, x, frames)
    }

    /// Solves the first `frames` frames of `x`, whose values and right-hand sides come in
    /// either layout.
    fn solve_frames<B: Frames + ?Sized, X: FramesMut + ?Sized>(
        &self,
        b: &B,
        x: &mut X,
        frames: usize,
    ) -> Result<Vec<SolveStats>, SolveError> {
        match &self.backend {
            Backend::Cholesky(cholesky) => Ok(cholesky.solve(self, b, x, frames)),
            Backend::Cg(cg) => cg.solve(self, b, x, frames),
        }
    }

    /// Calls `term(i, w, v)` for every entry `w = L_iv` of the free-fixed block: free unknown
    /// `i` and fixed vertex `v`, fixed vertex by fixed vertex. A frame's right-hand side of the
    /// reduced system is its `b` less `Σ_v L_iv x_v` over these terms.
    fn fixed_terms(&self, mut term: impl FnMut(usize, f64, usize)) {
        for (a, &v) in self.fixed.iter().enumerate() {
            let col = self.l_fa.col(a);
            for (&i, &w) in col.row_indices().iter().zip(col.values()) {
                term(i, w, v as usize);
            }
        }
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

#[cfg(test)]
mod tests {
    use super::*;
    use psi_mesh::shapes;

    fn factor(solver: &PoissonSolver) -> &Factor {
        match &solver.backend {
            Backend::Cholesky(cholesky) => &cholesky.factor,
            Backend::Cg(_) => panic!("a Cholesky solver"),
        }
    }

    #[test]
    fn a_moved_domain_keeps_the_symbolic_factorization_and_a_new_one_does_not() {
        let bar = shapes::bar(12, 30, 0.4, 3.0, true);
        let solver =
            PoissonSolver::new(&bar, &FaceGeometry::new(&bar), &[], SolverKind::Cholesky).unwrap();
        let bent = shapes::bend_bar(&bar, 3.0, 2.0);
        let moved = solver
            .refactor(&bent, &FaceGeometry::new(&bent), &[])
            .unwrap();
        assert!(factor(&solver).shares_symbolic(factor(&moved)));
        // Other fixed vertices give another pattern, and so does another connectivity.
        let anchored = solver
            .refactor(&bent, &FaceGeometry::new(&bent), &[5])
            .unwrap();
        assert!(!factor(&solver).shares_symbolic(factor(&anchored)));
        let longer = shapes::bar(12, 31, 0.4, 3.0, true);
        let other = solver
            .refactor(&longer, &FaceGeometry::new(&longer), &[])
            .unwrap();
        assert!(!factor(&solver).shares_symbolic(factor(&other)));
        assert_eq!(moved.kind(), SolverKind::Cholesky);
    }
}
