//! The interpolator: models in, in-between shapes out.

use std::sync::{Arc, OnceLock};

use glam::DVec3;
use psi_mesh::{TriMesh, check_correspondence};
use psi_ops::{FRAMES_PER_PANEL, FaceGeometry, PoissonSolver, ScratchPool, SolveStats, SolverKind};

use crate::branches::RotationBranch;
use crate::field::Fields;
use crate::pairs::{Carry, PairTable};
use crate::panel::{Inspect, Panel, PanelView};
use crate::translation::{Barycenters, Translation};
use crate::{FRAMES_PER_GROUP, FaceTransforms, FrameSpec, MorphError};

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

/// One input model: a name for messages and a mesh (whose arrays are shared, see
/// [`TriMesh`]: handing a loaded mesh to the interpolator does not copy it).
#[derive(Debug, Clone)]
pub struct Model {
    /// Name used in messages (a config key or a file name).
    pub name: String,
    /// The mesh; all models share their faces.
    pub mesh: TriMesh,
}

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
    /// unit length; zero on inactive domain faces and where `G_T` collapses the face plane),
    /// to `f32` precision (each coordinate an `f32`, [`psi_ops::DirectionLanes`]). Only from
    /// [`Interpolator::frames_with_normals`], and never for the linear method
    /// ([`Interpolator::frames_inspected`] shows them side by side instead).
    pub normals: Option<Vec<DVec3>>,
}

/// How many indices a warning lists before it only counts.
const LISTED: usize = 10;

/// Poisson Shape Interpolation of corresponding models, in precompute/solve shape.
///
/// [`Interpolator::new`] checks that the models correspond (the one place psi checks it for an
/// interpolation), computes the domain's geometry and factors its Laplacian once.
/// [`Interpolator::frame`] and [`Interpolator::frames`] then compute in-between shapes cheaply;
/// they take `&self` and the interpolator is `Send + Sync`, so frames can be computed from many
/// threads at once. Per-model divergence terms and per-pair transforms are computed on first
/// use (once, whichever thread asks first) or up front by [`Interpolator::prepare`].
///
/// Every mode reduces to one target gradient per face, `G_T`, which is solved for with the
/// translation rule of [`Translation`]. Vertices on no active face of the domain keep their
/// linearly blended position. A frame's result depends on its spec only: it is the same bits
/// computed alone or with any other frames, with either solver.
#[derive(Debug)]
pub struct Interpolator {
    pub(crate) fields: Fields,
    options: MorphOptions,
    solver: Option<Arc<PoissonSolver>>,
    /// The translation rule of `solver` (empty without one).
    barycenters: Barycenters,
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
    /// the options of the system (domain, method, translation, solver) are the same, the symbolic factorization when the domain moved but its
    /// system kept its pattern ([`PoissonSolver::refactor`]), the divergence terms of models
    /// whose positions are the same on an unchanged domain, and the per-face transforms of pairs
    /// whose two models are the same (only with shortest branches, since consistent branches
    /// also depend on the neighbouring pairs of a sequence). Watch mode uses it so that an edit
    /// of one key redoes only that key's work. The result is the interpolator
    /// [`Interpolator::new`] builds, bit for bit.
    pub fn rebuild(&self, models: Vec<Model>, options: &MorphOptions) -> Result<Self, MorphError> {
        Self::build(models, options, Some(self))
    }

