//! Rendering known meshes and checking what must come out.

use psi_mesh::{DVec3, TriMesh, bounds_of, shapes};
use psi_render::{Camera, CameraSettings, Frame, Projection, RenderError, Style, render, to_srgb8};

fn camera(
    azimuth_deg: f64,
    elevation_deg: f64,
    projection: Projection,
    size: u32,
    bounds: (DVec3, DVec3),
) -> Camera {
    let settings = CameraSettings {
        azimuth_deg,
        elevation_deg,
        projection,
        padding: 0.1,
        width: size,
        height: size,
    };
    Camera::try_new(&settings, bounds).unwrap()
}

fn draw(mesh: &TriMesh, camera: &Camera) -> Frame {
    render(mesh.positions(), mesh.faces(), camera, &Style::default()).unwrap()
}

fn alpha(frame: &Frame, x: u32, y: u32) -> f32 {
    frame.rgba[((y * frame.width + x) * 4 + 3) as usize]
}

#[test]
fn sphere_coverage_is_the_disc_area() {
    let sphere = shapes::icosphere(4);
    let unit_box = (DVec3::splat(-1.0), DVec3::splat(1.0));
    let size = 128;
    for style in [
        Style::default(),
        Style {
            supersampling: 4,
            ..Style::default()
        },
    ] {
        let cam = camera(30.0, 20.0, Projection::Orthographic, size, unit_box);
        let frame = render(sphere.positions(), sphere.faces(), &cam, &style).unwrap();
        // The framed sphere (radius √3, padded by 10 %) spans the image height.
        let pixel = 2.0 * 3f64.sqrt() * 1.1 / f64::from(size);
        let r = 1.0 / pixel;
        let covered: f64 = frame.rgba.chunks(4).map(|p| f64::from(p[3])).sum();
        let disc = std::f64::consts::PI * r * r;
        // Half a pixel around the rim, plus the polyhedron's inscribed silhouette (its edges
        // span about 4°, so its radius is short by at most 1 − cos 2°).
        let tolerance = std::f64::consts::PI * r + 2.0 * disc * (1.0 - 2f64.to_radians().cos());
        assert!(
            (covered - disc).abs() < tolerance,
            "covered {covered} px², disc {disc} px², tolerance {tolerance}"
        );
        // Much tighter in practice (seen: 0.2 % short, mostly the polyhedron's deficit).
        assert!((covered - disc).abs() < 0.005 * disc, "{covered} vs {disc}");
        assert_eq!(alpha(&frame, size / 2, size / 2), 1.0);
        for (x, y) in [(0, 0), (size - 1, 0), (0, size - 1), (size - 1, size - 1)] {
            assert_eq!(alpha(&frame, x, y), 0.0);
            assert_eq!(frame.depth[(y * size + x) as usize], f32::INFINITY);
            assert_eq!(&frame.rgba[((y * size + x) * 4) as usize..][..3], [0.0; 3]);
        }
        // The front of the sphere is one unit nearer than its centre.
        let centre_depth = f64::from(frame.depth[(size / 2 * size + size / 2) as usize]);
        let eye_to_centre = cam.eye().length();
        assert!(
            (centre_depth - (eye_to_centre - 1.0)).abs() < 2e-3,
            "{centre_depth}"
        );
    }
}

