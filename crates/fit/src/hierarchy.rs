//! A bounding-volume hierarchy over triangles whose nodes also bound their faces' normals, for
//! nearest-point searches that skip whole subtrees facing the wrong way.

use psi_mesh::DVec3;

/// Faces per leaf, at most.
const LEAF_SIZE: usize = 4;

/// Nodes on the search stack, at most: the tree is balanced (median splits), so its depth is
/// at most `log2` of the face count plus one, which for `u32` faces is below this.
const STACK: usize = 64;

/// A face to put in the hierarchy.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Leaf {
    /// Its index, passed back to the search's leaf test.
    pub face: u32,
    /// Its corners.
    pub corners: [DVec3; 3],
    /// Its unit normal.
    pub normal: DVec3,
}

/// A node: a box around its faces and a cone around their normals.
#[derive(Debug, Clone, Copy)]
struct Node {
    lo: DVec3,
    hi: DVec3,
    /// The cone's axis (unit), or zero when the cone is wider than a half-space.
    axis: DVec3,
    /// The sine of the cone's half-angle (at most 90°); unused when `axis` is zero.
    spread: f64,
    /// A leaf's first face in [`Hierarchy::faces`]; an inner node's second child (its first
    /// is the next node).
    start: u32,
    /// A leaf's face count; 0 for an inner node.
    count: u32,
}

impl Node {
    /// The squared distance from `p` to the box.
    fn distance_squared(&self, p: DVec3) -> f64 {
        (self.lo - p)
            .max(p - self.hi)
            .max(DVec3::ZERO)
            .length_squared()
    }

    /// True when every face below has a normal at 90° or more from the unit vector `n`.
    fn faces_away_from(&self, n: DVec3) -> bool {
        // A normal within the half-angle θ of the axis is at 90° or more from `n` when `n` is
        // at 90° + θ or more from the axis: `axis · n ≤ −sin θ`. The margin keeps rounding
        // on the safe side (a subtree kept for nothing, never one pruned wrongly).
        self.axis != DVec3::ZERO && self.axis.dot(n) < -self.spread - 1e-9
    }
}

/// The hierarchy: binary, split at the median of the face centroids along the longest extent,
/// up to [`LEAF_SIZE`] faces a leaf. The same faces give the same tree.
#[derive(Debug, Clone)]
pub(crate) struct Hierarchy {
    nodes: Vec<Node>,
    faces: Vec<u32>,
}

impl Hierarchy {
    /// Builds the hierarchy over `leaves` (at least one).
    pub fn new(mut leaves: Vec<Leaf>) -> Self {
        assert!(!leaves.is_empty(), "a hierarchy has at least one face");
        let mut nodes = Vec::with_capacity(2 * leaves.len().div_ceil(LEAF_SIZE));
        build(&mut nodes, &mut leaves, 0);
        Self {
            nodes,
            faces: leaves.iter().map(|l| l.face).collect(),
        }
    }

    /// The best leaf for `p`: visits the nodes whose box is nearer than the best so far
    /// (squared distances, starting from `max_squared`), nearer child first, except those whose
    /// cone faces away from `normal` when one is given (unit). `leaf(face, best_squared)`
    /// returns the face's squared distance and value, or `None` to pass it; a result counts
    /// when its squared distance is below the best so far.
    pub fn nearest<T>(
        &self,
        p: DVec3,
        max_squared: f64,
        normal: Option<DVec3>,
        mut leaf: impl FnMut(u32, f64) -> Option<(f64, T)>,
    ) -> Option<T> {
        let skip = |node: &Node| normal.is_some_and(|n| node.faces_away_from(n));
        let mut best = max_squared;
        let mut found = None;
        let mut stack = [(0u32, 0.0f64); STACK];
        let root = &self.nodes[0];
        if skip(root) {
            return None;
        }
        stack[0] = (0, root.distance_squared(p));
        let mut depth = 1;
        while depth > 0 {
            depth -= 1;
            let (index, distance) = stack[depth];
            if distance >= best {
                continue;
            }
            let node = &self.nodes[index as usize];
            if node.count > 0 {
                let start = node.start as usize;
                for &face in &self.faces[start..start + node.count as usize] {
                    if let Some((d, value)) = leaf(face, best)
                        && d < best
                    {
                        best = d;
                        found = Some(value);
                    }
                }
                continue;
            }
            let (first, second) = (index + 1, node.start);
            let (a, b) = (&self.nodes[first as usize], &self.nodes[second as usize]);
            let (da, db) = (a.distance_squared(p), b.distance_squared(p));
            // Push the farther child first, so that the nearer one is searched first.
            let mut children = [(first, da, skip(a)), (second, db, skip(b))];
            if da < db {
                children.swap(0, 1);
            }
            for (child, d, skipped) in children {
                if !skipped && d < best {
                    stack[depth] = (child, d);
                    depth += 1;
                }
            }
        }
        found
    }
}

/// Appends the subtree of `leaves` (which start at `offset` in the final face order) to
/// `nodes`, reordering `leaves`; returns the subtree's root index.
fn build(nodes: &mut Vec<Node>, leaves: &mut [Leaf], offset: u32) -> u32 {
    let index = nodes.len() as u32;
    let (mut lo, mut hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let (mut centre_lo, mut centre_hi) = (DVec3::INFINITY, DVec3::NEG_INFINITY);
    let mut sum = DVec3::ZERO;
    for leaf in leaves.iter() {
        for &c in &leaf.corners {
            lo = lo.min(c);
            hi = hi.max(c);
        }
        let centre = centroid(leaf);
        centre_lo = centre_lo.min(centre);
        centre_hi = centre_hi.max(centre);
        sum += leaf.normal;
    }
    let axis = sum.normalize_or_zero();
    let closest = leaves
        .iter()
        .map(|l| l.normal.dot(axis))
        .fold(f64::INFINITY, f64::min);
    let (axis, spread) = if closest > 0.0 {
        (axis, (1.0 - closest * closest).max(0.0).sqrt())
    } else {
        (DVec3::ZERO, 1.0)
    };
    nodes.push(Node {
        lo,
        hi,
        axis,
        spread,
        start: offset,
        count: leaves.len() as u32,
    });
    if leaves.len() > LEAF_SIZE {
        let extent = centre_hi - centre_lo;
        let k = if extent.x >= extent.y && extent.x >= extent.z {
            0
        } else if extent.y >= extent.z {
            1
        } else {
            2
        };
        let mid = leaves.len() / 2;
        leaves.select_nth_unstable_by(mid, |a, b| {
            centroid(a)[k]
                .total_cmp(&centroid(b)[k])
                .then(a.face.cmp(&b.face))
        });
        let (left, right) = leaves.split_at_mut(mid);
        build(nodes, left, offset);
        let second = build(nodes, right, offset + mid as u32);
        let node = &mut nodes[index as usize];
        node.start = second;
        node.count = 0;
    }
    index
}

fn centroid(leaf: &Leaf) -> DVec3 {
    (leaf.corners[0] + leaf.corners[1] + leaf.corners[2]) / 3.0
}
