//! The interpolator: models in, in-between shapes out.

use std::sync::{Arc, OnceLock};

use glam::{DMat3, DVec3};
use psi_mesh::{Adjacency, Mismatch, TriMesh, check_correspondence};
use psi_ops::{
    FRAMES_PER_PANEL, FaceGeometry, Lanes, PoissonSolver, ScratchPool, SolveError, SolveStats,
    SolverKind,
};

use crate::FaceTransforms;
use crate::assembly::{PairFace, PairLane, PairPanel, Sums, cofactor_times};
use crate::branches::RotationBranch;

/// How in-between shapes are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Poisson Shape Interpolation: interpolated per-face rotations and stretches, rebuilt by a
    /// Poisson solve on the domain mesh.
    #[default]
    Poisson,
    /// Vertex-wise linear interpolation, the baseline the paper compares with.
    Linear,
}

/// How the solve is placed in space (the Poisson energy ignores translation).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Translation {
    /// Each connected component is translated so that its barycenter (the mean of its vertex
    /// positions) matches the barycenter of the vertex-wise linear blend with the same
    /// transition values (paper §3).
    #[default]
    Barycenter,
    /// The named vertices are held at their linearly blended positions (Dirichlet conditions); a
    /// component with no named vertex falls back to the barycenter rule. Use it to keep the
    /// untouched part of a local interpolation exactly in place.
    Anchor(Vec<u32>),
}

/// Options of an [`Interpolator`].
#[derive(Debug, Clone, PartialEq)]
pub struct MorphOptions {
    /// Index of the model that supplies the metric (areas, gradients, Laplacian). Default: 0.
    pub domain: usize,
    /// Poisson or linear.
    pub method: Method,
    /// Placement of the solve.
    pub translation: Translation,
    /// Cholesky (default) or conjugate gradient.
    pub solver: SolverKind,
    /// Which branch of each face's rotation the pairs follow: the paper's shortest one (default)
    /// or one continuous across neighbouring faces ([`crate::branches`]).
    pub rotation: RotationBranch,
    /// Deliberate extra full turns: each entry's faces turn `turns` more times round in every
    /// pair (`ω + 2π·turns·ω̂`, [`crate::branches::add_turns`]), for rotations beyond a full
    /// turn.
    pub turns: Vec<(Vec<u32>, i32)>,
}

impl Default for MorphOptions {
    fn default() -> Self {
        Self {
            domain: 0,
            method: Method::Poisson,
            translation: Translation::Barycenter,
            solver: SolverKind::Cholesky,
            rotation: RotationBranch::Shortest,
            turns: Vec::new(),
        }
    }
}

/// One input model: a name for messages and a mesh.
#[derive(Debug, Clone)]
pub struct Model {
    /// Name used in messages (a config key or a file name).
    pub name: String,
    /// The mesh; all models share their faces.
    pub mesh: TriMesh,
}

/// Transition values `h` of a two-model interpolation: 0 is the source, 1 the target.
#[derive(Debug, Clone, PartialEq)]
pub enum Transition {
    /// The same `h` everywhere (global interpolation, `h = t`).
    Uniform(f64),
    /// One `h` per vertex (local interpolation); a face uses the mean of its corners.
    PerVertex(Vec<f64>),
}

impl Transition {
    fn vertex(&self, v: usize) -> f64 {
        match self {
            Transition::Uniform(h) => *h,
            Transition::PerVertex(h) => h[v],
        }
    }

    /// The value of face `tri`: the mean of its corners' values.
    #[inline]
    pub(crate) fn face(&self, tri: [u32; 3]) -> f64 {
        match self {
            Transition::Uniform(h) => *h,
            Transition::PerVertex(h) => tri.iter().map(|&v| h[v as usize]).sum::<f64>() / 3.0,
        }
    }
}

/// What a frame mixes.
#[derive(Debug, Clone, PartialEq)]
pub enum Mix {
    /// The paper's two-model interpolation from model `source` to model `target`
    /// (`G_T = H_h J_T(V_source)`); a key sequence is a chain of these.
    Pair {
        /// Index of the source model.
        source: usize,
        /// Index of the target model.
        target: usize,
        /// Transition values.
        h: Transition,
    },
    /// Weighted blend relative to the reference model (model 0):
    /// `G_T = exp(Σ w_k ω_k) (Σ w_k S_k) J_T(V_0)`, one weight per model.
    Blend {
        /// One weight per model, in model order.
        weights: Vec<f64>,
    },
}

/// A user's edit composed into a frame (paper §4.3): model `model` is an edited copy of the
/// reference model; its per-face transform `D` is applied with weight `weight` as
/// `D_w = R(w ω_D) ((1 − w) I + w S_D)`, before the morph's own transform.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Edit {
    /// Index of the edited model.
    pub model: usize,
    /// Weight of the edit: 0 changes nothing, 1 applies it fully.
    pub weight: f64,
}

/// Everything that defines one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct FrameSpec {
    /// The models mixed.
    pub mix: Mix,
    /// An optional edit composed on top.
    pub edit: Option<Edit>,
}

impl FrameSpec {
    /// Global two-model interpolation at `t`.
    pub fn pair(source: usize, target: usize, t: f64) -> Self {
        Self {
            mix: Mix::Pair {
                source,
                target,
                h: Transition::Uniform(t),
            },
            edit: None,
        }
    }
}

/// Vertices per block when a panel's solution is unpacked into its frames' positions (48 KiB of
/// lanes, well inside the L2 cache).
const UNPACK_BLOCK: usize = 256;

/// Solved frames: per frame its positions, expected normals (none unless asked for) and
/// statistics.
type Solved = (Vec<Vec<DVec3>>, Vec<Vec<DVec3>>, Vec<SolveStats>);

