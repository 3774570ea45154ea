//! `psi` end to end: the bundled configs run, outputs do not depend on threads or shards, and
//! broken inputs fail with the messages below and write nothing.

use std::path::Path;

use crate::util::{config_copy, files, psi, root, stderr, stdout};

const CONFIGS: &[&str] = &[
    "bar.toml",
    "bar-local.toml",
    "bar-edit.toml",
    "heads.toml",
    "heads-blend.toml",
    "face-rig.toml",
];

#[test]
fn every_bundled_config_is_in_the_list_and_runs() {
    let mut found: Vec<String> = std::fs::read_dir(root().join("configs"))
        .unwrap()
        .filter_map(|e| {
            let name = e.unwrap().file_name().to_string_lossy().into_owned();
            name.ends_with(".toml").then_some(name)
        })
        .collect();
    found.sort();
    let mut listed: Vec<String> = CONFIGS.iter().map(|s| s.to_string()).collect();
    listed.sort();
    assert_eq!(found, listed, "a config in configs/ is not tested");
    for name in CONFIGS {
        let dir = tempfile::tempdir().unwrap();
        let config = config_copy(name, dir.path(), 5);
        let out = psi(dir.path(), &["run", config.to_str().unwrap(), "-q"]);
        assert!(out.status.success(), "{name}: {}", stderr(&out, dir.path()));
        let written = files(&dir.path().join("out"));
        for i in 0..5 {
            assert!(
                written.contains_key(Path::new(&format!("frames/{i:04}.ply"))),
                "{name}: frame {i}"
            );
        }
        assert!(written.contains_key(Path::new("manifest.json")));
        assert!(written.contains_key(Path::new("metrics.csv")));
        assert!(written.contains_key(Path::new("report.png")));
    }
}

/// Runs `bar.toml` (8 frames) into `dir/out` with extra arguments.
fn run_bar(dir: &Path, extra: &[&str]) -> std::process::Output {
    let config = config_copy("bar.toml", dir, 9);
    let mut args = vec!["run", config.to_str().unwrap(), "-q"];
    args.extend_from_slice(extra);
    psi(dir, &args)
}

#[test]
fn output_is_byte_identical_for_any_thread_count() {
    let (one, two) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    assert!(run_bar(one.path(), &["--threads", "1"]).status.success());
    assert!(run_bar(two.path(), &["--threads", "2"]).status.success());
    let (a, b) = (
        files(&one.path().join("out")),
        files(&two.path().join("out")),
    );
    assert!(a.len() > 20);
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (path, bytes) in &a {
        if path == Path::new("manifest.json") {
            continue; // names the config file, which lives in a different folder
        }
        assert!(bytes == &b[path], "{} differs", path.display());
    }
}

#[test]
fn shards_together_equal_one_run() {
    let (whole, parts) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    assert!(run_bar(whole.path(), &[]).status.success());
    for shard in ["1/2", "2/2"] {
        let out = run_bar(parts.path(), &["--shard", shard, "--threads", "2"]);
        assert!(out.status.success(), "{}", stderr(&out, parts.path()));
    }
    let (a, b) = (
        files(&whole.path().join("out")),
        files(&parts.path().join("out")),
    );
    let frames = |m: &std::collections::BTreeMap<std::path::PathBuf, Vec<u8>>| {
        m.iter()
            .filter(|(p, _)| p.starts_with("frames") || p.extension().is_some_and(|e| e == "exr"))
            .map(|(p, b)| (p.clone(), b.clone()))
            .collect::<Vec<_>>()
    };
    assert_eq!(frames(&a).len(), 18);
    assert!(
        frames(&a) == frames(&b),
        "sharded frames differ from one run"
    );
    assert!(b.contains_key(Path::new("manifest.frames-0-4.json")));
    assert!(b.contains_key(Path::new("manifest.frames-4-9.json")));
}

