//! The validated plan: what a run will do, with absolute paths and indices instead of names.
//!
//! Every default lives here, as the `Default` of its type or a constant beside it; the builder
//! starts from them and overrides what the file sets. The choices that the interpolation and
//! the writers take are their own types ([`Method`], [`RotationBranch`], [`SolverKind`],
//! [`Translation`], [`FileKind`], [`PlyOptions`]), so a plan hands them over as they are.

use std::path::{Path, PathBuf};

pub use psi_fit::Bounds as FitBounds;
use psi_io::{FileKind, PlyOptions};
use psi_morph::branches::RotationBranch;
use psi_morph::{Method, SolverKind, Translation};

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
    /// How the Poisson systems are solved (default: [`SolverKind::Cholesky`]).
    pub solver: SolverKind,
    /// What is written where.
    pub output: OutputPlan,
    /// Local interpolation: regions with their own schedules.
    pub regions: Vec<Region>,
    /// An edit carried through the whole sequence.
    pub deformation: Option<Deformation>,
    /// The line of every key in the configuration file, for errors found once the meshes are
    /// read (an anchor beyond the vertex count).
    pub lines: KeyLines,
}

impl Plan {
    /// An error about the config value at dotted `key` (`method.translation.anchor`), with the
    /// file and the key's line.
    pub fn error_at(&self, key: &str, message: impl Into<String>) -> crate::ConfigErrors {
        crate::ConfigErrors(vec![crate::ConfigError {
            file: self.config_path.clone(),
            line: self.lines.line(key),
            key: key.to_string(),
            message: message.into(),
        }])
    }

    /// Every mesh file the plan reads: the models in order, then the edited mesh of
    /// `[deformation]` when there is one. Input `i` of a run is entry `i`.
    pub fn input_files(&self) -> Vec<InputFile> {
        let mut files: Vec<InputFile> = self
            .models
            .iter()
            .enumerate()
            .map(|(i, m)| InputFile {
                name: m.name.clone(),
                path: m.path.clone(),
                role: InputRole::Model(i),
                fit: m.fit.clone(),
            })
            .collect();
        if let Some(d) = &self.deformation {
            files.push(InputFile {
                name: EDITED_NAME.to_string(),
                path: d.edited.clone(),
                role: InputRole::Edited,
                fit: None,
            });
        }
        files
    }
}

/// The name [`Plan::input_files`] gives the edited mesh, for messages: the key that names it.
/// Inputs are told apart by their [`InputRole`], never by name (a model may have any name).
pub(crate) const EDITED_NAME: &str = "deformation.edited";

/// A mesh file a plan reads.
#[derive(Debug, Clone, PartialEq)]
pub struct InputFile {
    /// A name for messages: the model's name in `[models]`, or `deformation.edited` for the
    /// edited mesh.
    pub name: String,
    /// The file, absolute.
    pub path: PathBuf,
    /// What the file is to the run.
    pub role: InputRole,
    /// How the run fits the reference model onto this file's shape ([`ModelEntry::fit`]).
    pub fit: Option<FitPlan>,
}

/// What an input file is to a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputRole {
    /// Model `i` of `[models]`.
    Model(usize),
    /// The edited copy of the reference model (`[deformation] edited`).
    Edited,
}

/// One input model.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelEntry {
    /// Its name in `[models]`.
    pub name: String,
    /// Its file, absolute.
    pub path: PathBuf,
    /// `fit = "landmarks.txt"` (or a table): the file is a target of any connectivity, and the
    /// model is the reference model fitted onto it.
    pub fit: Option<FitPlan>,
}

/// How a model is fitted on load: `fit = "landmarks.txt"`, or `fit = { landmarks = …,
/// max_distance = …, … }` with any of the bounds of `psi fit`.
#[derive(Debug, Clone, PartialEq)]
pub struct FitPlan {
    /// The landmarks file (`psi fit`'s format), absolute.
    pub landmarks: PathBuf,
    /// The bounds the fit must keep (default: `psi fit`'s).
    pub bounds: FitBounds,
}

/// Frames and the path through the models.
#[derive(Debug, Clone, PartialEq)]
pub struct Sequence {
    /// Number of frames; frame `i` is at `t = i / (frames − 1)` (`t = 0` for a single frame).
    pub frames: usize,
    /// Key sequence, weighted blend or rig (default: keys through every model at evenly spaced
    /// times).
    pub mode: Mode,
    /// What happens outside every region.
    pub rest: Rest,
}

