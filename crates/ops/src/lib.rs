//! Discrete differential operators on triangle meshes, and the Poisson solver.
//!
//! Poisson Shape Interpolation rebuilds a shape from a target gradient field: one 3 × 3 matrix
//! `G_T` per face. This crate has the operators that turn such a field into vertex positions on a
//! fixed *domain mesh*:
//!
//! - [`FaceGeometry`]: per-face areas, unit normals and hat-function gradients of the domain;
//!   [`FaceGeometry::jacobian`] of an embedding, [`FaceGeometry::divergence`] of a field.
//! - [`cotan_laplacian`]: the cotangent Laplacian, positive semi-definite, equal to
//!   divergence ∘ gradient.
//! - [`PoissonSolver`]: assembles and factors the Laplacian once (faer's supernodal Cholesky
//!   with AMD ordering, or conjugate gradient for very large meshes), holding anchors and one pin
//!   per connected component fixed; then solves any number of right-hand sides, from many
//!   threads at once.
//!
//! The least-squares problem is `argmin_X Σ_T A_T ‖J_T(X) − G_T‖²_F`; its normal equations are
//! `L X = B` with `B` the divergence of `G`. Both sides are built from the same gradients, so
//! when `G` is the Jacobian field of some embedding, the solve reproduces that embedding to
//! solver precision (up to translation per component).
//!
//! Degenerate faces of the domain (see [`psi_mesh::TriMesh::degenerate_faces`]) are left out of
//! every operator; the caller warns about them ([`FaceGeometry::inactive_faces`]).

#![deny(missing_docs)]

mod geometry;
mod laplacian;
mod scratch;
mod solver;

pub use geometry::FaceGeometry;
pub use laplacian::cotan_laplacian;
pub use scratch::ScratchPool;
pub use solver::{FRAMES_PER_PANEL, Lanes, PoissonSolver, SolveError, SolveStats, SolverKind};
