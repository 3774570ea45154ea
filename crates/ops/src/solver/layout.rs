//! How a call's frames are laid out: one vertex array per frame, or side by side in lanes; the
//! row-major panels the factor's sweeps work on; and a panel's expected normals and linear
//! blends as a pass over its faces reads them.

use glam::DVec3;

/// Frames solved together in one call side by side ([`PoissonSolver::solve_lanes`]), and the
/// grouping the interpolator and the pipeline use for batches: eight, one AVX-512 register's
/// lanes, so that the assembly of a panel's right-hand sides runs all of them in each
/// instruction.
///
/// With AVX-512 the eight frames also go through the factor in one pass (24 columns, three
/// registers per row); with AVX2 only, four at a time (12 columns, three AVX2 registers per
/// row), the widest pass whose rows stay in registers there. Each frame's result is the same
/// bits either way.
///
/// [`PoissonSolver::solve_lanes`]: super::PoissonSolver::solve_lanes
pub const FRAMES_PER_PANEL: usize = 8;

// `Panels::solve_all` lists the panel sizes, 1 to `FRAMES_PER_PANEL` frames.
const _: () = assert!(
    FRAMES_PER_PANEL == 8,
    "update the panel sizes of Panels::solve_all"
);

/// Frames per pass over the factor on this CPU (see [`FRAMES_PER_PANEL`]).
pub(super) fn sweep_frames() -> usize {
    #[cfg(target_arch = "x86_64")]
    if pulp::x86::V4::is_available() {
        return 8;
    }
    4
}

/// One vertex's values in the frames of a panel, side by side: `[c][f]` is coordinate `c` in
/// frame `f`. [`PoissonSolver::solve_lanes`] takes the right-hand sides and gives the solution
/// in this layout, which lets the assembly of several frames fill them with whole SIMD vectors
/// (one lane per frame) and the residual be computed for all frames at once.
///
/// [`PoissonSolver::solve_lanes`]: super::PoissonSolver::solve_lanes
pub type Lanes = [[f64; FRAMES_PER_PANEL]; 3];

/// A direction in the frames of a panel, side by side as [`Lanes`], to `f32` precision: how the
/// normals a panel's fields ask for are kept (one entry per face), since counting flipped faces
/// needs only their direction and half the bytes of [`Lanes`] make a large mesh's normals
/// cheaper to write and read.
pub type DirectionLanes = [[f32; FRAMES_PER_PANEL]; 3];

/// The vertex-wise linear blends of a panel's frames, as a pass over the panel's faces reads
/// them.
#[derive(Debug, Clone, Copy)]
pub enum Blends<'a> {
    /// Side by side, one entry per vertex (lane `l` is frame `l`).
    Lanes(&'a [Lanes]),
    /// Every frame between the same two models with one `h` for all its vertices (frame `l` at
    /// `h[l]`): vertex `v` of frame `l` is `source[v] · (1 − h[l]) + target[v] · h[l]`, in that
    /// order (glam's `DVec3::lerp`), so computed in lanes it has the bits of the blend itself.
    /// It reads two positions a vertex instead of a panel's eight.
    Between {
        /// The first model's positions.
        source: &'a [DVec3],
        /// The second model's positions.
        target: &'a [DVec3],
        /// Each frame's `h`; the lanes past the panel's last frame hold any value.
        h: [f64; FRAMES_PER_PANEL],
    },
}

/// `lanes` to `f32` precision (each value rounded to the nearest `f32`).
#[inline(always)]
pub fn direction_lanes(lanes: &Lanes) -> DirectionLanes {
    let mut out = [[0.0; FRAMES_PER_PANEL]; 3];
    for (out, lanes) in out.iter_mut().zip(lanes) {
        for (out, &x) in out.iter_mut().zip(lanes) {
            *out = x as f32;
        }
    }
    out
}

/// The values of a call's frames, in whichever layout the caller has them: right-hand sides to
/// read, and unknowns to read the fixed values and the start from and to write the solution to.
pub(super) trait Frames {
    /// Vertex `v`'s value in frame `f`.
    fn value(&self, v: usize, f: usize) -> [f64; 3];
}

