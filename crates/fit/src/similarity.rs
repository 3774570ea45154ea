//! The initial similarity transform from the landmarks (Umeyama 1991).

use glam::DMat3;
use nalgebra::{Matrix3, Vector3};
use psi_mesh::DVec3;
use serde::Serialize;

/// Landmarks the similarity needs: three points not on one line fix a rotation, a scale and a
/// translation.
pub const MIN_LANDMARKS: usize = 3;

/// Below this ratio of the second to the largest principal spread, the source landmarks count as
/// lying on one line.
const COLLINEAR: f64 = 1e-6;

/// `p ↦ scale · rotation · p + translation`, with `rotation` a proper rotation (det +1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Similarity {
    /// Uniform scale, positive.
    pub scale: f64,
    /// Rotation matrix, rows then columns.
    pub rotation: [[f64; 3]; 3],
    /// Translation.
    pub translation: [f64; 3],
}

/// Why no similarity fits the landmarks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimilarityError {
    /// Fewer than [`MIN_LANDMARKS`] pairs.
    #[error("{found} landmarks given; the initial similarity needs at least {MIN_LANDMARKS}")]
    TooFew {
        /// Pairs given.
        found: usize,
    },
    /// The source landmarks lie on one line (or coincide): the rotation about it is free.
    #[error(
        "the source landmarks lie on one line (or coincide): a similarity needs at least {MIN_LANDMARKS} not on one line"
    )]
    Collinear,
    /// The target points coincide: the scale would be zero.
    #[error("the landmarks' target points all coincide")]
    TargetsCoincide,
}

impl Similarity {
    /// The identity transform.
    pub const IDENTITY: Similarity = Similarity {
        scale: 1.0,
        rotation: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
        translation: [0.0; 3],
    };

    /// The least-squares similarity taking `from[i]` to `to[i]`: Umeyama, "Least-squares
    /// estimation of transformation parameters between two point patterns" (IEEE PAMI 13(4),
    /// 1991), which is Horn's closed form with the reflection excluded: a mirrored set of
    /// landmarks gets the best proper rotation, not a mirror.
    ///
    /// # Panics
    /// If the slices differ in length.
    pub fn fit(from: &[DVec3], to: &[DVec3]) -> Result<Self, SimilarityError> {
        assert_eq!(from.len(), to.len(), "one target per source point");
        let n = from.len();
        if n < MIN_LANDMARKS {
            return Err(SimilarityError::TooFew { found: n });
        }
        let mean = |ps: &[DVec3]| ps.iter().fold(DVec3::ZERO, |a, &p| a + p) / n as f64;
        let (mu_x, mu_y) = (mean(from), mean(to));
        let v = |p: DVec3| Vector3::new(p.x, p.y, p.z);
        let mut cov_xy = Matrix3::zeros();
        let mut cov_xx = Matrix3::zeros();
        let mut var_x = 0.0;
        let mut var_y = 0.0;
        for (&x, &y) in from.iter().zip(to) {
            let (dx, dy) = (v(x - mu_x), v(y - mu_y));
            cov_xy += dy * dx.transpose();
            cov_xx += dx * dx.transpose();
            var_x += dx.norm_squared();
            var_y += dy.norm_squared();
        }
        let spread = cov_xx.symmetric_eigenvalues();
        let (largest, second) = {
            let mut s = [spread[0], spread[1], spread[2]];
            s.sort_by(|a, b| b.total_cmp(a));
            (s[0], s[1])
        };
        if largest <= 0.0 || second <= COLLINEAR * largest {
            return Err(SimilarityError::Collinear);
        }
        if var_y <= COLLINEAR * COLLINEAR * var_x {
            return Err(SimilarityError::TargetsCoincide);
        }
        let svd = cov_xy.svd(true, true);
        let (Some(u), Some(v_t)) = (svd.u, svd.v_t) else {
            unreachable!("both factors were asked for");
        };
        let mut s = Matrix3::identity();
        if u.determinant() * v_t.determinant() < 0.0 {
            s[(2, 2)] = -1.0;
        }
        // nalgebra sorts the singular values in decreasing order, so the flipped one is the
        // smallest, as Umeyama's theorem requires.
        let r = u * s * v_t;
        let trace_ds: f64 = (0..3).map(|i| svd.singular_values[i] * s[(i, i)]).sum();
        let scale = trace_ds / var_x;
        let rotation = [
            [r[(0, 0)], r[(0, 1)], r[(0, 2)]],
            [r[(1, 0)], r[(1, 1)], r[(1, 2)]],
            [r[(2, 0)], r[(2, 1)], r[(2, 2)]],
        ];
        let mut out = Similarity {
            scale,
            rotation,
            translation: [0.0; 3],
        };
        let t = mu_y - out.linear() * mu_x;
        out.translation = t.to_array();
        Ok(out)
    }

