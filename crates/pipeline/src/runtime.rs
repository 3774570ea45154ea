//! The runtime: runs the per-model stages once, then streams frames through bounded channels.
//!
//! ```text
//!  producer ──groups──▶ workers × N ──frames──▶ writer (this thread)
//!  (frame groups)       blend, compose,          reorders, writes atomically in frame
//!                       solve, export            order, runs after-write hooks, manifest
//! ```
//!
//! Channels are bounded, so at most a few groups per worker are in flight and memory does not
//! grow with the sequence. Any error stops everything: the failing thread sets a shared flag,
//! the others stop taking work, every thread is joined (scoped threads), and the first error is
//! returned once.

use std::collections::BTreeMap;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use std::time::Duration;

use crossbeam_channel::{RecvTimeoutError, bounded};
use psi_config::{InputRole, Mode, Plan};
use psi_mesh::DVec3;
use psi_morph::{
    FrameSpec, Interpolator, Mix, Model, MorphError, MorphOptions, PanelView, Transition,
    Translation,
};

use crate::cleanup;
use crate::export::{Artifact, ExportContext, Exporter, PanelFrame, SolvedFrame, exporters};
use crate::load::{Input, load_inputs, union_bounds};
use crate::lock::{self, Access, FolderLock};
use crate::manifest::{FileEntry, MANIFEST, Manifest, partial_manifest_name, run_name};
use crate::regions::{self, memberships};
use crate::schedule::{Blender, Composer, Specs, blender, composer, frame_time};
use crate::sequence;
use crate::{PipelineError, Reporter};

/// Frames computed together on one worker (assembled and solved side by side in one call) in a
/// sequence of `mode`: a panel, or for blends and rigs, whose assembly reads each model's
/// transforms once for a whole group, [`psi_morph::FRAMES_PER_GROUP`].
fn group_size(mode: &Mode) -> usize {
    match mode {
        Mode::Blend { .. } | Mode::Rig(_) => psi_morph::FRAMES_PER_GROUP,
        Mode::Keys { .. } => psi_morph::FRAMES_PER_PANEL,
    }
}

/// Which frames a run computes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// Only the frames numbered in this range (`--frames A..B` or `A-B`; frame numbers count
    /// from `[output] first_frame`).
    pub frames: Option<Range<usize>>,
    /// Only shard `index` (1-based) of `count` contiguous shards (`--shard I/N`).
    pub shard: Option<(usize, usize)>,
}

impl Selection {
    /// The indices of the frames selected out of `total` numbered from `first`, as a range;
    /// an error when empty or out of range.
    pub fn resolve(&self, total: usize, first: usize) -> Result<Range<usize>, PipelineError> {
        let mut range = 0..total;
        if let Some(r) = &self.frames {
            if r.start >= r.end || r.start < first || r.end > first + total {
                let inclusive = if r.end > r.start {
                    format!(" ({}-{})", r.start, r.end - 1)
                } else {
                    String::new()
                };
                return Err(PipelineError::Selection(format!(
                    "--frames {}..{}{inclusive} does not fit the sequence's {total} frames, numbered {first}..{} ({first}-{})",
                    r.start,
                    r.end,
                    first + total,
                    first + total - 1
                )));
            }
            range = r.start - first..r.end - first;
        }
        if let Some((i, n)) = self.shard {
            if n == 0 || i == 0 || i > n {
                return Err(PipelineError::Selection(format!(
                    "--shard {i}/{n}: the shard index must be between 1 and {n}"
                )));
            }
            let len = range.end - range.start;
            let (lo, hi) = ((i - 1) * len / n, i * len / n);
            range = range.start + lo..range.start + hi;
        }
        Ok(range)
    }
}

