//! A session updated after an input changed writes again only the frames that read it, and
//! ends with the same files as a fresh run on the new inputs.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use psi_pipeline::{Silent, prepare};

const CONFIG: &str = r#"
[models]
straight = "straight.ply"
bent = "bent.ply"
bulged = "bulged.ply"

[sequence]
frames = 9
keys = ["straight", "bent", "bulged"]

[output]
dir = "out"
"#;

fn setup(dir: &Path) -> PathBuf {
    common::copy_bar_meshes(dir);
    let config = dir.join("run.toml");
    std::fs::write(&config, CONFIG).unwrap();
    config
}

fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let mut out = BTreeMap::new();
    for sub in ["", "frames"] {
        for e in std::fs::read_dir(dir.join(sub)).unwrap() {
            let p = e.unwrap().path();
            if p.is_file() && p.file_name().is_some_and(|n| n != "manifest.json") {
                out.insert(
                    p.strip_prefix(dir).unwrap().to_path_buf(),
                    std::fs::read(&p).unwrap(),
                );
            }
        }
    }
    out
}

#[test]
fn an_edited_key_rewrites_only_its_segment() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let config = setup(a.path());
    let plan = psi_config::load(&config).unwrap().plan;
    let session = prepare(&plan, 2).unwrap();
    let all: Vec<usize> = (0..9).collect();
    session.run_frames(&all, 2, CONFIG, &Silent).unwrap();

    // Edit the last key: the bulged bar becomes the straight one moved aside.
    let straight = psi_io::read_mesh(a.path().join("straight.ply")).unwrap();
    let moved: Vec<_> = straight
        .mesh
        .positions()
        .iter()
        .map(|p| *p + psi_mesh::DVec3::Y)
        .collect();
    psi_io::write_ply(
        a.path().join("bulged.ply"),
        &moved,
        straight.mesh.faces(),
        &straight.attributes,
        Default::default(),
    )
    .unwrap();
    let update = session.update(&plan, 2).map_err(|b| b.1).unwrap();
    assert_eq!(update.changed, vec![a.path().join("bulged.ply")]);
    assert!(!update.plan_changed);
    // Frames 4..8 lie in the second segment (t ≥ 0.5); frame 4 is exactly the key "bent", whose
    // segment is bent → bulged.
    assert_eq!(update.frames, vec![4, 5, 6, 7, 8]);
    update
        .session
        .run_frames(&update.frames, 2, CONFIG, &Silent)
        .unwrap();

    // A fresh run on the final inputs writes the same bytes.
    let config_b = setup(b.path());
    std::fs::copy(a.path().join("bulged.ply"), b.path().join("bulged.ply")).unwrap();
    let plan_b = psi_config::load(&config_b).unwrap().plan;
    prepare(&plan_b, 1)
        .unwrap()
        .run_frames(&all, 1, CONFIG, &Silent)
        .unwrap();
    let (fa, fb) = (files(&a.path().join("out")), files(&b.path().join("out")));
    assert_eq!(fa.keys().collect::<Vec<_>>(), fb.keys().collect::<Vec<_>>());
    for (path, bytes) in &fa {
        assert!(bytes == &fb[path], "{} differs", path.display());
    }
}

#[test]
fn a_broken_edit_keeps_the_session() {
    let dir = tempfile::tempdir().unwrap();
    let config = setup(dir.path());
    let plan = psi_config::load(&config).unwrap().plan;
    let session = prepare(&plan, 1).unwrap();
    std::fs::write(
        dir.path().join("bent.ply"),
        "ply\nformat ascii 1.0\nelement vertex 3\n",
    )
    .unwrap();
    let (kept, error) = match session.update(&plan, 1) {
        Err(pair) => *pair,
        Ok(_) => panic!("a broken mesh was accepted"),
    };
    assert!(error.to_string().contains("bent.ply"), "{error}");
    // Nothing changed: no frames to write.
    std::fs::copy(
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/meshes/bar/bent.ply"),
        dir.path().join("bent.ply"),
    )
    .unwrap();
    let update = kept.update(&plan, 1).map_err(|b| b.1).unwrap();
    assert!(update.frames.is_empty() && update.changed.is_empty() && !update.plan_changed);
}