/// One computed frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Vertex positions, in the models' vertex order.
    pub positions: Vec<DVec3>,
    /// The vertex-wise linear blend of the same spec (the linear method's result, and what the
    /// translation rule and anchors follow).
    pub linear: Vec<DVec3>,
    /// What the solve achieved (zero for the linear method).
    pub stats: SolveStats,
    /// The normals the frame's target gradient field asks for, one per face: the direction of
    /// `G_T t1 × G_T t2` for a tangent basis of the domain face with `t1 × t2 = n_T` (not of
    /// unit length; zero on inactive domain faces and where `G_T` collapses the face plane).
    /// Only from [`Interpolator::frames_with_normals`], and never for the linear method.
    pub normals: Option<Vec<DVec3>>,
}

/// Why an interpolator could not be built or a frame computed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MorphError {
    /// Fewer than one model.
    #[error("no models given")]
    NoModels,
    /// A model does not share the first model's connectivity.
    #[error("model '{model}' does not correspond to '{reference}': {mismatch}")]
    Mismatch {
        /// The offending model.
        model: String,
        /// The first model.
        reference: String,
        /// What differs.
        mismatch: Mismatch,
    },
    /// An index names no model.
    #[error("{what} {index} names no model (there are {count})")]
    NoSuchModel {
        /// Which role the index had ("domain", "source", …).
        what: &'static str,
        /// The index given.
        index: usize,
        /// Number of models.
        count: usize,
    },
    /// Per-vertex values or weights of the wrong length.
    #[error("{what}: expected {expected} values, got {got}")]
    WrongLength {
        /// What was given.
        what: &'static str,
        /// Expected count.
        expected: usize,
        /// Given count.
        got: usize,
    },
    /// A value of a frame spec is not finite.
    #[error("{what} is not finite")]
    NonFiniteInput {
        /// What was given.
        what: &'static str,
    },
    /// The solver failed.
    #[error(transparent)]
    Solve(#[from] SolveError),
    /// The result has a non-finite coordinate (an extreme stretch).
    #[error("the solve produced a non-finite position at vertex {vertex}")]
    NonFiniteResult {
        /// First offending vertex.
        vertex: usize,
    },
}

/// How many indices a warning lists before it only counts.
const LISTED: usize = 10;

/// Poisson Shape Interpolation of corresponding models, in precompute/solve shape.
///
/// [`Interpolator::new`] checks that the models correspond, computes the domain's geometry and
/// factors its Laplacian once. [`Interpolator::frame`] and [`Interpolator::frames`] then compute
/// in-between shapes cheaply; they take `&self` and the interpolator is `Send + Sync`, so frames
/// can be computed from many threads at once. Per-model Jacobians and per-pair transforms are
/// computed on first use (once, whichever thread asks first) or up front by
/// [`Interpolator::prepare`].
///
/// Every mode reduces to one target gradient per face, `G_T`, which is solved for with the
/// translation rule of [`Translation`]. Vertices on no active face of the domain keep their
/// linearly blended position.
#[derive(Debug)]
pub struct Interpolator {
    models: Vec<Model>,
    options: MorphOptions,
    geometry: Arc<FaceGeometry>,
    solver: Option<Arc<PoissonSolver>>,
    /// The translation rule of `solver` (empty without one).
    barycenters: Barycenters,
    corners: Vec<OnceLock<Vec<[DVec3; 3]>>>,
    transforms: Vec<OnceLock<FaceTransforms>>,
    /// Per pair, what the expected normals need of each face whatever `h` is (computed on first
    /// use, see [`PairLane::normal_terms`]).
    normal_terms: Vec<OnceLock<Vec<[DVec3; 3]>>>,
    /// Per pair, the [`PairFace`] records of the panel assembly (computed on first use).
    pair_faces: Vec<OnceLock<Vec<PairFace>>>,
    /// The models' face graph, for consistent rotation branches (built on first use).
    face_graph: OnceLock<Adjacency>,
    warnings: Vec<String>,
    /// The right-hand-side buffers of earlier calls, for reuse.
    scratch: ScratchPool,
}

impl Interpolator {
    /// Builds the interpolator: checks correspondence, computes the domain geometry and (for
    /// the Poisson method) factors the Laplacian.
    pub fn new(models: Vec<Model>, options: &MorphOptions) -> Result<Self, MorphError> {
        Self::build(models, options, None)
    }

    /// An interpolator for new `models` and `options` that reuses from `self` what did not
    /// change: the domain's geometry and factorization when the domain model's positions and
    /// the options are the same, and the divergence terms and per-face transforms of models
    /// and pairs whose positions are the same (pairs only with shortest branches, since
    /// consistent branches also depend on the neighbouring pairs of a sequence). Watch mode
    /// uses it so that an edit of one key redoes only that key's work.
    pub fn rebuild(&self, models: Vec<Model>, options: &MorphOptions) -> Result<Self, MorphError> {
        Self::build(models, options, Some(self))
    }

