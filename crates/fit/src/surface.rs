//! The target surface: closest points on its triangles, through a bounding-volume hierarchy.

use parry3d_f64::bounding_volume::Aabb;
use parry3d_f64::math::Vector;
use parry3d_f64::partitioning::{Bvh, BvhBuildStrategy, BvhLeafCost, BvhNode};
use parry3d_f64::query::PointQueryWithLocation;
use parry3d_f64::shape::{Triangle, TrianglePointLocation};
use psi_mesh::{DVec3, EdgeTopology, TriMesh};

/// A point of the target surface found by a query.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SurfacePoint {
    /// The point.
    pub point: DVec3,
    /// The target face it lies on.
    pub face: u32,
    /// Its distance from the query point.
    pub distance: f64,
    /// Whether it lies on a boundary edge or boundary vertex of the target (the rim of a hole).
    pub on_boundary: bool,
}

impl BvhLeafCost for SurfacePoint {
    fn cost(&self) -> f64 {
        self.distance
    }
}

/// A triangle mesh prepared for closest-point queries.
///
/// The hierarchy is parry's [`Bvh`] over the bounding boxes of the non-degenerate faces, searched
/// best-first ([`Bvh::find_best`]); the exact distance to a triangle is parry's point projection.
/// Degenerate faces (see [`TriMesh::degenerate_faces`]) are left out: they have no normal to be
/// compatible with. Any mesh psi reads can be a target: holes, several components, non-manifold
/// edges and unreferenced vertices change nothing here.
#[derive(Debug)]
pub struct TargetSurface {
    mesh: TriMesh,
    /// Unit normal of every face (zero for a degenerate one).
    normals: Vec<DVec3>,
    /// Per face: bit `k` (0..3) when edge `k` in parry's numbering (AB, BC, AC) is a boundary
    /// edge, bit `3 + k` when corner `k` is on a boundary edge.
    boundary: Vec<u8>,
    bvh: Bvh,
    diagonal: f64,
    usable_faces: usize,
}

/// Why a mesh cannot be a target.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("the target has no face with an area (it has {faces} faces, all degenerate or none)")]
pub struct NoSurface {
    /// The target's face count.
    pub faces: usize,
}

fn to_parry(p: DVec3) -> Vector {
    Vector::new(p.x, p.y, p.z)
}

fn from_parry(p: Vector) -> DVec3 {
    DVec3::new(p.x, p.y, p.z)
}

impl TargetSurface {
    /// Builds the hierarchy over `mesh`'s faces.
    pub fn new(mesh: &TriMesh) -> Result<Self, NoSurface> {
        let degenerate = mesh.degenerate_faces();
        let mut is_degenerate = vec![false; mesh.face_count()];
        for &f in &degenerate {
            is_degenerate[f as usize] = true;
        }
        let normals: Vec<DVec3> = (0..mesh.face_count())
            .map(|f| {
                if is_degenerate[f] {
                    DVec3::ZERO
                } else {
                    mesh.face_cross(f).normalize_or_zero()
                }
            })
            .collect();
        let usable_faces = mesh.face_count() - degenerate.len();
        if usable_faces == 0 {
            return Err(NoSurface {
                faces: mesh.face_count(),
            });
        }
        let topology = EdgeTopology::new(mesh.faces());
        let mut on_boundary_vertex = vec![false; mesh.vertex_count()];
        let mut boundary_edges = std::collections::HashSet::new();
        for e in topology.boundary_edges() {
            boundary_edges.insert(e.vertices);
            for v in e.vertices {
                on_boundary_vertex[v as usize] = true;
            }
        }
        let boundary = mesh
            .faces()
            .iter()
            .map(|&[a, b, c]| {
                let edge = |x: u32, y: u32| boundary_edges.contains(&[x.min(y), x.max(y)]);
                let mut bits = 0u8;
                for (k, (x, y)) in [(a, b), (b, c), (a, c)].into_iter().enumerate() {
                    if edge(x, y) {
                        bits |= 1 << k;
                    }
                }
                for (k, v) in [a, b, c].into_iter().enumerate() {
                    if on_boundary_vertex[v as usize] {
                        bits |= 1 << (3 + k);
                    }
                }
                bits
            })
            .collect();
        let leaves = (0..mesh.face_count())
            .filter(|&f| !is_degenerate[f])
            .map(|f| {
                let [a, b, c] = mesh.corners(f);
                (
                    f,
                    Aabb::new(to_parry(a.min(b).min(c)), to_parry(a.max(b).max(c))),
                )
            });
        let bvh = Bvh::from_iter(BvhBuildStrategy::Binned, leaves);
        Ok(Self {
            diagonal: mesh.bbox_diagonal(),
            mesh: mesh.clone(),
            normals,
            boundary,
            bvh,
            usable_faces,
        })
    }

