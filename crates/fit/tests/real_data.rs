//! Fits against ground truth from `../shared/data` (skipped with a message when absent): a pose
//! of a set whose poses share connectivity is remeshed by the test into a different
//! tessellation; the reference pose is fitted onto it and compared with the true pose.

mod common;

use std::path::PathBuf;

use psi_fit::{FitOptions, Landmark, TargetSurface, fit};
use psi_mesh::{DVec3, EdgeTopology, TriMesh};
use psi_morph::{FrameSpec, Interpolator, Model, MorphOptions};

use common::spread_vertices;

fn data() -> Option<PathBuf> {
    psi_testdata::dir()
}

fn load(rel: &str) -> Option<TriMesh> {
    let path = data()?.join(rel);
    Some(
        psi_io::read_mesh(&path)
            .unwrap_or_else(|e| panic!("{e}"))
            .mesh,
    )
}

/// The dual of a closed triangle mesh, fan-triangulated: one vertex per face (its centroid) and
/// one polygon per vertex, through the centroids of its faces in order around it. No vertex of
/// the input survives and every polygon has as many corners as its vertex had faces, so the
/// tessellation has nothing in common with the input's. Vertices on a boundary or a
/// non-manifold edge get no polygon (a hole).
fn dual(mesh: &TriMesh) -> TriMesh {
    let centroids: Vec<DVec3> = (0..mesh.face_count())
        .map(|f| mesh.corners(f).iter().sum::<DVec3>() / 3.0)
        .collect();
    // For each vertex, its faces as (face, next corner, corner after that), counter-clockwise.
    let mut around: Vec<Vec<(u32, u32, u32)>> = vec![Vec::new(); mesh.vertex_count()];
    for (f, &[a, b, c]) in mesh.faces().iter().enumerate() {
        let f = f as u32;
        around[a as usize].push((f, b, c));
        around[b as usize].push((f, c, a));
        around[c as usize].push((f, a, b));
    }
    let closed: Vec<bool> = {
        let mut ok = vec![true; mesh.vertex_count()];
        for e in EdgeTopology::new(mesh.faces()).edges() {
            if e.faces.len() != 2 {
                ok[e.vertices[0] as usize] = false;
                ok[e.vertices[1] as usize] = false;
            }
        }
        ok
    };
    let mut faces = Vec::new();
    for (v, ring) in around.iter().enumerate() {
        if !closed[v] || ring.len() < 3 {
            continue;
        }
        let mut polygon = vec![ring[0].0];
        let mut next = ring[0].2;
        while polygon.len() < ring.len() {
            let Some(&(f, _, c)) = ring.iter().find(|(_, b, _)| *b == next) else {
                break;
            };
            if f == polygon[0] {
                break;
            }
            polygon.push(f);
            next = c;
        }
        for k in 1..polygon.len() - 1 {
            faces.push([polygon[0], polygon[k], polygon[k + 1]]);
        }
    }
    TriMesh::try_new(centroids, faces).expect("a valid dual")
}

fn mean_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| p.distance(*q)).sum::<f64>() / a.len() as f64
}

fn max_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max)
}

/// The middle frame of the Poisson morph from `a` to `b`.
fn middle(a: &TriMesh, b: &TriMesh) -> Vec<DVec3> {
    let models = vec![
        Model {
            name: "a".into(),
            mesh: a.clone(),
        },
        Model {
            name: "b".into(),
            mesh: b.clone(),
        },
    ];
    let interp = Interpolator::new(models, &MorphOptions::default()).unwrap();
    interp.frame(&FrameSpec::pair(0, 1, 0.5)).unwrap().positions
}

/// The cat fitted onto a remeshed pose of itself, checked against the true pose.
struct Case {
    reference: TriMesh,
    truth: TriMesh,
    landmarks: Vec<Landmark>,
}

fn cat() -> Option<Case> {
    let reference = load("dt-cat-poses/cat-reference.obj")?;
    let truth = load("dt-cat-poses/cat-02.obj")?;
    // 20 vertices far apart: the paws, the tail, the ears, the nose, the back.
    let landmarks = spread_vertices(&reference, 20)
        .into_iter()
        .map(|s| Landmark {
            source: s,
            target: truth.positions()[s as usize],
        })
        .collect();
    Some(Case {
        reference,
        truth,
        landmarks,
    })
}

