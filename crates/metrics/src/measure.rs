//! Whole-mesh and per-face measurements: volume, area, distortion, flipped faces.
//!
//! Every measurement is a sum over the faces of a per-face term. The terms are defined here once
//! ([`Triangle`], [`TangentMap`], [`Flips::record`]); the public functions add up one of them,
//! and [`crate::Metrics`] adds up all of them in one pass, in the same face order.

use glam::{DMat3, DVec3};
use psi_ops::FaceGeometry;

/// How many flipped faces [`Flips::faces`] names before it only counts.
pub const LISTED_FLIPS: usize = 16;

/// The mean of the vertex positions: the apex of the cones that [`signed_volume`] adds up.
/// Every vertex counts, also one that no face uses. Zero for an empty point set.
pub(crate) fn vertex_centroid(positions: &[DVec3]) -> DVec3 {
    if positions.is_empty() {
        return DVec3::ZERO;
    }
    positions.iter().sum::<DVec3>() / positions.len() as f64
}

/// One face of an embedding: its first corner, its two edges from that corner and their cross
/// product (twice the area times the unit normal).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Triangle {
    x0: DVec3,
    e1: DVec3,
    e2: DVec3,
    cross: DVec3,
}

impl Triangle {
    /// The face with corners `[a, b, c]` of `positions`.
    ///
    /// # Panics
    /// If a corner is out of range for `positions`.
    #[inline(always)]
    pub(crate) fn new(positions: &[DVec3], [a, b, c]: [u32; 3]) -> Self {
        Self::of([
            positions[a as usize],
            positions[b as usize],
            positions[c as usize],
        ])
    }

    /// The face with corner positions `[x0, x1, x2]`.
    #[inline(always)]
    pub(crate) fn of([x0, x1, x2]: [DVec3; 3]) -> Self {
        let (e1, e2) = (x1 - x0, x2 - x0);
        Self {
            x0,
            e1,
            e2,
            cross: e1.cross(e2),
        }
    }

    /// Twice the area: the length of `e1 × e2`, the square root of
    /// [`Triangle::twice_area_squared`].
    #[inline(always)]
    pub(crate) fn twice_area(&self) -> f64 {
        self.twice_area_squared().sqrt()
    }

    /// The squared length of `e1 × e2`.
    #[inline(always)]
    pub(crate) fn twice_area_squared(&self) -> f64 {
        self.cross.length_squared()
    }

    /// How the face turns to `expected` (a direction of any length): `(e1 × e2) · expected`,
    /// negative for a face that [`flipped_faces`] counts.
    #[inline(always)]
    pub(crate) fn facing(&self, expected: DVec3) -> f64 {
        self.cross.dot(expected)
    }

    /// Six times the signed volume of the tetrahedron from `apex` to the face:
    /// `(x0 − apex) · (x1 − apex) × (x2 − apex)`, which is `(x0 − apex) · (e1 × e2)` (the other
    /// terms of the product are triple products with `x0 − apex` twice).
    #[inline(always)]
    pub(crate) fn six_cone(&self, apex: DVec3) -> f64 {
        (self.x0 - apex).dot(self.cross)
    }
}

/// Twice the area and six times the signed cone volume of faces, added in order: the sums of
/// [`surface_area`] and [`signed_volume`].
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Shape {
    /// Twice the area of the faces added.
    pub(crate) twice_area: f64,
    /// Six times their signed cone volume.
    pub(crate) six_volume: f64,
}

impl Shape {
    /// Adds a face: twice its area ([`Triangle::twice_area`]) and six times its cone volume
    /// ([`Triangle::six_cone`]).
    #[inline]
    pub(crate) fn add(&mut self, twice_area: f64, six_cone: f64) {
        self.twice_area += twice_area;
        self.six_volume += six_cone;
    }

    /// The faces `faces` of `positions`, with the cones from their vertex centroid.
    fn of(positions: &[DVec3], faces: &[[u32; 3]]) -> Self {
        let apex = vertex_centroid(positions);
        let mut shape = Self::default();
        for &tri in faces {
            let face = Triangle::new(positions, tri);
            shape.add(face.twice_area(), face.six_cone(apex));
        }
        shape
    }

