//! The terms of the metrics face by face in eight [`Simd8`] lanes (the frames of a panel on one
//! face, or eight faces of one frame), and their running sums in face order, lane by lane.
//!
//! Every term is the one `measure.rs` defines ([`crate::measure::Triangle`],
//! [`crate::measure::TangentMap`], [`gram_distortion`]), computed with the same operations in
//! the same order in every lane (products and sums, no fused multiply-adds), so a lane holds the
//! bits of the scalar term; the sums add them up as [`Shape::add`], [`DistortionSum::add`] and
//! [`Flips::record`] do.

use psi_ops::simd8::{LANES, Simd8};

use crate::measure::{DistortionSum, Flips, Shape};

/// Three coordinates, lane by lane.
pub(crate) type Vec3<V> = [V; 3];

/// What a domain face gives its lanes: its [`crate::measure::TangentMap`] (`alpha`, `beta`
/// and `det`) and its area (0 for an inactive face).
#[derive(Clone, Copy)]
pub(crate) struct DomainFace<V> {
    pub(crate) alpha: [V; 2],
    pub(crate) beta: [V; 2],
    pub(crate) det: V,
    pub(crate) area: V,
}

/// A face in its lanes: its corners in the frame and in the frame's linear blend, the
/// distortion it may have ([`crate::FrameInfo::keys`]) and the normal it should have.
#[derive(Clone, Copy)]
pub(crate) struct Face<V> {
    pub(crate) frame: [Vec3<V>; 3],
    pub(crate) linear: [Vec3<V>; 3],
    pub(crate) allowed: V,
    pub(crate) expected: Vec3<V>,
}

/// The terms of a face in its lanes: what the sums of a row take of it.
#[derive(Clone, Copy)]
pub(crate) struct Terms<V> {
    /// Twice the area ([`crate::measure::Triangle::twice_area`]), of the frame and of the
    /// blend.
    pub(crate) twice_area: [V; 2],
    /// Six times the cone volume ([`crate::measure::Triangle::six_cone`]), of the frame and
    /// of the blend.
    pub(crate) six_cone: [V; 2],
    /// [`crate::measure::Triangle::facing`] of the frame's face to the expected normal.
    pub(crate) facing: V,
    /// [`crate::face_distortion`] of the frame's face, 0 on an inactive domain face.
    pub(crate) distortion: V,
    /// How far the distortion exceeds the allowed one.
    pub(crate) added: V,
}

impl<V: Copy> Terms<V> {
    /// Every field, stored.
    #[inline(always)]
    pub(crate) fn store<S: Simd8<V = V>>(self, s: S) -> Terms<[f64; LANES]> {
        Terms {
            twice_area: [s.store(self.twice_area[0]), s.store(self.twice_area[1])],
            six_cone: [s.store(self.six_cone[0]), s.store(self.six_cone[1])],
            facing: s.store(self.facing),
            distortion: s.store(self.distortion),
            added: s.store(self.added),
        }
    }
}

impl Terms<f64> {
    /// Lane `l` of `terms`, stored ([`Terms::store`]).
    #[inline(always)]
    pub(crate) fn lane(terms: &Terms<[f64; LANES]>, l: usize) -> Self {
        Terms {
            twice_area: [terms.twice_area[0][l], terms.twice_area[1][l]],
            six_cone: [terms.six_cone[0][l], terms.six_cone[1][l]],
            facing: terms.facing[l],
            distortion: terms.distortion[l],
            added: terms.added[l],
        }
    }
}

/// `a − b`, by coordinate.
#[inline(always)]
fn sub<S: Simd8>(s: S, a: Vec3<S::V>, b: Vec3<S::V>) -> Vec3<S::V> {
    [s.sub(a[0], b[0]), s.sub(a[1], b[1]), s.sub(a[2], b[2])]
}

/// `a · b` as `glam::DVec3::dot`: `(x x' + y y') + z z'`.
#[inline(always)]
fn dot<S: Simd8>(s: S, a: Vec3<S::V>, b: Vec3<S::V>) -> S::V {
    s.add(
        s.add(s.mul(a[0], b[0]), s.mul(a[1], b[1])),
        s.mul(a[2], b[2]),
    )
}

/// `a × b` as `glam::DVec3::cross`.
#[inline(always)]
fn cross<S: Simd8>(s: S, a: Vec3<S::V>, b: Vec3<S::V>) -> Vec3<S::V> {
    [
        s.sub(s.mul(a[1], b[2]), s.mul(b[1], a[2])),
        s.sub(s.mul(a[2], b[0]), s.mul(b[2], a[0])),
        s.sub(s.mul(a[0], b[1]), s.mul(b[0], a[1])),
    ]
}

/// `a x + b y`, by coordinate, as `x * a + y * b` of `glam::DVec3` and scalars.
#[inline(always)]
fn combine<S: Simd8>(s: S, x: Vec3<S::V>, a: S::V, y: Vec3<S::V>, b: S::V) -> Vec3<S::V> {
    let c = |j: usize| s.add(s.mul(x[j], a), s.mul(y[j], b));
    [c(0), c(1), c(2)]
}

/// A triangle's first corner, its edges from it and their cross product, as
/// [`crate::measure::Triangle::of`].
#[inline(always)]
fn triangle<S: Simd8>(s: S, [x0, x1, x2]: [Vec3<S::V>; 3]) -> [Vec3<S::V>; 4] {
    let (e1, e2) = (sub(s, x1, x0), sub(s, x2, x0));
    [x0, e1, e2, cross(s, e1, e2)]
}

