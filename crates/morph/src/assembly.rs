//! The right-hand sides of a panel of frames, one SIMD lane per frame.
//!
//! A frame's right-hand side is the divergence of its target field, `b_v = Σ_{T ∋ v} G_T c_T,v`
//! with the corner terms `c_T,v = A_T J_T(V_k) ∇φ_v` of the model the field acts on. For a
//! two-model morph `G_T = R(h ω_T) ((1 − h) I + h S_T) J_T(V_s)`, so each corner adds
//!
//! `R(h ω_T) (c + h (S_T c − c))`,
//!
//! a rotated vector rather than a product of matrices. The corner terms of a face sum to zero
//! (the hat gradients do), so the third corner's value is minus the sum of the other two, and
//! the part that does not depend on `h`, `S_T c − c`, is computed once per pair ([`PairFace`]).
//! [`PairPanel`] computes that for up to [`FRAMES_PER_PANEL`] frames at once, face by face:
//! every value of a frame lives in one lane of a [`Simd8`] vector (an AVX-512 register, or two
//! AVX2 ones, where the CPU has them), the lanes go through the same operations, and the results
//! land in the [`Lanes`] layout the solver reads. The sine and cosine come from [`sin_cos`], a
//! lane-wise port of musl's kernels. No lane reads another lane's values, so a frame gets the
//! same bits in any lane and next to any other frames.

use glam::{DMat3, DVec3};
use psi_mesh::TriMesh;
use psi_ops::{DirectionLanes, FRAMES_PER_PANEL, FaceGeometry, Lanes, direction_lanes};

use crate::FaceTransforms;
use crate::sin_cos::sin_cos;
use crate::spec::Transition;
use psi_ops::simd8::{Simd8, WithSimd8};

/// Lanes per vector: one per frame of a panel.
const N: usize = FRAMES_PER_PANEL;

/// What the panel assembly reads of one face of a pair whatever `h` is, in one record of two
/// cache lines: the rotation's unit axis and half angle, and for the first two corners the
/// source model's term `c` and `S c − c` (the third corner's are minus the sums of these).
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
pub(crate) struct PairFace {
    /// `[â, θ/2]` ([`FaceTransforms::axis`]).
    axis: [f64; 4],
    /// The corner terms `c_1, c_2`.
    term: [[f64; 3]; 2],
    /// `S c_1 − c_1, S c_2 − c_2`.
    delta: [[f64; 3]; 2],
}

impl PairFace {
    /// The record of face `f` of `transforms`, whose source model has the corner terms `terms`.
    pub(crate) fn new(transforms: &FaceTransforms, f: usize, terms: &[DVec3; 3]) -> Self {
        let s = transforms.stretch(f);
        Self {
            axis: transforms.axis(f),
            term: [terms[0].to_array(), terms[1].to_array()],
            delta: [
                (s * terms[0] - terms[0]).to_array(),
                (s * terms[1] - terms[1]).to_array(),
            ],
        }
    }
}

/// What [`PairPanel`] needs of one frame that is a two-model morph (without an edit).
#[derive(Clone, Copy)]
pub(crate) struct PairLane<'a> {
    /// The transforms from the source model to the target model.
    pub transforms: &'a FaceTransforms,
    /// The pair's [`PairFace`] records.
    pub faces: &'a [PairFace],
    /// Corner terms of the source model (for faces without a transform).
    pub source_terms: &'a [[DVec3; 3]],
    /// Corner terms of the target model (for faces without a transform).
    pub target_terms: &'a [[DVec3; 3]],
    /// The frame's transition values.
    pub h: &'a Transition,
    /// Per face, [`normal_terms`] of the source face's normal and the pair's stretch, for the
    /// expected normals (empty when they are not asked for).
    pub normal_terms: &'a [[DVec3; 3]],
    /// The source model (for the expected normals).
    pub source: &'a TriMesh,
    /// The target model (for the expected normals of faces without a transform).
    pub target: &'a TriMesh,
}

