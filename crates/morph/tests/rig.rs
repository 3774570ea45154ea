//! Rig frames (`Mix::Rig`): the end points, agreement with a dense reference written here from
//! DESIGN.md's formulas, the blend they are a case of, independence from the panel, consistent
//! branches, validation, and the ICT-FaceKit rig's lower teeth (skipped without the data).

use std::path::PathBuf;

use glam::{DMat3, DVec3};
use nalgebra::{DMatrix, Matrix3, Rotation3, Vector3};
use psi_mesh::{TriMesh, shapes};
use psi_morph::branches::RotationBranch;
use psi_morph::{FrameSpec, Interpolator, Mix, Model, MorphError, MorphOptions};

fn model(name: &str, mesh: TriMesh) -> Model {
    Model {
        name: name.into(),
        mesh,
    }
}

fn rig_spec(weights: &[(usize, f64)]) -> FrameSpec {
    FrameSpec {
        mix: Mix::Rig {
            weights: weights.to_vec(),
        },
        edit: None,
    }
}

fn max_dist(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max)
}

/// A small rig: a capped bar, bent, twisted and bulged.
fn small_rig() -> Vec<Model> {
    let bar = shapes::bar(8, 12, 0.3, 3.0, true);
    let bent = shapes::bend_bar(&bar, 3.0, 1.2);
    let twisted = shapes::twist_bar(&bar, 3.0, 0.9);
    let bulged = bar
        .with_positions(
            bar.positions()
                .iter()
                .map(|p| {
                    let s = 1.0 + 0.4 * (-(p.x - 1.5).powi(2)).exp();
                    DVec3::new(p.x, s * p.y, s * p.z)
                })
                .collect(),
        )
        .unwrap();
    vec![
        model("base", bar),
        model("bent", bent),
        model("twisted", twisted),
        model("bulged", bulged),
    ]
}

#[test]
fn one_hot_weights_give_the_targets_and_zero_weights_the_base() {
    let models = small_rig();
    for rotation in [RotationBranch::Shortest, RotationBranch::Consistent] {
        let options = MorphOptions {
            rotation,
            ..MorphOptions::default()
        };
        let interp = Interpolator::new(models.clone(), &options).unwrap();
        interp.prepare_targets(&[1, 2, 3]).unwrap();
        let diag = models[0].mesh.bbox_diagonal();
        let mut specs = vec![rig_spec(&[]), rig_spec(&[(1, 0.0), (3, 0.0)])];
        specs.extend((1..4).map(|k| rig_spec(&[(k, 1.0)])));
        let frames = interp.frames(&specs).unwrap();
        for (frame, expected) in frames.iter().zip([0, 0, 1, 2, 3]) {
            let d = max_dist(&frame.positions, models[expected].mesh.positions());
            assert!(d <= 1e-9 * diag, "{rotation:?}, model {expected}: {d}");
            assert_eq!(frame.linear, models[expected].mesh.positions());
        }
    }
}

/// Per-face transform frame `[v2 − v1, v3 − v1, n]` of face `f` of `p`.
fn face_frame(p: &[DVec3], tri: [u32; 3]) -> Matrix3<f64> {
    let [a, b, c] = tri.map(|v| p[v as usize]);
    let n = (b - a).cross(c - a).normalize();
    let col = |v: DVec3| Vector3::new(v.x, v.y, v.z);
    Matrix3::from_columns(&[col(b - a), col(c - a), col(n)])
}

