//! `psi finish`: the parts of a farm run made into the whole run.
//!
//! Each shard (`psi run --shard I/N` or `--frames A..B`) leaves its frames, its
//! `manifest.frames-A-B.json` and its `metrics.frames-A-B.csv` in the output folder. [`finish`]
//! checks the parts — every frame of the sequence in exactly one part; the same psi version,
//! config and inputs (by their hashes) as this config's; every file a part lists present with
//! its size and hash, and its metrics rows those of its frames — and only then writes what a
//! run of the whole sequence writes at its end ([`crate::sequence`], from the frames as
//! written, read back one at a time), then `manifest.json`, and removes the parts'
//! manifests and metrics. The folder is then, file for file, what one `psi run` of the whole
//! sequence writes. Any problem is named with the frames it concerns and the command that
//! redoes them, and nothing is written.

use std::ops::Range;
use std::path::{Path, PathBuf};

use psi_config::Plan;
use psi_metrics::FrameMetrics;
use serde::Deserialize;

use crate::PipelineError;
use crate::export::partial_metrics_name;
use crate::load::{Input, load_inputs, union_bounds};
use crate::manifest::{FileEntry, MANIFEST, Manifest, partial_manifest_name, run_name};
use crate::sequence::{self, SequenceInputs, hash_path};

/// What [`finish`] did.
#[derive(Debug, Clone, PartialEq)]
pub struct FinishReport {
    /// The parts assembled (their manifests' names), in frame order; empty when the folder was
    /// already finished.
    pub parts: Vec<PathBuf>,
    /// The files of the whole sequence written, relative to the output folder.
    pub files: Vec<PathBuf>,
    /// The metrics' one-line summary, when the run has metrics.
    pub summary: Option<String>,
    /// What a user should know about the files (glTF frames left out, …).
    pub notes: Vec<String>,
}

/// A partial manifest as a shard wrote it.
#[derive(Debug, Deserialize)]
struct Part {
    psi_version: String,
    config: Hashed,
    inputs: Vec<NamedHash>,
    frame_count: usize,
    frames: [usize; 2],
    files: Vec<FileEntry>,
}

#[derive(Debug, Deserialize)]
struct Hashed {
    blake3: String,
}

#[derive(Debug, Deserialize)]
struct NamedHash {
    name: String,
    path: String,
    blake3: String,
}

/// A part found in the folder: its manifest's name and the frame numbers the name says.
struct Found {
    name: String,
    numbers: Range<usize>,
}

/// Assembles the parts in `plan`'s output folder into the whole run of `plan` (whose config
/// file holds `config_text`), reading inputs with up to `threads` threads. `redo` is the
/// command that runs a part again (`psi run CONFIG --out DIR`), quoted in the messages with
/// `--shard I/N` or `--frames A-B` after it.
pub fn finish(
    plan: &Plan,
    config_text: &str,
    threads: usize,
    redo: &str,
) -> Result<FinishReport, PipelineError> {
    let out = &plan.output.dir;
    let total = plan.sequence.frames;
    let first = plan.output.first_frame;
    let found = find_parts(out)?;
    if found.is_empty() {
        if out.join(MANIFEST).is_file() {
            return Ok(FinishReport {
                parts: Vec::new(),
                files: Vec::new(),
                summary: None,
                notes: vec![format!(
                    "no parts in {}: {MANIFEST} is there, the run is finished",
                    out.display()
                )],
            });
        }
        return Err(PipelineError::Finish {
            dir: out.clone(),
            problems: vec![format!(
                "no part of the run is there (no manifest.frames-A-B.json): run the shards first, e.g. {redo} --shard 1/1"
            )],
        });
    }
    let inputs = load_inputs(&plan.input_files(), threads)?;
    let config_hash = blake3::hash(config_text.as_bytes()).to_hex().to_string();
    let numbers: Vec<Range<usize>> = found.iter().map(|f| f.numbers.clone()).collect();
    let redo_frames = |r: &Range<usize>| redo_command(redo, r, &numbers, first, total);
    let mut problems = Vec::new();
    let mut good: Vec<(Found, Part)> = Vec::new();
    for f in found {
        match check_part(out, &f, plan, &config_hash, &inputs) {
            Ok(part) => good.push((f, part)),
            Err(what) => problems.push(format!(
                "frames {}..{}: {} {what}: {}",
                f.numbers.start,
                f.numbers.end,
                f.name,
                redo_frames(&f.numbers)
            )),
        }
    }
    problems.extend(coverage(&numbers, first, total, &redo_frames));
    let mut rows: Vec<FrameMetrics> = Vec::new();
    if problems.is_empty() && plan.output.metrics {
        for (f, _) in &good {
            match part_rows(out, &f.numbers) {
                Ok(part) => rows.extend(part),
                Err(what) => problems.push(format!(
                    "frames {}..{}: {what}: {}",
                    f.numbers.start,
                    f.numbers.end,
                    redo_frames(&f.numbers)
                )),
            }
        }
    }
    if !problems.is_empty() {
        return Err(PipelineError::Finish {
            dir: out.clone(),
            problems,
        });
    }
    let reference = &inputs[0].loaded;
    let bounds = union_bounds(&inputs);
    let written = sequence::write_sequence(
        &SequenceInputs {
            output: &plan.output,
            frame_count: total,
            name: run_name(plan),
            reference: reference.mesh.positions(),
            faces: reference.mesh.faces(),
            attributes: &reference.attributes,
            bounds,
        },
        &rows,
    )?;
    let mut files: Vec<FileEntry> = Vec::new();
    for (f, part) in &good {
        let own = partial_metrics_name(&f.numbers);
        files.extend(
            part.files
                .iter()
                .filter(|e| e.path != Path::new(&own))
                .cloned(),
        );
    }
    let sequence_files: Vec<PathBuf> = written.files.iter().map(|e| e.path.clone()).collect();
    files.extend(written.files);
    let manifest = Manifest::new(plan, config_text, &inputs, &(first..first + total), &files);
    psi_io::write_atomic_bytes(out.join(MANIFEST), &manifest.to_json())?;
    for (f, _) in &good {
        for name in [f.name.clone(), partial_metrics_name(&f.numbers)] {
            let path = out.join(&name);
            match std::fs::remove_file(&path) {
                Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                    return Err(psi_io::IoError::from_io(&path, "cannot remove", e).into());
                }
                _ => {}
            }
        }
    }
    Ok(FinishReport {
        parts: good.iter().map(|(f, _)| PathBuf::from(&f.name)).collect(),
        files: sequence_files,
        summary: (!rows.is_empty())
            .then(|| psi_metrics::summary(&rows, &psi_metrics::Thresholds::default())),
        notes: written.notes,
    })
}

