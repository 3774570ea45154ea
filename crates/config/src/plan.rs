//! The validated plan: what a run will do, with absolute paths and indices instead of names.

use std::path::PathBuf;

/// A validated configuration. Paths are absolute; model names are resolved to indices into
/// [`Plan::models`] (the first model is the reference).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The configuration file, absolute.
    pub config_path: PathBuf,
    /// The input models, in the order of `[models]`.
    pub models: Vec<ModelEntry>,
    /// Frames and the path through the models.
    pub sequence: Sequence,
    /// How in-between shapes are made.
    pub method: MethodPlan,
    /// How the Poisson systems are solved.
    pub solver: SolverPlan,
    /// What is written where.
    pub output: OutputPlan,
    /// Local interpolation: regions with their own schedules.
    pub regions: Vec<Region>,
    /// An edit carried through the whole sequence.
    pub deformation: Option<Deformation>,
}

impl Plan {
    /// Every mesh file the plan reads, as `(name, path)`: the models in order, then the edited
    /// mesh of `[deformation]` (named `edited`) when there is one.
    pub fn input_files(&self) -> Vec<(String, PathBuf)> {
        let mut files: Vec<(String, PathBuf)> = self
            .models
            .iter()
            .map(|m| (m.name.clone(), m.path.clone()))
            .collect();
        if let Some(d) = &self.deformation {
            files.push(("edited".to_string(), d.edited.clone()));
        }
        files
    }
}

/// One input model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelEntry {
    /// Its name in `[models]`.
    pub name: String,
    /// Its file, absolute.
    pub path: PathBuf,
}

/// Frames and the path through the models.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// Number of frames; frame `i` is at `t = i / (frames − 1)` (`t = 0` for a single frame).
    pub frames: usize,
    /// Key sequence or weighted blend.
    pub mode: Mode,
    /// What happens outside every region.
    pub rest: Rest,
}

/// How the sequence moves through the models.
#[derive(Debug, Clone, PartialEq)]
pub enum Mode {
    /// A path through models (`a → b → c`): between consecutive keys, the two-model
    /// interpolation with the earlier key as source.
    Keys {
        /// Model indices, in path order (at least two).
        keys: Vec<usize>,
        /// The time of each key: starts at 0, ends at 1, strictly increasing.
        times: Vec<f64>,
        /// Easing within each segment.
        easing: Easing,
    },
    /// A weighted blend of all models, with weights animated by keyframes.
    Blend {
        /// Keyframes, sorted by time, at least one.
        keyframes: Vec<WeightKey>,
        /// What to do with weights that are negative or do not sum to 1.
        policy: WeightPolicy,
    },
}

/// Easing of `t` within a segment or a region's schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Easing {
    /// Constant speed.
    Linear,
    /// `3s² − 2s³`: starts and stops smoothly, so keys are held a moment.
    Smoothstep,
}

impl Easing {
    /// Applies the easing to `s ∈ [0, 1]`.
    pub fn apply(self, s: f64) -> f64 {
        match self {
            Easing::Linear => s,
            Easing::Smoothstep => s * s * (3.0 - 2.0 * s),
        }
    }
}

/// Blend weights at one time.
#[derive(Debug, Clone, PartialEq)]
pub struct WeightKey {
    /// Time in `[0, 1]`.
    pub at: f64,
    /// One weight per model, in model order (0 for models the keyframe does not name).
    pub weights: Vec<f64>,
}

/// What to do with blend weights that are negative or do not sum to 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum WeightPolicy {
    /// They are an error (the default).
    Strict,
    /// Weights are divided by their sum at every frame (negative weights stay an error).
    Normalize,
    /// Any weights are used as they are (extrapolation).
    Extrapolate,
}

/// What happens to vertices outside every region.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rest {
    /// They follow the global schedule (`h = t`, eased like the sequence).
    Global,
    /// They keep the source shape (`h = 0`); translation then anchors them by default.
    Frozen,
}

/// How in-between shapes are made.
#[derive(Debug, Clone, PartialEq)]
pub struct MethodPlan {
    /// Poisson or linear.
    pub interpolator: Interpolator,
    /// Index of the domain model.
    pub domain: usize,
    /// The translation rule; `None` means the default (barycenter, or anchoring the frozen
    /// rest of a local interpolation).
    pub translation: Option<Translation>,
    /// Which way each face's rotation goes round.
    pub rotation: Rotation,
}

/// The interpolation method.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Interpolator {
    /// Poisson Shape Interpolation.
    Poisson,
    /// Vertex-wise linear blending (the baseline).
    Linear,
}

/// The translation rule, as configured.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Translation {
    /// Barycenters follow the linear blend.
    Barycenter,
    /// These vertices are held at their blended positions.
    Anchor(Vec<u32>),
}