/// The per-model work of a plan, done once: inputs read and checked, transforms extracted,
/// the domain factored, the blender, composer and exporters built.
pub struct Prepared {
    /// The plan.
    pub plan: Plan,
    /// The models (and the edited mesh last, when there is one).
    pub(crate) inputs: Vec<Input>,
    /// Warnings worth showing (degenerate faces, faces blended linearly, …).
    pub warnings: Vec<String>,
    /// What the readers noted about the inputs (triangulated polygons, skipped elements, …).
    pub notes: Vec<String>,
    interpolator: Interpolator,
    blender: Box<dyn Blender>,
    composer: Option<Box<dyn Composer>>,
    /// A rig take's row hashes ([`Blender::row_hashes`]), which watch mode compares.
    row_hashes: Option<Vec<u64>>,
    exporters: Vec<Box<dyn Exporter>>,
    /// The union of the input bounds (what the preview camera frames).
    bounds: (DVec3, DVec3),
    /// The files written so far for each frame, kept across runs of this session (watch mode
    /// regenerates a few frames and still writes the manifest of all of them).
    written: Mutex<BTreeMap<usize, Vec<FileEntry>>>,
    /// The output folder's lock when the session holds it between runs
    /// ([`Prepared::hold_folder`]).
    held: Mutex<Option<FolderLock>>,
}

/// Runs the per-model stages of `plan` (load, correspondence check, transform extraction,
/// factorization) with up to `threads` threads for reading.
pub fn prepare(plan: &Plan, threads: usize) -> Result<Prepared, PipelineError> {
    prepare_reusing(plan, threads, None)
}

/// [`prepare`], reusing the per-model work of `previous` that the new inputs leave unchanged
/// (see [`Interpolator::rebuild`]).
fn prepare_reusing(
    plan: &Plan,
    threads: usize,
    previous: Option<&Prepared>,
) -> Result<Prepared, PipelineError> {
    let files = plan.input_files();
    let inputs = load_inputs(&files, threads)?;
    check_anchors(plan, inputs[0].loaded.mesh.vertex_count())?;
    let notes: Vec<String> = inputs
        .iter()
        .flat_map(|i| {
            i.loaded
                .notes
                .iter()
                .map(move |n| format!("{}: {n}", i.path.display()))
        })
        .collect();
    let mut warnings = Vec::new();
    let reference = &inputs[0];
    let member = memberships(&plan.regions, reference)?;
    let options = MorphOptions {
        turns: regions::turns(&plan.regions, &member, reference.loaded.mesh.faces()),
        rotation: plan.method.rotation,
        domain: plan.method.domain,
        method: plan.method.interpolator,
        translation: regions::translation(
            plan.method.translation.as_ref(),
            plan.sequence.rest,
            &member,
        ),
        solver: plan.solver,
    };
    let models: Vec<Model> = inputs
        .iter()
        .map(|i| Model {
            name: i.name.clone(),
            mesh: i.loaded.mesh.clone(),
        })
        .collect();
    let interpolator = match previous {
        Some(p) => p.interpolator.rebuild(models, &options),
        None => Interpolator::new(models, &options),
    }
    .map_err(|e| match e {
        // The interpolator checks that the models correspond; name their files.
        MorphError::Mismatch {
            index, mismatch, ..
        } => PipelineError::Mismatch {
            reference: inputs[0].path.clone(),
            other: inputs[index].path.clone(),
            mismatch,
        },
        e => e.into(),
    })?;
    warnings.extend(interpolator.warnings().iter().cloned());
    if let Some(c) = plan.sequence.curves() {
        warnings.extend(c.take.mapping().warnings());
    }
    let blender = blender(plan, member);
    let edited = files.iter().position(|f| f.role == InputRole::Edited);
    let composer = composer(plan, edited);
    match blender.targets() {
        // A rig: every target's transforms from the base (and the edit's), nothing else.
        Some(mut targets) => {
            targets.extend(edited);
            warnings.extend(interpolator.prepare_targets(&targets)?);
        }
        None => {
            // The key sequence's pairs in order (consistent branches follow it in time), then
            // every other pair a frame reads: those an edit adds to each of the blender's pairs.
            let mut pairs = blender.pairs();
            if let Some(composer) = composer.as_deref() {
                for (source, target) in blender.pairs() {
                    let spec = FrameSpec {
                        mix: Mix::Pair {
                            source,
                            target,
                            h: Transition::Uniform(0.0),
                        },
                        edit: composer.edit(0.0),
                    };
                    for pair in spec.pairs() {
                        if !pairs.contains(&pair) {
                            pairs.push(pair);
                        }
                    }
                }
            }
            warnings.extend(interpolator.prepare(&pairs)?);
        }
    }
    let row_hashes = blender.row_hashes()?;
    let bounds = union_bounds(&inputs);
    let ctx = ExportContext {
        inputs: inputs.iter().map(|i| i.loaded.mesh.positions()).collect(),
        faces: Arc::new(reference.loaded.mesh.faces().to_vec()),
        attributes: Arc::new(reference.loaded.attributes.clone()),
        vertex_count: reference.loaded.mesh.vertex_count(),
        bounds,
        geometry: interpolator.geometry().clone(),
    };
    let exporters = exporters(&plan.output, &ctx)?;
    Ok(Prepared {
        plan: plan.clone(),
        inputs,
        warnings,
        notes,
        interpolator,
        blender,
        composer,
        row_hashes,
        exporters,
        bounds,
        written: Mutex::new(BTreeMap::new()),
        held: Mutex::new(None),
    })
}