/// Fits the case's reference onto `surface` and checks the result against the truth: mean
/// error below `max_error` of the diagonal, no flipped face.
fn fit_against_truth(case: &Case, surface: &TargetSurface, max_error: f64) -> psi_fit::Fit {
    let result = fit(
        &case.reference,
        surface,
        &case.landmarks,
        &FitOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let diag = case.truth.bbox_diagonal();
    let error = mean_distance(&result.positions, case.truth.positions()) / diag;
    eprintln!(
        "mean error against the truth {error:.2e}, max {:.2e}; {}",
        max_distance(&result.positions, case.truth.positions()) / diag,
        result.quality
    );
    assert!(error < max_error, "mean error {error:e} of the diagonal");
    assert_eq!(result.quality.flipped_faces, 0, "{}", result.quality);
    result
}

#[test]
fn a_remeshed_pose_is_fitted_like_the_truth_and_morphs_like_it() {
    let Some(case) = cat() else { return };
    let remeshed = dual(&case.truth);
    assert_eq!(remeshed.vertex_count(), case.truth.face_count());
    // The truth itself lies this far from the remeshed surface (its facets cut corners):
    // mean 4.9e-4, max 6.9e-3 of the diagonal.
    let surface = TargetSurface::new(&remeshed).unwrap();
    let diag = case.truth.bbox_diagonal();
    let truth_mean = case
        .truth
        .positions()
        .iter()
        .map(|&p| surface.closest(p).distance)
        .sum::<f64>()
        / (case.truth.vertex_count() as f64 * diag);
    eprintln!("cat: the truth lies {truth_mean:.2e} from the remeshed surface on average");
    // Measured: mean error 1.4e-2 (the fit may slide along the surface where nothing pins it),
    // distance mean 1.3e-3, max 1.6e-2, no flipped face.
    let result = fit_against_truth(&case, &surface, 0.02);
    let q = &result.quality;
    assert!(q.distance_mean < 4.0 * truth_mean.max(5e-4), "{q}");
    assert!(q.distance_max < 0.025, "{q}");
    assert_eq!(q.flipped_faces, 0, "{q}");
    assert!(q.landmark_max() < 1e-4, "{q}");
    // The fitted mesh morphs like the truth: the middle frame towards it against the middle
    // frame towards the truth (measured: mean 8.9e-3, max 2.8e-2 of the diagonal).
    let fitted = case.reference.with_positions(result.positions).unwrap();
    let (m_fit, m_true) = (
        middle(&case.reference, &fitted),
        middle(&case.reference, &case.truth),
    );
    let morph_error = mean_distance(&m_fit, &m_true) / diag;
    eprintln!(
        "cat: middle frame mean {morph_error:.2e}, max {:.2e}",
        max_distance(&m_fit, &m_true) / diag
    );
    assert!(morph_error < 0.015, "middle frame off by {morph_error:e}");
}

#[test]
fn holes_components_non_manifold_edges_scale_and_position_change_little() {
    let Some(case) = cat() else { return };
    let remeshed = dual(&case.truth);
    // Holes: every 40th face gone. Another component: a small ball beside the cat. A
    // non-manifold edge: a fin on the first edge. Then all of it scaled by 37 and moved; the
    // landmarks move with it.
    let (scale, shift) = (37.0, DVec3::new(-500.0, 20.0, 1e3));
    let mut positions: Vec<DVec3> = remeshed.positions().to_vec();
    let mut faces: Vec<[u32; 3]> = remeshed
        .faces()
        .iter()
        .enumerate()
        .filter(|(f, _)| f % 40 != 17)
        .map(|(_, t)| *t)
        .collect();
    let ball = psi_mesh::shapes::icosphere(2);
    let offset = positions.len() as u32;
    let (lo, hi) = case.truth.bounds().unwrap();
    positions.extend(
        ball.positions()
            .iter()
            .map(|&p| p * 0.03 + DVec3::new(hi.x + 0.1, lo.y, lo.z)),
    );
    faces.extend(ball.faces().iter().map(|t| t.map(|v| v + offset)));
    let [a, b, _] = faces[0];
    positions.push(positions[a as usize] + DVec3::new(0.0, 0.01, 0.0));
    faces.push([a, b, positions.len() as u32 - 1]);
    let positions: Vec<DVec3> = positions.iter().map(|&p| p * scale + shift).collect();
    let target = TriMesh::try_new(positions, faces).unwrap();
    let report = psi_mesh::ValidationReport::new(&target);
    assert!(
        report.components >= 2 && report.boundary_loops > 10,
        "{report}"
    );
    assert_eq!(report.non_manifold_edges.len(), 1);
    let moved = Case {
        reference: case.reference.clone(),
        truth: case
            .truth
            .with_positions(
                case.truth
                    .positions()
                    .iter()
                    .map(|&p| p * scale + shift)
                    .collect(),
            )
            .unwrap(),
        landmarks: case
            .landmarks
            .iter()
            .map(|l| Landmark {
                source: l.source,
                target: l.target * scale + shift,
            })
            .collect(),
    };
    fit_against_truth(&moved, &TargetSurface::new(&target).unwrap(), 0.02);
}

#[test]
fn the_fit_is_the_same_bits_for_any_thread_count() {
    let Some(case) = cat() else { return };
    let surface = TargetSurface::new(&dual(&case.truth)).unwrap();
    let run = |threads| {
        let options = FitOptions {
            threads,
            ..FitOptions::default()
        };
        fit(&case.reference, &surface, &case.landmarks, &options)
            .unwrap_or_else(|e| panic!("{e}"))
            .positions
    };
    assert!(run(1) == run(2), "one and two threads differ");
}
