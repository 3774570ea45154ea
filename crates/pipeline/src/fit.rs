//! Models fitted on load: a model given as `b = { path = "rabbit.obj", fit = "marks.txt" }` is
//! the reference model fitted onto that file's shape ([`psi_fit::fit`], with its default
//! options and the plan's bounds), so that it shares the reference's connectivity.
//!
//! A fit is cached by the hash of everything it reads: the reference's and the target's bytes,
//! the landmarks file's bytes, the fit's options and bounds, and psi's version. The cache
//! is a folder of the user's, not the output folder: `psi check` (which writes no output) and
//! `psi run` share it, a fresh or deleted output folder costs no refit, and the output folder
//! holds only what the run writes. It is `$PSI_CACHE_DIR/fit`, else `$XDG_CACHE_HOME/psi/fit`,
//! else `$HOME/.cache/psi/fit`; without any of them nothing is cached. A cache file that is
//! missing, unreadable or not what the key promises is a miss (the fit runs again and rewrites
//! it); a cache that cannot be written only costs the next run its fit.
//!
//! A cache file is `PSIFIT1\n`, the vertex count (u64, little-endian), the fitted positions
//! (f64 triples, little-endian), then the fit's [`Quality`] as JSON.

use std::path::{Path, PathBuf};

use psi_config::FitPlan;
use psi_fit::{FitError, FitOptions, LandmarkFile, Quality, TargetSurface};
use psi_io::LoadedMesh;
use psi_mesh::DVec3;
use serde::Serialize;

use crate::PipelineError;
use crate::load::Input;

/// The first bytes of a cache file.
const MAGIC: &[u8; 8] = b"PSIFIT1\n";

/// What the load stage fitted, for reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FitCheck {
    /// The model's name in `[models]`.
    pub model: String,
    /// The file whose shape the reference was fitted onto.
    pub target: PathBuf,
    /// The landmarks file.
    pub landmarks: PathBuf,
    /// BLAKE3 hash of the landmarks file's bytes, hex (for the manifest and the run's identity).
    #[serde(skip)]
    pub landmarks_blake3: String,
    /// Whether the fit came from the cache.
    pub cached: bool,
    /// How good the fit is.
    pub quality: Quality,
}

/// The reference model fitted onto `target`'s shape as `plan` says: an
/// input with the reference's connectivity and attributes and `target`'s name, path and hash
/// (its file's). An error, naming the model, when the landmarks are bad or
/// the fit fails its bounds (with the region where it fails).
pub(crate) fn fit_input(
    reference: &Input,
    target: Input,
    plan: &FitPlan,
    threads: usize,
) -> Result<Input, PipelineError> {
    let landmarks = plan.landmarks.as_path();
    let failed = |message: String| PipelineError::Fit {
        model: target.name.clone(),
        target: target.path.clone(),
        message,
    };
    let bytes = std::fs::read(landmarks)
        .map_err(|e| psi_io::IoError::from_io(landmarks, "cannot read", e))?;
    let options = FitOptions {
        bounds: plan.bounds,
        threads: threads.max(1),
        ..FitOptions::default()
    };
    let key = cache_key(reference, &target, &bytes, &options);
    let source = &reference.loaded.mesh;
    let cache = cache_dir().map(|dir| dir.join(format!("{key}.fit")));
    let cached = cache
        .as_deref()
        .and_then(|file| read_cache(file, source.vertex_count()));
    let from_cache = cached.is_some();
    let (positions, quality) = match cached {
        Some(hit) => hit,
        None => {
            let resolved = LandmarkFile::parse(&String::from_utf8_lossy(&bytes), landmarks)
                .and_then(|file| file.resolve(source, &target.loaded.mesh))
                .map_err(|e| failed(e.to_string()))?;
            let surface = TargetSurface::new(&target.loaded.mesh)
                .map_err(|e| failed(format!("{}: {e}", target.path.display())))?;
            let fitted = match psi_fit::fit(source, &surface, &resolved, &options) {
                Ok(fitted) => fitted,
                Err(FitError::OutOfBounds(rejected)) => {
                    return Err(failed(format!("{}\n{}", rejected.fit.quality, rejected)));
                }
                Err(e) => return Err(failed(e.to_string())),
            };
            if let Some(file) = &cache {
                write_cache(file, &fitted.positions, &fitted.quality);
            }
            (fitted.positions, fitted.quality)
        }
    };
    let mesh = source
        .with_positions(positions)
        .map_err(|e| PipelineError::Internal(format!("a fit kept the wrong vertex count: {e}")))?;
    let mut notes = target.loaded.notes;
    notes.push(format!(
        "the reference model fitted onto this shape from {}{}",
        landmarks.display(),
        if from_cache { " (from the cache)" } else { "" }
    ));
    Ok(Input {
        fit: Some(FitCheck {
            model: target.name.clone(),
            target: target.path.clone(),
            landmarks: landmarks.to_path_buf(),
            landmarks_blake3: blake3::hash(&bytes).to_hex().to_string(),
            cached: from_cache,
            quality,
        }),
        name: target.name,
        path: target.path,
        loaded: LoadedMesh {
            mesh,
            attributes: reference.loaded.attributes.clone(),
            format: reference.loaded.format,
            notes,
        },
        hash: target.hash,
    })
}

