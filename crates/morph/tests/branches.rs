//! Rotation branches (issue 9): a bar twisted beyond half a turn tears with the paper's shortest
//! rotations and keeps its shape with consistent ones; on real pose pairs where nothing turns
//! near half a turn, both choices give the same frames, bit for bit.

use std::f64::consts::{PI, TAU};
use std::path::PathBuf;

use glam::DVec3;
use psi_mesh::{Adjacency, TriMesh, shapes};
use psi_morph::branches::{
    LARGE_TURN, RotationBranch, add_turns, consistent_rotations, large_turns,
};
use psi_morph::rotation::exp_rotation;
use psi_morph::{FaceTransforms, FrameSpec, Interpolator, Model, MorphOptions};
use tear::{DIHEDRAL_LIMIT, EDGE_RATIO_LIMIT, TearCheck, TearMeasure};

mod tear;

const LENGTH: f64 = 4.0;

fn straight_bar() -> TriMesh {
    shapes::bar(16, 48, 0.5, LENGTH, true)
}

/// The faces of the far cap of [`straight_bar`]: `shapes::bar` pushes the two caps' faces in
/// turn after the side faces.
fn far_cap(bar: &TriMesh) -> impl Iterator<Item = usize> {
    let side = bar.face_count() - 2 * 16;
    (0..16).map(move |j| side + 2 * j + 1)
}

fn models(a: &TriMesh, b: &TriMesh) -> Vec<Model> {
    vec![
        Model {
            name: "source".into(),
            mesh: a.clone(),
        },
        Model {
            name: "target".into(),
            mesh: b.clone(),
        },
    ]
}

fn interpolator(a: &TriMesh, b: &TriMesh, rotation: RotationBranch) -> Interpolator {
    Interpolator::new(
        models(a, b),
        &MorphOptions {
            rotation,
            ..MorphOptions::default()
        },
    )
    .unwrap()
}

const TIMES: [f64; 9] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9];

/// The tear measure of frames t = 0.1 … 0.9 under one branch choice.
fn frames_measured(a: &TriMesh, b: &TriMesh, rotation: RotationBranch) -> Vec<TearMeasure> {
    let interp = interpolator(a, b, rotation);
    let specs: Vec<FrameSpec> = TIMES.iter().map(|&t| FrameSpec::pair(0, 1, t)).collect();
    let frames = interp.frames(&specs).unwrap();
    let check = TearCheck::new(a, b);
    frames
        .iter()
        .zip(TIMES)
        .map(|(f, t)| check.measure(&f.positions, t))
        .collect()
}

fn worst(measures: &[TearMeasure]) -> (f64, f64, usize, usize) {
    measures.iter().fold((1.0, 0.0, 0, 0), |acc, m| {
        (
            acc.0.max(m.max_edge_ratio),
            acc.1.max(m.max_dihedral),
            acc.2.max(m.edges_beyond),
            acc.3.max(m.hinges_beyond),
        )
    })
}

fn max_dist(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max)
}

/// The test: a capped bar whose far end turns by 190° and by 270° about its long axis.
/// Consistent branches keep every edge within 1.5× and every dihedral angle within 30° of the
/// linear blend of the models' values in every frame; the paper's shortest branches tear (a
/// documented failure of its choice, asserted here).
#[test]
fn twisted_bar_tears_with_shortest_and_holds_with_consistent_branches() {
    let source = straight_bar();
    for degrees in [190.0f64, 270.0] {
        let target = shapes::twist_bar(&source, LENGTH, degrees.to_radians());
        let consistent = worst(&frames_measured(
            &source,
            &target,
            RotationBranch::Consistent,
        ));
        let shortest = worst(&frames_measured(&source, &target, RotationBranch::Shortest));
        eprintln!(
            "{degrees}°: consistent: edge ratio ≤ {:.3}, dihedral ≤ {:.2}°, beyond {} / {}; \
             shortest: edge ratio ≤ {:.3}, dihedral ≤ {:.2}°, beyond {} / {}",
            consistent.0,
            consistent.1.to_degrees(),
            consistent.2,
            consistent.3,
            shortest.0,
            shortest.1.to_degrees(),
            shortest.2,
            shortest.3
        );
        assert!(
            consistent.0 <= EDGE_RATIO_LIMIT && consistent.1 <= DIHEDRAL_LIMIT,
            "{degrees}°, consistent: {consistent:?}"
        );
        assert!(
            shortest.0 > EDGE_RATIO_LIMIT || shortest.1 > DIHEDRAL_LIMIT,
            "{degrees}°: the shortest branches were expected to tear: {shortest:?}"
        );
    }
}