/// Adds the right-hand sides of the two-model frames of a panel to `b` (lane `l` for frame
/// `l`; lanes that are `None` are left untouched) and, when asked, writes their expected
/// normals. Run it with [`PairPanel::dispatch`].
pub(crate) struct PairPanel<'a, B: Sums + ?Sized> {
    /// The domain's per-face geometry.
    pub geometry: &'a FaceGeometry,
    /// The faces shared by every model.
    pub faces: &'a [[u32; 3]],
    /// One entry per lane.
    pub lanes: [Option<PairLane<'a>>; N],
    /// The right-hand sides, one entry per vertex.
    pub b: &'a mut B,
    /// When asked: the expected normals, one entry per face (lane `l` for frame `l`), to be
    /// written for the `Some` lanes.
    pub normals: Option<&'a mut [DirectionLanes]>,
}

impl<B: Sums + ?Sized> PairPanel<'_, B> {
    /// Runs the panel with the best [`Simd8`] of this CPU, lane 0 only when `B` keeps no other.
    pub(crate) fn dispatch(self) {
        psi_ops::simd8::dispatch(self, B::FIRST_LANE_ONLY);
    }
}

impl<B: Sums + ?Sized> WithSimd8 for PairPanel<'_, B> {
    #[inline(always)]
    fn run<S: Simd8>(self, simd: S) {
        let Self {
            geometry,
            faces,
            lanes,
            b,
            mut normals,
        } = self;
        let panel = Panel::new(simd, &lanes);
        // When every face has a transform, faces go four at a time: their values do not depend on
        // each other, so the four chains of sine, cosine and rotation overlap; the sums are still
        // added in face order. (Four explicit calls: `array::from_fn` would leave them out of
        // line.)
        let mut done = 0;
        if !panel.singular {
            for (k, quad) in faces.chunks_exact(4).enumerate() {
                let f = 4 * k;
                let quad = [quad[0], quad[1], quad[2], quad[3]];
                let values = [
                    FaceValues::new(simd, &panel, f, quad[0]),
                    FaceValues::new(simd, &panel, f + 1, quad[1]),
                    FaceValues::new(simd, &panel, f + 2, quad[2]),
                    FaceValues::new(simd, &panel, f + 3, quad[3]),
                ];
                for (i, (tri, values)) in quad.iter().zip(&values).enumerate() {
                    values.add_to(simd, *tri, b);
                    if let Some(normals) = normals.as_deref_mut() {
                        expected_normals(simd, geometry, &panel, values, (f + i, *tri), normals);
                    }
                }
            }
            done = faces.len() / 4 * 4;
        }
        for (f, &tri) in faces.iter().enumerate().skip(done) {
            let values = FaceValues::new(simd, &panel, f, tri);
            values.add_to(simd, tri, b);
            // Faces without a transform (degenerate in the source) blend their Jacobians.
            for (l, lane) in lanes.iter().enumerate().filter(|_| panel.singular) {
                if let Some(lane) = lane.filter(|lane| lane.transforms.is_singular(f)) {
                    let h = lane.h.face(tri);
                    for (c, &v) in tri.iter().enumerate() {
                        let term =
                            (1.0 - h) * lane.source_terms[f][c] + h * lane.target_terms[f][c];
                        b.add_lane(v as usize, l, term);
                    }
                }
            }
            if let Some(normals) = normals.as_deref_mut() {
                expected_normals(simd, geometry, &panel, &values, (f, tri), normals);
            }
        }
    }
}

/// Where the right-hand sides of a panel are added up.
pub(crate) trait Sums {
    /// True when only lane 0 is kept, so that only lane 0 needs computing.
    const FIRST_LANE_ONLY: bool;
    /// Adds `value` to vertex `v`'s sums in the lanes `live` holds.
    fn add<S: Simd8>(&mut self, simd: S, v: usize, live: S::M, value: [S::V; 3]);
    /// Adds `value` to vertex `v`'s sum in lane `l`.
    fn add_lane(&mut self, v: usize, l: usize, value: DVec3);
}

