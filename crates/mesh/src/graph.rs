//! Graphs over a mesh's vertices or faces, in compressed rows, and the two traversals psi runs
//! on them.

use std::cmp::Ordering;
use std::collections::BinaryHeap;

use crate::EdgeTopology;

/// An undirected graph on nodes `0..node_count()` in compressed rows: the neighbours of every
/// node, sorted and without repeats. Vertices joined by an edge ([`Adjacency::of_vertices`]) or
/// faces joined by a manifold edge ([`Adjacency::of_faces`]); it reads the faces only, so one
/// graph serves every model of a connectivity.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Adjacency {
    offsets: Vec<usize>,
    neighbours: Vec<u32>,
}

impl Adjacency {
    /// The graph of `node_count` nodes with the given joined pairs (in any order, repeats
    /// allowed; a pair of a node with itself is ignored).
    ///
    /// # Panics
    /// If a pair names a node `≥ node_count`.
    pub(crate) fn from_pairs(
        node_count: usize,
        pairs: impl IntoIterator<Item = (u32, u32)>,
    ) -> Self {
        let pairs: Vec<(u32, u32)> = pairs.into_iter().filter(|(a, b)| a != b).collect();
        let mut degree = vec![0usize; node_count];
        for &(a, b) in &pairs {
            degree[a as usize] += 1;
            degree[b as usize] += 1;
        }
        let mut offsets = Vec::with_capacity(node_count + 1);
        offsets.push(0);
        for d in &degree {
            offsets.push(offsets[offsets.len() - 1] + d);
        }
        let mut fill = offsets[..node_count].to_vec();
        let mut neighbours = vec![0u32; offsets[node_count]];
        for (a, b) in pairs {
            neighbours[fill[a as usize]] = b;
            fill[a as usize] += 1;
            neighbours[fill[b as usize]] = a;
            fill[b as usize] += 1;
        }
        // Sort and drop repeats row by row, compacting in place.
        let mut kept = 0;
        for node in 0..node_count {
            let row = offsets[node]..offsets[node + 1];
            neighbours[row.clone()].sort_unstable();
            offsets[node] = kept;
            let mut last = None;
            for i in row {
                let g = neighbours[i];
                if last != Some(g) {
                    neighbours[kept] = g;
                    kept += 1;
                    last = Some(g);
                }
            }
        }
        offsets[node_count] = kept;
        neighbours.truncate(kept);
        Self {
            offsets,
            neighbours,
        }
    }

    /// The vertices of `faces` (over `vertex_count` vertices) joined by the faces' edges.
    ///
    /// # Panics
    /// If a face index is not below `vertex_count`.
    pub fn of_vertices(vertex_count: usize, faces: &[[u32; 3]]) -> Self {
        let edges = faces
            .iter()
            .flat_map(|t| [(t[0], t[1]), (t[1], t[2]), (t[2], t[0])]);
        Self::from_pairs(vertex_count, edges)
    }

    /// The faces joined across manifold edges (edges with exactly two faces).
    pub fn of_faces(faces: &[[u32; 3]]) -> Self {
        Self::from_pairs(faces.len(), EdgeTopology::new(faces).face_adjacency())
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.offsets.len() - 1
    }

    /// The nodes joined to node `i`, in increasing order.
    ///
    /// # Panics
    /// If `i` is not a node.
    pub fn neighbours(&self, i: usize) -> &[u32] {
        &self.neighbours[self.offsets[i]..self.offsets[i + 1]]
    }

    /// Shortest-path distances from the nearest of `sources`, with `length(a, b)` the length of
    /// the link between joined nodes `a` and `b` (non-negative, the same either way round).
    /// Only paths shorter than `limit` are followed: a node farther away (or not connected)
    /// gets infinity. Dijkstra's algorithm; the result does not depend on the order of the
    /// sources or of the links.
    ///
    /// # Panics
    /// If a source is not a node.
    pub fn distances(
        &self,
        sources: &[u32],
        limit: f64,
        length: impl Fn(u32, u32) -> f64,
    ) -> Vec<f64> {
        let mut dist = vec![f64::INFINITY; self.node_count()];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            dist[s as usize] = 0.0;
            heap.push(Nearest::new(0.0, s));
        }
        while let Some(Nearest { distance, key: v }) = heap.pop() {
            if distance > dist[v as usize] {
                continue;
            }
            for &w in self.neighbours(v as usize) {
                let d = distance + length(v, w);
                if d < dist[w as usize] && d < limit {
                    dist[w as usize] = d;
                    heap.push(Nearest::new(d, w));
                }
            }
        }
        dist
    }

    /// Grows a minimum spanning tree from `seed` (Prim's algorithm) and calls `visit(from, to)`
    /// for every node it reaches, in the order it reaches them: each time the shortest link
    /// from a reached node to a node not yet reached, ties to the lower `to`, then the lower
    /// `from`. `distance(a, b)` is the length of the link from `a` to `b`, `None` where the
    /// link is not to be followed. `reached` marks the nodes already reached (set for the seed
    /// and every visited node), so that several trees can grow over disjoint parts of one
    /// graph.
    ///
    /// # Panics
    /// If `seed` is not a node or `reached` has another length than the node count.
    pub fn spanning_order(
        &self,
        seed: usize,
        reached: &mut [bool],
        distance: impl Fn(usize, usize) -> Option<f64>,
        mut visit: impl FnMut(usize, usize),
    ) {
        assert_eq!(reached.len(), self.node_count(), "one mark per node");
        let mut heap = BinaryHeap::new();
        let links = |from: usize, reached: &[bool], heap: &mut BinaryHeap<Nearest<(u32, u32)>>| {
            for &to in self.neighbours(from) {
                if !reached[to as usize]
                    && let Some(d) = distance(from, to as usize)
                {
                    heap.push(Nearest::new(d, (to, from as u32)));
                }
            }
        };
        reached[seed] = true;
        links(seed, reached, &mut heap);
        while let Some(Nearest {
            key: (to, from), ..
        }) = heap.pop()
        {
            let to = to as usize;
            if reached[to] {
                continue;
            }
            reached[to] = true;
            visit(from as usize, to);
            links(to, reached, &mut heap);
        }
    }
}

