//! `psi.Interpolator`: psi-morph's interpolator, built once, asked for frames many times.

use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

use numpy::PyArrayMethods;
use psi_mesh::{DVec3, Mismatch, TriMesh};
use psi_morph::branches::RotationBranch;
use psi_morph::{
    FRAMES_PER_PANEL, FrameSpec, Interpolator as Morph, Method, Mix, Model, MorphError,
    MorphOptions, SolverKind, Transition, Translation,
};
use pyo3::exceptions::{PyRuntimeError, PyUserWarning};
use pyo3::prelude::*;
use pyo3::types::{PySequence, PyString};

use crate::arrays;
use crate::errors::{input, morph, no_panic, panicked};
use crate::mesh::Mesh;

/// Poisson Shape Interpolation of models that share one connectivity.
///
/// ``models`` is a sequence of ``(n, 3)`` vertex arrays (any array-like) or ``psi.Mesh``
/// objects; ``faces`` ``(m, 3)`` are the shared triangles (taken from the first model when it is
/// a ``Mesh``; a ``Mesh`` model must have exactly these faces). Building checks that the
/// models correspond, computes the per-face transforms between consecutive models and factors
/// the Laplacian of the domain model once; frames are then cheap. The factorization is kept as
/// long as the object lives.
///
/// - ``domain``: index of the model whose metric the Poisson solve uses.
/// - ``method``: ``"poisson"`` (the paper's method) or ``"linear"`` (the vertex-wise blend,
///   for comparison).
/// - ``rotation``: ``"shortest"`` (each face's rotation the shortest way round, the paper's
///   choice) or ``"consistent"`` (branches continuous across neighbouring faces and from key to
///   key, for parts that turn by about 180° or more).
/// - ``translation``: ``"barycenter"`` (each connected component follows the barycenter of the
///   linear blend) or an array of vertex ids held at their linearly blended positions.
/// - ``solver``: ``"cholesky"`` or ``"cg"`` (conjugate gradient, for meshes whose factor would not
///   fit in memory; ``tolerance`` is relative to the bounding-box diagonal).
///
/// Bad input raises ``InputError`` with the message of the ``psi`` command line; a failed
/// solve raises ``SolverError``. Frames are computed without the GIL, on ``threads`` worker
/// threads (default: every core); results are the same for any number of threads. Warnings
/// (degenerate faces left out of the energy, …) are issued as ``UserWarning`` and kept in
/// ``warnings``.
#[pyclass(frozen, module = "psi", name = "Interpolator")]
pub struct Interpolator {
    inner: Morph,
    warnings: Vec<String>,
}

/// A model as given: its name, positions and faces.
struct Given {
    name: String,
    positions: Vec<DVec3>,
    faces: Option<Vec<[u32; 3]>>,
}

/// Reads one entry of `models`.
fn given(obj: &Bound<'_, PyAny>, k: usize) -> PyResult<Given> {
    match obj.cast::<Mesh>() {
        Ok(mesh) => {
            let mesh = mesh.get();
            let name = mesh.name();
            let positions = arrays::positions(mesh.vertices(obj.py()), &name)?;
            let faces = arrays::faces(mesh.faces(obj.py()).as_any(), positions.len())
                .map_err(|e| input(format!("{name}: {e}")))?;
            Ok(Given {
                name,
                positions,
                faces: Some(faces),
            })
        }
        Err(_) => Ok(Given {
            name: format!("model {k}"),
            positions: arrays::positions(obj, &format!("model {k}"))?,
            faces: None,
        }),
    }
}

/// The value named `given` among `choices`, or an error listing them.
fn choose<T: Copy>(what: &str, given: &str, choices: &[(&str, T)]) -> PyResult<T> {
    choices
        .iter()
        .find(|(name, _)| *name == given)
        .map(|(_, value)| *value)
        .ok_or_else(|| {
            let names: Vec<String> = choices.iter().map(|(n, _)| format!("{n:?}")).collect();
            input(format!("{what}: {given:?} is not {}", names.join(" or ")))
        })
}