/// The terms of `face` on the domain face `domain`, with the cones from `apexes` (the frame's
/// and the blend's vertex centroids).
#[inline(always)]
pub(crate) fn terms<S: Simd8>(
    s: S,
    face: &Face<S::V>,
    domain: &DomainFace<S::V>,
    apexes: &[Vec3<S::V>; 2],
) -> Terms<S::V> {
    let [x0, e1, e2, n] = triangle(s, face.frame);
    let [y0, _, _, m] = triangle(s, face.linear);
    let twice_area = [s.sqrt(dot(s, n, n)), s.sqrt(dot(s, m, m))];
    let six_cone = [
        dot(s, sub(s, x0, apexes[0]), n),
        dot(s, sub(s, y0, apexes[1]), m),
    ];
    // TangentMap::gram and gram_distortion, with σ1 σ2 = det · twice the area.
    let u = combine(s, e1, domain.alpha[0], e2, domain.alpha[1]);
    let v = combine(s, e1, domain.beta[0], e2, domain.beta[1]);
    let (a, b, c) = (dot(s, u, u), dot(s, u, v), dot(s, v, v));
    let product = s.mul(domain.det, twice_area[0]);
    let k = |x: f64| s.splat(x);
    let sum = s.add(a, c);
    let a_c = s.sub(a, c);
    let gap = s.add(s.mul(a_c, a_c), s.mul(s.mul(k(4.0), b), b));
    let below = s.mul(s.mul(k(2.0), sum), s.add(sum, s.mul(k(2.0), product)));
    let d = s.sqrt(s.div(gap, below));
    let zero = k(0.0);
    // 0 for a face collapsed to a point (0 / 0) and on an inactive domain face (area 0).
    let d = s.select(s.eq(sum, zero), zero, d);
    let distortion = s.select(s.lt(zero, domain.area), d, zero);
    Terms {
        twice_area,
        six_cone,
        facing: dot(s, n, face.expected),
        distortion,
        added: s.sub(distortion, face.allowed),
    }
}

/// The running sums of the rows of the frames in the lanes, added face by face.
pub(crate) struct Sums<V> {
    /// Of the frame's faces and of the blend's.
    twice_area: [V; 2],
    six_volume: [V; 2],
    /// [`DistortionSum`]: the area-weighted sum and the maximum.
    weighted: V,
    max: V,
    /// The largest [`Terms::added`], from 0.
    added: V,
    /// One per frame.
    flipped: Vec<Flips>,
}

/// What the sums of one lane come to: the frame's [`Shape`] and its blend's, its
/// [`DistortionSum`], the largest distortion added and its flipped faces.
pub(crate) struct LaneSums {
    pub(crate) shape: Shape,
    pub(crate) linear: Shape,
    pub(crate) distortion: DistortionSum,
    pub(crate) added: f64,
    pub(crate) flipped: Flips,
}

impl<V: Copy> Sums<V> {
    /// Empty sums for `frames` frames, in lanes `0..frames`.
    #[inline(always)]
    pub(crate) fn new<S: Simd8<V = V>>(s: S, frames: usize) -> Self {
        let zero = s.splat(0.0);
        Self {
            twice_area: [zero; 2],
            six_volume: [zero; 2],
            weighted: zero,
            max: zero,
            added: zero,
            flipped: vec![Flips::default(); frames],
        }
    }

    /// Adds face `f`, whose terms are `t` on a domain face of area `area`.
    #[inline(always)]
    pub(crate) fn add<S: Simd8<V = V>>(&mut self, s: S, f: usize, t: &Terms<V>, area: V) {
        for k in 0..2 {
            self.twice_area[k] = s.add(self.twice_area[k], t.twice_area[k]);
            self.six_volume[k] = s.add(self.six_volume[k], t.six_cone[k]);
        }
        self.weighted = s.add(self.weighted, s.mul(area, t.distortion));
        self.max = s.max(self.max, t.distortion);
        self.added = s.max(self.added, t.added);
        if s.any(s.lt(t.facing, s.splat(0.0))) {
            let facing = s.store(t.facing);
            for (l, flipped) in self.flipped.iter_mut().enumerate() {
                flipped.record(f, facing[l]);
            }
        }
    }

    /// The sums of each frame, lane by lane.
    pub(crate) fn lanes<S: Simd8<V = V>>(self, s: S) -> impl Iterator<Item = LaneSums> {
        let store = |v: [V; 2]| [s.store(v[0]), s.store(v[1])];
        let (twice_area, six_volume) = (store(self.twice_area), store(self.six_volume));
        let (weighted, max, added) = (
            s.store(self.weighted),
            s.store(self.max),
            s.store(self.added),
        );
        self.flipped
            .into_iter()
            .enumerate()
            .map(move |(l, flipped)| LaneSums {
                shape: Shape {
                    twice_area: twice_area[0][l],
                    six_volume: six_volume[0][l],
                },
                linear: Shape {
                    twice_area: twice_area[1][l],
                    six_volume: six_volume[1][l],
                },
                distortion: DistortionSum {
                    weighted: weighted[l],
                    max: max[l],
                },
                added: added[l],
                flipped,
            })
    }
}
