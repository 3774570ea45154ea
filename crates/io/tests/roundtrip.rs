//! Round trips: read → write → read gives the same mesh and attributes; binary output is
//! bit-exact when written again; new shapes carry the reference's attributes.

use psi_io::{
    Attributes, Column, DVec3, ErrorKind, FileKind, Format, LoadedMesh, PlyOptions, TriMesh,
    encode_mesh, read_mesh, read_mesh_from_bytes, write_atomic, write_mesh, write_obj, write_ply,
};
use std::path::{Path, PathBuf};

fn good(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/corpus/good")
        .join(name)
}

fn encode(m: &LoadedMesh, kind: FileKind, options: PlyOptions) -> Vec<u8> {
    let mut out = Vec::new();
    encode_mesh(
        &mut out,
        kind,
        m.mesh.positions(),
        m.mesh.faces(),
        &m.attributes,
        options,
    )
    .unwrap();
    out
}

fn decode(bytes: &[u8], kind: FileKind) -> LoadedMesh {
    read_mesh_from_bytes(bytes, Some(kind), "<memory>").unwrap_or_else(|e| panic!("{e}"))
}

const PLY_OPTIONS: [PlyOptions; 4] = [
    PlyOptions {
        ascii: false,
        double: false,
    },
    PlyOptions {
        ascii: false,
        double: true,
    },
    PlyOptions {
        ascii: true,
        double: false,
    },
    PlyOptions {
        ascii: true,
        double: true,
    },
];

#[test]
fn ply_files_round_trip_in_every_encoding() {
    for name in ["attributes_ascii.ply", "double_le.ply", "float_be.ply"] {
        let original = read_mesh(good(name)).unwrap();
        let doubles = matches!(original.format, Format::PlyBinaryLittleEndian);
        for options in PLY_OPTIONS {
            if doubles && !options.double {
                continue; // float output of double input rounds: checked below
            }
            let bytes = encode(&original, FileKind::Ply, options);
            let again = decode(&bytes, FileKind::Ply);
            assert_eq!(again.mesh, original.mesh, "{name} {options:?}");
            assert_eq!(again.attributes, original.attributes, "{name} {options:?}");
            // Written again: the same bytes.
            assert_eq!(
                encode(&again, FileKind::Ply, options),
                bytes,
                "{name} {options:?}"
            );
        }
    }
}

#[test]
fn double_positions_written_as_float_round_to_f32() {
    let original = read_mesh(good("double_le.ply")).unwrap();
    let bytes = encode(&original, FileKind::Ply, PlyOptions::default());
    let again = decode(&bytes, FileKind::Ply);
    assert_eq!(again.format, Format::PlyBinaryLittleEndian);
    assert!(again.notes.iter().any(|n| n == "positions stored as float"));
    for (a, b) in again.mesh.positions().iter().zip(original.mesh.positions()) {
        assert_eq!(*a, b.as_vec3().as_dvec3());
    }
}

#[test]
fn ply_attributes_are_typed_columns_in_header_order() {
    let m = read_mesh(good("attributes_ascii.ply")).unwrap();
    let a = &m.attributes;
    let names: Vec<&str> = a
        .vertex_properties
        .iter()
        .map(|p| p.name.as_str())
        .collect();
    assert_eq!(
        names,
        ["red", "green", "blue", "alpha", "s", "t", "quality"]
    );
    assert_eq!(
        a.vertex_property("red").unwrap().values,
        Column::U8(vec![255, 0, 0, 10, 1])
    );
    assert_eq!(
        a.vertex_property("quality").unwrap().values,
        Column::F64(vec![0.5, 0.25, 0.125, 1e-300, -7.0])
    );
    assert!(a.has_normals);
    assert_eq!(a.comments, ["made by hand for psi", "obj_info test object"]);
    // The quad's flag goes to both of its triangles.
    assert_eq!(a.face_properties.len(), 1);
    assert_eq!(a.face_properties[0].values, Column::U8(vec![7, 7, 1, 2]));
    assert_eq!(m.mesh.faces(), [[0, 1, 2], [0, 2, 3], [0, 1, 4], [1, 2, 4]]);
    assert!(
        m.notes
            .iter()
            .any(|n| n.contains("element 'edge' (1 items) skipped"))
    );
    assert!(
        m.notes
            .iter()
            .any(|n| n.starts_with("1 polygons with more than 3 corners fan-triangulated"))
    );
    assert_eq!(a.vertex_uvs().unwrap()[2], [1.0, 1.0]);
    assert_eq!(a.vertex_colors_rgba8().unwrap()[3], [10, 20, 30, 40]);
}