impl Sequence {
    /// The take of weight curves a rig sequence is driven by (`[sequence] curves`), if any.
    pub fn curves(&self) -> Option<&Curves> {
        match &self.mode {
            Mode::Rig(RigWeights::Curves(curves)) => Some(curves),
            _ => None,
        }
    }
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
        /// The weights over time: one per model, in model order (0 for a model a keyframe
        /// does not name); sorted by time, at least one keyframe.
        keyframes: Vec<Keyframe<Vec<f64>>>,
        /// What to do with weights that are negative or do not sum to 1.
        policy: WeightPolicy,
    },
    /// A rig: the first model is the base (and the domain), every other model a target, mixed
    /// with unnormalised per-frame weights ([`psi_morph::Mix::Rig`]).
    Rig(RigWeights),
}

/// Where a rig's weights come from.
#[derive(Debug, Clone, PartialEq)]
pub enum RigWeights {
    /// A captured take, one frame per row.
    Curves(Curves),
    /// `[[sequence.weights]]` keyframes: one weight per model in model order (the base's,
    /// index 0, is always 0: its weight is `1 − Σ` the targets'), sorted by time, at least one.
    Keyframes(Vec<Keyframe<Vec<f64>>>),
}

/// A take of weight curves (`[sequence] curves`), checked whole when the config is read: its
/// mapping of columns to targets and its row count (the frame count).
#[derive(Debug, Clone, PartialEq)]
pub struct Curves {
    /// The take; its targets are the models after the base, in model order.
    pub take: psi_curves::Take,
    /// `[sequence] fps`, for a take without a usable time column.
    pub fps: Option<f64>,
}

impl Curves {
    /// Frames per second: the take's time column's, else `fps`; `None` when neither tells.
    pub fn rate(&self) -> Option<f64> {
        self.take.rate().or(self.fps)
    }
}

/// The times of `n` keys spread evenly over the sequence (`0, 1/(n−1), …, 1`): the times of a
/// key sequence whose config gives none.
pub(crate) fn even_times(n: usize) -> Vec<f64> {
    (0..n).map(|i| i as f64 / (n.max(2) - 1) as f64).collect()
}

/// A value at one time of the sequence. Between two keyframes the value is interpolated
/// linearly; before the first and after the last it is held.
#[derive(Debug, Clone, PartialEq)]
pub struct Keyframe<T> {
    /// Time in `[0, 1]`.
    pub at: f64,
    /// The value at that time.
    pub value: T,
}

/// Easing of `t` within a segment or a region's schedule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Easing {
    /// Constant speed (the default).
    #[default]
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

/// What to do with blend weights that are negative or do not sum to 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum WeightPolicy {
    /// They are an error (the default).
    #[default]
    Strict,
    /// Weights are divided by their sum at every frame (negative weights stay an error).
    Normalize,
    /// Any weights are used as they are (extrapolation).
    Extrapolate,
}

/// What happens to vertices outside every region.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Rest {
    /// They follow the global schedule (`h = t`, eased like the sequence; the default).
    #[default]
    Global,
    /// They keep the source shape (`h = 0`); translation then anchors them by default.
    Frozen,
}

/// How in-between shapes are made. Default: Poisson on the first model, the default
/// translation, the shortest rotations.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct MethodPlan {
    /// Poisson or linear.
    pub interpolator: Method,
    /// Index of the domain model.
    pub domain: usize,
    /// The translation rule; `None` leaves it to the regions (the barycenter rule, or the
    /// frozen rest of a local interpolation anchored in place).
    pub translation: Option<Translation>,
    /// Which way each face's rotation goes round.
    pub rotation: RotationBranch,
}

/// The conjugate gradient's tolerance when the config gives none (relative to the bounding-box
/// diagonal).
pub(crate) const CG_TOLERANCE: f64 = 1e-6;

/// The conjugate gradient's iteration cap when the config gives none.
pub(crate) const CG_MAX_ITERATIONS: usize = 20_000;

/// Most frames in one sequence (over an hour at 24 fps). A run keeps about 0.85 KB per frame
/// for the manifest and the metrics until it ends: at most about 90 MB.
pub const MAX_FRAMES: usize = 100_000;

/// Most pixels of one preview image (`width × height`): a render keeps 20 bytes per pixel on
/// each worker, and the contact sheet 16 tiles of 4 bytes per pixel.
pub const MAX_PREVIEW_PIXELS: u64 = 16 * 1024 * 1024;

/// Longest `command_timeout`, in seconds (a week).
pub const MAX_COMMAND_TIMEOUT_S: f64 = 7.0 * 24.0 * 3600.0;

