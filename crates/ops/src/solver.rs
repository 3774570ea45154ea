//! The Poisson solver: factor once per domain mesh, then solve many right-hand sides.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Par, Side};
use glam::DVec3;
use nalgebra_sparse::CscMatrix;
use psi_mesh::{Components, TriMesh};

use crate::{FaceGeometry, ScratchPool, cotan_laplacian};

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
        factor: Box<Factor>,
        /// The rows of `L` of the free vertices, for the residual.
        rows: FreeRows,
    },
    Cg {
        /// The free-free block of `L` (symmetric, so column `i` is also row `i`).
        l_ff: CscMatrix<f64>,
        tolerance: f64,
        max_iterations: usize,
    },
}

/// The rows of `L` that belong to free vertices, each over the used vertices (free and fixed)
/// in increasing vertex order: `b_v − Σ_u L_vu x_u` is then the residual of free vertex `v`
/// straight from a frame's vertex arrays, without first gathering the right-hand side into the
/// system's order.
#[derive(Debug)]
struct FreeRows {
    offsets: Vec<usize>,
    vertices: Vec<u32>,
    values: Vec<f64>,
    /// `1 / L_vv` of every row, to scale the residual.
    inv_diag: Vec<f64>,
}

impl FreeRows {
    /// Row `i` (the `i`-th free vertex): the neighbours and the weights.
    fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let range = self.offsets[i]..self.offsets[i + 1];
        (&self.vertices[range.clone()], &self.values[range])
    }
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
            SolverKind::Cholesky => {
                let rows = free_rows(&l, &role, &free, &diag_ff);
                drop(l);
                Backend::Cholesky {
                    factor: Box::new(Factor::new(&l_ff, &free)?),
                    rows,
                }
            }
            SolverKind::ConjugateGradient {
                tolerance,
                max_iterations,
            } => Backend::Cg {
                l_ff,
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
            Backend::Cholesky { factor, .. } => factor.values.len(),
            Backend::Cg { .. } => 0,
        }
    }

    /// Solves `L X = B` for several frames at once.
    ///
    /// `b[f]` is frame `f`'s right-hand side, one 3-vector per vertex: the divergence of its
    /// target gradient field ([`FaceGeometry::divergence`]). On input `x[f]` holds the values of
    /// the fixed vertices (anchors and pins) and, for conjugate gradient, the starting guess of
    /// the free ones of the first frame; every later frame starts from the previous frame's
    /// solution (a warm start, see [`PoissonSolver::warm_start`]). On return the free vertices
    /// hold the solution; fixed and unused vertices are left as given. Returns what each frame's
    /// solve achieved.
    ///
    /// With Cholesky the frames go through the factor as many at a time as one pass takes (see
    /// [`FRAMES_PER_PANEL`]), read straight from these arrays, and each frame's result is the
    /// same bits whether it is solved alone, with others, or side by side
    /// ([`PoissonSolver::solve_lanes`]).
    ///
    /// # Panics
    /// If `b` and `x` differ in length or a frame does not have one value per vertex.
    pub fn solve(
        &self,
        b: &[Vec<DVec3>],
        x: &mut [Vec<DVec3>],
    ) -> Result<Vec<SolveStats>, SolveError> {
        assert_eq!(b.len(), x.len(), "one solution per right-hand side");
        for bf in b {
            assert_eq!(bf.len(), self.n, "b must have one value per vertex");
        }
        self.solve_frames(b, x)
    }

    /// Solves `L X = B` for the frames of one panel (at most [`FRAMES_PER_PANEL`]) side by side:
    /// `b[v][c][f]` and `x[v][c][f]` are coordinate `c` of vertex `v` in frame `f`, and lanes
    /// from `frames` on are ignored. This is the layout the assembly of several frames fills
    /// with whole SIMD vectors, one lane per frame, and the solution comes back in it.
    ///
    /// On input `x` holds the values of the fixed vertices (anchors and pins) in every frame's
    /// lane, and for conjugate gradient the starting guess of the free ones of the first frame
    /// (every later frame starts from the previous frame's solution). On return the free
    /// vertices hold the solution; the lanes of fixed and unused vertices are left as given.
    /// With Cholesky the frames go through the factor in one pass (in two with AVX2 only, see
    /// [`FRAMES_PER_PANEL`]), and each frame's result is the same bits in any lane, with any
    /// number of frames, and as from [`PoissonSolver::solve`]; so are the statistics. With
    /// conjugate gradient the frames are solved one after another as by
    /// [`PoissonSolver::solve`].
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
        match &self.backend {
            Backend::Cholesky { factor, rows } => {
                let panel = Panels {
                    solver: self,
                    factor,
                    rows,
                };
                Ok(panel.solve_all(b, x, frames))
            }
            Backend::Cg { .. } => {
                // One frame after another: the lanes unpacked into vertex arrays and back.
                let mut frames_x: Vec<Vec<DVec3>> = (0..frames)
                    .map(|f| {
                        x.iter()
                            .map(|l| DVec3::new(l[0][f], l[1][f], l[2][f]))
                            .collect()
                    })
                    .collect();
                let stats = self.solve_frames(b, &mut frames_x)?;
                for (v, lanes) in x.iter_mut().enumerate() {
                    for (f, xf) in frames_x.iter().enumerate() {
                        for c in 0..3 {
                            lanes[c][f] = xf[v][c];
                        }
                    }
                }
                Ok(stats)
            }
        }
    }

    /// Solves the frames of `x`, whose right-hand sides come in any [`Rhs`] layout.
    fn solve_frames<B: Rhs + ?Sized>(
        &self,
        b: &B,
        x: &mut [Vec<DVec3>],
    ) -> Result<Vec<SolveStats>, SolveError> {
        for xf in x.iter() {
            assert_eq!(xf.len(), self.n, "x must have one value per vertex");
        }
        match &self.backend {
            Backend::Cholesky { factor, rows } => {
                let panel = Panels {
                    solver: self,
                    factor,
                    rows,
                };
                Ok(panel.solve_all(b, x, x.len()))
            }
            Backend::Cg {
                l_ff,
                tolerance,
                max_iterations,
            } => {
                let wanted = tolerance * self.diagonal;
                let mut stats = Vec::with_capacity(x.len());
                for f in 0..x.len() {
                    if f > 0 {
                        let (done, rest) = x.split_at_mut(f);
                        self.warm_start(&done[f - 1], &mut rest[0]);
                    }
                    let xf = &mut x[f];
                    let mut frame = SolveStats::default();
                    for c in 0..3 {
                        let mut rhs: Vec<f64> = self
                            .free
                            .iter()
                            .map(|&v| b.value(v as usize, f)[c])
                            .collect();
                        for (a, &v) in self.fixed.iter().enumerate() {
                            let lc = self.l_fa.col(a);
                            for (&i, &w) in lc.row_indices().iter().zip(lc.values()) {
                                rhs[i] -= w * xf[v as usize][c];
                            }
                        }
                        let mut sol: Vec<f64> =
                            self.free.iter().map(|&v| xf[v as usize][c]).collect();
                        let (iterations, residual) =
                            self.conjugate_gradient(l_ff, &rhs, &mut sol, wanted, *max_iterations);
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
                Ok(stats)
            }
        }
    }

    /// Starts the free vertices of `x` from `previous` (the previous frame's solution), keeping
    /// the fixed and unused vertices at the values `x` holds: the warm start of conjugate
    /// gradient for consecutive frames.
    ///
    /// # Panics
    /// If `previous` or `x` does not have one value per vertex.
    pub fn warm_start(&self, previous: &[DVec3], x: &mut [DVec3]) {
        assert_eq!(previous.len(), self.n, "one value per vertex");
        assert_eq!(x.len(), self.n, "one value per vertex");
        for &v in &self.free {
            x[v as usize] = previous[v as usize];
        }
    }

    /// `y = L_ff x`.
    fn apply(l_ff: &CscMatrix<f64>, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for (c, &xc) in x.iter().enumerate() {
            let col = l_ff.col(c);
            for (&r, &w) in col.row_indices().iter().zip(col.values()) {
                y[r] += w * xc;
            }
        }
    }

    /// Jacobi-preconditioned CG on `L_ff x = rhs`, from the given `x`. Returns the iterations and
    /// the final Jacobi-scaled residual.
    fn conjugate_gradient(
        &self,
        l_ff: &CscMatrix<f64>,
        rhs: &[f64],
        x: &mut [f64],
        wanted: f64,
        max_iterations: usize,
    ) -> (usize, f64) {
        let nf = x.len();
        let mut r = vec![0.0; nf];
        Self::apply(l_ff, x, &mut r);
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
            Self::apply(l_ff, &p, &mut q);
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

/// The rows of `L` of the free vertices, over the used vertices, from the full Laplacian.
fn free_rows(l: &CscMatrix<f64>, role: &[Role], free: &[u32], diag: &[f64]) -> FreeRows {
    let mut offsets = Vec::with_capacity(free.len() + 1);
    offsets.push(0);
    let (mut vertices, mut values) = (Vec::new(), Vec::new());
    // `L` is symmetric: column `v` is row `v`.
    for &v in free {
        let col = l.col(v as usize);
        for (&u, &w) in col.row_indices().iter().zip(col.values()) {
            if role[u] != Role::Unused {
                vertices.push(u as u32);
                values.push(w);
            }
        }
        offsets.push(vertices.len());
    }
    FreeRows {
        offsets,
        vertices,
        values,
        inv_diag: diag.iter().map(|d| 1.0 / d).collect(),
    }
}

/// Frames solved together in one call side by side ([`PoissonSolver::solve_lanes`]), and the
/// grouping the interpolator and the pipeline use for batches: eight, one AVX-512 register's
/// lanes, so that the assembly of a panel's right-hand sides runs all of them in each
/// instruction.
///
/// With AVX-512 the eight frames also go through the factor in one pass (24 columns, three
/// registers per row); with AVX2 only, four at a time (12 columns, three AVX2 registers per
/// row): with AVX2, two and eight frames per pass (8 and 24 columns) were slower per frame (at
/// 25k vertices 1.6 and 1.5 ms against 1.0–1.25 for four), as the sweeps read and write rows
/// all over the panel. Each frame's result is the same bits either way.
pub const FRAMES_PER_PANEL: usize = 8;

// `Panels::solve_all` lists the panel sizes, 1 to `FRAMES_PER_PANEL` frames.
const _: () = assert!(
    FRAMES_PER_PANEL == 8,
    "update the panel sizes of Panels::solve_all"
);

/// Frames per pass over the factor on this CPU (see [`FRAMES_PER_PANEL`]).
fn sweep_frames() -> usize {
    #[cfg(target_arch = "x86_64")]
    if pulp::x86::V4::is_available() {
        return 8;
    }
    4
}

/// One vertex's values in the frames of a panel, side by side: `[c][f]` is coordinate `c` in
/// frame `f`. [`PoissonSolver::solve_lanes`] takes the right-hand sides and gives the solution
/// in this layout, which lets the assembly of several frames fill them with whole SIMD vectors
/// (one lane per frame) and the residual be computed for all frames at once.
pub type Lanes = [[f64; FRAMES_PER_PANEL]; 3];

/// The right-hand sides of a panel's frames, in whichever layout the caller has them.
trait Rhs {
    /// Vertex `v`'s value in frame `f`.
    fn value(&self, v: usize, f: usize) -> [f64; 3];
}

/// Side by side ([`PoissonSolver::solve_lanes`]).
impl Rhs for [Lanes] {
    #[inline(always)]
    fn value(&self, v: usize, f: usize) -> [f64; 3] {
        let lanes = &self[v];
        [lanes[0][f], lanes[1][f], lanes[2][f]]
    }
}

/// One vertex array per frame ([`PoissonSolver::solve`]).
impl Rhs for [Vec<DVec3>] {
    #[inline(always)]
    fn value(&self, v: usize, f: usize) -> [f64; 3] {
        self[f][v].to_array()
    }
}

/// Where a panel's frames take their fixed values from and put their solution, in whichever
/// layout the caller has them.
trait Unknowns: Rhs {
    /// Sets the values of free vertex `v` in the `F` frames from `first` on from a panel row
    /// (column `c F + f` is coordinate `c` of frame `first + f`).
    fn set_row<const F: usize, const W: usize>(&mut self, v: usize, first: usize, row: &[f64; W]);
}

impl Unknowns for [Vec<DVec3>] {
    #[inline(always)]
    fn set_row<const F: usize, const W: usize>(&mut self, v: usize, first: usize, row: &[f64; W]) {
        for f in 0..F {
            self[first + f][v] = DVec3::new(row[f], row[F + f], row[2 * F + f]);
        }
    }
}

impl Unknowns for [Lanes] {
    #[inline(always)]
    fn set_row<const F: usize, const W: usize>(&mut self, v: usize, first: usize, row: &[f64; W]) {
        for c in 0..3 {
            for f in 0..F {
                self[v][c][first + f] = row[c * F + f];
            }
        }
    }
}

/// Columns of a panel of `frames` frames: `3 · frames` rounded up to whole AVX2 registers (4
/// doubles), so that every row is a whole number of aligned registers; the padding columns
/// are zero and stay zero.
const fn panel_width(frames: usize) -> usize {
    (3 * frames).div_ceil(4) * 4
}

/// One row of a panel: the values of one unknown in every column ([`Row`] or [`LineRow`]).
trait PanelRow<const W: usize>: Copy + Send + 'static {
    /// The row of `values`.
    fn new(values: [f64; W]) -> Self;
    /// The values.
    fn values(&self) -> &[f64; W];
    /// The values, to change.
    fn values_mut(&mut self) -> &mut [f64; W];
}

/// A row aligned to 32 bytes, so that no row straddles a cache line more than it must and
/// every AVX2 load is aligned.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
struct Row<const W: usize>([f64; W]);

/// A row aligned to a cache line, for rows of whole cache lines (`W` a multiple of 8): no
/// AVX-512 load straddles two lines (the 24-column sweeps were 7 % faster than with [`Row`]).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
struct LineRow<const W: usize>([f64; W]);

impl<const W: usize> PanelRow<W> for Row<W> {
    #[inline(always)]
    fn new(values: [f64; W]) -> Self {
        Self(values)
    }
    #[inline(always)]
    fn values(&self) -> &[f64; W] {
        &self.0
    }
    #[inline(always)]
    fn values_mut(&mut self) -> &mut [f64; W] {
        &mut self.0
    }
}

impl<const W: usize> PanelRow<W> for LineRow<W> {
    #[inline(always)]
    fn new(values: [f64; W]) -> Self {
        Self(values)
    }
    #[inline(always)]
    fn values(&self) -> &[f64; W] {
        &self.0
    }
    #[inline(always)]
    fn values_mut(&mut self) -> &mut [f64; W] {
        &mut self.0
    }
}

/// What a Cholesky solve of one call needs, to solve its frames panel by panel.
struct Panels<'a> {
    solver: &'a PoissonSolver,
    factor: &'a Factor,
    rows: &'a FreeRows,
}

impl Panels<'_> {
    /// Solves the first `frames` frames of `b`, `x`, as many at a time as [`sweep_frames`]
    /// says, and returns each frame's statistics.
    fn solve_all<B: Rhs + ?Sized, X: Unknowns + ?Sized>(
        &self,
        b: &B,
        x: &mut X,
        frames: usize,
    ) -> Vec<SolveStats> {
        let mut stats = Vec::with_capacity(frames);
        let step = sweep_frames();
        for first in (0..frames).step_by(step) {
            stats.extend(match (frames - first).min(step) {
                1 => self
                    .solve::<1, { panel_width(1) }, B, X>(b, x, first)
                    .to_vec(),
                2 => self
                    .solve::<2, { panel_width(2) }, B, X>(b, x, first)
                    .to_vec(),
                3 => self
                    .solve::<3, { panel_width(3) }, B, X>(b, x, first)
                    .to_vec(),
                4 => self
                    .solve::<4, { panel_width(4) }, B, X>(b, x, first)
                    .to_vec(),
                5 => self
                    .solve::<5, { panel_width(5) }, B, X>(b, x, first)
                    .to_vec(),
                6 => self
                    .solve::<6, { panel_width(6) }, B, X>(b, x, first)
                    .to_vec(),
                7 => self
                    .solve::<7, { panel_width(7) }, B, X>(b, x, first)
                    .to_vec(),
                _ => self
                    .solve::<8, { panel_width(8) }, B, X>(b, x, first)
                    .to_vec(),
            });
        }
        stats
    }

    /// Solves the `F` frames of `b`, `x` from `first` on as one row-major panel of
    /// `W = panel_width(F)` columns in the factor's order (column `c F + f` is coordinate `c` of
    /// frame `first + f`) and returns each frame's statistics.
    fn solve<const F: usize, const W: usize, B: Rhs + ?Sized, X: Unknowns + ?Sized>(
        &self,
        b: &B,
        x: &mut X,
        first: usize,
    ) -> [SolveStats; F] {
        if W.is_multiple_of(8) {
            self.solve_rows::<F, W, B, X, LineRow<W>>(b, x, first)
        } else {
            self.solve_rows::<F, W, B, X, Row<W>>(b, x, first)
        }
    }

    /// [`Panels::solve`] with rows of type `R`.
    fn solve_rows<
        const F: usize,
        const W: usize,
        B: Rhs + ?Sized,
        X: Unknowns + ?Sized,
        R: PanelRow<W>,
    >(
        &self,
        b: &B,
        x: &mut X,
        first: usize,
    ) -> [SolveStats; F] {
        debug_assert!(W == panel_width(F));
        let Self {
            solver,
            factor,
            rows,
        } = self;
        // Gather the right-hand sides in the factor's order (sequential writes).
        let mut panel: Vec<R> = solver.scratch.take();
        panel.extend(factor.vertex.iter().map(|&v| {
            let mut row = [0.0; W];
            for f in 0..F {
                let value = b.value(v as usize, first + f);
                for c in 0..3 {
                    row[c * F + f] = value[c];
                }
            }
            R::new(row)
        }));
        // Move the fixed vertices' terms to the right-hand side.
        for (a, &v) in solver.fixed.iter().enumerate() {
            let lc = solver.l_fa.col(a);
            for (&i, &w) in lc.row_indices().iter().zip(lc.values()) {
                let row = panel[factor.position[i]].values_mut();
                for f in 0..F {
                    let value = x.value(v as usize, first + f);
                    for c in 0..3 {
                        row[c * F + f] -= w * value[c];
                    }
                }
            }
        }
        factor.solve_in_place(&mut panel);
        // Scatter in vertex order: random reads of the panel, nearly sequential writes.
        for (&v, &r) in solver.free.iter().zip(&factor.position) {
            x.set_row::<F, W>(v as usize, first, panel[r].values());
        }
        solver.scratch.give(panel);
        solver
            .scaled_residuals::<F, B, X>(rows, b, x, first)
            .map(|residual| SolveStats {
                residual,
                iterations: 0,
            })
    }
}