/// Every anchor of `[method] translation` names a vertex of the reference model.
fn check_anchors(plan: &Plan, vertex_count: usize) -> Result<(), PipelineError> {
    if let Some(Translation::Anchor(ids)) = &plan.method.translation
        && let Some(id) = ids.iter().find(|&&id| id as usize >= vertex_count)
    {
        return Err(plan
            .error_at(
                "method.translation.anchor",
                format!(
                    "vertex id {id} is beyond the reference model's {vertex_count} vertices \
                     (ids count from 0)"
                ),
            )
            .into());
    }
    Ok(())
}

/// The outcome of [`Prepared::update`]: the session to use from now on and the frames to
/// write again.
pub struct Update {
    /// The session for the current inputs.
    pub session: Prepared,
    /// Frames whose content changed and must be written again (sorted).
    pub frames: Vec<usize>,
    /// True when the plan itself changed (every frame is written again).
    pub plan_changed: bool,
    /// The files of the inputs that changed (empty when the plan changed).
    pub changed: Vec<PathBuf>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunReport {
    /// Frames written.
    pub frames: Range<usize>,
    /// Every file written, relative to the output folder, in order.
    pub files: Vec<PathBuf>,
    /// The manifest's file name.
    pub manifest: PathBuf,
    /// One-line summaries of the exporters (the metrics' worst frame and volume range).
    pub summaries: Vec<String>,
    /// What a user should know about the files (glTF frames left out; the files a partial run
    /// leaves to `psi finish`), one sentence each.
    pub notes: Vec<String>,
}

/// One computed frame travelling from a worker to the writer: its files with their manifest
/// entries (hashed on the worker).
struct Done {
    index: usize,
    files: Vec<(Artifact, FileEntry)>,
}

impl Prepared {
    /// The specs of the frames, read in frame order.
    pub(crate) fn specs(&self) -> Result<Specs<'_>, PipelineError> {
        Specs::new(
            self.blender.as_ref(),
            self.composer.as_deref(),
            self.plan.sequence.frames,
        )
    }