/// Where each key of a configuration file stands: dotted key (`sequence.frames`,
/// `regions[1].falloff`) to 1-based line. It says nothing about what a run does, so any two
/// are equal (a plan compares equal to the same plan with comments added above it).
#[derive(Debug, Clone, Default)]
pub struct KeyLines(pub(crate) std::collections::BTreeMap<String, usize>);

impl KeyLines {
    /// The line of `key`, or of the nearest enclosing table that the file names.
    pub fn line(&self, key: &str) -> Option<usize> {
        let mut key = key;
        loop {
            if let Some(&line) = self.0.get(key) {
                return Some(line);
            }
            key = &key[..key.rfind(['.', '['])?];
        }
    }
}

impl PartialEq for KeyLines {
    fn eq(&self, _other: &Self) -> bool {
        true
    }
}

/// What is written where.
#[derive(Debug, Clone, PartialEq)]
pub struct OutputPlan {
    /// The output folder, absolute.
    pub dir: PathBuf,
    /// Mesh formats of every frame (PLY, OBJ).
    pub mesh: Vec<FileKind>,
    /// How PLY frames are encoded.
    pub ply: PlyOptions,
    /// Write `metrics.csv` and `report.png`.
    pub metrics: bool,
    /// Rendered previews.
    pub preview: Option<PreviewPlan>,
    /// A program run for every written frame: the words of the command, `{path}` replaced by
    /// the frame's mesh file (appended when absent).
    pub command: Option<Vec<String>>,
    /// One-file animations of the whole sequence at the top of the folder (default: none),
    /// in the order the config names them, without repeats.
    pub animation: Vec<psi_anim::Format>,
    /// Frames per second of the animation files (default [`psi_anim::DEFAULT_FPS`]).
    pub fps: f64,
    /// The frame number of frame 0 (default 0): it names the frame files, counts `--frames`
    /// and is the first time code of the animation files.
    pub first_frame: usize,
    /// How long the command may run for one frame before it is stopped and the run fails
    /// (`None`: no limit).
    pub command_timeout: Option<std::time::Duration>,
}

/// The largest `[output] first_frame`: PC2 stores the start frame as a 32-bit float, exact for
/// integers up to 2^24, and the last frame number must stay below that.
pub const MAX_FRAME_NUMBER: usize = 1 << 24;

impl OutputPlan {
    /// The output of a config in the folder `base` that sets nothing: binary PLY frames with
    /// float positions and the metrics, in `base/out`.
    pub(crate) fn default_in(base: &Path) -> Self {
        Self {
            dir: base.join("out"),
            mesh: vec![FileKind::Ply],
            ply: PlyOptions::default(),
            metrics: true,
            preview: None,
            command: None,
            animation: Vec::new(),
            fps: psi_anim::DEFAULT_FPS,
            first_frame: 0,
            command_timeout: None,
        }
    }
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

impl Default for PreviewPlan {
    /// EXR previews of 512 × 512 pixels, 30° round and 20° up, a 30° field of view, of every
    /// frame, with the contact sheet and the animation.
    fn default() -> Self {
        Self {
            exr: true,
            png: false,
            width: 512,
            height: 512,
            azimuth: 30.0,
            elevation: 20.0,
            fov: Some(30.0),
            every: 1,
            sheet: true,
            animation: true,
        }
    }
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

impl Region {
    /// A region selecting with `selection`, with the defaults: no falloff, a transition over the
    /// whole sequence (`start = 0`, `end = 1`), no extra turns.
    pub fn new(name: String, selection: Selection) -> Self {
        Self {
            name,
            selection,
            falloff: 0.0,
            start: 0.0,
            end: 1.0,
            turns: 0,
        }
    }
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
    /// The edit's weight over time, sorted by time; one keyframe means a constant.
    pub weight: Vec<Keyframe<f64>>,
}

/// The edit's weight when the config gives none: the whole edit, throughout.
pub(crate) const DEFORMATION_WEIGHT: f64 = 1.0;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn easings_start_and_stop_on_the_keys() {
        assert_eq!(Easing::Smoothstep.apply(0.0), 0.0);
        assert_eq!(Easing::Smoothstep.apply(0.25), 0.15625);
        assert_eq!(Easing::Smoothstep.apply(1.0), 1.0);
        assert_eq!(Easing::Linear.apply(0.25), 0.25);
    }

    #[test]
    fn even_times_span_the_sequence() {
        assert_eq!(even_times(3), vec![0.0, 0.5, 1.0]);
        assert_eq!(even_times(2), vec![0.0, 1.0]);
    }
}