/// The translation rule of `translation=`: `"barycenter"` (or nothing) or anchor vertex ids.
fn translation(given: Option<&Bound<'_, PyAny>>) -> PyResult<Translation> {
    match given {
        None => Ok(Translation::Barycenter),
        Some(t) if t.is_instance_of::<PyString>() => match t.extract::<String>()?.as_str() {
            "barycenter" => Ok(Translation::Barycenter),
            other => Err(input(format!(
                "translation: {other:?} is not \"barycenter\" or an array of vertex ids"
            ))),
        },
        Some(ids) => Ok(Translation::Anchor(arrays::vertex_ids(ids, "translation")?)),
    }
}

/// The solver of `solver=` with its conjugate-gradient settings.
fn solver(name: &str, tolerance: f64, max_iterations: usize) -> PyResult<SolverKind> {
    let cg = SolverKind::ConjugateGradient {
        tolerance,
        max_iterations,
    };
    let solver = choose(
        "solver",
        name,
        &[("cholesky", SolverKind::Cholesky), ("cg", cg)],
    )?;
    if solver == cg && !(tolerance.is_finite() && tolerance > 0.0 && max_iterations > 0) {
        return Err(input(format!(
            "solver \"cg\": tolerance must be positive and max_iterations at least 1, got {tolerance} and {max_iterations}"
        )));
    }
    Ok(solver)
}

/// The psi models of what was given: every vertex count and face checked, then every model's
/// positions (the correspondence itself is checked by psi-morph).
fn models(given: Vec<Given>, faces: Option<Vec<[u32; 3]>>) -> PyResult<Vec<Model>> {
    let Some(first) = given.first() else {
        return Err(morph(MorphError::NoModels));
    };
    let n = first.positions.len();
    for (index, g) in given.iter().enumerate().skip(1) {
        if g.positions.len() != n {
            return Err(morph(MorphError::Mismatch {
                index,
                model: g.name.clone(),
                reference: first.name.clone(),
                mismatch: Mismatch::VertexCount {
                    reference: n,
                    other: g.positions.len(),
                },
            }));
        }
    }
    let shared = match faces.or_else(|| first.faces.clone()) {
        Some(f) => f,
        None => {
            return Err(input(
                "faces: needed when the first model is an array (a psi.Mesh brings its own)",
            ));
        }
    };
    given
        .into_iter()
        .map(|g| {
            let faces = g.faces.unwrap_or_else(|| shared.clone());
            let mesh = TriMesh::try_new(g.positions, faces)
                .map_err(|e| input(format!("{}: {e}", g.name)))?;
            Ok(Model { name: g.name, mesh })
        })
        .collect()
}

impl Interpolator {
    fn model_count(&self) -> usize {
        self.inner.models().len()
    }

    fn vertex_count(&self) -> usize {
        self.inner.models()[0].mesh.vertex_count()
    }

    /// The spec of time `t` in the key sequence through every model, keys evenly spaced
    /// (frame `t` of `psi morph`); outside 0…1 the first or last segment extrapolates.
    fn key_spec(&self, t: f64) -> FrameSpec {
        let last = self.model_count() - 1;
        if last == 0 {
            return FrameSpec::pair(0, 0, t);
        }
        let times: Vec<f64> = (0..=last).map(|i| i as f64 / last as f64).collect();
        let segment = times[1..last].partition_point(|&k| k <= t).min(last - 1);
        let s = (t - times[segment]) / (times[segment + 1] - times[segment]);
        FrameSpec::pair(segment, segment + 1, s)
    }

    /// The spec of a local interpolation at `t`: vertex `v` moves from model 0 towards model 1
    /// with transition value `t · h[v]`.
    fn local_spec(&self, t: f64, h: &[f64]) -> PyResult<FrameSpec> {
        if self.model_count() != 2 {
            return Err(input(format!(
                "h: local interpolation needs exactly two models, this interpolator has {}",
                self.model_count()
            )));
        }
        Ok(FrameSpec {
            mix: Mix::Pair {
                source: 0,
                target: 1,
                h: Transition::PerVertex(h.iter().map(|&m| t * m).collect()),
            },
            edit: None,
        })
    }

