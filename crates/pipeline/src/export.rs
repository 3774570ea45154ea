//! The export stage: exporters turn a solved frame into files.
//!
//! An [`Exporter`] runs in two places. [`Exporter::frame`] runs on the per-frame worker
//! threads and turns a frame into [`Artifact`]s (encoded bytes, not yet written): meshes,
//! previews, metrics. The runtime then writes every artifact atomically, in frame order, on one
//! thread, and calls [`Exporter::after_write`] (where the `command` exporter runs its program).
//! [`Exporter::finish`] makes the sequence-level files (contact sheet, animation, metrics table)
//! after the last frame. Built-ins are chosen by name in [`exporters`].

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

use psi_config::{OutputPlan, PreviewPlan};
use psi_io::{Encoded, MeshEncoder};
use psi_mesh::DVec3;
use psi_metrics::{Expected, FrameMetrics, Metrics, Sample, Surface, Thresholds};
use psi_morph::{FrameSpec, Mix, SolveStats};
use psi_ops::FaceGeometry;
use psi_render::{Camera, CameraSettings, Projection, Style};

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
    /// The normals the frame's target gradient field asks for, one per face, not of unit
    /// length (`psi_morph::Frame::normals`): there when an exporter
    /// [needs them](Exporter::needs_normals), except for the linear method.
    pub(crate) expected_normals: Option<&'a [DVec3]>,
}

/// One way of exporting frames.
pub(crate) trait Exporter: Send + Sync {
    /// Whether [`Exporter::frame`] reads [`SolvedFrame::expected_normals`] (the interpolator
    /// computes them only when an exporter needs them).
    fn needs_normals(&self) -> bool {
        false
    }

