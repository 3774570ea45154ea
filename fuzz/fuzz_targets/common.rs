//! Shared by the fuzz targets: read, and when the bytes are a valid mesh, check that writing
//! it and reading it back gives the same mesh and attributes.

use psi_io::{FileKind, PlyOptions, encode_mesh, read_mesh_from_bytes};

pub fn check(data: &[u8], kind: FileKind, name: &str) {
    let Ok(mesh) = read_mesh_from_bytes(data, Some(kind), name) else {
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
        .expect("a mesh that was read can be written");
        let again = read_mesh_from_bytes(&bytes, Some(out_kind), "again")
            .expect("what psi writes, psi reads");
        assert_eq!(again.mesh, mesh.mesh, "positions or faces changed");
        if out_kind == mesh.format.kind() {
            // Compared as text: carried NaNs are not equal to themselves.
            assert_eq!(
                format!("{:?}", again.attributes),
                format!("{:?}", mesh.attributes),
                "attributes changed"
            );
        }
    }
}
