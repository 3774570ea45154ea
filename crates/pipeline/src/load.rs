//! The load and correspondence-check stages: read every input once, hash it, check that it
//! corresponds to the reference.

use std::path::{Path, PathBuf};

use psi_config::InputFile;
use psi_io::LoadedMesh;
use psi_mesh::check_correspondence;

use crate::PipelineError;

/// One input file, read.
#[derive(Debug, Clone)]
pub(crate) struct Input {
    /// Name for messages ([`InputFile::name`], or the file name).
    pub(crate) name: String,
    /// The file, absolute.
    pub(crate) path: PathBuf,
    /// The mesh and its attributes.
    pub(crate) loaded: LoadedMesh,
    /// BLAKE3 hash of the file's bytes, hex.
    pub(crate) hash: String,
}

/// Reads one mesh file and hashes its bytes (one read for both).
pub(crate) fn read_input(name: &str, path: &Path) -> Result<Input, PipelineError> {
    let bytes =
        std::fs::read(path).map_err(|e| psi_io::IoError::from_io(path, "cannot read", e))?;
    let hash = blake3::hash(&bytes).to_hex().to_string();
    let loaded = psi_io::read_mesh_from_bytes(&bytes, psi_io::FileKind::from_path(path), path)?;
    Ok(Input {
        name: name.to_string(),
        path: path.to_path_buf(),
        loaded,
        hash,
    })
}

/// Checks that `other` shares the connectivity of `reference`, naming both files otherwise.
pub(crate) fn check_pair(reference: &Input, other: &Input) -> Result<(), PipelineError> {
    check_correspondence(&reference.loaded.mesh, &other.loaded.mesh).map_err(|mismatch| {
        PipelineError::Mismatch {
            reference: reference.path.clone(),
            other: other.path.clone(),
            mismatch,
        }
    })
}

/// Reads every input file and checks that each corresponds to the first.
///
/// Up to `threads` files are read at once; the first error in input order is returned.
pub(crate) fn load_inputs(
    files: &[InputFile],
    threads: usize,
) -> Result<Vec<Input>, PipelineError> {
    let mut inputs = Vec::with_capacity(files.len());
    for chunk in files.chunks(threads.max(1)) {
        let read: Vec<Result<Input, PipelineError>> = std::thread::scope(|s| {
            let handles: Vec<_> = chunk
                .iter()
                .map(|f| s.spawn(move || read_input(&f.name, &f.path)))
                .collect();
            handles
                .into_iter()
                .map(|h| {
                    h.join().unwrap_or_else(|_| {
                        Err(PipelineError::Internal("a reader thread panicked".into()))
                    })
                })
                .collect()
        });
        for r in read {
            inputs.push(r?);
        }
    }
    if let Some((reference, rest)) = inputs.split_first() {
        for other in rest {
            check_pair(reference, other)?;
        }
    }
    Ok(inputs)
}
