//! The Poisson solver reproduces embeddings whose Jacobians it is given.

use glam::{DMat3, DVec3};
use psi_mesh::{TriMesh, shapes};
use psi_ops::{FRAMES_PER_PANEL, FaceGeometry, Lanes, PoissonSolver, SolveError, SolverKind};

/// Solves for the embedding `target` from its own Jacobians on `domain`, with the fixed vertices
/// at their target values.
fn reconstruct(
    domain: &TriMesh,
    target: &[DVec3],
    kind: SolverKind,
    anchors: &[u32],
) -> Vec<DVec3> {
    let g = FaceGeometry::new(domain);
    let solver = PoissonSolver::new(domain, &g, anchors, kind).unwrap();
    let fields: Vec<DMat3> = g.jacobians(domain.faces(), target);
    let b = vec![g.divergence(domain.faces(), &fields, domain.vertex_count())];
    // Start every value at zero except the fixed ones.
    let mut x = vec![vec![DVec3::ZERO; domain.vertex_count()]];
    for &v in solver.pins().iter().chain(anchors) {
        x[0][v as usize] = target[v as usize];
    }
    solver.solve(&b, &mut x).unwrap();
    x.remove(0)
}

/// The frames' values side by side, frame `f` in lane `f` (the other lanes zero).
fn side_by_side(frames: &[Vec<DVec3>]) -> Vec<Lanes> {
    (0..frames[0].len())
        .map(|i| {
            let mut l = [[0.0; FRAMES_PER_PANEL]; 3];
            for (f, frame) in frames.iter().enumerate() {
                for c in 0..3 {
                    l[c][f] = frame[i][c];
                }
            }
            l
        })
        .collect()
}

fn max_error(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max)
}

fn warped(domain: &TriMesh) -> Vec<DVec3> {
    domain
        .positions()
        .iter()
        .map(|p| {
            DVec3::new(
                p.x + 0.3 * p.y * p.y,
                p.y * 1.2,
                p.z + 0.2 * (2.0 * p.x).sin(),
            )
        })
        .collect()
}

#[test]
fn cholesky_reproduces_an_embedding_from_its_jacobians() {
    let domain = shapes::bar(12, 20, 0.4, 3.0, true);
    let target = warped(&domain);
    let x = reconstruct(&domain, &target, SolverKind::Cholesky, &[]);
    let diag = domain.bbox_diagonal();
    assert!(
        max_error(&x, &target) < 1e-10 * diag,
        "{}",
        max_error(&x, &target)
    );
}

#[test]
fn conjugate_gradient_reaches_its_tolerance() {
    let domain = shapes::icosphere(3);
    let target = warped(&domain);
    let tolerance = 1e-9;
    let x = reconstruct(
        &domain,
        &target,
        SolverKind::ConjugateGradient {
            tolerance,
            max_iterations: 10_000,
        },
        &[],
    );
    // The scaled residual bounds the error only up to the conditioning; 1e-5 of the diagonal is
    // far looser than what CG at 1e-9 reaches here.
    assert!(max_error(&x, &target) < 1e-5 * domain.bbox_diagonal());
}

/// A conjugate-gradient solver on an icosphere and the right-hand side of its warped embedding
/// ([`warped`]).
fn warped_sphere_cg(tolerance: f64, max_iterations: usize) -> (PoissonSolver, Vec<DVec3>) {
    let domain = shapes::icosphere(3);
    let g = FaceGeometry::new(&domain);
    let kind = SolverKind::ConjugateGradient {
        tolerance,
        max_iterations,
    };
    let solver = PoissonSolver::new(&domain, &g, &[], kind).unwrap();
    let target = warped(&domain);
    let b = g.divergence(
        domain.faces(),
        &g.jacobians(domain.faces(), &target),
        domain.vertex_count(),
    );
    (solver, b)
}

#[test]
fn conjugate_gradient_side_by_side_matches_frame_arrays() {
    let (solver, b) = warped_sphere_cg(1e-9, 10_000);
    let n = solver.vertex_count();
    let frames = 3;
    // Frame f's right-hand side is the warped embedding's, scaled by f + 1.
    let bs: Vec<Vec<DVec3>> = (0..frames)
        .map(|f| b.iter().map(|v| *v * (f + 1) as f64).collect())
        .collect();
    let mut xs = vec![vec![DVec3::ZERO; n]; frames];
    let stats = solver.solve(&bs, &mut xs).unwrap();
    let mut x = side_by_side(&vec![vec![DVec3::ZERO; n]; frames]);
    let side_stats = solver
        .solve_lanes(&side_by_side(&bs), &mut x, frames)
        .unwrap();
    assert_eq!(side_stats, stats);
    assert!(x.iter().zip(side_by_side(&xs)).all(|(a, b)| *a == b));
}

