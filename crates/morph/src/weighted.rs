//! The right-hand sides of the blends and rig frames of a panel, one SIMD lane per frame.
//!
//! A blend's target field on face `T` is `G_T = R(ω) S D J_T(V_0)`, with `ω = Σ w_k ω_k` and
//! `S = Σ w_k S_k` over its non-zero model weights ([`Mix::model_weights`](crate::Mix)),
//! `(ω_k, S_k)` the transform from model 0 to model `k` (`ω_0 = 0`, `S_0 = I`; each `S_k`
//! symmetric, [`FaceTransforms::stretch`](crate::FaceTransforms::stretch)), and `D`
//! its edit's `D_w` (the identity without one). Each corner of the face adds `R(ω) S D c` for
//! model 0's corner term `c`, the third corner minus the sum of the other two (a face's corner
//! terms sum to zero), with `R(ω)` the unit quaternion `(sin(θ/2) ω/θ, cos(θ/2))`, `θ = |ω|`.
//! Its expected normal is `R(ω) cof(S) cof(D) cof(J_T(V_0)) n_T`, from one precomputed vector
//! per face.
//!
//! [`WeightedPanel`] computes that for up to [`FRAMES_PER_PANEL`] frames at once on the
//! lane-wise arithmetic of `psi_ops::simd8`, for one panel or for up to [`PANELS_AT_ONCE`]
//! panels together. Faces go in blocks; a block's sums of the models' rotation vectors and
//! stretches, times every lane's weight, are added up a few models at a time, face by face in
//! registers for every panel (so each model's arrays are read once, in order, side by side with
//! a few others); then come the exponential, the stretch and the corners, face by face. A lane
//! adds `0 · x` for the models only other lanes weigh, which leaves its sums' bits as they are
//! (they start at `+0` or the base's weight and, added with fused multiply-adds, never become
//! `−0`); every other step is lane-wise, so a frame's field has the same bits in any lane, next
//! to any other frames, at every SIMD level. On a face where one of a frame's transforms (or its
//! edit's) is singular, the frame's lane is blended linearly instead: `Σ w_k J_T(V_k)`, plus
//! `w (J_T(V_e) − J_T(V_0))` for an edit.

use glam::{DMat3, DVec3};
use psi_ops::{DirectionLanes, FRAMES_PER_PANEL, direction_lanes};

use crate::assembly::{Rotation, Sums, cofactor_times, cross, each, set_lane};
use crate::field::{EditTerms, Fields};
use crate::sin_cos::sin_cos;
use crate::{FaceTransforms, FrameSpec};
use psi_ops::simd8::{Simd8, WithSimd8};

/// Lanes per vector: one per frame of a panel.
const N: usize = FRAMES_PER_PANEL;

/// Faces per block: the block's sums, nine vectors a face and panel (72 KiB a panel, within the
/// L2 cache), stay in the cache while each model's transforms are read a block of faces at a
/// time.
const BLOCK: usize = 128;

/// Models per pass over a block's sums.
const MODELS_PER_PASS: usize = 8;

/// What [`WeightedPanel`] needs of one frame that is a blend or a rig frame.
struct Lane<'a> {
    /// The frame's non-zero model weights, in model order.
    weights: Vec<(usize, f64)>,
    /// The transforms from model 0 to its weighted models other than model 0.
    transforms: Vec<&'a FaceTransforms>,
    /// Its edit, when the edit's weight is not zero.
    edit: Option<EditTerms<'a>>,
}

impl Lane<'_> {
    /// True when the frame is blended linearly on face `f`: one of its transforms is singular.
    fn is_singular(&self, f: usize) -> bool {
        self.transforms.iter().any(|t| t.is_singular(f))
            || self.edit.is_some_and(|(d, _, _)| d.is_singular(f))
    }
}

/// The panels a [`WeightedPanel`] assembles at most at once, reading each model's transforms
/// once for all of them.
pub(crate) const PANELS_AT_ONCE: usize = 4;

/// One panel of a [`WeightedPanel`]: its frames that are blends or rig frames (spec `l` in
/// lane `l`), the right-hand sides they add to and the normals they write when asked.
struct Part<'a, B: ?Sized> {
    lanes: [Option<Lane<'a>>; N],
    b: &'a mut B,
    normals: Option<&'a mut [DirectionLanes]>,
}