#[test]
fn depth_increases_away_from_the_camera_on_a_tilted_plane() {
    // A unit square centred on the origin, its top tilted 50° away from a camera on +z.
    let angle = -50f64.to_radians();
    let grid = shapes::grid(12, 12);
    let tilted: Vec<DVec3> = grid
        .positions()
        .iter()
        .map(|&p| shapes::rotate_x(p - DVec3::new(0.5, 0.5, 0.0), angle))
        .collect();
    let plane = grid.with_positions(tilted).unwrap();
    let bounds = plane.bounds().unwrap();
    let size = 96;
    let fov = 40.0;
    let cam = camera(
        0.0,
        0.0,
        Projection::Perspective { fov_y_deg: fov },
        size,
        bounds,
    );
    let frame = draw(&plane, &cam);
    let depth = |x: u32, y: u32| f64::from(frame.depth[(y * size + x) as usize]);
    let focal = 0.5 * f64::from(size) / (0.5 * fov.to_radians()).tan();
    let eye = cam.eye();
    let rows: Vec<u32> = (0..size)
        .filter(|&y| alpha(&frame, size / 2, y) == 1.0)
        .collect();
    assert!(
        rows.len() > size as usize / 4,
        "the plane covers too few rows"
    );
    for pair in rows.windows(2) {
        // Row 0 is the top: going up the image, the plane recedes.
        assert!(
            depth(size / 2, pair[0]) > depth(size / 2, pair[1]),
            "{pair:?}"
        );
    }
    for &y in &rows {
        // The nearest of the pixel's 2 × 2 samples is on the lower sample row, 3/4 down.
        let up = (0.5 * f64::from(size) - (f64::from(y) + 0.75)) / focal;
        // Ray from the eye (0, cy, ez) hits z = tan(angle) · y at depth d.
        let expected = (eye.z - angle.tan() * eye.y) / (1.0 + angle.tan() * up);
        for x in 0..size {
            if alpha(&frame, x, y) == 1.0 {
                let d = depth(x, y);
                // Snapping corners to 1/256 sample tilts the plane a little (seen: 8e-6).
                assert!(
                    (d - expected).abs() < 1e-4 * expected,
                    "{x} {y}: {d} vs {expected}"
                );
            }
        }
    }
}

#[test]
fn frames_of_a_turning_bar_differ_from_the_first() {
    let length = 2.0;
    let bar = shapes::bar(16, 32, 0.15, length, true);
    let frames: Vec<TriMesh> = (0..5)
        .map(|k| shapes::bend_bar(&bar, length, f64::from(k) * 25f64.to_radians()))
        .collect();
    let all: Vec<DVec3> = frames.iter().flat_map(|m| m.positions().to_vec()).collect();
    let cam = Camera::try_new(
        &CameraSettings {
            width: 96,
            height: 96,
            ..CameraSettings::default()
        },
        bounds_of(&all).unwrap(),
    )
    .unwrap();
    let images: Vec<Vec<u8>> = frames.iter().map(|m| to_srgb8(&draw(m, &cam))).collect();
    let differing =
        |a: &[u8], b: &[u8]| a.chunks(4).zip(b.chunks(4)).filter(|(p, q)| p != q).count();
    let mut last = 0;
    for image in &images[1..] {
        let d = differing(&images[0], image);
        assert!(
            d > 96 * 96 / 50 && d > last,
            "{d} pixels differ (previous {last})"
        );
        last = d;
    }
}

#[test]
fn the_same_input_gives_identical_buffers() {
    let torus = shapes::torus(1.0, 0.4, 40, 20);
    let twice: Vec<(Frame, Vec<u8>)> = (0..2)
        .map(|_| {
            let cam = camera(
                -35.0,
                50.0,
                Projection::Perspective { fov_y_deg: 35.0 },
                80,
                torus.bounds().unwrap(),
            );
            let frame = draw(&torus, &cam);
            let bytes = to_srgb8(&frame);
            (frame, bytes)
        })
        .collect();
    let bits = |v: &[f32]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(&twice[0].0.rgba), bits(&twice[1].0.rgba));
    assert_eq!(bits(&twice[0].0.depth), bits(&twice[1].0.depth));
    assert_eq!(twice[0].1, twice[1].1);
    assert!(twice[0].1.chunks(4).any(|p| p[3] == 255));
}