impl PoissonSolver {
    /// For the `F` frames from `first` on, the largest Jacobi-scaled residual
    /// `|b_v − Σ_u L_vu x_u| / L_vv` over the free vertices `v` and the three coordinates,
    /// computed from the frames' values in vertex order (cache-friendly on a mesh, and without a
    /// copy of the right-hand side), in either layout: side by side, the frames of a coordinate
    /// are one SIMD vector. Each frame's value depends
    /// on that frame only, with the same operations in either layout. Compiled for the CPU's
    /// SIMD level ([`Residuals`]).
    fn scaled_residuals<const F: usize, B: Rhs + ?Sized, X: Rhs + ?Sized>(
        &self,
        rows: &FreeRows,
        b: &B,
        x: &X,
        first: usize,
    ) -> [f64; F] {
        pulp::Arch::new().dispatch(Residuals::<F, B, X> {
            solver: self,
            rows,
            b,
            x,
            first,
        })
    }
}

/// [`PoissonSolver::scaled_residuals`] as a [`pulp::WithSimd`], so that its loops are compiled
/// for the CPU's SIMD level (the compiler picks the instructions); the operations are the same
/// products and differences either way, so the bits do not change.
struct Residuals<'a, const F: usize, B: Rhs + ?Sized, X: Rhs + ?Sized> {
    solver: &'a PoissonSolver,
    rows: &'a FreeRows,
    b: &'a B,
    x: &'a X,
    first: usize,
}