/// Every lane, side by side: the layout of [`psi_ops::PoissonSolver::solve_lanes`].
impl Sums for [Lanes] {
    const FIRST_LANE_ONLY: bool = false;

    #[inline(always)]
    fn add<S: Simd8>(&mut self, simd: S, v: usize, live: S::M, value: [S::V; 3]) {
        let out = &mut self[v];
        for k in 0..3 {
            let sum = simd.load(out[k]);
            out[k] = simd.store(simd.select(live, simd.add(sum, value[k]), sum));
        }
    }

    #[inline(always)]
    fn add_lane(&mut self, v: usize, l: usize, value: DVec3) {
        for k in 0..3 {
            self[v][k][l] += value[k];
        }
    }
}

/// Lane 0 alone, one vector per vertex (a panel of one frame): an eighth of the memory of
/// [`Lanes`], and the same sums.
impl Sums for [DVec3] {
    const FIRST_LANE_ONLY: bool = true;

    #[inline(always)]
    fn add<S: Simd8>(&mut self, simd: S, v: usize, live: S::M, value: [S::V; 3]) {
        let out = &mut self[v];
        for k in 0..3 {
            let mut lanes = [0.0; N];
            lanes[0] = out[k];
            let sum = simd.load(lanes);
            out[k] = simd.store(simd.select(live, simd.add(sum, value[k]), sum))[0];
        }
    }

    #[inline(always)]
    fn add_lane(&mut self, v: usize, l: usize, value: DVec3) {
        debug_assert_eq!(l, 0, "one vector per vertex holds lane 0 only");
        self[v] += value;
    }
}

/// What is the same for every face of a panel.
struct Panel<'a, S: Simd8> {
    lanes: &'a [Option<PairLane<'a>>; N],
    /// The lane every lane's pair equals (the same face records), if there is one: the face's
    /// values are then read once and broadcast.
    shared: Option<PairLane<'a>>,
    /// Whether some lane's pair has faces without a transform.
    singular: bool,
    /// The transition values, when every lane's is uniform.
    h: Option<S::V>,
    /// The lanes that hold a frame.
    live: [bool; N],
}

impl<'a, S: Simd8> Panel<'a, S> {
    fn new(simd: S, lanes: &'a [Option<PairLane<'a>>; N]) -> Self {
        let mut live = [false; N];
        let mut h = Some([0.0; N]);
        for (l, lane) in lanes.iter().enumerate() {
            if let Some(lane) = lane {
                live[l] = true;
                match (lane.h, &mut h) {
                    (Transition::Uniform(value), Some(h)) => h[l] = *value,
                    _ => h = None,
                }
            }
        }
        let shared = lanes.iter().flatten().next().filter(|first| {
            lanes
                .iter()
                .flatten()
                .all(|lane| std::ptr::eq(lane.faces, first.faces))
        });
        Self {
            lanes,
            shared: shared.copied(),
            singular: lanes
                .iter()
                .flatten()
                .any(|lane| !lane.transforms.singular_faces().is_empty()),
            h: h.map(|h| simd.load(h)),
            live,
        }
    }
}

/// The values of one face in every lane; dead lanes (no frame, or no transform on this face)
/// hold zeros, which give exact zeros throughout.
struct Face<S: Simd8> {
    /// The lanes whose result counts.
    live: [bool; N],
    /// The same as a mask.
    mask: S::M,
    /// The face's transition value.
    h: S::V,
    /// Unit rotation axis.
    axis: [S::V; 3],
    /// Half the rotation angle.
    half: S::V,
    /// The first two corner terms of the source model: `[corner][coordinate]`.
    term: [[S::V; 3]; 2],
    /// `S c − c` of the same corners.
    delta: [[S::V; 3]; 2],
}

