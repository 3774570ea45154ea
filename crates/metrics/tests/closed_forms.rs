//! Volumes, areas, distortion and flips against closed forms, and the paper's Fig. 7 experiment
//! (a 150° rigid turn) through `psi_morph::Interpolator`.

use std::f64::consts::PI;

use glam::{DMat3, DVec3};
use psi_mesh::{TriMesh, shapes};
use psi_metrics::{
    Expected, FrameInfo, FrameMetrics, LISTED_FLIPS, Metrics, Sample, Surface, distortion,
    face_distortion, face_distortions, flipped_faces, signed_volume, surface_area,
};
use psi_morph::{FrameSpec, Interpolator, Model, MorphOptions};
use psi_ops::FaceGeometry;

/// Frame 0 at time 0, with no keys, edit or residual.
const BARE: FrameInfo<'static> = FrameInfo {
    frame: 0,
    t: 0.0,
    keys: &[],
    edit: None,
    residual: 0.0,
};

/// The unit cube `[0, 1]³`: vertex `x + 2y + 4z`, two outward triangles per side.
fn unit_cube() -> TriMesh {
    let positions = (0..8)
        .map(|i| DVec3::new(f64::from(i & 1), f64::from((i >> 1) & 1), f64::from(i >> 2)))
        .collect();
    let faces = vec![
        [0, 2, 3],
        [0, 3, 1], // z = 0
        [4, 5, 7],
        [4, 7, 6], // z = 1
        [0, 1, 5],
        [0, 5, 4], // y = 0
        [2, 6, 7],
        [2, 7, 3], // y = 1
        [0, 4, 6],
        [0, 6, 2], // x = 0
        [1, 3, 7],
        [1, 7, 5], // x = 1
    ];
    TriMesh::try_new(positions, faces).unwrap()
}

fn moved(mesh: &TriMesh, f: impl Fn(DVec3) -> DVec3) -> TriMesh {
    mesh.with_positions(mesh.positions().iter().map(|&p| f(p)).collect())
        .unwrap()
}

fn rotation(axis: DVec3, angle: f64) -> DMat3 {
    DMat3::from_axis_angle(axis.normalize(), angle)
}

#[test]
fn unit_cube_volume_and_area_are_exact() {
    let cube = unit_cube();
    assert_eq!(Surface::of(cube.faces()), Surface::Closed);
    let (v, a) = (
        signed_volume(cube.positions(), cube.faces()),
        surface_area(cube.positions(), cube.faces()),
    );
    assert!((v - 1.0).abs() <= 1e-15, "{v:e}");
    assert!((a - 6.0).abs() <= 1e-15, "{a:e}");
    // Moved and turned: the same numbers to rounding.
    let r = rotation(DVec3::new(1.0, -2.0, 0.5), 2.2);
    let far = moved(&cube, |p| r * p + DVec3::new(1e3, -3.0, 7.0));
    assert!((signed_volume(far.positions(), far.faces()) - 1.0).abs() < 1e-12);
    assert!((surface_area(far.positions(), far.faces()) - 6.0).abs() < 1e-12);
    // Inside out: the volume changes sign, the area does not.
    let flipped: Vec<[u32; 3]> = cube.faces().iter().map(|&[a, b, c]| [a, c, b]).collect();
    assert!((signed_volume(cube.positions(), &flipped) + 1.0).abs() <= 1e-15);
    assert!((surface_area(cube.positions(), &flipped) - 6.0).abs() <= 1e-15);
}

