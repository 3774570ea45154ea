//! `psi.run` and `psi.check`: what `psi run` and `psi check` do, returning dictionaries.

use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};

use psi_config::{InputFile, InputRole};
use psi_pipeline::{Reporter, Selection};
use pyo3::exceptions::{PyOSError, PyRuntimeError};
use pyo3::prelude::*;
use pyo3::types::{PyRange, PyString};

use crate::errors::{input, no_panic, pipeline};

/// Progress and warnings on Python's ``sys.stderr`` (where a notebook shows them): warnings,
/// then a line per tenth of the frames.
struct Lines {
    total: AtomicUsize,
    done: AtomicUsize,
}

impl Lines {
    fn new() -> Self {
        Self {
            total: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
        }
    }
}

/// Writes a line to Python's `sys.stderr` (taking the GIL for it).
fn say(line: &str) {
    Python::attach(|py| {
        let written = py.import("sys").and_then(|sys| {
            sys.getattr("stderr")?
                .call_method1("write", (format!("{line}\n"),))
                .map(drop)
        });
        if let Err(e) = written {
            e.print(py);
        }
    });
}

impl Reporter for Lines {
    fn warn(&self, message: &str) {
        say(&format!("warning: {message}"));
    }

    fn begin(&self, total: usize) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(0, Ordering::Relaxed);
    }

    fn frame(&self, index: usize) {
        let total = self.total.load(Ordering::Relaxed).max(1);
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let step = total.div_ceil(10);
        if done.is_multiple_of(step) || done == total {
            say(&format!("frame {index}: {done}/{total} written"));
        }
    }

    fn end(&self) {}
}

/// The frame range of `frames=`: a `range` with step 1, an `(a, b)` pair (b excluded) or
/// one frame number.
fn frame_range(frames: &Bound<'_, PyAny>) -> PyResult<Range<usize>> {
    let bad = || {
        input(format!(
            "frames: expected a range with step 1, a (start, stop) pair or a frame number, got {}",
            frames.repr().map_or_else(|_| "?".into(), |r| r.to_string())
        ))
    };
    if let Ok(range) = frames.cast::<PyRange>() {
        let (start, stop, step): (i64, i64, i64) = (
            range.getattr("start")?.extract()?,
            range.getattr("stop")?.extract()?,
            range.getattr("step")?.extract()?,
        );
        if step != 1 || start < 0 || stop < 0 {
            return Err(bad());
        }
        return Ok(start as usize..stop as usize);
    }
    if let Ok(frame) = frames.extract::<usize>() {
        return Ok(frame..frame + 1);
    }
    match frames.extract::<(usize, usize)>() {
        Ok((start, stop)) => Ok(start..stop),
        Err(_) => Err(bad()),
    }
}

/// Runs a config as ``psi run CONFIG`` does and returns its manifest as a dictionary.
///
/// The config is validated first (every problem, with file, line and key, in one
/// ``InputError``); every input is read and checked, the domain factored once, then the
/// selected frames are written under the config's output folder (or ``out``). ``frames`` is a
/// ``range`` (step 1), a ``(start, stop)`` pair or one frame number, like ``--frames A..B``;
/// ``shard=(i, n)`` is ``--shard i/n``; ``threads`` caps the worker threads (default: one per
/// core); the output is the same, byte for byte, for any number of threads. Unless ``quiet``,
/// notes, warnings and progress go to ``sys.stderr``.
///
/// Returns the contents of the manifest the run wrote (``manifest.json``, or
/// ``manifest.frames-A-B.json`` for part of the frames): psi's version, the config's and
/// every input's BLAKE3 hash, the frames and every written file with its size and hash.
/// The GIL is released while the run works.
#[pyfunction]
#[pyo3(signature = (config, frames = None, *, shard = None, threads = None, out = None, quiet = true))]
pub fn run<'py>(
    py: Python<'py>,
    config: PathBuf,
    frames: Option<&Bound<'py, PyAny>>,
    shard: Option<(usize, usize)>,
    threads: Option<usize>,
    out: Option<PathBuf>,
    quiet: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let selection = Selection {
        frames: frames.map(frame_range).transpose()?,
        shard,
    };
    let threads = match threads {
        Some(0) => return Err(input("threads: must be at least 1")),
        Some(t) => t,
        None => std::thread::available_parallelism().map_or(1, |n| n.get()),
    };
    let manifest: PathBuf = py.detach(|| {
        no_panic(|| {
            let psi_config::Config { text, mut plan } =
                psi_config::load(&config).map_err(|e| input(e.to_string()))?;
            if let Some(out) = &out {
                plan.output.dir = std::path::absolute(out).map_err(|e| {
                    PyOSError::new_err(format!("{}: cannot resolve: {e}", out.display()))
                })?;
            }
            let start = std::time::Instant::now();
            let prepared = psi_pipeline::prepare(&plan, threads).map_err(pipeline)?;
            let lines = Lines::new();
            if !quiet {
                for note in &prepared.notes {
                    say(&format!("note: {note}"));
                }
                for w in &prepared.warnings {
                    lines.warn(w);
                }
            }
            let reporter: &dyn Reporter = if quiet { &psi_pipeline::Silent } else { &lines };
            let report = prepared
                .run(&selection, threads, &text, reporter)
                .map_err(pipeline)?;
            if !quiet {
                for summary in &report.summaries {
                    say(summary);
                }
                say(&format!(
                    "{} files in {} after {:.1} s",
                    report.files.len(),
                    plan.output.dir.display(),
                    start.elapsed().as_secs_f64()
                ));
            }
            Ok(plan.output.dir.join(&report.manifest))
        })
    })?;
    let text = std::fs::read_to_string(&manifest)
        .map_err(|e| PyOSError::new_err(format!("{}: cannot read: {e}", manifest.display())))?;
    py.import("json")?.call_method1("loads", (text,))
}

