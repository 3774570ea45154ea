//! Discrete differential operators on triangle meshes, and the Poisson solver.
//!
//! Poisson Shape Interpolation rebuilds a shape from a target gradient field: one 3 × 3 matrix
//! `G_T` per face. This crate has the operators that turn such a field into vertex positions on a
//! fixed *domain mesh*:
//!
//! - [`FaceGeometry`] (`geometry.rs`): per-face areas, unit normals and hat-function gradients
//!   of the domain; [`FaceGeometry::jacobian`] of an embedding, [`FaceGeometry::divergence`] of
//!   a field.
//! - `laplacian.rs`: the cotangent Laplacian, positive semi-definite, equal to
//!   divergence ∘ gradient.
//! - [`PoissonSolver`] (`solver/`): assembles and factors the Laplacian once, holding anchors
//!   and one pin per connected component fixed; then solves any number of right-hand sides,
//!   from many threads at once, [`FRAMES_PER_PANEL`] side by side ([`Lanes`]). Its modules:
//!   `mod.rs` the solver and its vertex roles; `layout.rs` the layouts of a call's frames, the
//!   row-major panels, and how a pass over a panel's faces gets its expected normals
//!   ([`DirectionLanes`]) and linear blends ([`Blends`]); `cholesky.rs` the default backend
//!   (frames gathered into panels, swept through the factor, scattered, their residuals
//!   measured); `factor.rs` faer's supernodal Cholesky factor with AMD ordering, whose
//!   symbolic part a moved domain of the same pattern reuses ([`PoissonSolver::refactor`]);
//!   `sweep.rs` the two triangular sweeps in explicit SIMD; `cg.rs` Jacobi-preconditioned
//!   conjugate gradient for meshes whose factor would not fit. [`PoissonSolver::kind`] says
//!   which it is.
//! - [`ScratchPool`] (`scratch.rs`): buffers kept between calls.
//! - [`simd8`]: eight lanes of `f64` arithmetic, one per frame of a panel, explicitly
//!   vectorised: what the passes over a panel of frames in `psi-morph` and `psi-metrics` run on.
//!
//! The least-squares problem is `argmin_X Σ_T A_T ‖J_T(X) − G_T‖²_F`; its normal equations are
//! `L X = B` with `B` the divergence of `G`. Both sides are built from the same gradients, so
//! when `G` is the Jacobian field of some embedding, the solve reproduces that embedding to
//! solver precision (up to translation per component). A frame's solution depends on its own
//! right-hand side and starting values only, bit for bit, with either backend.
//!
//! Degenerate faces of the domain (see [`psi_mesh::TriMesh::degenerate_faces`]) are left out of
//! every operator; the caller warns about them ([`FaceGeometry::inactive_faces`]).

#![deny(missing_docs)]

mod geometry;
mod laplacian;
mod scratch;
pub mod simd8;
mod solver;

pub use geometry::FaceGeometry;
use laplacian::cotan_laplacian;
pub use scratch::ScratchPool;
pub use solver::{
    Blends, DirectionLanes, FRAMES_PER_PANEL, Lanes, PoissonSolver, SolveError, SolveStats,
    SolverKind, direction_lanes,
};