impl<const F: usize, B: Rhs + ?Sized, X: Rhs + ?Sized> pulp::WithSimd for Residuals<'_, F, B, X> {
    type Output = [f64; F];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> [f64; F] {
        let Self {
            solver,
            rows,
            b,
            x,
            first,
        } = self;
        let mut worst = [0.0f64; F];
        for (i, (&v, &inv)) in solver.free.iter().zip(&rows.inv_diag).enumerate() {
            let (neighbours, weights) = rows.row(i);
            // `[c][f]`: for side-by-side frames the frames of a coordinate are one vector.
            let mut r = [[0.0; F]; 3];
            for f in 0..F {
                let value = b.value(v as usize, first + f);
                for c in 0..3 {
                    r[c][f] = value[c];
                }
            }
            for (&u, &w) in neighbours.iter().zip(weights) {
                for f in 0..F {
                    let xu = x.value(u as usize, first + f);
                    for c in 0..3 {
                        r[c][f] -= w * xu[c];
                    }
                }
            }
            // `f64::max` passes over a NaN (the caller checks the positions).
            for f in 0..F {
                for rc in &r {
                    worst[f] = worst[f].max((rc[f] * inv).abs());
                }
            }
        }
        worst
    }
}

/// One supernode of the factor: unknowns `start..end` (in the factor's order) share the row
/// pattern `row_idx[pattern]` below them, and their columns are stored column-major in
/// `values[values]` with leading dimension `(end − start) + pattern.len()`.
#[derive(Debug, Clone)]
struct Supernode {
    start: usize,
    end: usize,
    pattern: std::ops::Range<usize>,
    values: std::ops::Range<usize>,
}