#[test]
fn open_mesh_volume_is_the_cone_from_the_centroid_and_moves_with_the_mesh() {
    // The cube without its top: 5 unit squares, each 1/2 from the centroid (1/2, 1/2, 1/2) of
    // the 8 vertices (the top ones stay): a cone of volume 1/6 over each.
    let cube = unit_cube();
    let open = TriMesh::try_new(
        cube.positions().to_vec(),
        cube.faces()[..2]
            .iter()
            .chain(&cube.faces()[4..])
            .copied()
            .collect(),
    )
    .unwrap();
    assert_eq!(
        Surface::of(open.faces()),
        Surface::Open { boundary_edges: 4 }
    );
    let v = signed_volume(open.positions(), open.faces());
    let expect = 5.0 / 6.0;
    assert!((v - expect).abs() < 1e-15, "{v} vs {expect}");
    let r = rotation(DVec3::new(0.3, 1.0, -0.2), 1.1);
    let far = moved(&open, |p| r * p + DVec3::new(-40.0, 12.0, 5.0));
    let vf = signed_volume(far.positions(), far.faces());
    assert!((vf - v).abs() < 1e-12, "{vf} vs {v}");
    // A flat grid spans no cone at all.
    let g = shapes::grid(5, 3);
    assert!(signed_volume(g.positions(), g.faces()).abs() < 1e-17);
    assert!((surface_area(g.positions(), g.faces()) - 1.0).abs() < 1e-15);
}

#[test]
fn icosahedron_matches_its_closed_form() {
    let m = shapes::icosphere(0);
    // Circumradius 1: edge a = 1 / sin(2π/5), V = 5 (3 + √5) a³ / 12, A = 5 √3 a².
    let a = 1.0 / (2.0 * PI / 5.0).sin();
    let volume = 5.0 * (3.0 + 5f64.sqrt()) * a.powi(3) / 12.0;
    let area = 5.0 * 3f64.sqrt() * a * a;
    let v = signed_volume(m.positions(), m.faces());
    let s = surface_area(m.positions(), m.faces());
    assert!((v - volume).abs() < 1e-14, "{v} vs {volume}");
    assert!((s - area).abs() < 1e-14, "{s} vs {area}");
}

#[test]
fn icospheres_lie_between_their_inscribed_and_circumscribed_balls() {
    // Every vertex is on the unit sphere, so the polyhedron is inside the unit ball; every face
    // plane is at least r_in from the centre, so (star-shaped about it) the polyhedron holds the
    // ball of radius r_in. Both bodies are convex (checked), so volume and area are monotone:
    // 4π/3 r_in³ ≤ V ≤ 4π/3 and 4π r_in² ≤ A ≤ 4π.
    let mut previous_gap = f64::INFINITY;
    for s in 1..=4 {
        let m = shapes::icosphere(s);
        let g = FaceGeometry::new(&m);
        let p = m.positions();
        let mut r_in = f64::INFINITY;
        for (f, &[a, _, _]) in m.faces().iter().enumerate() {
            let (n, x) = (g.normals()[f], p[a as usize]);
            r_in = r_in.min(n.dot(x));
            if s <= 3 {
                let above = p.iter().map(|q| n.dot(*q - x)).fold(f64::MIN, f64::max);
                assert!(above < 1e-12, "s = {s}: face {f} is not on the hull");
            }
        }
        let v = signed_volume(p, m.faces());
        let a = surface_area(p, m.faces());
        let (ball_v, ball_a) = (4.0 / 3.0 * PI, 4.0 * PI);
        assert!(
            ball_v * r_in.powi(3) <= v && v <= ball_v,
            "s = {s}: {v}, r_in {r_in}"
        );
        assert!(
            ball_a * r_in.powi(2) <= a && a <= ball_a,
            "s = {s}: {a}, r_in {r_in}"
        );
        let gap = ball_v - v;
        assert!(gap < previous_gap / 3.5, "s = {s}: O(h²) convergence");
        previous_gap = gap;
    }
}