/// Branches beyond π still reach the target exactly at t = 1: `exp` of every branch is the same
/// rotation. And the far cap of the 270° bar really turns by 270° (not −90°).
#[test]
fn branches_beyond_half_a_turn_keep_the_end_points_exact() {
    let source = straight_bar();
    let target = shapes::twist_bar(&source, LENGTH, 270f64.to_radians());
    let interp = interpolator(&source, &target, RotationBranch::Consistent);
    let tr = interp.pair(0, 1);
    let shortest = FaceTransforms::between(&source, &target);
    let mut beyond_pi = 0;
    for f in 0..tr.face_count() {
        let (w, s) = (tr.rotations()[f], shortest.rotations()[f]);
        let diff = exp_rotation(w) - exp_rotation(s);
        assert!(
            diff.to_cols_array().iter().all(|v| v.abs() < 1e-12),
            "face {f}: {w} vs {s}"
        );
        beyond_pi += usize::from(w.length() > PI);
    }
    assert!(beyond_pi > tr.face_count() / 4, "{beyond_pi}");
    // The far cap's faces alternate with the near cap's at the end of the face list.
    for f in far_cap(&source) {
        let w = tr.rotations()[f];
        assert!(
            (w - DVec3::X * 270f64.to_radians()).length() < 1e-6,
            "cap face {f}: {w}"
        );
    }
    let diag = target.bbox_diagonal();
    let ends = interp
        .frames(&[FrameSpec::pair(0, 1, 0.0), FrameSpec::pair(0, 1, 1.0)])
        .unwrap();
    let e0 = max_dist(&ends[0].positions, source.positions()) / diag;
    let e1 = max_dist(&ends[1].positions, target.positions()) / diag;
    eprintln!("end points: {e0:.2e}, {e1:.2e} of the diagonal");
    assert!(e0 < 1e-9 && e1 < 1e-9, "{e0} {e1}");
}

/// Two bars in one mesh (two components), twisted +270° and −200°: each component is seeded on
/// its own, and a face degenerate in the source keeps its zero vector without cutting the field.
#[test]
fn components_are_seeded_separately_and_singular_faces_skipped() {
    let one = straight_bar();
    let n = one.vertex_count() as u32;
    let shift = DVec3::new(0.0, 3.0, 0.0);
    let mut positions = one.positions().to_vec();
    positions.extend(one.positions().iter().map(|&p| p + shift));
    // Make one side face of the first bar degenerate in the source: corner 2 onto the middle of
    // the edge between corners 0 and 1.
    let bad = 200;
    let [a, b, c] = one.faces()[bad];
    positions[c as usize] = 0.5 * (positions[a as usize] + positions[b as usize]);
    let mut faces = one.faces().to_vec();
    faces.extend(one.faces().iter().map(|t| t.map(|v| v + n)));
    let source = TriMesh::try_new(positions, faces).unwrap();
    let twisted: Vec<DVec3> = source
        .positions()
        .iter()
        .enumerate()
        .map(|(v, &p)| {
            if (v as u32) < n {
                shapes::rotate_x(p, 270f64.to_radians() * p.x / LENGTH)
            } else {
                shapes::rotate_x(p - shift, -200f64.to_radians() * p.x / LENGTH) + shift
            }
        })
        .collect();
    let target = source.with_positions(twisted).unwrap();
    let tr = FaceTransforms::between(&source, &target);
    assert_eq!(tr.singular_faces(), &[bad as u32]);
    let w = consistent_rotations(&Adjacency::of_faces(source.faces()), &tr, None);
    assert_eq!(w[bad], DVec3::ZERO);
    let m = one.face_count();
    for (f, expect) in [(m - 1, 270.0f64), (2 * m - 1, -200.0)] {
        assert!(
            (w[f] - DVec3::X * expect.to_radians()).length() < 1e-6,
            "{f}: {}",
            w[f]
        );
    }
    // Deterministic, bit for bit.
    assert_eq!(
        w,
        consistent_rotations(&Adjacency::of_faces(source.faces()), &tr, None)
    );
}

