//! Connected components of a face list.

/// Connected components of a mesh's vertices, joined by shared faces.
///
/// Components are numbered in order of their lowest vertex index, so the numbering is
/// deterministic. A vertex that no face uses forms a component of its own and is reported by
/// [`Components::is_isolated`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Components {
    label: Vec<u32>,
    count: usize,
    referenced: Vec<bool>,
}

impl Components {
    /// Computes the components of `faces` over `vertex_count` vertices.
    ///
    /// # Panics
    /// If a face index is not below `vertex_count` (a [`crate::TriMesh`] never has one).
    pub fn new(vertex_count: usize, faces: &[[u32; 3]]) -> Self {
        let mut parent: Vec<u32> = (0..vertex_count as u32).collect();
        let mut referenced = vec![false; vertex_count];
        for tri in faces {
            for &v in tri {
                referenced[v as usize] = true;
            }
            union(&mut parent, tri[0], tri[1]);
            union(&mut parent, tri[0], tri[2]);
        }
        let mut label = vec![u32::MAX; vertex_count];
        let mut count = 0usize;
        for v in 0..vertex_count {
            let root = find(&mut parent, v as u32) as usize;
            if label[root] == u32::MAX {
                label[root] = count as u32;
                count += 1;
            }
            label[v] = label[root];
        }
        Self {
            label,
            count,
            referenced,
        }
    }

    /// Number of components, isolated vertices included.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Component label of every vertex, in `0..count()`.
    pub fn labels(&self) -> &[u32] {
        &self.label
    }

    /// True when no face uses vertex `v`.
    pub fn is_isolated(&self, v: usize) -> bool {
        !self.referenced[v]
    }

    /// Number of vertices that no face uses.
    pub(crate) fn isolated_count(&self) -> usize {
        self.referenced.iter().filter(|r| !**r).count()
    }

    /// Number of components that contain at least one face.
    pub(crate) fn face_component_count(&self) -> usize {
        self.count - self.isolated_count()
    }

    /// The lowest vertex of every component that has faces, in component order. These are the
    /// vertices the Poisson solver pins by default.
    pub fn representatives(&self) -> Vec<u32> {
        let mut seen = vec![false; self.count];
        let mut reps = Vec::new();
        for (v, &c) in self.label.iter().enumerate() {
            if !seen[c as usize] {
                seen[c as usize] = true;
                if self.referenced[v] {
                    reps.push(v as u32);
                }
            }
        }
        reps
    }
}

/// Joins the sets of `a` and `b`; the smaller root becomes the root, so every root is its
/// component's lowest vertex.
fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    parent[ra.max(rb) as usize] = ra.min(rb);
}

fn find(parent: &mut [u32], mut v: u32) -> u32 {
    while parent[v as usize] != v {
        let next = parent[v as usize];
        parent[v as usize] = parent[next as usize];
        v = next;
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn two_triangles_and_an_isolated_vertex() {
        let c = Components::new(7, &[[4, 5, 6], [0, 2, 1]]);
        assert_eq!(c.count(), 3);
        assert_eq!(c.labels(), &[0, 0, 0, 1, 2, 2, 2]);
        assert!(c.is_isolated(3));
        assert_eq!(c.isolated_count(), 1);
        assert_eq!(c.face_component_count(), 2);
        assert_eq!(c.representatives(), vec![0, 4]);
    }

    #[test]
    fn chain_merges_into_one() {
        let c = Components::new(5, &[[3, 4, 2], [0, 1, 2]]);
        assert_eq!(c.count(), 1);
        assert_eq!(c.representatives(), vec![0]);
    }
}
