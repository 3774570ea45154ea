//! Which frames deserve a look before anyone renders them.

use std::fmt;

use crate::FrameMetrics;

/// Limits beyond which a frame is flagged ([`Thresholds::flags`]): what the interpolation
/// adds to the models it interpolates, not what the models already have.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// Largest acceptable distortion added by the interpolation
    /// ([`FrameMetrics::distortion_added`]: a face's [`crate::face_distortion`] beyond its
    /// largest in the frame's keys). Default 0.1: for a face that is a similarity in the keys,
    /// a stretch about 1.3 times more in one direction than in the other
    /// (`(k − 1) / √(2 (k² + 1))` is 0.106 for `k = 1.3`).
    pub distortion_added: f64,
    /// Largest acceptable number of flipped faces. Default 0: any flip is flagged.
    pub flipped_faces: usize,
    /// Largest acceptable solver residual, a length. Default infinite (off): a sensible limit
    /// depends on the mesh's size, e.g. `1e-6` times the bounding-box diagonal.
    pub residual: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Self {
            distortion_added: 0.1,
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
    /// The interpolation adds more distortion than [`Thresholds::distortion_added`].
    Distorted {
        /// The frame's [`FrameMetrics::distortion_added`].
        added: f64,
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
            Flag::Distorted { added, limit } => {
                write!(f, "distortion {added:.3} beyond the keys' > {limit}")
            }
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
        if exceeds(row.distortion_added, self.distortion_added) {
            flags.push(Flag::Distorted {
                added: row.distortion_added,
                limit: self.distortion_added,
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
