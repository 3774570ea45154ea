//! Where psi's tests, benchmarks and examples find the shared research meshes.
//!
//! The meshes are research data made by others and are not bundled: they live in a folder
//! `shared/data` beside the repository (so `../shared/data` from its root), or wherever
//! `$PSI_DATA` points. Tests that need them call [`dir`] and pass, saying they skipped, when
//! the folder is absent.

use std::path::{Path, PathBuf};

/// Where the shared data should be: `$PSI_DATA`, else `shared/data` beside the repository.
/// Not checked.
pub fn location() -> PathBuf {
    std::env::var_os("PSI_DATA").map_or_else(
        || Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    )
}

/// The shared data folder when it is there (it holds its `README.md`); otherwise prints a
/// `skipped:` line naming where it was looked for, and gives `None`.
pub fn dir() -> Option<PathBuf> {
    let dir = location();
    if dir.join("README.md").is_file() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: no shared data at {} (set PSI_DATA)",
            dir.display()
        );
        None
    }
}