    /// The target mesh.
    pub fn mesh(&self) -> &TriMesh {
        &self.mesh
    }

    /// The bounding-box diagonal of the target.
    pub fn diagonal(&self) -> f64 {
        self.diagonal
    }

    /// Faces in the hierarchy (the non-degenerate ones).
    pub fn usable_faces(&self) -> usize {
        self.usable_faces
    }

    /// The unit normal of face `f` (zero for a degenerate face).
    ///
    /// # Panics
    /// If `f` is not a face index.
    pub fn face_normal(&self, f: usize) -> DVec3 {
        self.normals[f]
    }

    /// The closest point of the surface to `p`.
    pub fn closest(&self, p: DVec3) -> SurfacePoint {
        self.search(p, f64::MAX, |_| true)
            .expect("a target surface has at least one face")
    }

    /// The closest *compatible* point to `p` for a vertex with unit normal `normal`: the nearest
    /// point, within `max_distance`, on a face whose normal is within 90° of `normal`; `None`
    /// when there is none, or when that point lies on the boundary of the target (a vertex that
    /// hangs over a hole gets no correspondence instead of one on the hole's rim).
    pub fn closest_compatible(
        &self,
        p: DVec3,
        normal: DVec3,
        max_distance: f64,
    ) -> Option<SurfacePoint> {
        self.search(p, max_distance, |f| {
            self.normals[f as usize].dot(normal) > 0.0
        })
        .filter(|hit| !hit.on_boundary)
    }

