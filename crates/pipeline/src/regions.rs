//! Regions of local interpolation: which vertices each region holds, and how strongly
//! ([`memberships`]), and the rules that follow from them: which faces turn with a region's
//! extra turns ([`turns`]) and what a local interpolation's translation holds in place
//! ([`translation`]).

use std::cmp::Ordering;
use std::collections::BinaryHeap;
use std::path::Path;

use psi_config::{Region, Rest, Selection};
use psi_mesh::TriMesh;
use psi_morph::Translation;

use crate::PipelineError;
use crate::load::Input;

/// The membership of every vertex in every region, in `[0, 1]`: 1 inside, falling smoothly to
/// 0 across the region's border (`falloff` × the bounding-box diagonal wide), 0 beyond.
///
/// Vertex-list regions measure the border along the mesh's edges (a shortest-path distance on
/// the reference model), so a border does not jump across a gap to a nearby but unconnected
/// part; sphere regions measure it in space from the sphere's surface; property regions take
/// the property's value as the membership (their `falloff` is not used).
pub(crate) fn memberships(
    regions: &[Region],
    reference: &Input,
) -> Result<Vec<Vec<f64>>, PipelineError> {
    let mesh = &reference.loaded.mesh;
    let diag = mesh.bbox_diagonal();
    let mut graph = None;
    regions
        .iter()
        .map(|region| {
            let fail = |message: String| PipelineError::Region {
                region: region.name.clone(),
                message,
            };
            let width = region.falloff * diag;
            match &region.selection {
                Selection::Vertices(path) => {
                    let ids = read_vertex_file(path, mesh.vertex_count()).map_err(fail)?;
                    let graph = graph.get_or_insert_with(|| EdgeGraph::new(mesh));
                    let distance = graph.distances(&ids, width);
                    Ok(distance.iter().map(|&d| border(d, width)).collect())
                }
                Selection::Sphere { center, radius } => {
                    let c = psi_mesh::DVec3::from(*center);
                    Ok(mesh
                        .positions()
                        .iter()
                        .map(|p| border(((*p - c).length() - radius).max(0.0), width))
                        .collect())
                }
                Selection::Property(name) => {
                    let attributes = &reference.loaded.attributes;
                    let Some(prop) = attributes.vertex_property(name) else {
                        let have: Vec<&str> = attributes
                            .vertex_properties
                            .iter()
                            .map(|p| p.name.as_str())
                            .collect();
                        return Err(fail(format!(
                            "the reference model {} has no vertex property \"{name}\" (it has: {})",
                            reference.path.display(),
                            if have.is_empty() {
                                "none".to_string()
                            } else {
                                have.join(", ")
                            }
                        )));
                    };
                    (0..mesh.vertex_count())
                        .map(|v| match prop.values.get_f64(v) {
                            Some(x) if (0.0..=1.0).contains(&x) => Ok(x),
                            Some(x) => {
                                Err(fail(format!("vertex {v} has {name} = {x}, outside [0, 1]")))
                            }
                            None => Err(fail(format!("vertex {v} has no {name} value"))),
                        })
                        .collect()
                }
            }
        })
        .collect()
}

/// The faces that turn with each region's extra turns, with the turns (regions with
/// `turns = 0` are left out): a face turns with a region when it is mostly inside it, that is
/// when the memberships of its three corners add up to at least 1.5.
pub(crate) fn turns(
    regions: &[Region],
    memberships: &[Vec<f64>],
    faces: &[[u32; 3]],
) -> Vec<(Vec<u32>, i32)> {
    regions
        .iter()
        .zip(memberships)
        .filter(|(region, _)| region.turns != 0)
        .map(|(region, m)| {
            let inside = (0..faces.len() as u32)
                .filter(|&f| {
                    faces[f as usize]
                        .iter()
                        .map(|&v| m[v as usize])
                        .sum::<f64>()
                        >= 1.5
                })
                .collect();
            (inside, region.turns)
        })
        .collect()
}

/// The translation rule of a run: the configured one; else, for a local interpolation whose
/// rest is frozen, the vertices outside every region anchored in place (they keep the source
/// shape, so they stay exactly where they are); else the barycenter rule.
pub(crate) fn translation(
    configured: Option<&Translation>,
    rest: Rest,
    memberships: &[Vec<f64>],
) -> Translation {
    if let Some(t) = configured {
        return t.clone();
    }
    let n = memberships.first().map_or(0, Vec::len);
    let frozen: Vec<u32> = (0..n)
        .filter(|&v| memberships.iter().all(|m| m[v] == 0.0))
        .map(|v| v as u32)
        .collect();
    if rest == Rest::Frozen && !frozen.is_empty() {
        Translation::Anchor(frozen)
    } else {
        Translation::Barycenter
    }
}

/// Membership at distance `d` from a region: 1 at 0, smoothly down to 0 at `width`.
fn border(d: f64, width: f64) -> f64 {
    if d <= 0.0 {
        1.0
    } else if d >= width {
        0.0
    } else {
        let s = 1.0 - d / width;
        s * s * (3.0 - 2.0 * s)
    }
}