/// BLAKE3 (hex) of what a fit reads: both meshes' hashes, the landmarks' bytes, the options
/// and bounds (not the thread count: a fit is the same for any) and psi's version.
fn cache_key(reference: &Input, target: &Input, landmarks: &[u8], options: &FitOptions) -> String {
    let mut h = blake3::Hasher::new();
    h.update(MAGIC);
    h.update(env!("CARGO_PKG_VERSION").as_bytes());
    for part in [&reference.hash, &target.hash] {
        h.update(part.as_bytes());
        h.update(b"\n");
    }
    h.update(blake3::hash(landmarks).as_bytes());
    let settings = serde_json::json!({
        "smoothness": options.smoothness,
        "identity": options.identity,
        "closest_weights": options.closest_weights,
        "max_distance": options.max_distance,
        "bounds": options.bounds,
    });
    h.update(settings.to_string().as_bytes());
    h.finalize().to_hex().to_string()
}

/// The cache folder (see the module documentation), if the environment names one.
fn cache_dir() -> Option<PathBuf> {
    let var = |name: &str| {
        std::env::var_os(name)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    var("PSI_CACHE_DIR")
        .or_else(|| var("XDG_CACHE_HOME").map(|d| d.join("psi")))
        .or_else(|| var("HOME").map(|d| d.join(".cache").join("psi")))
        .map(|d| d.join("fit"))
}

/// The positions and quality in cache file `file`, when it holds a fit of `vertices` vertices.
fn read_cache(file: &Path, vertices: usize) -> Option<(Vec<DVec3>, Quality)> {
    let bytes = std::fs::read(file).ok()?;
    let header = MAGIC.len() + 8;
    let body = header.checked_add(vertices.checked_mul(24)?)?;
    if bytes.len() < body || &bytes[..MAGIC.len()] != MAGIC {
        return None;
    }
    let count = u64::from_le_bytes(bytes[MAGIC.len()..header].try_into().ok()?);
    if count != vertices as u64 {
        return None;
    }
    let positions: Vec<DVec3> = bytes[header..body]
        .chunks_exact(24)
        .map(|c| {
            let f =
                |i: usize| f64::from_le_bytes(c[8 * i..8 * i + 8].try_into().unwrap_or_default());
            DVec3::new(f(0), f(1), f(2))
        })
        .collect();
    if !positions.iter().all(|p| p.is_finite()) {
        return None;
    }
    let quality = serde_json::from_slice(&bytes[body..]).ok()?;
    Some((positions, quality))
}

/// Writes a cache file through a temporary file and a rename, so that a reader sees a whole
/// file or none. Failures are ignored: the cache only saves time.
fn write_cache(file: &Path, positions: &[DVec3], quality: &Quality) {
    let Ok(json) = serde_json::to_vec(quality) else {
        return;
    };
    let mut bytes = Vec::with_capacity(MAGIC.len() + 8 + 24 * positions.len() + json.len());
    bytes.extend_from_slice(MAGIC);
    bytes.extend_from_slice(&(positions.len() as u64).to_le_bytes());
    for p in positions {
        for c in p.to_array() {
            bytes.extend_from_slice(&c.to_le_bytes());
        }
    }
    bytes.extend_from_slice(&json);
    let Some(dir) = file.parent() else {
        return;
    };
    let temporary = dir.join(format!(
        ".{}.{}.tmp",
        file.file_name()
            .map_or_else(String::new, |n| n.to_string_lossy().into_owned()),
        std::process::id()
    ));
    let written = std::fs::create_dir_all(dir)
        .and_then(|()| std::fs::write(&temporary, &bytes))
        .and_then(|()| std::fs::rename(&temporary, file));
    if written.is_err() {
        let _ = std::fs::remove_file(&temporary);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quality() -> Quality {
        Quality {
            diagonal: 2.0,
            distance_max: 1e-3,
            distance_mean: 1e-4,
            distance_worst_vertex: 3,
            coverage_max: 1e-2,
            coverage_mean: 1e-3,
            landmarks: vec![psi_fit::LandmarkResidual {
                source: 1,
                residual: 1e-6,
            }],
            flipped_faces: 0,
            faces: 8,
            stretch_max: 1.5,
            stretch_worst_face: 2,
            matched: 1.0,
        }
    }

    #[test]
    fn a_cache_file_reads_back_and_a_wrong_one_is_a_miss() {
        let dir = tempfile::tempdir().unwrap();
        let file = dir.path().join("sub").join("k.fit");
        let positions = vec![DVec3::new(1.0, -2.5, 3.25), DVec3::new(0.1, 0.2, 0.3)];
        write_cache(&file, &positions, &quality());
        assert_eq!(read_cache(&file, 2), Some((positions, quality())));
        // Another vertex count, a truncated file, a foreign file: misses.
        assert_eq!(read_cache(&file, 3), None);
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..40]).unwrap();
        assert_eq!(read_cache(&file, 2), None);
        std::fs::write(&file, b"not a cache").unwrap();
        assert_eq!(read_cache(&file, 2), None);
        assert_eq!(read_cache(&dir.path().join("missing.fit"), 2), None);
        // No temporary file is left behind.
        let left: Vec<_> = std::fs::read_dir(dir.path().join("sub")).unwrap().collect();
        assert_eq!(left.len(), 1);
    }
}