#[test]
fn conjugate_gradient_reports_non_convergence() {
    let (solver, b) = warped_sphere_cg(1e-14, 3);
    let b = vec![b];
    let mut x = vec![vec![DVec3::ZERO; solver.vertex_count()]];
    assert!(matches!(
        solver.solve(&b, &mut x),
        Err(SolveError::NotConverged { iterations: 3, .. })
    ));
}

#[test]
fn every_component_gets_a_pin_and_the_pin_does_not_matter() {
    // Two tori side by side: two components.
    let a = shapes::torus(1.0, 0.3, 16, 8);
    let mut positions = a.positions().to_vec();
    positions.extend(a.positions().iter().map(|p| *p + DVec3::new(5.0, 0.0, 0.0)));
    let n = a.vertex_count() as u32;
    let mut faces = a.faces().to_vec();
    faces.extend(a.faces().iter().map(|t| t.map(|v| v + n)));
    let domain = TriMesh::try_new(positions, faces).unwrap();
    let g = FaceGeometry::new(&domain);
    let solver = PoissonSolver::new(&domain, &g, &[], SolverKind::Cholesky).unwrap();
    assert_eq!(solver.pins(), &[0, n]);
    let target = warped(&domain);
    let x = reconstruct(&domain, &target, SolverKind::Cholesky, &[]);
    assert!(max_error(&x, &target) < 1e-10 * domain.bbox_diagonal());
    // Anchoring other vertices instead gives the same shape.
    let y = reconstruct(&domain, &target, SolverKind::Cholesky, &[37, n + 100]);
    assert!(max_error(&y, &target) < 1e-10 * domain.bbox_diagonal());
}

#[test]
fn batched_and_side_by_side_frames_match_single_solves_bit_for_bit() {
    // Large enough for supernodes wider than one column.
    let domain = shapes::bar(24, 60, 0.4, 3.0, true);
    let g = FaceGeometry::new(&domain);
    let solver = PoissonSolver::new(&domain, &g, &[], SolverKind::Cholesky).unwrap();
    let n = domain.vertex_count();
    let frames: Vec<Vec<DVec3>> = (0..9)
        .map(|k| {
            let s = 0.1 * k as f64;
            domain
                .positions()
                .iter()
                .map(|p| DVec3::new(p.x + s * p.y * p.y, p.y, p.z + s * p.x))
                .collect()
        })
        .collect();
    let b_all: Vec<Vec<DVec3>> = frames
        .iter()
        .map(|f| g.divergence(domain.faces(), &g.jacobians(domain.faces(), f), n))
        .collect();
    let mut singles = Vec::new();
    for b in &b_all {
        let mut x = vec![vec![DVec3::ZERO; n]];
        solver.solve(std::slice::from_ref(b), &mut x).unwrap();
        singles.push(x.remove(0));
    }
    let mut x_all = vec![vec![DVec3::ZERO; n]; frames.len()];
    let stats = solver.solve(&b_all, &mut x_all).unwrap();
    assert_eq!(stats.len(), frames.len());
    let bits = |x: &[Vec<DVec3>]| -> Vec<u64> {
        x.iter()
            .flatten()
            .flat_map(|p| p.to_array())
            .map(f64::to_bits)
            .collect()
    };
    assert_eq!(bits(&x_all), bits(&singles));
    // Side by side, in panels of every size and in every lane: the same bits and statistics.
    for frames in 1..=FRAMES_PER_PANEL {
        for first in [0, b_all.len() - frames] {
            let mut x = side_by_side(&vec![vec![DVec3::ZERO; n]; frames]);
            let b = side_by_side(&b_all[first..first + frames]);
            let panel_stats = solver.solve_lanes(&b, &mut x, frames).unwrap();
            assert_eq!(panel_stats, stats[first..first + frames]);
            for f in 0..frames {
                let solved: Vec<DVec3> = x
                    .iter()
                    .map(|l| DVec3::new(l[0][f], l[1][f], l[2][f]))
                    .collect();
                assert_eq!(bits(&[solved]), bits(&singles[first + f..first + f + 1]));
            }
        }
    }
    // The frames are the embeddings themselves (up to the pinned translation).
    for (x, f) in x_all.iter().zip(&frames) {
        let shift = f[0] - x[0];
        let err = x
            .iter()
            .zip(f)
            .map(|(p, q)| (*p + shift - *q).length())
            .fold(0.0, f64::max);
        assert!(err < 1e-10 * domain.bbox_diagonal());
    }
}

