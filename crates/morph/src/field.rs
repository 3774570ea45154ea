//! The target gradient field of a frame and its right-hand side: what the field is made of (per
//! model the divergence terms, per pair the transforms and assembly records), and the field of
//! any spec as terms.

use std::sync::{Arc, OnceLock};

use glam::{DMat3, DVec3};
use psi_mesh::Adjacency;
use psi_ops::{DirectionLanes, FRAMES_PER_PANEL, FaceGeometry};

use crate::assembly::{
    PairFace, PairLane, PairPanel, Sums, cofactor_times, normal_terms, set_lane,
};
use crate::branches::{RotationBranch, add_turns};
use crate::pairs::PairTable;
use crate::weighted::{PanelInput, WeightedPanel};
use crate::{FaceTransforms, FrameSpec, Mix, Model};

/// An edit as a field reads it: the transforms from model 0 to the edited model, that model,
/// and the edit's weight.
pub(crate) type EditTerms<'a> = (&'a FaceTransforms, usize, f64);

/// The models and the domain's geometry, and what frames read of them, computed once on first
/// use (whichever thread asks first): per model its divergence terms, per ordered pair of models
/// its slot of the [`PairTable`].
#[derive(Debug)]
pub(crate) struct Fields {
    /// The models, in the order given; all share their faces.
    pub(crate) models: Vec<Model>,
    /// The domain's per-face geometry.
    pub(crate) geometry: Arc<FaceGeometry>,
    /// Which branch of each face's rotation the pairs follow.
    rotation: RotationBranch,
    /// Extra full turns: faces and their count of turns, in every pair.
    turns: Vec<(Vec<u32>, i32)>,
    /// Per model, the terms of [`Fields::corner_terms`].
    pub(crate) corners: Vec<OnceLock<Vec<[DVec3; 3]>>>,
    /// The terms of [`Fields::base_normal_terms`].
    base_normals: OnceLock<Vec<DVec3>>,
    /// Per ordered pair of models, its transforms and assembly records.
    pub(crate) pairs: PairTable,
    /// The models' face graph, for consistent rotation branches.
    face_graph: OnceLock<Adjacency>,
}

impl Fields {
    /// The fields of `models` on the domain `geometry`, with `corners` and `pairs` holding what
    /// is already computed.
    pub(crate) fn new(
        models: Vec<Model>,
        geometry: Arc<FaceGeometry>,
        (rotation, turns): (RotationBranch, Vec<(Vec<u32>, i32)>),
        corners: Vec<OnceLock<Vec<[DVec3; 3]>>>,
        pairs: PairTable,
    ) -> Self {
        Self {
            models,
            geometry,
            rotation,
            turns,
            corners,
            base_normals: OnceLock::new(),
            pairs,
            face_graph: OnceLock::new(),
        }
    }

    /// The faces shared by every model.
    pub(crate) fn faces(&self) -> &[[u32; 3]] {
        self.models[0].mesh.faces()
    }

    /// The per-face transforms from model `s` to model `t`, with the rotation branches and extra
    /// turns of the options; `before`, the rotation field of the pair before this one in a key
    /// sequence, is the time reference of consistent branches (used only when the pair is
    /// computed now).
    ///
    /// # Panics
    /// If `s` or `t` is not a model index.
    pub(crate) fn pair(&self, s: usize, t: usize, before: Option<&[DVec3]>) -> &FaceTransforms {
        self.pairs.get(s, t).transforms.get_or_init(|| {
            if s == t {
                return FaceTransforms::identity(self.models[s].mesh.face_count());
            }
            let shortest = FaceTransforms::between(&self.models[s].mesh, &self.models[t].mesh);
            let graph = || {
                self.face_graph
                    .get_or_init(|| Adjacency::of_faces(self.faces()))
            };
            let mut pair = self.rotation.choose(graph, shortest, before);
            if !self.turns.is_empty() {
                let mut rotations = pair.rotations().to_vec();
                for (set, turns) in &self.turns {
                    add_turns(&mut rotations, set, *turns);
                }
                pair.set_rotations(rotations);
            }
            pair
        })
    }

    /// The divergence terms of model `k`: per face `T` and corner `c`, `A_T J_T(V_k) ∇φ_c`. A
    /// field `G_T = M_T J_T(V_k)` then has the divergence
    /// `b_i = Σ_{T ∋ i} M_T · (A_T J_T(V_k) ∇φ_i)`, without forming `G`.
    pub(crate) fn corner_terms(&self, k: usize) -> &[[DVec3; 3]] {
        self.corners[k].get_or_init(|| {
            (0..self.faces().len())
                .map(|f| self.face_corner_terms(k, f))
                .collect()
        })
    }