/// Adds the right-hand sides of the blends and rig frames of a panel, or of up to
/// [`PANELS_AT_ONCE`] panels, to their `b` (lane `l` for spec `l`; the other lanes are left
/// untouched) and, when asked, writes their expected normals. Run it with
/// [`WeightedPanel::dispatch`].
pub(crate) struct WeightedPanel<'a, B: Sums + ?Sized> {
    fields: &'a Fields,
    parts: Vec<Part<'a, B>>,
}

impl<'a, B: Sums + ?Sized> WeightedPanel<'a, B> {
    /// The panels of the blends and rig frames among each of `panels`' specs (at most
    /// [`PANELS_AT_ONCE`] panels, each of at most [`FRAMES_PER_PANEL`] specs), adding to the
    /// panel's `b` and writing its normals (one entry per face, spec `l` in lane `l`) when
    /// given.
    ///
    /// # Panics
    /// If there are more than [`PANELS_AT_ONCE`] panels.
    pub(crate) fn panels(fields: &'a Fields, panels: Vec<PanelInput<'a, '_, B>>) -> Self {
        assert!(panels.len() <= PANELS_AT_ONCE, "too many panels at once");
        let parts = panels
            .into_iter()
            .map(|(specs, b, normals)| Part {
                lanes: std::array::from_fn(|l| {
                    let spec = specs.get(l)?;
                    let weights = spec.mix.model_weights()?;
                    Some(Lane {
                        transforms: weights
                            .iter()
                            .filter(|m| m.0 != 0)
                            .map(|m| fields.pair(0, m.0, None))
                            .collect(),
                        edit: fields.edit(spec),
                        weights,
                    })
                }),
                b,
                normals,
            })
            .filter(|part| part.lanes.iter().any(Option::is_some))
            .collect();
        Self { fields, parts }
    }

    /// True when no spec is a blend or a rig frame.
    pub(crate) fn is_empty(&self) -> bool {
        self.parts.is_empty()
    }

    /// Runs the panels with the best [`Simd8`] of this CPU, lane 0 only when `B` keeps no other.
    pub(crate) fn dispatch(self) {
        psi_ops::simd8::dispatch(self, B::FIRST_LANE_ONLY);
    }
}

/// A panel's specs, the right-hand sides they add to and the normals they write when asked:
/// what [`WeightedPanel::panels`] takes of each panel.
pub(crate) type PanelInput<'a, 's, B> =
    (&'s [FrameSpec], &'a mut B, Option<&'a mut [DirectionLanes]>);

impl<B: Sums + ?Sized> WithSimd8 for WeightedPanel<'_, B> {
    #[inline(always)]
    fn run<S: Simd8>(self, simd: S) {
        match self.parts.len() {
            0 => {}
            1 => self.run_parts::<S, 1>(simd),
            2 => self.run_parts::<S, 2>(simd),
            3 => self.run_parts::<S, 3>(simd),
            _ => self.run_parts::<S, PANELS_AT_ONCE>(simd),
        }
    }
}

/// What the faces of one [`Part`] start from and how they finish, the same for every face.
struct PartState<S: Simd8> {
    /// Which lanes hold a frame.
    live: [bool; N],
    /// A face's sums before any model other than the base: the base's weight in the stretch.
    start: FaceSums<S>,
    /// Whether some frame has an edit.
    edited: bool,
    /// Whether some frame's transform has a singular face.
    may_be_singular: bool,
}