#[test]
fn distortion_is_zero_for_similarities_and_known_for_a_shear() {
    let m = shapes::icosphere(2);
    let g = FaceGeometry::new(&m);
    let r = rotation(DVec3::new(0.4, -1.0, 2.0), 2.7);
    let similar = moved(&m, |p| 2.5 * (r * p) + DVec3::new(3.0, 1.0, -2.0));
    let d = distortion(&g, m.faces(), similar.positions());
    assert!(d.max < 1e-14 && d.mean < 1e-14, "{d:?}");
    assert!(distortion(&g, m.faces(), m.positions()).max < 1e-15);

    let grid = shapes::grid(4, 3);
    let gg = FaceGeometry::new(&grid);
    for k in [0.1, 0.5, 2.0] {
        let sheared = moved(&grid, |p| DVec3::new(p.x + k * p.y, p.y, p.z));
        // J = [[1, k], [0, 1]]: σ1 σ2 = 1 and σ1² + σ2² = 2 + k², so (σ1 − σ2)² = k².
        let expect = k / (2.0 * (2.0 + k * k)).sqrt();
        let d = distortion(&gg, grid.faces(), sheared.positions());
        assert!((d.max - expect).abs() < 1e-14, "k = {k}: {d:?} vs {expect}");
        assert!(
            (d.mean - expect).abs() < 1e-14,
            "k = {k}: {d:?} vs {expect}"
        );
    }
    // Stretched three times one way: (3 − 1) / √(2 · 10).
    let stretched = moved(&grid, |p| DVec3::new(3.0 * p.x, p.y, p.z));
    let d = distortion(&gg, grid.faces(), stretched.positions());
    assert!((d.max - 2.0 / 20f64.sqrt()).abs() < 1e-14, "{d:?}");
    // Collapsed to a segment: the largest value, 1/√2.
    let j = DMat3::from_cols(DVec3::X, DVec3::ZERO, DVec3::ZERO);
    assert!((face_distortion(j, DVec3::Z) - 0.5f64.sqrt()).abs() < 1e-15);
    assert_eq!(face_distortion(DMat3::ZERO, DVec3::Z), 0.0);
}

#[test]
fn a_vertex_pushed_through_an_edge_flips_exactly_the_faces_it_crosses() {
    // grid(2, 2): vertex 4 is the centre (1/2, 1/2). Pushed to (3/2, 1/2) it crosses the
    // edges 1–5 and 5–8: faces 3 = [1, 5, 4] and 6 = [4, 5, 8] turn over, the other four
    // faces around it stay the right way up.
    let grid = shapes::grid(2, 2);
    assert_eq!(grid.faces()[3], [1, 5, 4]);
    assert_eq!(grid.faces()[6], [4, 5, 8]);
    let g = FaceGeometry::new(&grid);
    let mut p = grid.positions().to_vec();
    p[4] = DVec3::new(1.5, 0.5, 0.0);
    let flips = flipped_faces(&p, grid.faces(), g.normals());
    assert_eq!(flips.count, 2);
    assert_eq!(flips.faces, vec![3, 6]);
    assert_eq!(
        flipped_faces(grid.positions(), grid.faces(), g.normals()).count,
        0
    );

    // The same through Metrics.
    let row = Metrics::new(&g, grid.faces()).frame(&Sample {
        info: FrameInfo {
            frame: 3,
            t: 0.5,
            keys: &[],
            edit: None,
            residual: 0.0,
        },
        positions: &p,
        linear: grid.positions(),
        expected: Expected::Domain,
    });
    assert_eq!(row.flipped.faces, vec![3, 6]);

    // A mirrored grid flips every face; the list stops at LISTED_FLIPS.
    let big = shapes::grid(4, 4);
    let mirrored = moved(&big, |q| DVec3::new(-q.x, q.y, q.z));
    let flips = flipped_faces(
        mirrored.positions(),
        big.faces(),
        FaceGeometry::new(&big).normals(),
    );
    assert_eq!(flips.count, 32);
    assert_eq!(flips.faces, (0..LISTED_FLIPS as u32).collect::<Vec<_>>());
}

