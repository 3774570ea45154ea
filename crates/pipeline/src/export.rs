//! The export stage: exporters turn a solved frame into files.
//!
//! An [`Exporter`] runs in two places. [`Exporter::frame`] runs on the per-frame worker
//! threads and turns a frame into [`Artifact`]s (encoded bytes, not yet written): meshes,
//! previews, metrics. The runtime then writes every artifact atomically, in frame order, on one
//! thread, and calls [`Exporter::after_write`] (where the `command` exporter runs its program).
//! [`Exporter::partial`] makes the files of a partial run (its metrics rows); the files of the
//! whole sequence are made from the frames as written ([`crate::sequence`]). Built-ins are
//! chosen by name in [`exporters`].

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use psi_config::{OutputPlan, PreviewPlan};
use psi_io::{Encoded, MeshEncoder};
use psi_mesh::DVec3;
use psi_metrics::{Expected, FrameInfo, FrameMetrics, Metrics, Panel, Sample, Surface, Thresholds};
use psi_morph::{FrameSpec, Mix, PanelView, SolveStats};
use psi_ops::FaceGeometry;
use psi_render::{Camera, CameraSettings, Projection, Style};

use wait_timeout::ChildExt;

use crate::PipelineError;

/// A file to write, relative to the output folder.
#[derive(Debug, Clone)]
pub(crate) struct Artifact {
    /// Path relative to the output folder (`frames/0007.ply`).
    pub(crate) path: PathBuf,
    /// The file's content.
    pub(crate) content: Encoded,
}

impl Artifact {
    /// The file `path` with the bytes `bytes`.
    pub(crate) fn new(path: impl Into<PathBuf>, bytes: impl Into<Encoded>) -> Self {
        Self {
            path: path.into(),
            content: bytes.into(),
        }
    }
}

/// A computed frame, as exporters see it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct SolvedFrame<'a> {
    /// Frame index in the whole sequence.
    pub(crate) index: usize,
    /// Frame number (`[output] first_frame` + index).
    pub(crate) number: usize,
    /// Its time.
    pub(crate) t: f64,
    /// What it mixes.
    pub(crate) spec: &'a FrameSpec,
    /// The file stem shared by the frame's files (`0007`).
    pub(crate) stem: &'a str,
    /// The computed positions.
    pub(crate) positions: &'a [DVec3],
    /// The vertex-wise linear blend at the same time.
    pub(crate) linear: &'a [DVec3],
    /// What the solve achieved.
    pub(crate) stats: SolveStats,
    /// Whether the exporters saw the frame in its panel first ([`Exporter::panel`]): every
    /// solved frame does when an exporter [measures panels](Exporter::measures_panels); frames
    /// of the linear method never do.
    pub(crate) in_panel: bool,
}

/// A frame of a panel, as [`Exporter::panel`] sees it.
#[derive(Debug, Clone, Copy)]
pub(crate) struct PanelFrame {
    /// Frame index in the whole sequence.
    pub(crate) index: usize,
    /// Frame number (`[output] first_frame` + index).
    pub(crate) number: usize,
    /// Its time.
    pub(crate) t: f64,
}

/// One way of exporting frames.
pub(crate) trait Exporter: Send + Sync {
    /// Whether the exporter measures solved frames a panel at a time, side by side
    /// ([`Exporter::panel`]): the runtime then has the interpolator show every panel it solves
    /// (`psi_morph::Interpolator::frames_inspected`), with the normals the frames' fields ask
    /// for, which only a panel carries.
    fn measures_panels(&self) -> bool {
        false
    }

    /// A panel of solved frames side by side, before its frames reach [`Exporter::frame`]
    /// (runs on worker threads, in any order); `frames` are the panel's frames, lane by lane.
    fn panel(&self, _view: &PanelView<'_>, _frames: &[PanelFrame]) -> Result<(), PipelineError> {
        Ok(())
    }

