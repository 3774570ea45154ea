//! The target gradient field of a frame and its right-hand side: what the field is made of (per
//! model the divergence terms, per pair the transforms and assembly records), the field of any
//! spec as terms, and the vertex-wise linear blend the translation rule follows.

use std::sync::{Arc, OnceLock};

use glam::{DMat3, DVec3};
use psi_mesh::Adjacency;
use psi_ops::{FRAMES_PER_PANEL, FaceGeometry, Lanes};

use crate::assembly::{
    PairFace, PairLane, PairPanel, Sums, cofactor_times, normal_terms, set_lane,
};
use crate::branches::{RotationBranch, add_turns};
use crate::pairs::PairTable;
use crate::{FaceTransforms, FrameSpec, Mix, Model};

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
                .map(|f| normal_terms(source.face_cross(f), pair.stretches()[f]))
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
    /// [`PairPanel`] together, one lane each; blends and rig frames are assembled together
    /// face by face ([`Fields::weighted_terms`]); any other spec is assembled on its own.
    pub(crate) fn assemble<B: Sums + ?Sized>(
        &self,
        specs: &[FrameSpec],
        b: &mut B,
        mut normals: Option<&mut [Lanes]>,
    ) {
        let with_normals = normals.is_some();
        let lanes: [Option<PairLane<'_>>; FRAMES_PER_PANEL] = std::array::from_fn(|l| {
            specs
                .get(l)
                .and_then(|spec| self.pair_lane(spec, with_normals))
        });
        if lanes.iter().any(Option::is_some) {
            PairPanel {
                geometry: &self.geometry,
                faces: self.faces(),
                lanes,
                b,
                normals: normals.as_deref_mut(),
            }
            .dispatch();
        }
        let rest = |weighted: bool| -> Vec<usize> {
            (0..specs.len())
                .filter(|&l| lanes[l].is_none())
                .filter(|&l| specs[l].mix.model_weights().is_some() == weighted)
                .collect()
        };
        let mut groups: Vec<(Vec<usize>, bool)> = vec![(rest(true), true)];
        groups.extend(rest(false).into_iter().map(|l| (vec![l], false)));
        for (group, weighted) in groups.into_iter().filter(|g| !g.0.is_empty()) {
            pulp::Arch::new().dispatch(Group {
                fields: self,
                specs,
                group: &group,
                weighted,
                b: &mut *b,
                normals: normals.as_deref_mut(),
            });
        }
    }

    /// Adds the right-hand sides of the specs of lanes `group` to `b`, term by term, and writes
    /// their expected normals when asked: all of them together through
    /// [`Fields::weighted_terms`] when `weighted`, else the one spec through
    /// [`Fields::field_terms`]. Run through [`Group`], so that the transforms' sines and cosines
    /// are compiled for the CPU.
    #[inline(always)]
    fn assemble_group<B: Sums + ?Sized>(
        &self,
        specs: &[FrameSpec],
        group: &[usize],
        weighted: bool,
        b: &mut B,
        normals: Option<&mut [Lanes]>,
    ) {
        let faces = self.faces();
        let mut fields: Vec<Vec<DMat3>> = match normals {
            Some(_) => group
                .iter()
                .map(|_| vec![DMat3::ZERO; faces.len()])
                .collect(),
            None => Vec::new(),
        };
        let mut sink = |i: usize, f: usize, m: DMat3, k: usize| {
            let tri = faces[f];
            for (c, term) in self.corner_terms(k)[f].iter().enumerate() {
                b.add_lane(tri[c] as usize, group[i], m * *term);
            }
            if let Some(field) = fields.get_mut(i) {
                let model = self.models[k].mesh.positions();
                field[f] += m * self.geometry.jacobian(f, tri, model);
            }
        };
        if weighted {
            let lanes: Vec<&FrameSpec> = group.iter().map(|&l| &specs[l]).collect();
            self.weighted_terms(&lanes, &mut sink);
        } else {
            self.field_terms(&specs[group[0]], |f, m, k| sink(0, f, m, k));
        }
        if let Some(normals) = normals {
            for (&l, field) in group.iter().zip(&fields) {
                for ((normal, g), &n) in normals.iter_mut().zip(field).zip(self.geometry.normals())
                {
                    set_lane(normal, l, cofactor_times(*g, n));
                }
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
        let edit = spec
            .edit
            .filter(|e| e.weight != 0.0)
            .map(|e| (self.pair(0, e.model, None), e.model, e.weight));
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

    /// The target fields of blend and rig specs, read together face by face as terms:
    /// `sink(i, f, M, k)` adds `M · J_f(V_k)` to face `f`'s target gradient in spec `i`. A
    /// spec's field is `exp(Σ w_k ω_k) (Σ w_k S_k) J_f(V_0)` over its non-zero model weights
    /// ([`Mix::model_weights`]; the base's `S_0 = I`, `ω_0 = 0`), with its edit after it; on a
    /// face where one of its transforms is singular, the linear blend. Per face every model's
    /// transform is read once for all the specs, and each spec only adds its own weights, in
    /// model order: a spec's field has the same bits whatever specs it is read with.
    #[inline(always)]
    fn weighted_terms(
        &self,
        specs: &[&FrameSpec],
        sink: &mut impl FnMut(usize, usize, DMat3, usize),
    ) {
        let n = specs.len();
        let mut lanes: Vec<Vec<(usize, f64)>> = specs
            .iter()
            .map(|s| s.mix.model_weights().unwrap_or_default())
            .collect();
        for lane in &mut lanes {
            lane.sort_by_key(|&(k, _)| k);
        }
        let mut used: Vec<usize> = lanes.iter().flatten().map(|&(k, _)| k).collect();
        used.sort_unstable();
        used.dedup();
        let base: Vec<f64> = lanes
            .iter()
            .map(|lane| lane.iter().find(|m| m.0 == 0).map_or(0.0, |m| m.1))
            .collect();
        used.retain(|&k| k != 0);
        let transforms: Vec<&FaceTransforms> =
            used.iter().map(|&k| self.pair(0, k, None)).collect();
        // weights[j][i]: the weight of model used[j] in spec i (0 when it has none).
        let weights: Vec<[f64; FRAMES_PER_PANEL]> = used
            .iter()
            .map(|&k| {
                std::array::from_fn(|i| {
                    lanes
                        .get(i)
                        .and_then(|lane| lane.iter().find(|m| m.0 == k))
                        .map_or(0.0, |m| m.1)
                })
            })
            .collect();
        let edits: Vec<_> = specs
            .iter()
            .map(|s| {
                s.edit
                    .filter(|e| e.weight != 0.0)
                    .map(|e| (self.pair(0, e.model, None), e.model, e.weight))
            })
            .collect();
        let may_be_singular = transforms.iter().any(|t| !t.singular_faces().is_empty())
            || edits
                .iter()
                .flatten()
                .any(|e| !e.0.singular_faces().is_empty());
        // Faces go in blocks, and within a block model by model, so that each model's
        // transforms are read in one sequential pass rather than all models' side by side.
        let mut sums = vec![[[0.0; FRAMES_PER_PANEL]; 12]; WEIGHTED_BLOCK];
        let face_count = self.faces().len();
        for start in (0..face_count).step_by(WEIGHTED_BLOCK) {
            let block = start..(start + WEIGHTED_BLOCK).min(face_count);
            // Per face, per component of ω and S (columns in order), per spec: Σ w_k ω_k and
            // Σ w_k S_k. A spec adds 0 · x for the models only other specs weigh, which leaves
            // its sums' bits as they are (they start at +0 or the base's weight and never
            // become −0).
            for face in &mut sums[..block.len()] {
                *face = [[0.0; FRAMES_PER_PANEL]; 12];
                for c in [3, 7, 11] {
                    face[c] = std::array::from_fn(|i| base.get(i).copied().unwrap_or(0.0));
                }
            }
            for (t, w) in transforms.iter().zip(&weights) {
                let rotations = &t.rotations()[block.clone()];
                let stretches = &t.stretches()[block.clone()];
                for ((face, r), s) in sums.iter_mut().zip(rotations).zip(stretches) {
                    let s = s.to_cols_array();
                    let values: [f64; 12] =
                        std::array::from_fn(|c| if c < 3 { r[c] } else { s[c - 3] });
                    for (row, value) in face.iter_mut().zip(values) {
                        for i in 0..FRAMES_PER_PANEL {
                            row[i] += w[i] * value;
                        }
                    }
                }
            }
            for (f, face) in block.zip(&sums) {
                for i in 0..n {
                    let edit = edits[i];
                    let singular = may_be_singular
                        && (transforms
                            .iter()
                            .zip(&weights)
                            .any(|(t, w)| w[i] != 0.0 && t.is_singular(f))
                            || edit.is_some_and(|(d, _, _)| d.is_singular(f)));
                    if singular {
                        for &(k, w) in &lanes[i] {
                            sink(i, f, scaled(w), k);
                        }
                        linear_edit(edit, f, &mut |f, m, k| sink(i, f, m, k));
                        continue;
                    }
                    let omega = DVec3::new(face[0][i], face[1][i], face[2][i]);
                    let stretch = DMat3::from_cols_array(&std::array::from_fn(|c| face[3 + c][i]));
                    let blended = crate::rotation::exp_rotation(omega) * stretch;
                    match edit {
                        Some((d, _, w)) => sink(i, f, blended * d.at(f, w), 0),
                        None => sink(i, f, blended, 0),
                    }
                }
            }
        }
    }

    /// The vertex-wise linear blend of a spec into `out` (replacing what it holds): the linear
    /// method's result, and the positions the translation rule and the anchors refer to.
    pub(crate) fn linear_into(&self, spec: &FrameSpec, out: &mut Vec<DVec3>) {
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
            mix => {
                out.resize(pos(0).len(), DVec3::ZERO);
                for (k, w) in mix.model_weights().unwrap_or_default() {
                    for (a, p) in out.iter_mut().zip(pos(k)) {
                        *a += w * *p;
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
}

/// Faces per block of [`Fields::weighted_terms`] (its sums: 48 KiB, within the L2 cache).
const WEIGHTED_BLOCK: usize = 64;

/// The `w I` that scales by `w`.
fn scaled(w: f64) -> DMat3 {
    DMat3::from_diagonal(DVec3::splat(w))
}

/// The linear terms of an edit `(D, model, w)` on face `f`: `+ w (J_e − J_r)`.
fn linear_edit(
    edit: Option<(&FaceTransforms, usize, f64)>,
    f: usize,
    sink: &mut dyn FnMut(usize, DMat3, usize),
) {
    if let Some((_, e, w)) = edit {
        sink(f, scaled(w), e);
        sink(f, scaled(-w), 0);
    }
}

/// [`Fields::assemble_group`] as a [`pulp::WithSimd`]: pulp calls it from a function compiled
/// for the CPU's SIMD level, into which it, the field terms and [`FaceTransforms::at`] are
/// inlined.
struct Group<'a, B: Sums + ?Sized> {
    fields: &'a Fields,
    specs: &'a [FrameSpec],
    group: &'a [usize],
    weighted: bool,
    b: &'a mut B,
    normals: Option<&'a mut [Lanes]>,
}

impl<B: Sums + ?Sized> pulp::WithSimd for Group<'_, B> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) {
        let Self {
            fields,
            specs,
            group,
            weighted,
            b,
            normals,
        } = self;
        fields.assemble_group(specs, group, weighted, b, normals);
    }
}
