//! Which frames deserve a look before anyone renders them.

use std::fmt;

use crate::FrameMetrics;

/// Limits beyond which a frame is flagged ([`Thresholds::flags`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Largest acceptable per-face distortion ([`crate::face_distortion`]). Default 0.45: a
    /// face stretched about three times more in one direction than in the other
    /// (`(k − 1) / √(2 (k² + 1))` is 0.447 for `k = 3`).
    pub distortion_max: f64,
    /// Largest acceptable number of flipped faces. Default 0: any flip is flagged.
    pub flipped_faces: usize,
    /// Largest acceptable solver residual, a length. Default infinite (off): a sensible limit
    /// depends on the mesh's size, e.g. `1e-6` times the bounding-box diagonal.
    pub residual: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            distortion_max: 0.45,
            flipped_faces: 0,
            residual: f64::INFINITY,
        }
    }
}

/// Why a frame was flagged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Flag {
    /// More faces flipped than [`Thresholds::flipped_faces`].
    Flipped {
        /// Number of flipped faces.
        faces: usize,
    },
    /// A face's distortion is above [`Thresholds::distortion_max`].
    Distorted {
        /// The frame's largest distortion.
        max: f64,
        /// The threshold.
        limit: f64,
    },
    /// The solver residual is above [`Thresholds::residual`].
    Residual {
        /// The frame's residual.
        residual: f64,
        /// The threshold.
        limit: f64,
    },
}

impl fmt::Display for Flag {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Flag::Flipped { faces: 1 } => write!(f, "1 flipped face"),
            Flag::Flipped { faces } => write!(f, "{faces} flipped faces"),
            Flag::Distorted { max, limit } => write!(f, "distortion {max:.3} > {limit}"),
            Flag::Residual { residual, limit } => write!(f, "residual {residual:e} > {limit:e}"),
        }
    }
}

impl Thresholds {
    /// The limits `row` exceeds, in the order flips, distortion, residual; empty for a good
    /// frame. A NaN value is flagged as well.
    pub fn flags(&self, row: &FrameMetrics) -> Vec<Flag> {
        let mut flags = Vec::new();
        if row.flipped.count > self.flipped_faces {
            flags.push(Flag::Flipped {
                faces: row.flipped.count,
            });
        }
        if exceeds(row.distortion_max, self.distortion_max) {
            flags.push(Flag::Distorted {
                max: row.distortion_max,
                limit: self.distortion_max,
            });
        }
        if exceeds(row.residual, self.residual) {
            flags.push(Flag::Residual {
                residual: row.residual,
                limit: self.residual,
            });
        }
        flags
    }
}

/// `value > limit`, and true for a NaN value.
fn exceeds(value: f64, limit: f64) -> bool {
    value > limit || value.is_nan()
}