    /// The files of one frame (runs on worker threads, in any order).
    fn frame(&self, frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError>;

    /// The per-frame files [`Exporter::frame`] writes for frame `index` with file stem `stem`
    /// (what a run keeps when it tidies the folder of an earlier run's frames).
    fn frame_paths(&self, _index: usize, _stem: &str) -> Vec<PathBuf> {
        Vec::new()
    }

    /// Runs after a frame's files are in place, in frame order; `written` are their absolute
    /// paths, every exporter's.
    fn after_write(&self, _frame: usize, _written: &[PathBuf]) -> Result<(), PipelineError> {
        Ok(())
    }

    /// The files of a partial run of the frames numbered `frames` (the sequence's own files
    /// are [`crate::sequence`]'s, made from the frames as written).
    fn partial(&self, _frames: &Range<usize>) -> Result<Vec<Artifact>, PipelineError> {
        Ok(Vec::new())
    }

    /// Every frame's metrics kept so far, in frame order (the metrics exporter's).
    fn rows(&self) -> Option<Vec<FrameMetrics>> {
        None
    }

    /// The inputs of the run changed, but not the reference model nor the domain (a session
    /// updated for new inputs keeps its exporters and their per-frame state); `inputs` are
    /// every input's new positions, in input order.
    fn inputs_changed(&mut self, _inputs: &[&[DVec3]]) {}

    /// A one-line summary for the end of the run, if the exporter has one.
    fn summary(&self) -> Option<String> {
        None
    }
}

/// What every exporter may need of the reference model and the sequence.
pub(crate) struct ExportContext<'a> {
    /// Every input's positions, in input order (the models, then the edited mesh).
    pub(crate) inputs: Vec<&'a [DVec3]>,
    /// The reference model's faces.
    pub(crate) faces: Arc<Vec<[u32; 3]>>,
    /// The reference model's attributes (carried to every output).
    pub(crate) attributes: Arc<psi_io::Attributes>,
    /// The number of vertices of every model.
    pub(crate) vertex_count: usize,
    /// The union of the bounds of every input model.
    pub(crate) bounds: (DVec3, DVec3),
    /// The domain's per-face geometry (for metrics).
    pub(crate) geometry: Arc<FaceGeometry>,
}

/// The exporters an output plan asks for, in the order their files are listed.
pub(crate) fn exporters(
    output: &OutputPlan,
    ctx: &ExportContext<'_>,
) -> Result<Vec<Box<dyn Exporter>>, PipelineError> {
    let mut out: Vec<Box<dyn Exporter>> = Vec::new();
    for &kind in &output.mesh {
        out.push(Box::new(MeshExporter {
            encoder: MeshEncoder::new(
                kind,
                ctx.vertex_count,
                &ctx.faces,
                &ctx.attributes,
                output.ply,
            )?,
        }));
    }
    if let Some(preview) = &output.preview {
        out.push(Box::new(PreviewExporter::new(preview, ctx)?));
    }
    if output.metrics {
        let mut metrics = MetricsExporter {
            metrics: Metrics::new(&ctx.geometry, &ctx.faces),
            geometry: ctx.geometry.clone(),
            keys: Vec::new(),
            faces: ctx.faces.clone(),
            rows: Mutex::new(BTreeMap::new()),
        };
        metrics.inputs_changed(&ctx.inputs);
        out.push(Box::new(metrics));
    }
    if let Some(words) = &output.command {
        out.push(Box::new(CommandExporter {
            words: words.clone(),
            timeout: output.command_timeout,
        }));
    }
    Ok(out)
}

/// Frame meshes: `frames/NNNN.ply` or `.obj`, with the reference's attributes.
struct MeshExporter {
    encoder: MeshEncoder,
}

