//! The closed forms of DESIGN.md §1 and the properties every frame must have, on procedural
//! meshes (icosphere, bar, torus). Real meshes are covered by the workspace's `tests/`.

use glam::{DMat3, DVec3};
use proptest::prelude::*;
use psi_mesh::{TriMesh, shapes};
use psi_morph::rotation::exp_rotation;
use psi_morph::{
    Edit, FrameSpec, Interpolator, Method, Mix, Model, MorphOptions, SolverKind, Transition,
    Translation,
};

fn model(name: &str, mesh: TriMesh) -> Model {
    Model {
        name: name.into(),
        mesh,
    }
}

fn moved(mesh: &TriMesh, f: impl Fn(DVec3) -> DVec3) -> TriMesh {
    mesh.with_positions(mesh.positions().iter().map(|&p| f(p)).collect())
        .unwrap()
}

fn mean(p: &[DVec3]) -> DVec3 {
    p.iter().sum::<DVec3>() / p.len() as f64
}

fn max_dist(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max)
}

fn interpolator(models: Vec<Model>, options: MorphOptions) -> Interpolator {
    Interpolator::new(models, &options).unwrap()
}

fn signed_volume(p: &[DVec3], faces: &[[u32; 3]]) -> f64 {
    faces
        .iter()
        .map(|&[a, b, c]| p[a as usize].dot(p[b as usize].cross(p[c as usize])) / 6.0)
        .sum()
}

/// Frame t of a similarity `x ↦ s R x + d`: the source scaled by `(1 − t) + t s` and rotated by
/// `tθ` about its barycenter, placed at the blended barycenter.
fn similarity_frame(
    source: &TriMesh,
    axis: DVec3,
    theta: f64,
    s: f64,
    d: DVec3,
    t: f64,
) -> Vec<DVec3> {
    let p = source.positions();
    let c0 = mean(p);
    let target = moved(source, |x| s * (exp_rotation(axis * theta) * x) + d);
    let c = c0.lerp(mean(target.positions()), t);
    let rt = exp_rotation(axis * (t * theta));
    p.iter()
        .map(|&x| ((1.0 - t) + t * s) * (rt * (x - c0)) + c)
        .collect()
}

fn check_similarity(source: TriMesh, axis: DVec3, theta: f64, s: f64, d: DVec3, domain: usize) {
    let target = moved(&source, |x| s * (exp_rotation(axis * theta) * x) + d);
    let diag = source.bbox_diagonal().max(target.bbox_diagonal());
    let interp = interpolator(
        vec![model("source", source.clone()), model("target", target)],
        MorphOptions {
            domain,
            ..MorphOptions::default()
        },
    );
    for t in [0.0, 0.25, 0.5, 0.8, 1.0] {
        let frame = interp.frame(&FrameSpec::pair(0, 1, t)).unwrap();
        let expect = similarity_frame(&source, axis, theta, s, d, t);
        let err = max_dist(&frame.positions, &expect);
        assert!(
            err <= 1e-9 * diag,
            "t = {t}: error {err:e} of diagonal {diag}"
        );
    }
}

#[test]
fn rigid_motion_on_procedural_meshes() {
    let axis = DVec3::new(0.2, 0.9, -0.4).normalize();
    let d = DVec3::new(0.5, -2.0, 1.0);
    for (mesh, theta) in [
        (shapes::icosphere(3), 2.5),
        (shapes::bar(12, 24, 0.3, 4.0, true), 3.0),
        (shapes::torus(2.0, 0.5, 32, 12), 1.0),
    ] {
        check_similarity(mesh, axis, theta, 1.0, d, 0);
    }
}

#[test]
fn similarity_and_target_as_domain() {
    let axis = DVec3::Z;
    let mesh = shapes::bar(10, 20, 0.3, 3.0, false);
    check_similarity(mesh.clone(), axis, 1.2, 2.5, DVec3::X, 0);
    check_similarity(mesh, axis, 1.2, 0.4, DVec3::X, 1);
}