/// Side by side ([`PoissonSolver::solve_lanes`](super::PoissonSolver::solve_lanes)).
impl Frames for [Lanes] {
    #[inline(always)]
    fn value(&self, v: usize, f: usize) -> [f64; 3] {
        let lanes = &self[v];
        [lanes[0][f], lanes[1][f], lanes[2][f]]
    }
}

/// One vertex array per frame ([`PoissonSolver::solve`](super::PoissonSolver::solve)).
impl Frames for [Vec<DVec3>] {
    #[inline(always)]
    fn value(&self, v: usize, f: usize) -> [f64; 3] {
        self[f][v].to_array()
    }
}

/// Frames whose values can be written.
pub(super) trait FramesMut: Frames {
    /// Sets coordinate `c` of vertex `v` in frame `f`.
    fn set(&mut self, v: usize, f: usize, c: usize, value: f64);
    /// Sets the values of vertex `v` in the `F` frames from `first` on from a panel row
    /// (column `c F + f` is coordinate `c` of frame `first + f`).
    fn set_row<const F: usize, const W: usize>(&mut self, v: usize, first: usize, row: &[f64; W]);
}

impl FramesMut for [Vec<DVec3>] {
    #[inline(always)]
    fn set(&mut self, v: usize, f: usize, c: usize, value: f64) {
        self[f][v][c] = value;
    }

    #[inline(always)]
    fn set_row<const F: usize, const W: usize>(&mut self, v: usize, first: usize, row: &[f64; W]) {
        for f in 0..F {
            self[first + f][v] = DVec3::new(row[f], row[F + f], row[2 * F + f]);
        }
    }
}

impl FramesMut for [Lanes] {
    #[inline(always)]
    fn set(&mut self, v: usize, f: usize, c: usize, value: f64) {
        self[v][c][f] = value;
    }

    #[inline(always)]
    fn set_row<const F: usize, const W: usize>(&mut self, v: usize, first: usize, row: &[f64; W]) {
        for c in 0..3 {
            for f in 0..F {
                self[v][c][first + f] = row[c * F + f];
            }
        }
    }
}

/// Columns of a panel of `frames` frames: `3 · frames` rounded up to whole AVX2 registers (4
/// doubles), so that every row is a whole number of aligned registers; the padding columns
/// are zero and stay zero.
pub(super) const fn panel_width(frames: usize) -> usize {
    (3 * frames).div_ceil(4) * 4
}

/// One row of a panel: the values of one unknown in every column ([`Row`] or [`LineRow`]).
pub(super) trait PanelRow<const W: usize>: Copy + Send + 'static {
    /// The row of `values`.
    fn new(values: [f64; W]) -> Self;
    /// The values.
    fn values(&self) -> &[f64; W];
    /// The values, to change.
    fn values_mut(&mut self) -> &mut [f64; W];
}

/// A row aligned to 32 bytes, so that no row straddles a cache line more than it must and
/// every AVX2 load is aligned.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(32))]
pub(super) struct Row<const W: usize>([f64; W]);

/// A row aligned to a cache line, for rows of whole cache lines (`W` a multiple of 8): no
/// AVX-512 load straddles two lines.
#[derive(Debug, Clone, Copy)]
#[repr(C, align(64))]
pub(super) struct LineRow<const W: usize>([f64; W]);

/// [`PanelRow`] for a row type holding its values as its one field.
macro_rules! panel_row {
    ($row:ident) => {
        impl<const W: usize> PanelRow<W> for $row<W> {
            #[inline(always)]
            fn new(values: [f64; W]) -> Self {
                Self(values)
            }
            #[inline(always)]
            fn values(&self) -> &[f64; W] {
                &self.0
            }
            #[inline(always)]
            fn values_mut(&mut self) -> &mut [f64; W] {
                &mut self.0
            }
        }
    };
}

panel_row!(Row);
panel_row!(LineRow);