/// A rig frame computed directly from DESIGN.md §1, densely: per face the polar decomposition
/// of base → target by SVD, `G = exp(Σ w ω)(I + Σ w (S − I)) J(V_0)`, the normal equations
/// `Σ_T A_T ‖J_T(X) − G_T‖²` assembled vertex by vertex, vertex 0 pinned, solved by LU, and the
/// result placed at the linear rig's barycenter.
fn reference_frame(models: &[Model], weights: &[(usize, f64)]) -> Vec<DVec3> {
    let base = models[0].mesh.positions();
    let faces = models[0].mesh.faces();
    let n = base.len();
    let mut l = DMatrix::<f64>::zeros(n, n);
    let mut b = DMatrix::<f64>::zeros(n, 3);
    for &tri in faces {
        let [p0, p1, p2] = tri.map(|v| base[v as usize]);
        let cross = (p1 - p0).cross(p2 - p0);
        let area = 0.5 * cross.length();
        let normal = cross / (2.0 * area);
        let corners = [p0, p1, p2];
        let grads: Vec<DVec3> = (0..3)
            .map(|c| normal.cross(corners[(c + 2) % 3] - corners[(c + 1) % 3]) / (2.0 * area))
            .collect();
        let jacobian = (0..3).fold(DMat3::ZERO, |j, c| {
            j + DMat3::from_cols(
                grads[c] * corners[c].x,
                grads[c] * corners[c].y,
                grads[c] * corners[c].z,
            )
            .transpose()
        });
        let mut omega = Vector3::zeros();
        let mut stretch = Matrix3::identity();
        for &(k, w) in weights {
            let h = face_frame(models[k].mesh.positions(), tri)
                * face_frame(base, tri).try_inverse().unwrap();
            let svd = h.svd(true, true);
            let (u, v_t) = (svd.u.unwrap(), svd.v_t.unwrap());
            let r = u * v_t;
            let s = v_t.transpose() * Matrix3::from_diagonal(&svd.singular_values) * v_t;
            omega += w * Rotation3::from_matrix_unchecked(r).scaled_axis();
            stretch += w * (s - Matrix3::identity());
        }
        let m = Rotation3::new(omega).into_inner() * stretch;
        let m = DMat3::from_cols_array(m.as_slice().try_into().unwrap());
        let g = m * jacobian;
        for c in 0..3 {
            let i = tri[c] as usize;
            for d in 0..3 {
                l[(i, tri[d] as usize)] += area * grads[c].dot(grads[d]);
            }
            let rhs = g * grads[c] * area;
            for a in 0..3 {
                b[(i, a)] += rhs[a];
            }
        }
    }
    let free = l.view((1, 1), (n - 1, n - 1)).into_owned();
    let x = free
        .lu()
        .solve(&b.view((1, 0), (n - 1, 3)).into_owned())
        .unwrap();
    let mut positions: Vec<DVec3> = std::iter::once(DVec3::ZERO)
        .chain((0..n - 1).map(|i| DVec3::new(x[(i, 0)], x[(i, 1)], x[(i, 2)])))
        .collect();
    let linear: DVec3 = (0..n)
        .map(|v| {
            weights.iter().fold(base[v], |p, &(k, w)| {
                p + w * (models[k].mesh.positions()[v] - base[v])
            })
        })
        .sum::<DVec3>()
        / n as f64;
    let shift = linear - positions.iter().sum::<DVec3>() / n as f64;
    positions.iter_mut().for_each(|p| *p += shift);
    positions
}

#[test]
fn a_rig_frame_agrees_with_a_dense_reference() {
    let models = small_rig();
    let interp = Interpolator::new(models.clone(), &MorphOptions::default()).unwrap();
    let diag = models[0].mesh.bbox_diagonal();
    // Weights that do not sum to 1, one beyond 1 and one negative.
    for weights in [
        vec![(1, 0.4), (2, 0.7)],
        vec![(3, 1.3), (1, -0.25), (2, 0.5)],
    ] {
        let ours = interp.frame(&rig_spec(&weights)).unwrap();
        let reference = reference_frame(&models, &weights);
        let d = max_dist(&ours.positions, &reference);
        assert!(d <= 1e-8 * diag, "{weights:?}: {d} of a diagonal {diag}");
    }
}

