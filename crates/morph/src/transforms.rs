//! Per-face transforms between two models.

use glam::{DMat3, DQuat, DVec3};
use psi_mesh::TriMesh;

use crate::rotation::{exp_rotation, log_rotation, polar};
use crate::sin_cos::sin_cos;
use psi_ops::simd8::FirstLane;

/// The frame of a face: edges `v2 − v1`, `v3 − v1` and the unit normal, as columns.
fn face_frame(mesh: &TriMesh, f: usize) -> DMat3 {
    let [a, b, c] = mesh.corners(f);
    let n = mesh.face_cross(f).normalize_or_zero();
    DMat3::from_cols(b - a, c - a, n)
}

/// The transforms taking every face of model `a` to the same face of model `b`.
///
/// For face `T`, `H_T = F_b F_a⁻¹` with `F = [v2 − v1, v3 − v1, n]`, decomposed as `H = R S`
/// ([`crate::rotation::polar`]); `R` is stored as a rotation vector `ω` (`|ω| ≤ π`, computed
/// through the unit quaternion, accurate for every angle), and `S`, symmetric to rounding, by its
/// lower triangle (the stretch used everywhere is that triangle mirrored, exactly symmetric).
/// `H` maps `a`'s face edges to `b`'s and `a`'s normal to `b`'s, so `H J_T(V_a) = J_T(V_b)` on
/// any domain mesh: that is what makes the end points of the interpolation exact.
///
/// A face that is degenerate in `a` has no such transform; it is marked *singular* and is blended
/// linearly (its Jacobians are interpolated directly), which still reproduces both end points.
#[derive(Debug, Clone)]
pub struct FaceTransforms {
    rotations: Vec<DVec3>,
    /// Per face, what [`FaceTransforms::at`] needs of `ω` whatever `h` is: the unit axis and half
    /// the angle (all zero for no rotation), so a frame costs no square root or division.
    axes: Vec<[f64; 4]>,
    /// `S` by its lower triangle, [`FaceTransforms::stretches`].
    stretches: Vec<[f64; 6]>,
    singular: Vec<u32>,
    is_singular: Vec<bool>,
}

impl FaceTransforms {
    /// Computes the transforms from `a` to `b`, which must share their faces.
    ///
    /// # Panics
    /// If the meshes have different face counts.
    pub fn between(a: &TriMesh, b: &TriMesh) -> Self {
        assert_eq!(
            a.face_count(),
            b.face_count(),
            "models must share their faces"
        );
        let m = a.face_count();
        let mut is_singular = vec![false; m];
        for f in a.degenerate_faces() {
            is_singular[f as usize] = true;
        }
        let mut rotations = Vec::with_capacity(m);
        let mut stretches = Vec::with_capacity(m);
        for f in 0..m {
            let decomposed = if is_singular[f] {
                None
            } else {
                polar(face_frame(b, f) * face_frame(a, f).inverse())
            };
            match decomposed {
                Some((r, s)) => {
                    rotations.push(log_rotation(r));
                    stretches.push(lower_triangle(s));
                }
                None => {
                    is_singular[f] = true;
                    rotations.push(DVec3::ZERO);
                    stretches.push(lower_triangle(DMat3::IDENTITY));
                }
            }
        }
        let singular = (0..m as u32).filter(|&f| is_singular[f as usize]).collect();
        Self {
            axes: axes(&rotations),
            rotations,
            stretches,
            singular,
            is_singular,
        }
    }