#[test]
fn identity_gives_the_source_in_every_frame() {
    let mesh = shapes::torus(1.5, 0.4, 24, 10);
    let interp = interpolator(
        vec![model("a", mesh.clone()), model("b", mesh.clone())],
        MorphOptions::default(),
    );
    for t in [0.0, 0.3, 1.0] {
        let f = interp.frame(&FrameSpec::pair(0, 1, t)).unwrap();
        assert!(max_dist(&f.positions, mesh.positions()) <= 1e-9 * mesh.bbox_diagonal());
    }
}

/// A non-rigid pair: a bar and the same bar bent by 150°.
fn bent_pair() -> (TriMesh, TriMesh) {
    let bar = shapes::bar(16, 40, 0.25, 4.0, true);
    let bent = shapes::bend_bar(&bar, 4.0, 150f64.to_radians());
    (bar, bent)
}

#[test]
fn end_points_are_the_models_for_both_domains_and_solvers() {
    let (a, b) = bent_pair();
    let diag = a.bbox_diagonal();
    for domain in [0, 1] {
        let interp = interpolator(
            vec![model("bar", a.clone()), model("bent", b.clone())],
            MorphOptions {
                domain,
                ..MorphOptions::default()
            },
        );
        let f0 = interp.frame(&FrameSpec::pair(0, 1, 0.0)).unwrap();
        let f1 = interp.frame(&FrameSpec::pair(0, 1, 1.0)).unwrap();
        assert!(max_dist(&f0.positions, a.positions()) <= 1e-9 * diag);
        assert!(max_dist(&f1.positions, b.positions()) <= 1e-9 * diag);
        assert!(f1.stats.residual <= 1e-12 * diag);
    }
    let cg = interpolator(
        vec![model("bar", a.clone()), model("bent", b.clone())],
        MorphOptions {
            solver: SolverKind::ConjugateGradient {
                tolerance: 1e-12,
                max_iterations: 20_000,
            },
            ..MorphOptions::default()
        },
    );
    let frames = cg
        .frames(&[FrameSpec::pair(0, 1, 0.9), FrameSpec::pair(0, 1, 1.0)])
        .unwrap();
    assert!(max_dist(&frames[1].positions, b.positions()) <= 1e-6 * diag);
}

#[test]
fn linear_baseline_is_the_vertex_lerp_and_loses_volume_in_a_turn() {
    let mesh = shapes::icosphere(3);
    let mesh = moved(&mesh, |p| DVec3::new(2.0 * p.x, p.y, 0.5 * p.z));
    let turned = moved(&mesh, |p| exp_rotation(DVec3::Z * 150f64.to_radians()) * p);
    let models = vec![model("a", mesh.clone()), model("b", turned.clone())];
    let linear = interpolator(
        models.clone(),
        MorphOptions {
            method: Method::Linear,
            ..MorphOptions::default()
        },
    );
    let poisson = interpolator(models, MorphOptions::default());
    let half = FrameSpec::pair(0, 1, 0.5);
    let lin = linear.frame(&half).unwrap().positions;
    for (v, p) in lin.iter().enumerate() {
        let expect = mesh.positions()[v].lerp(turned.positions()[v], 0.5);
        assert_eq!(*p, expect);
    }
    let v0 = signed_volume(mesh.positions(), mesh.faces());
    let ratio_linear = signed_volume(&lin, mesh.faces()) / v0;
    let ratio_poisson = signed_volume(&poisson.frame(&half).unwrap().positions, mesh.faces()) / v0;
    let cos75 = 75f64.to_radians().cos();
    assert!(
        (ratio_linear - cos75 * cos75).abs() < 1e-9,
        "{ratio_linear}"
    );
    assert!((ratio_poisson - 1.0).abs() < 1e-9, "{ratio_poisson}");
    assert!((ratio_linear - 0.067).abs() < 0.001);
}

#[test]
fn one_hot_blends_are_the_models_and_two_model_blends_are_the_pair() {
    let (a, b) = bent_pair();
    let interp = interpolator(
        vec![model("bar", a.clone()), model("bent", b.clone())],
        MorphOptions::default(),
    );
    // Weighted blend with one-hot weights is exactly the model.
    for (k, m) in [(0, &a), (1, &b)] {
        let mut weights = vec![0.0; 2];
        weights[k] = 1.0;
        let spec = FrameSpec {
            mix: Mix::Blend { weights },
            edit: None,
        };
        let f = interp.frame(&spec).unwrap();
        assert!(max_dist(&f.positions, m.positions()) <= 1e-9 * a.bbox_diagonal());
    }
    // With two models, weights (1 − t, t) are the paper's interpolation.
    let t = 0.35;
    let blend = interp
        .frame(&FrameSpec {
            mix: Mix::Blend {
                weights: vec![1.0 - t, t],
            },
            edit: None,
        })
        .unwrap();
    let pair = interp.frame(&FrameSpec::pair(0, 1, t)).unwrap();
    assert!(max_dist(&blend.positions, &pair.positions) <= 1e-9 * a.bbox_diagonal());
}

