//! The metrics of one frame.

use glam::DVec3;
use psi_ops::FaceGeometry;

use crate::measure::{Flips, distortion, flipped_faces, signed_volume, surface_area};

/// What [`Metrics::frame`] measures of one frame: one row of `metrics.csv`.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameMetrics {
    /// Frame number.
    pub frame: usize,
    /// Time value of the frame.
    pub t: f64,
    /// Signed volume of the frame ([`signed_volume`]).
    pub volume: f64,
    /// Surface area of the frame.
    pub area: f64,
    /// Signed volume of the vertex-wise linear blend at the same `t`.
    pub linear_volume: f64,
    /// Surface area of that linear blend.
    pub linear_area: f64,
    /// Area-weighted mean of [`crate::face_distortion`] over the domain faces.
    pub distortion_mean: f64,
    /// Largest per-face distortion.
    pub distortion_max: f64,
    /// Faces whose normal points against the expected one.
    pub flipped: Flips,
    /// The solver's residual for this frame ([`psi_ops::SolveStats::residual`]; 0 for the linear
    /// method).
    pub residual: f64,
}

/// One frame as the pipeline has it: the inputs of [`Metrics::frame`].
#[derive(Debug, Clone, Copy)]
pub struct Sample<'a> {
    /// Frame number.
    pub frame: usize,
    /// Time value.
    pub t: f64,
    /// The frame's vertex positions, in the domain's vertex order.
    pub positions: &'a [DVec3],
    /// The vertex-wise linear blend at the same `t`
    /// (`psi_morph::Interpolator::linear_positions`).
    pub linear: &'a [DVec3],
    /// One expected normal per face: [`crate::field_normals`] of the target gradient field, or
    /// the domain normals for a plain check.
    pub expected_normals: &'a [DVec3],
    /// The solver's residual.
    pub residual: f64,
}

/// The metrics of a morph on one domain mesh: borrows the domain's geometry and faces, and
/// measures frames with [`Metrics::frame`] (`&self`, from any number of threads).
#[derive(Debug, Clone, Copy)]
pub struct Metrics<'a> {
    geometry: &'a FaceGeometry,
    faces: &'a [[u32; 3]],
}

impl<'a> Metrics<'a> {
    /// Metrics on the domain whose per-face geometry is `geometry` and whose faces are `faces`
    /// (shared by every model).
    ///
    /// # Panics
    /// If `faces` and `geometry` differ in length.
    pub fn new(geometry: &'a FaceGeometry, faces: &'a [[u32; 3]]) -> Self {
        assert_eq!(faces.len(), geometry.face_count(), "one face per face");
        Self { geometry, faces }
    }

    /// Measures one frame: volume and area of the frame and of its linear blend, distortion
    /// against the domain, flipped faces against the expected normals.
    ///
    /// # Panics
    /// If the expected normals are not one per face or a face index is out of range for the
    /// positions.
    pub fn frame(&self, sample: &Sample<'_>) -> FrameMetrics {
        let d = distortion(self.geometry, self.faces, sample.positions);
        FrameMetrics {
            frame: sample.frame,
            t: sample.t,
            volume: signed_volume(sample.positions, self.faces),
            area: surface_area(sample.positions, self.faces),
            linear_volume: signed_volume(sample.linear, self.faces),
            linear_area: surface_area(sample.linear, self.faces),
            distortion_mean: d.mean,
            distortion_max: d.max,
            flipped: flipped_faces(sample.positions, self.faces, sample.expected_normals),
            residual: sample.residual,
        }
    }
}