    /// The signed volume of the faces added.
    pub(crate) fn volume(&self) -> f64 {
        self.six_volume / 6.0
    }

    /// The area of the faces added.
    pub(crate) fn area(&self) -> f64 {
        0.5 * self.twice_area
    }
}

/// Signed volume by the divergence theorem: the sum over the faces of the signed volumes of the
/// tetrahedra from the vertex centroid (the mean of every vertex position) to each face.
///
/// For a closed, consistently oriented surface this is the enclosed volume (positive when the
/// faces are counter-clockwise seen from outside), and the apex does not matter: the cones of a
/// closed surface add up to the same number from any point. For an open surface it is the volume
/// of the cone from the centroid over the surface; because the centroid moves with the mesh,
/// the number does not change under translation, so frames of a morph compare fairly, but it is
/// not an enclosed volume. 0 for no faces.
///
/// # Panics
/// If a face index is out of range for `positions`.
pub fn signed_volume(positions: &[DVec3], faces: &[[u32; 3]]) -> f64 {
    Shape::of(positions, faces).volume()
}

/// Total area of the faces.
///
/// # Panics
/// If a face index is out of range for `positions`.
pub fn surface_area(positions: &[DVec3], faces: &[[u32; 3]]) -> f64 {
    Shape::of(positions, faces).area()
}

/// An orthonormal basis `(t1, t2)` of the plane normal to the unit vector `n`, with
/// `t1 × t2 = n`.
fn tangent_basis(n: DVec3) -> (DVec3, DVec3) {
    let t1 = n.any_orthonormal_vector();
    (t1, n.cross(t1))
}

/// Distortion of one face: the relative Frobenius distance of its Jacobian to the nearest
/// rotation times scale of the domain face's plane.
///
/// `jacobian` is `J_T(X)` of the frame on a domain face ([`FaceGeometry::jacobian`]) and
/// `normal` that face's unit normal. `J` maps the normal to zero, so it has two non-zero
/// singular values `σ1 ≥ σ2`, the stretches of the face. The nearest map `s Q` (`Q` an isometry
/// of the face plane into space, `s ≥ 0`) is the polar factor scaled by `s = (σ1 + σ2) / 2`, at
/// distance `|σ1 − σ2| / √2`; divided by `‖J‖_F = √(σ1² + σ2²)` that is
///
/// `d = |σ1 − σ2| / √(2 (σ1² + σ2²))`,
///
/// 0 for any similarity (rigid motion and uniform scale: the morph keeps the face's shape),
/// `(k − 1) / √(2 (k² + 1))` for a face stretched `k` times more one way than the other, and at
/// most `1 / √2` (a face collapsed to a segment). It is blind to the scale itself and to
/// orientation: a mirrored face counts as undistorted; flips are counted by
/// [`flipped_faces`]. A face collapsed to a point (`J = 0`, the similarity of scale 0) gives 0.
///
/// Cost: no SVD. In a tangent basis `(t1, t2)` of the face, the Gram matrix of `J t1, J t2` is
/// `[[a, b], [b, c]]` with `σ1² + σ2² = a + c`, `σ1 σ2 = √(ac − b²)` and
/// `(σ1² − σ2²)² = (a − c)² + 4b²`, so `d² = ((a − c)² + 4b²) / (2 (a + c) (a + c + 2 σ1 σ2))`.
/// That form has no cancellation: a similarity gives a few ulps, not `√ε`. ([`distortion`] and
/// [`crate::Metrics`] get `J t1 = α1 e1 + α2 e2` and `J t2 = β1 e1 + β2 e2` from the frame's
/// edges `e1 = x1 − x0`, `e2 = x2 − x0`, with constants `α_c = ∇φ_c · t1`, `β_c = ∇φ_c · t2`
/// of the domain face, instead of a Jacobian, and `σ1 σ2 = |α1 β2 − α2 β1| |e1 × e2|`.)
pub fn face_distortion(jacobian: DMat3, normal: DVec3) -> f64 {
    let (t1, t2) = tangent_basis(normal);
    let [a, b, c] = gram(jacobian * t1, jacobian * t2);
    gram_distortion([a, b, c], (a * c - b * b).max(0.0).sqrt())
}

