//! Fits against ground truth from `../shared/data` (skipped with a message when absent): a pose
//! of a set whose poses share connectivity is remeshed by the test into a different
//! tessellation; the reference pose is fitted onto it and compared with the true pose.

use std::path::PathBuf;

use psi_fit::{FitOptions, Landmark, TargetSurface, fit};
use psi_mesh::{DVec3, EdgeTopology, TriMesh};
use psi_morph::{FrameSpec, Interpolator, Model, MorphOptions};

fn data() -> Option<PathBuf> {
    let dir = std::env::var_os("PSI_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    if dir.is_dir() {
        Some(dir)
    } else {
        eprintln!("skipped: no shared data at {} (set PSI_DATA)", dir.display());
        None
    }
}

fn load(rel: &str) -> Option<TriMesh> {
    let path = data()?.join(rel);
    Some(psi_io::read_mesh(&path).unwrap_or_else(|e| panic!("{e}")).mesh)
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

/// `count` source vertices far apart (farthest-point sampling from vertex 0): the extremities.
fn spread_vertices(mesh: &TriMesh, count: usize) -> Vec<u32> {
    let p = mesh.positions();
    let mut chosen = vec![0u32];
    let mut nearest: Vec<f64> = p.iter().map(|q| q.distance(p[0])).collect();
    while chosen.len() < count {
        let (far, _) = nearest
            .iter()
            .enumerate()
            .fold((0, -1.0), |best, (i, &d)| if d > best.1 { (i, d) } else { best });
        chosen.push(far as u32);
        for (d, q) in nearest.iter_mut().zip(p) {
            *d = d.min(q.distance(p[far]));
        }
    }
    chosen
}

fn mean_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| p.distance(*q)).sum::<f64>() / a.len() as f64
}

fn max_distance(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter().zip(b).map(|(p, q)| p.distance(*q)).fold(0.0, f64::max)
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

#[test]
fn a_remeshed_pose_is_fitted_like_the_truth_and_morphs_like_it() {
    let (Some(reference), Some(truth)) = (
        load("dt-cat-poses/cat-reference.obj"),
        load("dt-cat-poses/cat-02.obj"),
    ) else {
        return;
    };
    let remeshed = dual(&truth);
    assert_eq!(remeshed.vertex_count(), truth.face_count());
    let target = TargetSurface::new(&remeshed).unwrap();
    {
        let d: Vec<f64> = truth.positions().iter().map(|&p| target.closest(p).distance / truth.bbox_diagonal()).collect();
        eprintln!("TRUTH to remeshed: mean {:.2e} max {:.2e}", d.iter().sum::<f64>() / d.len() as f64, d.iter().cloned().fold(0.0, f64::max));
    }
    let nl: usize = std::env::var("NL").ok().and_then(|s| s.parse().ok()).unwrap_or(12);
    let landmarks: Vec<Landmark> = spread_vertices(&reference, nl)
        .into_iter()
        .map(|s| Landmark {
            source: s,
            target: truth.positions()[s as usize],
        })
        .collect();
    let mut options = FitOptions::default();
    if let Ok(w) = std::env::var("WC") { options.closest_weights = w.split(',').map(|x| x.parse().unwrap()).collect(); }
    if let Ok(w) = std::env::var("WI") { options.identity = w.parse().unwrap(); }
    if let Ok(w) = std::env::var("MD") { options.max_distance = w.parse().unwrap(); }
    let result = match fit(&reference, &target, &landmarks, &options) {
        Ok(r) => r,
        Err(psi_fit::FitError::OutOfBounds(r)) => {
            let d = truth.bbox_diagonal();
            eprintln!("DIAG {} err {:.2e} rounds {:?}", r.fit.quality, mean_distance(&r.fit.positions, truth.positions()) / d, r.fit.rounds);
            eprintln!("{r}");
            if let Ok(dir) = std::env::var("FIT_DUMP") {
                psi_io::write_ply(format!("{dir}/fit.ply"), &r.fit.positions, reference.faces(), &Default::default(), Default::default()).unwrap();
                psi_io::write_ply(format!("{dir}/target.ply"), remeshed.positions(), remeshed.faces(), &Default::default(), Default::default()).unwrap();
            }
            panic!();
        }
        Err(e) => panic!("{e}"),
    };
    let q = &result.quality;
    let diag = truth.bbox_diagonal();
    let error = mean_distance(&result.positions, truth.positions()) / diag;
    eprintln!(
        "cat: mean error against the truth {error:.2e}, max {:.2e}; {q}; rounds {:?}",
        max_distance(&result.positions, truth.positions()) / diag,
        result.rounds
    );
    assert!(error < 0.01, "mean error {error:e} of the diagonal");
    assert!(q.distance_mean < 0.002, "{q}");
    assert!(q.distance_max < 0.02, "{q}");
    assert_eq!(q.flipped_faces, 0, "{q}");
    // The fitted mesh morphs like the truth: its middle frame against the true middle frame.
    if let Ok(dir) = std::env::var("FIT_DUMP") {
        psi_io::write_ply(format!("{dir}/fit.ply"), &result.positions, reference.faces(), &Default::default(), Default::default()).unwrap();
    }
    let fitted = reference.with_positions(result.positions).unwrap();
    let (m_fit, m_true) = (middle(&reference, &fitted), middle(&reference, &truth));
    let morph_error = mean_distance(&m_fit, &m_true) / diag;
    eprintln!(
        "cat: middle frame mean {morph_error:.2e}, max {:.2e}",
        max_distance(&m_fit, &m_true) / diag
    );
    assert!(morph_error < 0.01, "middle frame off by {morph_error:e}");
}
