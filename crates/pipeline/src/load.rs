//! The load and correspondence-check stages: read every input once, hash it, check that it
//! corresponds to the reference.

use std::path::{Path, PathBuf};

use psi_config::InputFile;
use psi_io::LoadedMesh;
use psi_mesh::check_correspondence;

use crate::PipelineError;
use crate::fit::{FitCheck, fit_input};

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
    /// For a fitted model (`fit = "landmarks"`), what the fit did.
    pub(crate) fit: Option<FitCheck>,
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
        fit: None,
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

/// Reads every input file, fits the reference model onto each that has a landmarks file
/// ([`InputFile::fit`]; see [`crate::fit`]), and checks that each corresponds to the first.
///
/// Up to `threads` files are read at once, and a fit uses up to `threads` threads; the first
/// error in input order is returned.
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
    let inputs = fit_inputs(files, inputs, threads)?;
    if let Some((reference, rest)) = inputs.split_first() {
        for other in rest {
            check_pair(reference, other)?;
        }
    }
    Ok(inputs)
}

/// `inputs` (read from `files`) with the reference model fitted onto each that names a
/// landmarks file.
pub(crate) fn fit_inputs(
    files: &[InputFile],
    inputs: Vec<Input>,
    threads: usize,
) -> Result<Vec<Input>, PipelineError> {
    let mut inputs = inputs.into_iter();
    let Some(reference) = inputs.next() else {
        return Ok(Vec::new());
    };
    let mut fitted = Vec::with_capacity(files.len());
    for (input, file) in inputs.zip(&files[1..]) {
        fitted.push(match &file.fit {
            Some(plan) => fit_input(&reference, input, plan, threads)?,
            None => input,
        });
    }
    fitted.insert(0, reference);
    Ok(fitted)
}

/// The union of the bounds of the inputs (what the preview camera frames; a unit box when no
/// input has a vertex).
pub(crate) fn union_bounds(inputs: &[Input]) -> (psi_mesh::DVec3, psi_mesh::DVec3) {
    inputs
        .iter()
        .filter_map(|i| i.loaded.mesh.bounds())
        .reduce(|(a, b), (c, d)| (a.min(c), b.max(d)))
        .unwrap_or((psi_mesh::DVec3::ZERO, psi_mesh::DVec3::ONE))
}
