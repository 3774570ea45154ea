//! Whole-mesh and per-face measurements: volume, area, distortion, flipped faces.

use glam::{DMat3, DVec3};
use psi_ops::FaceGeometry;

/// How many flipped faces [`Flips::faces`] names before it only counts.
pub const LISTED_FLIPS: usize = 16;

/// The mean of the vertex positions: the apex of the cones that [`signed_volume`] adds up.
/// Every vertex counts, also one that no face uses. Zero for an empty point set.
pub fn vertex_centroid(positions: &[DVec3]) -> DVec3 {
    if positions.is_empty() {
        return DVec3::ZERO;
    }
    positions.iter().sum::<DVec3>() / positions.len() as f64
}

/// The three corner positions of a face.
fn corners(positions: &[DVec3], [a, b, c]: [u32; 3]) -> [DVec3; 3] {
    [
        positions[a as usize],
        positions[b as usize],
        positions[c as usize],
    ]
}

/// Six times the signed volume of the tetrahedron from `apex` to the face.
fn six_cone([x0, x1, x2]: [DVec3; 3], apex: DVec3) -> f64 {
    (x0 - apex).dot((x1 - apex).cross(x2 - apex))
}

/// Signed volume by the divergence theorem: the sum over the faces of the signed volumes of the
/// tetrahedra from the vertex centroid ([`vertex_centroid`]) to each face.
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
    let apex = vertex_centroid(positions);
    let six: f64 = faces
        .iter()
        .map(|&tri| six_cone(corners(positions, tri), apex))
        .sum();
    six / 6.0
}

/// Total area of the faces.
///
/// # Panics
/// If a face index is out of range for `positions`.
pub fn surface_area(positions: &[DVec3], faces: &[[u32; 3]]) -> f64 {
    let twice: f64 = faces
        .iter()
        .map(|&tri| psi_mesh::face_cross(positions, tri).length())
        .sum();
    0.5 * twice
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
/// That form has no cancellation: a similarity gives a few ulps, not `√ε`.
pub fn face_distortion(jacobian: DMat3, normal: DVec3) -> f64 {
    gram_distortion(tangent_gram(jacobian, normal))
}

/// The Gram matrix `[a, b, c]` of `J t1, J t2` for a tangent basis of the face.
fn tangent_gram(jacobian: DMat3, normal: DVec3) -> [f64; 3] {
    let (t1, t2) = tangent_basis(normal);
    let (u, v) = (jacobian * t1, jacobian * t2);
    [u.length_squared(), u.dot(v), v.length_squared()]
}

/// [`face_distortion`] from the Gram matrix of [`tangent_gram`].
fn gram_distortion([a, b, c]: [f64; 3]) -> f64 {
    let sum = a + c;
    if sum == 0.0 {
        return 0.0;
    }
    let product = (a * c - b * b).max(0.0).sqrt();
    let gap = (a - c) * (a - c) + 4.0 * b * b;
    (gap / (2.0 * sum * (sum + 2.0 * product))).sqrt()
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
    assert_eq!(faces.len(), geometry.face_count(), "one face per face");
    let mut sum = DistortionSum::default();
    for (f, &tri) in faces.iter().enumerate() {
        sum.add(geometry, f, tri, positions);
    }
    sum.finish()
}

/// Faces whose Gram matrices [`DistortionSum`] collects before it evaluates them.
const CHUNK: usize = 32;

/// Running area-weighted sum and maximum of [`face_distortion`].
///
/// The Gram matrices of the faces are collected in chunks and only then turned into distortions:
/// that last step is a chain of square roots and divisions, and a short loop over a chunk lets
/// the processor overlap the chains of many faces (about a third faster than one face at a
/// time, measured on the benchmark torus).
struct DistortionSum {
    gram: [[f64; 3]; CHUNK],
    area: [f64; CHUNK],
    len: usize,
    weighted: f64,
    total: f64,
    max: f64,
}

impl Default for DistortionSum {
    fn default() -> Self {
        Self {
            gram: [[0.0; 3]; CHUNK],
            area: [0.0; CHUNK],
            len: 0,
            weighted: 0.0,
            total: 0.0,
            max: 0.0,
        }
    }
}

impl DistortionSum {
    /// Adds face `f` (corners `tri`) of the embedding `positions`, if it is active.
    fn add(&mut self, geometry: &FaceGeometry, f: usize, tri: [u32; 3], positions: &[DVec3]) {
        if !geometry.is_active(f) {
            return;
        }
        self.gram[self.len] =
            tangent_gram(geometry.jacobian(f, tri, positions), geometry.normals()[f]);
        self.area[self.len] = geometry.areas()[f];
        self.len += 1;
        if self.len == CHUNK {
            self.flush();
        }
    }

    /// Turns the collected Gram matrices into distortions and adds them up.
    fn flush(&mut self) {
        for (&gram, &area) in self.gram[..self.len].iter().zip(&self.area) {
            let d = gram_distortion(gram);
            self.weighted += area * d;
            self.total += area;
            self.max = self.max.max(d);
        }
        self.len = 0;
    }

    fn finish(mut self) -> Distortion {
        self.flush();
        Distortion {
            mean: if self.total > 0.0 {
                self.weighted / self.total
            } else {
                0.0
            },
            max: self.max,
        }
    }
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
/// Pass the normals the morph asked for: [`field_normals`] of the target gradient field, or the
/// domain's normals ([`FaceGeometry::normals`]) to check a mesh against the domain. A face that
/// is degenerate in the frame, or whose expected normal is zero, is not counted.
///
/// # Panics
/// If `expected` and `faces` differ in length or a face index is out of range for `positions`.
pub fn flipped_faces(positions: &[DVec3], faces: &[[u32; 3]], expected: &[DVec3]) -> Flips {
    assert_eq!(expected.len(), faces.len(), "one expected normal per face");
    let mut flips = Flips::default();
    for (f, (&tri, n)) in faces.iter().zip(expected).enumerate() {
        flips.record(f, psi_mesh::face_cross(positions, tri), *n);
    }
    flips
}

impl Flips {
    /// Counts face `f` if its `cross` product points against `expected`.
    fn record(&mut self, f: usize, cross: DVec3, expected: DVec3) {
        if cross.dot(expected) < 0.0 {
            self.count += 1;
            if self.faces.len() < LISTED_FLIPS {
                self.faces.push(f as u32);
            }
        }
    }
}

/// The unit normals that a per-face gradient field asks for: the image of the domain face's
/// plane under `G_T`, oriented as `G t1 × G t2` for a tangent basis with `t1 × t2 = n_T`. For
/// the Jacobians of an embedding this is that embedding's face normal; for the target field of a
/// morph (`G_T = P_T(t) J_T(V_r)`) it is the normal the Poisson solve aims at. Zero for inactive
/// domain faces and where `G_T` collapses the face plane.
///
/// # Panics
/// If `field` and `geometry` differ in length.
pub fn field_normals(geometry: &FaceGeometry, field: &[DMat3]) -> Vec<DVec3> {
    assert_eq!(field.len(), geometry.face_count(), "one matrix per face");
    field
        .iter()
        .zip(geometry.normals())
        .enumerate()
        .map(|(f, (g, &n))| {
            if !geometry.is_active(f) {
                return DVec3::ZERO;
            }
            let (t1, t2) = tangent_basis(n);
            (*g * t1).cross(*g * t2).normalize_or_zero()
        })
        .collect()
}
