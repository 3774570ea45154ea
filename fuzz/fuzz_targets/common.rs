//! The check of the fuzz targets, shared with psi-io's `tests/fuzz_regressions.rs`: read, and
//! when the bytes are a valid mesh, check that writing it (PLY and OBJ) and reading it back
//! gives the same mesh and attributes.

use psi_io::{FileKind, PlyOptions, encode_mesh, read_mesh_from_bytes};
use std::path::Path;

/// Reads `data` as `kind` (by content when `None`); panics if a valid mesh does not survive
/// a write and a read.
pub fn check(data: &[u8], kind: Option<FileKind>, name: &Path) {
    let Ok(mesh) = read_mesh_from_bytes(data, kind, name) else {
        return;
    };
    // PLY in double precision keeps every position bit; OBJ and OFF print shortest digits.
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
        assert_eq!(
            again.mesh,
            mesh.mesh,
            "{}: positions or faces changed",
            name.display()
        );
        if out_kind == mesh.format.kind() {
            // Compared as text: carried NaNs are not equal to themselves.
            assert_eq!(
                format!("{:?}", again.attributes),
                format!("{:?}", mesh.attributes),
                "{}: attributes changed",
                name.display()
            );
        }
    }
}