impl<B: Sums + ?Sized> WeightedPanel<'_, B> {
    /// [`WithSimd8::run`] for `P` parts: a block of faces at a time, the models' transforms read
    /// once for every part, then each part's faces finished.
    #[inline(always)]
    fn run_parts<S: Simd8, const P: usize>(self, simd: S) {
        let Self { fields, mut parts } = self;
        debug_assert_eq!(parts.len(), P);
        let faces = fields.faces();
        let base_terms = fields.corner_terms(0);
        let with_normals = parts.iter().any(|part| part.normals.is_some());
        let base = (base_terms, with_normals.then(|| fields.base_normal_terms()));
        let weight = |part: &Part<'_, B>, l: usize, k: usize| {
            part.lanes[l]
                .as_ref()
                .and_then(|lane| lane.weights.iter().find(|m| m.0 == k))
                .map_or(0.0, |m| m.1)
        };
        let zero = simd.splat(0.0);
        let states: Vec<PartState<S>> = parts
            .iter()
            .map(|part| {
                let base = simd.load(std::array::from_fn(|l| weight(part, l, 0)));
                let lanes = part.lanes.iter().flatten();
                PartState {
                    live: std::array::from_fn(|l| part.lanes[l].is_some()),
                    start: ([zero, zero, zero, base, zero, zero], [base, zero, base]),
                    edited: lanes.clone().any(|lane| lane.edit.is_some()),
                    may_be_singular: lanes.clone().any(|lane| {
                        let edit = lane.edit.map(|e| e.0);
                        lane.transforms
                            .iter()
                            .copied()
                            .chain(edit)
                            .any(|t| !t.singular_faces().is_empty())
                    }),
                }
            })
            .collect();
        // The models other than model 0 that some lane of some part weighs, in model order,
        // with the weight of every lane of every part.
        let mut used: Vec<usize> = parts
            .iter()
            .flat_map(|part| part.lanes.iter().flatten())
            .flat_map(|lane| lane.weights.iter().map(|m| m.0))
            .filter(|&k| k != 0)
            .collect();
        used.sort_unstable();
        used.dedup();
        let models: Vec<Weighted<'_, S, P>> = used
            .iter()
            .map(|&k| {
                let transforms = fields.pair(0, k, None);
                Weighted {
                    rotations: transforms.rotations(),
                    stretches: transforms.stretches(),
                    weights: std::array::from_fn(|p| {
                        simd.load(std::array::from_fn(|l| weight(&parts[p], l, k)))
                    }),
                }
            })
            .collect();
        let starts: [FaceSums<S>; P] = std::array::from_fn(|p| states[p].start);
        // On the heap: a block's sums for four panels are 288 KiB.
        let mut sums: Vec<[FaceSums<S>; P]> = std::iter::repeat_n(starts, BLOCK).collect();
        for start in (0..faces.len()).step_by(BLOCK) {
            let block = start..(start + BLOCK).min(faces.len());
            let sums = &mut sums[..block.len()];
            sums.fill(starts);
            for pass in models.chunks(MODELS_PER_PASS) {
                for (face, f) in sums.iter_mut().zip(block.clone()) {
                    add_weighted(simd, face, pass, f);
                }
            }
            for (p, (part, state)) in parts.iter_mut().zip(&states).enumerate() {
                for (f, face) in block.clone().zip(sums.iter()) {
                    finish_face(simd, fields, (part, state), (f, face[p]), base);
                }
            }
        }
    }
}

/// Model 0's corner terms and, when normals are asked for, its normal terms, face by face.
type BaseTerms<'a> = (&'a [[DVec3; 3]], Option<&'a [DVec3]>);

/// Face `f` of `part`, whose sums of the models' rotation vectors and stretches are `sums`:
/// the exponential, the stretch and the rotated corner terms added to the part's right-hand
/// sides, its expected normals written when asked, and the lanes blended linearly on the face
/// (a singular transform) added their way.
#[inline(always)]
fn finish_face<S: Simd8, B: Sums + ?Sized>(
    simd: S,
    fields: &Fields,
    (part, state): (&mut Part<'_, B>, &PartState<S>),
    (f, sums): (usize, FaceSums<S>),
    (base_terms, base_normals): BaseTerms<'_>,
) {
    let Part { lanes, b, normals } = part;
    let tri = fields.faces()[f];
    let ([w0, w1, w2, s00, s10, s20], [s11, s21, s22]) = sums;
    let face_live = if state.may_be_singular {
        std::array::from_fn(|l| lanes[l].as_ref().is_some_and(|l| !l.is_singular(f)))
    } else {
        state.live
    };
    let normal = base_normals.map(|n| n[f]);
    let (terms, normal) = if state.edited {
        edited_terms(simd, lanes, face_live, f, &base_terms[f], normal)
    } else {
        let splat = |v: DVec3| each(v.to_array(), |x| simd.splat(x));
        let terms = [splat(base_terms[f][0]), splat(base_terms[f][1])];
        (terms, splat(normal.unwrap_or(DVec3::ZERO)))
    };
    let stretch = [[s00, s10, s20], [s10, s11, s21], [s20, s21, s22]];
    let rotation = exp(simd, [w0, w1, w2]);
    let first = rotation.apply(simd, times(simd, &stretch, terms[0]));
    let second = rotation.apply(simd, times(simd, &stretch, terms[1]));
    let third = [
        simd.neg(simd.add(first[0], second[0])),
        simd.neg(simd.add(first[1], second[1])),
        simd.neg(simd.add(first[2], second[2])),
    ];
    let mask = simd.mask(face_live);
    for (&v, value) in tri.iter().zip([first, second, third]) {
        b.add(simd, v as usize, mask, value);
    }
    if let Some(normals) = normals.as_deref_mut() {
        let n = cofactor_times_lanes(simd, &stretch, normal);
        let n = each(rotation.apply(simd, n), |v| simd.store(v));
        if face_live.iter().all(|&l| l) {
            normals[f] = direction_lanes(&n);
        } else {
            for l in (0..N).filter(|&l| face_live[l]) {
                set_lane(&mut normals[f], l, DVec3::new(n[0][l], n[1][l], n[2][l]));
            }
        }
    }
    if face_live != state.live {
        for (l, lane) in lanes.iter().enumerate() {
            if let Some(lane) = lane.as_ref().filter(|_| !face_live[l]) {
                let normal = normals.as_deref_mut().map(|n| (&mut n[f], l));
                linear_lane(fields, lane, (l, f, tri), &mut **b, normal);
            }
        }
    }
}

/// What [`add_weighted`] reads of one model: its transforms from model 0 and its weight in
/// every lane of each of `P` panels.
struct Weighted<'a, S: Simd8, const P: usize> {
    rotations: &'a [DVec3],
    /// [`FaceTransforms::stretches`]: each stretch by its lower triangle.
    stretches: &'a [[f64; 6]],
    weights: [S::V; P],
}

