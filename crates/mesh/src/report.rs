//! What `psi check` says about one mesh.

use std::collections::HashMap;
use std::fmt;

use crate::{Components, EdgeTopology, TriMesh};

/// A face whose area is at most this fraction of the squared bounding-box diagonal counts as
/// degenerate: it spans no usable plane and is left out of the Poisson energy.
pub(crate) const DEGENERATE_AREA_RATIO: f64 = 1e-14;

/// How many offending elements a report lists by index before it only counts them.
const LISTED: usize = 8;

/// Topology and geometry findings for one mesh.
///
/// Nothing here is an error by itself: Poisson interpolation copes with boundaries, several
/// components, non-manifold edges and unreferenced vertices. The report tells the user what they
/// have; degenerate faces are left out of the energy (with a warning), and faces are never merged
/// or removed.
#[derive(Debug, Clone, PartialEq)]
pub struct ValidationReport {
    /// Number of vertices.
    pub vertices: usize,
    /// Number of faces.
    pub faces: usize,
    /// Connected components that contain faces.
    pub components: usize,
    /// Closed loops of boundary edges.
    pub boundary_loops: usize,
    /// Edges with three or more faces, as vertex pairs.
    pub non_manifold_edges: Vec<[u32; 2]>,
    /// Faces with (near-)zero area, see [`TriMesh::degenerate_faces`].
    pub degenerate_faces: Vec<u32>,
    /// Faces that use the same three vertices as an earlier face: `(earlier, later)`.
    pub duplicate_faces: Vec<(u32, u32)>,
    /// Vertices that no face uses.
    pub unreferenced_vertices: Vec<u32>,
}

impl ValidationReport {
    /// Examines `mesh`.
    pub fn new(mesh: &TriMesh) -> Self {
        let topo = EdgeTopology::new(mesh.faces());
        let comps = Components::new(mesh.vertex_count(), mesh.faces());
        Self {
            vertices: mesh.vertex_count(),
            faces: mesh.face_count(),
            components: comps.face_component_count(),
            boundary_loops: topo.boundary_loop_count(),
            non_manifold_edges: topo.non_manifold_edges().map(|e| e.vertices).collect(),
            degenerate_faces: mesh.degenerate_faces(),
            duplicate_faces: duplicate_faces(mesh.faces()),
            unreferenced_vertices: (0..mesh.vertex_count())
                .filter(|&v| comps.is_isolated(v))
                .map(|v| v as u32)
                .collect(),
        }
    }
}

impl TriMesh {
    /// Faces whose area is at most `1e-14` times the squared bounding-box diagonal (they span
    /// no usable plane), in increasing order.
    pub fn degenerate_faces(&self) -> Vec<u32> {
        let limit = DEGENERATE_AREA_RATIO * self.bbox_diagonal().powi(2);
        (0..self.face_count())
            .filter(|&f| 0.5 * self.face_cross(f).length() <= limit)
            .map(|f| f as u32)
            .collect()
    }
}

fn duplicate_faces(faces: &[[u32; 3]]) -> Vec<(u32, u32)> {
    let mut first: HashMap<[u32; 3], u32> = HashMap::with_capacity(faces.len());
    let mut dups = Vec::new();
    for (f, tri) in faces.iter().enumerate() {
        let mut key = *tri;
        key.sort_unstable();
        match first.get(&key) {
            Some(&earlier) => dups.push((earlier, f as u32)),
            None => {
                first.insert(key, f as u32);
            }
        }
    }
    dups
}

fn list<T: fmt::Debug>(items: &[T]) -> String {
    let shown: Vec<String> = items
        .iter()
        .take(LISTED)
        .map(|i| format!("{i:?}"))
        .collect();
    let more = items.len().saturating_sub(LISTED);
    if more > 0 {
        format!("{} and {more} more", shown.join(", "))
    } else {
        shown.join(", ")
    }
}

impl fmt::Display for ValidationReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "vertices: {}", self.vertices)?;
        writeln!(f, "faces: {}", self.faces)?;
        writeln!(f, "components: {}", self.components)?;
        writeln!(f, "boundary loops: {}", self.boundary_loops)?;
        let rows: [(&str, usize, String); 4] = [
            (
                "non-manifold edges",
                self.non_manifold_edges.len(),
                list(&self.non_manifold_edges),
            ),
            (
                "degenerate faces",
                self.degenerate_faces.len(),
                list(&self.degenerate_faces),
            ),
            (
                "duplicate faces",
                self.duplicate_faces.len(),
                list(&self.duplicate_faces),
            ),
            (
                "unreferenced vertices",
                self.unreferenced_vertices.len(),
                list(&self.unreferenced_vertices),
            ),
        ];
        for (name, count, items) in rows {
            if count == 0 {
                writeln!(f, "{name}: 0")?;
            } else {
                writeln!(f, "{name}: {count} ({items})")?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DVec3;

    #[test]
    fn finds_degenerate_duplicate_and_unreferenced() {
        let p = vec![
            DVec3::ZERO,
            DVec3::X,
            DVec3::Y,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::splat(9.0),
        ];
        // Face 1 is collinear (0, 1, 3 on the x axis); face 2 repeats face 0.
        let m = TriMesh::try_new(p, vec![[0, 1, 2], [0, 1, 3], [2, 0, 1]]).unwrap();
        let r = ValidationReport::new(&m);
        assert_eq!(r.degenerate_faces, vec![1]);
        assert_eq!(r.duplicate_faces, vec![(0, 2)]);
        assert_eq!(r.unreferenced_vertices, vec![4]);
        assert_eq!(r.non_manifold_edges, vec![[0, 1]]);
        let text = r.to_string();
        assert!(text.contains("duplicate faces: 1 ((0, 2))"), "{text}");
        assert!(text.contains("unreferenced vertices: 1 (4)"), "{text}");
    }
}