    /// Re-reads the inputs of `plan` and works out what changed against this session: a new
    /// config (any difference in the plan) or a new reference or domain model means every frame;
    /// otherwise only the frames that read a changed model are written again, and the
    /// exporters' per-frame state (metrics rows, preview tiles) carries over, so that the
    /// outputs end up as a fresh run on the new inputs would write them. Nothing changed: no
    /// frames. On error the session comes back unchanged with the error, so the last good
    /// output stays in place.
    pub fn update(
        self,
        plan: &Plan,
        threads: usize,
    ) -> Result<Update, Box<(Prepared, PipelineError)>> {
        let reuse = (*plan == self.plan).then_some(&self);
        let mut fresh = match prepare_reusing(plan, threads, reuse) {
            Ok(p) => p,
            Err(e) => return Err(Box::new((self, e))),
        };
        // The folder's lock goes with the session that writes there from now on.
        if let Ok(mut held) = self.held.lock()
            && held.as_ref().is_some_and(|l| l.dir == plan.output.dir)
        {
            fresh.held = Mutex::new(held.take());
        }
        let all: Vec<usize> = (0..plan.sequence.frames).collect();
        if *plan != self.plan {
            return Ok(Update {
                session: fresh,
                frames: all,
                plan_changed: true,
                changed: Vec::new(),
            });
        }
        let changed: Vec<usize> = (0..fresh.inputs.len())
            .filter(|&i| fresh.inputs[i].hash != self.inputs[i].hash)
            .collect();
        let mut files: Vec<PathBuf> = changed
            .iter()
            .map(|&i| fresh.inputs[i].path.clone())
            .collect();
        // A take's rows: the frames whose weights changed (the plan holds its row count).
        let rows: Vec<usize> = match (&fresh.row_hashes, &self.row_hashes) {
            (Some(new), Some(old)) => (0..new.len())
                .filter(|&f| old.get(f) != Some(&new[f]))
                .collect(),
            _ => Vec::new(),
        };
        if let (false, Some(c)) = (rows.is_empty(), plan.sequence.curves()) {
            files.push(c.take.path().to_path_buf());
        }
        if changed.is_empty() && rows.is_empty() {
            // The session stays: it keeps the folder's lock if only the fresh one held it.
            if let (Ok(mut mine), Ok(mut theirs)) = (self.held.lock(), fresh.held.lock())
                && mine.is_none()
            {
                *mine = theirs.take();
            }
            return Ok(Update {
                session: self,
                frames: Vec::new(),
                plan_changed: false,
                changed: Vec::new(),
            });
        }
        let everything = changed.contains(&0)
            || changed.contains(&plan.method.domain)
            || (plan.output.preview.is_some() && fresh.bounds != self.bounds);
        let frames = if everything {
            all
        } else {
            let frames = match fresh.frames_reading(&changed, &rows) {
                Ok(frames) => frames,
                Err(e) => return Err(Box::new((self, e))),
            };
            fresh.exporters = self.exporters;
            let positions: Vec<&[DVec3]> = fresh
                .inputs
                .iter()
                .map(|i| i.loaded.mesh.positions())
                .collect();
            for exporter in &mut fresh.exporters {
                exporter.inputs_changed(&positions);
            }
            fresh.written = self.written;
            frames
        };
        Ok(Update {
            session: fresh,
            frames,
            plan_changed: false,
            changed: files,
        })
    }

    /// The frames that read one of the `changed` models, or whose take row is among `rows`
    /// (sorted).
    fn frames_reading(
        &self,
        changed: &[usize],
        rows: &[usize],
    ) -> Result<Vec<usize>, PipelineError> {
        let mut specs = self.specs()?;
        let mut frames = Vec::new();
        for f in 0..self.plan.sequence.frames {
            let reads = specs.spec(f)?.models();
            if rows.binary_search(&f).is_ok() || changed.iter().any(|k| reads.contains(k)) {
                frames.push(f);
            }
        }
        Ok(frames)
    }

    /// Computes and writes the selected frames with `threads` workers; `config_text` is
    /// hashed into the manifest.
    pub fn run(
        &self,
        selection: &Selection,
        threads: usize,
        config_text: &str,
        reporter: &dyn Reporter,
    ) -> Result<RunReport, PipelineError> {
        let range = selection.resolve(self.plan.sequence.frames, self.plan.output.first_frame)?;
        self.run_selected(Frames::Range(range), threads, config_text, reporter)
    }

    /// Takes the output folder's lock for the whole sequence and holds it until this session
    /// (or the session [`Prepared::update`] makes of it, for the same folder) is dropped: what
    /// `psi watch` does, so that no other run writes between its generations.
    pub fn hold_folder(&self, config_text: &str) -> Result<(), PipelineError> {
        let dir = &self.plan.output.dir;
        create_folder(dir)?;
        let mut held = self
            .held
            .lock()
            .map_err(|_| PipelineError::Internal("a writer panicked".into()))?;
        if held.as_ref().is_none_or(|l| l.dir != *dir) {
            *held = Some(lock::acquire(
                dir,
                &self.run_id(config_text),
                Access::Whole,
            )?);
        }
        Ok(())
    }

    /// What identifies a run in the folder lock: psi's version, the config's text, every
    /// input's hash (with a fitted model's landmarks file's) and a rig's take's (parts of one
    /// run agree on all of them).
    fn run_id(&self, config_text: &str) -> String {
        let mut hasher = blake3::Hasher::new();
        hasher.update(env!("CARGO_PKG_VERSION").as_bytes());
        hasher.update(&[0]);
        hasher.update(config_text.as_bytes());
        for input in &self.inputs {
            hasher.update(&[0]);
            hasher.update(input.hash.as_bytes());
            if let Some(fit) = &input.fit {
                hasher.update(fit.landmarks_blake3.as_bytes());
            }
        }
        if let Some(curves) = self.plan.sequence.curves() {
            hasher.update(&[0]);
            hasher.update(curves.take.blake3().as_bytes());
        }
        hasher.finalize().to_hex().to_string()
    }