/// A face's sums in every lane: `ω` and the first column of `S`, then `S_11, S_21, S_22`.
type FaceSums<S> = ([<S as Simd8>::V; 6], [<S as Simd8>::V; 3]);

/// Adds `w_k ω_k` and `w_k S_k` of face `f` for the given models to the face's sums in every
/// lane of each of `P` panels, each as one fused multiply-add, in model order, six sums and then
/// three, which stay in registers while the models are read (`S_k` by its lower triangle),
/// each model's values read once for all panels.
#[inline(always)]
fn add_weighted<S: Simd8, const P: usize>(
    simd: S,
    sums: &mut [FaceSums<S>; P],
    models: &[Weighted<'_, S, P>],
    f: usize,
) {
    let mut first: [[S::V; 6]; P] = std::array::from_fn(|p| sums[p].0);
    for m in models {
        let (r, s) = (m.rotations[f], &m.stretches[f]);
        let values = [r.x, r.y, r.z, s[0], s[1], s[2]];
        for (first, &w) in first.iter_mut().zip(&m.weights) {
            add_terms(simd, first, w, values);
        }
    }
    let mut second: [[S::V; 3]; P] = std::array::from_fn(|p| sums[p].1);
    for m in models {
        let s = &m.stretches[f];
        for (second, &w) in second.iter_mut().zip(&m.weights) {
            add_terms(simd, second, w, [s[3], s[4], s[5]]);
        }
    }
    for (sums, (first, second)) in sums.iter_mut().zip(first.into_iter().zip(second)) {
        *sums = (first, second);
    }
}

/// `sums + w values`, lane by lane, each as one fused multiply-add.
#[inline(always)]
fn add_terms<S: Simd8, const K: usize>(simd: S, sums: &mut [S::V; K], w: S::V, values: [f64; K]) {
    for (sum, v) in sums.iter_mut().zip(values) {
        *sum = simd.fma(w, simd.splat(v), *sum);
    }
}

/// Model 0's first two corner terms of face `f` and its normal term, in the lanes `live`
/// holds, each through the lane's edit `D_w` where it has one (`D c` and `cof(D) n`); the
/// other lanes hold zeros.
#[inline(always)]
fn edited_terms<S: Simd8>(
    simd: S,
    lanes: &[Option<Lane<'_>>; N],
    live: [bool; N],
    f: usize,
    terms: &[DVec3; 3],
    normal: Option<DVec3>,
) -> ([[S::V; 3]; 2], [S::V; 3]) {
    let mut values = [[[0.0; N]; 3]; 3];
    for (l, lane) in lanes.iter().enumerate() {
        let Some(lane) = lane.as_ref().filter(|_| live[l]) else {
            continue;
        };
        let n = normal.unwrap_or(DVec3::ZERO);
        let vectors = match lane.edit {
            Some((d, _, w)) => {
                let d = d.at(f, w);
                let n = normal.map_or(DVec3::ZERO, |n| cofactor_times(d, n));
                [d * terms[0], d * terms[1], n]
            }
            None => [terms[0], terms[1], n],
        };
        for (to, v) in values.iter_mut().zip(vectors) {
            for k in 0..3 {
                to[k][l] = v[k];
            }
        }
    }
    let [first, second, normal] = each(values, |v| each(v, |x| simd.load(x)));
    ([first, second], normal)
}

/// `R(ω)` in every lane: the unit quaternion `(sin(θ/2) ω/θ, cos(θ/2))`, `θ = |ω|`, and the
/// identity for `ω = 0`.
#[inline(always)]
fn exp<S: Simd8>(simd: S, omega: [S::V; 3]) -> Rotation<S> {
    let zero = simd.splat(0.0);
    let squared = simd.fma(
        omega[2],
        omega[2],
        simd.fma(omega[1], omega[1], simd.mul(omega[0], omega[0])),
    );
    let angle = simd.sqrt(squared);
    let (sin, cos) = sin_cos(simd, simd.mul(simd.splat(0.5), angle));
    let scale = simd.select(simd.eq(angle, zero), zero, simd.div(sin, angle));
    Rotation {
        q: [
            simd.mul(omega[0], scale),
            simd.mul(omega[1], scale),
            simd.mul(omega[2], scale),
        ],
        w: cos,
    }
}

/// `S t` in every lane, for `S` given by its columns.
#[inline(always)]
fn times<S: Simd8>(simd: S, s: &[[S::V; 3]; 3], t: [S::V; 3]) -> [S::V; 3] {
    let row = |k: usize| {
        simd.fma(
            s[2][k],
            t[2],
            simd.fma(s[1][k], t[1], simd.mul(s[0][k], t[0])),
        )
    };
    [row(0), row(1), row(2)]
}

/// `cof(S) n` in every lane ([`cofactor_times`]), for `S` given by its columns.
#[inline(always)]
fn cofactor_times_lanes<S: Simd8>(simd: S, s: &[[S::V; 3]; 3], n: [S::V; 3]) -> [S::V; 3] {
    let (yz, zx, xy) = (
        cross(simd, s[1], s[2]),
        cross(simd, s[2], s[0]),
        cross(simd, s[0], s[1]),
    );
    let row = |k: usize| simd.fma(n[2], xy[k], simd.fma(n[1], zx[k], simd.mul(n[0], yz[k])));
    [row(0), row(1), row(2)]
}

/// The linear blend of lane `l`'s frame on face `f` (corners `tri`): its terms added to `b` in
/// lane `l`, and its expected normal written to `normal` when asked.
fn linear_lane<B: Sums + ?Sized>(
    fields: &Fields,
    lane: &Lane<'_>,
    (l, f, tri): (usize, usize, [u32; 3]),
    b: &mut B,
    normal: Option<(&mut DirectionLanes, usize)>,
) {
    let edit = lane
        .edit
        .into_iter()
        .flat_map(|(_, e, w)| [(e, w), (0, -w)]);
    let mut field = DMat3::ZERO;
    for (k, w) in lane.weights.iter().copied().chain(edit) {
        for (&v, term) in tri.iter().zip(fields.face_corner_terms(k, f)) {
            b.add_lane(v as usize, l, w * term);
        }
        if normal.is_some() {
            field += fields
                .geometry
                .jacobian(f, tri, fields.models[k].mesh.positions())
                * w;
        }
    }
    if let Some((normal, l)) = normal {
        set_lane(
            normal,
            l,
            cofactor_times(field, fields.geometry.normals()[f]),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::exp_rotation;
    use crate::{Edit, Interpolator, Mix, Model, MorphOptions};
    use psi_mesh::shapes;
    use psi_ops::Lanes;
    use psi_ops::simd8::{Level, run_at};

    /// A bar, bent, twisted and stretched, on the bent bar's domain; face 0 of the first bar is
    /// collapsed, so every transform from it has a singular face.
    fn rig() -> Interpolator {
        let bar = shapes::bar(8, 10, 0.3, 3.0, true);
        let bent = shapes::bend_bar(&bar, 3.0, 1.4);
        let twisted = shapes::twist_bar(&bar, 3.0, 0.8);
        let stretched = bar
            .with_positions(bar.positions().iter().map(|p| p * 1.3).collect())
            .unwrap();
        let mut positions = bar.positions().to_vec();
        let [a, b, c] = bar.faces()[0].map(|v| v as usize);
        positions[c] = 0.5 * (positions[a] + positions[b]);
        let base = bar.with_positions(positions).unwrap();
        let models = [base, bent, twisted, stretched]
            .into_iter()
            .enumerate()
            .map(|(k, mesh)| Model {
                name: format!("m{k}"),
                mesh,
            })
            .collect();
        let options = MorphOptions {
            domain: 1,
            ..MorphOptions::default()
        };
        Interpolator::new(models, &options).unwrap()
    }

    /// Blends and rig frames (weights beyond 1, negative, none, an edit) and a two-model frame,
    /// which the weighted panel leaves alone.
    fn specs() -> Vec<FrameSpec> {
        let rig = |weights: Vec<(usize, f64)>| FrameSpec {
            mix: Mix::Rig { weights },
            edit: None,
        };
        vec![
            FrameSpec {
                mix: Mix::Blend {
                    weights: vec![0.2, 0.5, 0.3, 0.0],
                },
                edit: None,
            },
            rig(vec![(1, 0.4), (2, 0.7)]),
            FrameSpec::pair(0, 1, 0.3),
            rig(vec![(3, 1.3), (1, -0.25)]),
            FrameSpec {
                mix: Mix::Blend {
                    weights: vec![0.5, 0.0, 0.5, 0.0],
                },
                edit: Some(Edit {
                    model: 3,
                    weight: 0.6,
                }),
            },
            rig(Vec::new()),
        ]
    }

    /// The right-hand sides and expected normals of `specs` in every lane, through the weighted
    /// panel at `level` (`None` when the CPU does not have it).
    fn panel(
        fields: &Fields,
        specs: &[FrameSpec],
        level: Level,
    ) -> Option<(Vec<Lanes>, Vec<Vec<DVec3>>)> {
        let n = fields.models[0].mesh.vertex_count();
        let mut b = vec![[[0.0; N]; 3]; n];
        let mut normals = vec![[[0.0; N]; 3]; fields.faces().len()];
        let panel =
            WeightedPanel::panels(fields, vec![(specs, &mut b[..], Some(&mut normals[..]))]);
        run_at(panel, level).then_some((b, frame_normals(&normals, specs.len())))
    }

    /// The normals of the first `frames` lanes, frame by frame.
    fn frame_normals(normals: &[DirectionLanes], frames: usize) -> Vec<Vec<DVec3>> {
        (0..frames)
            .map(|l| {
                normals
                    .iter()
                    .map(|n| DVec3::new(n[0][l].into(), n[1][l].into(), n[2][l].into()))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn a_frame_has_the_same_bits_in_any_lane_alone_and_at_every_simd_level() {
        let interp = rig();
        let fields = &interp.fields;
        let specs = specs();
        let bits = |v: f64| v.to_bits();
        let (b, normals) = panel(fields, &specs, Level::Portable).unwrap();
        for level in [Level::Avx2, Level::Avx512] {
            if let Some((other, other_normals)) = panel(fields, &specs, level) {
                let same = |a: &[Lanes], c: &[Lanes]| {
                    a.iter()
                        .zip(c)
                        .all(|(a, c)| a.map(|x| x.map(bits)) == c.map(|x| x.map(bits)))
                };
                assert!(same(&b, &other), "{level:?}");
                assert!(normals == other_normals, "{level:?}");
            }
        }
        // The two-model frame's lane is left alone.
        assert!(b.iter().all(|v| v.iter().all(|c| c[2] == 0.0)));
        let mut linear: Vec<Vec<DVec3>> = vec![Vec::new(); specs.len()];
        fields.linear_into(&specs, &mut linear);
        // Each frame alone (lane 0 only) and in the last lane of a panel.
        for (l, spec) in specs.iter().enumerate().filter(|(l, _)| *l != 2) {
            let n = b.len();
            let mut alone = vec![DVec3::ZERO; n];
            let mut alone_normals = vec![[[0.0; N]; 3]; fields.faces().len()];
            let one = (
                std::slice::from_ref(spec),
                &mut alone[..],
                Some(&mut alone_normals[..]),
            );
            WeightedPanel::panels(fields, vec![one]).dispatch();
            let alone_normals = frame_normals(&alone_normals, 1);
            for (v, lanes) in b.iter().enumerate() {
                let lane = DVec3::new(lanes[0][l], lanes[1][l], lanes[2][l]);
                assert_eq!(
                    alone[v].to_array().map(bits),
                    lane.to_array().map(bits),
                    "{l}, {v}"
                );
            }
            assert!(alone_normals[0] == normals[l], "{l}");
            let mut last: Vec<FrameSpec> = specs.iter().rev().cloned().collect();
            last.resize(N - 1, FrameSpec::pair(0, 2, 0.5));
            last.push(spec.clone());
            let (moved, moved_normals) = panel(fields, &last, Level::Portable).unwrap();
            assert!(
                b.iter()
                    .zip(&moved)
                    .all(|(a, c)| (0..3).all(|k| a[k][l].to_bits() == c[k][N - 1].to_bits()))
            );
            assert!(moved_normals[N - 1] == normals[l], "{l}");
            let mut own = [Vec::new()];
            fields.linear_into(std::slice::from_ref(spec), &mut own);
            assert!(own[0] == linear[l], "{l}");
        }
    }

    /// `exp(Σ w_k ω_k) (Σ w_k S_k) D_w` of a weighted spec on face `f` (the stretches' lower
    /// triangles), `None` on a face it blends linearly.
    fn reference_field(fields: &Fields, spec: &FrameSpec, f: usize) -> Option<DMat3> {
        let (mut omega, mut s) = (DVec3::ZERO, DMat3::ZERO);
        for (k, w) in spec.mix.model_weights().unwrap() {
            if k == 0 {
                s += DMat3::IDENTITY * w;
                continue;
            }
            let t = fields.pair(0, k, None);
            if t.is_singular(f) {
                return None;
            }
            omega += w * t.rotations()[f];
            s += t.stretch(f) * w;
        }
        let field = exp_rotation(omega) * s;
        match fields.edit(spec) {
            Some((d, _, _)) if d.is_singular(f) => None,
            Some((d, _, w)) => Some(field * d.at(f, w)),
            None => Some(field),
        }
    }

    #[test]
    fn the_panel_adds_the_divergence_of_each_frames_field() {
        let interp = rig();
        let fields = &interp.fields;
        let specs = specs();
        let (b, normals) = panel(fields, &specs, Level::Portable).unwrap();
        let g = &fields.geometry;
        let base = fields.models[0].mesh.positions();
        let mut singular = 0;
        for (l, spec) in specs.iter().enumerate().filter(|(l, _)| *l != 2) {
            let mut expected = vec![DVec3::ZERO; b.len()];
            let mut worst_normal: f64 = 0.0;
            for (f, &tri) in fields.faces().iter().enumerate() {
                let (terms, field) = match reference_field(fields, spec, f) {
                    Some(m) => {
                        let terms = fields.corner_terms(0)[f].map(|c| m * c);
                        (terms, m * g.jacobian(f, tri, base))
                    }
                    None => {
                        singular += 1;
                        let edit = fields
                            .edit(spec)
                            .into_iter()
                            .flat_map(|(_, e, w)| [(e, w), (0, -w)]);
                        let (mut terms, mut field) = ([DVec3::ZERO; 3], DMat3::ZERO);
                        for (k, w) in spec.mix.model_weights().unwrap().into_iter().chain(edit) {
                            let positions = fields.models[k].mesh.positions();
                            field += g.jacobian(f, tri, positions) * w;
                            for (t, c) in terms.iter_mut().zip(fields.corner_terms(k)[f]) {
                                *t += w * c;
                            }
                        }
                        (terms, field)
                    }
                };
                for (&v, t) in tri.iter().zip(terms) {
                    expected[v as usize] += t;
                }
                let normal = cofactor_times(field, g.normals()[f]);
                worst_normal = worst_normal
                    .max((normal - normals[l][f]).length() / normal.length().max(1e-300));
            }
            let scale = expected.iter().map(|v| v.length()).fold(0.0, f64::max);
            for (v, lanes) in b.iter().enumerate() {
                let lane = DVec3::new(lanes[0][l], lanes[1][l], lanes[2][l]);
                assert!((lane - expected[v]).length() <= 1e-12 * scale, "{l}, {v}");
            }
            // The normals are kept to f32 precision.
            assert!(worst_normal <= f32::EPSILON.into(), "{l}: {worst_normal:e}");
        }
        // Every frame met the collapsed face (the zero row only as the base, never singular).
        assert_eq!(singular, 4);
    }
}
