//! `psi` end to end: the bundled configs run, outputs do not depend on threads or shards, and
//! broken inputs fail with the messages below and write nothing.

use std::path::Path;

use crate::util::{config_copy, files, psi, root, stderr, stdout};

const CONFIGS: &[&str] = &[
    "avatars-fit.toml",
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
    a run writes to <repo>/out/bar:
      frames/0000.ply … frames/0047.ply (48 frames)
      preview/0000.exr … preview/0047.exr (48 previews, 384 × 384 pixels)
      preview/0000.png … preview/0047.png (48 previews, 384 × 384 pixels)
      preview/sheet.png
      preview/animation.gif
      metrics.csv
      report.png
      animation.usda
      animation.pc2 (0.8 MB)
      animation.mdd (0.8 MB)
      animation.glb (1.8 MB)
      viewer.html
      animation files: 24 fps, frame 0 at time code 0
    ");
}

#[test]
fn bad_frame_selections_are_user_errors() {
    let dir = tempfile::tempdir().unwrap();
    let out = run_bar(dir.path(), &["--frames", "5..50"]);
    assert_eq!(out.status.code(), Some(1));
    insta::assert_snapshot!(stderr(&out, dir.path()), @r"
    psi failed
    Cause: --frames 5..50 (5-49) does not fit the sequence's 9 frames, numbered 0..9 (0-8)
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

/// `bar.toml` with `frames` frames, small previews, every animation format and frames numbered
/// from 1001, copied into `dir`.
fn bar_with_animation(dir: &Path, frames: usize) -> std::path::PathBuf {
    let config = config_copy("bar.toml", dir, frames);
    let text = std::fs::read_to_string(&config).unwrap();
    let text = text
        .replace("width = 384", "width = 64")
        .replace("height = 384", "height = 64")
        .replace(
            "[output.preview]",
            "first_frame = 1001\nfps = 30\n\n[output.preview]",
        );
    assert!(text.contains("animation = [\"usd\", \"pc2\", \"mdd\", \"gltf\"]"));
    std::fs::write(&config, text).unwrap();
    config
}

#[test]
fn a_complete_run_writes_the_animation_files_and_a_partial_one_says_why_not() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar_with_animation(dir.path(), 7);
    let config = config.to_str().unwrap();
    let mut folders = Vec::new();
    for threads in ["1", "2"] {
        let out = format!("t{threads}");
        let run = psi(
            dir.path(),
            &["run", config, "--out", &out, "--threads", threads, "-q"],
        );
        assert!(run.status.success(), "{}", stderr(&run, dir.path()));
        folders.push(files(&dir.path().join(out)));
    }
    assert!(folders[0] == folders[1], "the output depends on --threads");
    let written = &folders[0];
    let names = [
        "animation.usda",
        "animation.pc2",
        "animation.mdd",
        "animation.glb",
        "viewer.html",
    ];
    let manifest: serde_json::Value =
        serde_json::from_slice(&written[Path::new("manifest.json")]).unwrap();
    let listed: Vec<&str> = manifest["files"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| e["path"].as_str().unwrap())
        .collect();
    for name in names {
        let bytes = &written[Path::new(name)];
        let entry = manifest["files"]
            .as_array()
            .unwrap()
            .iter()
            .find(|e| e["path"] == name)
            .unwrap_or_else(|| panic!("{name} is not in the manifest: {listed:?}"));
        assert_eq!(entry["bytes"], bytes.len(), "{name}");
        assert_eq!(
            entry["blake3"],
            blake3::hash(bytes).to_hex().as_str(),
            "{name}"
        );
    }
    assert_eq!(manifest["frames"], serde_json::json!([1001, 1008]));
    // Frame files are numbered from first_frame; the point cache holds them as written.
    let pc2 = &written[Path::new("animation.pc2")];
    let f32_at =
        |bytes: &[u8], at: usize| f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap());
    assert_eq!(&pc2[..12], b"POINTCACHE2\0");
    assert_eq!(f32_at(pc2, 20), 1001.0, "PC2 start frame");
    let n = u32::from_le_bytes(pc2[16..20].try_into().unwrap()) as usize;
    for (k, number) in (1001..1008).enumerate() {
        let path = dir.path().join(format!("t1/frames/{number}.ply"));
        let frame = psi_io::read_mesh(&path).unwrap().mesh;
        assert_eq!(frame.vertex_count(), n);
        for (v, p) in frame.positions().iter().enumerate() {
            let at = 32 + 12 * (k * n + v);
            let q = [f32_at(pc2, at), f32_at(pc2, at + 4), f32_at(pc2, at + 8)];
            assert_eq!(
                q,
                [p.x as f32, p.y as f32, p.z as f32],
                "frame {number}, vertex {v}"
            );
        }
    }
    let usd = String::from_utf8_lossy(&written[Path::new("animation.usda")]).into_owned();
    assert!(usd.contains("startTimeCode = 1001") && usd.contains("endTimeCode = 1007"));
    assert!(usd.contains("timeCodesPerSecond = 30"));

    // A shard writes its frames, no animation file, and says which files psi finish writes.
    let part = psi(
        dir.path(),
        &["run", config, "--out", "part", "--frames", "1003-1004"],
    );
    assert!(part.status.success(), "{}", stderr(&part, dir.path()));
    let part_files = files(&dir.path().join("part"));
    let mut top: Vec<String> = part_files
        .keys()
        .filter(|p| p.components().count() == 1)
        .map(|p| p.display().to_string())
        .collect();
    top.sort();
    assert_eq!(
        top,
        [
            "manifest.frames-1003-1005.json",
            "metrics.frames-1003-1005.csv"
        ]
    );
    assert!(part_files.contains_key(Path::new("frames/1004.ply")));
    assert!(
        stderr(&part, dir.path()).contains(
            "note: frames 1003..1005 are part of the sequence: preview/sheet.png, preview/animation.gif, metrics.csv, report.png, animation.usda, animation.pc2, animation.mdd, animation.glb, viewer.html are written by `psi finish` once every frame is there"
        ),
        "{}",
        stderr(&part, dir.path())
    );
}