/// A supernodal Cholesky factor `P L_ff Pᵀ = L Lᵀ` (faer's, with AMD ordering), and triangular
/// sweeps for many right-hand sides at once.
///
/// faer factors; the two triangular sweeps are our own. They keep the right-hand sides
/// row-major (the columns of one unknown side by side, in aligned rows of whole SIMD vectors), so
/// every entry of `L` is read once per sweep and applied to all columns at once, and both sweeps
/// are tiled so that values are reused from registers (see [`Factor::forward`] and
/// [`Factor::backward`]), in explicit SIMD compiled for the CPU ([`Sweeps`]).
///
/// Measured on the 25k-vertex torus of the `interpolate` bench (1.62M factor entries, best of
/// 20 on a shared 2-core machine), [`PoissonSolver::solve`] with its gather, residual and
/// scatter: 6.2 → 2.0 ms for one frame, 2.5 → 0.96 ms per frame of a batch of 16, against the
/// previous untiled sweeps (compiled for baseline x86-64 through a closure, see [`Sweeps`]);
/// 27.5 → 16.9 and 12.4 → 6.9 ms at 100k vertices. Later the forward sweep became
/// right-looking, column tiles instead of row tiles: about 17 % faster at 25k vertices, timed
/// inside the interpolator's batches of 16 frames, next to the previous build.
///
/// **Bits.** Every column of a panel is computed with the same operations in the same order,
/// whatever the panel's width, the column's place in it and the SIMD level: the forward sweep
/// takes each product off its row in ascending column order, the backward one sums in
/// descending row order, one fused multiply-add per entry, and the tile sizes only decide which
/// of these run side by side. A frame therefore gets the same bits alone and in any batch.
#[derive(Debug)]
struct Factor {
    symbolic: SymbolicCholesky<usize>,
    values: Vec<f64>,
    supernodes: Vec<Supernode>,
    /// `1 / L_rr` for every row `r` of the factor.
    inv_diag: Vec<f64>,
    /// `position[i]`: the row of unknown `i` (the `i`-th free vertex) in the permuted system.
    position: Vec<usize>,
    /// `vertex[r]`: the vertex whose unknown is row `r` of the permuted system.
    vertex: Vec<u32>,
}