    fn build(
        models: Vec<Model>,
        options: &MorphOptions,
        old: Option<&Interpolator>,
    ) -> Result<Self, MorphError> {
        let first = models.first().ok_or(MorphError::NoModels)?;
        for m in &models[1..] {
            check_correspondence(&first.mesh, &m.mesh).map_err(|mismatch| {
                MorphError::Mismatch {
                    model: m.name.clone(),
                    reference: first.name.clone(),
                    mismatch,
                }
            })?;
        }
        let domain = models.get(options.domain).ok_or(MorphError::NoSuchModel {
            what: "domain",
            index: options.domain,
            count: models.len(),
        })?;
        // Model k of the new set is unchanged when the old set had the same positions there.
        let same = |k: usize| {
            old.is_some_and(|o| {
                o.models.len() == models.len()
                    && o.models[k].mesh.faces() == models[k].mesh.faces()
                    && o.models[k].mesh.positions() == models[k].mesh.positions()
            })
        };
        let reuse_domain = old.filter(|o| o.options == *options && same(options.domain));
        let (geometry, solver) = match reuse_domain {
            Some(o) => (o.geometry.clone(), o.solver.clone()),
            None => {
                let geometry = Arc::new(FaceGeometry::new(&domain.mesh));
                let solver = match options.method {
                    Method::Linear => None,
                    Method::Poisson => {
                        let anchors: &[u32] = match &options.translation {
                            Translation::Barycenter => &[],
                            Translation::Anchor(a) => a,
                        };
                        Some(Arc::new(PoissonSolver::new(
                            &domain.mesh,
                            &geometry,
                            anchors,
                            options.solver,
                        )?))
                    }
                };
                (geometry, solver)
            }
        };
        let mut warnings = Vec::new();
        if !geometry.inactive_faces().is_empty() {
            warnings.push(format!(
                "{} degenerate faces of the domain mesh '{}' are left out of the energy: {}",
                geometry.inactive_faces().len(),
                domain.name,
                list(geometry.inactive_faces())
            ));
        }
        if let Some(s) = &solver {
            let unused: Vec<u32> = (0..domain.mesh.vertex_count())
                .filter(|&v| !s.is_used(v))
                .map(|v| v as u32)
                .collect();
            if !unused.is_empty() {
                warnings.push(format!(
                    "{} vertices are on no usable face and keep their linearly blended position: {}",
                    unused.len(),
                    list(&unused)
                ));
            }
        }
        let k = models.len();
        // Divergence terms depend on the domain's metric: they carry over with it.
        let corners: Vec<OnceLock<Vec<[DVec3; 3]>>> = (0..k)
            .map(|m| match reuse_domain {
                Some(o) if same(m) => o.corners[m]
                    .get()
                    .cloned()
                    .map_or_else(OnceLock::new, OnceLock::from),
                _ => OnceLock::new(),
            })
            .collect();
        // Transforms depend on their two models only (and on the branch options).
        let transforms: Vec<OnceLock<FaceTransforms>> = (0..k * k)
            .map(|i| {
                let (a, b) = (i / k, i % k);
                match old {
                    Some(o)
                        if o.options == *options
                            && options.rotation == RotationBranch::Shortest
                            && same(a)
                            && same(b) =>
                    {
                        o.transforms[i]
                            .get()
                            .cloned()
                            .map_or_else(OnceLock::new, OnceLock::from)
                    }
                    _ => OnceLock::new(),
                }
            })
            .collect();
        Ok(Self {
            barycenters: solver
                .as_deref()
                .map_or_else(Barycenters::default, Barycenters::new),
            corners,
            normal_terms: (0..k * k).map(|_| OnceLock::new()).collect(),
            pair_faces: (0..k * k).map(|_| OnceLock::new()).collect(),
            face_graph: OnceLock::new(),
            transforms,
            options: options.clone(),
            models,
            geometry,
            solver,
            warnings,
            scratch: ScratchPool::default(),
        })
    }

    /// The models, in the order given.
    pub fn models(&self) -> &[Model] {
        &self.models
    }

    /// The method the interpolator was built for.
    pub fn method(&self) -> Method {
        if self.solver.is_some() {
            Method::Poisson
        } else {
            Method::Linear
        }
    }

    /// The factored solver (`None` for the linear method).
    pub fn solver(&self) -> Option<&PoissonSolver> {
        self.solver.as_deref()
    }

    /// The domain's per-face geometry (shared: clone the `Arc` to keep it).
    pub fn geometry(&self) -> &Arc<FaceGeometry> {
        &self.geometry
    }

    /// Warnings found so far: degenerate domain faces, vertices left out of the solve, and
    /// (after [`Interpolator::prepare`]) faces without a transform.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Computes the transforms of the given `(source, target)` model pairs (with their
    /// [`PairFace`] records for the Poisson method) and the divergence terms of every model now
    /// rather than on first use, and returns warnings about faces that have no
    /// transform (degenerate in the source) and are blended linearly.
    pub fn prepare(&self, pairs: &[(usize, usize)]) -> Result<Vec<String>, MorphError> {
        let mut warnings = Vec::new();
        for k in 0..self.models.len() {
            self.corner_field(k);
        }
        let mut previous: Option<(usize, &FaceTransforms)> = None;
        for &(s, t) in pairs {
            self.check_model("source", s)?;
            self.check_model("target", t)?;
            // A pair that continues the one before (a key sequence a → b → c) takes its
            // branches in time from it.
            let before = previous
                .filter(|(end, _)| *end == s)
                .map(|(_, p)| p.rotations());
            let tr = self.pair_after(s, t, before);
            previous = Some((t, tr));
            if self.solver.is_some() {
                self.pair_faces(s, t);
            }
            if !tr.singular_faces().is_empty() {
                warnings.push(format!(
                    "{} faces are degenerate in '{}' and are blended linearly towards '{}': {}",
                    tr.singular_faces().len(),
                    self.models[s].name,
                    self.models[t].name,
                    list(tr.singular_faces())
                ));
            }
        }
        Ok(warnings)
    }

    /// The per-face transforms from model `s` to model `t` (computed on first use), with the
    /// rotation branches of [`MorphOptions::rotation`].
    ///
    /// # Panics
    /// If `s` or `t` is not a model index.
    pub fn pair(&self, s: usize, t: usize) -> &FaceTransforms {
        self.pair_after(s, t, None)
    }