/// The normals a field asks for, computed here independently of psi-metrics: `G t1 × G t2` for
/// a tangent basis `(t1, t2)` of the domain face.
fn field_normals(geometry: &FaceGeometry, field: &[DMat3]) -> Vec<DVec3> {
    field
        .iter()
        .zip(geometry.normals())
        .map(|(g, &n)| {
            let t1 = if n.x.abs() < 0.5 {
                n.cross(DVec3::X)
            } else {
                n.cross(DVec3::Y)
            }
            .normalize_or_zero();
            (*g * t1).cross(*g * n.cross(t1))
        })
        .collect()
}

/// [`Metrics::frame`] of `positions` (also as the linear blend) with the expected normals of
/// `field`.
fn frame_against_field(
    geometry: &FaceGeometry,
    mesh: &TriMesh,
    positions: &[DVec3],
    field: &[DMat3],
) -> FrameMetrics {
    let normals = field_normals(geometry, field);
    Metrics::new(geometry, mesh.faces()).frame(&Sample {
        info: BARE,
        positions,
        linear: positions,
        expected: Expected::Normals(&normals),
    })
}

#[test]
fn a_field_asks_for_the_normals_of_its_embedding() {
    let m = shapes::torus(2.0, 0.6, 16, 8);
    let g = FaceGeometry::new(&m);
    let count = |mesh: &TriMesh, g: &FaceGeometry, p: &[DVec3], field: &[DMat3]| {
        frame_against_field(g, mesh, p, field).flipped.count
    };
    // The Jacobians of an embedding ask for that embedding's normals, whatever its scale.
    let own = g.jacobians(m.faces(), m.positions());
    assert_eq!(count(&m, &g, m.positions(), &own), 0);
    let grown = moved(&m, |p| 3.0 * p);
    assert_eq!(count(&m, &g, grown.positions(), &own), 0);
    // Turned: the frame that did not turn is flipped where the turned normal points against
    // the unturned one, exactly as flipped_faces counts against the turned normals.
    let r = rotation(DVec3::new(1.0, 1.0, 0.0), 2.8);
    let turned = moved(&m, |p| 0.5 * (r * p));
    let field = g.jacobians(m.faces(), turned.positions());
    let turned_normals: Vec<DVec3> = g.normals().iter().map(|&e| r * e).collect();
    let expect = flipped_faces(m.positions(), m.faces(), &turned_normals);
    assert!(
        0 < expect.count && expect.count < m.face_count(),
        "{expect:?}"
    );
    assert_eq!(
        frame_against_field(&g, &m, m.positions(), &field).flipped,
        expect
    );
    assert_eq!(count(&m, &g, turned.positions(), &field), 0);
    // A mirrored flat grid turns every face over: against the grid's own field, and the grid
    // against the mirror's field.
    let grid = shapes::grid(4, 4);
    let gg = FaceGeometry::new(&grid);
    let mirrored = moved(&grid, |q| DVec3::new(-q.x, q.y, q.z));
    let (own, mirror) = (
        gg.jacobians(grid.faces(), grid.positions()),
        gg.jacobians(grid.faces(), mirrored.positions()),
    );
    assert_eq!(count(&grid, &gg, mirrored.positions(), &own), 32);
    assert_eq!(count(&grid, &gg, grid.positions(), &mirror), 32);
    assert_eq!(count(&grid, &gg, mirrored.positions(), &mirror), 0);
}

