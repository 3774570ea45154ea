//! The analysis of `psi check`: what each mesh is, whether the meshes correspond, and how far the
//! models already are from the first. [`check`] returns it as a [`CheckReport`], which
//! serializes (for scripts and bindings); the command line only prints it.

use std::fmt;
use std::path::PathBuf;

use psi_mesh::ValidationReport;
use psi_morph::branches::{LARGE_TURN, large_turns};
use serde::Serialize;

use crate::PipelineError;
use crate::load::{Input, check_pair, read_input};

/// What [`check`] found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// Every mesh, in the order given.
    pub meshes: Vec<MeshCheck>,
    /// The meshes that do not correspond to the first, each with what differs.
    pub mismatches: Vec<String>,
    /// How far the models are from the first, when there are several and all correspond.
    pub models: Option<ModelRange>,
    /// Models with faces that turn beyond [`LARGE_TURN`] from the first (where the shortest
    /// rotations may tear), when all correspond.
    pub turns: Vec<LargeTurns>,
}

/// One mesh as read.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MeshCheck {
    /// Its name (a model's name in the config, or the file as given).
    pub name: String,
    /// Its file.
    pub path: PathBuf,
    /// BLAKE3 hash of the file's bytes, hex.
    pub blake3: String,
    /// Its validation report, as [`ValidationReport`] words it (one fact per line).
    pub report: String,
    /// Vertices.
    pub vertices: usize,
    /// Faces.
    pub faces: usize,
    /// Connected components that contain faces.
    pub components: usize,
    /// Closed loops of boundary edges.
    pub boundary_loops: usize,
    /// Edges with three or more faces.
    pub non_manifold_edges: usize,
    /// Faces of (near-)zero area.
    pub degenerate_faces: usize,
    /// Faces that repeat an earlier face.
    pub duplicate_faces: usize,
    /// Vertices no face uses.
    pub unreferenced_vertices: usize,
    /// What the reader noted (triangulated polygons, skipped elements, …).
    pub notes: Vec<String>,
}

/// How far the models are from the first, measured as `psi run` measures frames.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ModelRange {
    /// The smallest and the largest volume of a model relative to the first's.
    pub volume: [f64; 2],
    /// The largest distortion of a face of any model against the first
    /// ([`psi_metrics::face_distortion`]).
    pub distortion_max: f64,
    /// The model with that distortion.
    pub most_distorted: String,
}

/// Faces of one model that turn far from the first model.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LargeTurns {
    /// The model.
    pub model: String,
    /// How many faces turn beyond [`LARGE_TURN`].
    pub faces: usize,
    /// The largest angle of a face, in degrees.
    pub max_angle_degrees: f64,
    /// The report in one line ([`psi_morph::branches::TurnReport`]'s words).
    pub summary: String,
}

/// Reads every mesh of `files` (name, file), examines each, and checks that each corresponds
/// to the first; when all do, measures how far the models are from the first. An error when a
/// file cannot be read; a mesh that does not correspond is reported, not an error.
pub fn check(files: &[(String, PathBuf)]) -> Result<CheckReport, PipelineError> {
    let inputs: Vec<Input> = files
        .iter()
        .map(|(name, path)| read_input(name, path))
        .collect::<Result<_, _>>()?;
    let meshes = inputs.iter().map(mesh_check).collect();
    let mismatches: Vec<String> = match inputs.split_first() {
        Some((reference, rest)) => rest
            .iter()
            .filter_map(|other| check_pair(reference, other).err())
            .map(|e| e.to_string())
            .collect(),
        None => Vec::new(),
    };
    let correspond = mismatches.is_empty() && inputs.len() > 1;
    Ok(CheckReport {
        meshes,
        models: correspond.then(|| model_range(&inputs)),
        turns: if correspond {
            turns(&inputs)
        } else {
            Vec::new()
        },
        mismatches,
    })
}

fn mesh_check(input: &Input) -> MeshCheck {
    let v = ValidationReport::new(&input.loaded.mesh);
    MeshCheck {
        name: input.name.clone(),
        path: input.path.clone(),
        blake3: input.hash.clone(),
        report: v.to_string(),
        vertices: v.vertices,
        faces: v.faces,
        components: v.components,
        boundary_loops: v.boundary_loops,
        non_manifold_edges: v.non_manifold_edges.len(),
        degenerate_faces: v.degenerate_faces.len(),
        duplicate_faces: v.duplicate_faces.len(),
        unreferenced_vertices: v.unreferenced_vertices.len(),
        notes: input.loaded.notes.clone(),
    }
}

/// The range of the models' volumes relative to the first and the largest distortion of a
/// face against it.
fn model_range(inputs: &[Input]) -> ModelRange {
    let domain = &inputs[0].loaded.mesh;
    let geometry = psi_ops::FaceGeometry::new(domain);
    let v0 = psi_metrics::signed_volume(domain.positions(), domain.faces());
    let mut volume = [f64::INFINITY, f64::NEG_INFINITY];
    let (mut distortion_max, mut most_distorted) = (0.0, String::new());
    for input in inputs {
        let p = input.loaded.mesh.positions();
        let ratio = psi_metrics::signed_volume(p, domain.faces()) / v0;
        volume = [volume[0].min(ratio), volume[1].max(ratio)];
        let d = psi_metrics::distortion(&geometry, domain.faces(), p).max;
        if d > distortion_max {
            (distortion_max, most_distorted) = (d, input.name.clone());
        }
    }
    ModelRange {
        volume,
        distortion_max,
        most_distorted,
    }
}

/// The models with faces that turn beyond [`LARGE_TURN`] from the first.
fn turns(inputs: &[Input]) -> Vec<LargeTurns> {
    let first = &inputs[0].loaded.mesh;
    inputs[1..]
        .iter()
        .filter_map(|other| {
            let report = large_turns(first, &other.loaded.mesh, LARGE_TURN);
            (report.count > 0).then(|| LargeTurns {
                model: other.name.clone(),
                faces: report.count,
                max_angle_degrees: report.max_angle.to_degrees(),
                summary: report.to_string(),
            })
        })
        .collect()
}

impl fmt::Display for ModelRange {
    /// `volume 0.998–1.002 of it, largest face distortion 0.412 (smile)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "volume {:.3}–{:.3} of it, largest face distortion {:.3}",
            self.volume[0], self.volume[1], self.distortion_max
        )?;
        if !self.most_distorted.is_empty() {
            write!(f, " ({})", self.most_distorted)?;
        }
        Ok(())
    }
}