    fn build(
        models: Vec<Model>,
        options: &MorphOptions,
        old: Option<&Interpolator>,
    ) -> Result<Self, MorphError> {
        let first = models.first().ok_or(MorphError::NoModels)?;
        for (index, m) in models.iter().enumerate().skip(1) {
            check_correspondence(&first.mesh, &m.mesh).map_err(|mismatch| {
                MorphError::Mismatch {
                    index,
                    model: m.name.clone(),
                    reference: first.name.clone(),
                    mismatch,
                }
            })?;
        }
        MorphError::check_model("domain", options.domain, models.len())?;
        let domain = &models[options.domain];
        // Model k of the new set is unchanged when the old set had the same positions there.
        let same = |k: usize| {
            old.is_some_and(|o| {
                let before = &o.fields.models;
                before.len() == models.len()
                    && before[k].mesh.faces() == models[k].mesh.faces()
                    && before[k].mesh.positions() == models[k].mesh.positions()
            })
        };
        // The domain's geometry and solver depend on the domain model and the options that
        // shape the system.
        let reuse_domain = old.filter(|o| {
            let was = &o.options;
            (was.domain, was.method, &was.translation, was.solver)
                == (
                    options.domain,
                    options.method,
                    &options.translation,
                    options.solver,
                )
                && same(options.domain)
        });
        let (geometry, solver) = match reuse_domain {
            Some(o) => (o.fields.geometry.clone(), o.solver.clone()),
            None => {
                let geometry = Arc::new(FaceGeometry::new(&domain.mesh));
                let solver = match options.method {
                    Method::Linear => None,
                    Method::Poisson => {
                        let anchors = options.translation.anchors();
                        // An earlier solver of the same kind lends its symbolic factorization
                        // where the new system has its pattern.
                        let earlier = old
                            .and_then(|o| o.solver.as_deref())
                            .filter(|s| s.kind() == options.solver);
                        Some(Arc::new(match earlier {
                            Some(s) => s.refactor(&domain.mesh, &geometry, anchors)?,
                            None => PoissonSolver::new(
                                &domain.mesh,
                                &geometry,
                                anchors,
                                options.solver,
                            )?,
                        }))
                    }
                };
                (geometry, solver)
            }
        };
        let warnings = domain_warnings(&domain.name, &geometry, solver.as_deref());
        let k = models.len();
        // Divergence terms depend on the domain's metric: they carry over with it.
        let corners: Vec<OnceLock<Vec<[DVec3; 3]>>> = (0..k)
            .map(|m| match reuse_domain {
                Some(o) if same(m) => o.fields.corners[m]
                    .get()
                    .cloned()
                    .map_or_else(OnceLock::new, OnceLock::from),
                _ => OnceLock::new(),
            })
            .collect();
        // Transforms depend on their two models only (and on the branch options), the assembly
        // records also on the domain's metric.
        let pairs = match old {
            Some(o) if o.options == *options && options.rotation == RotationBranch::Shortest => {
                PairTable::carried(&o.fields.pairs, k, |s, t| {
                    match (same(s) && same(t), reuse_domain) {
                        (false, _) => Carry::Nothing,
                        (true, None) => Carry::Models,
                        (true, Some(_)) => Carry::All,
                    }
                })
            }
            _ => PairTable::new(k),
        };
        let branches = (options.rotation, options.turns.clone());
        Ok(Self {
            barycenters: solver
                .as_deref()
                .map_or_else(Barycenters::default, Barycenters::new),
            fields: Fields::new(models, geometry, branches, corners, pairs),
            options: options.clone(),
            solver,
            warnings,
            scratch: ScratchPool::default(),
        })
    }

    /// The models, in the order given.
    pub fn models(&self) -> &[Model] {
        &self.fields.models
    }

    /// The method the interpolator was built for.
    pub fn method(&self) -> Method {
        self.options.method
    }

    /// The factored solver (`None` for the linear method).
    pub fn solver(&self) -> Option<&PoissonSolver> {
        self.solver.as_deref()
    }

    /// The domain's per-face geometry (shared: clone the `Arc` to keep it).
    pub fn geometry(&self) -> &Arc<FaceGeometry> {
        &self.fields.geometry
    }

    /// Warnings about the domain: degenerate faces left out of the energy, and vertices left out
    /// of the solve.
    pub fn warnings(&self) -> &[String] {
        &self.warnings
    }

    /// Computes the transforms of the given `(source, target)` model pairs (with their assembly
    /// records for the Poisson method) and the divergence terms of every model now rather than
    /// on first use, and returns warnings about faces that have no transform (degenerate in the
    /// source) and are blended linearly. [`FrameSpec::pairs`] says which pairs a frame reads.
    ///
    /// Order matters with consistent rotation branches: a pair that continues the one right
    /// before it in the list (`b → c` after `a → b`, a key sequence) takes its branches in time
    /// from it, if it is computed now.
    pub fn prepare(&self, pairs: &[(usize, usize)]) -> Result<Vec<String>, MorphError> {
        let count = self.fields.models.len();
        for &(s, t) in pairs {
            MorphError::check_model("source", s, count)?;
            MorphError::check_model("target", t, count)?;
        }
        for k in 0..count {
            self.fields.corner_terms(k);
        }
        Ok(self.extract(pairs, true))
    }

