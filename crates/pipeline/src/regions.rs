//! Regions of local interpolation: which vertices each region holds, and how strongly
//! ([`memberships`]), and the rules that follow from them: which faces turn with a region's
//! extra turns ([`turns`]) and what a local interpolation's translation holds in place
//! ([`translation`]).

use std::path::Path;

use psi_config::{Region, Rest, Selection};
use psi_mesh::Adjacency;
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
                    let graph = graph.get_or_insert_with(|| {
                        Adjacency::of_vertices(mesh.vertex_count(), mesh.faces())
                    });
                    let p = mesh.positions();
                    let distance = graph
                        .distances(&ids, width, |a, b| (p[a as usize] - p[b as usize]).length());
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
}