/// Choice of rotation branch per face.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rotation {
    /// The shortest way round (angle ≤ π), as in the paper.
    Shortest,
    /// Branches chosen to be continuous across neighbouring faces and from key to key.
    Consistent,
}

/// How the Poisson systems are solved.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum SolverPlan {
    /// Sparse Cholesky, factored once.
    Cholesky,
    /// Conjugate gradient.
    ConjugateGradient {
        /// Tolerance relative to the bounding-box diagonal.
        tolerance: f64,
        /// Iteration cap.
        max_iterations: usize,
    },
}

/// A mesh format to write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum MeshFormat {
    /// PLY.
    Ply,
    /// Wavefront OBJ.
    Obj,
}

/// What is written where.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputPlan {
    /// The output folder, absolute.
    pub dir: PathBuf,
    /// Mesh formats of every frame.
    pub mesh: Vec<MeshFormat>,
    /// PLY as ascii instead of binary little-endian.
    pub ply_ascii: bool,
    /// Positions as double instead of float.
    pub double: bool,
    /// Write `metrics.csv` and `report.png`.
    pub metrics: bool,
    /// Rendered previews.
    pub preview: Option<PreviewPlan>,
    /// A program run for every written frame: the words of the command, `{path}` replaced by
    /// the frame's mesh file (appended when absent).
    pub command: Option<Vec<String>>,
}

/// Rendered previews.
#[derive(Debug, Clone, PartialEq)]
pub struct PreviewPlan {
    /// Write `preview/NNNN.exr`.
    pub exr: bool,
    /// Write `preview/NNNN.png`.
    pub png: bool,
    /// Image width in pixels.
    pub width: u32,
    /// Image height in pixels.
    pub height: u32,
    /// Camera azimuth in degrees.
    pub azimuth: f64,
    /// Camera elevation in degrees.
    pub elevation: f64,
    /// Vertical field of view in degrees; `None` for an orthographic camera.
    pub fov: Option<f64>,
    /// Render every k-th frame.
    pub every: usize,
    /// Write `preview/sheet.png`.
    pub sheet: bool,
    /// Write `preview/animation.gif`.
    pub animation: bool,
}

/// A region of local interpolation.
#[derive(Debug, Clone, PartialEq)]
pub struct Region {
    /// Its name, unique.
    pub name: String,
    /// Which vertices it holds.
    pub selection: Selection,
    /// Width of the smooth border, as a fraction of the bounding-box diagonal.
    pub falloff: f64,
    /// Its transition starts at this `t`.
    pub start: f64,
    /// And ends at this `t`.
    pub end: f64,
    /// Extra full turns of the rotations inside the region (for turns beyond 360°).
    pub turns: i32,
}

/// How a region selects vertices.
#[derive(Debug, Clone, PartialEq)]
pub enum Selection {
    /// Vertex ids listed in a file, one per line (absolute path).
    Vertices(PathBuf),
    /// Vertices of the reference model within a sphere.
    Sphere {
        /// Centre.
        center: [f64; 3],
        /// Radius.
        radius: f64,
    },
    /// A per-vertex property of the reference model, in `[0, 1]`.
    Property(String),
}

/// An edit carried through the sequence.
#[derive(Debug, Clone, PartialEq)]
pub struct Deformation {
    /// The edited copy of the reference model, absolute.
    pub edited: PathBuf,
    /// The edit's weight over time: `(at, weight)` keyframes, sorted; one keyframe means a
    /// constant.
    pub weight: Vec<(f64, f64)>,
}

/// Piecewise-linear interpolation of sorted `(at, value)` keyframes, constant beyond the ends.
pub fn keyframe_value(keys: &[(f64, f64)], t: f64) -> f64 {
    match keys {
        [] => 0.0,
        [(_, v)] => *v,
        _ => {
            let i = keys.partition_point(|(at, _)| *at <= t);
            if i == 0 {
                keys[0].1
            } else if i == keys.len() {
                keys[keys.len() - 1].1
            } else {
                let ((a, va), (b, vb)) = (keys[i - 1], keys[i]);
                va + (vb - va) * (t - a) / (b - a)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keyframes_interpolate_and_clamp() {
        let k = [(0.2, 1.0), (0.6, 3.0)];
        assert_eq!(keyframe_value(&k, 0.0), 1.0);
        assert_eq!(keyframe_value(&k, 0.4), 2.0);
        assert_eq!(keyframe_value(&k, 1.0), 3.0);
        assert_eq!(keyframe_value(&[(0.0, 0.5)], 0.9), 0.5);
        assert_eq!(Easing::Smoothstep.apply(0.5), 0.5);
        assert_eq!(Easing::Smoothstep.apply(1.0), 1.0);
    }
}