#[test]
fn a_rig_frame_is_the_blend_with_the_base_weight_one_minus_the_sum() {
    let models = small_rig();
    let interp = Interpolator::new(models, &MorphOptions::default()).unwrap();
    let rig = rig_spec(&[(2, 0.6), (1, 0.3)]);
    let blend = FrameSpec {
        mix: Mix::Blend {
            weights: vec![1.0 - (0.6 + 0.3), 0.3, 0.6, 0.0],
        },
        edit: None,
    };
    let (a, b) = (interp.frame(&rig).unwrap(), interp.frame(&blend).unwrap());
    assert_eq!(a.positions, b.positions);
}

#[test]
fn a_rig_frame_has_the_same_bits_alone_and_in_any_panel() {
    let models = small_rig();
    let interp = Interpolator::new(models, &MorphOptions::default()).unwrap();
    let frame = rig_spec(&[(1, 0.35), (3, 0.8)]);
    let alone = interp.frame(&frame).unwrap();
    let panel = [
        rig_spec(&[(2, 1.0), (3, -0.4)]),
        frame.clone(),
        FrameSpec::pair(0, 2, 0.5),
        rig_spec(&[(1, 0.2), (2, 0.2), (3, 0.2)]),
    ];
    let together = interp.frames(&panel).unwrap();
    assert_eq!(alone.positions, together[1].positions);
    assert_eq!(alone.linear, together[1].linear);
}

/// Rig frames in a call of more than one panel, whose right-hand sides are assembled up to
/// `FRAMES_PER_GROUP` at a time (four panels together, then one of what is left), have the
/// bits each has alone: positions, linear blends and expected normals.
#[test]
fn rig_frames_assembled_panels_together_have_the_bits_of_each_alone() {
    let interp = Interpolator::new(small_rig(), &MorphOptions::default()).unwrap();
    let count = psi_morph::FRAMES_PER_GROUP + 3;
    let specs: Vec<FrameSpec> = (0..count)
        .map(|i| {
            let t = (i + 1) as f64 / count as f64;
            rig_spec(&[(1, t), (2, 1.0 - t), (3, 0.5 * t - 0.2)])
        })
        .collect();
    let bits = |p: &[DVec3]| -> Vec<[u64; 3]> {
        p.iter().map(|p| p.to_array().map(f64::to_bits)).collect()
    };
    let together = interp.frames_with_normals(&specs).unwrap();
    assert_eq!(together.len(), count);
    for (i, (spec, frame)) in specs.iter().zip(&together).enumerate() {
        let alone = interp
            .frames_with_normals(std::slice::from_ref(spec))
            .unwrap()
            .remove(0);
        assert_eq!(bits(&alone.positions), bits(&frame.positions), "frame {i}");
        assert_eq!(bits(&alone.linear), bits(&frame.linear), "frame {i}");
        let normals = |f: &psi_morph::Frame| bits(f.normals.as_deref().unwrap());
        assert_eq!(normals(&alone), normals(frame), "frame {i}");
    }
}

#[test]
fn rig_frames_name_what_does_not_fit() {
    let interp = Interpolator::new(small_rig(), &MorphOptions::default()).unwrap();
    assert_eq!(
        interp.frame(&rig_spec(&[(0, 0.5)])).unwrap_err(),
        MorphError::RigBase
    );
    assert_eq!(
        interp.frame(&rig_spec(&[(1, 0.5), (1, 0.2)])).unwrap_err(),
        MorphError::RepeatedTarget { index: 1 }
    );
    assert!(matches!(
        interp.frame(&rig_spec(&[(4, 0.5)])),
        Err(MorphError::NoSuchModel { index: 4, .. })
    ));
    assert!(matches!(
        interp.frame(&rig_spec(&[(2, f64::NAN)])),
        Err(MorphError::NonFiniteInput { .. })
    ));
}

fn rig_data() -> Option<PathBuf> {
    let folder = psi_testdata::location().join("ict-facekit-rig");
    folder.join("jawOpen.obj").is_file().then_some(folder)
}