    /// Computes the transforms from the reference model 0 to each of `targets`, and the
    /// reference's divergence terms, now rather than on first use: all that blend and rig frames
    /// ([`Mix::Blend`](crate::Mix::Blend), [`Mix::Rig`](crate::Mix::Rig)) read, without the
    /// records of two-model frames that [`Interpolator::prepare`] adds, so that a rig of many
    /// targets holds per target only its per-face rotations and stretches. Returns the same
    /// warnings as [`Interpolator::prepare`].
    pub fn prepare_targets(&self, targets: &[usize]) -> Result<Vec<String>, MorphError> {
        let count = self.fields.models.len();
        for &k in targets {
            MorphError::check_model("target", k, count)?;
        }
        self.fields.corner_terms(0);
        let pairs: Vec<(usize, usize)> = targets.iter().map(|&k| (0, k)).collect();
        Ok(self.extract(&pairs, false))
    }

    /// The transforms of `pairs` in order (and their panel records when `records`, for the
    /// Poisson method), with the warnings about their singular faces.
    fn extract(&self, pairs: &[(usize, usize)], records: bool) -> Vec<String> {
        let mut warnings = Vec::new();
        let mut previous: Option<(usize, &FaceTransforms)> = None;
        for &(s, t) in pairs {
            let before = previous
                .filter(|(end, _)| *end == s)
                .map(|(_, p)| p.rotations());
            let tr = self.fields.pair(s, t, before);
            previous = Some((t, tr));
            if records && self.solver.is_some() {
                self.fields.pair_faces(s, t);
            }
            if !tr.singular_faces().is_empty() {
                let models = &self.fields.models;
                warnings.push(format!(
                    "{} faces are degenerate in '{}' and are blended linearly towards '{}': {}",
                    tr.singular_faces().len(),
                    models[s].name,
                    models[t].name,
                    list(tr.singular_faces())
                ));
            }
        }
        warnings
    }

    /// The per-face transforms from model `s` to model `t` (computed on first use), with the
    /// rotation branches of [`MorphOptions::rotation`].
    ///
    /// # Panics
    /// If `s` or `t` is not a model index.
    pub fn pair(&self, s: usize, t: usize) -> &FaceTransforms {
        self.fields.pair(s, t, None)
    }

    /// Computes one frame.
    pub fn frame(&self, spec: &FrameSpec) -> Result<Frame, MorphError> {
        let mut frames = self.frames(std::slice::from_ref(spec))?;
        Ok(frames.remove(0))
    }

    /// Computes several frames. They are assembled and solved side by side,
    /// [`FRAMES_PER_PANEL`] at a time (blends and rig frames assembled [`FRAMES_PER_GROUP`] at a
    /// time), and each frame's result is the same bits however the
    /// frames are grouped (alone, in any panel, in any call), with either solver: conjugate
    /// gradient starts every frame from its own linear blend. Memory stays that of a few frames
    /// however many are asked for at once.
    pub fn frames(&self, specs: &[FrameSpec]) -> Result<Vec<Frame>, MorphError> {
        self.compute(specs, None)
    }

