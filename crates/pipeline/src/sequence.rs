//! The files of a whole sequence: the contact sheet, the animated preview, `metrics.csv`,
//! `report.png` and the animation files of `[output] animation`.
//!
//! They are made from the frames **as written**: each frame's first mesh file
//! (`frames/NNNN.ply` or `.obj`) read back from the output folder, and each frame's row of
//! metrics. A complete `psi run` and `psi finish` (which assembles the shards of a farm run)
//! both call [`write_sequence`], so the two write the same bytes. Frames are read one at a
//! time, in order, and only those a file needs (every frame for animation files, the picked
//! frames for the sheet and the GIF): memory holds one frame, the sheet's tiles and the GIF's
//! small frames, never the sequence.

use std::ops::Range;
use std::path::{Path, PathBuf};

use psi_anim::{Animations, GltfOptions, Header};
use psi_config::{OutputPlan, PreviewPlan};
use psi_io::{FileKind, IoError};
use psi_mesh::DVec3;
use psi_metrics::{FrameMetrics, Surface, Thresholds};
use psi_render::{Camera, Style};

use crate::PipelineError;
use crate::export::preview_camera;
use crate::manifest::FileEntry;
use crate::schedule::frame_time;

/// Largest side of the animated preview's frames.
const ANIMATION_SIDE: u32 = 256;
/// Most frames in the animated preview (evenly picked).
const ANIMATION_FRAMES: usize = 240;
/// Tiles on the contact sheet.
const SHEET_TILES: usize = 16;
/// Size of `report.png`.
const REPORT_SIZE: (u32, u32) = (960, 720);

/// What the sequence's files need besides the frames: the reference model and the output plan.
pub(crate) struct SequenceInputs<'a> {
    /// The output plan (folder, mesh formats, previews, metrics, animation formats, time base).
    pub(crate) output: &'a OutputPlan,
    /// Frames in the sequence.
    pub(crate) frame_count: usize,
    /// The run's name (the config's stem): the animation files' prim, node and page title.
    pub(crate) name: String,
    /// The reference model's positions.
    pub(crate) reference: &'a [DVec3],
    /// The reference model's faces.
    pub(crate) faces: &'a [[u32; 3]],
    /// The reference model's attributes (UVs and colours for the animation files).
    pub(crate) attributes: &'a psi_io::Attributes,
    /// The union of the bounds of every input model (what the preview camera frames).
    pub(crate) bounds: (DVec3, DVec3),
}

/// What [`write_sequence`] wrote.
pub(crate) struct SequenceFiles {
    /// The files, in manifest order: sheet, GIF, `metrics.csv`, `report.png`, then the
    /// animation files in the order of `[output] animation` (`viewer.html` after the glb).
    pub(crate) files: Vec<FileEntry>,
    /// What a user should know about them (glTF frames left out, no page, …).
    pub(crate) notes: Vec<String>,
}

/// The path of frame `index`'s file of kind `kind`, relative to the output folder.
pub(crate) fn frame_file(
    output: &OutputPlan,
    frame_count: usize,
    index: usize,
    kind: FileKind,
) -> PathBuf {
    Path::new("frames").join(format!(
        "{}.{}",
        frame_stem(output, frame_count, index),
        kind.extension()
    ))
}

/// The file stem of frame `index` of `frame_count`: its frame number (`first_frame + index`)
/// in four digits, more when the last frame number needs them.
pub(crate) fn frame_stem(output: &OutputPlan, frame_count: usize, index: usize) -> String {
    let last = output.first_frame + frame_count.saturating_sub(1);
    let width = last.to_string().len().max(4);
    format!("{:0width$}", output.first_frame + index)
}

