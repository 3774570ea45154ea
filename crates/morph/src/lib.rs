//! Poisson Shape Interpolation of corresponding triangle meshes.
//!
//! Given models that share one connectivity, this crate computes in-between shapes the way of
//! Xu, Zhang, Wang and Bao (2005): per face, the transform between two models is split into a
//! rotation and a stretch ([`rotation::polar`]); the rotation is interpolated in log space and
//! the stretch linearly, `H_h = R(hω) ((1 − h) I + h S)` (paper Eq. 11); the transform is applied
//! to the *source* Jacobians on the domain mesh (the consistent reading of the paper's Eq. 12,
//! which makes `h = 0` and `h = 1` reproduce the models exactly); and a Poisson solve on the
//! domain mesh ([`psi_ops::PoissonSolver`]) turns the field back into positions. Parts that turn
//! keep their volume instead of collapsing as a vertex-wise linear blend does.
//!
//! - [`Interpolator`]: built once from the models and [`MorphOptions`], then computes frames
//!   from a [`FrameSpec`]: a two-model pair with global or per-vertex transition values
//!   ([`Transition`]), a weighted blend of many models, a rig frame (a base and any number of
//!   targets with unnormalised, sparse weights, [`Mix::Rig`]), and an optional [`Edit`] composed
//!   on top.
//!   All modes end in one target gradient per face; translation follows the barycenter rule or
//!   anchors ([`Translation`]); [`Method::Linear`] is the baseline.
//! - [`FaceTransforms`]: per-face `(ω, S)` between two models; [`branches`]: which way round
//!   each face turns; [`rotation`]: polar decomposition, log and exp.
//!
//! Frames are cheap and can be computed from many threads at once. Several frames in one call
//! go together, [`FRAMES_PER_PANEL`] at a time: two-model frames are assembled side by side in
//! the lanes of SIMD registers (the divergence of `R(hω)((1 − h) I + h S) J` as rotated vectors,
//! with a lane-wise sine and cosine, the one [`FaceTransforms::at`] uses too), blends and rig
//! frames likewise (`exp(Σ w_k ω_k) (Σ w_k S_k) J`, each model's transforms read once for all
//! of them, and for up to four panels at once when a call has [`FRAMES_PER_GROUP`] such
//! frames), and the panel goes to the solver side by side. A frame gets the same bits alone and
//! in any panel, with Cholesky and with conjugate gradient (which starts each frame from its own
//! linear blend).
//! [`Interpolator::recycle`] hands a finished frame's buffers back for the next ones;
//! [`Interpolator::frames_inspected`] shows each panel as it was solved, side by side
//! ([`PanelView`]: positions, linear blends, the normals the fields ask for), to a pass that
//! reads every frame of a panel at once (the metrics).
//!
//! One frame's path, one file a step:
//!
//! - `spec.rs`: the [`FrameSpec`], which models and pairs it reads ([`FrameSpec::pairs`],
//!   [`FrameSpec::models`]) and its validation;
//! - `interpolator.rs`: the [`Interpolator`]: the models checked once, the domain factored,
//!   what a rebuild reuses, frames grouped into panels;
//! - `field.rs`: the target field of a spec and its right-hand side, from the per-model
//!   divergence terms and the per-pair state of `pairs.rs` (one slot per ordered pair of
//!   models, and what a rebuild carries over);
//! - `assembly.rs`: the right-hand sides of the two-model frames of a panel, one SIMD lane per
//!   frame, on the lane-wise arithmetic of `psi_ops::simd8` (the angles' sines and cosines in
//!   `sin_cos.rs`); `weighted.rs`: those of the blends and
//!   rig frames of a panel, likewise, block of faces by block, each model's transforms read once
//!   for all of them;
//! - `linear.rs`: the vertex-wise linear blends of a panel, which the translation rule and the
//!   anchors follow (the blends and rig frames side by side in SIMD lanes);
//! - `panel.rs`: a panel solved side by side (or a frame alone) and translated by the rule of
//!   `translation.rs` (barycenters, anchors).

#![deny(missing_docs)]

mod assembly;
pub mod branches;
mod error;
mod field;
mod interpolator;
mod linear;
mod pairs;
mod panel;
pub mod rotation;
mod sin_cos;
mod spec;
mod transforms;
mod translation;
mod weighted;

pub use error::MorphError;
pub use interpolator::{Frame, Interpolator, Method, Model, MorphOptions};
pub use panel::PanelView;
pub use psi_ops::{FRAMES_PER_PANEL, Lanes, SolveStats, SolverKind};

/// Frames whose right-hand sides are assembled together: with blends and rig frames in both of
/// its panels, a call of [`Interpolator::frames`] reads each model's transforms once for this
/// many frames (the results are the same bits however frames are grouped).
pub const FRAMES_PER_GROUP: usize = FRAMES_PER_PANEL * weighted::PANELS_AT_ONCE;
pub use spec::{Edit, FrameSpec, Mix, Transition, key_segment};
pub use transforms::FaceTransforms;
pub use translation::Translation;