impl Factor {
    /// Symbolic (AMD) and numeric factorization of the free-free block, always supernodal;
    /// `free[i]` is the vertex of unknown `i`.
    fn new(l_ff: &CscMatrix<f64>, free: &[u32]) -> Result<Self, SolveError> {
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
        let mut vertex = vec![0; nf];
        for (i, &r) in position.iter().enumerate() {
            vertex[r] = free[i];
        }
        let supernodes: Vec<Supernode> = match symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(sn) => (0..sn.n_supernodes())
                .map(|s| Supernode {
                    start: sn.supernode_begin()[s],
                    end: sn.supernode_end()[s],
                    pattern: sn.col_ptr_for_row_idx()[s]..sn.col_ptr_for_row_idx()[s + 1],
                    values: sn.col_ptr_for_val()[s]..sn.col_ptr_for_val()[s + 1],
                })
                .collect(),
            SymbolicCholeskyRaw::Simplicial(_) => {
                unreachable!("the factorization is forced to be supernodal")
            }
        };
        let mut inv_diag = vec![0.0; nf];
        for sn in &supernodes {
            let ld = (sn.end - sn.start) + sn.pattern.len();
            for j in 0..sn.end - sn.start {
                inv_diag[sn.start + j] = 1.0 / values[sn.values.start + j * ld + j];
            }
        }
        Ok(Self {
            symbolic,
            values,
            supernodes,
            inv_diag,
            position,
            vertex,
        })
    }

    /// The row pattern of all supernodes (indices into the factor's order).
    fn row_idx(&self) -> &[usize] {
        match self.symbolic.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s.row_idx(),
            SymbolicCholeskyRaw::Simplicial(_) => {
                unreachable!("the factorization is forced to be supernodal")
            }
        }
    }

    /// Solves `L Lᵀ z = z` in place for the `W` columns of a row-major panel (row `r` is the
    /// unknown at position `r` of the factor's order), in AVX-512 registers when the rows are
    /// whole ones and the CPU has them, else in AVX2 ones, else the widest SIMD the CPU has. The
    /// arithmetic of a column does not depend on the other columns of the panel.
    fn solve_in_place<const W: usize, R: PanelRow<W>>(&self, z: &mut [R]) {
        // Rows (forward) or columns (backward) per tile: `T × W` accumulators in about 8 AVX2
        // or 9 AVX-512 registers. The tile sizes do not change any column's arithmetic (see
        // the type's doc); within 2–4 they did not change the time either (W = 12, 25k
        // vertices).
        match W {
            4 => sweep_dispatch(Sweeps::<W, 8, R> { factor: self, z }),
            8 | 16 => sweep_dispatch(Sweeps::<W, 4, R> { factor: self, z }),
            12 | 24 => sweep_dispatch(Sweeps::<W, 3, R> { factor: self, z }),
            _ => sweep_dispatch(Sweeps::<W, 2, R> { factor: self, z }),
        }
    }

    /// `L y = z`, supernode by supernode, column by column, in tiles of `T` columns
    /// ([`forward_columns`]).
    ///
    /// Column `j` is solved, `y_j = z_j · (1 / L_jj)`, once every earlier column has been taken
    /// off `z_j`; then every later row `r` of the supernode and every row below it loses
    /// `L_rj y_j`, one fused multiply-add each, in ascending `j`. A tile's `T` rows `y_j` stay in
    /// registers while it walks down its `T` columns (contiguous streams of the column-major
    /// block), and each later row is loaded and stored once per tile. (Tiles of `T` rows instead,
    /// each summing along its row, read the block across its columns with stride `ld`; that
    /// forward sweep took about 1.5 times the backward one's time, at 25k vertices.)
    #[inline(always)]
    fn forward<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
        &self,
        simd: S,
        z: &mut [R],
    ) {
        let row_idx = self.row_idx();
        for sn in &self.supernodes {
            let (start, end) = (sn.start, sn.end);
            let w = end - start;
            let pattern = &row_idx[sn.pattern.clone()];
            let ld = w + pattern.len();
            let block = &self.values[sn.values.clone()];
            let inv_diag = &self.inv_diag[start..end];
            let (head, tail) = z.split_at_mut(end);
            let x = &mut head[start..];
            let below = Below {
                block,
                ld,
                pattern,
                end,
                inv_diag,
            };
            let mut j0 = 0;
            while j0 < w {
                if w - j0 >= T {
                    forward_columns::<S, W, T, R>(simd, &below, j0, x, tail);
                    j0 += T;
                } else {
                    forward_columns::<S, W, 1, R>(simd, &below, j0, x, tail);
                    j0 += 1;
                }
            }
        }
    }

    /// `Lᵀ x = y`, supernode by supernode in reverse, in `T`-column tiles.
    ///
    /// Unknown `j` gets `x_j = (y_j − Σ_{i>j} L_ij x_i) / L_jj`, the sum accumulated from zero
    /// in *descending* `i` (the pattern rows below the supernode first, then the supernode's own
    /// rows), one fused multiply-add per entry. A tile of `T` columns runs these sums side by
    /// side: each gathered row `x_i` is loaded once for `T` columns, which read `T` entries of the
    /// column-major block, one from each column's contiguous stream; then the tile's own small
    /// triangle is finished from its last column down. Descending order lets the sums over the
    /// already solved rows come first, so the order is the same for every tile size.
    #[inline(always)]
    fn backward<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
        &self,
        simd: S,
        z: &mut [R],
    ) {
        let row_idx = self.row_idx();
        for sn in self.supernodes.iter().rev() {
            let (start, end) = (sn.start, sn.end);
            let w = end - start;
            let pattern = &row_idx[sn.pattern.clone()];
            let ld = w + pattern.len();
            let block = &self.values[sn.values.clone()];
            let inv_diag = &self.inv_diag[start..end];
            let (head, tail) = z.split_at_mut(end);
            let x = &mut head[start..];
            let tail = &*tail;
            let mut j1 = w;
            while j1 > 0 {
                let tile = Tile {
                    block,
                    ld,
                    pattern,
                    end,
                    inv_diag,
                };
                if j1 >= T {
                    backward_tile::<S, W, T, R>(simd, &tile, j1 - T, x, tail);
                    j1 -= T;
                } else {
                    backward_tile::<S, W, 1, R>(simd, &tile, j1 - 1, x, tail);
                    j1 -= 1;
                }
            }
        }
    }
}