    /// Solves `specs` without the GIL on up to `threads` threads into `out`, the frames'
    /// positions flattened frame by frame. Specs go to the library in fixed panels of
    /// [`FRAMES_PER_PANEL`] (solved side by side, as in a run), so that the grouping, and with
    /// it every result, is the same for any number of threads.
    fn solve(
        &self,
        py: Python<'_>,
        specs: &[FrameSpec],
        threads: usize,
        out: &mut [f64],
    ) -> PyResult<()> {
        let n = self.vertex_count();
        py.detach(|| {
            no_panic(|| {
                let panels: Vec<(usize, &[FrameSpec], &mut [f64])> = specs
                    .chunks(FRAMES_PER_PANEL)
                    .zip(out.chunks_mut(FRAMES_PER_PANEL * n * 3))
                    .enumerate()
                    .map(|(i, (s, o))| (i, s, o))
                    .collect();
                let workers = threads.min(panels.len()).max(1);
                let queue = Mutex::new(panels.into_iter());
                let failed = AtomicBool::new(false);
                // Panels are taken in order and a failure stops the taking, so the failing panel
                // with the lowest index is the first failure of the sequence.
                let work = || -> Result<(), (usize, MorphError)> {
                    while !failed.load(Ordering::Relaxed) {
                        let Some((i, specs, out)) = queue.lock().ok().and_then(|mut q| q.next())
                        else {
                            break;
                        };
                        if let Err(e) = self.solve_panel(specs, out) {
                            failed.store(true, Ordering::Relaxed);
                            return Err((i, e));
                        }
                    }
                    Ok(())
                };
                let outcomes = if workers == 1 {
                    vec![Ok(work())]
                } else {
                    std::thread::scope(|s| {
                        let handles: Vec<_> = (0..workers).map(|_| s.spawn(work)).collect();
                        handles.into_iter().map(|h| h.join()).collect::<Vec<_>>()
                    })
                };
                let mut first: Option<(usize, MorphError)> = None;
                for outcome in outcomes {
                    match outcome {
                        Err(payload) => return Err(panicked(payload.as_ref())),
                        Ok(Err((i, e))) if first.as_ref().is_none_or(|(j, _)| i < *j) => {
                            first = Some((i, e));
                        }
                        Ok(_) => {}
                    }
                }
                first.map_or(Ok(()), |(_, e)| Err(morph(e)))
            })
        })
    }

    /// Solves one panel of specs into `out` (three values per vertex, frame after frame).
    fn solve_panel(&self, specs: &[FrameSpec], out: &mut [f64]) -> Result<(), MorphError> {
        let n = self.vertex_count();
        for (frame, out) in self
            .inner
            .frames(specs)?
            .into_iter()
            .zip(out.chunks_mut(n * 3))
        {
            for (p, o) in frame.positions.iter().zip(out.chunks_exact_mut(3)) {
                o.copy_from_slice(&p.to_array());
            }
            // The Poisson method takes its buffers from the ones given back; the linear method
            // allocates its frames and would only pile them up.
            if self.inner.method() == Method::Poisson {
                self.inner.recycle(frame);
            }
        }
        Ok(())
    }

    /// The frames of `specs` as a new array of `shape` (`(n, 3)` for one, `(k, n, 3)`).
    fn solved<'py, D: numpy::ndarray::Dimension>(
        &self,
        py: Python<'py>,
        specs: &[FrameSpec],
        threads: Option<usize>,
        shape: Vec<usize>,
    ) -> PyResult<Bound<'py, numpy::PyArray<f64, D>>> {
        let threads = thread_count(threads)?;
        let array = arrays::empty::<D>(py, shape)?;
        let mut values = array.readwrite();
        let out = values
            .as_slice_mut()
            .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        self.solve(py, specs, threads, out)?;
        drop(values);
        Ok(array)
    }

    /// One spec, solved, as an `(n, 3)` array.
    fn one<'py>(
        &self,
        py: Python<'py>,
        spec: FrameSpec,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        self.solved(py, &[spec], Some(1), vec![self.vertex_count(), 3])
    }

    /// Several specs, solved, as a `(k, n, 3)` array.
    fn many<'py>(
        &self,
        py: Python<'py>,
        specs: &[FrameSpec],
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let shape = vec![specs.len(), self.vertex_count(), 3];
        self.solved(py, specs, threads, shape)
    }
}

/// The number of worker threads: as asked, or one per core.
fn thread_count(threads: Option<usize>) -> PyResult<usize> {
    match threads {
        Some(0) => Err(input("threads: must be at least 1")),
        Some(t) => Ok(t),
        None => Ok(std::thread::available_parallelism().map_or(1, |n| n.get())),
    }
}

