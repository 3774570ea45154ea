//! The supernodal Cholesky factor of the free-free block of `L`.

use std::ops::Range;
use std::sync::Arc;

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{LltError, LltRegularization};
use faer::sparse::linalg::SupernodalThreshold;
use faer::sparse::linalg::cholesky::{
    CholeskySymbolicParams, SymbolicCholesky, SymbolicCholeskyRaw, SymmetricOrdering,
    factorize_symbolic_cholesky,
};
use faer::sparse::{SparseColMatRef, SymbolicSparseColMatRef};
use faer::{Par, Side};
use nalgebra_sparse::CscMatrix;

use super::SolveError;
use super::layout::PanelRow;
use super::sweep::{Block, sweep};

/// A supernodal Cholesky factor `P L_ff Pᵀ = L Lᵀ` (faer's, with AMD ordering), and triangular
/// sweeps for many right-hand sides at once.
///
/// faer factors; the two triangular sweeps are psi's own ([`super::sweep`]). They keep the
/// right-hand sides row-major (the columns of one unknown side by side, in aligned rows of whole
/// SIMD vectors), so every entry of `L` is read once per sweep and applied to all columns at
/// once, and both sweeps are tiled so that values are reused from registers, in explicit SIMD
/// compiled for the CPU.
///
/// The symbolic part (ordering, supernodes, pattern) depends on the block's pattern only and is
/// shared with the factors of blocks of the same pattern ([`Factor::refactor`]).
///
/// **Bits.** Every column of a panel is computed with the same operations in the same order,
/// whatever the panel's width, the column's place in it and the SIMD level: the forward sweep
/// takes each product off its row in ascending column order, the backward one sums in
/// descending row order, one fused multiply-add per entry, and the tile sizes only decide which
/// of these run side by side. A frame therefore gets the same bits alone and in any batch.
#[derive(Debug)]
pub(super) struct Factor {
    symbolic: Arc<Symbolic>,
    values: Vec<f64>,
    /// `1 / L_rr` for every row `r` of the factor.
    inv_diag: Vec<f64>,
    /// `vertex[r]`: the vertex whose unknown is row `r` of the permuted system.
    pub(super) vertex: Vec<u32>,
    /// `position[i]`: the row of unknown `i` (the `i`-th free vertex) in the permuted system.
    pub(super) position: Arc<[usize]>,
}

/// What a factor keeps of its block's pattern.
#[derive(Debug)]
struct Symbolic {
    cholesky: SymbolicCholesky<usize>,
    supernodes: Vec<Supernode>,
    /// The column offsets and row indices of the factored block.
    pattern: (Vec<usize>, Vec<usize>),
}

/// One supernode of the factor: unknowns `start..end` (in the factor's order) share the row
/// pattern `row_idx[pattern]` below them, and their columns are stored column-major in
/// `values[values]` with leading dimension `(end − start) + pattern.len()`.
#[derive(Debug, Clone)]
struct Supernode {
    start: usize,
    end: usize,
    pattern: Range<usize>,
    values: Range<usize>,
}

impl Factor {
    /// Symbolic (AMD) and numeric factorization of the free-free block `l_ff`, always
    /// supernodal; `free[i]` is the vertex of unknown `i`.
    pub(super) fn new(l_ff: &CscMatrix<f64>, free: &[u32]) -> Result<Self, SolveError> {
        let structure = SymbolicSparseColMatRef::new_checked(
            l_ff.nrows(),
            l_ff.ncols(),
            l_ff.col_offsets(),
            None,
            l_ff.row_indices(),
        );
        let params = CholeskySymbolicParams {
            supernodal_flop_ratio_threshold: SupernodalThreshold::FORCE_SUPERNODAL,
            ..Default::default()
        };
        let cholesky =
            factorize_symbolic_cholesky(structure, Side::Lower, SymmetricOrdering::Amd, params)
                .map_err(|e| SolveError::OutOfMemory(format!("{e:?}")))?;
        let supernodes = match cholesky.raw() {
            SymbolicCholeskyRaw::Supernodal(sn) => (0..sn.n_supernodes())
                .map(|s| Supernode {
                    start: sn.supernode_begin()[s],
                    end: sn.supernode_end()[s],
                    pattern: sn.col_ptr_for_row_idx()[s]..sn.col_ptr_for_row_idx()[s + 1],
                    values: sn.col_ptr_for_val()[s]..sn.col_ptr_for_val()[s + 1],
                })
                .collect(),
            SymbolicCholeskyRaw::Simplicial(_) => {
                unreachable!("the factorization is forced to be supernodal")
            }
        };
        let position: Arc<[usize]> = match cholesky.perm() {
            Some(perm) => perm.arrays().1.into(),
            None => (0..l_ff.nrows()).collect(),
        };
        let symbolic = Symbolic {
            cholesky,
            supernodes,
            pattern: (l_ff.col_offsets().to_vec(), l_ff.row_indices().to_vec()),
        };
        Self::numeric(Arc::new(symbolic), position, l_ff, free)
    }

