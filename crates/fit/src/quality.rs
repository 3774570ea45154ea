//! How good a fit is, the bounds it must keep, and where it fails them.

use std::fmt;

use psi_mesh::{DVec3, TriMesh};
use serde::Serialize;

use crate::surface::TargetSurface;

/// What a finished fit measures. Distances are fractions of the target's bounding-box
/// diagonal.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Quality {
    /// The target's bounding-box diagonal, the unit of the distances below.
    pub diagonal: f64,
    /// Largest distance of a fitted vertex to the target surface.
    pub distance_max: f64,
    /// Mean distance of the fitted vertices to the target surface.
    pub distance_mean: f64,
    /// The source vertex farthest from the target.
    pub distance_worst_vertex: u32,
    /// Largest distance of a target vertex to the fitted surface: how much of the target the
    /// fit leaves uncovered (informative: a target may have parts the source lacks).
    pub coverage_max: f64,
    /// Mean distance of the target vertices to the fitted surface.
    pub coverage_mean: f64,
    /// Per landmark, in the order given: the distance of its fitted vertex to its target point.
    pub landmarks: Vec<LandmarkResidual>,
    /// Faces whose orientation flipped against the source (see [`crate::fit`]).
    pub flipped_faces: usize,
    /// Faces that took part in the fit (the non-degenerate ones of the source).
    pub faces: usize,
    /// Largest stretch of a face against the similarity-aligned source: `max(σ1, 1/σ2)` of the
    /// in-plane map's singular values, 1 for a face that kept its shape and size.
    pub stretch_max: f64,
    /// The face with the largest stretch.
    pub stretch_worst_face: u32,
    /// Share of the fitted vertices that had a compatible closest point in the last round.
    pub matched: f64,
}

/// One landmark's residual.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LandmarkResidual {
    /// The source vertex.
    pub source: u32,
    /// Distance of the fitted vertex to its target point, as a fraction of the diagonal.
    pub residual: f64,
}

impl Quality {
    /// The largest landmark residual (0 without landmarks).
    pub fn landmark_max(&self) -> f64 {
        self.landmarks
            .iter()
            .map(|l| l.residual)
            .fold(0.0, f64::max)
    }

    /// The mean landmark residual (0 without landmarks).
    pub fn landmark_mean(&self) -> f64 {
        let n = self.landmarks.len().max(1) as f64;
        self.landmarks.iter().map(|l| l.residual).sum::<f64>() / n
    }
}

impl fmt::Display for Quality {
    /// A few lines for a person: distances, coverage, landmarks, flips, stretch.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "distance to the target: max {:.2e}, mean {:.2e} of the diagonal ({:.0} % of the vertices matched in the last round)",
            self.distance_max,
            self.distance_mean,
            100.0 * self.matched
        )?;
        writeln!(
            f,
            "target covered: its vertices lie at most {:.2e}, on average {:.2e} from the fit",
            self.coverage_max, self.coverage_mean
        )?;
        writeln!(
            f,
            "landmark residuals: max {:.2e}, mean {:.2e} ({} landmarks)",
            self.landmark_max(),
            self.landmark_mean(),
            self.landmarks.len()
        )?;
        write!(
            f,
            "flipped faces: {} of {}; worst stretch {:.2} (face {})",
            self.flipped_faces, self.faces, self.stretch_max, self.stretch_worst_face
        )
    }
}

/// The bounds a fit must keep to be written. The defaults catch a fit that missed the target,
/// tore, folded or collapsed, and let through what a real pair of different shapes needs (a
/// horse's neck that becomes a centaur's torso is stretched about threefold).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Bounds {
    /// Largest distance of a fitted vertex to the target (fraction of the diagonal).
    pub max_distance: f64,
    /// Largest mean distance of the fitted vertices to the target.
    pub mean_distance: f64,
    /// Largest landmark residual.
    pub max_landmark: f64,
    /// Largest share of flipped faces.
    pub max_flipped: f64,
    /// The stretch beyond which a face counts as overstretched.
    pub max_stretch: f64,
    /// Largest share of overstretched faces (a sliver squashed somewhere is a blemish; a patch
    /// of them is a failed fit).
    pub max_stretched: f64,
}

impl Default for Bounds {
    fn default() -> Self {
        Self {
            max_distance: 0.05,
            mean_distance: 0.005,
            max_landmark: 0.01,
            max_flipped: 0.001,
            max_stretch: 25.0,
            max_stretched: 0.001,
        }
    }
}

