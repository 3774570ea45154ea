//! The conjugate-gradient backend, for meshes whose factor would not fit in memory.

use nalgebra_sparse::CscMatrix;

use super::layout::{Frames, FramesMut};
use super::{PoissonSolver, SolveError, SolveStats};

/// Jacobi-preconditioned conjugate gradient on the free-free block of `L`.
#[derive(Debug)]
pub(super) struct Cg {
    /// The free-free block of `L` (symmetric, so column `i` is also row `i`).
    l_ff: CscMatrix<f64>,
    /// Stopping tolerance, relative to the bounding-box diagonal.
    pub(super) tolerance: f64,
    /// Iteration cap; reaching it is an error.
    pub(super) max_iterations: usize,
}

impl Cg {
    pub(super) fn new(l_ff: CscMatrix<f64>, tolerance: f64, max_iterations: usize) -> Self {
        Self {
            l_ff,
            tolerance,
            max_iterations,
        }
    }

    /// Solves the first `frames` frames of `b`, `x`, one after another and each coordinate on
    /// its own, each from the free values `x` holds for it.
    pub(super) fn solve<B: Frames + ?Sized, X: FramesMut + ?Sized>(
        &self,
        solver: &PoissonSolver,
        b: &B,
        x: &mut X,
        frames: usize,
    ) -> Result<Vec<SolveStats>, SolveError> {
        let wanted = self.tolerance * solver.diagonal;
        let mut stats = Vec::with_capacity(frames);
        for f in 0..frames {
            let mut frame = SolveStats::default();
            for c in 0..3 {
                let mut rhs: Vec<f64> = solver
                    .free
                    .iter()
                    .map(|&v| b.value(v as usize, f)[c])
                    .collect();
                solver.fixed_terms(|i, w, v| rhs[i] -= w * x.value(v, f)[c]);
                let mut sol: Vec<f64> = solver
                    .free
                    .iter()
                    .map(|&v| x.value(v as usize, f)[c])
                    .collect();
                let (iterations, residual) = self.iterate(&solver.diag_ff, &rhs, &mut sol, wanted);
                if residual > wanted {
                    return Err(SolveError::NotConverged {
                        iterations,
                        residual,
                        wanted,
                    });
                }
                for (i, &v) in solver.free.iter().enumerate() {
                    x.set(v as usize, f, c, sol[i]);
                }
                frame.iterations += iterations;
                frame.residual = frame.residual.max(residual);
            }
            stats.push(frame);
        }
        Ok(stats)
    }

    /// `y = L_ff x`.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        y.fill(0.0);
        for (c, &xc) in x.iter().enumerate() {
            let col = self.l_ff.col(c);
            for (&r, &w) in col.row_indices().iter().zip(col.values()) {
                y[r] += w * xc;
            }
        }
    }

    /// Jacobi-preconditioned CG on `L_ff x = rhs` from the given `x`, until the Jacobi-scaled
    /// residual (`diag` is the diagonal of `L_ff`) is at most `wanted` or the iteration cap is
    /// reached. Returns the iterations and the final Jacobi-scaled residual.
    fn iterate(&self, diag: &[f64], rhs: &[f64], x: &mut [f64], wanted: f64) -> (usize, f64) {
        let nf = x.len();
        let mut r = vec![0.0; nf];
        self.apply(x, &mut r);
        for (ri, bi) in r.iter_mut().zip(rhs) {
            *ri = bi - *ri;
        }
        let scaled_max = |r: &[f64]| {
            r.iter()
                .zip(diag)
                .map(|(r, d)| (r / d).abs())
                .fold(0.0, f64::max)
        };
        let mut z: Vec<f64> = r.iter().zip(diag).map(|(r, d)| r / d).collect();
        let mut p = z.clone();
        let mut rz: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
        let mut q = vec![0.0; nf];
        let mut residual = scaled_max(&r);
        let mut it = 0;
        while residual > wanted && it < self.max_iterations {
            self.apply(&p, &mut q);
            let pq: f64 = p.iter().zip(&q).map(|(a, b)| a * b).sum();
            if pq <= 0.0 {
                break;
            }
            let alpha = rz / pq;
            for i in 0..nf {
                x[i] += alpha * p[i];
                r[i] -= alpha * q[i];
                z[i] = r[i] / diag[i];
            }
            let rz_next: f64 = r.iter().zip(&z).map(|(a, b)| a * b).sum();
            let beta = rz_next / rz;
            rz = rz_next;
            for i in 0..nf {
                p[i] = z[i] + beta * p[i];
            }
            residual = scaled_max(&r);
            it += 1;
        }
        (it, residual)
    }
}