/// Both sweeps over a panel of `W` columns with tiles of `T`, as a [`pulp::WithSimd`] operation:
/// pulp calls [`Sweeps::with_simd`] from a function compiled for the CPU's SIMD level (AVX2 and
/// FMA on x86-64), and since it and every kernel below are `#[inline(always)]` they are compiled
/// for that level too. (A closure passed to `dispatch` is not: its body stays a function of its
/// own, compiled for the baseline, where every `mul_add` is a library call. That was the case
/// before these kernels, and cost about half the sweeps' time.)
///
/// The kernels work on whole SIMD vectors of a row (`W / S::F64_LANES` of them); every
/// operation is the same per lane (fused multiply-add, subtraction, product), so the bits do not
/// depend on the vector width either. A width that does not divide the row runs on scalars.
struct Sweeps<'a, const W: usize, const T: usize, R> {
    factor: &'a Factor,
    z: &'a mut [R],
}

impl<const W: usize, const T: usize, R: PanelRow<W>> pulp::WithSimd for Sweeps<'_, W, T, R> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        if W.is_multiple_of(S::F64_LANES) {
            self.factor.forward::<S, W, T, R>(simd, self.z);
            self.factor.backward::<S, W, T, R>(simd, self.z);
        } else {
            self.factor
                .forward::<pulp::Scalar, W, T, R>(pulp::Scalar, self.z);
            self.factor
                .backward::<pulp::Scalar, W, T, R>(pulp::Scalar, self.z);
        }
    }
}

