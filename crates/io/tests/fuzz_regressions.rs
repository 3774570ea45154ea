//! Inputs the fuzz targets found (`tests/corpus/fuzz`) and the valid corpus, put through the
//! fuzz targets' check: read; if valid, write as PLY and OBJ, read back, compare.

use psi_io::{FileKind, PlyOptions, encode_mesh, read_mesh_from_bytes};
use std::path::Path;

fn check(data: &[u8], kind: Option<FileKind>, name: &Path) {
    let Ok(mesh) = read_mesh_from_bytes(data, kind, name) else {
        return;
    };
    let options = PlyOptions {
        ascii: false,
        double: true,
    };
    for out_kind in [FileKind::Ply, FileKind::Obj] {
        let mut bytes = Vec::new();
        encode_mesh(
            &mut bytes,
            out_kind,
            mesh.mesh.positions(),
            mesh.mesh.faces(),
            &mesh.attributes,
            options,
        )
        .unwrap_or_else(|e| panic!("{}: cannot write what was read: {e}", name.display()));
        let again = read_mesh_from_bytes(&bytes, Some(out_kind), "again")
            .unwrap_or_else(|e| panic!("{}: cannot read what was written: {e}", name.display()));
        assert_eq!(again.mesh, mesh.mesh, "{}", name.display());
        if out_kind == mesh.format.kind() {
            assert_eq!(
                format!("{:?}", again.attributes),
                format!("{:?}", mesh.attributes),
                "{}",
                name.display()
            );
        }
    }
}

#[test]
fn fuzz_findings_and_valid_corpus_round_trip() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/corpus");
    let mut n = 0;
    for dir in ["fuzz", "good"] {
        for entry in std::fs::read_dir(root.join(dir)).unwrap() {
            let path = entry.unwrap().path();
            let data = std::fs::read(&path).unwrap();
            check(&data, FileKind::from_path(&path), &path);
            n += 1;
        }
    }
    assert!(n >= 7);
}