impl<S: Simd8> Face<S> {
    /// Face `f` (corners `tri`) of `panel` in every lane. Values shared by every lane are read
    /// once and broadcast, which gives every lane the same values as reading them lane by lane.
    #[inline(always)]
    fn new(simd: S, panel: &Panel<'_, S>, f: usize, tri: [u32; 3]) -> Self {
        let lanes = panel.lanes;
        let live = if panel.singular {
            std::array::from_fn(|l| lanes[l].is_some_and(|lane| !lane.transforms.is_singular(f)))
        } else {
            panel.live
        };
        let mask = simd.mask(live);
        let h = panel.h.unwrap_or_else(|| {
            simd.load(std::array::from_fn(|l| match lanes[l] {
                Some(lane) if live[l] => lane.h.face(tri),
                _ => 0.0,
            }))
        });
        let zero = simd.splat(0.0);
        let mut face = Self {
            live,
            mask,
            h,
            axis: [zero; 3],
            half: zero,
            term: [[zero; 3]; 2],
            delta: [[zero; 3]; 2],
        };
        match panel.shared {
            Some(lane) if live.iter().any(|&l| l) => {
                let record = &lane.faces[f];
                let [x, y, z, half] = record.axis;
                face.axis = each([x, y, z], |a| simd.splat(a));
                face.half = simd.splat(half);
                face.term = each(record.term, |t| each(t, |t| simd.splat(t)));
                face.delta = each(record.delta, |d| each(d, |d| simd.splat(d)));
            }
            Some(_) => {}
            None => {
                let mut axes = [[0.0; N]; 4];
                let mut term = [[[0.0; N]; 3]; 2];
                let mut delta = [[[0.0; N]; 3]; 2];
                for (l, lane) in lanes.iter().enumerate() {
                    let Some(lane) = lane.filter(|_| live[l]) else {
                        continue;
                    };
                    let record = &lane.faces[f];
                    for (k, a) in record.axis.into_iter().enumerate() {
                        axes[k][l] = a;
                    }
                    for c in 0..2 {
                        for k in 0..3 {
                            term[c][k][l] = record.term[c][k];
                            delta[c][k][l] = record.delta[c][k];
                        }
                    }
                }
                face.axis = each([axes[0], axes[1], axes[2]], |a| simd.load(a));
                face.half = simd.load(axes[3]);
                face.term = each(term, |t| each(t, |t| simd.load(t)));
                face.delta = each(delta, |d| each(d, |d| simd.load(d)));
            }
        }
        face
    }
}

/// The rotation of every lane as a unit quaternion `(q, w)`.
pub(crate) struct Rotation<S: Simd8> {
    /// The vector part.
    pub(crate) q: [S::V; 3],
    /// The scalar part.
    pub(crate) w: S::V,
}

impl<S: Simd8> Rotation<S> {
    /// `R v = v + w t + q × t` with `t = 2 q × v`.
    #[inline(always)]
    pub(crate) fn apply(&self, simd: S, v: [S::V; 3]) -> [S::V; 3] {
        let t = each(cross(simd, self.q, v), |t| simd.add(t, t));
        let qt = cross(simd, self.q, t);
        let r = |k: usize| simd.add(simd.fma(self.w, t[k], v[k]), qt[k]);
        [r(0), r(1), r(2)]
    }
}

