//! The two triangular sweeps of a [`Factor`] over a row-major panel, tiled and in explicit
//! SIMD compiled for the CPU.

use super::factor::Factor;
use super::layout::PanelRow;

/// What the sweeps read of one supernode: its unknowns `start..end` (in the factor's order),
/// its columns stored column-major in `values` with leading dimension [`Block::ld`], the rows
/// below it (`pattern`, rows of the panel past `end`) and the reciprocal diagonal.
#[derive(Clone, Copy)]
pub(super) struct Block<'a> {
    pub(super) start: usize,
    pub(super) end: usize,
    pub(super) values: &'a [f64],
    pub(super) pattern: &'a [usize],
    pub(super) inv_diag: &'a [f64],
}

impl Block<'_> {
    /// The leading dimension of the column-major block: the supernode's rows and the rows below.
    fn ld(&self) -> usize {
        (self.end - self.start) + self.pattern.len()
    }

    /// The block's values, leading dimension, pattern, end and reciprocal diagonal.
    #[inline(always)]
    fn parts(&self) -> (&[f64], usize, &[usize], usize, &[f64]) {
        (
            self.values,
            self.ld(),
            self.pattern,
            self.end,
            self.inv_diag,
        )
    }

    /// The panel's rows of the supernode, and the rows past it.
    fn split<'z, R>(&self, z: &'z mut [R]) -> (&'z mut [R], &'z mut [R]) {
        let (head, tail) = z.split_at_mut(self.end);
        (&mut head[self.start..], tail)
    }
}

/// Solves `L Lᵀ z = z` in place for the `W` columns of the row-major panel `z` with the factor
/// `factor`: in AVX-512 registers when the rows are whole ones and the CPU has them, else in
/// AVX2 ones, else the widest SIMD the CPU has.
pub(super) fn sweep<const W: usize, R: PanelRow<W>>(factor: &Factor, z: &mut [R]) {
    // Rows (forward) or columns (backward) per tile: `T × W` accumulators in about 8 AVX2 or 9
    // AVX-512 registers. The tile sizes do not change any column's arithmetic (see the
    // factor's doc).
    match W {
        4 => dispatch(Sweeps::<W, 8, R> { factor, z }),
        8 | 16 => dispatch(Sweeps::<W, 4, R> { factor, z }),
        12 | 24 => dispatch(Sweeps::<W, 3, R> { factor, z }),
        _ => dispatch(Sweeps::<W, 2, R> { factor, z }),
    }
}

/// `L y = z`, supernode by supernode, column by column, in tiles of `T` columns
/// ([`forward_columns`]).
///
/// Column `j` is solved, `y_j = z_j · (1 / L_jj)`, once every earlier column has been taken off
/// `z_j`; then every later row `r` of the supernode and every row below it loses `L_rj y_j`, one
/// fused multiply-add each, in ascending `j` (right-looking). A tile's `T` rows `y_j` stay in
/// registers while it walks down its `T` columns (contiguous streams of the column-major block),
/// and each later row is loaded and stored once per tile.
#[inline(always)]
fn forward<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    factor: &Factor,
    z: &mut [R],
) {
    for block in factor.blocks() {
        let (x, tail) = block.split(z);
        let w = x.len();
        let mut j0 = 0;
        while j0 < w {
            if w - j0 >= T {
                forward_columns::<S, W, T, R>(simd, &block, j0, x, tail);
                j0 += T;
            } else {
                forward_columns::<S, W, 1, R>(simd, &block, j0, x, tail);
                j0 += 1;
            }
        }
    }
}

/// `Lᵀ x = y`, supernode by supernode in reverse, in `T`-column tiles ([`backward_tile`]).
///
/// Unknown `j` gets `x_j = (y_j − Σ_{i>j} L_ij x_i) / L_jj`, the sum accumulated from zero in
/// *descending* `i` (the pattern rows below the supernode first, then the supernode's own rows),
/// one fused multiply-add per entry. A tile of `T` columns runs these sums side by side: each
/// gathered row `x_i` is loaded once for `T` columns, which read `T` entries of the column-major
/// block, one from each column's contiguous stream; then the tile's own small triangle is
/// finished from its last column down. Descending order lets the sums over the already solved
/// rows come first, so the order is the same for every tile size.
#[inline(always)]
fn backward<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    factor: &Factor,
    z: &mut [R],
) {
    for block in factor.blocks().rev() {
        let (x, tail) = block.split(z);
        let tail = &*tail;
        let mut j1 = x.len();
        while j1 > 0 {
            if j1 >= T {
                backward_tile::<S, W, T, R>(simd, &block, j1 - T, x, tail);
                j1 -= T;
            } else {
                backward_tile::<S, W, 1, R>(simd, &block, j1 - 1, x, tail);
                j1 -= 1;
            }
        }
    }
}

