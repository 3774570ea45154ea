//! Frames solved and placed: a panel of frames assembled, solved side by side and translated,
//! or a frame alone in one vector per vertex; both give a frame the same bits.

use glam::DVec3;
use psi_ops::{
    Blends, DirectionLanes, FRAMES_PER_PANEL, Lanes, PoissonSolver, ScratchPool, SolveStats,
};

use crate::field::Fields;
use crate::spec::Transition;
use crate::translation::Barycenters;
use crate::{FrameSpec, Mix, MorphError};

/// Vertices per block when a panel's solution is unpacked into its frames' positions (48 KiB of
/// lanes, well inside the L2 cache).
const UNPACK_BLOCK: usize = 256;

/// Solved frames: per frame its positions and statistics.
pub(crate) type Solved = (Vec<Vec<DVec3>>, Vec<SolveStats>);

/// A panel of frames as it was solved, side by side (lane `l` of every entry is frame `l` of
/// the panel; the lanes past the last frame hold nothing meaningful): what
/// [`Interpolator::frames_inspected`](crate::Interpolator::frames_inspected) shows of each panel,
/// still side by side, for a pass over every frame of the panel at once (the metrics of
/// `psi-metrics`).
#[derive(Debug, Clone, Copy)]
pub struct PanelView<'a> {
    /// The index of the panel's first frame among the specs asked for.
    pub first: usize,
    /// The panel's specs, one per frame.
    pub specs: &'a [FrameSpec],
    /// The frames' positions, one entry per vertex: the same bits as their
    /// [`Frame::positions`](crate::Frame::positions).
    pub positions: &'a [Lanes],
    /// The frames' vertex-wise linear blends: [`Blends::Between`] when every frame is a
    /// two-model frame between the same models with one `h` for every vertex and no edit,
    /// [`Blends::Lanes`] otherwise.
    pub linear: Blends<'a>,
    /// The normals the frames' target fields ask for, one entry per face, to `f32` precision
    /// (as [`Frame::normals`](crate::Frame::normals)).
    pub normals: &'a [DirectionLanes],
    /// The mean of each frame's positions and of its linear blend, lane by lane: the sum over
    /// the vertices in vertex order, from zero, divided by their number (what a pass over the
    /// faces needs first, for cones from the centroid, without a pass of its own).
    pub centroids: [Lanes; 2],
    /// What each frame's solve achieved.
    pub stats: &'a [SolveStats],
}

/// A panel's right-hand sides side by side and its expected normals (empty when not asked
/// for), from [`Panel::assemble_lanes`].
type Assembled = (Vec<Lanes>, Vec<DirectionLanes>);

/// Called with each panel of [`Panel::solve_side_by_side`], side by side, once its frames are
/// translated and unpacked.
pub(crate) type Inspect<'i> = &'i mut dyn FnMut(PanelView<'_>);

/// What solving a panel of frames reads: the fields, the solver and its translation rule, and
/// the buffers kept between calls.
#[derive(Clone, Copy)]
pub(crate) struct Panel<'a> {
    pub(crate) fields: &'a Fields,
    pub(crate) solver: &'a PoissonSolver,
    pub(crate) barycenters: &'a Barycenters,
    pub(crate) scratch: &'a ScratchPool,
}