    /// Whether this plan writes the frame file `path` (relative to the output folder,
    /// `frames/0007.ply`).
    fn writes(&self, path: &Path) -> bool {
        let (output, total) = (&self.plan.output, self.plan.sequence.frames);
        let Some(stem) = path.file_stem().and_then(|s| s.to_str()) else {
            return false;
        };
        let index = stem
            .parse::<usize>()
            .ok()
            .and_then(|number| number.checked_sub(output.first_frame));
        match index {
            Some(index) if index < total && sequence::frame_stem(output, total, index) == stem => {
                self.exporters
                    .iter()
                    .any(|e| e.frame_paths(index, stem).iter().any(|p| p == path))
            }
            _ => false,
        }
    }

    /// Computes and writes the given frames (sorted, distinct), then the sequence-level files
    /// and the manifest. Once this session has written every frame of the sequence (in one run
    /// or several), the manifest is `manifest.json` and lists every frame's files, with the
    /// contact sheet, animation and metrics of the whole sequence; before that, a partial run
    /// of frames `A..B` writes `manifest.frames-A-B.json` and `metrics.frames-A-B.csv`.
    pub fn run_frames(
        &self,
        frames: &[usize],
        threads: usize,
        config_text: &str,
        reporter: &dyn Reporter,
    ) -> Result<RunReport, PipelineError> {
        let total = self.plan.sequence.frames;
        if frames.windows(2).any(|w| w[0] >= w[1]) || frames.last().is_some_and(|&f| f >= total) {
            return Err(PipelineError::Internal(
                "frames to run must be sorted, distinct and in range".into(),
            ));
        }
        self.run_selected(Frames::List(frames), threads, config_text, reporter)
    }

