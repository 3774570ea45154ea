//! Rig runs from a take: rows give the frames (one-hot rows the targets, a zero row the base),
//! the mapping's warnings are given once, the manifest names the take with its hash, a bad take
//! writes nothing, and an edited take writes again only the frames whose rows changed.

mod common;

use std::path::{Path, PathBuf};

use psi_pipeline::{Silent, prepare};

const CONFIG: &str = r#"
[models]
straight = "straight.ply"
bent = "bent.ply"
bulged = "bulged.ply"

[sequence]
mode = "rig"
curves = "take.csv"

[output]
dir = "out"
precision = "double"
metrics = false
"#;

const TAKE: &str = "frame,Bent,bulged,HeadYaw,Extra\n\
    0,0,0,0.1,1\n\
    1,1,0,0.1,1\n\
    2,0,1,0.1,1\n\
    3,0.4,0.7,0.1,1\n\
    4,1.2,-0.3,0.1,1\n";

fn setup(dir: &Path, take: &str) -> PathBuf {
    common::copy_bar_meshes(dir);
    std::fs::write(dir.join("take.csv"), take).unwrap();
    let config = dir.join("run.toml");
    std::fs::write(&config, CONFIG).unwrap();
    config
}

fn positions(path: &Path) -> Vec<psi_mesh::DVec3> {
    psi_io::read_mesh(path).unwrap().mesh.positions().to_vec()
}

#[test]
fn rows_are_frames_and_one_hot_rows_are_the_targets() {
    let dir = tempfile::tempdir().unwrap();
    let config = setup(dir.path(), TAKE);
    let plan = psi_config::load(&config).unwrap().plan;
    assert_eq!(plan.sequence.frames, 5);
    let session = prepare(&plan, 2).unwrap();
    // The mapping's warnings, each naming every column or target once.
    let warnings: Vec<&String> = session
        .warnings
        .iter()
        .filter(|w| w.contains("drive no target") || w.contains("driven by no column"))
        .collect();
    assert_eq!(warnings.len(), 1, "{:?}", session.warnings);
    assert!(warnings[0].contains("Extra"), "{warnings:?}");
    session
        .run(&Default::default(), 2, CONFIG, &Silent)
        .unwrap();
    let frames = dir.path().join("out/frames");
    let base = positions(&dir.path().join("straight.ply"));
    let diag = psi_mesh::bounds_of(&base).map_or(1.0, |(a, b)| (b - a).length());
    for (frame, model) in [(0, "straight"), (1, "bent"), (2, "bulged")] {
        let got = positions(&frames.join(format!("{frame:04}.ply")));
        let expected = positions(&dir.path().join(format!("{model}.ply")));
        let d = got
            .iter()
            .zip(&expected)
            .map(|(a, b)| (*a - *b).length())
            .fold(0.0, f64::max);
        assert!(d <= 1e-9 * diag, "frame {frame} against {model}: {d}");
    }
    // The manifest names the take the frames were read from, with its hash.
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("out/manifest.json")).unwrap())
            .unwrap();
    let curves = &manifest["curves"];
    assert_eq!(
        curves["blake3"].as_str(),
        Some(blake3::hash(TAKE.as_bytes()).to_hex().as_str()),
        "{manifest}"
    );
    assert!(
        curves["path"]
            .as_str()
            .is_some_and(|p| p.ends_with("take.csv")),
        "{manifest}"
    );
}

#[test]
fn a_bad_cell_stops_the_run_before_anything_is_written() {
    let dir = tempfile::tempdir().unwrap();
    let config = setup(dir.path(), &TAKE.replace("3,0.4,0.7", "3,0.4,oops"));
    let error = psi_config::load(&config).unwrap_err().to_string();
    assert!(
        error.contains("take.csv:5: row 4, column bulged: \"oops\" is not a number"),
        "{error}"
    );
    assert!(!dir.path().join("out").exists());
}

#[test]
fn an_edited_row_rewrites_only_its_frame() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let config = setup(a.path(), TAKE);
    let plan = psi_config::load(&config).unwrap().plan;
    let session = prepare(&plan, 2).unwrap();
    session
        .run(&Default::default(), 2, CONFIG, &Silent)
        .unwrap();

    // Row 3 changes; row 2 is written differently but holds the same weights.
    let edited = TAKE
        .replace("3,0.4,0.7", "3,0.5,0.7")
        .replace("2,0,1,0.1", "2,0.0,1.000,0.2");
    std::fs::write(a.path().join("take.csv"), &edited).unwrap();
    let plan = psi_config::load(&config).unwrap().plan;
    let update = session.update(&plan, 2).map_err(|b| b.1).unwrap();
    assert!(!update.plan_changed);
    assert_eq!(update.frames, vec![3]);
    assert_eq!(update.changed, vec![a.path().join("take.csv")]);
    update
        .session
        .run_frames(&update.frames, 2, CONFIG, &Silent)
        .unwrap();

    // The same frame from a fresh run on the edited take.
    let fresh_config = setup(b.path(), &edited);
    let plan = psi_config::load(&fresh_config).unwrap().plan;
    prepare(&plan, 1)
        .unwrap()
        .run(&Default::default(), 1, CONFIG, &Silent)
        .unwrap();
    for frame in 0..5 {
        let name = format!("out/frames/{frame:04}.ply");
        assert_eq!(
            std::fs::read(a.path().join(&name)).unwrap(),
            std::fs::read(b.path().join(&name)).unwrap(),
            "{name}"
        );
    }
    // The updated folder's manifest names the edited take.
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(a.path().join("out/manifest.json")).unwrap())
            .unwrap();
    assert_eq!(
        manifest["curves"]["blake3"].as_str(),
        Some(blake3::hash(edited.as_bytes()).to_hex().as_str()),
        "{manifest}"
    );
}