    /// The files of one frame (runs on worker threads, in any order).
    fn frame(&self, frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError>;

    /// Runs after a frame's files are in place, in frame order; `written` are their absolute
    /// paths, every exporter's.
    fn after_write(&self, _frame: usize, _written: &[PathBuf]) -> Result<(), PipelineError> {
        Ok(())
    }

    /// Sequence-level files, once the selected `frames` are exported; `complete` tells
    /// whether they are the whole sequence.
    fn finish(
        &self,
        _frames: &Range<usize>,
        _complete: bool,
    ) -> Result<Vec<Artifact>, PipelineError> {
        Ok(Vec::new())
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
    /// Number of frames in the sequence.
    pub(crate) frame_count: usize,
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
        let kind = self.encoder.kind();
        Ok(vec![Artifact::new(
            Path::new("frames").join(format!("{}.{}", frame.stem, kind.extension())),
            self.encoder.encode(frame.positions)?,
        )])
    }
}

/// Largest side of the animated preview's frames.
const ANIMATION_SIDE: u32 = 256;
/// Most frames in the animated preview (evenly picked).
const ANIMATION_FRAMES: usize = 240;
/// Tiles on the contact sheet.
const SHEET_TILES: usize = 16;

/// Rendered previews: `preview/NNNN.exr`, `preview/NNNN.png`, and at the end
/// `preview/sheet.png` and `preview/animation.gif`.
struct PreviewExporter {
    plan: PreviewPlan,
    camera: Camera,
    small: Option<Camera>,
    style: Style,
    faces: Arc<Vec<[u32; 3]>>,
    sheet_frames: Vec<usize>,
    animation_frames: Vec<usize>,
    kept: Mutex<BTreeMap<usize, Kept>>,
}

/// What the sequence-level previews keep of a frame.
#[derive(Default)]
struct Kept {
    t: f64,
    sheet: Option<Vec<u8>>,
    animation: Option<Vec<u8>>,
}

impl PreviewExporter {
    fn new(plan: &PreviewPlan, ctx: &ExportContext<'_>) -> Result<Self, PipelineError> {
        let settings = |width: u32, height: u32| CameraSettings {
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
        let camera = Camera::try_new(&settings(plan.width, plan.height), ctx.bounds)?;
        let rendered: Vec<usize> = (0..ctx.frame_count).step_by(plan.every).collect();
        let pick = |tiles: usize| -> Vec<usize> {
            psi_render::sheet_picks(rendered.len(), tiles)
                .into_iter()
                .map(|i| rendered[i])
                .collect()
        };
        let scale = (f64::from(ANIMATION_SIDE) / f64::from(plan.width.max(plan.height))).min(1.0);
        let small = if plan.animation && scale < 1.0 {
            let (w, h) = (
                ((f64::from(plan.width) * scale).round() as u32).max(1),
                ((f64::from(plan.height) * scale).round() as u32).max(1),
            );
            Some(Camera::try_new(&settings(w, h), ctx.bounds)?)
        } else {
            None
        };
        Ok(Self {
            plan: plan.clone(),
            camera,
            small,
            style: Style::default(),
            faces: ctx.faces.clone(),
            sheet_frames: if plan.sheet {
                pick(SHEET_TILES)
            } else {
                Vec::new()
            },
            animation_frames: if plan.animation {
                pick(ANIMATION_FRAMES)
            } else {
                Vec::new()
            },
            kept: Mutex::new(BTreeMap::new()),
        })
    }

    fn keep(&self, index: usize, update: impl FnOnce(&mut Kept)) {
        if let Ok(mut kept) = self.kept.lock() {
            update(kept.entry(index).or_default());
        }
    }
}

impl Exporter for PreviewExporter {
    fn frame(&self, frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError> {
        if !frame.index.is_multiple_of(self.plan.every) {
            return Ok(Vec::new());
        }
        let image = psi_render::render(frame.positions, &self.faces, &self.camera, &self.style)?;
        let mut files = Vec::new();
        let dir = Path::new("preview");
        if self.plan.exr {
            let bytes =
                psi_io::encode_exr_rgbaz(image.width, image.height, &image.rgba, &image.depth)?;
            files.push(Artifact::new(
                dir.join(format!("{}.exr", frame.stem)),
                bytes,
            ));
        }
        let wants_sheet = self.sheet_frames.binary_search(&frame.index).is_ok();
        let wants_animation = self.animation_frames.binary_search(&frame.index).is_ok();
        if self.plan.png || wants_sheet || (wants_animation && self.small.is_none()) {
            let srgb = psi_render::to_srgb8(&image);
            if self.plan.png {
                let bytes = psi_io::encode_png_rgba8(image.width, image.height, &srgb)?;
                files.push(Artifact::new(
                    dir.join(format!("{}.png", frame.stem)),
                    bytes,
                ));
            }
            self.keep(frame.index, |k| {
                k.t = frame.t;
                if wants_animation && self.small.is_none() {
                    k.animation = Some(srgb.clone());
                }
                if wants_sheet {
                    k.sheet = Some(srgb);
                }
            });
        }
        if let (true, Some(small)) = (wants_animation, &self.small) {
            let image = psi_render::render(frame.positions, &self.faces, small, &self.style)?;
            let srgb = psi_render::to_srgb8(&image);
            self.keep(frame.index, |k| {
                k.t = frame.t;
                k.animation = Some(srgb);
            });
        }
        Ok(files)
    }

    fn finish(
        &self,
        _frames: &Range<usize>,
        complete: bool,
    ) -> Result<Vec<Artifact>, PipelineError> {
        if !complete {
            return Ok(Vec::new());
        }
        let kept = self
            .kept
            .lock()
            .map_err(|_| PipelineError::Internal("a preview worker panicked".into()))?;
        let mut files = Vec::new();
        let sheet: Vec<(f64, Vec<u8>)> = kept
            .values()
            .filter_map(|k| Some((k.t, k.sheet.clone()?)))
            .collect();
        if !sheet.is_empty() {
            let columns = (sheet.len() as f64).sqrt().ceil() as u32;
            let (w, h, rgba) =
                psi_render::contact_sheet(&sheet, self.plan.width, self.plan.height, columns);
            let bytes = psi_io::encode_png_rgba8(w, h, &rgba)?;
            files.push(Artifact::new(PathBuf::from("preview/sheet.png"), bytes));
        }
        let frames: Vec<&Vec<u8>> = kept.values().filter_map(|k| k.animation.as_ref()).collect();
        if !frames.is_empty() {
            let camera = self.small.as_ref().unwrap_or(&self.camera);
            let bytes = psi_io::encode_gif(camera.width(), camera.height(), &frames, 1000 / 24)?;
            files.push(Artifact::new(PathBuf::from("preview/animation.gif"), bytes));
        }
        Ok(files)
    }
}

/// Size of `report.png`.
const REPORT_SIZE: (u32, u32) = (960, 720);

/// Per-frame metrics: `metrics.csv` (every selected frame) and `report.png` (complete runs).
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

impl MetricsExporter {
    fn rows(&self) -> Result<Vec<FrameMetrics>, PipelineError> {
        let rows = self
            .rows
            .lock()
            .map_err(|_| PipelineError::Internal("a metrics worker panicked".into()))?;
        Ok(rows.values().cloned().collect())
    }
}

impl Exporter for MetricsExporter {
    /// Flipped faces are counted against the normals the frame's field asks for.
    fn needs_normals(&self) -> bool {
        true
    }