#[test]
fn morph_writes_frames_that_start_and_end_at_the_inputs() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = root().join("configs/meshes/bar");
    let out = psi(
        dir.path(),
        &[
            "morph",
            meshes.join("straight.ply").to_str().unwrap(),
            meshes.join("bent.ply").to_str().unwrap(),
            "--frames",
            "5",
            "--out",
            "morphed",
            "-q",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    let read = |p: &Path| psi_io::read_mesh(p).unwrap().mesh;
    let source = read(&meshes.join("straight.ply"));
    let target = read(&meshes.join("bent.ply"));
    let first = read(&dir.path().join("morphed/frames/0000.ply"));
    let last = read(&dir.path().join("morphed/frames/0004.ply"));
    let diag = source.bbox_diagonal();
    let dist = |a: &psi_mesh::TriMesh, b: &psi_mesh::TriMesh| {
        a.positions()
            .iter()
            .zip(b.positions())
            .map(|(p, q)| (*p - *q).length())
            .fold(0.0, f64::max)
    };
    // Written as float: exact to float precision.
    assert!(dist(&first, &source) < 1e-6 * diag);
    assert!(dist(&last, &target) < 1e-6 * diag);
    assert_eq!(first.faces(), source.faces());
    // The generated config repeats the morph.
    assert!(dir.path().join("morphed/morph.toml").is_file());
}

#[test]
fn a_config_with_a_typo_fails_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_copy("bar.toml", dir.path(), 5);
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("easing =", "easng =");
    std::fs::write(&config, text).unwrap();
    let out = psi(dir.path(), &["run", config.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    insta::assert_snapshot!(stderr(&out, dir.path()), @r"
    psi failed
    Cause: 1 problem in the configuration:
      <tmp>/bar.toml:11: sequence.easng: unknown key (did you mean `easing`?)
    ");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn a_missing_mesh_fails_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let config = config_copy("bar.toml", dir.path(), 5);
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("bent.ply", "bnet.ply");
    std::fs::write(&config, text).unwrap();
    let out = psi(dir.path(), &["run", config.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    insta::assert_snapshot!(stderr(&out, dir.path()), @r"
    psi failed
    Cause: 1 problem in the configuration:
      <tmp>/bar.toml:7: models.bent: file <repo>/configs/meshes/bar/bnet.ply does not exist
    ");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn a_mismatched_mesh_names_the_face_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    // The bent bar with two corners of face 3 swapped.
    let bent = psi_io::read_mesh(root().join("configs/meshes/bar/bent.ply"))
        .unwrap()
        .mesh;
    let mut faces = bent.faces().to_vec();
    faces[3].swap(1, 2);
    let broken = dir.path().join("broken.ply");
    psi_io::write_ply(
        &broken,
        bent.positions(),
        &faces,
        &Default::default(),
        Default::default(),
    )
    .unwrap();
    let config = config_copy("bar.toml", dir.path(), 5);
    let text = std::fs::read_to_string(&config).unwrap().replace(
        &root()
            .join("configs/meshes/bar/bent.ply")
            .display()
            .to_string(),
        broken.to_str().unwrap(),
    );
    std::fs::write(&config, text).unwrap();
    let out = psi(dir.path(), &["run", config.to_str().unwrap()]);
    assert_eq!(out.status.code(), Some(1));
    insta::assert_snapshot!(stderr(&out, dir.path()), @r"
    psi failed
    Cause: <tmp>/broken.ply does not correspond to the reference model <repo>/configs/meshes/bar/straight.ply: face 3 differs: [1, 26, 25] against [1, 25, 26]
    ");
    assert!(!dir.path().join("out").exists());
    // psi check says the same and exits non-zero.
    let out = psi(
        dir.path(),
        &[
            "check",
            root()
                .join("configs/meshes/bar/straight.ply")
                .to_str()
                .unwrap(),
            broken.to_str().unwrap(),
        ],
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stdout(&out, dir.path()).contains("incompatible: <tmp>/broken.ply does not correspond")
    );
}

#[test]
fn check_reports_each_mesh() {
    let dir = tempfile::tempdir().unwrap();
    let config = root().join("configs/bar.toml");
    let out = psi(dir.path(), &["check", config.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    insta::assert_snapshot!(stdout(&out, dir.path()), @r"
    <repo>/configs/bar.toml: configuration is valid
    <repo>/configs/meshes/bar/straight.ply (straight):
      vertices: 1466
      faces: 2928
      components: 1
      boundary loops: 0
      non-manifold edges: 0
      degenerate faces: 0
      duplicate faces: 0
      unreferenced vertices: 0
      note: positions stored as float
    <repo>/configs/meshes/bar/bent.ply (bent):
      vertices: 1466
      faces: 2928
      components: 1
      boundary loops: 0
      non-manifold edges: 0
      degenerate faces: 0
      duplicate faces: 0
      unreferenced vertices: 0
      note: positions stored as float
    all 2 inputs correspond (same vertex count and faces)
    models against the first: volume 1.000–1.000 of it, largest face distortion 0.089 (bent)
    ");
}

#[test]
fn bad_frame_selections_are_user_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_bar(dir.path(), &["--frames", "5..50"]);
    assert_eq!(out.status.code(), Some(1));
    insta::assert_snapshot!(stderr(&out, dir.path()), @r"
    psi failed
    Cause: --frames 5..50 does not fit the sequence's 9 frames (0..9)
    ");
}

/// The bar config with a `command` line added to `[output]`.
fn bar_with_command(dir: &Path, command: &str) -> std::path::PathBuf {
    let config = config_copy("bar.toml", dir, 4);
    let text = std::fs::read_to_string(&config).unwrap().replace(
        "mesh = [\"ply\"]",
        &format!("mesh = [\"ply\"]\ncommand = {command}"),
    );
    std::fs::write(&config, text).unwrap();
    config
}

#[test]
fn the_command_exporter_runs_per_frame_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar_with_command(
        dir.path(),
        r#"["sh", "-c", "echo \"$0\" >> log.txt", "{path}"]"#,
    );
    let out = psi(
        dir.path(),
        &["run", config.to_str().unwrap(), "-q", "--threads", "2"],
    );
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    let log = std::fs::read_to_string(dir.path().join("log.txt")).unwrap();
    let expect: Vec<String> = (0..4)
        .map(|i| {
            dir.path()
                .join(format!("out/frames/{i:04}.ply"))
                .display()
                .to_string()
        })
        .collect();
    assert_eq!(log.lines().collect::<Vec<_>>(), expect);
}

#[test]
fn a_failing_command_stops_the_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar_with_command(dir.path(), r#"["sh", "-c", "exit 3"]"#);
    let out = psi(dir.path(), &["run", config.to_str().unwrap(), "-q"]);
    assert_eq!(out.status.code(), Some(1));
    insta::assert_snapshot!(stderr(&out, dir.path()), @r"
    psi failed
    Cause: the command for frame 0 (sh) exited with status 3
    ");
    assert!(!dir.path().join("out/manifest.json").exists());
}