    /// [`Interpolator::pair`], with the rotation field of the pair before it in a key sequence
    /// (used only when this pair is computed now, with consistent branches).
    fn pair_after(&self, s: usize, t: usize, before: Option<&[DVec3]>) -> &FaceTransforms {
        let k = self.models.len();
        self.transforms[s * k + t].get_or_init(|| {
            if s == t {
                return FaceTransforms::identity(self.models[s].mesh.face_count());
            }
            let shortest = FaceTransforms::between(&self.models[s].mesh, &self.models[t].mesh);
            let graph = || {
                self.face_graph
                    .get_or_init(|| Adjacency::of_faces(self.models[0].mesh.faces()))
            };
            let mut pair = self.options.rotation.choose(graph, shortest, before);
            if !self.options.turns.is_empty() {
                let mut rotations = pair.rotations().to_vec();
                for (set, turns) in &self.options.turns {
                    crate::branches::add_turns(&mut rotations, set, *turns);
                }
                pair.set_rotations(rotations);
            }
            pair
        })
    }

    /// The divergence terms of model `k`: per face `T` and corner `c`, `A_T J_T(V_k) ∇φ_c`
    /// (computed on first use). A field `G_T = M_T J_T(V_k)` then has the divergence
    /// `b_i = Σ_{T ∋ i} M_T · (A_T J_T(V_k) ∇φ_i)`, without forming `G`.
    fn corner_field(&self, k: usize) -> &[[DVec3; 3]] {
        self.corners[k].get_or_init(|| {
            let m = &self.models[k].mesh;
            let g = &self.geometry;
            m.faces()
                .iter()
                .enumerate()
                .map(|(f, &tri)| {
                    let j = g.jacobian(f, tri, m.positions()) * g.areas()[f];
                    g.gradients()[f].map(|grad| j * grad)
                })
                .collect()
        })
    }

    /// Computes one frame.
    pub fn frame(&self, spec: &FrameSpec) -> Result<Frame, MorphError> {
        let mut frames = self.frames(std::slice::from_ref(spec))?;
        Ok(frames.remove(0))
    }

    /// Computes several frames. With Cholesky, frames are assembled and solved side by side,
    /// [`FRAMES_PER_PANEL`](psi_ops::FRAMES_PER_PANEL) at a time, and each frame's result is the
    /// same bits however the frames are grouped; with conjugate gradient each frame is
    /// warm-started from the previous one in the slice (so CG's result depends on the grouping).
    /// Memory stays that of a few frames however many are asked for at once.
    pub fn frames(&self, specs: &[FrameSpec]) -> Result<Vec<Frame>, MorphError> {
        self.compute(specs, false)
    }

    /// [`Interpolator::frames`], also giving each frame the normals its target field asks for
    /// in [`Frame::normals`] (for metrics that compare the result with what was asked for).
    pub fn frames_with_normals(&self, specs: &[FrameSpec]) -> Result<Vec<Frame>, MorphError> {
        self.compute(specs, true)
    }

    fn compute(&self, specs: &[FrameSpec], keep_normals: bool) -> Result<Vec<Frame>, MorphError> {
        for spec in specs {
            self.validate(spec)?;
        }
        let Some(solver) = &self.solver else {
            return Ok(specs
                .iter()
                .map(|spec| {
                    let linear = self.linear_positions(spec);
                    Frame {
                        positions: linear.clone(),
                        linear,
                        stats: SolveStats::default(),
                        normals: None,
                    }
                })
                .collect());
        };
        let mut frames: Vec<Frame> = Vec::with_capacity(specs.len());
        // Conjugate gradient solves frames one after another, each from the one before.
        let panel = if self.factor_batches() {
            FRAMES_PER_PANEL
        } else {
            1
        };
        for chunk in specs.chunks(panel) {
            let linear: Vec<Vec<DVec3>> = chunk
                .iter()
                .map(|spec| {
                    let mut linear = self.scratch.take();
                    self.linear_into(spec, &mut linear);
                    linear
                })
                .collect();
            // A frame alone is assembled and solved in one vector per vertex, a panel side by
            // side; both give a frame the same bits.
            let (positions, normals, stats) = match linear.as_slice() {
                [linear] => {
                    self.solve_alone(solver, &chunk[0], linear, frames.last(), keep_normals)?
                }
                _ => pulp::Arch::new().dispatch(SideBySide {
                    interpolator: self,
                    solver,
                    specs: chunk,
                    linear: &linear,
                    keep_normals,
                })?,
            };
            let mut normals = normals.into_iter();
            for ((positions, linear), stats) in positions.into_iter().zip(linear).zip(stats) {
                frames.push(Frame {
                    positions,
                    linear,
                    stats,
                    normals: normals.next(),
                });
            }
        }
        Ok(frames)
    }

    /// One frame, assembled and solved in one vector per vertex and translated: its positions,
    /// expected normals (when asked) and statistics. Conjugate gradient starts from the
    /// `previous` frame when there is one.
    fn solve_alone(
        &self,
        solver: &PoissonSolver,
        spec: &FrameSpec,
        linear: &[DVec3],
        previous: Option<&Frame>,
        keep_normals: bool,
    ) -> Result<Solved, MorphError> {
        let n = linear.len();
        let mut b: Vec<DVec3> = self.scratch.take();
        b.resize(n, DVec3::ZERO);
        let normals = self.assemble(std::slice::from_ref(spec), &mut b[..], keep_normals);
        let mut x: Vec<DVec3> = self.scratch.take();
        x.extend_from_slice(linear);
        if let Some(previous) = previous.filter(|_| !self.factor_batches()) {
            solver.warm_start(&previous.positions, &mut x);
        }
        let mut x = [x];
        let stats = solver.solve(std::slice::from_ref(&b), &mut x);
        self.scratch.give(b);
        let [mut positions] = x;
        let stats = stats?;
        let mut sums = self.barycenters.sums();
        self.barycenters.add(&mut sums.linear, linear);
        self.barycenters.add(&mut sums.solved, &positions);
        let shifts = self.barycenters.shifts(&sums, 1);
        for (&g, p) in self.barycenters.group.iter().zip(positions.iter_mut()) {
            let shift = &shifts[g as usize];
            *p += DVec3::new(shift[0][0], shift[1][0], shift[2][0]);
        }
        if let Some(vertex) = positions.iter().position(|p| !p.is_finite()) {
            return Err(MorphError::NonFiniteResult { vertex });
        }
        Ok((vec![positions], normals, stats))
    }