/// The expected normals of face `f` for every `Some` lane: the direction `G t1 × G t2` of the
/// image of the face plane under the target field (not of unit length; zero on an inactive
/// domain face).
///
/// For `G = R M J_s` with `M = (1 − h) I + h S` that is `R cof(M) cof(J_s) n_T`, where
/// `cof(J_s) n_T` points along the source face's normal `n_s` and, `S` being symmetric,
/// `cof(M) = (1 − h)² I + (1 − h) h (tr S · I − S) + h² cof(S)`: three vectors per face and a
/// quadratic in `h` per lane, then the rotation the right-hand side already has. A face without
/// a transform has `G = (1 − h) J_s + h J_t`, taken directly ([`cofactor_times`]).
#[inline(always)]
fn expected_normals<S: Simd8>(
    simd: S,
    geometry: &FaceGeometry,
    panel: &Panel<'_, S>,
    values: &FaceValues<S>,
    (f, tri): (usize, [u32; 3]),
    normals: &mut [DirectionLanes],
) {
    let FaceValues { face, rotation, .. } = values;
    let (lanes, h) = (panel.lanes, face.h);
    // The pair of every lane, when they share one and the face is live.
    let shared = panel
        .shared
        .as_ref()
        .filter(|_| face.live.iter().any(|&l| l));
    let normal = &mut normals[f];
    if !geometry.is_active(f) {
        for (l, lane) in lanes.iter().enumerate() {
            if lane.is_some() {
                set_lane(normal, l, DVec3::ZERO);
            }
        }
        return;
    }
    let terms = |lane: &PairLane<'_>| lane.normal_terms[f];
    let [a, between, c]: [[S::V; 3]; 3] = match shared {
        // Every lane's pair is the same: its terms once, in every lane.
        Some(lane) => each(terms(lane), |t| each(t.to_array(), |t| simd.splat(t))),
        None => {
            let mut lanes_terms = [[[0.0; N]; 3]; 3];
            for (l, lane) in lanes.iter().enumerate() {
                let Some(lane) = lane.filter(|_| face.live[l]) else {
                    continue;
                };
                for (to, term) in lanes_terms.iter_mut().zip(terms(&lane)) {
                    for k in 0..3 {
                        to[k][l] = term[k];
                    }
                }
            }
            each(lanes_terms, |t| each(t, |t| simd.load(t)))
        }
    };
    let k = simd.sub(simd.splat(1.0), h);
    let (kk, kh, hh) = (simd.mul(k, k), simd.mul(k, h), simd.mul(h, h));
    let m = |i: usize| simd.fma(kk, a[i], simd.fma(kh, between[i], simd.mul(hh, c[i])));
    let m = [m(0), m(1), m(2)];
    let rotated = rotation.apply(simd, m);
    if panel.lanes.iter().all(Option::is_some) && face.live.iter().all(|&l| l) {
        *normal = direction_lanes(&[
            simd.store(rotated[0]),
            simd.store(rotated[1]),
            simd.store(rotated[2]),
        ]);
        return;
    }
    let rotated = each(rotated, |v| simd.store(v));
    for (l, lane) in lanes.iter().enumerate() {
        let Some(lane) = lane else { continue };
        let n = if face.live[l] {
            DVec3::new(rotated[0][l], rotated[1][l], rotated[2][l])
        } else {
            let h = lane.h.face(tri);
            let field = geometry.jacobian(f, tri, lane.source.positions()) * (1.0 - h)
                + geometry.jacobian(f, tri, lane.target.positions()) * h;
            cofactor_times(field, geometry.normals()[f])
        };
        set_lane(normal, l, n);
    }
}

/// Writes the direction `n` into lane `l` of `lanes` (to `f32` precision).
#[inline(always)]
pub(crate) fn set_lane(lanes: &mut DirectionLanes, l: usize, n: DVec3) {
    for (c, value) in lanes.iter_mut().zip(n.to_array()) {
        c[l] = value as f32;
    }
}

/// What the expected normal of a face needs whatever `h` is: `n_s`, `tr S · n_s − S n_s` and
/// `cof(S) n_s`, for the source face's normal (of any length) `n_s` and the pair's stretch `S`
/// (see [`expected_normals`]).
pub(crate) fn normal_terms(n: DVec3, s: DMat3) -> [DVec3; 3] {
    let trace = s.x_axis.x + s.y_axis.y + s.z_axis.z;
    [n, trace * n - s * n, cofactor_times(s, n)]
}

/// `cof(G) n`, where `cof(G) (u × v) = (G u) × (G v)`: the image of a face of normal `n` under
/// `G` is spanned by `G t1, G t2` and oriented along `cof(G) n` (for a tangent basis with
/// `t1 × t2 = n`). The columns of `cof(G)` are `g2 × g3, g3 × g1, g1 × g2`.
pub(crate) fn cofactor_times(g: DMat3, n: DVec3) -> DVec3 {
    n.x * g.y_axis.cross(g.z_axis) + n.y * g.z_axis.cross(g.x_axis) + n.z * g.x_axis.cross(g.y_axis)
}