impl Exporter for MeshExporter {
    fn frame(&self, frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError> {
        let [path] = <[PathBuf; 1]>::try_from(self.frame_paths(frame.index, frame.stem))
            .map_err(|_| PipelineError::Internal("one mesh file per frame".into()))?;
        Ok(vec![Artifact::new(
            path,
            self.encoder.encode(frame.positions)?,
        )])
    }

    fn frame_paths(&self, _index: usize, stem: &str) -> Vec<PathBuf> {
        let kind = self.encoder.kind();
        vec![Path::new("frames").join(format!("{stem}.{}", kind.extension()))]
    }
}

/// Rendered previews of every `every`-th frame: `preview/NNNN.exr`, `preview/NNNN.png`. (The
/// sheet and the GIF are the sequence's files, [`crate::sequence`].)
struct PreviewExporter {
    plan: PreviewPlan,
    camera: Camera,
    style: Style,
    faces: Arc<Vec<[u32; 3]>>,
}

impl PreviewExporter {
    fn new(plan: &PreviewPlan, ctx: &ExportContext<'_>) -> Result<Self, PipelineError> {
        Ok(Self {
            plan: plan.clone(),
            camera: preview_camera(plan, plan.width, plan.height, ctx.bounds)?,
            style: Style::default(),
            faces: ctx.faces.clone(),
        })
    }
}

/// The camera of the previews of `plan`, framing `bounds`, at `width` × `height` pixels.
pub(crate) fn preview_camera(
    plan: &PreviewPlan,
    width: u32,
    height: u32,
    bounds: (DVec3, DVec3),
) -> Result<Camera, PipelineError> {
    let settings = CameraSettings {
        azimuth_deg: plan.azimuth,
        elevation_deg: plan.elevation,
        projection: match plan.fov {
            Some(fov_y_deg) => Projection::Perspective { fov_y_deg },
            None => Projection::Orthographic,
        },
        padding: CameraSettings::default().padding,
        width,
        height,
    };
    Ok(Camera::try_new(&settings, bounds)?)
}

impl Exporter for PreviewExporter {
    fn frame(&self, frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError> {
        if !frame.index.is_multiple_of(self.plan.every) {
            return Ok(Vec::new());
        }
        let image = psi_render::render(frame.positions, &self.faces, &self.camera, &self.style)?;
        let mut files = Vec::new();
        let mut paths = self.frame_paths(frame.index, frame.stem).into_iter();
        if self.plan.exr {
            let bytes =
                psi_io::encode_exr_rgbaz(image.width, image.height, &image.rgba, &image.depth)?;
            files.push(Artifact::new(paths.next().unwrap_or_default(), bytes));
        }
        if self.plan.png {
            let srgb = psi_render::to_srgb8(&image);
            let bytes = psi_io::encode_png_rgba8(image.width, image.height, &srgb)?;
            files.push(Artifact::new(paths.next().unwrap_or_default(), bytes));
        }
        Ok(files)
    }

    /// `preview/NNNN.exr`, then `preview/NNNN.png`, of every `every`-th frame.
    fn frame_paths(&self, index: usize, stem: &str) -> Vec<PathBuf> {
        let dir = Path::new("preview");
        let mut paths = Vec::new();
        if index.is_multiple_of(self.plan.every) {
            if self.plan.exr {
                paths.push(dir.join(format!("{stem}.exr")));
            }
            if self.plan.png {
                paths.push(dir.join(format!("{stem}.png")));
            }
        }
        paths
    }
}

/// Per-frame metrics: one row per frame, kept for `metrics.csv` and `report.png` (the
/// sequence's files, [`crate::sequence`]) or written as `metrics.frames-A-B.csv` by a partial
/// run.
struct MetricsExporter {
    /// What every frame's metrics need of the domain, computed once.
    metrics: Metrics,
    /// The domain's geometry.
    geometry: Arc<FaceGeometry>,
    /// Every input's distortions face by face, which the frames between them may have.
    keys: Vec<Vec<f64>>,
    faces: Arc<Vec<[u32; 3]>>,
    rows: Mutex<BTreeMap<usize, FrameMetrics>>,
}

/// A model's distortions face by face, with a weight.
type Weighted<'a> = (&'a [f64], f64);

impl MetricsExporter {
    fn kept_rows(&self) -> Result<Vec<FrameMetrics>, PipelineError> {
        let rows = self
            .rows
            .lock()
            .map_err(|_| PipelineError::Internal("a metrics worker panicked".into()))?;
        Ok(rows.values().cloned().collect())
    }

    /// The distortions of the models `spec` lies between, and of its edit with the edit's
    /// weight.
    fn keys_of(&self, spec: &FrameSpec) -> (Vec<&[f64]>, Option<Weighted<'_>>) {
        let keys = keys(spec)
            .into_iter()
            .filter_map(|k| self.keys.get(k).map(Vec::as_slice))
            .collect();
        let edit = spec
            .edit
            .and_then(|e| Some((self.keys.get(e.model)?.as_slice(), e.weight)));
        (keys, edit)
    }

    fn keep(&self, rows: impl IntoIterator<Item = (usize, FrameMetrics)>) {
        if let Ok(mut kept) = self.rows.lock() {
            kept.extend(rows);
        }
    }
}

impl Exporter for MetricsExporter {
    /// Solved frames are measured a panel at a time, with flipped faces counted against the
    /// normals the frames' fields ask for.
    fn measures_panels(&self) -> bool {
        true
    }

    fn panel(&self, view: &PanelView<'_>, frames: &[PanelFrame]) -> Result<(), PipelineError> {
        let keys: Vec<_> = view.specs.iter().map(|s| self.keys_of(s)).collect();
        let infos: Vec<FrameInfo<'_>> = frames
            .iter()
            .zip(&keys)
            .zip(view.stats)
            .map(|((id, (keys, edit)), stats)| FrameInfo {
                frame: id.number,
                t: id.t,
                keys,
                edit: *edit,
                residual: stats.residual,
            })
            .collect();
        let rows = self.metrics.panel(&Panel {
            positions: view.positions,
            linear: view.linear,
            normals: view.normals,
            centroids: view.centroids,
            frames: &infos,
        });
        self.keep(frames.iter().map(|id| id.index).zip(rows));
        Ok(())
    }