#[test]
fn big_endian_and_odd_types_read_and_write_little_endian() {
    let m = read_mesh(good("float_be.ply")).unwrap();
    assert_eq!(m.format, Format::PlyBinaryBigEndian);
    assert_eq!(m.mesh.positions()[2], DVec3::new(0.0, 1.0, 0.5));
    assert_eq!(
        m.attributes.vertex_property("c").unwrap().values,
        Column::I8(vec![-3; 3])
    );
    assert!(m.notes.iter().any(|n| n.contains("'material'")));
    let le = read_mesh(good("double_le.ply")).unwrap();
    assert_eq!(le.mesh.faces(), [[0, 1, 2], [0, 2, 3], [0, 3, 1]]);
    assert_eq!(le.mesh.positions()[1].x, 1.0 / 3.0);
}

#[test]
fn obj_round_trip_keeps_uvs_groups_and_materials() {
    let original = read_mesh(good("cube_quads.obj")).unwrap();
    let a = &original.attributes;
    assert_eq!(original.mesh.vertex_count(), 8);
    assert_eq!(original.mesh.face_count(), 12);
    // Fan: (a,b,c),(a,c,d); the relative face is 2 3 7 6.
    assert_eq!(original.mesh.faces()[0], [0, 3, 2]);
    assert_eq!(original.mesh.faces()[1], [0, 2, 1]);
    assert_eq!(original.mesh.faces()[6], [1, 2, 6]);
    assert_eq!(original.mesh.faces()[7], [1, 6, 5]);
    let tc = a.texcoords.as_ref().unwrap();
    assert_eq!((tc.dim, tc.len()), (2, 4));
    assert_eq!(tc.corners[1], Some([0, 2, 1]));
    assert!(a.has_normals);
    let texts: Vec<(&str, usize)> = a
        .obj_statements
        .iter()
        .map(|s| (s.text.as_str(), s.before_face))
        .collect();
    assert_eq!(
        texts,
        [
            ("mtllib cube.mtl", 0),
            ("o Cube", 0),
            ("g bottom", 0),
            ("usemtl red", 0),
            ("s off", 0),
            ("g top", 2),
            ("usemtl blue", 4),
            ("g sides", 4)
        ]
    );
    assert_eq!(
        a.comments,
        ["A unit cube for psi's tests.", "Licence: CC0."]
    );
    assert!(
        original
            .notes
            .iter()
            .any(|n| n.contains("'l' statements skipped"))
    );

    let bytes = encode(&original, FileKind::Obj, PlyOptions::default());
    let again = decode(&bytes, FileKind::Obj);
    assert_eq!(again.mesh, original.mesh);
    assert_eq!(again.attributes, original.attributes);
    assert_eq!(encode(&again, FileKind::Obj, PlyOptions::default()), bytes);
}

#[test]
fn obj_vertex_colors_and_normal_only_corners_round_trip() {
    let original = read_mesh(good("tetra_colors.obj")).unwrap();
    assert_eq!(
        original.attributes.vertex_colors.as_ref().unwrap()[3],
        [0.5; 3]
    );
    assert!(original.attributes.texcoords.is_none());
    let bytes = encode(&original, FileKind::Obj, PlyOptions::default());
    let text = String::from_utf8(bytes.clone()).unwrap();
    // The reference's normal layout (one shared `vn`) is kept.
    assert!(text.contains("f 1//1 3//1 2//1"), "{text}");
    let again = decode(&bytes, FileKind::Obj);
    assert_eq!(again.mesh, original.mesh);
    assert_eq!(again.attributes, original.attributes);
}

#[test]
fn off_round_trips_and_fans_polygons() {
    let original = read_mesh(good("pyramid.off")).unwrap();
    assert_eq!(original.mesh.faces(), [[0, 3, 2], [0, 2, 1], [0, 1, 4]]);
    assert_eq!(original.attributes.comments, ["a square pyramid"]);
    assert!(
        original
            .notes
            .iter()
            .any(|n| n.contains("faces have values after"))
    );
    let again = decode(
        &encode(&original, FileKind::Off, PlyOptions::default()),
        FileKind::Off,
    );
    assert_eq!(again.mesh, original.mesh);
}

