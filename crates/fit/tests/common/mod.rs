//! Helpers shared by the tests and the benchmark of psi-fit.

use psi_mesh::TriMesh;

/// `count` vertices far apart, by farthest-point sampling from vertex 0: on an animal, the
/// extremities first (paws, tail, ears, nose).
pub fn spread_vertices(mesh: &TriMesh, count: usize) -> Vec<u32> {
    let p = mesh.positions();
    let mut chosen = vec![0u32];
    let mut nearest: Vec<f64> = p.iter().map(|q| q.distance(p[0])).collect();
    while chosen.len() < count.min(p.len()) {
        let far = (0..p.len())
            .max_by(|&a, &b| nearest[a].total_cmp(&nearest[b]))
            .unwrap_or(0);
        chosen.push(far as u32);
        for (d, q) in nearest.iter_mut().zip(p) {
            *d = d.min(q.distance(p[far]));
        }
    }
    chosen
}
