//! The corpus of broken files in `tests/corpus/bad`: each is rejected with the kind its name
//! starts with (`index_out_of_range__obj_zero.obj`), a location, and no panic.

use psi_io::{ErrorKind, FileKind, Location, read_mesh, read_mesh_from_bytes};
use std::path::{Path, PathBuf};

fn kind_named(name: &str) -> ErrorKind {
    match name {
        "unknown_format" => ErrorKind::UnknownFormat,
        "missing_end_header" => ErrorKind::MissingEndHeader,
        "bad_header" => ErrorKind::BadHeader,
        "unsupported" => ErrorKind::Unsupported,
        "truncated" => ErrorKind::Truncated,
        "count_too_large" => ErrorKind::CountTooLarge,
        "index_out_of_range" => ErrorKind::IndexOutOfRange,
        "too_few_corners" => ErrorKind::TooFewCorners,
        "repeated_corner" => ErrorKind::RepeatedCorner,
        "non_finite" => ErrorKind::NonFinite,
        "missing_coordinate" => ErrorKind::MissingCoordinate,
        "bad_number" => ErrorKind::BadNumber,
        "syntax" => ErrorKind::Syntax,
        "empty" => ErrorKind::Empty,
        other => panic!("corpus file with unknown kind prefix '{other}'"),
    }
}

fn corpus() -> Vec<PathBuf> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus/bad");
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    files
}

#[test]
fn every_corpus_file_fails_with_its_kind_and_a_location() {
    let files = corpus();
    assert!(files.len() >= 20, "only {} corpus files", files.len());
    for file in &files {
        let name = file.file_name().unwrap().to_str().unwrap();
        let (prefix, _) = name.split_once("__").unwrap();
        let expected = kind_named(prefix);
        let err = match read_mesh(file) {
            Ok(m) => panic!("{name}: read without error: {:?}", m.notes),
            Err(e) => e,
        };
        assert_eq!(err.kind(), expected, "{name}: {err}");
        let shown = err.to_string();
        assert!(shown.starts_with(&file.display().to_string()), "{shown}");
        let needs_location = !matches!(
            expected,
            ErrorKind::UnknownFormat | ErrorKind::Empty | ErrorKind::BadHeader
        ) || name.ends_with("unknown_type.ply");
        if needs_location {
            assert!(err.location().is_some(), "{name}: no location in '{shown}'");
        }
        // Binary PLY errors in the data name the element, text errors the line.
        if let Some(loc) = err.location() {
            let binary = std::fs::read(file)
                .unwrap()
                .windows(6)
                .any(|w| w == b"binary");
            if binary && matches!(expected, ErrorKind::Truncated | ErrorKind::TooFewCorners) {
                assert!(matches!(loc, Location::Element { .. }), "{name}: {shown}");
            }
        }
    }
}

#[test]
fn messages_say_file_line_element_and_value() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus/bad");
    let msg = |name: &str| {
        let path = dir.join(name);
        let e = read_mesh(&path).unwrap_err();
        let shown = e.to_string();
        shown
            .strip_prefix(&format!("{}: ", path.display()))
            .unwrap()
            .to_owned()
    };
    assert_eq!(
        msg("bad_number__ascii_coordinate.ply"),
        "line 11: vertex 1: \"1.0e\" is not a number"
    );
    assert_eq!(
        msg("index_out_of_range__binary_be.ply"),
        "face 1: vertex index 5 out of range (3 vertices) (at byte 215)"
    );
    assert_eq!(
        msg("too_few_corners__obj.obj"),
        "line 4: a face with 2 corners (at least 3 needed)"
    );
    assert_eq!(
        msg("index_out_of_range__obj_relative.obj"),
        "line 4: relative vertex index -4, but only 3 precede it"
    );
    assert_eq!(
        msg("truncated__off_vertices.off"),
        "line 5: the file ends after 2 of 3 vertices"
    );
    assert_eq!(
        msg("bad_number__uchar_out_of_range.ply"),
        "line 12: vertex 1: \"300\" is not a valid uchar"
    );
    assert!(
        msg("count_too_large__binary_vertices.ply")
            .starts_with("line 3: element 'vertex' claims 4000000000 items")
    );
}

#[test]
fn huge_counts_are_rejected_before_allocating() {
    // A header that claims 2^62 faces in a file of 200 bytes: an allocation that followed the
    // claim would abort the process, not return an error.
    let mut bytes = b"ply\nformat binary_little_endian 1.0\nelement vertex 3\nproperty float x\nproperty float y\nproperty float z\nelement face 4611686018427387904\nproperty list uchar int vertex_indices\nend_header\n".to_vec();
    bytes.extend([0u8; 36]);
    let e = read_mesh_from_bytes(&bytes, Some(FileKind::Ply), "huge.ply").unwrap_err();
    assert_eq!(e.kind(), ErrorKind::CountTooLarge);
    let e = read_mesh_from_bytes(
        b"OFF\n4000000000 4000000000 0\n",
        Some(FileKind::Off),
        "huge.off",
    )
    .unwrap_err();
    assert_eq!(e.kind(), ErrorKind::CountTooLarge);
}

#[test]
fn every_prefix_of_a_valid_file_fails_cleanly_or_loads() {
    // Cutting a file anywhere must give an error (or, at a line boundary, a smaller valid
    // file), never a panic.
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus/good");
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let bytes = std::fs::read(&path).unwrap();
        let kind = FileKind::from_path(&path);
        for cut in 0..bytes.len() {
            let _ = read_mesh_from_bytes(&bytes[..cut], kind, &path);
        }
    }
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = read_mesh("/nonexistent/psi/cat.ply").unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
    assert!(
        e.to_string()
            .starts_with("/nonexistent/psi/cat.ply: cannot read")
    );
}