/// A bound the fit failed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Violation {
    /// What is measured.
    pub measure: Measure,
    /// The fit's value.
    pub value: f64,
    /// The bound it exceeds.
    pub bound: f64,
    /// The worst element, as a source vertex.
    pub worst_vertex: u32,
    /// Source vertices of the region around the worst element: the connected patch of
    /// offending vertices or faces that contains it, in increasing order.
    pub region: Vec<u32>,
}

/// The measures that have bounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// [`Bounds::max_distance`].
    MaxDistance,
    /// [`Bounds::mean_distance`].
    MeanDistance,
    /// [`Bounds::max_landmark`].
    Landmark,
    /// [`Bounds::max_flipped`].
    Flipped,
    /// [`Bounds::max_stretched`]: the share of faces beyond [`Bounds::max_stretch`].
    Stretch,
}

/// How many region vertices a message lists before it only counts them.
const LISTED: usize = 16;

impl fmt::Display for Violation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let what = match self.measure {
            Measure::MaxDistance => "distance to the target",
            Measure::MeanDistance => "mean distance to the target",
            Measure::Landmark => "landmark residual",
            Measure::Flipped => "share of flipped faces",
            Measure::Stretch => "share of overstretched faces",
        };
        let unit = match self.measure {
            Measure::MaxDistance | Measure::MeanDistance | Measure::Landmark => " of the diagonal",
            Measure::Flipped | Measure::Stretch => "",
        };
        write!(
            f,
            "{what} {:.3e}{unit} exceeds {:.3e}; worst at source vertex {}; region: ",
            self.value, self.bound, self.worst_vertex
        )?;
        let listed: Vec<String> = self
            .region
            .iter()
            .take(LISTED)
            .map(u32::to_string)
            .collect();
        write!(f, "vertices {}", listed.join(", "))?;
        if self.region.len() > LISTED {
            write!(f, ", … ({} vertices in all)", self.region.len())?;
        }
        Ok(())
    }
}

/// Per-element measures of a fit, from which [`Quality`] and the violations come.
pub(crate) struct Measures<'a> {
    /// The source's faces.
    pub faces: &'a [[u32; 3]],
    /// Per source vertex: its distance to the target (fraction of the diagonal); `None` for a
    /// vertex on no active face.
    pub distance: Vec<Option<f64>>,
    /// Per source face: its stretch; `None` for a face that took no part.
    pub stretch: Vec<Option<f64>>,
    /// Per source face: whether it flipped.
    pub flipped: Vec<bool>,
}

