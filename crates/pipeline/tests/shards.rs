//! A shard of a run writes the same bytes as the same frames of the whole run, with either
//! solver: a frame's result depends on its spec only, not on the frames computed with it.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use psi_pipeline::{Selection, Silent, prepare};

const SOLVERS: [&str; 2] = [
    "kind = \"cholesky\"",
    "kind = \"cg\"\ntolerance = 1e-7\nmax_iterations = 20000",
];

/// A key sequence straight → bent → straight with an edit fading in, 19 frames, in `dir`.
fn config(dir: &Path, solver: &str) -> PathBuf {
    common::copy_bar_meshes(dir);
    let text = format!(
        "[models]\nstraight = \"straight.ply\"\nbent = \"bent.ply\"\n\n[sequence]\nframes = 19\n\
         keys = [\"straight\", \"bent\", \"straight\"]\n\n[deformation]\nedited = \"bulged.ply\"\n\
         weight = [{{ at = 0.0, weight = 0.0 }}, {{ at = 1.0, weight = 1.0 }}]\n\n\
         [solver]\n{solver}\n\n[output]\ndir = \"out\"\n"
    );
    let path = dir.join("run.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// The frame files a run wrote, by name.
fn frames(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    std::fs::read_dir(dir.join("out/frames"))
        .unwrap()
        .map(|e| {
            let p = e.unwrap().path();
            (p.file_name().unwrap().into(), std::fs::read(&p).unwrap())
        })
        .collect()
}

#[test]
fn shards_write_the_bytes_of_the_whole_run_with_either_solver() {
    for solver in SOLVERS {
        let whole = tempfile::tempdir().unwrap();
        let path = config(whole.path(), solver);
        let psi_config::Config { text, plan } = psi_config::load(&path).unwrap();
        prepare(&plan, 2)
            .unwrap()
            .run(&Selection::default(), 2, &text, &Silent)
            .unwrap();
        let expected = frames(whole.path());
        assert_eq!(expected.len(), 19);
        let mut sharded = BTreeMap::new();
        for i in 1..=3 {
            let dir = tempfile::tempdir().unwrap();
            let path = config(dir.path(), solver);
            let plan = psi_config::load(&path).unwrap().plan;
            let selection = Selection {
                frames: None,
                shard: Some((i, 3)),
            };
            prepare(&plan, 1)
                .unwrap()
                .run(&selection, 1, &text, &Silent)
                .unwrap();
            sharded.extend(frames(dir.path()));
        }
        assert!(
            sharded == expected,
            "{solver}: the shards differ from the whole run"
        );
    }
}