    /// The frames of a panel (two or more, with Cholesky), assembled and solved side by side
    /// and translated: their positions, expected normals (when asked) and statistics. Run
    /// through [`SideBySide`], so that its passes over the vertices are compiled for the CPU's
    /// SIMD level.
    #[inline(always)]
    fn solve_side_by_side(
        &self,
        solver: &PoissonSolver,
        specs: &[FrameSpec],
        linear: &[Vec<DVec3>],
        keep_normals: bool,
    ) -> Result<Solved, MorphError> {
        let n = linear[0].len();
        let frames = specs.len();
        let mut b: Vec<Lanes> = self.scratch.take();
        b.resize(n, [[0.0; FRAMES_PER_PANEL]; 3]);
        let normals = self.assemble(specs, &mut b[..], keep_normals);
        // The solve starts from the linear blends, which the fixed and unused vertices keep.
        let mut sums = self.barycenters.sums();
        let mut x: Vec<Lanes> = self.scratch.take();
        x.extend((0..n).map(|v| {
            let mut lanes = [[0.0; FRAMES_PER_PANEL]; 3];
            for (f, linear) in linear.iter().enumerate() {
                for c in 0..3 {
                    lanes[c][f] = linear[v][c];
                }
            }
            lanes
        }));
        self.barycenters.add_lanes(&mut sums.linear, &x);
        let stats = solver.solve_lanes(&b, &mut x, frames);
        self.scratch.give(b);
        let stats = stats?;
        self.barycenters.add_lanes(&mut sums.solved, &x);
        let shifts = self.barycenters.shifts(&sums, frames);
        let mut positions: Vec<Vec<DVec3>> = (0..frames)
            .map(|_| {
                let mut p = self.scratch.take();
                p.reserve(n);
                p
            })
            .collect();
        // Frame by frame over blocks of vertices, so that a block's lanes are read from the cache
        // by all frames (one frame at a time over all the vertices read the whole panel each).
        let mut finite = true;
        let groups = &self.barycenters.group;
        for (x, groups) in x.chunks(UNPACK_BLOCK).zip(groups.chunks(UNPACK_BLOCK)) {
            for (f, p) in positions.iter_mut().enumerate() {
                p.extend(x.iter().zip(groups).map(|(x, &g)| {
                    let shift = &shifts[g as usize];
                    let position = DVec3::new(
                        x[0][f] + shift[0][f],
                        x[1][f] + shift[1][f],
                        x[2][f] + shift[2][f],
                    );
                    finite &= position.is_finite();
                    position
                }));
            }
        }
        self.scratch.give(x);
        if !finite {
            for p in &positions {
                if let Some(vertex) = p.iter().position(|p| !p.is_finite()) {
                    return Err(MorphError::NonFiniteResult { vertex });
                }
            }
        }
        Ok((positions, normals, stats))
    }

    /// True when several frames go through the factor together (Cholesky), false when they are
    /// solved one after another (conjugate gradient, warm-started).
    fn factor_batches(&self) -> bool {
        self.solver
            .as_ref()
            .is_some_and(|s| s.factor_nonzeros() > 0)
    }

    fn check_model(&self, what: &'static str, index: usize) -> Result<(), MorphError> {
        if index < self.models.len() {
            Ok(())
        } else {
            Err(MorphError::NoSuchModel {
                what,
                index,
                count: self.models.len(),
            })
        }
    }

    fn validate(&self, spec: &FrameSpec) -> Result<(), MorphError> {
        let n = self.models[0].mesh.vertex_count();
        match &spec.mix {
            Mix::Pair { source, target, h } => {
                self.check_model("source", *source)?;
                self.check_model("target", *target)?;
                match h {
                    Transition::Uniform(h) if !h.is_finite() => {
                        return Err(MorphError::NonFiniteInput {
                            what: "transition value",
                        });
                    }
                    Transition::PerVertex(h) if h.len() != n => {
                        return Err(MorphError::WrongLength {
                            what: "transition values",
                            expected: n,
                            got: h.len(),
                        });
                    }
                    Transition::PerVertex(h) if h.iter().any(|v| !v.is_finite()) => {
                        return Err(MorphError::NonFiniteInput {
                            what: "transition value",
                        });
                    }
                    _ => {}
                }
            }
            Mix::Blend { weights } => {
                if weights.len() != self.models.len() {
                    return Err(MorphError::WrongLength {
                        what: "blend weights",
                        expected: self.models.len(),
                        got: weights.len(),
                    });
                }
                if weights.iter().any(|w| !w.is_finite()) {
                    return Err(MorphError::NonFiniteInput {
                        what: "blend weight",
                    });
                }
            }
        }
        if let Some(edit) = &spec.edit {
            self.check_model("edited model", edit.model)?;
            if !edit.weight.is_finite() {
                return Err(MorphError::NonFiniteInput {
                    what: "edit weight",
                });
            }
        }
        Ok(())
    }

    /// The vertex-wise linear blend of a spec: the linear method's result, and the positions the
    /// translation rule and the anchors refer to.
    pub fn linear_positions(&self, spec: &FrameSpec) -> Vec<DVec3> {
        let mut out = Vec::new();
        self.linear_into(spec, &mut out);
        out
    }