/// The partial manifests in `out`, by their names' frames.
fn find_parts(out: &Path) -> Result<Vec<Found>, PipelineError> {
    let entries = std::fs::read_dir(out)
        .map_err(|e| psi_io::IoError::from_io(out, "cannot list the output folder", e))?;
    let mut found = Vec::new();
    for entry in entries {
        let entry =
            entry.map_err(|e| psi_io::IoError::from_io(out, "cannot list the output folder", e))?;
        let name = entry.file_name().to_string_lossy().into_owned();
        let Some(numbers) = name
            .strip_prefix("manifest.frames-")
            .and_then(|r| r.strip_suffix(".json"))
            .and_then(|r| r.split_once('-'))
            .and_then(|(a, b)| Some(a.parse::<usize>().ok()?..b.parse::<usize>().ok()?))
        else {
            continue;
        };
        // Only the names psi writes (no leading zeros, no sign).
        if partial_manifest_name(&numbers) == Path::new(&name) {
            found.push(Found { name, numbers });
        }
    }
    found.sort_by_key(|f| (f.numbers.start, f.numbers.end));
    Ok(found)
}

/// Checks one part against this run; `Err` says what is wrong with it.
fn check_part(
    out: &Path,
    found: &Found,
    plan: &Plan,
    config_hash: &str,
    inputs: &[Input],
) -> Result<Part, String> {
    let bytes =
        std::fs::read(out.join(&found.name)).map_err(|e| format!("cannot be read ({e})"))?;
    let part: Part =
        serde_json::from_slice(&bytes).map_err(|e| format!("is not a psi manifest ({e})"))?;
    let first = plan.output.first_frame;
    let version = env!("CARGO_PKG_VERSION");
    if part.psi_version != version {
        return Err(format!(
            "was written by psi {} (this is psi {version})",
            part.psi_version
        ));
    }
    if part.config.blake3 != config_hash {
        return Err(format!(
            "is from another config (its blake3 {}, {}'s {})",
            short(&part.config.blake3),
            plan.config_path.display(),
            short(config_hash)
        ));
    }
    if part.frame_count != plan.sequence.frames
        || part.frames != [found.numbers.start, found.numbers.end]
        || found.numbers.start >= found.numbers.end
        || found.numbers.start < first
        || found.numbers.end > first + plan.sequence.frames
    {
        return Err(format!(
            "does not hold the frames its name says (frames {}..{} of {})",
            part.frames[0], part.frames[1], part.frame_count
        ));
    }
    if part.inputs.len() != inputs.len() {
        return Err(format!(
            "was made from {} inputs, this config reads {}",
            part.inputs.len(),
            inputs.len()
        ));
    }
    for (theirs, ours) in part.inputs.iter().zip(inputs) {
        if theirs.blake3 != ours.hash || theirs.name != ours.name {
            return Err(format!(
                "was made from another {} ({} had blake3 {}, it is now {})",
                ours.name,
                theirs.path,
                short(&theirs.blake3),
                short(&ours.hash)
            ));
        }
    }
    for entry in &part.files {
        if entry.path.is_absolute()
            || entry
                .path
                .components()
                .any(|c| !matches!(c, std::path::Component::Normal(_)))
        {
            return Err(format!("lists {} outside the folder", entry.path.display()));
        }
        let path = out.join(&entry.path);
        match hash_path(&path) {
            Err(_) => return Err(format!("lists {}, which is missing", entry.path.display())),
            Ok((bytes, hash)) if bytes != entry.bytes || hash != entry.blake3 => {
                return Err(format!(
                    "lists {}, which differs from what the part wrote (corrupt or overwritten)",
                    entry.path.display()
                ));
            }
            Ok(_) => {}
        }
    }
    Ok(part)
}