impl Measures<'_> {
    /// The bounds this fit fails, each with its region.
    pub fn violations(&self, quality: &Quality, bounds: &Bounds) -> Vec<Violation> {
        let mut out = Vec::new();
        let far = |limit: f64| -> Vec<bool> {
            self.distance
                .iter()
                .map(|d| d.is_some_and(|d| d > limit))
                .collect()
        };
        if quality.distance_max > bounds.max_distance {
            let worst = quality.distance_worst_vertex;
            out.push(Violation {
                measure: Measure::MaxDistance,
                value: quality.distance_max,
                bound: bounds.max_distance,
                worst_vertex: worst,
                region: self.vertex_region(&far(bounds.max_distance), worst),
            });
        }
        if quality.distance_mean > bounds.mean_distance {
            let worst = quality.distance_worst_vertex;
            out.push(Violation {
                measure: Measure::MeanDistance,
                value: quality.distance_mean,
                bound: bounds.mean_distance,
                worst_vertex: worst,
                region: self.vertex_region(&far(bounds.mean_distance), worst),
            });
        }
        let landmark_max = quality.landmark_max();
        if landmark_max > bounds.max_landmark {
            let region: Vec<u32> = {
                let mut r: Vec<u32> = quality
                    .landmarks
                    .iter()
                    .filter(|l| l.residual > bounds.max_landmark)
                    .map(|l| l.source)
                    .collect();
                r.sort_unstable();
                r
            };
            let worst = quality
                .landmarks
                .iter()
                .max_by(|a, b| a.residual.total_cmp(&b.residual))
                .map_or(0, |l| l.source);
            out.push(Violation {
                measure: Measure::Landmark,
                value: landmark_max,
                bound: bounds.max_landmark,
                worst_vertex: worst,
                region,
            });
        }
        let share = quality.flipped_faces as f64 / quality.faces.max(1) as f64;
        if share > bounds.max_flipped {
            let (worst, region) = self.largest_face_region(&self.flipped);
            out.push(Violation {
                measure: Measure::Flipped,
                value: share,
                bound: bounds.max_flipped,
                worst_vertex: worst,
                region,
            });
        }
        let bad: Vec<bool> = self
            .stretch
            .iter()
            .map(|s| s.is_some_and(|s| s > bounds.max_stretch))
            .collect();
        let share = bad.iter().filter(|&&b| b).count() as f64 / quality.faces.max(1) as f64;
        if share > bounds.max_stretched {
            let face = quality.stretch_worst_face as usize;
            out.push(Violation {
                measure: Measure::Stretch,
                value: share,
                bound: bounds.max_stretched,
                worst_vertex: self.faces[face][0],
                region: self.face_region(&bad, face),
            });
        }
        out
    }

    /// The offending vertices connected to `start` through faces, `start` included.
    fn vertex_region(&self, offending: &[bool], start: u32) -> Vec<u32> {
        let around = self.vertex_faces();
        let mut seen = vec![false; offending.len()];
        let mut stack = vec![start];
        seen[start as usize] = true;
        let mut region = Vec::new();
        while let Some(v) = stack.pop() {
            region.push(v);
            for &f in around.of(v) {
                for w in self.faces[f as usize] {
                    if offending[w as usize] && !seen[w as usize] {
                        seen[w as usize] = true;
                        stack.push(w);
                    }
                }
            }
        }
        region.sort_unstable();
        region
    }

    /// The vertices of the offending faces connected to face `start` (through shared
    /// vertices).
    fn face_region(&self, offending: &[bool], start: usize) -> Vec<u32> {
        self.face_patch(offending, start).1
    }

    /// The largest connected patch of offending faces: its lowest vertex and its vertices.
    fn largest_face_region(&self, offending: &[bool]) -> (u32, Vec<u32>) {
        let mut done = vec![false; offending.len()];
        let mut best: (usize, Vec<u32>) = (0, Vec::new());
        for f in 0..offending.len() {
            if !offending[f] || done[f] {
                continue;
            }
            let (faces, vertices) = self.face_patch(offending, f);
            for &g in &faces {
                done[g as usize] = true;
            }
            if faces.len() > best.0 {
                best = (faces.len(), vertices);
            }
        }
        (best.1.first().copied().unwrap_or(0), best.1)
    }

    /// The patch of offending faces connected to `start`: its faces and its vertices (sorted).
    fn face_patch(&self, offending: &[bool], start: usize) -> (Vec<u32>, Vec<u32>) {
        let around = self.vertex_faces();
        let mut seen = vec![false; offending.len()];
        let mut stack = vec![start as u32];
        seen[start] = true;
        let mut faces = Vec::new();
        let mut vertices = Vec::new();
        while let Some(f) = stack.pop() {
            faces.push(f);
            for v in self.faces[f as usize] {
                vertices.push(v);
                for &g in around.of(v) {
                    if offending[g as usize] && !seen[g as usize] {
                        seen[g as usize] = true;
                        stack.push(g);
                    }
                }
            }
        }
        vertices.sort_unstable();
        vertices.dedup();
        (faces, vertices)
    }

    fn vertex_faces(&self) -> VertexFaces {
        VertexFaces::new(self.distance.len(), self.faces)
    }
}

/// The faces around every vertex (compressed rows).
struct VertexFaces {
    offsets: Vec<usize>,
    faces: Vec<u32>,
}

