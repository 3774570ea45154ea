//! `psi fit SOURCE TARGET --landmarks FILE --out FITTED`: the target's shape with the source's
//! connectivity, so that models made separately can be morphed.

use std::fmt;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use psi_fit::{Bounds, FitError, FitOptions, LandmarkFile, TargetSurface};

use crate::Failure;
use crate::args::Common;
use crate::report::Console;

/// `psi fit`.
#[derive(Debug, clap::Args)]
pub struct FitArgs {
    /// The source mesh: its vertices, faces and attributes go to the output.
    pub source: PathBuf,
    /// The target mesh: its shape goes to the output (any tessellation; polygons are
    /// fan-triangulated).
    pub target: PathBuf,
    /// Landmarks: one `source_vertex target_vertex` or `source_vertex x y z` a line (0-based
    /// ids, `#` comments); at least 3, not all on one line.
    #[arg(long, value_name = "FILE")]
    pub landmarks: PathBuf,
    /// The fitted mesh to write (.ply, .obj or .off): vertex i is the source's vertex i.
    #[arg(long, value_name = "FITTED")]
    pub out: PathBuf,
    /// Bound on the largest distance of a fitted vertex to the target (fraction of the
    /// target's bounding-box diagonal).
    #[arg(long, value_name = "F", default_value_t = Bounds::default().max_distance, value_parser = positive)]
    pub max_distance: f64,
    /// Bound on the mean distance of the fitted vertices to the target.
    #[arg(long, value_name = "F", default_value_t = Bounds::default().mean_distance, value_parser = positive)]
    pub mean_distance: f64,
    /// Bound on a landmark's residual (fraction of the diagonal).
    #[arg(long, value_name = "F", default_value_t = Bounds::default().max_landmark, value_parser = positive)]
    pub max_landmark: f64,
    /// Bound on the share of faces whose orientation flipped.
    #[arg(long, value_name = "F", default_value_t = Bounds::default().max_flipped, value_parser = non_negative)]
    pub max_flipped: f64,
    /// The stretch of a face against the source, max(σ1, 1/σ2), beyond which it counts as
    /// overstretched.
    #[arg(long, value_name = "F", default_value_t = Bounds::default().max_stretch, value_parser = positive)]
    pub max_stretch: f64,
    /// Bound on the share of overstretched faces.
    #[arg(long, value_name = "F", default_value_t = Bounds::default().max_stretched, value_parser = non_negative)]
    pub max_stretched: f64,
    /// Thread and output options.
    #[command(flatten)]
    pub common: Common,
}

/// Fits, reports the quality, and writes the fitted mesh when it keeps its bounds.
pub fn fit(args: &FitArgs) -> Result<ExitCode, Failure> {
    let console = Console::new(args.common.quiet);
    let start = std::time::Instant::now();
    if psi_io::FileKind::from_path(&args.out).is_none() {
        return Err(input_error(format!(
            "--out {}: cannot tell the mesh format from the extension (use .ply, .obj or .off)",
            args.out.display()
        )));
    }
    let source = read(&args.source, &console)?;
    let target = read(&args.target, &console)?;
    let landmarks = LandmarkFile::read(&args.landmarks)?.resolve(&source.mesh, &target.mesh)?;
    let surface = TargetSurface::new(&target.mesh).map_err(|e| in_file(&args.target, e))?;
    let options = FitOptions {
        bounds: Bounds {
            max_distance: args.max_distance,
            mean_distance: args.mean_distance,
            max_landmark: args.max_landmark,
            max_flipped: args.max_flipped,
            max_stretch: args.max_stretch,
            max_stretched: args.max_stretched,
        },
        threads: args.common.thread_count(),
        ..FitOptions::default()
    };
    let result = psi_fit::fit(&source.mesh, &surface, &landmarks, &options);
    let fitted = match result {
        Ok(fitted) => fitted,
        Err(FitError::OutOfBounds(rejected)) => {
            println!("{}", rejected.fit.quality);
            return Err(Failure::from(FitFailed(rejected.to_string())));
        }
        Err(e @ FitError::Solve(_)) => {
            return Err(Failure {
                error: Box::new(e),
                code: 2,
            });
        }
        Err(e) => return Err(in_file(&args.landmarks, e)),
    };
    println!("{}", fitted.quality);
    psi_io::write_mesh(
        &args.out,
        &fitted.positions,
        source.mesh.faces(),
        &source.attributes,
        psi_io::PlyOptions::default(),
    )?;
    console.info(&format!(
        "wrote {} ({} vertices, the source's {} faces) in {:.1} s: {} rounds, {} unknowns per coordinate, {} factor entries",
        args.out.display(),
        fitted.positions.len(),
        source.mesh.face_count(),
        start.elapsed().as_secs_f64(),
        fitted.rounds.len(),
        fitted.unknowns,
        fitted.factor_nonzeros,
    ));
    Ok(ExitCode::SUCCESS)
}

/// Reads a mesh and passes its reader's notes on.
fn read(path: &Path, console: &Console) -> Result<psi_io::LoadedMesh, Failure> {
    let loaded = psi_io::read_mesh(path)?;
    for note in &loaded.notes {
        console.info(&format!("note: {}: {note}", path.display()));
    }
    Ok(loaded)
}

/// A fit that failed its bounds (the message names them and where).
#[derive(Debug)]
struct FitFailed(String);

impl fmt::Display for FitFailed {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}\nnothing was written", self.0)
    }
}

impl std::error::Error for FitFailed {}

/// An error about one input file, with the file's name.
#[derive(Debug)]
struct InFile {
    path: PathBuf,
    source: Box<dyn std::error::Error>,
}

impl fmt::Display for InFile {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())
    }
}

impl std::error::Error for InFile {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(self.source.as_ref())
    }
}

fn in_file(path: &Path, e: impl std::error::Error + 'static) -> Failure {
    Failure::from(InFile {
        path: path.to_path_buf(),
        source: Box::new(e),
    })
}

fn input_error(message: String) -> Failure {
    Failure::from(std::io::Error::new(
        std::io::ErrorKind::InvalidInput,
        message,
    ))
}

fn positive(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x > 0.0 => Ok(x),
        _ => Err(format!("\"{s}\" is not a positive number")),
    }
}

fn non_negative(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(format!("\"{s}\" is not a number from 0")),
    }
}
