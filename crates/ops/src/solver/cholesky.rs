//! The Cholesky backend: a call's frames gathered into row-major panels, swept through the
//! factor, scattered back, and their residuals.

use nalgebra_sparse::CscMatrix;

use super::factor::Factor;
use super::layout::{Frames, FramesMut, LineRow, PanelRow, Row, panel_width, sweep_frames};
use super::{PoissonSolver, Role, SolveError, SolveStats};

/// The factor of the free-free block of `L`, and what the residuals read of `L`.
#[derive(Debug)]
pub(super) struct Cholesky {
    pub(super) factor: Factor,
    rows: FreeRows,
}

/// The rows of `L` that belong to free vertices, each over the used vertices (free and fixed)
/// in increasing vertex order: `b_v − Σ_u L_vu x_u` is then the residual of free vertex `v`
/// straight from a frame's vertex arrays, without first gathering the right-hand side into the
/// system's order.
#[derive(Debug)]
struct FreeRows {
    offsets: Vec<usize>,
    vertices: Vec<u32>,
    values: Vec<f64>,
    /// `1 / L_vv` of every row, to scale the residual.
    inv_diag: Vec<f64>,
}

impl FreeRows {
    /// The rows of `L` (the full Laplacian) of the free vertices `free`, over the used
    /// vertices; `diag` is the diagonal of the free-free block.
    fn new(l: &CscMatrix<f64>, role: &[Role], free: &[u32], diag: &[f64]) -> Self {
        let mut offsets = Vec::with_capacity(free.len() + 1);
        offsets.push(0);
        let (mut vertices, mut values) = (Vec::new(), Vec::new());
        // `L` is symmetric: column `v` is row `v`.
        for &v in free {
            let col = l.col(v as usize);
            for (&u, &w) in col.row_indices().iter().zip(col.values()) {
                if role[u] != Role::Unused {
                    vertices.push(u as u32);
                    values.push(w);
                }
            }
            offsets.push(vertices.len());
        }
        Self {
            offsets,
            vertices,
            values,
            inv_diag: diag.iter().map(|d| 1.0 / d).collect(),
        }
    }

    /// Row `i` (the `i`-th free vertex): the neighbours and the weights.
    fn row(&self, i: usize) -> (&[u32], &[f64]) {
        let range = self.offsets[i]..self.offsets[i + 1];
        (&self.vertices[range.clone()], &self.values[range])
    }
}

impl Cholesky {
    /// Factors `l_ff`, the free-free block of the full Laplacian `l` (`free[i]` is the vertex of
    /// unknown `i`, `diag` the block's diagonal), with the symbolic part of `old` when `l_ff`
    /// has its pattern ([`Factor::refactor`]).
    pub(super) fn new(
        l: &CscMatrix<f64>,
        l_ff: &CscMatrix<f64>,
        role: &[Role],
        free: &[u32],
        diag: &[f64],
        old: Option<&Factor>,
    ) -> Result<Self, SolveError> {
        let factor = match old.and_then(|old| old.refactor(l_ff, free)) {
            Some(factor) => factor?,
            None => Factor::new(l_ff, free)?,
        };
        Ok(Self {
            factor,
            rows: FreeRows::new(l, role, free, diag),
        })
    }

    /// Solves the first `frames` frames of `b`, `x`, as many at a time as [`sweep_frames`]
    /// says, and returns each frame's statistics.
    pub(super) fn solve<B: Frames + ?Sized, X: FramesMut + ?Sized>(
        &self,
        solver: &PoissonSolver,
        b: &B,
        x: &mut X,
        frames: usize,
    ) -> Vec<SolveStats> {
        let mut stats = Vec::with_capacity(frames);
        let step = sweep_frames();
        for first in (0..frames).step_by(step) {
            let panel = Panel { solver, b, first };
            stats.extend(match (frames - first).min(step) {
                1 => self.panel::<1, { panel_width(1) }, B, X>(panel, x).to_vec(),
                2 => self.panel::<2, { panel_width(2) }, B, X>(panel, x).to_vec(),
                3 => self.panel::<3, { panel_width(3) }, B, X>(panel, x).to_vec(),
                4 => self.panel::<4, { panel_width(4) }, B, X>(panel, x).to_vec(),
                5 => self.panel::<5, { panel_width(5) }, B, X>(panel, x).to_vec(),
                6 => self.panel::<6, { panel_width(6) }, B, X>(panel, x).to_vec(),
                7 => self.panel::<7, { panel_width(7) }, B, X>(panel, x).to_vec(),
                _ => self.panel::<8, { panel_width(8) }, B, X>(panel, x).to_vec(),
            });
        }
        stats
    }