/// Runs the sweeps compiled for AVX-512 when the rows are whole AVX-512 registers and the CPU
/// has them, else for AVX2 and FMA where it has them, else for the best SIMD level pulp finds.
fn sweep_dispatch<const W: usize, const T: usize, R: PanelRow<W>>(sweeps: Sweeps<'_, W, T, R>) {
    #[cfg(target_arch = "x86_64")]
    {
        if W.is_multiple_of(8)
            && let Some(simd) = pulp::x86::V4::try_new()
        {
            return pulp::Simd::vectorize(simd, sweeps);
        }
        if let Some(simd) = pulp::x86::V3::try_new() {
            return pulp::Simd::vectorize(simd, sweeps);
        }
    }
    pulp::Arch::new().dispatch(sweeps)
}

/// The accumulators of one row of a tile: `W / S::F64_LANES` vectors are used (an array of `W`
/// because the count cannot be a const expression here; the unused ones are optimised away).
type Acc<S, const W: usize> = [<S as pulp::Simd>::f64s; W];

/// The SIMD vectors of a row.
#[inline(always)]
fn vectors<S: pulp::Simd, const W: usize, R: PanelRow<W>>(row: &R) -> &[S::f64s] {
    S::as_simd_f64s(row.values()).0
}

/// What the forward sweep reads of a supernode: the column-major block of leading dimension
/// `ld`, the rows below it (`pattern`, rows of the panel past `end`) and the reciprocal
/// diagonal.
struct Below<'a> {
    block: &'a [f64],
    ld: usize,
    pattern: &'a [usize],
    end: usize,
    inv_diag: &'a [f64],
}

/// Forward sweep over the `T` columns `j0..j0 + T` of a supernode (`x` its rows, `tail` the
/// panel's rows past the supernode), whose earlier columns are done: the tile's own small
/// triangle column by column, then `z_r −= L_rj y_j` for every later row `r` of the supernode
/// and every row below it, in ascending `j`, one fused multiply-add with `−L_rj` each, with the
/// `T` rows `y_j` in registers and the tile's columns read as contiguous streams.
#[inline(always)]
fn forward_columns<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    below: &Below<'_>,
    j0: usize,
    x: &mut [R],
    tail: &mut [R],
) {
    let Below {
        block,
        ld,
        pattern,
        end,
        inv_diag,
    } = *below;
    let w = x.len();
    let lanes = W / S::F64_LANES;
    let (done, later) = x.split_at_mut(j0 + T);
    let tile = &mut done[j0..];
    for t in 0..T {
        let j = j0 + t;
        let (solved, rest) = tile.split_at_mut(t + 1);
        let y = S::as_mut_simd_f64s(solved[t].values_mut()).0;
        let inv = simd.splat_f64s(inv_diag[j]);
        for v in y.iter_mut().take(lanes) {
            *v = simd.mul_f64s(*v, inv);
        }
        let y = vectors::<S, W, R>(&solved[t]);
        for (s, row) in rest.iter_mut().enumerate() {
            let l = simd.splat_f64s(-block[j * ld + j + 1 + s]);
            let z = S::as_mut_simd_f64s(row.values_mut()).0;
            for k in 0..lanes {
                z[k] = simd.mul_add_f64s(l, y[k], z[k]);
            }
        }
    }
    let mut ys = [[simd.splat_f64s(0.0); W]; T];
    for (t, ys) in ys.iter_mut().enumerate() {
        for (k, v) in vectors::<S, W, R>(&tile[t]).iter().enumerate() {
            ys[k] = *v;
        }
    }
    // The tile's columns from the first later row down: the supernode's rows, then the pattern.
    let columns: [&[f64]; T] =
        std::array::from_fn(|t| &block[(j0 + t) * ld + j0 + T..(j0 + t + 1) * ld]);
    let (inside, outside) = (w - j0 - T, pattern.len());
    assert!(columns.iter().all(|c| c.len() == inside + outside) && later.len() == inside);
    for (r, row) in later.iter_mut().enumerate() {
        subtract_columns::<S, W, T, R>(simd, &columns, r, &ys, row);
    }
    for (r, &row) in pattern.iter().enumerate() {
        subtract_columns::<S, W, T, R>(simd, &columns, inside + r, &ys, &mut tail[row - end]);
    }
}