impl<'a> Panel<'a> {
    /// The frames of `specs` (at most [`FRAMES_PER_PANEL`]), whose linear blends are `linear`:
    /// their positions and statistics. Each frame's solve starts from its own linear blend,
    /// which the fixed and unused vertices keep, so a frame's result does not depend on the
    /// other frames of the panel. With `inspect` (given `first`, the index of the panel's first
    /// spec), the panel is solved side by side whatever its size and shown to `inspect`, with
    /// its expected normals, once its frames are unpacked.
    pub(crate) fn solve(
        self,
        specs: &[FrameSpec],
        linear: &[Vec<DVec3>],
        inspect: Option<(usize, Inspect<'_>)>,
    ) -> Result<Solved, MorphError> {
        match (linear, inspect) {
            ([linear], None) => self.solve_alone(&specs[0], linear),
            (_, inspect) => {
                let mut assembled =
                    self.assemble_lanes(&[specs], linear[0].len(), inspect.is_some());
                self.side_by_side(specs, linear, assembled.remove(0), inspect)
            }
        }
    }

    /// The frames of up to [`PANELS_AT_ONCE`](crate::weighted::PANELS_AT_ONCE) panels (each its
    /// specs and their linear blends), as [`Panel::solve`] gives each panel, `inspect` given
    /// `first` for the first panel's first spec. When every panel has blends or rig frames,
    /// their right-hand sides are assembled together, reading each model's transforms once for
    /// all of them, then each is solved side by side; the frames are the same bits either way.
    /// The first panel that fails ends the call.
    pub(crate) fn solve_panels(
        self,
        panels: &[(&[FrameSpec], &[Vec<DVec3>])],
        first: usize,
        mut inspect: Option<Inspect<'_>>,
    ) -> Result<Vec<Solved>, MorphError> {
        let weighted = |specs: &[FrameSpec]| specs.iter().any(|s| s.mix.model_weights().is_some());
        if panels.len() > 1 && panels.iter().all(|(specs, _)| weighted(specs)) {
            let specs: Vec<&[FrameSpec]> = panels.iter().map(|(specs, _)| *specs).collect();
            let n = panels[0].1[0].len();
            let assembled = self.assemble_lanes(&specs, n, inspect.is_some());
            return panels
                .iter()
                .zip(assembled)
                .enumerate()
                .map(|(k, ((specs, linear), assembled))| {
                    self.side_by_side(specs, linear, assembled, shown(&mut inspect, first, k))
                })
                .collect();
        }
        panels
            .iter()
            .enumerate()
            .map(|(k, (specs, linear))| self.solve(specs, linear, shown(&mut inspect, first, k)))
            .collect()
    }

    /// The right-hand sides of the panels `panels` (at most
    /// [`PANELS_AT_ONCE`](crate::weighted::PANELS_AT_ONCE)) side by side in buffers of `n`
    /// entries, assembled together ([`Fields::assemble_panels`]), each with its expected normals
    /// when `with_normals` (one entry per face; empty otherwise).
    fn assemble_lanes(
        self,
        panels: &[&[FrameSpec]],
        n: usize,
        with_normals: bool,
    ) -> Vec<Assembled> {
        let zero = [[0.0; FRAMES_PER_PANEL]; 3];
        let faces = if with_normals {
            self.fields.faces().len()
        } else {
            0
        };
        // Every entry of the buffers is written for every frame of the panel (the other lanes
        // are never read), so the normals need not be cleared first.
        let mut assembled: Vec<Assembled> = panels
            .iter()
            .map(|_| {
                let mut b: Vec<Lanes> = self.scratch.take();
                b.resize(n, zero);
                (
                    b,
                    self.scratch.take_len(faces, [[0.0; FRAMES_PER_PANEL]; 3]),
                )
            })
            .collect();
        let parts = assembled
            .iter_mut()
            .zip(panels)
            .map(|((b, normals), specs)| {
                let normals = with_normals.then_some(&mut normals[..]);
                (*specs, &mut b[..], normals)
            })
            .collect();
        self.fields.assemble_panels(parts);
        assembled
    }

    /// A panel assembled by [`Panel::assemble_lanes`], solved side by side through
    /// [`SideBySide`].
    fn side_by_side(
        self,
        specs: &[FrameSpec],
        linear: &[Vec<DVec3>],
        assembled: Assembled,
        inspect: Option<(usize, Inspect<'_>)>,
    ) -> Result<Solved, MorphError> {
        pulp::Arch::new().dispatch(SideBySide {
            panel: self,
            specs,
            linear,
            assembled,
            inspect,
        })
    }

    /// One frame, assembled and solved in one vector per vertex and translated.
    fn solve_alone(self, spec: &FrameSpec, linear: &[DVec3]) -> Result<Solved, MorphError> {
        let (solver, barycenters, scratch) = (self.solver, self.barycenters, self.scratch);
        let specs = std::slice::from_ref(spec);
        let mut b: Vec<DVec3> = scratch.take();
        b.resize(linear.len(), DVec3::ZERO);
        self.fields.assemble(specs, &mut b[..], None);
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
        Ok((vec![positions], stats))
    }

    /// The frames of a panel, assembled and solved side by side and translated, shown to
    /// `inspect` when given. Run through [`SideBySide`], so that its passes over the vertices
    /// are compiled for the CPU's SIMD level.
    #[inline(always)]
    fn solve_side_by_side(
        self,
        specs: &[FrameSpec],
        linear: &[Vec<DVec3>],
        (b, normals): Assembled,
        inspect: Option<(usize, Inspect<'_>)>,
    ) -> Result<Solved, MorphError> {
        let (solver, barycenters, scratch) = (self.solver, self.barycenters, self.scratch);
        let (n, frames) = (linear[0].len(), specs.len());
        let zero = [[0.0; FRAMES_PER_PANEL]; 3];
        // The solve starts from the linear blends, which the fixed and unused vertices keep.
        let mut sums = barycenters.sums();
        let mut x: Vec<Lanes> = scratch.take();
        let mut linear_sum = zero;
        x.extend((0..n).map(|v| {
            let mut lanes = zero;
            for (f, linear) in linear.iter().enumerate() {
                for c in 0..3 {
                    lanes[c][f] = linear[v][c];
                }
            }
            if inspect.is_some() {
                accumulate(&mut linear_sum, &lanes);
            }
            lanes
        }));
        let between = inspect.as_ref().and_then(|_| self.between(specs));
        let mut blends: Vec<Lanes> = scratch.take();
        if inspect.is_some() && between.is_none() {
            blends.extend_from_slice(&x);
        }
        barycenters.add_lanes(&mut sums.linear, &x);
        let stats = solver.solve_lanes(&b, &mut x, frames);
        scratch.give(b);
        let stats = stats?;
        barycenters.add_lanes(&mut sums.solved, &x);
        let shifts = barycenters.shifts(&sums, frames);
        let groups = &barycenters.group;
        let mut sum = zero;
        let summed = inspect.is_some().then_some(&mut sum);
        let unpacked = unpack(scratch, &mut x, groups, &shifts, frames, summed);
        if let (Ok(_), Some((first, inspect))) = (&unpacked, inspect) {
            inspect(PanelView {
                first,
                specs,
                positions: &x,
                linear: between.unwrap_or(Blends::Lanes(&blends)),
                normals: &normals,
                centroids: [mean(sum, n), mean(linear_sum, n)],
                stats: &stats,
            });
        }
        scratch.give(x);
        scratch.give(blends);
        scratch.give(normals);
        Ok((unpacked?, stats))
    }

    /// The linear blends of `specs` as [`Blends::Between`] when they are all between the same
    /// two models with one `h` for every vertex and no edit.
    fn between(self, specs: &[FrameSpec]) -> Option<Blends<'a>> {
        let pair = |spec: &FrameSpec| match (&spec.mix, &spec.edit) {
            (
                Mix::Pair {
                    source,
                    target,
                    h: Transition::Uniform(h),
                },
                None,
            ) => Some(((*source, *target), *h)),
            _ => None,
        };
        let ((source, target), _) = pair(specs.first()?)?;
        let mut h = [0.0; FRAMES_PER_PANEL];
        for (h, spec) in h.iter_mut().zip(specs) {
            let (models, value) = pair(spec)?;
            if models != (source, target) {
                return None;
            }
            *h = value;
        }
        let positions = |k: usize| self.fields.models[k].mesh.positions();
        Some(Blends::Between {
            source: positions(source),
            target: positions(target),
            h,
        })
    }
}

/// `inspect` for panel `k` of a call whose first spec is `first`: given the index of the
/// panel's first spec.
fn shown<'s>(
    inspect: &'s mut Option<Inspect<'_>>,
    first: usize,
    k: usize,
) -> Option<(usize, Inspect<'s>)> {
    let first = first + k * FRAMES_PER_PANEL;
    inspect.as_mut().map(|i| (first, &mut **i as Inspect<'s>))
}

/// Adds `x` to `sum`, lane by lane.
#[inline(always)]
fn accumulate(sum: &mut Lanes, x: &Lanes) {
    for c in 0..3 {
        for f in 0..FRAMES_PER_PANEL {
            sum[c][f] += x[c][f];
        }
    }
}

/// The mean of `n` values whose sum is `sum`, lane by lane (zero for none).
fn mean(sum: Lanes, n: usize) -> Lanes {
    if n == 0 {
        return sum;
    }
    sum.map(|c| c.map(|s| s / n as f64))
}

/// The positions of the first `frames` lanes of `x` once each vertex is moved by its
/// component's shift (in place: `x` then holds the translated frames); the first non-finite
/// vertex is an error. With `sum`, the translated positions are added to it, vertex by vertex in
/// vertex order, lane by lane.
#[inline(always)]
fn unpack(
    scratch: &ScratchPool,
    x: &mut [Lanes],
    groups: &[u32],
    shifts: &[Lanes],
    frames: usize,
    mut sum: Option<&mut Lanes>,
) -> Result<Vec<Vec<DVec3>>, MorphError> {
    let mut positions: Vec<Vec<DVec3>> = (0..frames)
        .map(|_| {
            let mut p = scratch.take();
            p.reserve(x.len());
            p
        })
        .collect();
    // A block of vertices translated, then taken frame by frame, so that its lanes are read
    // from the cache by all frames.
    let mut finite = true;
    for (x, groups) in x.chunks_mut(UNPACK_BLOCK).zip(groups.chunks(UNPACK_BLOCK)) {
        for (x, &g) in x.iter_mut().zip(groups) {
            let shift = &shifts[g as usize];
            for c in 0..3 {
                for f in 0..FRAMES_PER_PANEL {
                    x[c][f] += shift[c][f];
                }
            }
            if let Some(sum) = sum.as_deref_mut() {
                accumulate(sum, x);
            }
        }
        for (f, p) in positions.iter_mut().enumerate() {
            p.extend(x.iter().map(|x| {
                let position = DVec3::new(x[0][f], x[1][f], x[2][f]);
                finite &= position.is_finite();
                position
            }));
        }
    }
    if !finite {
        for p in &positions {
            if let Some(vertex) = p.iter().position(|p| !p.is_finite()) {
                return Err(MorphError::NonFiniteResult { vertex });
            }
        }
    }
    Ok(positions)
}

/// [`Panel::solve_side_by_side`] as a [`pulp::WithSimd`]: pulp calls it from a function compiled
/// for the CPU's SIMD level, into which it and its passes over the vertices (packing the linear
/// blends side by side, the barycenter sums, unpacking the frames) are inlined.
struct SideBySide<'a, 'i> {
    panel: Panel<'a>,
    specs: &'a [FrameSpec],
    linear: &'a [Vec<DVec3>],
    assembled: Assembled,
    inspect: Option<(usize, Inspect<'i>)>,
}

impl pulp::WithSimd for SideBySide<'_, '_> {
    type Output = Result<Solved, MorphError>;

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _: S) -> Self::Output {
        let Self {
            panel,
            specs,
            linear,
            assembled,
            inspect,
        } = self;
        panel.solve_side_by_side(specs, linear, assembled, inspect)
    }
}