#[test]
fn vertex_order_is_kept_with_unreferenced_and_duplicate_vertices() {
    let text = "v 5 5 5\nv 0 0 0\nv 1 0 0\nv 0 0 0\nv 0 1 0\nv 9 9 9\nf 2 3 5\n";
    let m = read_mesh_from_bytes(text.as_bytes(), Some(FileKind::Obj), "a.obj").unwrap();
    assert_eq!(m.mesh.vertex_count(), 6);
    assert_eq!(m.mesh.positions()[0], DVec3::splat(5.0));
    assert_eq!(m.mesh.positions()[3], DVec3::ZERO);
    assert_eq!(m.mesh.faces(), [[1, 2, 4]]);
    for options in PLY_OPTIONS {
        let again = decode(&encode(&m, FileKind::Ply, options), FileKind::Ply);
        assert_eq!(again.mesh, m.mesh);
    }
}

/// Parses `nx ny nz` (or `vn`) triples from an ascii output.
fn normals_in(text: &str, kind: FileKind) -> Vec<DVec3> {
    match kind {
        FileKind::Obj => text
            .lines()
            .filter_map(|l| l.strip_prefix("vn "))
            .map(|l| {
                let v: Vec<f64> = l.split(' ').map(|t| t.parse().unwrap()).collect();
                DVec3::new(v[0], v[1], v[2])
            })
            .collect(),
        _ => {
            let body = text.split("end_header\n").nth(1).unwrap();
            body.lines()
                .take_while(|l| !l.starts_with("3 "))
                .map(|l| {
                    let v: Vec<f64> = l.split(' ').map(|t| t.parse().unwrap()).collect();
                    DVec3::new(v[3], v[4], v[5])
                })
                .collect()
        }
    }
}

#[test]
fn a_new_shape_gets_recomputed_normals_and_the_reference_attributes() {
    let reference = read_mesh(good("attributes_ascii.ply")).unwrap();
    // A new frame: the apex moved sideways, so its normals differ from the file's (0, 0, 1).
    let mut positions = reference.mesh.positions().to_vec();
    positions[4] = DVec3::new(2.0, 0.5, 0.3);
    let expected = TriMesh::try_new(positions.clone(), reference.mesh.faces().to_vec())
        .unwrap()
        .vertex_normals();
    let mut out = Vec::new();
    let options = PlyOptions {
        ascii: true,
        double: true,
    };
    encode_mesh(
        &mut out,
        FileKind::Ply,
        &positions,
        reference.mesh.faces(),
        &reference.attributes,
        options,
    )
    .unwrap();
    let text = String::from_utf8(out.clone()).unwrap();
    assert_eq!(normals_in(&text, FileKind::Ply), expected);
    let again = decode(&out, FileKind::Ply);
    assert_eq!(again.attributes, reference.attributes);
    assert_eq!(again.mesh.positions(), positions);

    // OBJ of the same shape: vt from the PLY s/t, vn recomputed.
    let mut out = Vec::new();
    encode_mesh(
        &mut out,
        FileKind::Obj,
        &positions,
        reference.mesh.faces(),
        &reference.attributes,
        options,
    )
    .unwrap();
    let text = String::from_utf8(out).unwrap();
    assert_eq!(normals_in(&text, FileKind::Obj), expected);
    assert_eq!(text.lines().filter(|l| l.starts_with("vt ")).count(), 5);
    assert!(text.contains("f 1/1/1 2/2/2 3/3/3"), "{text}");
}