/// `z −= Σ_t columns[t][r] y_t`, one fused multiply-add per term in ascending `t`. (A function,
/// not a closure: as a closure the compiler left it out of line, compiled without FMA, and the
/// forward sweep took ten times as long.)
#[inline(always)]
fn subtract_columns<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    columns: &[&[f64]; T],
    r: usize,
    ys: &[Acc<S, W>; T],
    row: &mut R,
) {
    let z = S::as_mut_simd_f64s(row.values_mut()).0;
    for t in 0..T {
        let l = simd.splat_f64s(-columns[t][r]);
        for k in 0..W / S::F64_LANES {
            z[k] = simd.mul_add_f64s(l, ys[t][k], z[k]);
        }
    }
}

/// `acc += l x` for one entry `l` of `L` and one row `x`.
#[inline(always)]
fn accumulate<S: pulp::Simd, const W: usize, R: PanelRow<W>>(
    simd: S,
    acc: &mut Acc<S, W>,
    l: f64,
    x: &R,
) {
    let l = simd.splat_f64s(l);
    let x = vectors::<S, W, R>(x);
    for k in 0..W / S::F64_LANES {
        acc[k] = simd.mul_add_f64s(l, x[k], acc[k]);
    }
}

/// `x = (x − sum) · (1 / d)`: one row of the backward sweep solved against its diagonal entry,
/// with the reciprocal `inv = 1 / d` computed once at factorization. (A division per column did
/// not vectorise, 12 scalar divisions per row of a 12-column panel, and sat on the dependency
/// chain of the dense triangle.)
#[inline(always)]
fn finish<S: pulp::Simd, const W: usize, R: PanelRow<W>>(
    simd: S,
    x: &mut R,
    sum: &Acc<S, W>,
    inv: f64,
) {
    let inv = simd.splat_f64s(inv);
    let x = S::as_mut_simd_f64s(x.values_mut()).0;
    for k in 0..W / S::F64_LANES {
        x[k] = simd.mul_f64s(simd.sub_f64s(x[k], sum[k]), inv);
    }
}

/// `acc[t] += columns[t][k] x_i` for the `T` columns of a backward tile: one loaded row for
/// all of them.
#[inline(always)]
fn accumulate_columns<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    acc: &mut [Acc<S, W>; T],
    columns: &[&[f64]; T],
    k: usize,
    xi: &R,
) {
    for t in 0..T {
        accumulate(simd, &mut acc[t], columns[t][k], xi);
    }
}

/// What a backward tile reads of its supernode: the column-major block of leading dimension
/// `ld`, the rows below (`pattern`, rows of the panel past `end`) and the reciprocal diagonal.
struct Tile<'a> {
    block: &'a [f64],
    ld: usize,
    pattern: &'a [usize],
    end: usize,
    inv_diag: &'a [f64],
}

/// Backward sweep over the `T` columns `j0..j0 + T` of a supernode whose later columns are
/// solved: the sums over the pattern rows (rows `tail[pattern[r] − end]`, descending `r`) and
/// the solved supernode rows `i ≥ j0 + T` (descending) side by side, then, column by column from
/// the last, the rest of each sum (`j < i < j0 + T`, descending) and the division.
#[inline(always)]
fn backward_tile<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    tile: &Tile<'_>,
    j0: usize,
    x: &mut [R],
    tail: &[R],
) {
    let Tile {
        block,
        ld,
        pattern,
        end,
        inv_diag,
    } = *tile;
    let w = x.len();
    let mut acc = [[simd.splat_f64s(0.0); W]; T];
    // The tile's columns below the supernode's rows, and within them: slices whose lengths the
    // loops are checked against once, not per entry.
    let below: [&[f64]; T] = std::array::from_fn(|t| &block[(j0 + t) * ld + w..(j0 + t + 1) * ld]);
    let n = pattern.len();
    assert!(below.iter().all(|c| c.len() == n));
    for (r, &row) in pattern.iter().enumerate().rev() {
        accumulate_columns(simd, &mut acc, &below, r, &tail[row - end]);
    }
    let within: [&[f64]; T] = std::array::from_fn(|t| &block[(j0 + t) * ld..(j0 + t) * ld + w]);
    assert!(within.iter().all(|c| c.len() == w));
    for i in (j0 + T..w).rev() {
        accumulate_columns(simd, &mut acc, &within, i, &x[i]);
    }
    for t in (0..T).rev() {
        let j = j0 + t;
        let mut sum = acc[t];
        for i in (j + 1..j0 + T).rev() {
            accumulate(simd, &mut sum, block[j * ld + i], &x[i]);
        }
        finish(simd, &mut x[j], &sum, inv_diag[j]);
    }
}
