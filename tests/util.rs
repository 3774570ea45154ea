//! Helpers: the `psi` binary, temporary folders, the shared data folder, file comparisons.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The repository root.
pub fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The shared data folder, if present ([`psi_testdata::dir`]).
pub fn data() -> Option<PathBuf> {
    psi_testdata::dir()
}

/// Runs `psi` with `args` in `cwd`, with the fit cache in `cwd/cache` (not the user's).
pub fn psi(cwd: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_psi"))
        .args(args)
        .current_dir(cwd)
        .env("PSI_CACHE_DIR", cwd.join("cache"))
        .output()
        .expect("the psi binary runs")
}

/// stderr as text, with `dir` replaced by `<tmp>` and the repository by `<repo>`.
pub fn stderr(out: &Output, dir: &Path) -> String {
    let text = String::from_utf8_lossy(&out.stderr).into_owned();
    text.replace(&dir.display().to_string(), "<tmp>")
        .replace(&root().display().to_string(), "<repo>")
}

/// stdout as text, with `dir` replaced by `<tmp>` and the repository by `<repo>`.
pub fn stdout(out: &Output, dir: &Path) -> String {
    let text = String::from_utf8_lossy(&out.stdout).into_owned();
    text.replace(&dir.display().to_string(), "<tmp>")
        .replace(&root().display().to_string(), "<repo>")
}

/// Every file under `dir` (relative path → bytes).
pub fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(base: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(dir).expect("readable folder") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                walk(base, &path, out);
            } else {
                let rel = path.strip_prefix(base).expect("under base").to_path_buf();
                out.insert(rel, std::fs::read(&path).expect("readable file"));
            }
        }
    }
    let mut out = BTreeMap::new();
    if dir.is_dir() {
        walk(dir, dir, &mut out);
    }
    out
}

/// A config from one of `configs/`, copied into `dir` with its output folder set to
/// `dir/out`, and the number of frames replaced by `frames` (a rig's take cut to its first
/// `frames` rows).
pub fn config_copy(name: &str, dir: &Path, frames: usize) -> PathBuf {
    let src = root().join("configs").join(name);
    let text = std::fs::read_to_string(&src).expect("bundled config");
    let meshes = root().join("configs/meshes");
    let mut out = String::new();
    for line in text.lines() {
        let line = if line.starts_with("frames = ") {
            format!("frames = {frames}")
        } else if line.starts_with("dir = ") {
            "dir = \"out\"".to_string()
        } else if let Some(take) = line.strip_prefix("curves = \"") {
            // A rig's take: its header and first `frames` rows, beside the copy.
            let take = root().join("configs").join(take.trim_end_matches('"'));
            let text = std::fs::read_to_string(&take).expect("bundled take");
            let rows: Vec<&str> = text.lines().take(frames + 1).collect();
            std::fs::write(dir.join("take.csv"), rows.join("\n") + "\n").expect("writable");
            "curves = \"take.csv\"".to_string()
        } else {
            line.replace("\"meshes/", &format!("\"{}/", meshes.display()))
        };
        out.push_str(&line);
        out.push('\n');
    }
    let path = dir.join(name);
    std::fs::write(&path, out).expect("writable temp folder");
    path
}