impl VertexFaces {
    fn new(vertices: usize, faces: &[[u32; 3]]) -> Self {
        let mut offsets = vec![0usize; vertices + 1];
        for tri in faces {
            for &v in tri {
                offsets[v as usize + 1] += 1;
            }
        }
        for i in 0..vertices {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut list = vec![0u32; offsets[vertices]];
        for (f, tri) in faces.iter().enumerate() {
            for &v in tri {
                list[fill[v as usize]] = f as u32;
                fill[v as usize] += 1;
            }
        }
        Self {
            offsets,
            faces: list,
        }
    }

    fn of(&self, v: u32) -> &[u32] {
        &self.faces[self.offsets[v as usize]..self.offsets[v as usize + 1]]
    }
}

/// `max(σ1, 1/σ2)` of the map taking triangle `from` to triangle `to` in their planes (from the
/// edge Gram matrices, no SVD); infinite when `to` has collapsed.
pub(crate) fn stretch(from: [DVec3; 3], to: [DVec3; 3]) -> f64 {
    let gram = |[a, b, c]: [DVec3; 3]| {
        let (e1, e2) = (b - a, c - a);
        (e1.dot(e1), e1.dot(e2), e2.dot(e2))
    };
    let (s11, s12, s22) = gram(from);
    let (f11, f12, f22) = gram(to);
    let det_s = s11 * s22 - s12 * s12;
    let det_f = f11 * f22 - f12 * f12;
    // The squared singular values are the eigenvalues of S⁻¹F: trace and determinant.
    let trace = (s22 * f11 - 2.0 * s12 * f12 + s11 * f22) / det_s;
    let det = det_f / det_s;
    let disc = (0.25 * trace * trace - det).max(0.0).sqrt();
    let (l1, l2) = (0.5 * trace + disc, 0.5 * trace - disc);
    if l2 <= 1e-24 * l1.max(1.0) {
        return f64::INFINITY;
    }
    l1.sqrt().max(1.0 / l2.sqrt())
}

/// Distances of the target's vertices (those on a face) to the fitted surface (`fitted`
/// positions on the source's faces), relative to `diagonal`: `(max, mean)`, or `None` when the
/// fitted mesh has no face with an area.
pub(crate) fn coverage(
    source: &TriMesh,
    fitted: &[DVec3],
    target: &TargetSurface,
    diagonal: f64,
    threads: usize,
) -> Option<(f64, f64)> {
    let surface = TargetSurface::new(&source.with_positions(fitted.to_vec()).ok()?).ok()?;
    let mesh = target.mesh();
    let mut used = vec![false; mesh.vertex_count()];
    for tri in mesh.faces() {
        for &v in tri {
            used[v as usize] = true;
        }
    }
    let points: Vec<DVec3> = mesh
        .positions()
        .iter()
        .zip(&used)
        .filter(|(_, u)| **u)
        .map(|(p, _)| *p)
        .collect();
    let d = crate::parallel_map(points.len(), threads, |i| {
        surface.closest(points[i]).distance / diagonal
    });
    let max = d.iter().copied().fold(0.0, f64::max);
    let mean = d.iter().sum::<f64>() / d.len().max(1) as f64;
    Some((max, mean))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stretch_of_known_maps() {
        let tri = [DVec3::ZERO, DVec3::X, DVec3::Y];
        let map = |m: glam::DMat3| tri.map(|p| m * p + DVec3::splat(3.0));
        assert!((stretch(tri, tri) - 1.0).abs() < 1e-12);
        let r = glam::DMat3::from_rotation_z(1.0) * glam::DMat3::from_rotation_x(0.4);
        assert!((stretch(tri, map(r)) - 1.0).abs() < 1e-12);
        let s = glam::DMat3::from_diagonal(DVec3::new(3.0, 1.0, 1.0));
        assert!((stretch(tri, map(s)) - 3.0).abs() < 1e-12);
        let squash = glam::DMat3::from_diagonal(DVec3::new(1.0, 0.25, 1.0));
        assert!((stretch(tri, map(squash)) - 4.0).abs() < 1e-12);
        let flat = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0];
        assert_eq!(stretch(tri, flat), f64::INFINITY);
    }

    #[test]
    fn regions_are_the_connected_patch_of_the_worst_element() {
        let grid = psi_mesh::shapes::grid(4, 1); // vertices 0..=4 along the bottom, 5..=9 on top
        let faces = grid.faces();
        let far_left = [0usize, 1, 5];
        let far_right = [4usize, 9];
        let mut distance = vec![Some(0.0); grid.vertex_count()];
        for &v in far_left.iter().chain(&far_right) {
            distance[v] = Some(0.5);
        }
        distance[9] = Some(0.9);
        let measures = Measures {
            faces,
            distance,
            stretch: vec![Some(1.0); faces.len()],
            flipped: vec![false; faces.len()],
        };
        let quality = Quality {
            diagonal: 1.0,
            distance_max: 0.9,
            distance_mean: 0.2,
            distance_worst_vertex: 9,
            coverage_max: 0.0,
            coverage_mean: 0.0,
            landmarks: vec![LandmarkResidual {
                source: 2,
                residual: 0.0,
            }],
            flipped_faces: 0,
            faces: faces.len(),
            stretch_max: 1.0,
            stretch_worst_face: 0,
            matched: 1.0,
        };
        let v = measures.violations(&quality, &Bounds::default());
        assert_eq!(v.len(), 2);
        assert_eq!(v[0].measure, Measure::MaxDistance);
        assert_eq!(v[0].worst_vertex, 9);
        assert_eq!(v[0].region, vec![4, 9]);
        assert_eq!(v[1].measure, Measure::MeanDistance);
        assert!(
            v[0].to_string()
                .contains("worst at source vertex 9; region: vertices 4, 9")
        );
    }
}