/// Both sweeps over a panel of `W` columns with tiles of `T`, as a [`pulp::WithSimd`] operation:
/// pulp calls [`Sweeps::with_simd`] from a function compiled for the CPU's SIMD level (AVX2 and
/// FMA on x86-64), and since it and every kernel below are `#[inline(always)]` they are compiled
/// for that level too. (A closure passed to `dispatch` is not: its body stays a function of its
/// own, compiled for the baseline, where every `mul_add` is a library call.)
///
/// The kernels work on whole SIMD vectors of a row (`W / S::F64_LANES` of them); every
/// operation is the same per lane (fused multiply-add, subtraction, product), so the bits do not
/// depend on the vector width either. A width that does not divide the row runs on scalars.
struct Sweeps<'a, const W: usize, const T: usize, R> {
    factor: &'a Factor,
    z: &'a mut [R],
}

impl<const W: usize, const T: usize, R: PanelRow<W>> pulp::WithSimd for Sweeps<'_, W, T, R> {
    type Output = ();

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, simd: S) {
        if W.is_multiple_of(S::F64_LANES) {
            forward::<S, W, T, R>(simd, self.factor, self.z);
            backward::<S, W, T, R>(simd, self.factor, self.z);
        } else {
            forward::<pulp::Scalar, W, T, R>(pulp::Scalar, self.factor, self.z);
            backward::<pulp::Scalar, W, T, R>(pulp::Scalar, self.factor, self.z);
        }
    }
}

/// Runs the sweeps compiled for AVX-512 when the rows are whole AVX-512 registers and the CPU
/// has them, else for AVX2 and FMA where it has them, else for the best SIMD level pulp finds.
fn dispatch<const W: usize, const T: usize, R: PanelRow<W>>(sweeps: Sweeps<'_, W, T, R>) {
    #[cfg(target_arch = "x86_64")]
    {
        if W.is_multiple_of(8)
            && let Some(simd) = pulp::x86::V4::try_new()
        {
            return pulp::Simd::vectorize(simd, sweeps);
        }
        if let Some(simd) = pulp::x86::V3::try_new() {
            return pulp::Simd::vectorize(simd, sweeps);
        }
    }
    pulp::Arch::new().dispatch(sweeps)
}

/// The accumulators of one row of a tile: `W / S::F64_LANES` vectors are used (an array of `W`
/// because the count cannot be a const expression here; the unused ones are optimised away).
type Acc<S, const W: usize> = [<S as pulp::Simd>::f64s; W];

/// The SIMD vectors of a row.
#[inline(always)]
fn vectors<S: pulp::Simd, const W: usize, R: PanelRow<W>>(row: &R) -> &[S::f64s] {
    S::as_simd_f64s(row.values()).0
}

/// Forward sweep over the `T` columns `j0..j0 + T` of a supernode (`x` its rows, `tail` the
/// panel's rows past the supernode), whose earlier columns are done: the tile's own small
/// triangle column by column, then `z_r −= L_rj y_j` for every later row `r` of the supernode
/// and every row below it, in ascending `j`, one fused multiply-add with `−L_rj` each, with the
/// `T` rows `y_j` in registers and the tile's columns read as contiguous streams.
#[inline(always)]
fn forward_columns<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    block: &Block<'_>,
    j0: usize,
    x: &mut [R],
    tail: &mut [R],
) {
    let (block, ld, pattern, end, inv_diag) = block.parts();
    let w = x.len();
    let lanes = W / S::F64_LANES;
    let (done, later) = x.split_at_mut(j0 + T);
    let tile = &mut done[j0..];
    for t in 0..T {
        let j = j0 + t;
        let (solved, rest) = tile.split_at_mut(t + 1);
        let y = S::as_mut_simd_f64s(solved[t].values_mut()).0;
        let inv = simd.splat_f64s(inv_diag[j]);
        for v in y.iter_mut().take(lanes) {
            *v = simd.mul_f64s(*v, inv);
        }
        let y = vectors::<S, W, R>(&solved[t]);
        for (s, row) in rest.iter_mut().enumerate() {
            let l = simd.splat_f64s(-block[j * ld + j + 1 + s]);
            let z = S::as_mut_simd_f64s(row.values_mut()).0;
            for k in 0..lanes {
                z[k] = simd.mul_add_f64s(l, y[k], z[k]);
            }
        }
    }
    let mut ys = [[simd.splat_f64s(0.0); W]; T];
    for (t, ys) in ys.iter_mut().enumerate() {
        for (k, v) in vectors::<S, W, R>(&tile[t]).iter().enumerate() {
            ys[k] = *v;
        }
    }
    // The tile's columns from the first later row down: the supernode's rows, then the pattern.
    let columns: [&[f64]; T] =
        std::array::from_fn(|t| &block[(j0 + t) * ld + j0 + T..(j0 + t + 1) * ld]);
    let (inside, outside) = (w - j0 - T, pattern.len());
    assert!(columns.iter().all(|c| c.len() == inside + outside) && later.len() == inside);
    for (r, row) in later.iter_mut().enumerate() {
        subtract_columns::<S, W, T, R>(simd, &columns, r, &ys, row);
    }
    for (r, &row) in pattern.iter().enumerate() {
        subtract_columns::<S, W, T, R>(simd, &columns, inside + r, &ys, &mut tail[row - end]);
    }
}