/// Writes the sequence's files into the output folder from the frames written there and the
/// metrics `rows` (one per frame, in order; ignored without `[output] metrics`). Every file is
/// written atomically; the animation files go into place together, only once all are
/// complete.
pub(crate) fn write_sequence(
    inputs: &SequenceInputs<'_>,
    rows: &[FrameMetrics],
) -> Result<SequenceFiles, PipelineError> {
    let output = inputs.output;
    let out = &output.dir;
    let mut previews = match &output.preview {
        Some(plan) => Some(Previews::new(plan, inputs)?),
        None => None,
    };
    let mut notes = Vec::new();
    let mut animations = if output.animation.is_empty() {
        None
    } else {
        let (header, carried) = animation_header(inputs);
        notes.extend(carried);
        Some(Animations::create(
            out,
            header,
            &output.animation,
            &GltfOptions::default(),
        )?)
    };
    let kind = output.mesh.first().copied();
    for index in 0..inputs.frame_count {
        let picked = previews.as_ref().is_some_and(|p| p.wants(index));
        if !(picked || animations.is_some()) {
            continue;
        }
        let Some(kind) = kind else {
            return Err(PipelineError::Internal(
                "the sequence's files need frame files".into(),
            ));
        };
        let positions = read_frame(
            out,
            &frame_file(output, inputs.frame_count, index, kind),
            inputs.reference.len(),
        )?;
        if let Some(a) = &mut animations {
            a.push(&positions)?;
        }
        if let Some(p) = &mut previews {
            p.frame(
                index,
                frame_time(index, inputs.frame_count),
                &positions,
                inputs.faces,
            )?;
        }
    }
    let mut files = Vec::new();
    let mut write = |path: &str, bytes: Vec<u8>| -> Result<(), PipelineError> {
        psi_io::write_atomic_bytes(out.join(path), &bytes)?;
        files.push(FileEntry::new(Path::new(path), &bytes.into()));
        Ok(())
    };
    if let Some(p) = previews {
        for (path, bytes) in p.finish()? {
            write(path, bytes)?;
        }
    }
    if output.metrics {
        write(
            "metrics.csv",
            psi_metrics::csv(rows, Surface::of(inputs.faces)).into_bytes(),
        )?;
        let (w, h) = REPORT_SIZE;
        let rgb = psi_metrics::report_png_rgb(rows, &Thresholds::default(), w, h)
            .map_err(|e| PipelineError::Internal(format!("drawing report.png failed: {e}")))?;
        let rgba: Vec<u8> = rgb
            .chunks_exact(3)
            .flat_map(|p| [p[0], p[1], p[2], 255])
            .collect();
        write("report.png", psi_io::encode_png_rgba8(w, h, &rgba)?)?;
    }
    if let Some(a) = animations {
        for written in a.finish()? {
            notes.extend(written.notes.iter().cloned());
            files.push(hash_file(out, &written.path)?);
        }
    }
    Ok(SequenceFiles { files, notes })
}

/// The header of the animation files, with what a user should know about the attributes
/// left out.
fn animation_header(inputs: &SequenceInputs<'_>) -> (Header, Vec<String>) {
    let mut header = Header::new(
        inputs.name.clone(),
        inputs.reference.to_vec(),
        inputs.faces.to_vec(),
        inputs.frame_count,
    );
    let notes = header.carry_attributes(inputs.attributes);
    header.fps = inputs.output.fps;
    header.first_frame = inputs.output.first_frame as i64;
    (header, notes)
}

/// The positions of the frame file `path` (relative to `out`), which must have `vertices`
/// vertices.
pub(crate) fn read_frame(
    out: &Path,
    path: &Path,
    vertices: usize,
) -> Result<Vec<DVec3>, PipelineError> {
    let full = out.join(path);
    let mesh = psi_io::read_mesh(&full)?.mesh;
    if mesh.vertex_count() != vertices {
        return Err(IoError::new(
            &full,
            psi_io::ErrorKind::Mismatch,
            format!(
                "{} vertices, the run's models have {vertices}",
                mesh.vertex_count()
            ),
        )
        .into());
    }
    Ok(mesh.positions().to_vec())
}