    /// [`Interpolator::linear_positions`] into `out` (replacing what it holds).
    fn linear_into(&self, spec: &FrameSpec, out: &mut Vec<DVec3>) {
        let pos = |k: usize| self.models[k].mesh.positions();
        out.clear();
        match &spec.mix {
            Mix::Pair { source, target, h } => out.extend(
                pos(*source)
                    .iter()
                    .zip(pos(*target))
                    .enumerate()
                    .map(|(v, (a, b))| a.lerp(*b, h.vertex(v))),
            ),
            Mix::Blend { weights } => {
                out.resize(pos(0).len(), DVec3::ZERO);
                for (k, &w) in weights.iter().enumerate() {
                    if w != 0.0 {
                        for (a, p) in out.iter_mut().zip(pos(k)) {
                            *a += w * *p;
                        }
                    }
                }
            }
        }
        if let Some(edit) = &spec.edit {
            for ((o, e), r) in out.iter_mut().zip(pos(edit.model)).zip(pos(0)) {
                *o += edit.weight * (*e - *r);
            }
        }
    }

    /// Gives a frame's buffers back for reuse by later calls of this interpolator, from any
    /// thread. Optional: a caller that computes many frames and is done with each (as the
    /// pipeline is once a frame is exported) saves the page faults of freshly allocated
    /// buffers, about a tenth of a frame's time at 25k vertices.
    pub fn recycle(&self, frame: Frame) {
        self.scratch.give(frame.positions);
        self.scratch.give(frame.linear);
        if let Some(normals) = frame.normals {
            self.scratch.give(normals);
        }
    }

    /// Adds the right-hand sides of a panel of specs (the divergences of their target fields)
    /// to `b`, spec `l` in lane `l`, and returns their expected normals when asked (one vector
    /// per spec, else none). Two-model morphs go through [`PairPanel`] together, one lane each;
    /// any other spec is assembled on its own from [`Interpolator::field_terms`].
    fn assemble<B: Sums + ?Sized>(
        &self,
        specs: &[FrameSpec],
        b: &mut B,
        keep_normals: bool,
    ) -> Vec<Vec<DVec3>> {
        let faces = self.models[0].mesh.faces();
        let mut normals: Vec<Vec<DVec3>> = Vec::new();
        if keep_normals {
            normals.extend(specs.iter().map(|_| {
                let mut normals = self.scratch.take();
                normals.resize(faces.len(), DVec3::ZERO);
                normals
            }));
        }
        let lanes: [Option<PairLane<'_>>; FRAMES_PER_PANEL] = std::array::from_fn(|l| {
            specs
                .get(l)
                .and_then(|spec| self.pair_lane(spec, keep_normals))
        });
        if lanes.iter().any(Option::is_some) {
            PairPanel {
                geometry: &self.geometry,
                faces,
                lanes,
                b,
                normals: keep_normals.then_some(&mut normals[..]),
            }
            .dispatch();
        }
        for (l, spec) in specs.iter().enumerate() {
            if lanes[l].is_none() {
                self.assemble_lane(spec, l, b, normals.get_mut(l));
            }
        }
        normals
    }

    /// The terms of [`PairLane::normal_terms`] of pair `s → t` (computed on first use).
    fn normal_terms(&self, s: usize, t: usize) -> &[[DVec3; 3]] {
        let k = self.models.len();
        self.normal_terms[s * k + t].get_or_init(|| {
            let source = &self.models[s].mesh;
            let pair = self.pair(s, t);
            (0..source.face_count())
                .map(|f| crate::assembly::normal_terms(source.face_cross(f), pair.stretches()[f]))
                .collect()
        })
    }

    /// The [`PairFace`] records of pair `s → t` (computed on first use).
    fn pair_faces(&self, s: usize, t: usize) -> &[PairFace] {
        let k = self.models.len();
        self.pair_faces[s * k + t].get_or_init(|| {
            let pair = self.pair(s, t);
            let terms = self.corner_field(s);
            (0..pair.face_count())
                .map(|f| PairFace::new(pair, f, &terms[f]))
                .collect()
        })
    }

    /// What [`PairPanel`] needs of a spec that is a two-model morph without an edit (the
    /// normal terms only `with_normals`).
    fn pair_lane<'a>(&'a self, spec: &'a FrameSpec, with_normals: bool) -> Option<PairLane<'a>> {
        let Mix::Pair { source, target, h } = &spec.mix else {
            return None;
        };
        if spec.edit.is_some_and(|e| e.weight != 0.0) {
            return None;
        }
        Some(PairLane {
            normal_terms: if with_normals {
                self.normal_terms(*source, *target)
            } else {
                &[]
            },
            transforms: self.pair(*source, *target),
            faces: self.pair_faces(*source, *target),
            source_terms: self.corner_field(*source),
            target_terms: self.corner_field(*target),
            h,
            source: &self.models[*source].mesh,
            target: &self.models[*target].mesh,
        })
    }

    /// Adds the right-hand side of any spec to lane `l` of `b`, term by term, and writes its
    /// expected normals when asked.
    fn assemble_lane<B: Sums + ?Sized>(
        &self,
        spec: &FrameSpec,
        l: usize,
        b: &mut B,
        normals: Option<&mut Vec<DVec3>>,
    ) {
        let faces = self.models[0].mesh.faces();
        let corners: Vec<&[[DVec3; 3]]> = (0..self.models.len())
            .map(|k| self.corner_field(k))
            .collect();
        let mut field = normals.is_some().then(|| vec![DMat3::ZERO; faces.len()]);
        self.field_terms(spec, |f, m, k| {
            let tri = faces[f];
            for (c, term) in corners[k][f].iter().enumerate() {
                b.add_lane(tri[c] as usize, l, m * *term);
            }
            if let Some(field) = &mut field {
                let model = self.models[k].mesh.positions();
                field[f] += m * self.geometry.jacobian(f, tri, model);
            }
        });
        if let (Some(normals), Some(field)) = (normals, field) {
            for ((normal, g), &n) in normals.iter_mut().zip(&field).zip(self.geometry.normals()) {
                *normal = cofactor_times(*g, n);
            }
        }
    }

    /// The target field of a spec, face by face, as terms: `sink(f, M, k)` adds `M · J_f(V_k)`
    /// to face `f`'s target gradient `G_f`. A face with a transform gives one term; a face
    /// without one (degenerate in a source model) is blended linearly, one term per model.
    fn field_terms(&self, spec: &FrameSpec, mut sink: impl FnMut(usize, DMat3, usize)) {
        let faces = self.models[0].mesh.faces();
        let scaled = |w: f64| DMat3::from_diagonal(DVec3::splat(w));
        let edit = spec
            .edit
            .filter(|e| e.weight != 0.0)
            .map(|e| (self.pair(0, e.model), e.model, e.weight));
        // The linear terms of an edit: + w (J_e − J_r).
        let linear_edit = |f: usize, sink: &mut dyn FnMut(usize, DMat3, usize)| {
            if let Some((_, e, w)) = edit {
                sink(f, scaled(w), e);
                sink(f, scaled(-w), 0);
            }
        };
        match &spec.mix {
            Mix::Pair { source, target, h } => {
                let (s, t) = (*source, *target);
                let tr = self.pair(s, t);
                // With an edit the morph's transform acts after the edit, in the reference's
                // frame: G = H_h(s→t) · H(r→s) · D_w · J(V_r).
                let to_source = edit.map(|_| self.pair(0, s));
                for f in 0..faces.len() {
                    let hf = h.face(faces[f]);
                    let singular = tr.is_singular(f)
                        || to_source.is_some_and(|p| p.is_singular(f))
                        || edit.is_some_and(|(d, _, _)| d.is_singular(f));
                    if singular {
                        sink(f, scaled(1.0 - hf), s);
                        sink(f, scaled(hf), t);
                        linear_edit(f, &mut sink);
                        continue;
                    }
                    match (edit, to_source) {
                        (Some((d, _, w)), Some(p)) => {
                            sink(f, tr.at(f, hf) * p.full(f) * d.at(f, w), 0);
                        }
                        _ => sink(f, tr.at(f, hf), s),
                    }
                }
            }
            Mix::Blend { weights } => {
                let active: Vec<(usize, f64)> = weights
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(_, w)| *w != 0.0)
                    .collect();
                let pairs: Vec<(&FaceTransforms, f64)> =
                    active.iter().map(|&(k, w)| (self.pair(0, k), w)).collect();
                for f in 0..faces.len() {
                    let singular = pairs.iter().any(|(p, _)| p.is_singular(f))
                        || edit.is_some_and(|(d, _, _)| d.is_singular(f));
                    if singular {
                        for &(k, w) in &active {
                            sink(f, scaled(w), k);
                        }
                        linear_edit(f, &mut sink);
                        continue;
                    }
                    let mut omega = DVec3::ZERO;
                    let mut stretch = DMat3::ZERO;
                    for &(p, w) in &pairs {
                        omega += w * p.rotations()[f];
                        stretch += p.stretches()[f] * w;
                    }
                    let blended = crate::rotation::exp_rotation(omega) * stretch;
                    match edit {
                        Some((d, _, w)) => sink(f, blended * d.at(f, w), 0),
                        None => sink(f, blended, 0),
                    }
                }
            }
        }
    }
}