/// `z −= Σ_t columns[t][r] y_t`, one fused multiply-add per term in ascending `t`. (A function,
/// not a closure: a closure is left out of line, compiled without FMA.)
#[inline(always)]
fn subtract_columns<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    columns: &[&[f64]; T],
    r: usize,
    ys: &[Acc<S, W>; T],
    row: &mut R,
) {
    let z = S::as_mut_simd_f64s(row.values_mut()).0;
    for t in 0..T {
        let l = simd.splat_f64s(-columns[t][r]);
        for k in 0..W / S::F64_LANES {
            z[k] = simd.mul_add_f64s(l, ys[t][k], z[k]);
        }
    }
}

/// `acc += l x` for one entry `l` of `L` and one row `x`.
#[inline(always)]
fn accumulate<S: pulp::Simd, const W: usize, R: PanelRow<W>>(
    simd: S,
    acc: &mut Acc<S, W>,
    l: f64,
    x: &R,
) {
    let l = simd.splat_f64s(l);
    let x = vectors::<S, W, R>(x);
    for k in 0..W / S::F64_LANES {
        acc[k] = simd.mul_add_f64s(l, x[k], acc[k]);
    }
}

/// `x = (x − sum) · (1 / d)`: one row of the backward sweep solved against its diagonal entry,
/// with the reciprocal `inv = 1 / d` computed once at factorization (a product vectorises where
/// a division per column would not, and keeps the dense triangle's dependency chain short).
#[inline(always)]
fn finish<S: pulp::Simd, const W: usize, R: PanelRow<W>>(
    simd: S,
    x: &mut R,
    sum: &Acc<S, W>,
    inv: f64,
) {
    let inv = simd.splat_f64s(inv);
    let x = S::as_mut_simd_f64s(x.values_mut()).0;
    for k in 0..W / S::F64_LANES {
        x[k] = simd.mul_f64s(simd.sub_f64s(x[k], sum[k]), inv);
    }
}

/// `acc[t] += columns[t][k] x_i` for the `T` columns of a backward tile: one loaded row for
/// all of them.
#[inline(always)]
fn accumulate_columns<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    acc: &mut [Acc<S, W>; T],
    columns: &[&[f64]; T],
    k: usize,
    xi: &R,
) {
    for t in 0..T {
        accumulate(simd, &mut acc[t], columns[t][k], xi);
    }
}

/// Backward sweep over the `T` columns `j0..j0 + T` of a supernode whose later columns are
/// solved: the sums over the pattern rows (rows `tail[pattern[r] − end]`, descending `r`) and
/// the solved supernode rows `i ≥ j0 + T` (descending) side by side, then, column by column from
/// the last, the rest of each sum (`j < i < j0 + T`, descending) and the division.
#[inline(always)]
fn backward_tile<S: pulp::Simd, const W: usize, const T: usize, R: PanelRow<W>>(
    simd: S,
    block: &Block<'_>,
    j0: usize,
    x: &mut [R],
    tail: &[R],
) {
    let (block, ld, pattern, end, inv_diag) = block.parts();
    let w = x.len();
    let mut acc = [[simd.splat_f64s(0.0); W]; T];
    // The tile's columns below the supernode's rows, and within them: slices whose lengths the
    // loops are checked against once, not per entry.
    let below: [&[f64]; T] = std::array::from_fn(|t| &block[(j0 + t) * ld + w..(j0 + t + 1) * ld]);
    let n = pattern.len();
    assert!(below.iter().all(|c| c.len() == n));
    for (r, &row) in pattern.iter().enumerate().rev() {
        accumulate_columns(simd, &mut acc, &below, r, &tail[row - end]);
    }
    let within: [&[f64]; T] = std::array::from_fn(|t| &block[(j0 + t) * ld..(j0 + t) * ld + w]);
    assert!(within.iter().all(|c| c.len() == w));
    for i in (j0 + T..w).rev() {
        accumulate_columns(simd, &mut acc, &within, i, &x[i]);
    }
    for t in (0..T).rev() {
        let j = j0 + t;
        let mut sum = acc[t];
        for i in (j + 1..j0 + T).rev() {
            accumulate(simd, &mut sum, block[j * ld + i], &x[i]);
        }
        finish(simd, &mut x[j], &sum, inv_diag[j]);
    }
}