/// The manifest entry of a file in place, hashed as it is read.
fn hash_file(out: &Path, path: &Path) -> Result<FileEntry, PipelineError> {
    let relative = path.strip_prefix(out).unwrap_or(path).to_path_buf();
    let (bytes, blake3) = hash_path(path)?;
    Ok(FileEntry {
        path: relative,
        bytes,
        blake3,
    })
}

/// The size and BLAKE3 hash (hex) of the file at `path`, read in pieces.
pub(crate) fn hash_path(path: &Path) -> Result<(usize, String), IoError> {
    let file = std::fs::File::open(path).map_err(|e| IoError::from_io(path, "cannot read", e))?;
    let mut hasher = blake3::Hasher::new();
    let bytes = hasher
        .update_reader(file)
        .map_err(|e| IoError::from_io(path, "cannot read", e))?
        .count();
    Ok((bytes as usize, hasher.finalize().to_hex().to_string()))
}

/// The contact sheet and the animated preview, rendered from the frames they pick.
struct Previews {
    plan: PreviewPlan,
    camera: Camera,
    /// The GIF's camera when the previews are larger than [`ANIMATION_SIDE`].
    small: Option<Camera>,
    style: Style,
    sheet_frames: Vec<usize>,
    animation_frames: Vec<usize>,
    /// The sheet's tiles with their `t`, in frame order.
    tiles: Vec<(f64, Vec<u8>)>,
    /// The GIF's frames, in frame order.
    gif: Vec<Vec<u8>>,
}

impl Previews {
    fn new(plan: &PreviewPlan, inputs: &SequenceInputs<'_>) -> Result<Self, PipelineError> {
        let camera = preview_camera(plan, plan.width, plan.height, inputs.bounds)?;
        let rendered: Vec<usize> = (0..inputs.frame_count).step_by(plan.every).collect();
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
            Some(preview_camera(plan, w, h, inputs.bounds)?)
        } else {
            None
        };
        Ok(Self {
            plan: plan.clone(),
            camera,
            small,
            style: Style::default(),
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
            tiles: Vec::new(),
            gif: Vec::new(),
        })
    }

    /// Whether frame `index` is on the sheet or in the GIF.
    fn wants(&self, index: usize) -> bool {
        self.sheet_frames.binary_search(&index).is_ok()
            || self.animation_frames.binary_search(&index).is_ok()
    }

    /// Renders frame `index` (at `t`) where the sheet or the GIF picks it.
    fn frame(
        &mut self,
        index: usize,
        t: f64,
        positions: &[DVec3],
        faces: &[[u32; 3]],
    ) -> Result<(), PipelineError> {
        let sheet = self.sheet_frames.binary_search(&index).is_ok();
        let gif = self.animation_frames.binary_search(&index).is_ok();
        let render = |camera: &Camera| -> Result<Vec<u8>, PipelineError> {
            let image = psi_render::render(positions, faces, camera, &self.style)?;
            Ok(psi_render::to_srgb8(&image))
        };
        let small = match (&self.small, gif) {
            (Some(camera), true) => Some(render(camera)?),
            _ => None,
        };
        let full = if sheet || (gif && small.is_none()) {
            Some(render(&self.camera)?)
        } else {
            None
        };
        if gif {
            self.gif.extend(small.or_else(|| full.clone()));
        }
        if let (true, Some(full)) = (sheet, full) {
            self.tiles.push((t, full));
        }
        Ok(())
    }

    /// `preview/sheet.png` and `preview/animation.gif`, as asked for.
    fn finish(self) -> Result<Vec<(&'static str, Vec<u8>)>, PipelineError> {
        let mut files = Vec::new();
        if !self.tiles.is_empty() {
            let columns = (self.tiles.len() as f64).sqrt().ceil() as u32;
            let (w, h, rgba) =
                psi_render::contact_sheet(&self.tiles, self.plan.width, self.plan.height, columns);
            files.push(("preview/sheet.png", psi_io::encode_png_rgba8(w, h, &rgba)?));
        }
        if !self.gif.is_empty() {
            let camera = self.small.as_ref().unwrap_or(&self.camera);
            let frames: Vec<&Vec<u8>> = self.gif.iter().collect();
            let bytes = psi_io::encode_gif(camera.width(), camera.height(), &frames, 1000 / 24)?;
            files.push(("preview/animation.gif", bytes));
        }
        Ok(files)
    }
}