    /// The numeric factorization of `l_ff` with the symbolic part of `self`, when `l_ff` has the
    /// pattern `self` was factored with; `None` otherwise. The result is the factor
    /// [`Factor::new`] gives, bit for bit.
    pub(super) fn refactor(
        &self,
        l_ff: &CscMatrix<f64>,
        free: &[u32],
    ) -> Option<Result<Self, SolveError>> {
        let (offsets, rows) = &self.symbolic.pattern;
        (l_ff.col_offsets() == offsets && l_ff.row_indices() == rows).then(|| {
            Self::numeric(
                Arc::clone(&self.symbolic),
                Arc::clone(&self.position),
                l_ff,
                free,
            )
        })
    }

    /// The numeric factorization of `l_ff`, whose symbolic part is `symbolic` (with the
    /// permutation `position`).
    fn numeric(
        symbolic: Arc<Symbolic>,
        position: Arc<[usize]>,
        l_ff: &CscMatrix<f64>,
        free: &[u32],
    ) -> Result<Self, SolveError> {
        let nf = l_ff.nrows();
        let structure = SymbolicSparseColMatRef::new_checked(
            nf,
            nf,
            l_ff.col_offsets(),
            None,
            l_ff.row_indices(),
        );
        let matrix = SparseColMatRef::new(structure, l_ff.values());
        let cholesky = &symbolic.cholesky;
        let mut values = Vec::new();
        values
            .try_reserve_exact(cholesky.len_val())
            .map_err(|e| SolveError::OutOfMemory(e.to_string()))?;
        values.resize(cholesky.len_val(), 0.0);
        let mut buf = MemBuffer::try_new(
            cholesky.factorize_numeric_llt_scratch::<f64>(Par::Seq, Default::default()),
        )
        .map_err(|e| SolveError::OutOfMemory(format!("{e:?}")))?;
        cholesky
            .factorize_numeric_llt(
                &mut values,
                matrix,
                Side::Lower,
                LltRegularization::default(),
                Par::Seq,
                MemStack::new(&mut buf),
                Default::default(),
            )
            .map_err(|e| match e {
                LltError::NonPositivePivot { index } => SolveError::NotPositiveDefinite { index },
            })?;
        let mut vertex = vec![0; nf];
        for (i, &r) in position.iter().enumerate() {
            vertex[r] = free[i];
        }
        let mut inv_diag = vec![0.0; nf];
        for sn in &symbolic.supernodes {
            let ld = (sn.end - sn.start) + sn.pattern.len();
            for j in 0..sn.end - sn.start {
                inv_diag[sn.start + j] = 1.0 / values[sn.values.start + j * ld + j];
            }
        }
        Ok(Self {
            symbolic,
            values,
            inv_diag,
            vertex,
            position,
        })
    }

    /// Stored entries of the factor.
    pub(super) fn nonzeros(&self) -> usize {
        self.values.len()
    }

    /// True when `self` and `other` share one symbolic factorization.
    #[cfg(test)]
    pub(super) fn shares_symbolic(&self, other: &Factor) -> bool {
        Arc::ptr_eq(&self.symbolic, &other.symbolic)
    }

    /// Solves `L Lᵀ z = z` in place for the `W` columns of a row-major panel (row `r` is the
    /// unknown at position `r` of the factor's order). The arithmetic of a column does not
    /// depend on the other columns of the panel.
    pub(super) fn solve_in_place<const W: usize, R: PanelRow<W>>(&self, z: &mut [R]) {
        sweep(self, z);
    }

    /// The supernodes in the factor's order, each as the [`Block`] the sweeps read.
    pub(super) fn blocks(&self) -> impl DoubleEndedIterator<Item = Block<'_>> {
        let row_idx = match self.symbolic.cholesky.raw() {
            SymbolicCholeskyRaw::Supernodal(s) => s.row_idx(),
            SymbolicCholeskyRaw::Simplicial(_) => {
                unreachable!("the factorization is forced to be supernodal")
            }
        };
        self.symbolic.supernodes.iter().map(move |sn| Block {
            start: sn.start,
            end: sn.end,
            values: &self.values[sn.values.clone()],
            pattern: &row_idx[sn.pattern.clone()],
            inv_diag: &self.inv_diag[sn.start..sn.end],
        })
    }
}