#[test]
fn finish_makes_frame_ranges_into_one_run() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar_with_animation(dir.path(), 9);
    let config = config.to_str().unwrap();
    let whole = psi(dir.path(), &["run", config, "--out", "whole", "-q"]);
    assert!(whole.status.success(), "{}", stderr(&whole, dir.path()));
    // Chunks as OpenCue and Deadline hand them out (inclusive frame numbers), one missing.
    for chunk in ["1001-1003", "1007-1009"] {
        let out = psi(
            dir.path(),
            &["run", config, "--out", "parts", "--frames", chunk, "-q"],
        );
        assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    }
    let refused = psi(dir.path(), &["finish", config, "--out", "parts"]);
    assert_eq!(refused.status.code(), Some(1));
    assert!(
        stderr(&refused, dir.path()).contains(&format!(
            "1 problem in <tmp>/parts; nothing written:\n  frames 1004..1007 missing: psi run {config} --out parts --shard 2/3"
        ).replace(&dir.path().display().to_string(), "<tmp>")),
        "{}",
        stderr(&refused, dir.path())
    );
    assert!(!dir.path().join("parts/manifest.json").exists());
    let out = psi(
        dir.path(),
        &[
            "run",
            config,
            "--out",
            "parts",
            "--frames",
            "1004..1007",
            "-q",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    let done = psi(dir.path(), &["finish", config, "--out", "parts"]);
    assert!(done.status.success(), "{}", stderr(&done, dir.path()));
    let (a, b) = (
        files(&dir.path().join("whole")),
        files(&dir.path().join("parts")),
    );
    assert_eq!(a.keys().collect::<Vec<_>>(), b.keys().collect::<Vec<_>>());
    for (path, bytes) in &a {
        assert!(
            bytes == &b[path],
            "{} differs from one run's",
            path.display()
        );
    }
    // Once finished, psi finish has nothing to do.
    let again = psi(dir.path(), &["finish", config, "--out", "parts"]);
    assert!(again.status.success(), "{}", stderr(&again, dir.path()));
    assert!(stderr(&again, dir.path()).contains("the run is finished"));
}