    /// Solves the `F` frames of a panel as one row-major panel of `W = panel_width(F)` columns
    /// in the factor's order (column `c F + f` is coordinate `c` of frame `first + f`) and
    /// returns each frame's statistics.
    fn panel<const F: usize, const W: usize, B: Frames + ?Sized, X: FramesMut + ?Sized>(
        &self,
        panel: Panel<'_, B>,
        x: &mut X,
    ) -> [SolveStats; F] {
        if W.is_multiple_of(8) {
            self.panel_rows::<F, W, B, X, LineRow<W>>(panel, x)
        } else {
            self.panel_rows::<F, W, B, X, Row<W>>(panel, x)
        }
    }

    /// [`Cholesky::panel`] with rows of type `R`.
    fn panel_rows<
        const F: usize,
        const W: usize,
        B: Frames + ?Sized,
        X: FramesMut + ?Sized,
        R: PanelRow<W>,
    >(
        &self,
        Panel { solver, b, first }: Panel<'_, B>,
        x: &mut X,
    ) -> [SolveStats; F] {
        debug_assert!(W == panel_width(F));
        let factor = &self.factor;
        // Gather the right-hand sides in the factor's order (sequential writes).
        let mut panel: Vec<R> = solver.scratch.take();
        panel.extend(factor.vertex.iter().map(|&v| {
            let mut row = [0.0; W];
            for f in 0..F {
                let value = b.value(v as usize, first + f);
                for c in 0..3 {
                    row[c * F + f] = value[c];
                }
            }
            R::new(row)
        }));
        // Move the fixed vertices' terms to the right-hand side.
        solver.fixed_terms(|i, w, v| {
            let row = panel[factor.position[i]].values_mut();
            for f in 0..F {
                let value = x.value(v, first + f);
                for c in 0..3 {
                    row[c * F + f] -= w * value[c];
                }
            }
        });
        factor.solve_in_place(&mut panel);
        // Scatter in vertex order: random reads of the panel, nearly sequential writes.
        for (&v, &r) in solver.free.iter().zip(factor.position.iter()) {
            x.set_row::<F, W>(v as usize, first, panel[r].values());
        }
        solver.scratch.give(panel);
        pulp::Arch::new()
            .dispatch(Residuals::<F, B, X> {
                free: &solver.free,
                rows: &self.rows,
                b,
                x,
                first,
            })
            .map(|residual| SolveStats {
                residual,
                iterations: 0,
            })
    }
}

/// The frames of one panel: the right-hand sides of frames `first..first + F`.
struct Panel<'a, B: ?Sized> {
    solver: &'a PoissonSolver,
    b: &'a B,
    first: usize,
}

impl<B: ?Sized> Clone for Panel<'_, B> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<B: ?Sized> Copy for Panel<'_, B> {}

/// For the `F` frames from `first` on, the largest Jacobi-scaled residual
/// `|b_v − Σ_u L_vu x_u| / L_vv` over the free vertices `v` and the three coordinates, computed
/// from the frames' values in vertex order (cache-friendly on a mesh, and without a copy of the
/// right-hand side), in either layout: side by side, the frames of a coordinate are one SIMD
/// vector. Each frame's value depends on that frame only, with the same operations in either
/// layout. A [`pulp::WithSimd`], so that its loops are compiled for the CPU's SIMD level (the
/// compiler picks the instructions); the operations are the same products and differences
/// either way, so the bits do not change.
struct Residuals<'a, const F: usize, B: Frames + ?Sized, X: Frames + ?Sized> {
    free: &'a [u32],
    rows: &'a FreeRows,
    b: &'a B,
    x: &'a X,
    first: usize,
}

impl<const F: usize, B: Frames + ?Sized, X: Frames + ?Sized> pulp::WithSimd
    for Residuals<'_, F, B, X>
{
    type Output = [f64; F];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> [f64; F] {
        let Self {
            free,
            rows,
            b,
            x,
            first,
        } = self;
        let mut worst = [0.0f64; F];
        for (i, (&v, &inv)) in free.iter().zip(&rows.inv_diag).enumerate() {
            let (neighbours, weights) = rows.row(i);
            // `[c][f]`: for side-by-side frames the frames of a coordinate are one vector.
            let mut r = [[0.0; F]; 3];
            for f in 0..F {
                let value = b.value(v as usize, first + f);
                for c in 0..3 {
                    r[c][f] = value[c];
                }
            }
            for (&u, &w) in neighbours.iter().zip(weights) {
                for f in 0..F {
                    let xu = x.value(u as usize, first + f);
                    for c in 0..3 {
                        r[c][f] -= w * xu[c];
                    }
                }
            }
            // `f64::max` passes over a NaN (the caller checks the positions).
            for f in 0..F {
                for rc in &r {
                    worst[f] = worst[f].max((rc[f] * inv).abs());
                }
            }
        }
        worst
    }
}