#[test]
fn unused_vertices_keep_their_values_and_bad_anchors_are_rejected() {
    let mut m = shapes::icosphere(1);
    let mut p = m.positions().to_vec();
    p.push(DVec3::splat(7.0));
    m = TriMesh::try_new(p, m.faces().to_vec()).unwrap();
    let g = FaceGeometry::new(&m);
    let solver = PoissonSolver::new(&m, &g, &[], SolverKind::Cholesky).unwrap();
    let last = m.vertex_count() - 1;
    assert!(!solver.is_used(last));
    let n = m.vertex_count();
    let b = vec![vec![DVec3::ZERO; n]];
    let mut x = vec![vec![DVec3::ZERO; n]];
    x[0][last] = DVec3::splat(42.0);
    solver.solve(&b, &mut x).unwrap();
    assert_eq!(x[0][last], DVec3::splat(42.0));
    assert_eq!(
        PoissonSolver::new(&m, &g, &[n as u32], SolverKind::Cholesky).unwrap_err(),
        SolveError::AnchorOutOfRange {
            vertex: n as u32,
            vertex_count: n
        }
    );
}

#[test]
fn a_refactored_solver_gives_what_a_fresh_one_gives_bit_for_bit() {
    let bar = shapes::bar(16, 40, 0.4, 3.0, true);
    let old =
        PoissonSolver::new(&bar, &FaceGeometry::new(&bar), &[], SolverKind::Cholesky).unwrap();
    // The domain moves and keeps its faces (the case of an edited domain in watch mode); then
    // one face of it collapses, which changes the system's pattern.
    let bent = shapes::bend_bar(&bar, 3.0, 2.0);
    let mut collapsed = bent.positions().to_vec();
    let [a, b, _] = bent.faces()[7];
    collapsed[b as usize] = collapsed[a as usize];
    let collapsed = bent.with_positions(collapsed).unwrap();
    for domain in [&bent, &collapsed] {
        let g = FaceGeometry::new(domain);
        let fresh = PoissonSolver::new(domain, &g, &[], SolverKind::Cholesky).unwrap();
        let refactored = old.refactor(domain, &g, &[]).unwrap();
        assert_eq!(refactored.factor_nonzeros(), fresh.factor_nonzeros());
        assert_eq!(refactored.pins(), fresh.pins());
        let n = domain.vertex_count();
        let b = vec![g.divergence(
            domain.faces(),
            &g.jacobians(domain.faces(), &warped(domain)),
            n,
        )];
        let solve = |solver: &PoissonSolver| {
            let mut x = vec![domain.positions().to_vec()];
            let stats = solver.solve(&b, &mut x).unwrap();
            let bits: Vec<u64> = x[0]
                .iter()
                .flat_map(|p| p.to_array())
                .map(f64::to_bits)
                .collect();
            (bits, stats)
        };
        assert_eq!(solve(&refactored), solve(&fresh));
    }
}

#[test]
fn conjugate_gradient_frames_do_not_depend_on_their_neighbours() {
    let (solver, b) = warped_sphere_cg(1e-9, 10_000);
    let n = solver.vertex_count();
    let bs: Vec<Vec<DVec3>> = (0..3)
        .map(|f| b.iter().map(|v| *v * (f + 1) as f64).collect())
        .collect();
    let mut together = vec![vec![DVec3::ZERO; n]; 3];
    let stats = solver.solve(&bs, &mut together).unwrap();
    for f in 0..3 {
        let mut alone = vec![vec![DVec3::ZERO; n]];
        let alone_stats = solver.solve(&bs[f..f + 1], &mut alone).unwrap();
        assert_eq!(alone_stats[0], stats[f]);
        assert!(alone[0] == together[f], "frame {f}");
    }
    assert_eq!(
        solver.kind(),
        SolverKind::ConjugateGradient {
            tolerance: 1e-9,
            max_iterations: 10_000
        }
    );
}
