//! Frames solved and placed: a panel of frames assembled, solved side by side and translated,
//! or a frame alone in one vector per vertex; both give a frame the same bits.

use glam::DVec3;
use psi_ops::{FRAMES_PER_PANEL, Lanes, PoissonSolver, ScratchPool, SolveStats};

use crate::assembly::Sums;
use crate::field::Fields;
use crate::translation::Barycenters;
use crate::{FrameSpec, MorphError};

/// Vertices per block when a panel's solution is unpacked into its frames' positions (48 KiB of
/// lanes, well inside the L2 cache).
const UNPACK_BLOCK: usize = 256;

/// Solved frames: per frame its positions, expected normals (none unless asked for) and
/// statistics.
pub(crate) type Solved = (Vec<Vec<DVec3>>, Vec<Vec<DVec3>>, Vec<SolveStats>);

/// What solving a panel of frames reads: the fields, the solver and its translation rule, and
/// the buffers kept between calls.
#[derive(Clone, Copy)]
pub(crate) struct Panel<'a> {
    pub(crate) fields: &'a Fields,
    pub(crate) solver: &'a PoissonSolver,
    pub(crate) barycenters: &'a Barycenters,
    pub(crate) scratch: &'a ScratchPool,
}

impl Panel<'_> {
    /// The frames of `specs` (at most [`FRAMES_PER_PANEL`]), whose linear blends are `linear`:
    /// their positions, expected normals (when asked) and statistics. Each frame's solve starts
    /// from its own linear blend, which the fixed and unused vertices keep, so a frame's result
    /// does not depend on the other frames of the panel.
    pub(crate) fn solve(
        self,
        specs: &[FrameSpec],
        linear: &[Vec<DVec3>],
        keep_normals: bool,
    ) -> Result<Solved, MorphError> {
        match linear {
            [linear] => self.solve_alone(&specs[0], linear, keep_normals),
            _ => pulp::Arch::new().dispatch(SideBySide {
                panel: self,
                specs,
                linear,
                keep_normals,
            }),
        }
    }

    /// Empty expected normals for `count` frames when asked for (one per face), else none.
    fn normals(self, count: usize, keep_normals: bool) -> Vec<Vec<DVec3>> {
        let faces = self.fields.faces().len();
        (0..if keep_normals { count } else { 0 })
            .map(|_| {
                let mut normals = self.scratch.take();
                normals.resize(faces, DVec3::ZERO);
                normals
            })
            .collect()
    }

    /// The right-hand sides of `specs` in a buffer of `n` entries (starting from `zero`), and
    /// their expected normals when asked.
    #[inline(always)]
    fn right_hand_sides<T: Copy + Send + 'static>(
        self,
        specs: &[FrameSpec],
        n: usize,
        zero: T,
        keep_normals: bool,
    ) -> (Vec<T>, Vec<Vec<DVec3>>)
    where
        [T]: Sums,
    {
        let mut b: Vec<T> = self.scratch.take();
        b.resize(n, zero);
        let mut normals = self.normals(specs.len(), keep_normals);
        let asked = keep_normals.then_some(&mut normals[..]);
        self.fields.assemble(specs, &mut b[..], asked);
        (b, normals)
    }

    /// One frame, assembled and solved in one vector per vertex and translated.
    fn solve_alone(
        self,
        spec: &FrameSpec,
        linear: &[DVec3],
        keep_normals: bool,
    ) -> Result<Solved, MorphError> {
        let (solver, barycenters, scratch) = (self.solver, self.barycenters, self.scratch);
        let specs = std::slice::from_ref(spec);
        let (b, normals) = self.right_hand_sides(specs, linear.len(), DVec3::ZERO, keep_normals);
        let mut x: Vec<DVec3> = scratch.take();
        x.extend_from_slice(linear);
        let mut x = [x];
        let stats = solver.solve(std::slice::from_ref(&b), &mut x);
        scratch.give(b);
        let [mut positions] = x;
        let stats = stats?;
        let mut sums = barycenters.sums();
        barycenters.add(&mut sums.linear, linear);
        barycenters.add(&mut sums.solved, &positions);
        let shifts = barycenters.shifts(&sums, 1);
        for (&g, p) in barycenters.group.iter().zip(positions.iter_mut()) {
            let shift = &shifts[g as usize];
            *p += DVec3::new(shift[0][0], shift[1][0], shift[2][0]);
        }
        if let Some(vertex) = positions.iter().position(|p| !p.is_finite()) {
            return Err(MorphError::NonFiniteResult { vertex });
        }
        Ok((vec![positions], normals, stats))
    }

    /// The frames of a panel (two or more), assembled and solved side by side and translated.
    /// Run through [`SideBySide`], so that its passes over the vertices are compiled for the
    /// CPU's SIMD level.
    #[inline(always)]
    fn solve_side_by_side(
        self,
        specs: &[FrameSpec],
        linear: &[Vec<DVec3>],
        keep_normals: bool,
    ) -> Result<Solved, MorphError> {
        let (solver, barycenters, scratch) = (self.solver, self.barycenters, self.scratch);
        let (n, frames) = (linear[0].len(), specs.len());
        let zero = [[0.0; FRAMES_PER_PANEL]; 3];
        let (b, normals) = self.right_hand_sides::<Lanes>(specs, n, zero, keep_normals);
        // The solve starts from the linear blends, which the fixed and unused vertices keep.
        let mut sums = barycenters.sums();
        let mut x: Vec<Lanes> = scratch.take();
        x.extend((0..n).map(|v| {
            let mut lanes = [[0.0; FRAMES_PER_PANEL]; 3];
            for (f, linear) in linear.iter().enumerate() {
                for c in 0..3 {
                    lanes[c][f] = linear[v][c];
                }
            }
            lanes
        }));
        barycenters.add_lanes(&mut sums.linear, &x);
        let stats = solver.solve_lanes(&b, &mut x, frames);
        scratch.give(b);
        let stats = stats?;
        barycenters.add_lanes(&mut sums.solved, &x);
        let shifts = barycenters.shifts(&sums, frames);
        let mut positions: Vec<Vec<DVec3>> = (0..frames)
            .map(|_| {
                let mut p = scratch.take();
                p.reserve(n);
                p
            })
            .collect();
        // Frame by frame over blocks of vertices, so that a block's lanes are read from the cache
        // by all frames.
        let mut finite = true;
        let groups = &barycenters.group;
        for (x, groups) in x.chunks(UNPACK_BLOCK).zip(groups.chunks(UNPACK_BLOCK)) {
            for (f, p) in positions.iter_mut().enumerate() {
                p.extend(x.iter().zip(groups).map(|(x, &g)| {
                    let shift = &shifts[g as usize];
                    let position = DVec3::new(
                        x[0][f] + shift[0][f],
                        x[1][f] + shift[1][f],
                        x[2][f] + shift[2][f],
                    );
                    finite &= position.is_finite();
                    position
                }));
            }
        }
        scratch.give(x);
        if !finite {
            for p in &positions {
                if let Some(vertex) = p.iter().position(|p| !p.is_finite()) {
                    return Err(MorphError::NonFiniteResult { vertex });
                }
            }
        }
        Ok((positions, normals, stats))
    }
}

/// [`Panel::solve_side_by_side`] as a [`pulp::WithSimd`]: pulp calls it from a function compiled
/// for the CPU's SIMD level, into which it and its passes over the vertices (packing the linear
/// blends side by side, the barycenter sums, unpacking the frames) are inlined.
struct SideBySide<'a> {
    panel: Panel<'a>,
    specs: &'a [FrameSpec],
    linear: &'a [Vec<DVec3>],
    keep_normals: bool,
}

impl pulp::WithSimd for SideBySide<'_> {
    type Output = Result<Solved, MorphError>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
        let Self {
            panel,
            specs,
            linear,
            keep_normals,
        } = self;
        panel.solve_side_by_side(specs, linear, keep_normals)
    }
}