#[test]
fn edits_compose_and_weight_zero_changes_nothing() {
    let (a, b) = bent_pair();
    let edited = moved(&a, |p| DVec3::new(p.x, p.y * (1.0 + 0.3 * p.x), p.z));
    let interp = interpolator(
        vec![
            model("bar", a.clone()),
            model("bent", b.clone()),
            model("edited", edited.clone()),
        ],
        MorphOptions::default(),
    );
    let diag = a.bbox_diagonal();
    let plain = interp.frame(&FrameSpec::pair(0, 1, 0.6)).unwrap();
    let zero = interp
        .frame(&FrameSpec {
            mix: Mix::Pair {
                source: 0,
                target: 1,
                h: Transition::Uniform(0.6),
            },
            edit: Some(Edit {
                model: 2,
                weight: 0.0,
            }),
        })
        .unwrap();
    assert!(max_dist(&plain.positions, &zero.positions) <= 1e-12 * diag);
    let full_at_start = interp
        .frame(&FrameSpec {
            mix: Mix::Pair {
                source: 0,
                target: 1,
                h: Transition::Uniform(0.0),
            },
            edit: Some(Edit {
                model: 2,
                weight: 1.0,
            }),
        })
        .unwrap();
    assert!(max_dist(&full_at_start.positions, edited.positions()) <= 1e-9 * diag);
}

#[test]
fn frozen_rest_stays_at_the_source_with_anchors() {
    let (a, b) = bent_pair();
    // Only the far half (x > 2) moves; the near half is frozen at h = 0 and anchored.
    let h: Vec<f64> = a
        .positions()
        .iter()
        .map(|p| ((p.x - 2.0) / 0.5).clamp(0.0, 1.0))
        .collect();
    let frozen: Vec<u32> = (0..a.vertex_count() as u32)
        .filter(|&v| h[v as usize] == 0.0)
        .collect();
    let interp = interpolator(
        vec![model("bar", a.clone()), model("bent", b.clone())],
        MorphOptions {
            translation: Translation::Anchor(frozen.clone()),
            ..MorphOptions::default()
        },
    );
    let spec = FrameSpec {
        mix: Mix::Pair {
            source: 0,
            target: 1,
            h: Transition::PerVertex(h),
        },
        edit: None,
    };
    let f = interp.frame(&spec).unwrap();
    let diag = a.bbox_diagonal();
    for &v in &frozen {
        let d = (f.positions[v as usize] - a.positions()[v as usize]).length();
        assert!(d <= 1e-9 * diag, "vertex {v} moved by {d}");
    }
    // The moving part did move.
    let tip = a.vertex_count() - 1;
    assert!((f.positions[tip] - a.positions()[tip]).length() > 0.1 * diag);
}

#[test]
fn batches_equal_single_frames_bit_for_bit() {
    let (a, b) = bent_pair();
    let interp = interpolator(vec![model("a", a), model("b", b)], MorphOptions::default());
    let specs: Vec<FrameSpec> = (0..6)
        .map(|i| FrameSpec::pair(0, 1, i as f64 / 5.0))
        .collect();
    let batch = interp.frames(&specs).unwrap();
    for (spec, framed) in specs.iter().zip(&batch) {
        let single = interp.frame(spec).unwrap();
        assert!(
            single
                .positions
                .iter()
                .zip(&framed.positions)
                .all(|(p, q)| p.to_array().map(f64::to_bits) == q.to_array().map(f64::to_bits))
        );
    }
}