    fn frame(&self, frame: &SolvedFrame<'_>) -> Result<Vec<Artifact>, PipelineError> {
        let keys: Vec<&[f64]> = keys(frame.spec)
            .into_iter()
            .filter_map(|k| self.keys.get(k).map(Vec::as_slice))
            .collect();
        let edit = frame
            .spec
            .edit
            .and_then(|e| Some((self.keys.get(e.model)?.as_slice(), e.weight)));
        let row = self.metrics.frame(&Sample {
            keys: &keys,
            edit,
            frame: frame.index,
            t: frame.t,
            positions: frame.positions,
            linear: frame.linear,
            expected: match frame.expected_normals {
                Some(normals) => Expected::Normals(normals),
                None => Expected::Domain,
            },
            residual: frame.stats.residual,
        });
        if let Ok(mut rows) = self.rows.lock() {
            rows.insert(frame.index, row);
        }
        Ok(Vec::new())
    }

    fn inputs_changed(&mut self, inputs: &[&[DVec3]]) {
        self.keys = inputs
            .iter()
            .map(|p| psi_metrics::face_distortions(&self.geometry, &self.faces, p))
            .collect();
    }

    fn finish(
        &self,
        frames: &Range<usize>,
        complete: bool,
    ) -> Result<Vec<Artifact>, PipelineError> {
        let rows = self.rows()?;
        let name = if complete {
            "metrics.csv".to_string()
        } else {
            format!("metrics.frames-{}-{}.csv", frames.start, frames.end)
        };
        let mut files = vec![Artifact::new(
            PathBuf::from(name),
            psi_metrics::csv(&rows, Surface::of(&self.faces)).into_bytes(),
        )];
        if complete {
            let (w, h) = REPORT_SIZE;
            let rgb = psi_metrics::report_png_rgb(&rows, &Thresholds::default(), w, h)
                .map_err(|e| PipelineError::Internal(format!("drawing report.png failed: {e}")))?;
            let rgba: Vec<u8> = rgb
                .chunks_exact(3)
                .flat_map(|p| [p[0], p[1], p[2], 255])
                .collect();
            files.push(Artifact::new(
                PathBuf::from("report.png"),
                psi_io::encode_png_rgba8(w, h, &rgba)?,
            ));
        }
        Ok(files)
    }

    fn summary(&self) -> Option<String> {
        let rows = self.rows().ok()?;
        (!rows.is_empty()).then(|| psi_metrics::summary(&rows, &Thresholds::default()))
    }
}

/// The models a frame lies between, whose distortions its faces may have: a pair's source and
/// target, the models a blend or a rig frame weighs (an edit on top is allowed its own,
/// `Sample::edit`).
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
/// (appended when no word is `{path}`); a non-zero exit stops the run.
struct CommandExporter {
    words: Vec<String>,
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
        let status = std::process::Command::new(&program)
            .args(&args)
            .stdin(std::process::Stdio::null())
            .status()
            .map_err(|e| fail(format!("could not start: {e}")))?;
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