/// The Gram matrix `[a, b, c]` (`a = u · u`, `b = u · v`, `c = v · v`) of the images `u, v` of a
/// face's tangent basis.
#[inline(always)]
fn gram(u: DVec3, v: DVec3) -> [f64; 3] {
    [u.length_squared(), u.dot(v), v.length_squared()]
}

/// [`face_distortion`] from the Gram matrix of the images of a tangent basis and the product of
/// the singular values, `σ1 σ2 = √(ac − b²) = |u × v|`.
///
/// Without branches, so that a loop of it runs on vector registers: a face collapsed to a point
/// (`a + c = 0`) computes `0 / 0` and takes 0 instead.
#[inline(always)]
pub(crate) fn gram_distortion([a, b, c]: [f64; 3], product: f64) -> f64 {
    let sum = a + c;
    let gap = (a - c) * (a - c) + 4.0 * b * b;
    let d = (gap / (2.0 * sum * (sum + 2.0 * product))).sqrt();
    if sum == 0.0 { 0.0 } else { d }
}

/// The Jacobian of an embedding on a domain face, applied to the face's tangent basis, as
/// constants of the domain face: `J t1 = α1 e1 + α2 e2` and `J t2 = β1 e1 + β2 e2` for the edges
/// `e1 = x1 − x0`, `e2 = x2 − x0` of the embedding.
///
/// `J = Σ_c x_c ⊗ ∇φ_c` and the hat gradients sum to zero, so `J t = Σ_c (∇φ_c · t) (x_c − x0)`:
/// `α_c = ∇φ_c · t1` and `β_c = ∇φ_c · t2`. Per frame that is four scalings of the edges, no
/// Jacobian and no tangent basis; the edges are also those of the volume and the area, and the
/// distortion no longer depends on where the mesh is (no cancellation of large coordinates).
#[derive(Debug, Clone, Copy)]
pub(crate) struct TangentMap {
    /// `[α1, α2]`.
    pub(crate) alpha: [f64; 2],
    /// `[β1, β2]`.
    pub(crate) beta: [f64; 2],
}

impl TangentMap {
    /// The map of domain face `f` (the tangent basis of [`face_distortion`]).
    pub(crate) fn new(geometry: &FaceGeometry, f: usize) -> Self {
        let (t1, t2) = tangent_basis(geometry.normals()[f]);
        let [_, g1, g2] = geometry.gradients()[f];
        Self {
            alpha: [g1.dot(t1), g2.dot(t1)],
            beta: [g1.dot(t2), g2.dot(t2)],
        }
    }

    /// [`face_distortion`] of the face `face` of an embedding: [`gram_distortion`] of
    /// [`TangentMap::gram`] and [`TangentMap::det`] times twice the face's area.
    #[inline(always)]
    pub(crate) fn distortion(&self, face: &Triangle) -> f64 {
        gram_distortion(self.gram(face), self.det() * face.twice_area())
    }

    /// The Gram matrix of `J t1 = α1 e1 + α2 e2` and `J t2 = β1 e1 + β2 e2` for the edges of
    /// `face`.
    #[inline(always)]
    pub(crate) fn gram(&self, face: &Triangle) -> [f64; 3] {
        let [a1, a2] = self.alpha;
        let [b1, b2] = self.beta;
        gram(face.e1 * a1 + face.e2 * a2, face.e1 * b1 + face.e2 * b2)
    }

    /// `|α1 β2 − α2 β1|`: `J t1 × J t2 = (α1 β2 − α2 β1) (e1 × e2)`, so the product of the
    /// singular values is this times twice the face's area (no `√(ac − b²)`, which is one
    /// square root less and no cancellation for a thin face).
    #[inline(always)]
    pub(crate) fn det(&self) -> f64 {
        let [a1, a2] = self.alpha;
        let [b1, b2] = self.beta;
        (a1 * b2 - a2 * b1).abs()
    }
}

/// Area-weighted mean and maximum of [`face_distortion`] over the faces of a domain.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Distortion {
    /// Mean over the active domain faces, weighted by their domain area (0 if none is active).
    pub mean: f64,
    /// Largest value over the active domain faces (0 if none is active).
    pub max: f64,
}

