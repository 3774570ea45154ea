//! `psi_pipeline::check`: the report `psi check` prints, as data.

use std::path::{Path, PathBuf};

fn bar(name: &str) -> (String, PathBuf) {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs/meshes/bar")
        .join(name);
    (name.to_string(), path)
}

#[test]
fn corresponding_models_get_their_range() {
    let report = psi_pipeline::check(&[bar("straight.ply"), bar("bent.ply")]).unwrap();
    assert_eq!(report.meshes.len(), 2);
    let straight = &report.meshes[0];
    assert_eq!((straight.vertices, straight.faces), (1466, 2928));
    assert_eq!((straight.components, straight.boundary_loops), (1, 0));
    assert!(
        straight.report.contains("vertices: 1466"),
        "{}",
        straight.report
    );
    assert!(report.mismatches.is_empty());
    let models = report.models.as_ref().unwrap();
    // Bending keeps the bar's volume; the bent bar is the more distorted one.
    assert!((models.volume[0] - 1.0).abs() < 1e-3 && (models.volume[1] - 1.0).abs() < 1e-3);
    assert_eq!(models.most_distorted, "bent.ply");
    assert!(models.distortion_max > 0.0);
    assert!(
        report.turns.is_empty(),
        "a 150° bend turns no face beyond 170°"
    );
    let json = serde_json::to_value(&report).unwrap();
    assert_eq!(json["meshes"][1]["faces"], 2928);
    assert_eq!(json["models"]["most_distorted"], "bent.ply");
}

#[test]
fn a_mesh_that_does_not_correspond_is_reported() {
    let dir = tempfile::tempdir().unwrap();
    let other = dir.path().join("grid.ply");
    let grid = psi_mesh::shapes::grid(3, 3);
    psi_io::write_ply(
        &other,
        grid.positions(),
        grid.faces(),
        &Default::default(),
        Default::default(),
    )
    .unwrap();
    let report = psi_pipeline::check(&[bar("straight.ply"), ("grid".into(), other)]).unwrap();
    assert_eq!(report.mismatches.len(), 1);
    assert!(
        report.mismatches[0].contains("does not correspond"),
        "{}",
        report.mismatches[0]
    );
    assert!(report.models.is_none() && report.turns.is_empty());
    let missing = psi_pipeline::check(&[bar("straight.ply"), bar("missing.ply")]);
    assert!(missing.unwrap_err().is_user_error());
}