/// Reads a file of vertex ids, one per line (blank lines and `#` comments allowed).
fn read_vertex_file(path: &Path, vertex_count: usize) -> Result<Vec<u32>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let mut ids = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.split('#').next().unwrap_or("").trim();
        if line.is_empty() {
            continue;
        }
        let at = || format!("{}: line {}", path.display(), i + 1);
        let id: u64 = line
            .parse()
            .map_err(|_| format!("{}: \"{line}\" is not a vertex id", at()))?;
        if id >= vertex_count as u64 {
            return Err(format!(
                "{}: vertex {id} does not exist (the reference model has {vertex_count} vertices)",
                at()
            ));
        }
        ids.push(id as u32);
    }
    if ids.is_empty() {
        return Err(format!("{} lists no vertex", path.display()));
    }
    Ok(ids)
}

/// The vertex graph of a mesh's edges, weighted by edge length (compressed rows).
struct EdgeGraph {
    offsets: Vec<usize>,
    neighbours: Vec<(u32, f64)>,
}

impl EdgeGraph {
    fn new(mesh: &TriMesh) -> Self {
        let n = mesh.vertex_count();
        let p = mesh.positions();
        let mut degree = vec![0usize; n + 1];
        for tri in mesh.faces() {
            for &v in tri {
                degree[v as usize] += 2;
            }
        }
        let mut offsets = vec![0usize; n + 1];
        for v in 0..n {
            offsets[v + 1] = offsets[v] + degree[v];
        }
        let mut fill = offsets.clone();
        let mut neighbours = vec![(0u32, 0.0); offsets[n]];
        for tri in mesh.faces() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let len = (p[a as usize] - p[b as usize]).length();
                neighbours[fill[a as usize]] = (b, len);
                fill[a as usize] += 1;
                neighbours[fill[b as usize]] = (a, len);
                fill[b as usize] += 1;
            }
        }
        Self {
            offsets,
            neighbours,
        }
    }

    /// Shortest-path distance along edges from the nearest source, up to `limit` (vertices
    /// farther away get infinity).
    fn distances(&self, sources: &[u32], limit: f64) -> Vec<f64> {
        let n = self.offsets.len() - 1;
        let mut dist = vec![f64::INFINITY; n];
        let mut heap = BinaryHeap::new();
        for &s in sources {
            dist[s as usize] = 0.0;
            heap.push(Item(0.0, s));
        }
        while let Some(Item(d, v)) = heap.pop() {
            if d > dist[v as usize] {
                continue;
            }
            for &(w, len) in
                &self.neighbours[self.offsets[v as usize]..self.offsets[v as usize + 1]]
            {
                let nd = d + len;
                if nd < dist[w as usize] && nd < limit {
                    dist[w as usize] = nd;
                    heap.push(Item(nd, w));
                }
            }
        }
        dist
    }
}

/// A heap entry ordered by smallest distance first.
struct Item(f64, u32);

impl PartialEq for Item {
    fn eq(&self, other: &Self) -> bool {
        self.cmp(other) == Ordering::Equal
    }
}
impl Eq for Item {}
impl PartialOrd for Item {
    fn partial_cmp(&self, other: &Self) -> Option<Ordering> {
        Some(self.cmp(other))
    }
}
impl Ord for Item {
    fn cmp(&self, other: &Self) -> Ordering {
        other.0.total_cmp(&self.0).then(other.1.cmp(&self.1))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn border_is_smooth_and_bounded() {
        assert_eq!(border(0.0, 1.0), 1.0);
        assert_eq!(border(1.0, 1.0), 0.0);
        assert_eq!(border(0.5, 1.0), 0.5);
        assert_eq!(border(0.3, 0.0), 0.0);
    }

    #[test]
    fn frozen_rests_anchor_the_vertices_outside_every_region() {
        let member = vec![vec![1.0, 0.5, 0.0, 0.0], vec![0.0, 0.0, 0.0, 0.2]];
        assert_eq!(
            translation(None, Rest::Frozen, &member),
            Translation::Anchor(vec![2])
        );
        assert_eq!(
            translation(None, Rest::Global, &member),
            Translation::Barycenter
        );
        assert_eq!(
            translation(None, Rest::Frozen, &[]),
            Translation::Barycenter
        );
        let anchor = Translation::Anchor(vec![0]);
        assert_eq!(translation(Some(&anchor), Rest::Frozen, &member), anchor);
    }

    #[test]
    fn faces_mostly_inside_turn_with_their_region() {
        let mut region = Region::new("r".into(), Selection::Property("q".into()));
        region.turns = 2;
        let still = Region::new("s".into(), Selection::Property("q".into()));
        let member = vec![vec![1.0, 1.0, 0.4, 0.0], vec![1.0; 4]];
        let faces = [[0, 1, 2], [1, 2, 3], [0, 1, 3]];
        assert_eq!(
            turns(&[region, still], &member, &faces),
            vec![(vec![0, 2], 2)]
        );
    }

    #[test]
    fn edge_distances_follow_the_mesh() {
        let grid = psi_mesh::shapes::grid(4, 1);
        let g = EdgeGraph::new(&grid);
        let d = g.distances(&[0], 10.0);
        assert_eq!(d[0], 0.0);
        assert!((d[4] - 1.0).abs() < 1e-12);
        let cut = g.distances(&[0], 0.3);
        assert_eq!(cut[4], f64::INFINITY);
    }
}