/// The config named by `paths` (if any) and the inputs to check: the config's models (and
/// edited mesh), or the meshes themselves.
fn check_inputs(paths: &[PathBuf]) -> PyResult<(Option<PathBuf>, Vec<InputFile>)> {
    let is_config = |p: &Path| {
        p.extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"))
    };
    match paths {
        [config] if is_config(config) => {
            let plan = psi_config::load(config)
                .map_err(|e| input(e.to_string()))?
                .plan;
            let files = plan.input_files();
            Ok((Some(plan.config_path), files))
        }
        _ => Ok((
            None,
            paths
                .iter()
                .enumerate()
                .map(|(i, p)| InputFile {
                    name: p.display().to_string(),
                    path: p.clone(),
                    role: InputRole::Model(i),
                    fit: None,
                })
                .collect(),
        )),
    }
}

/// Checks meshes (or a config and its meshes) as ``psi check`` does and returns the report.
///
/// ``paths`` is a list of mesh files (or one path); a single ``.toml`` path is a config, which
/// is validated and whose inputs are checked. Returns a dictionary: ``config`` (its absolute
/// path, or ``None``), ``meshes`` (per mesh: ``name``, ``path``, ``blake3``, ``report`` (the
/// validation report's text), ``vertices``, ``faces``, ``components``, ``boundary_loops``,
/// ``non_manifold_edges``, ``degenerate_faces``, ``duplicate_faces``,
/// ``unreferenced_vertices``, ``notes``), ``mismatches`` (one message per input that does not
/// correspond to the first, naming the first differing face or both vertex counts),
/// ``correspond`` (whether every input corresponds to the first), ``models`` (when there are
/// several and all correspond: ``volume``, the smallest and largest volume relative to the
/// first's, ``distortion_max`` and ``most_distorted``; else ``None``), ``turns`` (per model
/// with faces turning beyond 170° from the first: ``model``, ``faces``,
/// ``max_angle_degrees``, ``summary``) and ``fits`` (per model a config fits on load:
/// ``model``, ``target``, ``landmarks``, ``cached``, ``quality``). A file that cannot be
/// read, an invalid config, or a fit beyond its bounds raises ``InputError`` (``OSError``
/// when the system refused).
#[pyfunction]
pub fn check<'py>(py: Python<'py>, paths: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
    let paths: Vec<PathBuf> =
        if paths.is_instance_of::<PyString>() || paths.hasattr("__fspath__")? {
            vec![paths.extract()?]
        } else {
            paths
                .extract()
                .map_err(|_| input("paths: expected a path or a list of paths"))?
        };
    if paths.is_empty() {
        return Err(input("paths: no mesh or config given"));
    }
    let json = py.detach(|| {
        no_panic(|| {
            let (config, files) = check_inputs(&paths)?;
            let threads = std::thread::available_parallelism().map_or(1, usize::from);
            let report = psi_pipeline::check_inputs(&files, threads).map_err(pipeline)?;
            let mut json = serde_json::to_value(&report)
                .map_err(|e| PyRuntimeError::new_err(format!("check report: {e}")))?;
            json["config"] = config.map(|c| c.display().to_string()).into();
            json["correspond"] = report.mismatches.is_empty().into();
            Ok(json.to_string())
        })
    })?;
    py.import("json")?.call_method1("loads", (json,))
}
