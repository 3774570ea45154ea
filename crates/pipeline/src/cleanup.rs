//! What a run does to its output folder before it writes a frame, so that nothing in the
//! folder disagrees with what the run leaves.
//!
//! - Every manifest that the run could contradict goes first: `manifest.json` always (a run
//!   rewrites frames it lists), and each partial `manifest.frames-A-B.json` whose frames the run
//!   writes. The new manifest is written last, atomically, so a folder has either no manifest
//!   for the frames being written or one that matches them.
//! - Only while the run is alone in the folder (it holds the lock exclusively): psi's own
//!   temporary files (`psi_io::is_temporary_name`) in the folder and its subfolders, left by a
//!   killed run; and the frame files (under `frames/` and `preview/`) that an earlier manifest
//!   lists, that still have the listed hash, and that the new plan does not write (a longer
//!   earlier run's last frames). A manifest that loses a file goes too. Nothing else is removed.

use std::collections::BTreeSet;
use std::ops::Range;
use std::path::{Path, PathBuf};

use psi_io::IoError;
use serde::Deserialize;

use crate::PipelineError;
use crate::manifest::MANIFEST;

/// What this module reads of an earlier manifest.
#[derive(Debug, Deserialize)]
struct Earlier {
    frames: [usize; 2],
    files: Vec<EarlierFile>,
}

#[derive(Debug, Deserialize)]
struct EarlierFile {
    path: PathBuf,
    blake3: String,
}

/// Tidies `out` for a run that writes frames in `range`. `alone` says whether the run holds
/// the folder exclusively; `writes(path)` whether the new plan writes the frame file `path`
/// (relative to `out`).
pub(crate) fn prepare_folder(
    out: &Path,
    range: &Range<usize>,
    alone: bool,
    writes: &dyn Fn(&Path) -> bool,
) -> Result<(), PipelineError> {
    if alone {
        remove_temporary_files(out)?;
    }
    for name in manifests(out)? {
        let path = out.join(&name);
        let earlier: Option<Earlier> = std::fs::read(&path)
            .ok()
            .and_then(|bytes| serde_json::from_slice(&bytes).ok());
        let overlaps = earlier
            .as_ref()
            .is_none_or(|m| m.frames[0] < range.end && range.start < m.frames[1]);
        let mut stale = name == MANIFEST || overlaps;
        if let (true, Some(earlier)) = (alone, &earlier) {
            for file in &earlier.files {
                if is_frame_file(&file.path) && !writes(&file.path) {
                    stale |= remove_if_unchanged(&out.join(&file.path), &file.blake3)?;
                }
            }
        }
        if stale && (name == MANIFEST || earlier.is_some() || alone) {
            remove(&path)?;
        }
    }
    Ok(())
}

/// The manifests in `out`: `manifest.json` and every `manifest.frames-A-B.json`.
fn manifests(out: &Path) -> Result<Vec<String>, PipelineError> {
    let mut names = Vec::new();
    for name in file_names(out)? {
        let partial = name
            .strip_prefix("manifest.frames-")
            .and_then(|n| n.strip_suffix(".json"))
            .and_then(|n| n.split_once('-'))
            .is_some_and(|(a, b)| a.parse::<usize>().is_ok() && b.parse::<usize>().is_ok());
        if name == MANIFEST || partial {
            names.push(name);
        }
    }
    names.sort();
    Ok(names)
}

/// A per-frame file: `frames/NNNN.ext` or `preview/NNNN.ext` with a stem of digits.
fn is_frame_file(path: &Path) -> bool {
    let mut parts = path.components();
    let folder = parts.next().and_then(|c| c.as_os_str().to_str());
    let file = parts.next().map(|c| Path::new(c.as_os_str()));
    let stem = file.and_then(Path::file_stem).and_then(|s| s.to_str());
    parts.next().is_none()
        && matches!(folder, Some("frames" | "preview"))
        && stem.is_some_and(|s| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit()))
}

/// Removes `path` when its content still hashes to `blake3` (hex); true when it is gone
/// (removed now, or already absent).
fn remove_if_unchanged(path: &Path, blake3: &str) -> Result<bool, PipelineError> {
    let mut hasher = blake3::Hasher::new();
    match std::fs::File::open(path) {
        Ok(mut file) => {
            std::io::copy(&mut file, &mut hasher)
                .map_err(|e| IoError::from_io(path, "cannot read", e))?;
        }
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(true),
        Err(e) => return Err(IoError::from_io(path, "cannot read", e).into()),
    }
    if hasher.finalize().to_hex().as_str() == blake3 {
        remove(path)?;
        Ok(true)
    } else {
        Ok(false)
    }
}