/// A face's values in every lane: what it adds to each corner, and the face and rotation they
/// come from.
struct FaceValues<S: Simd8> {
    face: Face<S>,
    rotation: Rotation<S>,
    /// Per corner, the value added to its vertex.
    corners: [[S::V; 3]; 3],
}

impl<S: Simd8> FaceValues<S> {
    /// Face `f` (corners `tri`) of `panel`: `R(hω)(c + h (S c − c))` for two corners, minus
    /// their sum for the third.
    #[inline(always)]
    fn new(simd: S, panel: &Panel<'_, S>, f: usize, tri: [u32; 3]) -> Self {
        let face = Face::new(simd, panel, f, tri);
        let h = face.h;
        let (sin, cos) = sin_cos(simd, simd.mul(h, face.half));
        let rotation = Rotation {
            q: each(face.axis, |a| simd.mul(a, sin)),
            w: cos,
        };
        let first = rotation.apply(simd, blend(simd, h, face.term[0], face.delta[0]));
        let second = rotation.apply(simd, blend(simd, h, face.term[1], face.delta[1]));
        let mut third = first;
        for k in 0..3 {
            third[k] = simd.neg(simd.add(first[k], second[k]));
        }
        Self {
            face,
            rotation,
            corners: [first, second, third],
        }
    }

    /// Adds the corners' values to their vertices' sums, in the face's live lanes.
    #[inline(always)]
    fn add_to<B: Sums + ?Sized>(&self, simd: S, tri: [u32; 3], b: &mut B) {
        for (&v, value) in tri.iter().zip(&self.corners) {
            b.add(simd, v as usize, self.face.mask, *value);
        }
    }
}

/// `c + h d`. (Written out: as a closure or with `<[T; 3]>::map` the compiler leaves it out of
/// line, compiled without FMA.)
#[inline(always)]
fn blend<S: Simd8>(simd: S, h: S::V, c: [S::V; 3], d: [S::V; 3]) -> [S::V; 3] {
    [
        simd.fma(h, d[0], c[0]),
        simd.fma(h, d[1], c[1]),
        simd.fma(h, d[2], c[2]),
    ]
}

/// `[f(a[0]), f(a[1]), …]`, as `<[T; K]>::map`, which the compiler left out of line here.
#[inline(always)]
pub(crate) fn each<T: Copy, U, const K: usize>(a: [T; K], f: impl Fn(T) -> U) -> [U; K] {
    std::array::from_fn(|i| f(a[i]))
}

/// `a × b` in every lane.
#[inline(always)]
pub(crate) fn cross<S: Simd8>(simd: S, a: [S::V; 3], b: [S::V; 3]) -> [S::V; 3] {
    let d = |i: usize, j: usize| simd.sub(simd.mul(a[i], b[j]), simd.mul(a[j], b[i]));
    [d(1, 2), d(2, 0), d(0, 1)]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cofactor_maps_crossed_vectors() {
        let g = DMat3::from_cols_array(&[1.0, 0.3, -2.0, 0.5, 1.7, 0.2, -0.4, 0.9, 1.1]);
        let (u, v) = (DVec3::new(0.3, -1.0, 2.0), DVec3::new(1.5, 0.2, -0.7));
        let expected = (g * u).cross(g * v);
        assert!((cofactor_times(g, u.cross(v)) - expected).length() < 1e-12);
    }

    #[test]
    fn cofactor_of_a_stretch_blend_is_quadratic_in_h() {
        let s = DMat3::from_cols_array(&[1.2, 0.1, -0.3, 0.1, 0.8, 0.2, -0.3, 0.2, 1.5]);
        let n = DVec3::new(0.2, -0.5, 0.9);
        let [a, between, c] = normal_terms(n, s);
        for h in [0.0, 0.25, 0.7, 1.0, 1.6] {
            let m = DMat3::IDENTITY * (1.0 - h) + s * h;
            let k = 1.0 - h;
            let quadratic = k * k * a + k * h * between + h * h * c;
            assert!((cofactor_times(m, n) - quadratic).length() < 1e-13);
        }
    }
}