/// An entry of a [`BinaryHeap`] that pops the smallest distance first, ties to the smallest
/// key.
#[derive(Debug, Clone, Copy)]
struct Nearest<K> {
    distance: f64,
    key: K,
}

impl<K> Nearest<K> {
    fn new(distance: f64, key: K) -> Self {
        Self { distance, key }
    }
}

impl<K: Ord> Ord for Nearest<K> {
    /// Reversed, so that the max-heap pops the smallest distance (then key) first.
    fn cmp(&self, other: &Self) -> Ordering {
        other
            .distance
            .total_cmp(&self.distance)
            .then_with(|| other.key.cmp(&self.key))
    }
}

impl<K: Ord> PartialOrd for Nearest<K> {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}

impl<K: Ord> PartialEq for Nearest<K> {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}

impl<K: Ord> Eq for Nearest<K> {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;

    #[test]
    fn rows_are_symmetric_sorted_and_without_repeats() {
        let g = Adjacency::of_faces(shapes::grid(3, 2).faces());
        assert_eq!(g.node_count(), 12);
        for f in 0..g.node_count() {
            let n = g.neighbours(f);
            assert!(n.windows(2).all(|w| w[0] < w[1]));
            for &h in n {
                assert!(g.neighbours(h as usize).contains(&(f as u32)));
            }
        }
        let repeated = Adjacency::from_pairs(3, [(0, 1), (1, 0), (2, 2)]);
        assert_eq!(repeated.neighbours(0), &[1]);
        assert_eq!(repeated.neighbours(1), &[0]);
        assert!(repeated.neighbours(2).is_empty());
    }

    #[test]
    fn vertex_rows_are_the_edges() {
        let g = Adjacency::of_vertices(4, &[[0, 1, 2], [2, 1, 3]]);
        assert_eq!(g.neighbours(0), &[1, 2]);
        assert_eq!(g.neighbours(1), &[0, 2, 3]);
        assert_eq!(g.neighbours(3), &[1, 2]);
    }

    #[test]
    fn edge_distances_follow_the_mesh() {
        let grid = shapes::grid(4, 1);
        let p = grid.positions();
        let g = Adjacency::of_vertices(grid.vertex_count(), grid.faces());
        let length = |a: u32, b: u32| (p[a as usize] - p[b as usize]).length();
        let d = g.distances(&[0], 10.0, length);
        assert_eq!(d[0], 0.0);
        assert!((d[4] - 1.0).abs() < 1e-12);
        let cut = g.distances(&[0], 0.3, length);
        assert_eq!(cut[4], f64::INFINITY);
    }

    #[test]
    fn spanning_order_takes_the_shortest_link_first_and_ties_by_index() {
        // A cycle 0 – 1 – 2 – 3 – 0 whose link 1 – 2 is the longest.
        let g = Adjacency::from_pairs(4, [(0, 1), (1, 2), (2, 3), (0, 3)]);
        let length = |a: usize, b: usize| {
            Some(if a.min(b) == 1 && a.max(b) == 2 {
                5.0
            } else {
                1.0
            })
        };
        let mut reached = vec![false; 4];
        let mut order = Vec::new();
        g.spanning_order(0, &mut reached, length, |from, to| order.push((from, to)));
        assert_eq!(order, vec![(0, 1), (0, 3), (3, 2)]);
        assert!(reached.iter().all(|&r| r));
        // A link that is not followed leaves its node for another tree.
        let mut reached = vec![false; 4];
        let mut order = Vec::new();
        let cut = |a: usize, b: usize| (a.max(b) != 3).then_some(1.0);
        g.spanning_order(0, &mut reached, cut, |from, to| order.push((from, to)));
        assert_eq!(order, vec![(0, 1), (1, 2)]);
        assert!(!reached[3]);
    }
}