#[test]
fn back_faces_are_tinted_and_lit_like_front_faces() {
    let tri = TriMesh::try_new(vec![DVec3::ZERO, DVec3::X, DVec3::Y], vec![[0, 1, 2]]).unwrap();
    let bounds = tri.bounds().unwrap();
    let style = Style::default();
    let centre_colour = |azimuth: f64| {
        let cam = camera(azimuth, 0.0, Projection::Orthographic, 64, bounds);
        let frame = draw(&tri, &cam);
        let c = cam.project(DVec3::new(1.0, 1.0, 0.0) / 3.0).unwrap();
        let i = ((c.y as u32 * 64 + c.x as u32) * 4) as usize;
        assert_eq!(frame.rgba[i + 3], 1.0);
        glam::Vec3::from_slice(&frame.rgba[i..i + 3])
    };
    let front = centre_colour(0.0);
    let back = centre_colour(180.0);
    // The face turns its (flipped) normal to the viewer on both sides, and the lights follow
    // the camera, so only the colour changes.
    let key = style.key.direction.normalize().z * style.key.intensity;
    let fill = style.fill.direction.normalize().z * style.fill.intensity;
    let intensity = style.ambient + key.max(0.0) + fill.max(0.0);
    assert!(
        (front - style.front_color * intensity).abs().max_element() < 1e-5,
        "{front}"
    );
    assert!(
        (back - style.back_color * intensity).abs().max_element() < 1e-5,
        "{back}"
    );
    assert!((front - back).abs().max_element() > 0.1);
}

#[test]
fn shared_edges_leave_no_cracks() {
    // Many thin triangles meeting at odd positions: every pixel inside must be fully covered.
    let grid = shapes::grid(37, 23);
    let size = 101;
    let cam = camera(
        0.0,
        0.0,
        Projection::Orthographic,
        size,
        grid.bounds().unwrap(),
    );
    let frame = draw(&grid, &cam);
    let lo = cam.project(DVec3::new(0.0, 1.0, 0.0)).unwrap();
    let hi = cam.project(DVec3::new(1.0, 0.0, 0.0)).unwrap();
    let mut inside = 0;
    for y in (lo.y.ceil() as u32)..(hi.y.floor() as u32) {
        for x in (lo.x.ceil() as u32)..(hi.x.floor() as u32) {
            assert_eq!(alpha(&frame, x, y), 1.0, "pixel {x} {y}");
            inside += 1;
        }
    }
    assert!(inside > 60 * 60);
}

#[test]
fn invalid_input_is_reported() {
    let cam = camera(
        0.0,
        0.0,
        Projection::Orthographic,
        8,
        (DVec3::ZERO, DVec3::ONE),
    );
    let p = [DVec3::ZERO, DVec3::X, DVec3::Y];
    assert!(matches!(
        render(&p, &[[0, 1, 3]], &cam, &Style::default()),
        Err(RenderError::Mesh(_))
    ));
    let bad = Style {
        supersampling: 0,
        ..Style::default()
    };
    assert!(matches!(
        render(&p, &[[0, 1, 2]], &cam, &bad),
        Err(RenderError::InvalidSetting {
            name: "supersampling",
            ..
        })
    ));
}

#[test]
fn triangles_reaching_outside_the_view_are_clipped_or_skipped() {
    let unit_box = (DVec3::splat(-1.0), DVec3::splat(1.0));
    let persp = Projection::Perspective { fov_y_deg: 30.0 };
    let cam = camera(0.0, 0.0, persp, 32, unit_box);
    let mesh = |p: Vec<DVec3>| TriMesh::try_new(p, vec![[0, 1, 2]]).unwrap();
    // A triangle far larger than the view, in front of the camera: every pixel covered.
    let big = mesh(vec![
        DVec3::new(-30.0, -30.0, 0.0),
        DVec3::new(60.0, -30.0, 0.0),
        DVec3::new(-30.0, 60.0, 0.0),
    ]);
    let frame = draw(&big, &cam);
    assert!(frame.rgba.chunks(4).all(|p| p[3] == 1.0));
    // One corner behind the eye: skipped (documented), not drawn wrapped around.
    let behind = mesh(vec![
        DVec3::new(-1.0, -1.0, 0.0),
        DVec3::new(1.0, -1.0, 0.0),
        DVec3::new(0.0, 0.0, cam.eye().z + 1.0),
    ]);
    assert!(draw(&behind, &cam).rgba.iter().all(|&v| v == 0.0));
    // A corner beyond the guard band (2¹⁷ samples): skipped.
    let far = mesh(vec![
        DVec3::new(-1.0, -1.0, 0.0),
        DVec3::new(1e6, -1.0, 0.0),
        DVec3::new(0.0, 1.0, 0.0),
    ]);
    assert!(draw(&far, &cam).rgba.iter().all(|&v| v == 0.0));
}
