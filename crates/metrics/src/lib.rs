//! Per-frame evidence that a morph is good: the numbers behind `metrics.csv`, `report.png` and
//! the last line of `psi run`.
//!
//! The paper argues for Poisson Shape Interpolation with a volume curve (its Fig. 7): a part
//! that turns keeps its volume under Poisson interpolation and collapses under a vertex-wise
//! linear blend (a half-way blend of a 150° turn keeps `cos² 75° ≈ 6.7 %` of the volume). This
//! crate measures that, and what production needs to catch a bad frame before it is rendered,
//! for every frame of a run:
//!
//! - [`signed_volume`] and [`surface_area`], of the frame and of the linear blend at the same
//!   `t`. The volume is the divergence-theorem sum of the tetrahedra from the vertex centroid to
//!   the faces: the enclosed volume of a closed mesh, and for an open mesh the volume of the
//!   cone from the centroid, which does not change when the mesh moves (the CSV header says
//!   which of the two the numbers are, see [`Surface`]).
//! - [`face_distortion`]: how far a face's Jacobian on the domain mesh is from a rotation times
//!   a scale, `|σ1 − σ2| / √(2 (σ1² + σ2²))`, from a closed form in the face's tangent plane
//!   (no SVD); [`distortion`] gives its area-weighted mean and its maximum, [`face_distortions`]
//!   its value face by face.
//! - What the interpolation adds: models are often far from the domain themselves (a face that
//!   opens its jaw stretches the faces around the mouth), so a frame is judged against the
//!   models it lies between, face by face: [`FrameMetrics::distortion_added`] is the most a
//!   face's distortion exceeds that face's largest in the frame's keys ([`FrameInfo::keys`]).
//! - [`flipped_faces`]: faces whose normal points against the one the morph asked for (that of
//!   the target gradient field, [`Expected::Normals`], or the domain normal).
//! - [`Metrics`] measures a whole frame ([`Sample`] in, [`FrameMetrics`] out) or a panel of
//!   frames side by side as the solver has them ([`Panel`] in, one row per frame), [`Thresholds`]
//!   turns a row into [`Flag`]s (added distortion, flips, residual), [`csv`] writes the rows as
//!   exact, deterministic text, [`summary`] makes the one-line report and [`report_png_rgb`]
//!   draws the Fig. 7-style plot into an RGB buffer.
//!
//! Everything here computes and formats; nothing reads or writes files (the pipeline writes
//! them, atomically). The Jacobians come from the hat gradients of [`psi_ops::FaceGeometry`],
//! the same ones the Poisson solve uses, so the distortion measures exactly what the solve
//! minimised against.
//!
//! Cost: [`Metrics::new`] computes once per domain what every frame needs of each face (its
//! corners, area and normal, and the Jacobian on its tangent plane as four constants on the
//! frame's edges); [`Metrics::frame`] is then one pass over the faces, a chunk of them at a
//! time, one face per vector lane, that computes each face's edges once for the volume, the
//! area, the distortion and the flip test against the expected normals (which the interpolator
//! computes with the field), on the eight lanes of [`psi_ops::simd8`] (AVX-512 or AVX2
//! registers where the processor has them; `kernel.rs` has the terms of a face, written once
//! for both passes). [`Metrics::panel`] makes the same pass over a panel of frames with one
//! frame per vector lane: each face's corners are read once for every frame of the panel,
//! where they lie side by side, which is what makes the metrics of a run cheap (the pipeline
//! measures solved frames this way, through `psi_morph::Interpolator::frames_inspected`). `benches/metrics.rs` measures both; the
//! README gives the figures.
//!
//! The plot is drawn by plotters without its system-font backend (font-kit, fontconfig,
//! freetype): the labels are rasterised by `ab_glyph` from DejaVu Sans, which the `dejavu`
//! crate embeds. DejaVu Sans is under the Bitstream Vera licence (DejaVu's changes are in the
//! public domain), which allows redistribution, embedded or not, provided its copyright and
//! permission notice go with copies of the font software; it must not be sold on its own.

#![deny(missing_docs)]

mod csv;
mod flags;
mod frame;
mod kernel;
mod measure;
mod plot;
mod summary;

pub use csv::{COLUMNS, Surface, csv, parse_csv};
pub use flags::{Flag, Thresholds};
pub use frame::{Expected, FrameInfo, FrameMetrics, Metrics, Panel, Sample};
pub use measure::{
    Distortion, Flips, LISTED_FLIPS, distortion, face_distortion, face_distortions, flipped_faces,
    signed_volume, surface_area,
};
pub use plot::{MAX_SIZE, MIN_SIZE, PlotError, report_png_rgb};
pub use summary::summary;