    /// [`Interpolator::frames`], also giving each frame the normals its target field asks for
    /// in [`Frame::normals`] (for metrics that compare the result with what was asked for).
    pub fn frames_with_normals(&self, specs: &[FrameSpec]) -> Result<Vec<Frame>, MorphError> {
        let faces = self.fields.faces().len();
        let mut normals: Vec<Vec<DVec3>> = Vec::with_capacity(specs.len());
        let mut keep = |view: PanelView<'_>| {
            for l in 0..view.specs.len() {
                let mut frame = self.scratch.take();
                frame.reserve(faces);
                frame.extend(
                    view.normals
                        .iter()
                        .map(|n| DVec3::new(n[0][l].into(), n[1][l].into(), n[2][l].into())),
                );
                normals.push(frame);
            }
        };
        let mut frames = self.compute(specs, Some(&mut keep))?;
        for (frame, normals) in frames.iter_mut().zip(normals) {
            frame.normals = Some(normals);
        }
        Ok(frames)
    }

    /// [`Interpolator::frames`], showing `inspect` each panel of frames as it was solved, side
    /// by side ([`PanelView`]: positions, linear blends and expected normals), as well as
    /// unpacked into its frames: a pass over every frame of a panel at once reads each vertex
    /// once for all of them. Every frame is shown once, in order; panels have
    /// [`FRAMES_PER_PANEL`] frames, the last one what is left. The frames are the same bits as
    /// [`Interpolator::frames`] gives. With the linear method there is no solve and `inspect` is
    /// not called.
    pub fn frames_inspected(
        &self,
        specs: &[FrameSpec],
        inspect: &mut dyn FnMut(PanelView<'_>),
    ) -> Result<Vec<Frame>, MorphError> {
        self.compute(specs, Some(inspect))
    }

    fn compute(
        &self,
        specs: &[FrameSpec],
        mut inspect: Option<Inspect<'_>>,
    ) -> Result<Vec<Frame>, MorphError> {
        let (count, n) = (
            self.fields.models.len(),
            self.fields.models[0].mesh.vertex_count(),
        );
        for spec in specs {
            spec.validate(count, n)?;
        }
        let Some(solver) = &self.solver else {
            return Ok(specs
                .iter()
                .map(|spec| {
                    let mut linear = [self.scratch.take()];
                    self.fields
                        .linear_into(std::slice::from_ref(spec), &mut linear);
                    let [linear] = linear;
                    let mut positions = self.scratch.take();
                    positions.extend_from_slice(&linear);
                    Frame {
                        positions,
                        linear,
                        stats: SolveStats::default(),
                        normals: None,
                    }
                })
                .collect());
        };
        let panel = Panel {
            fields: &self.fields,
            solver,
            barycenters: &self.barycenters,
            scratch: &self.scratch,
        };
        let mut frames: Vec<Frame> = Vec::with_capacity(specs.len());
        for (k, group) in specs.chunks(FRAMES_PER_GROUP).enumerate() {
            let chunks: Vec<&[FrameSpec]> = group.chunks(FRAMES_PER_PANEL).collect();
            let linears: Vec<Vec<Vec<DVec3>>> = chunks
                .iter()
                .map(|chunk| {
                    let mut linear: Vec<Vec<DVec3>> =
                        chunk.iter().map(|_| self.scratch.take()).collect();
                    self.fields.linear_into(chunk, &mut linear);
                    linear
                })
                .collect();
            let panels: Vec<(&[FrameSpec], &[Vec<DVec3>])> = chunks
                .iter()
                .zip(&linears)
                .map(|(chunk, linear)| (*chunk, &linear[..]))
                .collect();
            let inspect: Option<Inspect<'_>> = match inspect.as_mut() {
                Some(inspect) => Some(&mut **inspect),
                None => None,
            };
            let solved = panel.solve_panels(&panels, k * FRAMES_PER_GROUP, inspect)?;
            for ((positions, stats), linear) in solved.into_iter().zip(linears) {
                for ((positions, linear), stats) in positions.into_iter().zip(linear).zip(stats) {
                    frames.push(Frame {
                        positions,
                        linear,
                        stats,
                        normals: None,
                    });
                }
            }
        }
        Ok(frames)
    }

    /// The vertex-wise linear blend of a spec: the linear method's result, and the positions the
    /// translation rule and the anchors refer to.
    pub fn linear_positions(&self, spec: &FrameSpec) -> Vec<DVec3> {
        let mut out = [Vec::new()];
        self.fields
            .linear_into(std::slice::from_ref(spec), &mut out);
        let [out] = out;
        out
    }

    /// Gives a frame's buffers back for reuse by later calls of this interpolator, from any
    /// thread. Optional: a caller that computes many frames and is done with each (as the
    /// pipeline is once a frame is exported) saves the page faults of freshly allocated
    /// buffers. Every method takes its frames' buffers from the ones given back, so the pool
    /// holds at most the buffers of the frames that were in flight at once.
    pub fn recycle(&self, frame: Frame) {
        self.scratch.give(frame.positions);
        self.scratch.give(frame.linear);
        if let Some(normals) = frame.normals {
            self.scratch.give(normals);
        }
    }
}