/// A bar, the bar bent and the bar twisted, with one face of the bent bar collapsed (a face
/// without a transform from it).
fn three_bars() -> Vec<Model> {
    let (bar, bent) = bent_pair();
    let twisted = shapes::twist_bar(&bar, 4.0, 120f64.to_radians());
    let mut collapsed = bent.positions().to_vec();
    let [i, j, _] = bent.faces()[7];
    collapsed[j as usize] = collapsed[i as usize];
    let bent = bent.with_positions(collapsed).unwrap();
    vec![
        model("bar", bar),
        model("bent", bent),
        model("twisted", twisted),
    ]
}

fn bits(p: &[DVec3]) -> Vec<[u64; 3]> {
    p.iter().map(|p| p.to_array().map(f64::to_bits)).collect()
}

#[test]
fn every_kind_of_frame_has_the_same_bits_alone_and_in_any_panel() {
    same_bits_alone_and_in_any_panel(MorphOptions::default());
}

#[test]
fn conjugate_gradient_frames_have_the_same_bits_alone_and_in_any_panel() {
    same_bits_alone_and_in_any_panel(MorphOptions {
        solver: SolverKind::ConjugateGradient {
            tolerance: 1e-8,
            max_iterations: 20_000,
        },
        ..MorphOptions::default()
    });
}

/// Every kind of frame, computed alone and in panels of frames in two orders with `options`:
/// the same positions and normals, bit for bit.
fn same_bits_alone_and_in_any_panel(options: MorphOptions) {
    let models = three_bars();
    let n = models[0].mesh.vertex_count();
    let ramp: Vec<f64> = (0..n).map(|v| v as f64 / n as f64).collect();
    let interp = interpolator(models, options);
    interp.prepare(&[(0, 1), (1, 2), (2, 0)]).unwrap();
    let specs = [
        FrameSpec::pair(0, 1, 0.3),
        FrameSpec::pair(1, 2, 0.6),
        FrameSpec {
            mix: Mix::Blend {
                weights: vec![0.2, 0.5, 0.3],
            },
            edit: None,
        },
        FrameSpec {
            mix: Mix::Pair {
                source: 2,
                target: 0,
                h: Transition::PerVertex(ramp),
            },
            edit: None,
        },
        FrameSpec::pair(0, 1, 0.9),
        FrameSpec {
            edit: Some(Edit {
                model: 2,
                weight: 0.5,
            }),
            ..FrameSpec::pair(0, 1, 0.4)
        },
        FrameSpec::pair(1, 2, 0.1),
    ];
    let alone: Vec<_> = specs
        .iter()
        .map(|s| {
            interp
                .frames_with_normals(std::slice::from_ref(s))
                .unwrap()
                .remove(0)
        })
        .collect();
    let mut shuffled: Vec<usize> = (0..specs.len()).rev().collect();
    shuffled.rotate_left(2);
    for order in [(0..specs.len()).collect::<Vec<_>>(), shuffled] {
        let batch: Vec<FrameSpec> = order.iter().map(|&i| specs[i].clone()).collect();
        let frames = interp.frames_with_normals(&batch).unwrap();
        for (&i, frame) in order.iter().zip(&frames) {
            assert_eq!(
                bits(&frame.positions),
                bits(&alone[i].positions),
                "spec {i}"
            );
            assert_eq!(
                bits(frame.normals.as_deref().unwrap()),
                bits(alone[i].normals.as_deref().unwrap()),
                "normals of spec {i}"
            );
        }
    }
}

#[test]
fn expected_normals_point_where_the_target_field_maps_the_face() {
    let models = three_bars();
    let interp = interpolator(models, MorphOptions::default());
    let faces = interp.models()[0].mesh.faces().to_vec();
    let g = interp.geometry().clone();
    assert!(!interp.pair(1, 2).singular_faces().is_empty());
    for (s, t, h) in [(0, 1, 0.35), (1, 2, 0.8), (0, 2, 1.0)] {
        let frame = interp
            .frames_with_normals(&[FrameSpec::pair(s, t, h)])
            .unwrap()
            .remove(0);
        let normals = frame.normals.unwrap();
        let pair = interp.pair(s, t);
        let source = interp.models()[s].mesh.positions();
        let target = interp.models()[t].mesh.positions();
        for (f, &tri) in faces.iter().enumerate() {
            let field = if pair.is_singular(f) {
                g.jacobian(f, tri, source) * (1.0 - h) + g.jacobian(f, tri, target) * h
            } else {
                pair.at(f, h) * g.jacobian(f, tri, source)
            };
            let n = g.normals()[f];
            let (t1, t2) = (
                n.any_orthonormal_vector(),
                n.cross(n.any_orthonormal_vector()),
            );
            let expected = (field * t1).cross(field * t2);
            let got = normals[f];
            let scale = expected.length().max(got.length());
            if scale == 0.0 {
                continue;
            }
            // The normals are kept to f32 precision.
            let (a, b) = (expected.normalize_or_zero(), got.normalize_or_zero());
            assert!(
                (a - b).length() < 1e-6,
                "face {f} of {s}→{t} at {h}: {got} against {expected}"
            );
            assert!(got.dot(expected) > 0.0);
        }
    }
}