#[test]
fn writers_go_through_files_atomically_and_refuse_mismatched_attributes() {
    let dir = tempfile::tempdir().unwrap();
    let reference = read_mesh(good("cube_quads.obj")).unwrap();
    let p = reference.mesh.positions();
    let f = reference.mesh.faces();
    let a = &reference.attributes;
    for name in ["out.ply", "out.obj", "out.off"] {
        write_mesh(dir.path().join(name), p, f, a, PlyOptions::default()).unwrap();
        let back = read_mesh(dir.path().join(name)).unwrap();
        assert_eq!(back.mesh, reference.mesh, "{name}");
    }
    // Attributes of another mesh: an error, and the existing file is untouched.
    let before = std::fs::read(dir.path().join("out.obj")).unwrap();
    let e = write_obj(dir.path().join("out.obj"), &p[..4], &f[..2], a).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Mismatch);
    let e = write_ply(
        dir.path().join("out.obj"),
        &[DVec3::ZERO, DVec3::X, DVec3::NAN],
        &[[0, 1, 2]],
        &Attributes::default(),
        PlyOptions::default(),
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::NonFinite);
    assert_eq!(std::fs::read(dir.path().join("out.obj")).unwrap(), before);
    let e = write_mesh(dir.path().join("out.stl"), p, f, a, PlyOptions::default()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::UnknownFormat);
    let names: Vec<String> = std::fs::read_dir(dir.path())
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    assert_eq!(names.len(), 3, "{names:?}");
}

#[test]
fn write_atomic_leaves_nothing_behind_on_error() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("metrics.csv");
    write_atomic(&path, |w| w.write_all(b"old\n")).unwrap();
    let e = write_atomic(&path, |w| {
        w.write_all(b"half a fi")?;
        Err(std::io::Error::other("disk on fire"))
    })
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
    assert!(e.to_string().contains("disk on fire"), "{e}");
    assert_eq!(std::fs::read(&path).unwrap(), b"old\n");
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let mode = std::fs::metadata(&path).unwrap().permissions().mode();
        assert_ne!(
            mode & 0o044,
            0,
            "mode {mode:o}: readable by others, as usual"
        );
    }
    // A destination folder that does not exist.
    let e = write_atomic(dir.path().join("no/such/dir/x.json"), |w| {
        w.write_all(b"{}")
    })
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
    assert!(e.to_string().contains("x.json"), "{e}");
}

#[test]
fn unknown_extension_is_decided_by_content() {
    let dir = tempfile::tempdir().unwrap();
    for (src, kind) in [
        ("attributes_ascii.ply", FileKind::Ply),
        ("cube_quads.obj", FileKind::Obj),
        ("pyramid.off", FileKind::Off),
    ] {
        let path = dir.path().join("mesh.data");
        std::fs::copy(good(src), &path).unwrap();
        let m = read_mesh(&path).unwrap();
        assert_eq!(m.format.kind(), kind);
    }
    // A PLY misnamed .obj is read as PLY, with a note.
    let path = dir.path().join("really_ply.obj");
    std::fs::copy(good("float_be.ply"), &path).unwrap();
    let m = read_mesh(&path).unwrap();
    assert_eq!(m.format, Format::PlyBinaryBigEndian);
    assert!(m.notes.iter().any(|n| n.contains("despite the .obj name")));
}

#[test]
fn obj_normal_layout_is_kept_and_values_recomputed() {
    // The cube has one normal per side (hard edges): turned, each `vn` turns with its side.
    let reference = read_mesh(good("cube_quads.obj")).unwrap();
    let layout = reference.attributes.normal_corners.as_ref().unwrap();
    assert_eq!(layout.count, 6);
    assert_eq!(layout.corners[0], Some([0, 0, 0]));
    assert_eq!(layout.corners[7], Some([3, 3, 3]));
    let turn = |p: DVec3| psi_mesh::shapes::rotate_x(p, 0.3);
    let positions: Vec<DVec3> = reference
        .mesh
        .positions()
        .iter()
        .map(|&p| turn(p))
        .collect();
    let mut out = Vec::new();
    encode_mesh(
        &mut out,
        FileKind::Obj,
        &positions,
        reference.mesh.faces(),
        &reference.attributes,
        PlyOptions::default(),
    )
    .unwrap();
    let text = String::from_utf8(out.clone()).unwrap();
    let sides = [
        DVec3::NEG_Z,
        DVec3::Z,
        DVec3::NEG_Y,
        DVec3::X,
        DVec3::Y,
        DVec3::NEG_X,
    ];
    let normals = normals_in(&text, FileKind::Obj);
    assert_eq!(normals.len(), 6);
    for (n, side) in normals.iter().zip(sides) {
        assert!((*n - turn(side)).length() < 1e-12, "{n} vs {side}");
    }
    assert!(text.contains("f 1/1/1 4/4/1 3/3/1"), "{text}");
    let again = decode(&out, FileKind::Obj);
    assert_eq!(again.attributes, reference.attributes);
}
