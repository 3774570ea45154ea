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

use crossbeam_channel::bounded;
use psi_config::{InputRole, Plan};
use psi_mesh::DVec3;
use psi_morph::{FrameSpec, Interpolator, Model, MorphError, MorphOptions};

use crate::export::{Artifact, ExportContext, Exporter, SolvedFrame, exporters};
use crate::load::{Input, load_inputs};
use crate::manifest::{FileEntry, Manifest};
use crate::regions::{self, memberships};
use crate::schedule::{Blender, Composer, Specs, blender, composer, frame_time};
use crate::{PipelineError, Reporter};

/// Frames computed together on one worker (assembled and solved side by side in one call).
const GROUP: usize = psi_morph::FRAMES_PER_PANEL;

/// Which frames a run computes.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Selection {
    /// Only frames in this range (`--frames A..B`).
    pub frames: Option<Range<usize>>,
    /// Only shard `index` (1-based) of `count` contiguous shards (`--shard I/N`).
    pub shard: Option<(usize, usize)>,
}

impl Selection {
    /// The frames selected out of `total`, as a range; an error when empty or out of range.
    pub fn resolve(&self, total: usize) -> Result<Range<usize>, PipelineError> {
        let mut range = 0..total;
        if let Some(r) = &self.frames {
            if r.start >= r.end || r.end > total {
                return Err(PipelineError::Selection(format!(
                    "--frames {}..{} does not fit the sequence's {total} frames (0..{total})",
                    r.start, r.end
                )));
            }
            range = r.clone();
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
    if let psi_config::Mode::Rig(psi_config::RigWeights::Curves(c)) = &plan.sequence.mode {
        warnings.extend(c.take.mapping().warnings());
    }
    let blender = blender(plan, member);
    let edited = files.iter().position(|f| f.role == InputRole::Edited);
    let composer = composer(plan, edited);
    let frames = plan.sequence.frames;
    match blender.targets() {
        // A rig: every target's transforms from the base (and the edit's), nothing else.
        Some(mut targets) => {
            targets.extend(edited);
            warnings.extend(interpolator.prepare_targets(&targets)?);
        }
        None => {
            // The key sequence's pairs in order (consistent branches follow it in time), then
            // every other pair a frame reads.
            let mut pairs = blender.pairs();
            let mut specs = Specs::new(blender.as_ref(), composer.as_deref(), frames)?;
            for i in 0..frames {
                for pair in specs.spec(i)?.pairs() {
                    if !pairs.contains(&pair) {
                        pairs.push(pair);
                    }
                }
            }
            warnings.extend(interpolator.prepare(&pairs)?);
        }
    }
    let row_hashes = blender.row_hashes()?;
    let bounds = inputs
        .iter()
        .filter_map(|i| i.loaded.mesh.bounds())
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
        .unwrap_or((DVec3::ZERO, DVec3::ONE));
    let ctx = ExportContext {
        inputs: inputs.iter().map(|i| i.loaded.mesh.positions()).collect(),
        faces: Arc::new(reference.loaded.mesh.faces().to_vec()),
        attributes: Arc::new(reference.loaded.attributes.clone()),
        vertex_count: reference.loaded.mesh.vertex_count(),
        bounds,
        frame_count: plan.sequence.frames,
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
    })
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
}

/// The file stem of frame `i` of `total`: four digits, more when there are 10,000 frames or
/// more.
pub(crate) fn frame_stem(i: usize, total: usize) -> String {
    let width = total.saturating_sub(1).to_string().len().max(4);
    format!("{i:0width$}")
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
        if let (false, psi_config::Mode::Rig(psi_config::RigWeights::Curves(c))) =
            (rows.is_empty(), &plan.sequence.mode)
        {
            files.push(c.take.path().to_path_buf());
        }
        if changed.is_empty() && rows.is_empty() {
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
        let range = selection.resolve(self.plan.sequence.frames)?;
        self.run_frames(&range.collect::<Vec<_>>(), threads, config_text, reporter)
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
        let out = &self.plan.output.dir;
        for sub in ["frames", "preview"] {
            if sub == "frames" || self.plan.output.preview.is_some() {
                let dir = out.join(sub);
                std::fs::create_dir_all(&dir).map_err(|e| {
                    psi_io::IoError::from_io(&dir, "cannot create the output folder", e)
                })?;
            }
        }
        let groups = groups(frames);
        let cancel = AtomicBool::new(false);
        let threads = threads.max(1);
        // The producer reads each group's specs as it schedules the group (a rig's take row by
        // row), so at most the groups in this channel and on the workers are held at a time.
        let mut specs = self.specs()?;
        let (job_tx, job_rx) = bounded::<Result<Vec<(usize, FrameSpec)>, PipelineError>>(threads);
        let (done_tx, done_rx) = bounded::<Result<Done, PipelineError>>(2 * threads * GROUP);
        reporter.begin(frames.len());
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
            let result = self.write_in_order(&done_rx, frames, reporter);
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
        let range = match (frames.first(), frames.last()) {
            (Some(&a), Some(&b)) => a..b + 1,
            _ => 0..0,
        };
        let mut files: Vec<FileEntry> = if complete {
            written.values().flatten().cloned().collect()
        } else {
            frames
                .iter()
                .flat_map(|f| written[f].iter().cloned())
                .collect()
        };
        let mut summaries = Vec::new();
        for exporter in &self.exporters {
            for artifact in exporter.finish(&range, complete)? {
                write_artifact(out, &artifact)?;
                files.push(FileEntry::new(&artifact.path, &artifact.content));
            }
            summaries.extend(exporter.summary());
        }
        let (manifest_name, covered) = if complete {
            (PathBuf::from("manifest.json"), 0..total)
        } else {
            (
                PathBuf::from(format!(
                    "manifest.frames-{}-{}.json",
                    range.start, range.end
                )),
                range.clone(),
            )
        };
        let manifest = Manifest::new(&self.plan, config_text, &self.inputs, &covered, &files);
        psi_io::write_atomic_bytes(out.join(&manifest_name), &manifest.to_json())?;
        reporter.end();
        Ok(RunReport {
            frames: range,
            files: files.into_iter().map(|f| f.path).collect(),
            manifest: manifest_name,
            summaries,
        })
    }

    /// Blends, composes, solves and exports one group of frames.
    fn compute(&self, job: Vec<(usize, FrameSpec)>) -> Vec<Result<Done, PipelineError>> {
        let total = self.plan.sequence.frames;
        let (group, specs): (Vec<usize>, Vec<FrameSpec>) = job.into_iter().unzip();
        let computed = if self.exporters.iter().any(|e| e.needs_normals()) {
            self.interpolator.frames_with_normals(&specs)
        } else {
            self.interpolator.frames(&specs)
        };
        let frames = match computed {
            Ok(f) => f,
            Err(e) => return vec![Err(e.into())],
        };
        group
            .iter()
            .copied()
            .zip(frames)
            .zip(&specs)
            .map(|((index, frame), spec)| {
                let stem = frame_stem(index, total);
                let solved = SolvedFrame {
                    index,
                    t: frame_time(index, total),
                    spec,
                    stem: &stem,
                    positions: &frame.positions,
                    linear: &frame.linear,
                    stats: frame.stats,
                    expected_normals: frame.normals.as_deref(),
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

    /// Receives computed frames, and writes them in frame order.
    fn write_in_order(
        &self,
        done: &crossbeam_channel::Receiver<Result<Done, PipelineError>>,
        frames: &[usize],
        reporter: &dyn Reporter,
    ) -> Result<(), PipelineError> {
        let out = &self.plan.output.dir;
        let mut pending: BTreeMap<usize, Done> = BTreeMap::new();
        let mut next = frames.iter().copied().peekable();
        while next.peek().is_some() {
            let Ok(item) = done.recv() else {
                return Err(PipelineError::Internal(
                    "a worker stopped without a result".into(),
                ));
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
                    exporter.after_write(frame.index, &paths)?;
                }
                reporter.frame(frame.index);
                next.next();
            }
        }
        Ok(())
    }
}

/// Writes one artifact atomically.
fn write_artifact(out: &Path, artifact: &Artifact) -> Result<(), PipelineError> {
    psi_io::write_atomic(out.join(&artifact.path), |w| artifact.content.write_to(w))?;
    Ok(())
}

/// The groups of frames solved together: frames with the same index divided by [`GROUP`]
/// (a frame's result does not depend on its group).
fn groups(frames: &[usize]) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = Vec::new();
    for &f in frames {
        match out.last_mut() {
            Some(g) if g[0] / GROUP == f / GROUP => g.push(f),
            _ => out.push(vec![f]),
        }
    }
    out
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
            covered.extend(s.resolve(total).unwrap());
        }
        assert_eq!(covered, (0..total).collect::<Vec<_>>());
        assert!(
            Selection {
                frames: None,
                shard: Some((0, 4))
            }
            .resolve(total)
            .is_err()
        );
        assert!(
            Selection {
                frames: Some(5..200),
                shard: None
            }
            .resolve(total)
            .is_err()
        );
    }

    #[test]
    fn groups_are_aligned() {
        let g = GROUP;
        let frames: Vec<usize> = (2..2 * g + 3).collect();
        let range = |a: usize, b: usize| (a..b).collect::<Vec<_>>();
        assert_eq!(
            groups(&frames),
            vec![range(2, g), range(g, 2 * g), range(2 * g, 2 * g + 3)]
        );
        assert_eq!(groups(&[1, g + 2]), vec![vec![1], vec![g + 2]]);
    }

    #[test]
    fn stems_widen_past_ten_thousand() {
        assert_eq!(frame_stem(7, 60), "0007");
        assert_eq!(frame_stem(7, 10_000), "0007");
        assert_eq!(frame_stem(7, 10_001), "00007");
    }
}
