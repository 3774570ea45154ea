//! Rotations: polar decomposition, and the axis-angle (rotation vector) logarithm and
//! exponential.

use glam::{DMat3, DQuat, DVec3};

/// Polar decomposition `H = R S` of a 3 × 3 matrix: `R` a rotation (`det R = +1`) and `S = Rᵀ H`.
///
/// For `det H > 0` (the transform between two right-handed face frames of non-inverted faces),
/// `R` is the orthogonal polar factor, found by Higham's scaled Newton iteration, and `S` is the
/// symmetric positive definite stretch (symmetric to rounding: `R S` reproduces `H` to rounding,
/// which keeps the end points of an interpolation exact; [`crate::FaceTransforms`] keeps its
/// lower triangle, which is as close).
///
/// For `det H ≤ 0` (a face inverted between the two models) the closest rotation is taken from
/// the singular value decomposition with the smallest singular direction flipped, and `S = Rᵀ H`
/// is then symmetric with one negative eigenvalue. Returns `None` only when `H` is not finite.
pub fn polar(h: DMat3) -> Option<(DMat3, DMat3)> {
    if !h.is_finite() {
        return None;
    }
    let r = if h.determinant() > 0.0 {
        newton_polar(h).unwrap_or_else(|| svd_rotation(h))
    } else {
        svd_rotation(h)
    };
    Some((r, r.transpose() * h))
}

/// Orthogonal polar factor by the scaled Newton iteration `X ← ½ (γ X + γ⁻¹ X⁻ᵀ)`, with the
/// determinant scaling `γ = |det X|^(-1/3)` until close, then unscaled steps.
fn newton_polar(h: DMat3) -> Option<DMat3> {
    let mut x = h;
    for _ in 0..40 {
        let det = x.determinant();
        if !(det.is_finite() && det > 0.0) {
            return None;
        }
        let inv_t = x.inverse().transpose();
        let change = (x - inv_t)
            .to_cols_array()
            .iter()
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        let gamma = if change > 1e-2 {
            det.powf(-1.0 / 3.0)
        } else {
            1.0
        };
        let next = (x * gamma + inv_t * (1.0 / gamma)) * 0.5;
        let step = (next - x)
            .to_cols_array()
            .iter()
            .map(|v| v.abs())
            .fold(0.0, f64::max);
        x = next;
        if step <= 4.0 * f64::EPSILON {
            return Some(x);
        }
    }
    // Quadratic convergence makes 40 steps far more than enough for any finite H with det > 0;
    // accept the last iterate if it is orthogonal to working precision.
    let err = (x.transpose() * x - DMat3::IDENTITY)
        .to_cols_array()
        .iter()
        .map(|v| v.abs())
        .fold(0.0, f64::max);
    (err < 1e-12).then_some(x)
}

/// The rotation closest to `h` (Frobenius norm) with determinant +1, from the SVD.
fn svd_rotation(h: DMat3) -> DMat3 {
    let m = nalgebra::Matrix3::from_column_slice(&h.to_cols_array());
    let svd = m.svd_unordered(true, true);
    let (Some(mut u), Some(v_t)) = (svd.u, svd.v_t) else {
        return DMat3::IDENTITY;
    };
    let mut r = u * v_t;
    if r.determinant() < 0.0 {
        let smallest = svd.singular_values.imin();
        let mut col = u.column_mut(smallest);
        col.neg_mut();
        r = u * v_t;
    }
    DMat3::from_cols_slice(r.as_slice())
}

/// The rotation vector `ω` of a rotation matrix: axis times angle, with the angle in `[0, π]`.
///
/// Computed through the unit quaternion (Shepperd's method, numerically safe for every angle)
/// with `w ≥ 0`, and `ω = 2 atan2(|v|, w) · v / |v|`, which stays accurate for tiny angles.
/// At exactly π the direction of the axis is a free choice (both ways round are the same
/// rotation): that ambiguity is the known weak spot of the representation.
pub(crate) fn log_rotation(r: DMat3) -> DVec3 {
    let mut q = DQuat::from_mat3(&r).normalize();
    if q.w < 0.0 {
        q = -q;
    }
    let v = DVec3::new(q.x, q.y, q.z);
    let s = v.length();
    if s == 0.0 {
        return DVec3::ZERO;
    }
    v * (2.0 * s.atan2(q.w) / s)
}

/// The rotation matrix `R(ω) = exp([ω]×)` of a rotation vector.
pub fn exp_rotation(omega: DVec3) -> DMat3 {
    DMat3::from_quat(DQuat::from_scaled_axis(omega))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn max_abs(m: DMat3) -> f64 {
        m.to_cols_array()
            .iter()
            .map(|v| v.abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn log_and_exp_are_inverse_over_the_whole_range() {
        let axis = DVec3::new(0.3, -0.5, 0.8).normalize();
        for angle in [0.0, 1e-12, 1e-6, 0.5, 2.0, 3.0, std::f64::consts::PI - 1e-9] {
            let w = axis * angle;
            let r = exp_rotation(w);
            let back = log_rotation(r);
            assert!(
                (back - w).length() < 1e-12 * angle.max(1.0),
                "{angle}: {back}"
            );
        }
    }

    #[test]
    fn polar_of_rotation_times_stretch() {
        let r = exp_rotation(DVec3::new(0.4, 1.1, -0.7));
        let s = DMat3::from_cols(
            DVec3::new(1.5, 0.2, 0.1),
            DVec3::new(0.2, 0.8, -0.3),
            DVec3::new(0.1, -0.3, 1.2),
        );
        let (rr, ss) = polar(r * s).unwrap();
        assert!(max_abs(rr - r) < 1e-13);
        assert!(max_abs(ss - s) < 1e-13);
        assert!((rr.determinant() - 1.0).abs() < 1e-14);
    }

    #[test]
    fn polar_of_an_inversion_is_still_a_rotation() {
        let h = DMat3::from_diagonal(DVec3::new(1.0, 2.0, -0.5));
        let (r, s) = polar(h).unwrap();
        assert!((r.determinant() - 1.0).abs() < 1e-12);
        assert!(max_abs(r * s - h) < 1e-13);
        assert!(polar(DMat3::from_diagonal(DVec3::new(f64::NAN, 1.0, 1.0))).is_none());
    }
}