/// [`Interpolator::solve_side_by_side`] as a [`pulp::WithSimd`]: pulp calls it from a function
/// compiled for the CPU's SIMD level, into which it and its passes over the vertices (packing the
/// linear blends side by side, the barycenter sums, unpacking the frames) are inlined (compiled
/// for the baseline, packing and unpacking took about a tenth longer at 25k vertices).
struct SideBySide<'a> {
    interpolator: &'a Interpolator,
    solver: &'a PoissonSolver,
    specs: &'a [FrameSpec],
    linear: &'a [Vec<DVec3>],
    keep_normals: bool,
}

impl pulp::WithSimd for SideBySide<'_> {
    type Output = Result<Solved, MorphError>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
        let Self {
            interpolator,
            solver,
            specs,
            linear,
            keep_normals,
        } = self;
        interpolator.solve_side_by_side(solver, specs, linear, keep_normals)
    }
}

/// The barycenter rule, set up once per solver: each component without an anchor is shifted so
/// that the mean of its used vertices is that of the linear blend. The shift of every vertex of
/// a component is the difference of two sums over the component in vertex order, the linear
/// blend's and the solution's, divided once by the count; a frame alone and a frame side by side
/// with others get the same bits.
#[derive(Debug, Default)]
struct Barycenters {
    /// Per vertex, the component whose shift it takes: its own when it is used and its
    /// component has no anchor, else `sizes.len()` (a group whose shift stays zero).
    group: Vec<u32>,
    /// Per component, the number of its used vertices.
    sizes: Vec<usize>,
}

/// The two sums of every group, one lane per frame (lane 0 for a frame alone).
struct GroupSums {
    linear: Vec<Lanes>,
    solved: Vec<Lanes>,
}

impl Barycenters {
    fn new(solver: &PoissonSolver) -> Self {
        let comps = solver.components();
        let k = comps.count();
        let mut sizes = vec![0; k];
        let group = comps
            .labels()
            .iter()
            .enumerate()
            .map(|(v, &c)| {
                if solver.is_used(v) {
                    sizes[c as usize] += 1;
                }
                if solver.is_used(v) && !solver.is_anchored(c as usize) {
                    c
                } else {
                    k as u32
                }
            })
            .collect();
        Self { group, sizes }
    }

    /// Zero sums.
    fn sums(&self) -> GroupSums {
        let zero = vec![[[0.0; FRAMES_PER_PANEL]; 3]; self.sizes.len() + 1];
        GroupSums {
            linear: zero.clone(),
            solved: zero,
        }
    }

    /// Adds every vertex's value to its group's sums, in lane 0.
    fn add(&self, sums: &mut [Lanes], values: &[DVec3]) {
        for (&g, value) in self.group.iter().zip(values) {
            let sum = &mut sums[g as usize];
            for c in 0..3 {
                sum[c][0] += value[c];
            }
        }
    }

