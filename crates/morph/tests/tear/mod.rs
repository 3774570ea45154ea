//! A tear detector for in-between frames, for tests and the `branches_report` example (which
//! include this file): a frame without a tear stays near the linear blend of its two models'
//! edge lengths and dihedral angles.

use std::f64::consts::{PI, TAU};

use psi_mesh::{DVec3, EdgeTopology, TriMesh};

/// The limit of [`TearCheck`] on edge lengths: a frame's edge may be at most this factor longer
/// or shorter than the linear blend of its source and target lengths.
pub const EDGE_RATIO_LIMIT: f64 = 1.5;

/// The limit of [`TearCheck`] on dihedral angles: 30° (in radians) from the linear blend of the
/// source and target dihedral angles.
pub const DIHEDRAL_LIMIT: f64 = 30.0 * (PI / 180.0);

/// A tear detector for in-between frames of a pair: compares every edge length and every
/// dihedral angle of a frame with the linear blend, at the frame's transition value `t`, of the
/// source's and target's values. A frame without a tear stays near the blend; a tear (neighbouring
/// faces turning opposite ways round) shows as edges stretched far beyond both models' lengths
/// and hinges folded far from both models' angles.
///
/// The dihedral angle of an edge `(lo, hi)` with faces `f < g` is the signed angle from `f`'s
/// normal to `g`'s about the direction `hi − lo`, in `(−π, π]`; deviations are wrapped into the
/// same range. Edges with other than two faces, and hinges with a face degenerate in either model,
/// are left out of the dihedral measure; edges of zero length in both models, out of the lengths.
#[derive(Debug, Clone)]
pub struct TearCheck {
    edges: Vec<[u32; 2]>,
    lengths: Vec<(f64, f64)>,
    hinges: Vec<Hinge>,
    angles: Vec<(f64, f64)>,
}

/// An interior edge `(lo, hi)` and the third corners of its two faces.
#[derive(Debug, Clone, Copy)]
struct Hinge {
    lo: u32,
    hi: u32,
    left: u32,
    right: u32,
}

/// What [`TearCheck::measure`] found in one frame.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TearMeasure {
    /// The largest factor by which an edge is longer or shorter than the blend (≥ 1).
    pub max_edge_ratio: f64,
    /// The mean over edges of that factor's logarithm, `|ln(l / l_blend)|`.
    pub mean_edge_log: f64,
    /// Edges beyond [`EDGE_RATIO_LIMIT`].
    pub edges_beyond: usize,
    /// The largest dihedral deviation from the blend, radians.
    pub max_dihedral: f64,
    /// The mean dihedral deviation, radians.
    pub mean_dihedral: f64,
    /// Hinges beyond [`DIHEDRAL_LIMIT`].
    pub hinges_beyond: usize,
}

/// The signed dihedral angle of a hinge in `positions`, or `None` if a face is degenerate.
fn dihedral(positions: &[DVec3], h: Hinge) -> Option<f64> {
    let p = |v: u32| positions[v as usize];
    let (a, b) = (p(h.lo), p(h.hi));
    let axis = (b - a).normalize_or_zero();
    let n0 = (b - a).cross(p(h.left) - a).normalize_or_zero();
    let n1 = (p(h.right) - a).cross(b - a).normalize_or_zero();
    if n0 == DVec3::ZERO || n1 == DVec3::ZERO {
        return None;
    }
    Some(n0.cross(n1).dot(axis).atan2(n0.dot(n1)))
}

/// `x` wrapped into `(−π, π]`.
fn wrap(x: f64) -> f64 {
    let y = x.rem_euclid(TAU);
    if y > PI { y - TAU } else { y }
}

