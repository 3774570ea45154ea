//! Undirected edges and their incident faces.

use std::collections::HashMap;

/// An undirected edge `(lo, hi)` with `lo < hi`, and the faces that contain it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TopoEdge {
    /// The two vertex indices, smaller first.
    pub vertices: [u32; 2],
    /// Indices of the faces containing the edge, in increasing order.
    pub faces: Vec<u32>,
}

/// Edge topology of a face list: every undirected edge with its incident faces.
///
/// An edge with one face is a *boundary* edge, with two an interior manifold edge, with more a
/// *non-manifold* edge. Edges are sorted by their vertex pair, so the order is deterministic.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct EdgeTopology {
    edges: Vec<TopoEdge>,
}

impl EdgeTopology {
    /// Builds the edge list of `faces`.
    pub fn new(faces: &[[u32; 3]]) -> Self {
        let mut map: HashMap<[u32; 2], Vec<u32>> = HashMap::with_capacity(faces.len() * 3 / 2);
        for (f, tri) in faces.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                map.entry([a.min(b), a.max(b)]).or_default().push(f as u32);
            }
        }
        let mut edges: Vec<TopoEdge> = map
            .into_iter()
            .map(|(vertices, faces)| TopoEdge { vertices, faces })
            .collect();
        edges.sort_unstable_by_key(|e| e.vertices);
        Self { edges }
    }

    /// All edges, sorted by vertex pair.
    pub fn edges(&self) -> &[TopoEdge] {
        &self.edges
    }

    /// Edges with exactly one incident face.
    pub fn boundary_edges(&self) -> impl Iterator<Item = &TopoEdge> {
        self.edges.iter().filter(|e| e.faces.len() == 1)
    }

    /// Edges with three or more incident faces.
    pub(crate) fn non_manifold_edges(&self) -> impl Iterator<Item = &TopoEdge> {
        self.edges.iter().filter(|e| e.faces.len() > 2)
    }

    /// Number of closed loops formed by the boundary edges.
    ///
    /// Counted as connected components of the graph of boundary edges, which is the number of
    /// holes for a manifold boundary (where boundary loops touch at a vertex they count as one).
    pub(crate) fn boundary_loop_count(&self) -> usize {
        let boundary: Vec<[u32; 2]> = self.boundary_edges().map(|e| e.vertices).collect();
        let mut index: HashMap<u32, u32> = HashMap::new();
        for e in &boundary {
            for v in e {
                let next = index.len() as u32;
                index.entry(*v).or_insert(next);
            }
        }
        let mut parent: Vec<u32> = (0..index.len() as u32).collect();
        fn root(parent: &mut [u32], mut v: u32) -> u32 {
            while parent[v as usize] != v {
                parent[v as usize] = parent[parent[v as usize] as usize];
                v = parent[v as usize];
            }
            v
        }
        let mut loops = index.len();
        for e in &boundary {
            let a = root(&mut parent, index[&e[0]]);
            let b = root(&mut parent, index[&e[1]]);
            if a != b {
                parent[a as usize] = b;
                loops -= 1;
            }
        }
        loops
    }

    /// Pairs of faces that share an edge, each pair `(f, g)` with `f < g`, for every edge with
    /// exactly two faces. This is the dual graph used to propagate per-face quantities.
    pub(crate) fn face_adjacency(&self) -> impl Iterator<Item = (u32, u32)> + '_ {
        self.edges
            .iter()
            .filter(|e| e.faces.len() == 2)
            .map(|e| (e.faces[0], e.faces[1]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shapes;

    #[test]
    fn closed_sphere_has_no_boundary() {
        let m = shapes::icosphere(2);
        let t = EdgeTopology::new(m.faces());
        assert_eq!(t.boundary_edges().count(), 0);
        assert_eq!(t.non_manifold_edges().count(), 0);
        assert_eq!(t.boundary_loop_count(), 0);
        // Euler: V - E + F = 2.
        let euler = m.vertex_count() as i64 - t.edges().len() as i64 + m.face_count() as i64;
        assert_eq!(euler, 2);
    }

    #[test]
    fn open_bar_has_two_boundary_loops() {
        let m = shapes::bar(8, 4, 1.0, 4.0, false);
        let t = EdgeTopology::new(m.faces());
        assert_eq!(t.boundary_loop_count(), 2);
        assert_eq!(t.non_manifold_edges().count(), 0);
    }

    #[test]
    fn fin_is_non_manifold() {
        let faces = [[0, 1, 2], [1, 0, 3], [0, 1, 4]];
        let t = EdgeTopology::new(&faces);
        let nm: Vec<_> = t.non_manifold_edges().collect();
        assert_eq!(nm.len(), 1);
        assert_eq!(nm[0].vertices, [0, 1]);
        assert_eq!(nm[0].faces, vec![0, 1, 2]);
    }
}