/// Relative difference, against the larger magnitude.
fn relative(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

/// `Metrics::frame` (one pass, chunked, expected normals from the field face by face) against
/// the separate public functions, on frames of the benchmark pair (the last chunk is not full).
/// psi-morph's benchmark pair of about `vertices` vertices (a torus and the same torus
/// twisted), and its interpolator.
fn twisted_torus(vertices: usize) -> (TriMesh, Interpolator) {
    let (a, b) = shapes::twisted_torus(vertices);
    let models = [("torus", a.clone()), ("twisted", b)].map(|(name, mesh)| Model {
        name: name.into(),
        mesh,
    });
    let interp = Interpolator::new(models.to_vec(), &MorphOptions::default()).unwrap();
    (a, interp)
}

#[test]
fn one_pass_measures_what_the_separate_functions_measure() {
    let (a, interp) = twisted_torus(3000);
    let faces = a.faces();
    let geometry = interp.geometry();
    let metrics = Metrics::new(geometry, faces);
    let source = face_distortions(geometry, faces, a.positions());
    let target = face_distortions(geometry, faces, interp.models()[1].mesh.positions());
    for t in [0.0, 0.37, 1.0] {
        let frame = interp
            .frames_with_normals(&[FrameSpec::pair(0, 1, t)])
            .unwrap()
            .remove(0);
        let field_normals = frame.normals.as_deref().unwrap();
        let (p, linear) = (&frame.positions[..], &frame.linear[..]);
        for (expected, normals) in [
            (Expected::Domain, geometry.normals()),
            (Expected::Normals(field_normals), field_normals),
        ] {
            let row = metrics.frame(&Sample {
                info: FrameInfo {
                    frame: 1,
                    t,
                    keys: &[&source, &target],
                    edit: None,
                    residual: 0.5,
                },
                positions: p,
                linear,
                expected,
            });
            let added = face_distortions(geometry, faces, p)
                .iter()
                .zip(source.iter().zip(&target))
                .map(|(d, (s, t))| d - s.max(*t))
                .fold(0.0, f64::max);
            assert_eq!(row.distortion_added, added, "t = {t}");
            // The keys are reproduced to solver precision: they add nothing.
            if t == 0.0 || t == 1.0 {
                assert!(
                    row.distortion_added < 1e-9,
                    "t = {t}: {}",
                    row.distortion_added
                );
            }
            let d = distortion(geometry, faces, p);
            for (fused, separate) in [
                (row.volume, signed_volume(p, faces)),
                (row.area, surface_area(p, faces)),
                (row.linear_volume, signed_volume(linear, faces)),
                (row.linear_area, surface_area(linear, faces)),
                (row.distortion_mean, d.mean),
                (row.distortion_max, d.max),
            ] {
                assert!(
                    relative(fused, separate) <= 1e-12,
                    "t = {t}: {fused:e} vs {separate:e}"
                );
            }
            assert!(row.distortion_max > 0.01 || t == 0.0, "t = {t}: {d:?}");
            assert_eq!(row.flipped, flipped_faces(p, faces, normals), "t = {t}");
            assert_eq!((row.frame, row.t, row.residual), (1, t, 0.5));
        }
        // The distortion through the frame's Jacobians, face by face (face_distortion).
        let jacobians = geometry.jacobians(faces, p);
        let (mut weighted, mut total, mut max) = (0.0, 0.0, 0.0f64);
        for (f, j) in jacobians.iter().enumerate() {
            if geometry.is_active(f) {
                let d = face_distortion(*j, geometry.normals()[f]);
                weighted += geometry.areas()[f] * d;
                total += geometry.areas()[f];
                max = max.max(d);
            }
        }
        // The same up to rounding; at t = 0 (the domain itself) both are rounding noise.
        let d = distortion(geometry, faces, p);
        let close = |a: f64, b: f64| relative(a, b) < 1e-9 || a.max(b) < 1e-12;
        assert!(
            close(d.mean, weighted / total),
            "t = {t}: {d:?}, {}",
            weighted / total
        );
        assert!(close(d.max, max), "t = {t}: {d:?} vs {max:e}");
    }
}

/// A panel's rows are the rows of its frames measured alone, bit for bit: frames of one pair
/// (the distortion they may have read once per face, the blends computed from the pair's two
/// models), of two pairs and an edit (read frame by frame, the blends read side by side), and a
/// last panel with fewer frames than lanes.
#[test]
fn a_panel_measures_each_frame_as_it_measures_the_frame_alone() {
    let (a, interp) = twisted_torus(2000);
    let faces = a.faces().to_vec();
    let geometry = interp.geometry();
    let metrics = Metrics::new(geometry, &faces);
    let distortions: Vec<Vec<f64>> = interp
        .models()
        .iter()
        .map(|m| face_distortions(geometry, &faces, m.mesh.positions()))
        .collect();
    let mut specs: Vec<FrameSpec> = (0..11)
        .map(|i| FrameSpec::pair(0, 1, i as f64 / 10.0))
        .collect();
    specs[9] = FrameSpec::pair(1, 0, 0.25);
    specs[10].edit = Some(psi_morph::Edit {
        model: 1,
        weight: -0.5,
    });
    let info = |i: usize, spec: &FrameSpec, residual: f64| {
        let (s, t) = match spec.mix {
            psi_morph::Mix::Pair { source, target, .. } => (source, target),
            _ => unreachable!("pairs only"),
        };
        let keys: Vec<&[f64]> = vec![&distortions[s], &distortions[t]];
        let edit = spec
            .edit
            .map(|e| (distortions[e.model].as_slice(), e.weight));
        (i, keys, edit, residual)
    };
    let mut rows: Vec<FrameMetrics> = Vec::new();
    let mut seen = Vec::new();
    let frames = interp
        .frames_inspected(&specs, &mut |view| {
            let lanes: Vec<_> = view
                .specs
                .iter()
                .zip(view.stats)
                .enumerate()
                .map(|(l, (spec, stats))| info(view.first + l, spec, stats.residual))
                .collect();
            let infos: Vec<FrameInfo<'_>> = lanes
                .iter()
                .map(|(i, keys, edit, residual)| FrameInfo {
                    frame: *i,
                    t: *i as f64,
                    keys,
                    edit: *edit,
                    residual: *residual,
                })
                .collect();
            let between = matches!(view.linear, psi_ops::Blends::Between { .. });
            seen.push((view.first, view.specs.len(), between));
            rows.extend(metrics.panel(&psi_metrics::Panel {
                positions: view.positions,
                linear: view.linear,
                normals: view.normals,
                centroids: view.centroids,
                frames: &infos,
            }));
        })
        .unwrap();
    assert_eq!(seen, [(0, 8, true), (8, 3, false)]);
    let alone = interp.frames_with_normals(&specs).unwrap();
    for (i, (spec, frame)) in specs.iter().zip(&alone).enumerate() {
        assert_eq!(frame.positions, frames[i].positions, "frame {i}");
        let (_, keys, edit, residual) = info(i, spec, frame.stats.residual);
        let row = metrics.frame(&Sample {
            info: FrameInfo {
                frame: i,
                t: i as f64,
                keys: &keys,
                edit,
                residual,
            },
            positions: &frame.positions,
            linear: &frame.linear,
            expected: Expected::Normals(frame.normals.as_deref().unwrap()),
        });
        // The CSV text writes every number exactly (shortest round trip, signed zeros too).
        let text =
            |r: &FrameMetrics| psi_metrics::csv(std::slice::from_ref(r), Surface::of(&faces));
        assert_eq!(text(&rows[i]), text(&row), "frame {i}");
        assert_eq!(rows[i].flipped, row.flipped, "frame {i}");
        assert!(row.distortion_max > 0.0 || i == 0, "frame {i}: {row:?}");
    }
}

#[test]
fn inactive_domain_faces_are_left_out_of_the_distortion() {
    // Face 1 is degenerate on the domain; in the frame vertex 3 leaves the line, which would be
    // a large distortion if the face counted.
    let p = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(2.0, 0.0, 0.0)];
    let domain = TriMesh::try_new(p, vec![[0, 1, 2], [0, 1, 3]]).unwrap();
    let g = FaceGeometry::new(&domain);
    assert_eq!(g.inactive_faces(), &[1]);
    let frame = vec![DVec3::ZERO, DVec3::X, DVec3::new(0.3, 2.0, 0.0), DVec3::Y];
    let row = Metrics::new(&g, domain.faces()).frame(&Sample {
        info: BARE,
        positions: &frame,
        linear: &frame,
        expected: Expected::Domain,
    });
    let d = distortion(&g, domain.faces(), &frame);
    assert_eq!((row.distortion_mean, row.distortion_max), (d.mean, d.max));
    assert!(d.max > 0.1 && d.mean == d.max, "{d:?}");
    assert_eq!(row.flipped.count, 0);
    assert_eq!(row.area, surface_area(&frame, domain.faces()));
}