    /// `scale · rotation` as a matrix.
    pub fn linear(&self) -> DMat3 {
        let r = self.rotation;
        DMat3::from_cols(
            DVec3::new(r[0][0], r[1][0], r[2][0]),
            DVec3::new(r[0][1], r[1][1], r[2][1]),
            DVec3::new(r[0][2], r[1][2], r[2][2]),
        ) * self.scale
    }

    /// The image of `p`.
    pub fn apply(&self, p: DVec3) -> DVec3 {
        self.linear() * p + DVec3::from_array(self.translation)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn points() -> Vec<DVec3> {
        vec![
            DVec3::new(0.0, 0.0, 0.0),
            DVec3::new(1.0, 0.2, -0.3),
            DVec3::new(-0.4, 1.5, 0.1),
            DVec3::new(0.3, -0.2, 2.0),
            DVec3::new(0.9, 0.8, 0.7),
        ]
    }

    #[test]
    fn recovers_an_exact_similarity() {
        let q = DQuat::from_axis_angle(DVec3::new(1.0, -2.0, 0.5).normalize(), 2.7);
        let (s, t) = (3.5, DVec3::new(10.0, -4.0, 2.5));
        let from = points();
        let to: Vec<DVec3> = from.iter().map(|&p| s * (q * p) + t).collect();
        let fit = Similarity::fit(&from, &to).unwrap();
        assert!((fit.scale - s).abs() < 1e-12);
        let r = DMat3::from_quat(q);
        assert!((fit.linear() - r * s).abs_diff_eq(DMat3::ZERO, 1e-12));
        for (p, q) in from.iter().zip(&to) {
            assert!((fit.apply(*p) - *q).length() < 1e-12);
        }
        // Three points are enough.
        let three = Similarity::fit(&from[..3], &to[..3]).unwrap();
        assert!((three.apply(from[4]) - to[4]).length() < 1e-12);
    }

    #[test]
    fn a_mirrored_set_gets_a_proper_rotation() {
        let from = points();
        let to: Vec<DVec3> = from.iter().map(|p| DVec3::new(-p.x, p.y, p.z)).collect();
        let fit = Similarity::fit(&from, &to).unwrap();
        assert!((fit.linear().determinant() - fit.scale.powi(3)).abs() < 1e-9);
        assert!(fit.scale > 0.0);
    }

    #[test]
    fn noisy_landmarks_give_the_least_squares_fit() {
        let from = points();
        let noise = [0.01, -0.02, 0.015, 0.0, -0.005];
        let to: Vec<DVec3> = from
            .iter()
            .zip(noise)
            .map(|(&p, e)| 2.0 * p + DVec3::splat(e))
            .collect();
        let fit = Similarity::fit(&from, &to).unwrap();
        let cost = |s: &Similarity| -> f64 {
            from.iter()
                .zip(&to)
                .map(|(p, q)| (s.apply(*p) - *q).length_squared())
                .sum()
        };
        let best = cost(&fit);
        for delta in [1e-4, -1e-4] {
            let mut other = fit;
            other.scale += delta;
            assert!(cost(&other) > best);
            let mut moved = fit;
            moved.translation[1] += delta;
            assert!(cost(&moved) > best);
        }
    }

    #[test]
    fn degenerate_landmarks_are_refused() {
        let line: Vec<DVec3> = (0..5).map(|i| DVec3::X * i as f64).collect();
        assert_eq!(
            Similarity::fit(&line, &points()),
            Err(SimilarityError::Collinear)
        );
        assert_eq!(
            Similarity::fit(&points()[..2], &points()[..2]),
            Err(SimilarityError::TooFew { found: 2 })
        );
        let same = vec![DVec3::ONE; 5];
        assert_eq!(
            Similarity::fit(&points(), &same),
            Err(SimilarityError::TargetsCoincide)
        );
    }
}