/// Key sequence A → B → C of a bar turning rigidly about z by 179° and then by 182° more: on its
/// own the pair B → C takes the shortest way (178° back); with the pair A → B as time reference it
/// keeps turning the same way (182° on). A genuine reversal (90° on, then 100° back) stays one.
#[test]
fn a_time_reference_keeps_an_ambiguous_part_turning_the_same_way() {
    let a = shapes::bar(8, 8, 0.5, 2.0, true);
    let spin = |m: &TriMesh, deg: f64| {
        let r = exp_rotation(DVec3::Z * deg.to_radians());
        m.with_positions(m.positions().iter().map(|&p| r * p).collect())
            .unwrap()
    };
    let graph = Adjacency::of_faces(a.faces());
    let check = |first: f64, second: f64, expect_alone: f64, expect_after: f64| {
        let b = spin(&a, first);
        let c = spin(&b, second);
        let ab = consistent_rotations(&graph, &FaceTransforms::between(&a, &b), None);
        let bc = FaceTransforms::between(&b, &c);
        let alone = consistent_rotations(&graph, &bc, None);
        let after = consistent_rotations(&graph, &bc, Some(&ab));
        for f in 0..a.face_count() {
            let z = |deg: f64| DVec3::Z * deg.to_radians();
            assert!((ab[f] - z(first)).length() < 1e-9, "{f}: {}", ab[f]);
            assert!((alone[f] - z(expect_alone)).length() < 1e-9, "{f}");
            assert!((after[f] - z(expect_after)).length() < 1e-9, "{f}");
        }
        after == bc.rotations()
    };
    assert!(!check(179.0, 182.0, -178.0, 182.0));
    assert!(check(90.0, -100.0, -100.0, -100.0));
    assert!(check(-175.0, -178.0, -178.0, -178.0));
}

/// The per-region override: one extra turn on the far cap of a bar turned by 40° (really 400°).
#[test]
fn extra_turns_on_a_region() {
    let source = straight_bar();
    let target = shapes::twist_bar(&source, LENGTH, 40f64.to_radians());
    let tr = FaceTransforms::between(&source, &target);
    let mut w = consistent_rotations(&Adjacency::of_faces(source.faces()), &tr, None);
    assert_eq!(w, tr.rotations(), "nothing near half a turn: unchanged");
    let cap: Vec<u32> = far_cap(&source).map(|f| f as u32).collect();
    add_turns(&mut w, &cap, 1);
    for &f in &cap {
        let expect = DVec3::X * (40f64.to_radians() + TAU);
        assert!((w[f as usize] - expect).length() < 1e-6);
    }
}

/// `psi check`'s count: the 190° bar has faces beyond 170°, grouped near its far end.
#[test]
fn large_turns_are_counted_and_located() {
    let source = straight_bar();
    let target = shapes::twist_bar(&source, LENGTH, 190f64.to_radians());
    let report = large_turns(&source, &target, LARGE_TURN);
    eprintln!("{report}");
    assert!(report.count > 0 && report.patch_count >= 1);
    assert!(report.max_angle > LARGE_TURN && report.max_angle <= PI);
    assert!(report.largest.len() <= 10);
    let p = &report.patches[0];
    assert!(p.min.x > LENGTH * 0.7 && p.max.x <= LENGTH + 1e-12, "{p:?}");
    assert!(report.patches.iter().map(|p| p.faces).sum::<usize>() <= report.count);
    assert!(report.patches.windows(2).all(|w| w[0].faces >= w[1].faces));
    let none = large_turns(&source, &source, LARGE_TURN);
    assert_eq!((none.count, none.patch_count), (0, 0));
    assert_eq!(
        none.to_string(),
        format!(
            "0 of {} faces turn by more than 170° (up to 0.0°)",
            none.face_count
        )
    );
}

fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("PSI_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"),
        PathBuf::from,
    );
    dir.is_dir().then_some(dir)
}

/// Real pose pairs: where no face turns beyond 170°, the consistent choice leaves every rotation
/// vector unchanged, bit for bit, and so gives the same frames as the shortest one. Where faces
/// do turn that far (cfg-avatars 001 → 008), the end point is still exact.
#[test]
fn real_pairs_give_the_same_frames_where_nothing_turns_near_half_a_turn() {
    let Some(dir) = data_dir() else {
        eprintln!("skipped: no data folder (set PSI_DATA or put it at ../shared/data)");
        return;
    };
    let pairs = [
        ("dt-cat-poses", "cat-reference.obj", "cat-01.obj"),
        ("dt-cat-poses", "cat-reference.obj", "cat-02.obj"),
        ("dt-cat-poses", "cat-reference.obj", "cat-03.obj"),
        ("dt-cat-poses", "cat-reference.obj", "cat-04.obj"),
        ("vlasic-samba", "mesh_0000.obj", "mesh_0043.obj"),
        ("vlasic-samba", "mesh_0000.obj", "mesh_0087.obj"),
        ("vlasic-samba", "mesh_0000.obj", "mesh_0130.obj"),
        ("vlasic-samba", "mesh_0000.obj", "mesh_0174.obj"),
        ("cfg-avatars", "avatar_001.ply", "avatar_008.ply"),
        // Pairs where neighbouring shortest vectors jump by more than π although no face turns
        // beyond 170° (folded faces): a traversal without the 170° rule moved 1 to 4 branches.
        (
            "dt-head-poses",
            "head-reference.obj",
            "head-09-surprise.obj",
        ),
        ("vlasic-crane", "mesh_0000.obj", "mesh_0174.obj"),
        (
            "ict-facekit/derived-head-tri",
            "generic_neutral_mesh.obj",
            "mouthSmile_L.obj",
        ),
    ];
    let mut compared = 0;
    for (set, a, b) in pairs {
        let (pa, pb) = (dir.join(set).join(a), dir.join(set).join(b));
        if !(pa.is_file() && pb.is_file()) {
            eprintln!("skipped {set}: {a} or {b} missing");
            continue;
        }
        let source = psi_io::read_mesh(&pa).unwrap().mesh;
        let target = psi_io::read_mesh(&pb).unwrap().mesh;
        let shortest = FaceTransforms::between(&source, &target);
        let consistent =
            consistent_rotations(&Adjacency::of_faces(source.faces()), &shortest, None);
        let beyond = shortest
            .rotations()
            .iter()
            .filter(|w| w.length() > LARGE_TURN)
            .count();
        let changed = consistent
            .iter()
            .zip(shortest.rotations())
            .filter(|(c, s)| c != s)
            .count();
        eprintln!(
            "{set} {a} → {b}: {} faces, {beyond} beyond 170°, {changed} branches changed",
            shortest.face_count()
        );
        let spec = [FrameSpec::pair(0, 1, 0.5), FrameSpec::pair(0, 1, 1.0)];
        let with = interpolator(&source, &target, RotationBranch::Consistent)
            .frames(&spec)
            .unwrap();
        if beyond == 0 {
            assert_eq!(changed, 0, "{set} {b}");
            let without = interpolator(&source, &target, RotationBranch::Shortest)
                .frames(&spec)
                .unwrap();
            assert_eq!(with, without, "{set} {b}: frames differ");
            compared += 1;
        }
        let e1 = max_dist(&with[1].positions, target.positions()) / target.bbox_diagonal();
        assert!(
            e1 < 1e-9,
            "{set} {b}: end point off by {e1:e} of the diagonal"
        );
    }
    eprintln!("{compared} pairs compared frame for frame");
}