impl TearCheck {
    /// Prepares the check of frames between `source` and `target`, which share their faces.
    ///
    /// # Panics
    /// If the models have different vertex or face counts.
    pub fn new(source: &TriMesh, target: &TriMesh) -> Self {
        assert_eq!(
            source.faces().len(),
            target.faces().len(),
            "models must share their faces"
        );
        assert_eq!(
            source.vertex_count(),
            target.vertex_count(),
            "models must share their vertices"
        );
        let (ps, pt) = (source.positions(), target.positions());
        let topology = EdgeTopology::new(source.faces());
        let mut edges = Vec::new();
        let mut lengths = Vec::new();
        let mut hinges = Vec::new();
        let mut angles = Vec::new();
        let third = |f: u32, e: [u32; 2]| {
            let tri = source.faces()[f as usize];
            *tri.iter()
                .find(|v| !e.contains(v))
                .expect("a face has a third corner")
        };
        for e in topology.edges() {
            let [lo, hi] = e.vertices;
            let len = |p: &[DVec3]| (p[hi as usize] - p[lo as usize]).length();
            let (ls, lt) = (len(ps), len(pt));
            if ls > 0.0 || lt > 0.0 {
                edges.push(e.vertices);
                lengths.push((ls, lt));
            }
            if let [f, g] = e.faces[..] {
                let h = Hinge {
                    lo,
                    hi,
                    left: third(f, e.vertices),
                    right: third(g, e.vertices),
                };
                if let (Some(a), Some(b)) = (dihedral(ps, h), dihedral(pt, h)) {
                    hinges.push(h);
                    angles.push((a, b));
                }
            }
        }
        Self {
            edges,
            lengths,
            hinges,
            angles,
        }
    }

    /// Measures a frame at transition value `t` (positions in the models' vertex order).
    ///
    /// # Panics
    /// If `positions` has too few vertices.
    pub fn measure(&self, positions: &[DVec3], t: f64) -> TearMeasure {
        let mut out = TearMeasure {
            max_edge_ratio: 1.0,
            mean_edge_log: 0.0,
            edges_beyond: 0,
            max_dihedral: 0.0,
            mean_dihedral: 0.0,
            hinges_beyond: 0,
        };
        for (&[lo, hi], &(ls, lt)) in self.edges.iter().zip(&self.lengths) {
            let blend = (1.0 - t) * ls + t * lt;
            let l = (positions[hi as usize] - positions[lo as usize]).length();
            let ratio = if l > 0.0 && blend > 0.0 {
                (l / blend).max(blend / l)
            } else {
                f64::INFINITY
            };
            out.max_edge_ratio = out.max_edge_ratio.max(ratio);
            out.mean_edge_log += ratio.ln();
            out.edges_beyond += usize::from(ratio > EDGE_RATIO_LIMIT);
        }
        for (&h, &(a, b)) in self.hinges.iter().zip(&self.angles) {
            // A hinge degenerate in the frame has no angle: count it as folded flat back.
            let deviation =
                dihedral(positions, h).map_or(PI, |d| wrap(d - ((1.0 - t) * a + t * b)).abs());
            out.max_dihedral = out.max_dihedral.max(deviation);
            out.mean_dihedral += deviation;
            out.hinges_beyond += usize::from(deviation > DIHEDRAL_LIMIT);
        }
        out.mean_edge_log /= self.edges.len().max(1) as f64;
        out.mean_dihedral /= self.hinges.len().max(1) as f64;
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use psi_mesh::shapes;

    #[test]
    fn tear_check_of_the_models_themselves_is_clean() {
        let a = shapes::bar(8, 6, 0.5, 3.0, true);
        let b = shapes::bend_bar(&a, 3.0, 1.0);
        let check = TearCheck::new(&a, &b);
        for (t, p) in [(0.0, a.positions()), (1.0, b.positions())] {
            let m = check.measure(p, t);
            assert!(
                m.max_edge_ratio - 1.0 < 1e-12 && m.max_dihedral < 1e-12,
                "{m:?}"
            );
            assert_eq!(
                (m.edges_beyond, m.hinges_beyond),
                (0, 0),
                "within the limits"
            );
        }
        // The source measured as if it were halfway: the bend's hinges are off by half of it.
        let m = check.measure(a.positions(), 0.5);
        assert!(
            m.max_dihedral > 0.0 && m.max_dihedral < DIHEDRAL_LIMIT,
            "{m:?}"
        );
        assert!((wrap(3.0 * PI) - PI).abs() < 1e-12 && (wrap(-PI / 2.0) + PI / 2.0).abs() < 1e-15);
    }
}