    /// Best-first search for the nearest point on a face that `accept`s, closer than `max`.
    fn search(&self, p: DVec3, max: f64, accept: impl Fn(u32) -> bool) -> Option<SurfacePoint> {
        let query = to_parry(p);
        let box_distance = |node: &BvhNode, _best: f64| {
            let (lo, hi) = (from_parry(node.mins()), from_parry(node.maxs()));
            (lo - p).max(p - hi).max(DVec3::ZERO).length()
        };
        let leaf = |f: u32, _best: f64| {
            if !accept(f) {
                return None;
            }
            let [a, b, c] = self.mesh.corners(f as usize);
            let triangle = Triangle::new(to_parry(a), to_parry(b), to_parry(c));
            let (projection, location) =
                triangle.project_local_point_and_get_location(query, false);
            let point = from_parry(projection.point);
            let bits = self.boundary[f as usize];
            let on_boundary = match location {
                TrianglePointLocation::OnVertex(k) => bits & (1 << (3 + k)) != 0,
                TrianglePointLocation::OnEdge(k, _) => bits & (1 << k) != 0,
                TrianglePointLocation::OnFace(..) | TrianglePointLocation::OnSolid => false,
            };
            Some(SurfacePoint {
                point,
                face: f,
                distance: (point - p).length(),
                on_boundary,
            })
        };
        self.bvh
            .find_best(max, box_distance, leaf)
            .map(|(_, hit)| hit)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use psi_mesh::shapes;

    /// The nearest point by trying every face, with the same acceptance rule.
    fn brute_force(
        surface: &TargetSurface,
        p: DVec3,
        accept: impl Fn(usize) -> bool,
    ) -> Option<f64> {
        let mesh = surface.mesh();
        (0..mesh.face_count())
            .filter(|&f| surface.face_normal(f) != DVec3::ZERO && accept(f))
            .map(|f| {
                let [a, b, c] = mesh.corners(f);
                closest_on_triangle(p, a, b, c).distance(p)
            })
            .min_by(f64::total_cmp)
    }

    /// Ericson, Real-Time Collision Detection, §5.1.5: written out independently of parry.
    fn closest_on_triangle(p: DVec3, a: DVec3, b: DVec3, c: DVec3) -> DVec3 {
        let (ab, ac, ap) = (b - a, c - a, p - a);
        let (d1, d2) = (ab.dot(ap), ac.dot(ap));
        if d1 <= 0.0 && d2 <= 0.0 {
            return a;
        }
        let bp = p - b;
        let (d3, d4) = (ab.dot(bp), ac.dot(bp));
        if d3 >= 0.0 && d4 <= d3 {
            return b;
        }
        let vc = d1 * d4 - d3 * d2;
        if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
            return a + ab * (d1 / (d1 - d3));
        }
        let cp = p - c;
        let (d5, d6) = (ab.dot(cp), ac.dot(cp));
        if d6 >= 0.0 && d5 <= d6 {
            return c;
        }
        let vb = d5 * d2 - d1 * d6;
        if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
            return a + ac * (d2 / (d2 - d6));
        }
        let va = d3 * d6 - d5 * d4;
        if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
            return b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)));
        }
        let denom = 1.0 / (va + vb + vc);
        a + ab * (vb * denom) + ac * (vc * denom)
    }

    /// Deterministic points around and inside the unit box.
    fn probes(n: usize) -> Vec<DVec3> {
        let mut state = 0x2545_f491_4f6c_dd1du64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..n)
            .map(|_| DVec3::new(next(), next(), next()) * 3.0 - DVec3::splat(1.5))
            .collect()
    }

    #[test]
    fn closest_points_match_brute_force() {
        let mesh = shapes::torus(1.0, 0.35, 24, 12);
        let surface = TargetSurface::new(&mesh).unwrap();
        for p in probes(400) {
            let hit = surface.closest(p);
            let expected = brute_force(&surface, p, |_| true).unwrap();
            assert!(
                (hit.distance - expected).abs() < 1e-12,
                "{p}: {} against {expected}",
                hit.distance
            );
            assert!((hit.point.distance(p) - hit.distance).abs() < 1e-12);
        }
    }

    #[test]
    fn compatible_points_match_brute_force() {
        let mesh = shapes::torus(1.0, 0.35, 24, 12);
        let surface = TargetSurface::new(&mesh).unwrap();
        let directions = [DVec3::X, DVec3::new(0.3, -1.0, 0.2).normalize(), DVec3::Z];
        for (i, p) in probes(300).into_iter().enumerate() {
            let n = directions[i % 3];
            let max = 0.8;
            let hit = surface.closest_compatible(p, n, max);
            let expected = brute_force(&surface, p, |f| surface.face_normal(f).dot(n) > 0.0)
                .filter(|&d| d < max);
            match (hit, expected) {
                (Some(h), Some(d)) => {
                    assert!((h.distance - d).abs() < 1e-12, "{p}");
                    assert!(surface.face_normal(h.face as usize).dot(n) > 0.0);
                }
                (None, None) => {}
                (h, d) => panic!("{p}: {h:?} against {d:?}"),
            }
        }
    }

    #[test]
    fn points_over_a_hole_get_no_correspondence() {
        // A flat grid in z = 0 with normals +z; a point beside the grid projects onto its rim.
        let grid = shapes::grid(6, 6);
        let surface = TargetSurface::new(&grid).unwrap();
        let inside = surface.closest_compatible(DVec3::new(0.4, 0.5, 0.1), DVec3::Z, 1.0);
        assert!(inside.is_some_and(|h| !h.on_boundary && (h.distance - 0.1).abs() < 1e-12));
        let outside = DVec3::new(1.3, 0.5, 0.1);
        assert!(surface.closest(outside).on_boundary);
        assert_eq!(surface.closest_compatible(outside, DVec3::Z, 1.0), None);
        // The wrong side: normals more than 90° apart.
        assert_eq!(
            surface.closest_compatible(DVec3::new(0.4, 0.5, 0.1), -DVec3::Z, 1.0),
            None
        );
        // Too far.
        assert_eq!(
            surface.closest_compatible(DVec3::new(0.4, 0.5, 0.1), DVec3::Z, 0.05),
            None
        );
    }

    #[test]
    fn a_target_without_area_is_refused() {
        let flat =
            TriMesh::try_new(vec![DVec3::ZERO, DVec3::X, DVec3::X * 2.0], vec![[0, 1, 2]]).unwrap();
        assert_eq!(
            TargetSurface::new(&flat).unwrap_err(),
            NoSurface { faces: 1 }
        );
    }
}