    /// The identity transforms of a model to itself.
    pub(crate) fn identity(face_count: usize) -> Self {
        Self {
            rotations: vec![DVec3::ZERO; face_count],
            axes: vec![[0.0; 4]; face_count],
            stretches: vec![lower_triangle(DMat3::IDENTITY); face_count],
            singular: Vec::new(),
            is_singular: vec![false; face_count],
        }
    }

    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.rotations.len()
    }

    /// The rotation vector `ω` of every face.
    pub fn rotations(&self) -> &[DVec3] {
        &self.rotations
    }

    /// Replaces the rotation vectors, e.g. with other branches `ω + 2πk ω̂` of the same rotations.
    ///
    /// # Panics
    /// If the count differs from the face count.
    pub(crate) fn set_rotations(&mut self, rotations: Vec<DVec3>) {
        assert_eq!(
            rotations.len(),
            self.rotations.len(),
            "one rotation per face"
        );
        self.axes = axes(&rotations);
        self.rotations = rotations;
    }

    /// The stretch `S` of every face by its lower triangle, column by column:
    /// `[S₀₀, S₁₀, S₂₀, S₁₁, S₂₁, S₂₂]`.
    pub fn stretches(&self) -> &[[f64; 6]] {
        &self.stretches
    }

    /// The stretch `S` of face `f`: the symmetric matrix of its lower triangle.
    pub fn stretch(&self, f: usize) -> DMat3 {
        let [s00, s10, s20, s11, s21, s22] = self.stretches[f];
        DMat3::from_cols(
            DVec3::new(s00, s10, s20),
            DVec3::new(s10, s11, s21),
            DVec3::new(s20, s21, s22),
        )
    }

    /// Faces without a transform (degenerate in the first model), in increasing order.
    pub fn singular_faces(&self) -> &[u32] {
        &self.singular
    }

    /// True when face `f` has no transform and is blended linearly.
    pub fn is_singular(&self, f: usize) -> bool {
        self.is_singular[f]
    }

    /// `H_h = R(h ω) ((1 − h) I + h S)` of face `f` (paper Eq. 11): exactly the identity at
    /// `h = 0`, the full transform (to rounding) at `h = 1`.
    ///
    /// This runs once per face and frame, so it is written for speed: the rotation comes from
    /// the unit quaternion `(sin(hθ/2) â, cos(hθ/2))` with the axis `â` and the half angle `θ/2`
    /// stored per face, and the stretch is built from its non-zero terms only (the same values as
    /// `(1 − h) I + h S`). The sine and cosine are those of the panel assembly
    /// (`sin_cos.rs`), so a face turns by the same rotation in either; inlined, so
    /// that within the interpolator's SIMD dispatch its fused multiply-adds are instructions.
    #[inline(always)]
    pub fn at(&self, f: usize, h: f64) -> DMat3 {
        let [x, y, z, half] = self.axes[f];
        let (sin, cos) = sin_cos(FirstLane, h * half);
        let rotation = DMat3::from_quat(DQuat::from_xyzw(x * sin, y * sin, z * sin, cos));
        let [s00, s10, s20, s11, s21, s22] = self.stretches[f];
        let k = 1.0 - h;
        let stretch = DMat3::from_cols(
            DVec3::new(k + h * s00, h * s10, h * s20),
            DVec3::new(h * s10, k + h * s11, h * s21),
            DVec3::new(h * s20, h * s21, k + h * s22),
        );
        rotation * stretch
    }

    /// The unit axis and half the angle `[â, θ/2]` of face `f`'s rotation (all zero for none).
    pub(crate) fn axis(&self, f: usize) -> [f64; 4] {
        self.axes[f]
    }

    /// The full transform `H = R S` of face `f`.
    pub fn full(&self, f: usize) -> DMat3 {
        exp_rotation(self.rotations[f]) * self.stretch(f)
    }
}

/// The lower triangle of `s`, column by column.
fn lower_triangle(s: DMat3) -> [f64; 6] {
    [
        s.x_axis.x, s.x_axis.y, s.x_axis.z, s.y_axis.y, s.y_axis.z, s.z_axis.z,
    ]
}

/// The unit axis and half angle `[â, θ/2]` of every rotation vector `ω = θ â` (zero for `ω = 0`).
fn axes(rotations: &[DVec3]) -> Vec<[f64; 4]> {
    rotations
        .iter()
        .map(|w| {
            let angle = w.length();
            if angle > 0.0 {
                let axis = *w / angle;
                [axis.x, axis.y, axis.z, 0.5 * angle]
            } else {
                [0.0; 4]
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use psi_mesh::shapes;

    #[test]
    fn rigid_rotation_gives_the_same_rotation_on_every_face() {
        let a = shapes::icosphere(2);
        let w = DVec3::new(0.2, 1.0, -0.4);
        let r = exp_rotation(w);
        let b = a
            .with_positions(a.positions().iter().map(|p| r * *p + DVec3::X).collect())
            .unwrap();
        let t = FaceTransforms::between(&a, &b);
        assert!(t.singular_faces().is_empty());
        for f in 0..t.face_count() {
            assert!((t.rotations()[f] - w).length() < 1e-12);
            let s = t.stretch(f) - DMat3::IDENTITY;
            assert!(s.to_cols_array().iter().all(|v| v.abs() < 1e-12));
            assert!(
                (t.at(f, 0.0) - DMat3::IDENTITY)
                    .to_cols_array()
                    .iter()
                    .all(|v| v.abs() < 1e-15)
            );
        }
    }

    #[test]
    fn no_rotation_at_h_zero_is_exactly_the_identity() {
        assert_eq!(sin_cos(FirstLane, 0.0), (0.0, 1.0));
        let a = shapes::icosphere(1);
        let r = exp_rotation(DVec3::new(0.3, -2.0, 1.0));
        let b = a
            .with_positions(a.positions().iter().map(|p| r * *p * 1.5).collect())
            .unwrap();
        let t = FaceTransforms::between(&a, &b);
        for f in 0..t.face_count() {
            assert_eq!(t.at(f, 0.0), DMat3::IDENTITY);
        }
    }

    #[test]
    fn degenerate_source_faces_are_singular() {
        let p = vec![DVec3::ZERO, DVec3::X, DVec3::new(2.0, 0.0, 0.0), DVec3::Y];
        let a = TriMesh::try_new(p, vec![[0, 1, 2], [0, 1, 3]]).unwrap();
        let b = a
            .with_positions(vec![
                DVec3::ZERO,
                DVec3::X,
                DVec3::new(1.0, 1.0, 0.0),
                DVec3::Y,
            ])
            .unwrap();
        let t = FaceTransforms::between(&a, &b);
        assert_eq!(t.singular_faces(), &[0]);
        assert!(t.is_singular(0) && !t.is_singular(1));
    }
}
