//! What the pipeline's tests share.

use std::path::Path;

/// Copies the bundled bar meshes (`straight.ply`, `bent.ply`, `bulged.ply` of
/// `configs/meshes/bar`) into `dir`.
pub fn copy_bar_meshes(dir: &Path) {
    let meshes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/meshes/bar");
    for name in ["straight.ply", "bent.ply", "bulged.ply"] {
        std::fs::copy(meshes.join(name), dir.join(name)).unwrap();
    }
}