/// The warnings about a domain: its degenerate faces and, with a solver, the vertices on no
/// usable face.
fn domain_warnings(
    name: &str,
    geometry: &FaceGeometry,
    solver: Option<&PoissonSolver>,
) -> Vec<String> {
    let mut warnings = Vec::new();
    if !geometry.inactive_faces().is_empty() {
        warnings.push(format!(
            "{} degenerate faces of the domain mesh '{name}' are left out of the energy: {}",
            geometry.inactive_faces().len(),
            list(geometry.inactive_faces())
        ));
    }
    if let Some(s) = solver {
        let unused: Vec<u32> = (0..s.vertex_count())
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
    warnings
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
    use crate::assembly::PairPanel;
    use crate::{Mix, Transition};
    use psi_mesh::shapes;

    fn model(name: &str, mesh: TriMesh) -> Model {
        Model {
            name: name.into(),
            mesh,
        }
    }

    #[test]
    fn the_panel_assembly_has_the_same_bits_with_every_simd_level() {
        use psi_ops::simd8::{Level, run_at};
        let bar = shapes::bar(10, 20, 0.3, 3.0, true);
        let bent = shapes::bend_bar(&bar, 3.0, 2.0);
        let twisted = shapes::twist_bar(&bar, 3.0, 1.5);
        let interp = Interpolator::new(
            vec![model("a", bar), model("b", bent), model("c", twisted)],
            &MorphOptions::default(),
        )
        .unwrap();
        let fields = &interp.fields;
        let n = fields.models[0].mesh.vertex_count();
        let m = fields.models[0].mesh.face_count();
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
                let mut normals = vec![[[0.0; FRAMES_PER_PANEL]; 3]; m];
                let panel = PairPanel {
                    geometry: &fields.geometry,
                    faces: fields.faces(),
                    lanes: std::array::from_fn(|l| {
                        specs.get(l).and_then(|s| fields.pair_lane(s, true))
                    }),
                    b: &mut b[..],
                    normals: Some(&mut normals[..]),
                };
                if !run_at(panel, level) {
                    return None;
                }
                let bits = |v: f64| v.to_bits();
                let b: Vec<_> = b.iter().map(|l| l.map(|c| c.map(bits))).collect();
                let normals: Vec<_> = normals
                    .iter()
                    .map(|l| l.map(|c| c.map(f32::to_bits)))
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
    fn recycled_frames_are_reused_by_either_method() {
        let bar = shapes::bar(6, 8, 0.3, 3.0, true);
        let bent = shapes::bend_bar(&bar, 3.0, 2.0);
        for method in [Method::Linear, Method::Poisson] {
            let options = MorphOptions {
                method,
                ..MorphOptions::default()
            };
            let interp = Interpolator::new(
                vec![model("a", bar.clone()), model("b", bent.clone())],
                &options,
            )
            .unwrap();
            interp.prepare(&[(0, 1)]).unwrap();
            let mut held = Vec::new();
            for i in 0..12 {
                for frame in interp
                    .frames(&[FrameSpec::pair(0, 1, i as f64 / 11.0)])
                    .unwrap()
                {
                    interp.recycle(frame);
                }
                held.push(interp.scratch.held());
            }
            assert!(held[11] == held[1], "{method:?}: pool held {held:?}");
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
        old.prepare(&[(0, 1), (1, 0)]).unwrap();
        let models = vec![model("a", bar.clone()), model("b", twisted.clone())];
        let rebuilt = old.rebuild(models.clone(), &options).unwrap();
        let fresh = Interpolator::new(models, &options).unwrap();
        // The domain (model 0) did not change: same factorization, same terms of model 0.
        assert!(Arc::ptr_eq(
            old.solver.as_ref().unwrap(),
            rebuilt.solver.as_ref().unwrap()
        ));
        let fields = &rebuilt.fields;
        assert!(fields.corners[0].get().is_some() && fields.corners[1].get().is_none());
        assert!(fields.pairs.get(0, 1).transforms.get().is_none());
        let spec = [FrameSpec::pair(0, 1, 0.4)];
        let (a, b) = (rebuilt.frames(&spec).unwrap(), fresh.frames(&spec).unwrap());
        assert_eq!(a[0].positions, b[0].positions);
        // A moved domain is factored anew, from the symbolic factorization of the old one.
        let models = vec![model("a", twisted), model("b", bent.clone())];
        let moved = old.rebuild(models.clone(), &options).unwrap();
        assert!(!Arc::ptr_eq(
            old.solver.as_ref().unwrap(),
            moved.solver.as_ref().unwrap()
        ));
        let fresh = Interpolator::new(models, &options).unwrap();
        let (a, b) = (moved.frames(&spec).unwrap(), fresh.frames(&spec).unwrap());
        assert_eq!(a[0].positions, b[0].positions);
        // A pair whose models stayed is carried over whole on an unchanged domain.
        let same = old
            .rebuild(
                vec![model("a", bar.clone()), model("b", bent.clone())],
                &options,
            )
            .unwrap();
        let slot = same.fields.pairs.get(1, 0);
        assert!(slot.transforms.get().is_some() && slot.faces.get().is_some());
    }
}
