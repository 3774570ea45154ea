//! The translation rule: where a solve is placed in space (the Poisson energy ignores
//! translation).

use glam::DVec3;
use psi_ops::{FRAMES_PER_PANEL, Lanes, PoissonSolver};

/// How the solve is placed in space (the Poisson energy ignores translation).
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub enum Translation {
    /// Each connected component is translated so that its barycenter (the mean of its vertex
    /// positions) matches the barycenter of the vertex-wise linear blend with the same
    /// transition values (paper §3).
    #[default]
    Barycenter,
    /// The named vertices are held at their linearly blended positions (Dirichlet conditions); a
    /// component with no named vertex falls back to the barycenter rule. Use it to keep the
    /// untouched part of a local interpolation exactly in place.
    Anchor(Vec<u32>),
}

impl Translation {
    /// The vertices the solver holds fixed (none for the barycenter rule).
    pub(crate) fn anchors(&self) -> &[u32] {
        match self {
            Translation::Barycenter => &[],
            Translation::Anchor(a) => a,
        }
    }
}

/// The barycenter rule, set up once per solver: each component without an anchor is shifted so
/// that the mean of its used vertices is that of the linear blend. The shift of every vertex of
/// a component is the difference of two sums over the component in vertex order, the linear
/// blend's and the solution's, divided once by the count; a frame alone and a frame side by side
/// with others get the same bits.
#[derive(Debug, Default)]
pub(crate) struct Barycenters {
    /// Per vertex, the component whose shift it takes: its own when it is used and its
    /// component has no anchor, else `sizes.len()` (a group whose shift stays zero).
    pub(crate) group: Vec<u32>,
    /// Per component, the number of its used vertices.
    sizes: Vec<usize>,
}

/// The two sums of every group, one lane per frame (lane 0 for a frame alone).
pub(crate) struct GroupSums {
    pub(crate) linear: Vec<Lanes>,
    pub(crate) solved: Vec<Lanes>,
}

impl Barycenters {
    /// The rule for the components and fixed vertices of `solver`.
    pub(crate) fn new(solver: &PoissonSolver) -> Self {
        let comps = solver.components();
        let k = comps.count();
        let mut sizes = vec![0; k];
        let group = comps
            .labels()
            .iter()
            .enumerate()
            .map(|(v, &c)| {
                if solver.is_used(v) {
                    sizes[c as usize] += 1;
                }
                if solver.is_used(v) && !solver.is_anchored(c as usize) {
                    c
                } else {
                    k as u32
                }
            })
            .collect();
        Self { group, sizes }
    }

    /// Zero sums.
    pub(crate) fn sums(&self) -> GroupSums {
        let zero = vec![[[0.0; FRAMES_PER_PANEL]; 3]; self.sizes.len() + 1];
        GroupSums {
            linear: zero.clone(),
            solved: zero,
        }
    }

    /// Adds every vertex's value to its group's sums, in lane 0.
    pub(crate) fn add(&self, sums: &mut [Lanes], values: &[DVec3]) {
        for (&g, value) in self.group.iter().zip(values) {
            let sum = &mut sums[g as usize];
            for c in 0..3 {
                sum[c][0] += value[c];
            }
        }
    }

    /// Adds every vertex's values to its group's sums, lane by lane.
    #[inline(always)]
    pub(crate) fn add_lanes(&self, sums: &mut [Lanes], values: &[Lanes]) {
        for (&g, value) in self.group.iter().zip(values) {
            let sum = &mut sums[g as usize];
            for c in 0..3 {
                for f in 0..FRAMES_PER_PANEL {
                    sum[c][f] += value[c][f];
                }
            }
        }
    }

    /// Each group's shift in the first `frames` lanes: `(Σ linear − Σ solved) / count`, zero for
    /// the group that is not shifted.
    pub(crate) fn shifts(&self, sums: &GroupSums, frames: usize) -> Vec<Lanes> {
        let mut shifts = vec![[[0.0; FRAMES_PER_PANEL]; 3]; self.sizes.len() + 1];
        for (c, &size) in self.sizes.iter().enumerate().filter(|(_, s)| **s > 0) {
            for k in 0..3 {
                for f in 0..frames {
                    shifts[c][k][f] = (sums.linear[c][k][f] - sums.solved[c][k][f]) / size as f64;
                }
            }
        }
        shifts
    }
}