    /// Adds every vertex's values to its group's sums, lane by lane.
    #[inline(always)]
    fn add_lanes(&self, sums: &mut [Lanes], values: &[Lanes]) {
        for (&g, value) in self.group.iter().zip(values) {
            let sum = &mut sums[g as usize];
            for c in 0..3 {
                for f in 0..FRAMES_PER_PANEL {
                    sum[c][f] += value[c][f];
                }
            }
        }
    }

    /// Each group's shift in the first `frames` lanes: `(Σ linear − Σ solved) / count`, zero for
    /// the group that is not shifted.
    fn shifts(&self, sums: &GroupSums, frames: usize) -> Vec<Lanes> {
        let mut shifts = vec![[[0.0; FRAMES_PER_PANEL]; 3]; self.sizes.len() + 1];
        for (c, &size) in self.sizes.iter().enumerate().filter(|(_, s)| **s > 0) {
            for k in 0..3 {
                for f in 0..frames {
                    shifts[c][k][f] = (sums.linear[c][k][f] - sums.solved[c][k][f]) / size as f64;
                }
            }
        }
        shifts
    }
}

fn list(items: &[u32]) -> String {
    let shown: Vec<String> = items.iter().take(LISTED).map(u32::to_string).collect();
    match items.len().saturating_sub(LISTED) {
        0 => shown.join(", "),
        more => format!("{} and {more} more", shown.join(", ")),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use psi_mesh::shapes;

    fn model(name: &str, mesh: TriMesh) -> Model {
        Model {
            name: name.into(),
            mesh,
        }
    }

    #[test]
    fn the_panel_assembly_has_the_same_bits_with_every_simd_level() {
        use crate::simd8::{Level, run_at};
        let bar = shapes::bar(10, 20, 0.3, 3.0, true);
        let bent = shapes::bend_bar(&bar, 3.0, 2.0);
        let twisted = shapes::twist_bar(&bar, 3.0, 1.5);
        let interp = Interpolator::new(
            vec![model("a", bar), model("b", bent), model("c", twisted)],
            &MorphOptions::default(),
        )
        .unwrap();
        let n = interp.models[0].mesh.vertex_count();
        let m = interp.models[0].mesh.face_count();
        let ramp = Transition::PerVertex((0..n).map(|v| v as f64 / n as f64).collect());
        let mixed = [
            FrameSpec::pair(0, 1, 0.3),
            FrameSpec::pair(1, 2, 0.7),
            FrameSpec {
                mix: Mix::Pair {
                    source: 0,
                    target: 2,
                    h: ramp,
                },
                edit: None,
            },
        ];
        let shared: Vec<FrameSpec> = (0..FRAMES_PER_PANEL)
            .map(|i| FrameSpec::pair(2, 1, 0.15 * i as f64))
            .collect();
        for specs in [&mixed[..], &shared[..]] {
            let run = |level: Level| {
                let mut b = vec![[[0.0; FRAMES_PER_PANEL]; 3]; n];
                let mut normals = vec![vec![DVec3::ZERO; m]; specs.len()];
                let panel = PairPanel {
                    geometry: &interp.geometry,
                    faces: interp.models[0].mesh.faces(),
                    lanes: std::array::from_fn(|l| {
                        specs.get(l).and_then(|s| interp.pair_lane(s, true))
                    }),
                    b: &mut b[..],
                    normals: Some(&mut normals),
                };
                if !run_at(panel, level) {
                    return None;
                }
                let bits = |v: f64| v.to_bits();
                let b: Vec<_> = b.iter().map(|l| l.map(|c| c.map(bits))).collect();
                let normals: Vec<Vec<_>> = normals
                    .iter()
                    .map(|n| n.iter().map(|v| v.to_array().map(bits)).collect())
                    .collect();
                Some((b, normals))
            };
            let portable = run(Level::Portable);
            for level in [Level::Avx2, Level::Avx512] {
                if let Some(result) = run(level) {
                    assert!(result == *portable.as_ref().unwrap(), "{level:?}");
                }
            }
        }
    }

    #[test]
    fn rebuild_reuses_what_did_not_change_and_matches_a_fresh_build() {
        let bar = shapes::bar(10, 20, 0.3, 3.0, true);
        let bent = shapes::bend_bar(&bar, 3.0, 2.0);
        let twisted = shapes::twist_bar(&bar, 3.0, 1.5);
        let options = MorphOptions::default();
        let old = Interpolator::new(
            vec![model("a", bar.clone()), model("b", bent.clone())],
            &options,
        )
        .unwrap();
        old.prepare(&[(0, 1)]).unwrap();
        let models = vec![model("a", bar.clone()), model("b", twisted.clone())];
        let rebuilt = old.rebuild(models.clone(), &options).unwrap();
        let fresh = Interpolator::new(models, &options).unwrap();
        // The domain (model 0) did not change: same factorization, same terms of model 0.
        assert!(Arc::ptr_eq(
            old.solver.as_ref().unwrap(),
            rebuilt.solver.as_ref().unwrap()
        ));
        assert!(rebuilt.corners[0].get().is_some() && rebuilt.corners[1].get().is_none());
        assert!(rebuilt.transforms[1].get().is_none());
        let spec = [FrameSpec::pair(0, 1, 0.4)];
        let (a, b) = (rebuilt.frames(&spec).unwrap(), fresh.frames(&spec).unwrap());
        assert_eq!(a[0].positions, b[0].positions);
        // A new domain is factored anew.
        let moved = old
            .rebuild(
                vec![model("a", twisted), model("b", bent)],
                &MorphOptions::default(),
            )
            .unwrap();
        assert!(!Arc::ptr_eq(
            old.solver.as_ref().unwrap(),
            moved.solver.as_ref().unwrap()
        ));
    }
}