/// [`face_distortion`] of the embedding `positions` on every active face of the domain
/// (`geometry` and its `faces`), summed up as [`Distortion`]. Inactive (degenerate) domain faces
/// have no Jacobian and are left out.
///
/// # Panics
/// If `faces` and `geometry` differ in length or a face index is out of range for `positions`.
pub fn distortion(geometry: &FaceGeometry, faces: &[[u32; 3]], positions: &[DVec3]) -> Distortion {
    let mut sum = DistortionSum::default();
    for (d, area) in face_distortions(geometry, faces, positions)
        .into_iter()
        .zip(geometry.areas())
    {
        sum.add(d, *area);
    }
    sum.finish(domain_area(geometry))
}

/// [`face_distortion`] of the embedding `positions` on each face of the domain (`geometry` and
/// its `faces`), in face order; 0 on an inactive (degenerate) domain face, which has no
/// Jacobian. What a model's faces already have against the domain: the frames between models
/// are measured beyond it ([`crate::FrameInfo::keys`]).
///
/// # Panics
/// If `faces` and `geometry` differ in length or a face index is out of range for `positions`.
pub fn face_distortions(
    geometry: &FaceGeometry,
    faces: &[[u32; 3]],
    positions: &[DVec3],
) -> Vec<f64> {
    assert_eq!(faces.len(), geometry.face_count(), "one face per face");
    faces
        .iter()
        .enumerate()
        .map(|(f, &tri)| {
            if geometry.is_active(f) {
                TangentMap::new(geometry, f).distortion(&Triangle::new(positions, tri))
            } else {
                0.0
            }
        })
        .collect()
}

/// Running area-weighted sum and maximum of [`face_distortion`], in the order the faces are
/// added.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct DistortionSum {
    /// The area-weighted sum of the distortions added.
    pub(crate) weighted: f64,
    /// The largest distortion added.
    pub(crate) max: f64,
}

impl DistortionSum {
    /// Adds a domain face of area `area` and distortion `d` (an inactive face, of area 0, adds
    /// nothing if `d` is 0).
    #[inline(always)]
    pub(crate) fn add(&mut self, d: f64, area: f64) {
        self.weighted += area * d;
        self.max = self.max.max(d);
    }

    /// The mean and the maximum of what was added, for a domain of area `total` (the sum of the
    /// areas added, [`domain_area`]).
    pub(crate) fn finish(self, total: f64) -> Distortion {
        Distortion {
            mean: if total > 0.0 {
                self.weighted / total
            } else {
                0.0
            },
            max: self.max,
        }
    }
}

/// The area of the active faces of a domain, in face order: the total weight of
/// [`DistortionSum`] (inactive faces have area 0).
pub(crate) fn domain_area(geometry: &FaceGeometry) -> f64 {
    geometry.areas().iter().sum()
}

/// The faces whose normal points against the expected one.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Flips {
    /// How many faces are flipped.
    pub count: usize,
    /// The first [`LISTED_FLIPS`] of them, in increasing order.
    pub faces: Vec<u32>,
}

/// Faces of `positions` whose normal points against `expected` (one vector per face, of any
/// length): those with `n · n_expected < 0`.
///
/// Pass the normals the morph asked for: the domain's normals ([`FaceGeometry::normals`]) to
/// check a mesh against the domain, or those of a target gradient field
/// ([`crate::Expected::Normals`]). A face that is degenerate in the
/// frame, or whose expected normal is zero, is not counted.
///
/// # Panics
/// If `expected` and `faces` differ in length or a face index is out of range for `positions`.
pub fn flipped_faces(positions: &[DVec3], faces: &[[u32; 3]], expected: &[DVec3]) -> Flips {
    assert_eq!(expected.len(), faces.len(), "one expected normal per face");
    let mut flips = Flips::default();
    for (f, (&tri, n)) in faces.iter().zip(expected).enumerate() {
        flips.record(f, Triangle::new(positions, tri).facing(*n));
    }
    flips
}

impl Flips {
    /// Counts face `f` if it turns away from its expected normal ([`Triangle::facing`]).
    #[inline]
    pub(crate) fn record(&mut self, f: usize, facing: f64) {
        if facing < 0.0 {
            self.count += 1;
            if self.faces.len() < LISTED_FLIPS {
                self.faces.push(f as u32);
            }
        }
    }
}
