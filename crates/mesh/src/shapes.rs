//! Procedural meshes for tests, examples and benchmarks.
//!
//! All shapes are closed or have simple boundaries, are consistently oriented with outward
//! normals (counter-clockwise seen from outside), and are deterministic: the same arguments give
//! the same vertex order and faces, so two calls make corresponding models.

use std::collections::HashMap;
use std::f64::consts::TAU;

use crate::{DVec3, TriMesh};

fn build(positions: Vec<DVec3>, faces: Vec<[u32; 3]>) -> TriMesh {
    TriMesh::try_new(positions, faces).expect("procedural meshes are valid by construction")
}

/// A unit icosphere: an icosahedron whose faces are split `subdivisions` times into four, with
/// every vertex projected onto the unit sphere. `10 · 4^s + 2` vertices.
pub fn icosphere(subdivisions: u32) -> TriMesh {
    let g = (1.0 + 5f64.sqrt()) / 2.0;
    let raw = [
        [-1.0, g, 0.0],
        [1.0, g, 0.0],
        [-1.0, -g, 0.0],
        [1.0, -g, 0.0],
        [0.0, -1.0, g],
        [0.0, 1.0, g],
        [0.0, -1.0, -g],
        [0.0, 1.0, -g],
        [g, 0.0, -1.0],
        [g, 0.0, 1.0],
        [-g, 0.0, -1.0],
        [-g, 0.0, 1.0],
    ];
    let positions = raw.iter().map(|p| DVec3::from(*p).normalize()).collect();
    let faces = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    let mut mesh = build(positions, faces);
    for _ in 0..subdivisions {
        mesh = subdivide(&mesh);
        let projected = mesh.positions().iter().map(|p| p.normalize()).collect();
        mesh = mesh
            .with_positions(projected)
            .expect("unit vectors are finite");
    }
    mesh
}