#[pymethods]
impl Interpolator {
    #[new]
    #[pyo3(signature = (models, faces = None, *, domain = 0, method = "poisson", rotation = "shortest", translation = None, solver = "cholesky", tolerance = 1e-6, max_iterations = 20000))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        models: &Bound<'_, PyAny>,
        faces: Option<&Bound<'_, PyAny>>,
        domain: usize,
        method: &str,
        rotation: &str,
        translation: Option<&Bound<'_, PyAny>>,
        solver: &str,
        tolerance: f64,
        max_iterations: usize,
    ) -> PyResult<Self> {
        let options = MorphOptions {
            domain,
            method: choose(
                "method",
                method,
                &[("poisson", Method::Poisson), ("linear", Method::Linear)],
            )?,
            rotation: choose(
                "rotation",
                rotation,
                &[
                    ("shortest", RotationBranch::Shortest),
                    ("consistent", RotationBranch::Consistent),
                ],
            )?,
            translation: self::translation(translation)?,
            solver: self::solver(solver, tolerance, max_iterations)?,
            turns: Vec::new(),
        };
        let sequence = models
            .cast::<PySequence>()
            .map_err(|_| input("models: expected a sequence of vertex arrays or psi.Mesh"))?;
        let given: Vec<Given> = (0..sequence.len()?)
            .map(|k| given(&sequence.get_item(k)?, k))
            .collect::<PyResult<_>>()?;
        let Some(n) = given.first().map(|g| g.positions.len()) else {
            return Err(morph(MorphError::NoModels));
        };
        let faces = faces.map(|f| arrays::faces(f, n)).transpose()?;
        let models = self::models(given, faces)?;
        let (inner, warnings) = py.detach(|| {
            no_panic(|| {
                let inner = Morph::new(models, &options).map_err(morph)?;
                let pairs: Vec<(usize, usize)> =
                    (1..inner.models().len()).map(|k| (k - 1, k)).collect();
                let mut warnings = inner.warnings().to_vec();
                warnings.extend(inner.prepare(&pairs).map_err(morph)?);
                Ok((inner, warnings))
            })
        })?;
        for w in &warnings {
            PyErr::warn(
                py,
                &py.get_type::<PyUserWarning>(),
                &std::ffi::CString::new(w.as_str()).unwrap_or_default(),
                1,
            )?;
        }
        Ok(Self { inner, warnings })
    }

    /// The shape at time ``t``, an ``(n, 3)`` float64 array.
    ///
    /// Without ``h``: the key sequence through the models in order, keys evenly spaced, at time
    /// ``t`` (``t = 0`` is the first model, ``t = 1`` the last; with three models ``t = 0.5`` is
    /// the second; outside 0…1 the end segments extrapolate). This is frame ``t`` of
    /// ``psi morph``.
    ///
    /// With ``h`` (two models only): local interpolation. ``h`` holds one value per vertex, a
    /// map such as a painted weight in 0…1; vertex ``v`` moves from the first model towards the
    /// second with transition value ``t · h[v]`` (a face uses the mean of its corners). ``h = 1``
    /// everywhere is ``frame(t)``; ``t = 1`` makes ``h`` the transition values themselves. To
    /// keep the part where ``h = 0`` exactly in place, build the interpolator with
    /// ``translation=numpy.flatnonzero(h == 0)``.
    #[pyo3(signature = (t, h = None))]
    fn frame<'py>(
        &self,
        py: Python<'py>,
        t: f64,
        h: Option<&Bound<'py, PyAny>>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let spec = match h {
            None => self.key_spec(t),
            Some(h) => {
                let h = arrays::vector(h, "h", self.vertex_count())?;
                self.local_spec(t, &h)?
            }
        };
        self.one(py, spec)
    }

    /// ``frame(t, h)`` for every ``t`` of ``ts``, a ``(k, n, 3)`` float64 array, solved as
    /// ``psi run`` solves a sequence: eight frames at a time side by side, the panels spread over
    /// ``threads`` worker threads (default: one per core) with the GIL released. Each frame is
    /// the same, bit for bit, as ``frame(t, h)`` with the Cholesky solver; conjugate gradient
    /// warm-starts each frame of a panel from the one before.
    #[pyo3(signature = (ts, h = None, *, threads = None))]
    fn frames<'py>(
        &self,
        py: Python<'py>,
        ts: &Bound<'py, PyAny>,
        h: Option<&Bound<'py, PyAny>>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let ts = arrays::sequence(ts, "ts")?;
        let specs: Vec<FrameSpec> = match h {
            None => ts.iter().map(|&t| self.key_spec(t)).collect(),
            Some(h) => {
                let h = arrays::vector(h, "h", self.vertex_count())?;
                ts.iter()
                    .map(|&t| self.local_spec(t, &h))
                    .collect::<PyResult<_>>()?
            }
        };
        self.many(py, &specs, threads)
    }

    /// The weighted blend of the models, an ``(n, 3)`` float64 array, one weight per model
    /// (``w ≥ 0``, summing to 1 for a shape between them): per face, relative to the first
    /// model, rotations are blended in log space and stretches linearly,
    /// ``exp(Σ w_k ω_k) · Σ w_k S_k``. A one-hot weight vector gives that model; with two models
    /// ``blend([1 - t, t])`` is ``frame(t)``.
    fn blend<'py>(
        &self,
        py: Python<'py>,
        weights: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let weights = arrays::sequence(weights, "weights")?;
        self.one(
            py,
            FrameSpec {
                mix: Mix::Blend { weights },
                edit: None,
            },
        )
    }

    /// ``blend(w)`` for every row ``w`` of ``W`` (``k`` rows, one column per model), a
    /// ``(k, n, 3)`` float64 array, solved side by side on worker threads as ``frames`` does.
    #[pyo3(signature = (weights, *, threads = None))]
    fn blend_many<'py>(
        &self,
        py: Python<'py>,
        weights: &Bound<'py, PyAny>,
        threads: Option<usize>,
    ) -> PyResult<Bound<'py, numpy::PyArray3<f64>>> {
        let rows = arrays::rows(weights, "weights", self.model_count())?;
        let specs: Vec<FrameSpec> = rows
            .into_iter()
            .map(|weights| FrameSpec {
                mix: Mix::Blend { weights },
                edit: None,
            })
            .collect();
        self.many(py, &specs, threads)
    }

    /// Number of models.
    #[getter(model_count)]
    fn get_model_count(&self) -> usize {
        self.model_count()
    }

    /// Number of vertices of every model.
    #[getter(vertex_count)]
    fn get_vertex_count(&self) -> usize {
        self.vertex_count()
    }

    /// The shared triangles, ``(m, 3)`` int64.
    #[getter]
    fn faces<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<i64>> {
        arrays::faces_array(py, self.inner.models()[0].mesh.faces())
    }

    /// The vertex positions of model ``k``, ``(n, 3)`` float64.
    fn model<'py>(&self, py: Python<'py>, k: usize) -> PyResult<Bound<'py, numpy::PyArray2<f64>>> {
        let model = self.inner.models().get(k).ok_or_else(|| {
            morph(MorphError::NoSuchModel {
                what: "model",
                index: k,
                count: self.model_count(),
            })
        })?;
        Ok(arrays::positions_array(py, model.mesh.positions()))
    }

    /// The models' names: file names for ``psi.Mesh`` models, ``"model k"`` for arrays.
    #[getter]
    fn names(&self) -> Vec<String> {
        self.inner.models().iter().map(|m| m.name.clone()).collect()
    }

    /// ``"poisson"`` or ``"linear"``.
    #[getter]
    fn method(&self) -> &'static str {
        match self.inner.method() {
            Method::Poisson => "poisson",
            Method::Linear => "linear",
        }
    }

    /// What building found: degenerate faces left out of the energy, vertices on no usable
    /// face (they keep their linearly blended position), faces blended linearly.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.warnings.clone()
    }

    /// Non-zero entries of the Cholesky factor (0 for conjugate gradient and the linear
    /// method).
    #[getter]
    fn factor_nonzeros(&self) -> usize {
        self.inner.solver().map_or(0, |s| s.factor_nonzeros())
    }

    fn __repr__(&self) -> String {
        format!(
            "<psi.Interpolator: {} models, {} vertices, {} faces, {}>",
            self.model_count(),
            self.vertex_count(),
            self.inner.models()[0].mesh.face_count(),
            self.method()
        )
    }
}