    /// [`Prepared::run_frames`] for frames given as a range or a list.
    fn run_selected(
        &self,
        frames: Frames<'_>,
        threads: usize,
        config_text: &str,
        reporter: &dyn Reporter,
    ) -> Result<RunReport, PipelineError> {
        let total = self.plan.sequence.frames;
        if reporter.cancelled() {
            return Err(PipelineError::Interrupted { written: 0 });
        }
        let out = &self.plan.output.dir;
        create_folder(out)?;
        let range = match (frames.first(), frames.last()) {
            (Some(a), Some(b)) => a..b + 1,
            _ => 0..0,
        };
        let _lock = self.enter_folder(&range, config_text)?;
        for sub in ["frames", "preview"] {
            if sub == "frames" || self.plan.output.preview.is_some() {
                create_folder(&out.join(sub))?;
            }
        }
        let group = group_size(&self.plan.sequence.mode);
        let groups = groups(frames.iter(), group);
        let cancel = AtomicBool::new(false);
        let threads = threads.max(1);
        // The producer reads each group's specs as it schedules the group (a rig's take row by
        // row), so at most the groups in this channel and on the workers are held at a time.
        let mut specs = self.specs()?;
        let (job_tx, job_rx) = bounded::<Result<Vec<(usize, FrameSpec)>, PipelineError>>(threads);
        let (done_tx, done_rx) = bounded::<Result<Done, PipelineError>>(2 * threads * group);
        reporter.begin(frames.len());
        let frame_list = frames.clone();
        let result = std::thread::scope(|s| {
            let cancel_ref = &cancel;
            s.spawn(move || {
                for g in groups {
                    if cancel_ref.load(Ordering::Relaxed) {
                        break;
                    }
                    let job: Result<Vec<_>, _> =
                        g.iter().map(|&i| Ok((i, specs.spec(i)?))).collect();
                    let failed = job.is_err();
                    if job_tx.send(job).is_err() || failed {
                        break;
                    }
                }
                drop(job_tx);
            });
            for _ in 0..threads {
                let (job_rx, done_tx) = (job_rx.clone(), done_tx.clone());
                let cancel = &cancel;
                s.spawn(move || {
                    for job in job_rx.iter() {
                        if cancel.load(Ordering::Relaxed) {
                            break;
                        }
                        let done = match job {
                            Ok(job) => self.compute(job),
                            Err(e) => vec![Err(e)],
                        };
                        for done in done {
                            let failed = done.is_err();
                            if done_tx.send(done).is_err() || failed {
                                cancel.store(true, Ordering::Relaxed);
                                return;
                            }
                        }
                    }
                });
            }
            drop((job_rx, done_tx));
            let result = self.write_in_order(&done_rx, frame_list.iter(), reporter);
            if result.is_err() {
                cancel.store(true, Ordering::Relaxed);
            }
            drop(done_rx);
            result
        });
        result?;
        let written = self
            .written
            .lock()
            .map_err(|_| PipelineError::Internal("a writer panicked".into()))?;
        let complete = (0..total).all(|f| written.contains_key(&f));
        let mut files: Vec<FileEntry> = if complete {
            written.values().flatten().cloned().collect()
        } else {
            frames
                .iter()
                .flat_map(|f| written[&f].iter().cloned())
                .collect()
        };
        drop(written);
        let first = self.plan.output.first_frame;
        let numbers = range.start + first..range.end + first;
        let mut notes = Vec::new();
        if complete {
            let rows = self.exporters.iter().find_map(|e| e.rows());
            let sequence = sequence::write_sequence(
                &self.sequence_inputs(),
                rows.as_deref().unwrap_or_default(),
            )?;
            files.extend(sequence.files);
            notes.extend(sequence.notes);
        } else {
            for exporter in &self.exporters {
                for artifact in exporter.partial(&numbers)? {
                    write_artifact(out, &artifact)?;
                    files.push(FileEntry::new(&artifact.path, &artifact.content));
                }
            }
            notes.extend(sequence::left_to_finish(&self.plan.output, &numbers));
        }
        let summaries = self.exporters.iter().filter_map(|e| e.summary()).collect();
        let (manifest_name, covered) = if complete {
            (PathBuf::from(MANIFEST), first..first + total)
        } else {
            (partial_manifest_name(&numbers), numbers.clone())
        };
        let manifest = Manifest::new(&self.plan, config_text, &self.inputs, &covered, &files);
        psi_io::write_atomic_bytes(out.join(&manifest_name), &manifest.to_json())?;
        reporter.end();
        Ok(RunReport {
            frames: numbers,
            files: files.into_iter().map(|f| f.path).collect(),
            manifest: manifest_name,
            summaries,
            notes,
        })
    }