    /// Frames that were not in a panel (the linear method's) are measured here, flips against
    /// the domain's normals.
    fn frame(&self, frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError> {
        if frame.in_panel {
            return Ok(Vec::new());
        }
        let (keys, edit) = self.keys_of(frame.spec);
        let row = self.metrics.frame(&Sample {
            info: FrameInfo {
                frame: frame.number,
                t: frame.t,
                keys: &keys,
                edit,
                residual: frame.stats.residual,
            },
            positions: frame.positions,
            linear: frame.linear,
            expected: Expected::Domain,
        });
        self.keep([(frame.index, row)]);
        Ok(Vec::new())
    }

    fn inputs_changed(&mut self, inputs: &[&[DVec3]]) {
        self.keys = inputs
            .iter()
            .map(|p| psi_metrics::face_distortions(&self.geometry, &self.faces, p))
            .collect();
    }

    fn partial(&self, frames: &Range<usize>) -> Result<Vec<Artifact>, PipelineError> {
        Ok(vec![Artifact::new(
            partial_metrics_name(frames),
            psi_metrics::csv(&self.kept_rows()?, Surface::of(&self.faces)).into_bytes(),
        )])
    }

    fn rows(&self) -> Option<Vec<FrameMetrics>> {
        self.kept_rows().ok()
    }

    fn summary(&self) -> Option<String> {
        let rows = self.kept_rows().ok()?;
        (!rows.is_empty()).then(|| psi_metrics::summary(&rows, &Thresholds::default()))
    }
}

/// The models a frame lies between, whose distortions its faces may have: a pair's source and
/// target, the models a blend or a rig frame weighs (an edit on top is allowed its own,
/// `FrameInfo::edit`).
fn keys(spec: &FrameSpec) -> Vec<usize> {
    match &spec.mix {
        Mix::Pair { source, target, .. } => vec![*source, *target],
        mix => mix
            .model_weights()
            .unwrap_or_default()
            .iter()
            .map(|m| m.0)
            .collect(),
    }
}

/// Runs a program for every written frame, with the frame's first file in place of `{path}`
/// (appended when no word is `{path}`); a non-zero exit stops the run, and so does a program
/// that runs longer than `timeout` (it is killed).
struct CommandExporter {
    words: Vec<String>,
    timeout: Option<std::time::Duration>,
}

impl Exporter for CommandExporter {
    fn frame(&self, _frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError> {
        Ok(Vec::new())
    }

    fn after_write(&self, frame: usize, written: &[PathBuf]) -> Result<(), PipelineError> {
        let Some(path) = written.first() else {
            return Ok(());
        };
        let path = path.to_string_lossy();
        let mut args: Vec<String> = self.words[1..]
            .iter()
            .map(|w| w.replace("{path}", &path))
            .collect();
        if !self.words.iter().any(|w| w.contains("{path}")) {
            args.push(path.to_string());
        }
        let program = self.words[0].clone();
        let fail = |status: String| PipelineError::Command {
            frame,
            program: program.clone(),
            status,
        };
        let mut child = std::process::Command::new(&program)
            .args(&args)
            .stdin(std::process::Stdio::null())
            .spawn()
            .map_err(|e| fail(format!("could not start: {e}")))?;
        let waited = match self.timeout {
            Some(limit) => child.wait_timeout(limit),
            None => child.wait().map(Some),
        };
        let status = match waited.map_err(|e| fail(format!("could not be waited for: {e}")))? {
            Some(status) => status,
            None => {
                let _ = child.kill();
                let _ = child.wait();
                let limit = self.timeout.unwrap_or_default().as_secs_f64();
                return Err(fail(format!(
                    "ran longer than output.command_timeout ({limit} s) and was stopped"
                )));
            }
        };
        if status.success() {
            Ok(())
        } else {
            Err(fail(match status.code() {
                Some(code) => format!("exited with status {code}"),
                None => "was killed by a signal".to_string(),
            }))
        }
    }
}

/// The metrics file of a partial run of the frames numbered `frames`.
pub(crate) fn partial_metrics_name(frames: &Range<usize>) -> String {
    format!("metrics.frames-{}-{}.csv", frames.start, frames.end)
}