/// Removes psi's temporary files from `out` and its subfolders (one level down).
fn remove_temporary_files(out: &Path) -> Result<(), PipelineError> {
    let mut folders: BTreeSet<PathBuf> = BTreeSet::from([out.to_path_buf()]);
    let entries = std::fs::read_dir(out).map_err(|e| IoError::from_io(out, "cannot list", e))?;
    for entry in entries.flatten() {
        if entry.file_type().is_ok_and(|t| t.is_dir()) {
            folders.insert(entry.path());
        }
    }
    for folder in folders {
        for name in file_names(&folder)? {
            if psi_io::is_temporary_name(&name) {
                remove(&folder.join(name))?;
            }
        }
    }
    Ok(())
}

/// The names of the regular files in `dir` (none when it does not exist).
fn file_names(dir: &Path) -> Result<Vec<String>, PipelineError> {
    let entries = match std::fs::read_dir(dir) {
        Ok(entries) => entries,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
        Err(e) => return Err(IoError::from_io(dir, "cannot list", e).into()),
    };
    Ok(entries
        .flatten()
        .filter(|e| e.file_type().is_ok_and(|t| t.is_file()))
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .collect())
}

fn remove(path: &Path) -> Result<(), PipelineError> {
    match std::fs::remove_file(path) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) => Err(IoError::from_io(path, "cannot remove", e).into()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_files_are_numbered_files_of_the_frame_folders() {
        for yes in ["frames/0007.ply", "preview/0012.png", "frames/123456.obj"] {
            assert!(is_frame_file(Path::new(yes)), "{yes}");
        }
        for no in [
            "metrics.csv",
            "preview/sheet.png",
            "frames/a7.ply",
            "frames/x/0001.ply",
            "other/0001.ply",
            "0001.ply",
        ] {
            assert!(!is_frame_file(Path::new(no)), "{no}");
        }
    }

    #[test]
    fn only_listed_unchanged_unwritten_frames_and_temporaries_go() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path();
        std::fs::create_dir_all(out.join("frames")).unwrap();
        let hash = |b: &[u8]| blake3::hash(b).to_hex().to_string();
        for (name, content) in [
            ("frames/0000.ply", "a"),
            ("frames/0001.ply", "b"),
            ("frames/0002.ply", "edited by hand"),
            ("frames/0003.ply", "not listed"),
            ("frames/.0001.ply.Ab12Cd.tmp", "half"),
            (".metrics.csv.xY34zW.tmp", "half"),
            ("frames/.0001.ply.tmp", "not psi's"),
            ("notes.txt", "mine"),
        ] {
            std::fs::write(out.join(name), content).unwrap();
        }
        let manifest = serde_json::json!({
            "frames": [0, 3],
            "files": [
                {"path": "frames/0000.ply", "blake3": hash(b"a")},
                {"path": "frames/0001.ply", "blake3": hash(b"b")},
                {"path": "frames/0002.ply", "blake3": hash(b"c")},
            ]
        });
        std::fs::write(out.join(MANIFEST), manifest.to_string()).unwrap();
        std::fs::write(out.join("manifest.frames-0-3.json"), manifest.to_string()).unwrap();
        let writes = |p: &Path| p == Path::new("frames/0000.ply");
        prepare_folder(out, &(0..1), true, &writes).unwrap();
        let mut left: Vec<String> = walk(out);
        left.sort();
        assert_eq!(
            left,
            [
                "frames/.0001.ply.tmp",
                "frames/0000.ply",
                "frames/0002.ply",
                "frames/0003.ply",
                "notes.txt"
            ]
        );
    }

    #[test]
    fn a_part_among_others_removes_only_the_manifests_it_contradicts() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path();
        let manifest =
            |a: usize, b: usize| serde_json::json!({"frames": [a, b], "files": []}).to_string();
        std::fs::write(out.join(MANIFEST), manifest(0, 20)).unwrap();
        std::fs::write(out.join("manifest.frames-0-10.json"), manifest(0, 10)).unwrap();
        std::fs::write(out.join("manifest.frames-10-20.json"), manifest(10, 20)).unwrap();
        std::fs::write(out.join(".a.ply.Ab12Cd.tmp"), "another part's").unwrap();
        prepare_folder(out, &(10..20), false, &|_| true).unwrap();
        let mut left = walk(out);
        left.sort();
        assert_eq!(left, [".a.ply.Ab12Cd.tmp", "manifest.frames-0-10.json"]);
    }

    fn walk(dir: &Path) -> Vec<String> {
        let mut out = Vec::new();
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.file_type().unwrap().is_dir() {
                out.extend(walk(&e.path()).into_iter().map(|n| format!("{name}/{n}")));
            } else {
                out.push(name);
            }
        }
        out
    }
}