/// The lower teeth of ICT-FaceKit's rig, one face list per tooth: its connected components (by
/// shared vertices) within the vertex range 19247..=21450 of its README.
fn lower_teeth(mesh: &TriMesh) -> Vec<Vec<[u32; 3]>> {
    let range = 19_247..=21_450;
    let mut parent: Vec<u32> = (0..mesh.vertex_count() as u32).collect();
    fn root(parent: &mut [u32], mut v: u32) -> u32 {
        while parent[v as usize] != v {
            parent[v as usize] = parent[parent[v as usize] as usize];
            v = parent[v as usize];
        }
        v
    }
    for &[a, b, c] in mesh.faces() {
        for (x, y) in [(a, b), (b, c)] {
            let (rx, ry) = (root(&mut parent, x), root(&mut parent, y));
            parent[rx as usize] = ry;
        }
    }
    let mut teeth: std::collections::BTreeMap<u32, Vec<[u32; 3]>> = Default::default();
    for &f in mesh.faces() {
        if f.iter().any(|v| range.contains(v)) {
            assert!(
                f.iter().all(|v| range.contains(v)),
                "a tooth leaves the range"
            );
            teeth.entry(root(&mut parent, f[0])).or_default().push(f);
        }
    }
    teeth.into_values().collect()
}

/// Total volume of closed components, each measured about its own centroid.
fn volume(p: &[DVec3], components: &[Vec<[u32; 3]>]) -> f64 {
    let mut total = 0.0;
    for faces in components {
        let c = faces.iter().map(|f| p[f[0] as usize]).sum::<DVec3>() / faces.len() as f64;
        for &[a, b, d] in faces {
            let [a, b, d] = [a, b, d].map(|v| p[v as usize] - c);
            total += a.dot(b.cross(d)) / 6.0;
        }
    }
    total
}

/// The lower teeth of ICT-FaceKit's rig (16 components, one per tooth) turn about 25° with
/// jawOpen, and the target's teeth are 1.2 % smaller than the neutral's. The rig frame at
/// weight 0.5 has the volume halfway between the two within 0.5 % (0.6 % below the neutral's);
/// the linear rig loses about 5 % more. About 3 s in a debug build (two 26,719
/// vertex meshes read and factored).
#[test]
fn the_lower_teeth_keep_their_volume_at_half_jaw_open() {
    let Some(folder) = rig_data() else {
        eprintln!("skipped: no ICT-FaceKit rig at ../shared/data/ict-facekit-rig or $PSI_DATA");
        return;
    };
    let read = |name: &str| {
        psi_io::read_mesh(folder.join(format!("{name}.obj")))
            .unwrap()
            .mesh
    };
    let (neutral, jaw) = (read("generic_neutral_mesh"), read("jawOpen"));
    let teeth = lower_teeth(&neutral);
    let before = volume(neutral.positions(), &teeth);
    let target = volume(jaw.positions(), &teeth) / before;
    let interp = Interpolator::new(
        vec![model("neutral", neutral), model("jawOpen", jaw)],
        &MorphOptions::default(),
    )
    .unwrap();
    let frame = interp.frame(&rig_spec(&[(1, 0.5)])).unwrap();
    let poisson = volume(&frame.positions, &teeth) / before;
    let linear = volume(&frame.linear, &teeth) / before;
    eprintln!(
        "lower teeth ({} components) at jawOpen 0.5: Poisson rig {poisson:.4}, linear rig {linear:.4} of the neutral's volume (jawOpen itself {target:.4})",
        teeth.len()
    );
    // The jawOpen target's own teeth are 1.2 % smaller than the neutral's; halfway, a rig that
    // keeps what turns has the volume halfway between the two.
    let halfway = 0.5 * (1.0 + target);
    assert!(
        (poisson / halfway - 1.0).abs() <= 0.005,
        "{poisson} against {halfway}"
    );
    assert!(linear / halfway < 0.97, "{linear}");
}