/// A round bar along +x from `x = 0` to `x = length` with the given `radius`: `around` vertices
/// per ring, `along` segments between `along + 1` rings. With `capped`, each end is closed by a
/// fan around a centre vertex (the two centres are the last two vertices), making the bar a closed
/// surface with a volume.
///
/// # Panics
/// If `around < 3` or `along < 1`.
pub fn bar(around: u32, along: u32, radius: f64, length: f64, capped: bool) -> TriMesh {
    assert!(
        around >= 3 && along >= 1,
        "a bar needs 3 vertices around and 1 segment along"
    );
    let mut positions = Vec::with_capacity(((along + 1) * around + 2) as usize);
    for i in 0..=along {
        let x = length * f64::from(i) / f64::from(along);
        for j in 0..around {
            let a = TAU * f64::from(j) / f64::from(around);
            positions.push(DVec3::new(x, radius * a.cos(), radius * a.sin()));
        }
    }
    let ring = |i: u32, j: u32| i * around + j % around;
    let mut faces = Vec::with_capacity((2 * along * around + 2 * around) as usize);
    for i in 0..along {
        for j in 0..around {
            let (a, b, c, d) = (
                ring(i, j),
                ring(i, j + 1),
                ring(i + 1, j + 1),
                ring(i + 1, j),
            );
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
    }
    if capped {
        let start = positions.len() as u32;
        positions.push(DVec3::ZERO);
        positions.push(DVec3::new(length, 0.0, 0.0));
        for j in 0..around {
            faces.push([start, ring(0, j + 1), ring(0, j)]);
            faces.push([start + 1, ring(along, j), ring(along, j + 1)]);
        }
    }
    build(positions, faces)
}

/// A torus around the z axis: tube centre at distance `major` from the axis, tube radius
/// `minor`, `nu` segments around the axis and `nv` around the tube.
///
/// # Panics
/// If `nu < 3` or `nv < 3`.
pub fn torus(major: f64, minor: f64, nu: u32, nv: u32) -> TriMesh {
    assert!(
        nu >= 3 && nv >= 3,
        "a torus needs at least 3 segments each way"
    );
    let mut positions = Vec::with_capacity((nu * nv) as usize);
    for i in 0..nu {
        let u = TAU * f64::from(i) / f64::from(nu);
        for j in 0..nv {
            let v = TAU * f64::from(j) / f64::from(nv);
            let r = major + minor * v.cos();
            positions.push(DVec3::new(r * u.cos(), r * u.sin(), minor * v.sin()));
        }
    }
    let at = |i: u32, j: u32| (i % nu) * nv + j % nv;
    let mut faces = Vec::with_capacity((2 * nu * nv) as usize);
    for i in 0..nu {
        for j in 0..nv {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
    }
    build(positions, faces)
}

/// A flat `nx × ny` grid of squares (each split into two triangles) on `[0, 1]²` in the z = 0
/// plane, normals along +z.
///
/// # Panics
/// If `nx` or `ny` is 0.
pub fn grid(nx: u32, ny: u32) -> TriMesh {
    assert!(
        nx >= 1 && ny >= 1,
        "a grid needs at least one cell each way"
    );
    let mut positions = Vec::with_capacity(((nx + 1) * (ny + 1)) as usize);
    for j in 0..=ny {
        for i in 0..=nx {
            positions.push(DVec3::new(
                f64::from(i) / f64::from(nx),
                f64::from(j) / f64::from(ny),
                0.0,
            ));
        }
    }
    let at = |i: u32, j: u32| j * (nx + 1) + i;
    let mut faces = Vec::with_capacity((2 * nx * ny) as usize);
    for j in 0..ny {
        for i in 0..nx {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            faces.push([a, b, c]);
            faces.push([a, c, d]);
        }
    }
    build(positions, faces)
}

/// Splits every face into four at its edge midpoints (no smoothing).
///
/// The new vertices follow the old ones, numbered by first appearance of their edge when the
/// faces are walked in order; the numbering depends on the faces only, so subdividing
/// corresponding models gives corresponding models.
pub(crate) fn subdivide(mesh: &TriMesh) -> TriMesh {
    let mut positions = mesh.positions().to_vec();
    let mut midpoint: HashMap<[u32; 2], u32> = HashMap::with_capacity(mesh.face_count() * 3 / 2);
    let mut faces = Vec::with_capacity(mesh.face_count() * 4);
    for &[a, b, c] in mesh.faces() {
        let mut mid = |u: u32, v: u32| {
            *midpoint.entry([u.min(v), u.max(v)]).or_insert_with(|| {
                let p = mesh.positions();
                positions.push(0.5 * (p[u as usize] + p[v as usize]));
                (positions.len() - 1) as u32
            })
        };
        let (ab, bc, ca) = (mid(a, b), mid(b, c), mid(c, a));
        faces.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
    }
    build(positions, faces)
}

/// Rotation of `p` about the x axis by `angle` radians (right-handed).
pub fn rotate_x(p: DVec3, angle: f64) -> DVec3 {
    let (s, c) = angle.sin_cos();
    DVec3::new(p.x, c * p.y - s * p.z, s * p.y + c * p.z)
}

/// The bar of [`bar`] (axis +x, from 0 to `length`) bent in the x-y plane so that its far end
/// turns by `angle` radians, the bend spread evenly along its length (a circular arc of the
/// axis). Cross sections stay rigid, so the bent bar keeps the volume of the straight one.
pub fn bend_bar(mesh: &TriMesh, length: f64, angle: f64) -> TriMesh {
    if angle.abs() < 1e-12 {
        return mesh.clone();
    }
    let r = length / angle;
    let positions = mesh
        .positions()
        .iter()
        .map(|p| {
            let phi = p.x / length * angle;
            let rr = r - p.y;
            DVec3::new(rr * phi.sin(), r - rr * phi.cos(), p.z)
        })
        .collect();
    mesh.with_positions(positions)
        .expect("bending keeps coordinates finite")
}

/// The bar of [`bar`] twisted about its axis, the twist growing linearly from 0 at `x = 0` to
/// `angle` radians at `x = length`.
pub fn twist_bar(mesh: &TriMesh, length: f64, angle: f64) -> TriMesh {
    let positions = mesh
        .positions()
        .iter()
        .map(|&p| rotate_x(p, angle * p.x / length))
        .collect();
    mesh.with_positions(positions)
        .expect("twisting keeps coordinates finite")
}

/// The benchmark pair of psi: a torus of about `vertices` vertices (`2s × s/2` segments for
/// `s ≈ √vertices`) and the same torus twisted about the x axis (by up to ±2.6 rad across it),
/// a non-rigid deformation with large rotations.
pub fn twisted_torus(vertices: usize) -> (TriMesh, TriMesh) {
    let side = (vertices as f64).sqrt().round().max(6.0) as u32;
    let a = torus(2.0, 0.6, side * 2, side / 2);
    let b = twist_bar(&a, 2.0, 2.0);
    (a, b)
}

/// Signed enclosed volume (divergence theorem), for the tests of the shapes.
#[cfg(test)]
fn enclosed_volume(mesh: &TriMesh) -> f64 {
    (0..mesh.face_count())
        .map(|f| {
            let [a, b, c] = mesh.corners(f);
            a.dot(b.cross(c)) / 6.0
        })
        .sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Components, EdgeTopology};
    use std::f64::consts::PI;

    #[test]
    fn icosphere_counts_and_volume() {
        let m = icosphere(3);
        assert_eq!(m.vertex_count(), 10 * 64 + 2);
        assert_eq!(m.face_count(), 20 * 64);
        let v = enclosed_volume(&m);
        assert!(v > 0.0 && (v - 4.0 / 3.0 * PI).abs() < 0.05, "{v}");
    }

    #[test]
    fn capped_bar_is_closed_and_outward() {
        let m = bar(16, 10, 0.5, 4.0, true);
        let t = EdgeTopology::new(m.faces());
        assert_eq!(t.boundary_edges().count(), 0);
        assert_eq!(t.non_manifold_edges().count(), 0);
        let exact = PI * 0.25 * 4.0;
        let v = enclosed_volume(&m);
        assert!(v > 0.0 && (v - exact).abs() / exact < 0.05, "{v}");
        let bent = bend_bar(&m, 4.0, 150f64.to_radians());
        let vb = enclosed_volume(&bent);
        assert!((vb - v).abs() / v < 0.02, "{vb} vs {v}");
    }

    #[test]
    fn torus_is_one_closed_component() {
        let m = torus(2.0, 0.5, 24, 12);
        assert_eq!(Components::new(m.vertex_count(), m.faces()).count(), 1);
        assert_eq!(EdgeTopology::new(m.faces()).boundary_edges().count(), 0);
        assert!(enclosed_volume(&m) > 0.0);
    }

    #[test]
    fn subdivision_is_deterministic_and_quadruples() {
        let g = grid(3, 2);
        let s = subdivide(&g);
        assert_eq!(s.face_count(), 4 * g.face_count());
        assert_eq!(s, subdivide(&g));
        assert_eq!(s.vertex_count(), 7 * 5);
    }
}
