//! The interpolation core on real meshes made by others (`../shared/data`): end points are the
//! models to solver precision, with either model as the domain; a rigid motion of a real mesh
//! is interpolated as that motion; many components each get their pin.

use psi_mesh::{DVec3, TriMesh};
use psi_morph::rotation::exp_rotation;
use psi_morph::{FrameSpec, Interpolator, Model, MorphOptions};

use crate::util::data;

fn load(rel: &str) -> Option<TriMesh> {
    let path = data()?.join(rel);
    Some(
        psi_io::read_mesh(&path)
            .unwrap_or_else(|e| panic!("{e}"))
            .mesh,
    )
}

fn max_dist(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max)
}

fn models(a: &TriMesh, b: &TriMesh) -> Vec<Model> {
    vec![
        Model {
            name: "a".into(),
            mesh: a.clone(),
        },
        Model {
            name: "b".into(),
            mesh: b.clone(),
        },
    ]
}

/// Both end points of `a → b`, with each model as the domain, to 1e-9 of the diagonal.
fn check_end_points(a: &TriMesh, b: &TriMesh) {
    let diag = a.bbox_diagonal().max(b.bbox_diagonal());
    for domain in [0, 1] {
        let interp = Interpolator::new(
            models(a, b),
            &MorphOptions {
                domain,
                ..MorphOptions::default()
            },
        )
        .unwrap();
        let frames = interp
            .frames(&[
                FrameSpec::pair(0, 1, 0.0),
                FrameSpec::pair(0, 1, 0.5),
                FrameSpec::pair(0, 1, 1.0),
            ])
            .unwrap();
        let (e0, e1) = (
            max_dist(&frames[0].positions, a.positions()),
            max_dist(&frames[2].positions, b.positions()),
        );
        assert!(
            e0 <= 1e-9 * diag,
            "domain {domain}: t = 0 off by {e0:e} (diagonal {diag})"
        );
        assert!(
            e1 <= 1e-9 * diag,
            "domain {domain}: t = 1 off by {e1:e} (diagonal {diag})"
        );
        assert!(frames[1].positions.iter().all(|p| p.is_finite()));
    }
}

#[test]
fn end_points_on_real_pose_pairs() {
    for (a, b) in [
        ("dt-cat-poses/cat-reference.obj", "dt-cat-poses/cat-02.obj"),
        ("vlasic-crane/mesh_0000.obj", "vlasic-crane/mesh_0087.obj"),
        ("tosca-wolf/wolf0.off", "tosca-wolf/wolf2.off"),
        ("goast-finger/finger0.ply", "goast-finger/finger1.ply"),
    ] {
        let (Some(a), Some(b)) = (load(a), load(b)) else {
            return;
        };
        check_end_points(&a, &b);
    }
}

#[test]
fn end_points_with_many_components_and_quads() {
    // The raw ICT-FaceKit head: 56 components (eyes, teeth, …), quads fan-triangulated.
    let (Some(a), Some(b)) = (
        load("ict-facekit/generic_neutral_mesh.obj"),
        load("ict-facekit/jawOpen.obj"),
    ) else {
        return;
    };
    let interp = Interpolator::new(models(&a, &b), &MorphOptions::default()).unwrap();
    let solver = interp.solver().unwrap();
    assert!(solver.pins().len() >= 56, "{} pins", solver.pins().len());
    check_end_points(&a, &b);
}

#[test]
fn rigid_motion_of_a_real_mesh() {
    let Some(cat) = load("dt-cat-poses/cat-reference.obj") else {
        return;
    };
    let axis = DVec3::new(0.3, 1.0, -0.2).normalize();
    let theta = 2.6;
    let shift = DVec3::new(1.0, -2.0, 0.5);
    let moved = cat
        .with_positions(
            cat.positions()
                .iter()
                .map(|p| exp_rotation(axis * theta) * *p + shift)
                .collect(),
        )
        .unwrap();
    let interp = Interpolator::new(models(&cat, &moved), &MorphOptions::default()).unwrap();
    let mean = |p: &[DVec3]| p.iter().sum::<DVec3>() / p.len() as f64;
    let (c0, c1) = (mean(cat.positions()), mean(moved.positions()));
    let diag = cat.bbox_diagonal();
    for t in [0.25, 0.5, 0.75] {
        let frame = interp.frame(&FrameSpec::pair(0, 1, t)).unwrap();
        let r = exp_rotation(axis * (t * theta));
        let expect: Vec<DVec3> = cat
            .positions()
            .iter()
            .map(|p| r * (*p - c0) + c0.lerp(c1, t))
            .collect();
        let err = max_dist(&frame.positions, &expect);
        assert!(err <= 1e-9 * diag, "t = {t}: {err:e}");
    }
}