/// The metrics rows of the part of frames `numbers`, which must be exactly those frames in
/// order.
fn part_rows(out: &Path, numbers: &Range<usize>) -> Result<Vec<FrameMetrics>, String> {
    let name = partial_metrics_name(numbers);
    let text = std::fs::read_to_string(out.join(&name))
        .map_err(|e| format!("{name} cannot be read ({e})"))?;
    let rows = psi_metrics::parse_csv(&text).map_err(|e| format!("{name}: {e}"))?;
    if !rows.iter().map(|r| r.frame).eq(numbers.clone()) {
        return Err(format!("{name} does not hold one row per frame"));
    }
    Ok(rows)
}

/// The frames no part holds and those two parts hold, one line each with the command that
/// fixes them.
fn coverage(
    parts: &[Range<usize>],
    first: usize,
    total: usize,
    redo: &dyn Fn(&Range<usize>) -> String,
) -> Vec<String> {
    let mut problems = Vec::new();
    let mut next = first;
    let mut last: Option<&Range<usize>> = None;
    for r in parts {
        let (start, end) = (r.start.max(first), r.end.min(first + total));
        if start > next {
            problems.push(format!(
                "frames {next}..{start} missing: {}",
                redo(&(next..start))
            ));
        } else if start < next
            && let Some(previous) = last
        {
            problems.push(format!(
                "frames {start}..{} are in two parts, {} and {}: remove one of them",
                next.min(end),
                partial_manifest_name(previous).display(),
                partial_manifest_name(r).display()
            ));
        }
        if end > next {
            next = end;
            last = Some(r);
        }
    }
    if next < first + total {
        let r = next..first + total;
        problems.push(format!(
            "frames {}..{} missing: {}",
            r.start,
            r.end,
            redo(&r)
        ));
    }
    problems
}

/// The command that writes the frames numbered `missing`: `--shard I/N` when they are one
/// shard of a split that every part in the folder fits, else `--frames A-B`.
fn redo_command(
    redo: &str,
    missing: &Range<usize>,
    parts: &[Range<usize>],
    first: usize,
    total: usize,
) -> String {
    let shard = |i: usize, n: usize| first + (i - 1) * total / n..first + i * total / n;
    let index_in = |r: &Range<usize>, n: usize| {
        // Shard i starts at (i − 1)·total/n: i − 1 is about (start − first)·n/total.
        let guess = r.start.saturating_sub(first) * n / total.max(1);
        (guess..=guess + 1)
            .map(|k| k + 1)
            .find(|&i| i <= n && shard(i, n) == *r)
    };
    let split = (1..=total.min(100_000)).find(|&n| {
        parts.iter().all(|p| index_in(p, n).is_some()) && index_in(missing, n).is_some()
    });
    match split.and_then(|n| Some((index_in(missing, n)?, n))) {
        Some((i, n)) => format!("{redo} --shard {i}/{n}"),
        None => format!("{redo} --frames {}-{}", missing.start, missing.end - 1),
    }
}

/// The first 12 hex digits of a hash, enough to tell two apart in a message.
fn short(hash: &str) -> &str {
    &hash[..hash.len().min(12)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_frames_are_named_with_their_shard() {
        let redo = |r: &Range<usize>, parts: &[Range<usize>]| {
            redo_command("psi run c.toml", r, parts, 0, 22)
        };
        // Shards of 4 over 22 frames: 0..5, 5..11, 11..16, 16..22.
        let parts = [0..5, 5..11, 16..22];
        assert_eq!(redo(&(11..16), &parts), "psi run c.toml --shard 3/4");
        assert_eq!(
            redo(&(11..22), &[0..5, 5..11]),
            "psi run c.toml --frames 11-21"
        );
        let problems = coverage(&parts, 0, 22, &|r| redo(r, &parts));
        assert_eq!(
            problems,
            ["frames 11..16 missing: psi run c.toml --shard 3/4"]
        );
        let problems = coverage(&[0..5, 3..11, 11..22], 0, 22, &|r| redo(r, &[]));
        assert_eq!(
            problems,
            [
                "frames 3..5 are in two parts, manifest.frames-0-5.json and manifest.frames-3-11.json: remove one of them"
            ]
        );
        let one_part = vec![1001..1006; 1];
        let first = |r: &Range<usize>| redo_command("psi run c.toml", r, &one_part, 1001, 22);
        assert_eq!(first(&(1006..1012)), "psi run c.toml --shard 2/4");
        let problems = coverage(&one_part, 1001, 22, &first);
        assert_eq!(
            problems,
            ["frames 1006..1023 missing: psi run c.toml --frames 1006-1022"]
        );
    }
}