#[test]
fn interpolator_is_send_and_sync() {
    fn check<T: Send + Sync>() {}
    check::<Interpolator>();
}

/// Reorders the vertices of a mesh: vertex `v` becomes `perm[v]`.
fn permute(mesh: &TriMesh, perm: &[u32]) -> TriMesh {
    let mut p = vec![DVec3::ZERO; mesh.vertex_count()];
    for (v, &to) in perm.iter().enumerate() {
        p[to as usize] = mesh.positions()[v];
    }
    let faces = mesh
        .faces()
        .iter()
        .map(|t| t.map(|v| perm[v as usize]))
        .collect();
    TriMesh::try_new(p, faces).unwrap()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, .. ProptestConfig::default() })]

    #[test]
    fn random_similarities_hit_the_closed_form(
        ax in -1.0..1.0f64, ay in -1.0..1.0f64, az in 0.1..1.0f64,
        theta in 0.0..3.0f64, s in 0.3..3.0f64,
        dx in -5.0..5.0f64, subdivisions in 0u32..3, which in 0usize..3,
    ) {
        let mesh = match which {
            0 => shapes::icosphere(subdivisions + 1),
            1 => shapes::bar(6 + 2 * subdivisions, 8, 0.3, 2.0, true),
            _ => shapes::torus(1.0, 0.3, 12 + 4 * subdivisions, 8),
        };
        let axis = DVec3::new(ax, ay, az).normalize();
        check_similarity(mesh, axis, theta, s, DVec3::new(dx, 1.0, -dx), 0);
    }

    #[test]
    fn the_pinned_vertex_does_not_matter(shift in 1u32..500, t in 0.0..1.0f64) {
        let (a, b) = bent_pair();
        let n = a.vertex_count() as u32;
        // A rotation of the vertex numbering makes another vertex the lowest, hence the pin.
        let perm: Vec<u32> = (0..n).map(|v| (v + shift) % n).collect();
        let base = interpolator(vec![model("a", a.clone()), model("b", b.clone())], MorphOptions::default());
        let other = interpolator(
            vec![model("a", permute(&a, &perm)), model("b", permute(&b, &perm))],
            MorphOptions::default(),
        );
        let f = base.frame(&FrameSpec::pair(0, 1, t)).unwrap().positions;
        let g = other.frame(&FrameSpec::pair(0, 1, t)).unwrap().positions;
        let diag = a.bbox_diagonal();
        for v in 0..n as usize {
            let d = (f[v] - g[perm[v] as usize]).length();
            prop_assert!(d <= 1e-9 * diag, "vertex {} differs by {}", v, d);
        }
    }

    #[test]
    fn random_stretch_fields_reproduce_the_target(seed in 0u64..1000) {
        // A smooth non-rigid deformation: end points must be exact whatever the deformation.
        let mesh = shapes::icosphere(2);
        let k = 0.1 + (seed % 7) as f64 * 0.1;
        let target = moved(&mesh, |p| {
            let r = exp_rotation(DVec3::Y * (k * p.y * 3.0));
            r * DVec3::new(p.x * (1.0 + k), p.y, p.z) + DMat3::IDENTITY * DVec3::splat(k)
        });
        let interp = interpolator(vec![model("a", mesh.clone()), model("b", target.clone())], MorphOptions::default());
        let f1 = interp.frame(&FrameSpec::pair(0, 1, 1.0)).unwrap();
        prop_assert!(max_dist(&f1.positions, target.positions()) <= 1e-9 * target.bbox_diagonal());
    }
}