/// The paper's Fig. 7 experiment on a closed bar turned rigidly by 150°.
#[test]
fn rigid_turn_keeps_the_poisson_volume_and_collapses_the_linear_one() {
    let theta = 150f64.to_radians();
    let axis = DVec3::new(0.0, 0.3, 1.0).normalize();
    let r = rotation(axis, theta);
    let source = shapes::bar(12, 24, 0.3, 4.0, true);
    let target = moved(&source, |p| r * p + DVec3::new(1.0, 2.0, 0.0));
    let interp = Interpolator::new(
        vec![
            Model {
                name: "source".into(),
                mesh: source.clone(),
            },
            Model {
                name: "target".into(),
                mesh: target,
            },
        ],
        &MorphOptions::default(),
    )
    .unwrap();
    let geometry = interp.geometry();
    let metrics = Metrics::new(geometry, source.faces());
    let ts = [0.0, 0.25, 0.5, 0.75, 1.0];
    let rows: Vec<FrameMetrics> = ts
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            let spec = FrameSpec::pair(0, 1, t);
            let frame = interp.frame(&spec).unwrap();
            let linear = interp.linear_positions(&spec);
            // The field the solve aims at: the source turned by tθ.
            let rt = rotation(axis, t * theta);
            let exact = moved(&source, |p| rt * p);
            let field = geometry.jacobians(source.faces(), exact.positions());
            let normals = field_normals(geometry, &field);
            metrics.frame(&Sample {
                info: FrameInfo {
                    frame: i,
                    t,
                    keys: &[],
                    edit: None,
                    residual: frame.stats.residual,
                },
                positions: &frame.positions,
                linear: &linear,
                expected: Expected::Normals(&normals),
            })
        })
        .collect();
    let (v0, a0) = (rows[0].volume, rows[0].area);
    assert!(v0 > 0.0);
    for row in &rows {
        let t = row.t;
        assert!(
            (row.volume / v0 - 1.0).abs() < 1e-9,
            "t = {t}: {}",
            row.volume / v0
        );
        assert!((row.area / a0 - 1.0).abs() < 1e-9, "t = {t}");
        assert!(row.distortion_max < 1e-7, "t = {t}: {}", row.distortion_max);
        assert_eq!(row.flipped.count, 0, "t = {t}");
        // The blend (1 − t) I + t R scales volume by its determinant,
        // (1 − t)² + t² + 2 t (1 − t) cos θ (1 along the axis, |(1 − t) + t e^{iθ}|² across).
        let det = (1.0 - t).powi(2) + t * t + 2.0 * t * (1.0 - t) * theta.cos();
        assert!((row.linear_volume / v0 - det).abs() < 1e-12, "t = {t}");
    }
    let half = rows[2].linear_volume / v0;
    assert!(
        (half - 75f64.to_radians().cos().powi(2)).abs() < 1e-12,
        "{half}"
    );
    assert!((half - 0.06699).abs() < 1e-5);
    // Checked against the domain's normals instead, the turned frame looks flipped: for a morph
    // the expected normals must come from the target field.
    let end = interp.frame(&FrameSpec::pair(0, 1, 1.0)).unwrap();
    assert!(flipped_faces(&end.positions, source.faces(), geometry.normals()).count > 0);
}