    /// What the sequence's files need of this session.
    fn sequence_inputs(&self) -> sequence::SequenceInputs<'_> {
        let reference = &self.inputs[0].loaded;
        sequence::SequenceInputs {
            output: &self.plan.output,
            frame_count: self.plan.sequence.frames,
            name: run_name(&self.plan),
            reference: reference.mesh.positions(),
            faces: reference.mesh.faces(),
            attributes: &reference.attributes,
            bounds: self.bounds,
        }
    }

    /// Locks and tidies the output folder for a run over `range` (see `cleanup`): the lock
    /// returned is held for the run, unless the session holds one already.
    fn enter_folder(
        &self,
        range: &Range<usize>,
        config_text: &str,
    ) -> Result<Option<FolderLock>, PipelineError> {
        let out = &self.plan.output.dir;
        let writes = |p: &Path| self.writes(p);
        let held = self
            .held
            .lock()
            .map_err(|_| PipelineError::Internal("a writer panicked".into()))?;
        // Manifests name frames by number (counted from `first_frame`).
        let first = self.plan.output.first_frame;
        let numbers = range.start + first..range.end + first;
        if let Some(lock) = held.as_ref().filter(|l| l.dir == *out) {
            cleanup::prepare_folder(out, &numbers, lock.alone, &writes)?;
            return Ok(None);
        }
        let access = if *range == (0..self.plan.sequence.frames) {
            Access::Whole
        } else {
            Access::Part
        };
        let mut lock = lock::acquire(out, &self.run_id(config_text), access)?;
        cleanup::prepare_folder(out, &numbers, lock.alone, &writes)?;
        lock.share()?;
        Ok(Some(lock))
    }

    /// Blends, composes, solves and exports one group of frames.
    fn compute(&self, job: Vec<(usize, FrameSpec)>) -> Vec<Result<Done, PipelineError>> {
        let total = self.plan.sequence.frames;
        let (group, specs): (Vec<usize>, Vec<FrameSpec>) = job.into_iter().unzip();
        let id = |index: usize| PanelFrame {
            index,
            number: self.plan.output.first_frame + index,
            t: frame_time(index, total),
        };
        let panels = self.interpolator.solver().is_some()
            && self.exporters.iter().any(|e| e.measures_panels());
        let mut failed = None;
        let computed = if panels {
            let mut inspect = |view: PanelView<'_>| {
                let frames: Vec<PanelFrame> = group[view.first..][..view.specs.len()]
                    .iter()
                    .map(|&index| id(index))
                    .collect();
                for exporter in self.exporters.iter().filter(|e| e.measures_panels()) {
                    if let Err(e) = exporter.panel(&view, &frames) {
                        failed.get_or_insert(e);
                    }
                }
            };
            self.interpolator.frames_inspected(&specs, &mut inspect)
        } else {
            self.interpolator.frames(&specs)
        };
        if let Some(e) = failed {
            return vec![Err(e)];
        }
        let frames = match computed {
            Ok(f) => f,
            Err(e) => return vec![Err(self.frame_error(e, &group))],
        };
        group
            .iter()
            .copied()
            .zip(frames)
            .zip(&specs)
            .map(|((index, frame), spec)| {
                let stem = sequence::frame_stem(&self.plan.output, total, index);
                let PanelFrame { index, number, t } = id(index);
                let solved = SolvedFrame {
                    index,
                    number,
                    t,
                    spec,
                    stem: &stem,
                    positions: &frame.positions,
                    linear: &frame.linear,
                    stats: frame.stats,
                    in_panel: panels,
                };
                let mut files = Vec::new();
                for exporter in &self.exporters {
                    for artifact in exporter.frame(&solved)? {
                        let entry = FileEntry::new(&artifact.path, &artifact.content);
                        files.push((artifact, entry));
                    }
                }
                self.interpolator.recycle(frame);
                Ok(Done { index, files })
            })
            .collect()
    }

    /// The error of a group whose solve failed: a blend whose weights (as the config gives
    /// them) make a position non-finite names the weights' key and line.
    fn frame_error(&self, e: MorphError, group: &[usize]) -> PipelineError {
        match (&e, &self.plan.sequence.mode) {
            (MorphError::NonFiniteResult { vertex }, Mode::Blend { .. }) => {
                let (a, b) = (group[0], group[group.len() - 1]);
                let frames = if a == b {
                    format!("frame {a}")
                } else {
                    format!("frames {a}..{}", b + 1)
                };
                self.plan
                    .error_at(
                        "sequence.weights",
                        format!(
                            "the blend weights of {frames} make vertex {vertex}'s position \
                             non-finite ({e})"
                        ),
                    )
                    .into()
            }
            _ => e.into(),
        }
    }

    /// Receives computed frames, and writes them in frame order; stops between frames when
    /// the reporter asks.
    fn write_in_order(
        &self,
        done: &crossbeam_channel::Receiver<Result<Done, PipelineError>>,
        frames: impl Iterator<Item = usize>,
        reporter: &dyn Reporter,
    ) -> Result<(), PipelineError> {
        let out = &self.plan.output.dir;
        let mut pending: BTreeMap<usize, Done> = BTreeMap::new();
        let mut next = frames.peekable();
        let mut written = 0;
        while next.peek().is_some() {
            if reporter.cancelled() {
                return Err(PipelineError::Interrupted { written });
            }
            let item = match done.recv_timeout(CANCEL_POLL) {
                Ok(item) => item,
                Err(RecvTimeoutError::Timeout) => continue,
                Err(RecvTimeoutError::Disconnected) => {
                    return Err(PipelineError::Internal(
                        "a worker stopped without a result".into(),
                    ));
                }
            };
            let item = item?;
            pending.insert(item.index, item);
            while let Some(frame) = next.peek().and_then(|i| pending.remove(i)) {
                let mut paths = Vec::with_capacity(frame.files.len());
                let mut entries = Vec::with_capacity(frame.files.len());
                for (artifact, entry) in frame.files {
                    write_artifact(out, &artifact)?;
                    paths.push(out.join(&entry.path));
                    entries.push(entry);
                }
                if let Ok(mut written) = self.written.lock() {
                    written.insert(frame.index, entries);
                }
                for exporter in &self.exporters {
                    exporter.after_write(frame.index, &paths).map_err(|e| {
                        if reporter.cancelled() {
                            PipelineError::Interrupted { written }
                        } else {
                            e
                        }
                    })?;
                }
                reporter.frame(self.plan.output.first_frame + frame.index);
                written += 1;
                next.next();
            }
        }
        Ok(())
    }
}