    /// The divergence terms of model `k` on face `f` alone (the entry `f` of
    /// [`Fields::corner_terms`], computed now).
    pub(crate) fn face_corner_terms(&self, k: usize, f: usize) -> [DVec3; 3] {
        let g = &self.geometry;
        let tri = self.faces()[f];
        let j = g.jacobian(f, tri, self.models[k].mesh.positions()) * g.areas()[f];
        g.gradients()[f].map(|grad| j * grad)
    }

    /// Per face, `cof(J_T(V_0)) n_T`: what the expected normal of a field `G_T = M_T J_T(V_0)`,
    /// `cof(M_T) cof(J_T(V_0)) n_T`, needs of model 0 (zero on inactive domain faces).
    pub(crate) fn base_normal_terms(&self) -> &[DVec3] {
        self.base_normals.get_or_init(|| {
            let g = &self.geometry;
            let positions = self.models[0].mesh.positions();
            self.faces()
                .iter()
                .enumerate()
                .map(|(f, &tri)| cofactor_times(g.jacobian(f, tri, positions), g.normals()[f]))
                .collect()
        })
    }

    /// The edit of `spec` as its field reads it, when it has one of a non-zero weight.
    pub(crate) fn edit(&self, spec: &FrameSpec) -> Option<EditTerms<'_>> {
        spec.edit
            .filter(|e| e.weight != 0.0)
            .map(|e| (self.pair(0, e.model, None), e.model, e.weight))
    }

    /// The [`PairFace`] records of pair `s → t`.
    pub(crate) fn pair_faces(&self, s: usize, t: usize) -> &[PairFace] {
        self.pairs.get(s, t).faces.get_or_init(|| {
            let pair = self.pair(s, t, None);
            let terms = self.corner_terms(s);
            (0..pair.face_count())
                .map(|f| PairFace::new(pair, f, &terms[f]))
                .collect()
        })
    }

    /// The terms of [`PairLane::normal_terms`] of pair `s → t`.
    fn normal_terms(&self, s: usize, t: usize) -> &[[DVec3; 3]] {
        self.pairs.get(s, t).normal_terms.get_or_init(|| {
            let source = &self.models[s].mesh;
            let pair = self.pair(s, t, None);
            (0..source.face_count())
                .map(|f| normal_terms(source.face_cross(f), pair.stretch(f)))
                .collect()
        })
    }

    /// What [`PairPanel`] needs of a spec that is a two-model morph without an edit (the
    /// normal terms only `with_normals`).
    pub(crate) fn pair_lane<'a>(
        &'a self,
        spec: &'a FrameSpec,
        with_normals: bool,
    ) -> Option<PairLane<'a>> {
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
            transforms: self.pair(*source, *target, None),
            faces: self.pair_faces(*source, *target),
            source_terms: self.corner_terms(*source),
            target_terms: self.corner_terms(*target),
            h,
            source: &self.models[*source].mesh,
            target: &self.models[*target].mesh,
        })
    }

    /// Adds the right-hand sides of a panel of specs (the divergences of their target fields)
    /// to `b`, spec `l` in lane `l`, and, when `normals` is given (one entry per face, spec `l`
    /// in lane `l`), writes their expected normals. Two-model morphs go through
    /// [`PairPanel`] together, one lane each; blends and rig frames through [`WeightedPanel`]
    /// together, one lane each; any other spec is assembled on its own.
    pub(crate) fn assemble<B: Sums + ?Sized>(
        &self,
        specs: &[FrameSpec],
        b: &mut B,
        normals: Option<&mut [DirectionLanes]>,
    ) {
        self.assemble_panels(vec![(specs, b, normals)]);
    }

    /// [`Fields::assemble`] for each of up to
    /// [`PANELS_AT_ONCE`](crate::weighted::PANELS_AT_ONCE) panels, with the blends and rig
    /// frames of all of them in one [`WeightedPanel`], which reads each model's transforms once
    /// for all of them. Each frame's right-hand side and normals are the same bits as
    /// [`Fields::assemble`] of its panel alone gives.
    pub(crate) fn assemble_panels<B: Sums + ?Sized>(&self, mut panels: Vec<PanelInput<'_, '_, B>>) {
        for (specs, b, normals) in &mut panels {
            let with_normals = normals.is_some();
            let lanes: [Option<PairLane<'_>>; FRAMES_PER_PANEL] = std::array::from_fn(|l| {
                specs
                    .get(l)
                    .and_then(|spec| self.pair_lane(spec, with_normals))
            });
            let paired = lanes.each_ref().map(Option::is_some);
            if paired.iter().any(|&p| p) {
                PairPanel {
                    geometry: &self.geometry,
                    faces: self.faces(),
                    lanes,
                    b: &mut **b,
                    normals: normals.as_deref_mut(),
                }
                .dispatch();
            }
            let alone =
                (0..specs.len()).filter(|&l| !paired[l] && specs[l].mix.model_weights().is_none());
            for lane in alone {
                pulp::Arch::new().dispatch(Alone {
                    fields: self,
                    spec: &specs[lane],
                    lane,
                    b: &mut **b,
                    normals: normals.as_deref_mut(),
                });
            }
        }
        let weighted = WeightedPanel::panels(self, panels);
        if !weighted.is_empty() {
            weighted.dispatch();
        }
    }

    /// Adds the right-hand side of `spec` to `b` in lane `lane`, term by term
    /// ([`Fields::field_terms`]), and writes its expected normals when asked. Run through
    /// [`Alone`], so that the transforms' sines and cosines are compiled for the CPU.
    #[inline(always)]
    fn assemble_alone<B: Sums + ?Sized>(
        &self,
        spec: &FrameSpec,
        lane: usize,
        b: &mut B,
        normals: Option<&mut [DirectionLanes]>,
    ) {
        let faces = self.faces();
        let mut field: Vec<DMat3> = match normals {
            Some(_) => vec![DMat3::ZERO; faces.len()],
            None => Vec::new(),
        };
        self.field_terms(spec, |f, m, k| {
            let tri = faces[f];
            for (c, term) in self.corner_terms(k)[f].iter().enumerate() {
                b.add_lane(tri[c] as usize, lane, m * *term);
            }
            if let Some(field) = field.get_mut(f) {
                let model = self.models[k].mesh.positions();
                *field += m * self.geometry.jacobian(f, tri, model);
            }
        });
        if let Some(normals) = normals {
            for ((normal, g), &n) in normals.iter_mut().zip(&field).zip(self.geometry.normals()) {
                set_lane(normal, lane, cofactor_times(*g, n));
            }
        }
    }

    /// The target field of a two-model spec, face by face, as terms: `sink(f, M, k)` adds
    /// `M · J_f(V_k)` to face `f`'s target gradient `G_f`. A face with a transform gives one
    /// term; a face without one (degenerate in a source model) is blended linearly, one term per
    /// model.
    #[inline(always)]
    fn field_terms(&self, spec: &FrameSpec, mut sink: impl FnMut(usize, DMat3, usize)) {
        let Mix::Pair { source, target, h } = &spec.mix else {
            return;
        };
        let faces = self.faces();
        let edit = self.edit(spec);
        let (s, t) = (*source, *target);
        let tr = self.pair(s, t, None);
        // With an edit the morph's transform acts after the edit, in the reference's frame:
        // G = H_h(s→t) · H(r→s) · D_w · J(V_r).
        let to_source = edit.map(|_| self.pair(0, s, None));
        for f in 0..faces.len() {
            let hf = h.face(faces[f]);
            let singular = tr.is_singular(f)
                || to_source.is_some_and(|p| p.is_singular(f))
                || edit.is_some_and(|(d, _, _)| d.is_singular(f));
            if singular {
                sink(f, scaled(1.0 - hf), s);
                sink(f, scaled(hf), t);
                linear_edit(edit, f, &mut |f, m, k| sink(f, m, k));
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
}

/// The `w I` that scales by `w`.
fn scaled(w: f64) -> DMat3 {
    DMat3::from_diagonal(DVec3::splat(w))
}

/// The linear terms of an edit `(D, model, w)` on face `f`: `+ w (J_e − J_r)`.
fn linear_edit(edit: Option<EditTerms<'_>>, f: usize, sink: &mut dyn FnMut(usize, DMat3, usize)) {
    if let Some((_, e, w)) = edit {
        sink(f, scaled(w), e);
        sink(f, scaled(-w), 0);
    }
}

/// [`Fields::assemble_alone`] as a [`pulp::WithSimd`]: pulp calls it from a function compiled
/// for the CPU's SIMD level, into which it, the field terms and [`FaceTransforms::at`] are
/// inlined.
struct Alone<'a, B: Sums + ?Sized> {
    fields: &'a Fields,
    spec: &'a FrameSpec,
    lane: usize,
    b: &'a mut B,
    normals: Option<&'a mut [DirectionLanes]>,
}

impl<B: Sums + ?Sized> pulp::WithSimd for Alone<'_, B> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let Self {
            fields,
            spec,
            lane,
            b,
            normals,
        } = self;
        fields.assemble_alone(spec, lane, b, normals);
    }
}