/// What a partial run of the frames numbered `frames` leaves to `psi finish`, if anything.
pub(crate) fn left_to_finish(output: &OutputPlan, frames: &Range<usize>) -> Option<String> {
    let mut files: Vec<&str> = Vec::new();
    if let Some(p) = &output.preview {
        if p.sheet {
            files.push("preview/sheet.png");
        }
        if p.animation {
            files.push("preview/animation.gif");
        }
    }
    if output.metrics {
        files.extend(["metrics.csv", "report.png"]);
    }
    for format in &output.animation {
        files.push(format.file_name());
        if *format == psi_anim::Format::Gltf {
            files.push(psi_anim::VIEWER_FILE);
        }
    }
    (!files.is_empty()).then(|| {
        format!(
            "frames {}..{} are part of the sequence: {} are written by `psi finish` once every frame is there",
            frames.start,
            frames.end,
            files.join(", ")
        )
    })
}

/// What a run of `plan` writes, one line per kind of file, for `psi check`: the frame files,
/// the previews, the metrics and the animation files (with their sizes where known, and what
/// the writers will note). Reads the reference model for the animation files.
pub fn planned_files(plan: &psi_config::Plan) -> Result<Vec<String>, PipelineError> {
    let output = &plan.output;
    let total = plan.sequence.frames;
    let mut lines = Vec::new();
    for kind in &output.mesh {
        let (a, b) = (
            frame_file(output, total, 0, *kind),
            frame_file(output, total, total - 1, *kind),
        );
        lines.push(format!(
            "{} … {} ({total} frames)",
            a.display(),
            b.display()
        ));
    }
    if let Some(p) = &output.preview {
        for (on, ext) in [(p.exr, "exr"), (p.png, "png")] {
            if on {
                let rendered = total.div_ceil(p.every);
                lines.push(format!(
                    "preview/{}.{ext} … preview/{}.{ext} ({rendered} previews, {} × {} pixels)",
                    frame_stem(output, total, 0),
                    frame_stem(output, total, (rendered - 1) * p.every),
                    p.width,
                    p.height
                ));
            }
        }
        if p.sheet {
            lines.push("preview/sheet.png".into());
        }
        if p.animation {
            lines.push("preview/animation.gif".into());
        }
    }
    if output.metrics {
        lines.extend(["metrics.csv".to_string(), "report.png".to_string()]);
    }
    if !output.animation.is_empty() {
        let files = plan.input_files();
        let reference = crate::load::read_input(&files[0].name, &files[0].path)?;
        let (header, carried) = animation_header(&SequenceInputs {
            output,
            frame_count: total,
            name: crate::manifest::run_name(plan),
            reference: reference.loaded.mesh.positions(),
            faces: reference.loaded.mesh.faces(),
            attributes: &reference.loaded.attributes,
            bounds: (DVec3::ZERO, DVec3::ONE),
        });
        let planned = Animations::plan(&header, &output.animation, &GltfOptions::default())
            .map_err(|e| {
                IoError::new(
                    output.dir.join("animation.glb"),
                    psi_io::ErrorKind::Mismatch,
                    e,
                )
            })?;
        for file in planned {
            let size = match file.bytes {
                Some(b) => format!(" ({:.1} MB)", b as f64 / 1e6),
                None => String::new(),
            };
            let notes: String = file.notes.iter().map(|n| format!("; {n}")).collect();
            lines.push(format!("{}{size}{notes}", file.name));
        }
        lines.extend(carried.into_iter().map(|n| format!("note: {n}")));
        lines.push(format!(
            "animation files: {} fps, frame {} at time code {}",
            output.fps, output.first_frame, output.first_frame
        ));
    }
    Ok(lines)
}