/// How often the writer looks at [`Reporter::cancelled`] while it waits for a frame.
const CANCEL_POLL: Duration = Duration::from_millis(100);

/// The frames a run writes, in increasing order.
#[derive(Debug, Clone)]
enum Frames<'a> {
    /// Every frame of a range (`--frames`, `--shard`), never collected.
    Range(Range<usize>),
    /// Sorted, distinct frames (what watch mode regenerates).
    List(&'a [usize]),
}

impl Frames<'_> {
    fn iter(&self) -> Box<dyn Iterator<Item = usize> + Send + '_> {
        match self {
            Frames::Range(r) => Box::new(r.clone()),
            Frames::List(l) => Box::new(l.iter().copied()),
        }
    }

    fn len(&self) -> usize {
        match self {
            Frames::Range(r) => r.len(),
            Frames::List(l) => l.len(),
        }
    }

    fn first(&self) -> Option<usize> {
        self.iter().next()
    }

    fn last(&self) -> Option<usize> {
        match self {
            Frames::Range(r) => r.clone().next_back(),
            Frames::List(l) => l.last().copied(),
        }
    }
}

/// Creates `dir` and its parents.
fn create_folder(dir: &Path) -> Result<(), PipelineError> {
    std::fs::create_dir_all(dir)
        .map_err(|e| psi_io::IoError::from_io(dir, "cannot create the output folder", e))?;
    Ok(())
}

/// Writes one artifact atomically.
fn write_artifact(out: &Path, artifact: &Artifact) -> Result<(), PipelineError> {
    psi_io::write_atomic(out.join(&artifact.path), |w| artifact.content.write_to(w))?;
    Ok(())
}

/// The groups of frames solved together, one after another: frames with the same index divided
/// by `size` (a frame's result does not depend on its group).
fn groups(frames: impl Iterator<Item = usize>, size: usize) -> impl Iterator<Item = Vec<usize>> {
    let mut frames = frames.peekable();
    std::iter::from_fn(move || {
        let first = frames.next()?;
        let mut group = vec![first];
        while let Some(f) = frames.next_if(|f| f / size == first / size) {
            group.push(f);
        }
        Some(group)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_cover_the_sequence_once() {
        let total = 103;
        let mut covered = Vec::new();
        for i in 1..=4 {
            let s = Selection {
                frames: None,
                shard: Some((i, 4)),
            };
            covered.extend(s.resolve(total, 0).unwrap());
        }
        assert_eq!(covered, (0..total).collect::<Vec<_>>());
        assert!(
            Selection {
                frames: None,
                shard: Some((0, 4))
            }
            .resolve(total, 0)
            .is_err()
        );
        let frames = |r: Range<usize>, first: usize| {
            Selection {
                frames: Some(r),
                shard: None,
            }
            .resolve(total, first)
        };
        assert!(frames(5..200, 0).is_err());
        assert_eq!(frames(1005..1011, 1001).unwrap(), 4..10);
        let message = frames(1000..1011, 1001).unwrap_err().to_string();
        assert!(
            message.contains("--frames 1000..1011 (1000-1010) does not fit the sequence's 103 frames, numbered 1001..1104 (1001-1103)"),
            "{message}"
        );
    }

    #[test]
    fn groups_are_aligned() {
        let g = psi_morph::FRAMES_PER_PANEL;
        let frames: Vec<usize> = (2..2 * g + 3).collect();
        let range = |a: usize, b: usize| (a..b).collect::<Vec<_>>();
        let grouped = |f: &[usize]| groups(f.iter().copied(), g).collect::<Vec<_>>();
        assert_eq!(
            grouped(&frames),
            vec![range(2, g), range(g, 2 * g), range(2 * g, 2 * g + 3)]
        );
        assert_eq!(grouped(&[1, g + 2]), vec![vec![1], vec![g + 2]]);
    }
}
