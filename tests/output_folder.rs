//! What `psi` promises about its output folder, end to end: exit codes, plans whose outputs
//! cannot be written, Ctrl-C, a folder held by another writer, `command_timeout`, `psi morph`'s
//! config, normalized paths.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use crate::util::{config_copy, files, psi, stderr};

/// The bar config (`frames` frames) with `extra` added to `[output]`.
fn bar(dir: &Path, frames: usize, extra: &str) -> PathBuf {
    let config = config_copy("bar.toml", dir, frames);
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("mesh = [\"ply\"]", &format!("mesh = [\"ply\"]\n{extra}"));
    std::fs::write(&config, text).unwrap();
    config
}

/// Every manifest in `out` agrees with the folder: each listed file has the listed hash.
fn manifests_agree(out: &Path) -> usize {
    let mut count = 0;
    for (name, bytes) in files(out) {
        let name = name.to_string_lossy().into_owned();
        if !(name.starts_with("manifest") && name.ends_with(".json")) {
            continue;
        }
        let manifest: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
        for file in manifest["files"].as_array().unwrap() {
            let path = out.join(file["path"].as_str().unwrap());
            let content = std::fs::read(&path).unwrap();
            assert_eq!(
                blake3::hash(&content).to_hex().as_str(),
                file["blake3"].as_str().unwrap(),
                "{name} disagrees with {}",
                path.display()
            );
        }
        count += 1;
    }
    count
}

#[test]
fn usage_errors_exit_with_the_input_code() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar(dir.path(), 4, "");
    let config = config.to_str().unwrap();
    for args in [
        vec!["run", config, "--frames", "5..2"],
        vec!["run"],
        vec!["run", config, "--shard", "0/0"],
        vec!["run", config, "--no-such-option"],
        vec![],
    ] {
        let out = psi(dir.path(), &args);
        assert_eq!(out.status.code(), Some(1), "psi {args:?}");
    }
    for args in [["--help"], ["--version"]] {
        let out = psi(dir.path(), &args);
        assert_eq!(out.status.code(), Some(0), "psi {args:?}");
        assert!(!out.stdout.is_empty());
    }
    assert!(!dir.path().join("out").exists());
}

#[test]
fn a_plan_whose_outputs_cannot_be_written_is_refused_at_check() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar(dir.path(), 4, "").to_str().unwrap().to_string();
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("frames = 4", "frames = 1000000000000");
    std::fs::write(&config, text).unwrap();
    for command in ["check", "run"] {
        let out = psi(dir.path(), &[command, &config]);
        assert_eq!(out.status.code(), Some(1), "psi {command}");
        let message = stderr(&out, dir.path());
        assert!(
            message.contains("<tmp>/bar.toml:10: sequence.frames: 1000000000000 frames is more than psi writes in one sequence (at most 100000)"),
            "{message}"
        );
    }
    assert!(!dir.path().join("out").exists());
}

#[test]
fn ctrl_c_stops_between_frames_exits_130_and_leaves_nothing_half_done() {
    let dir = tempfile::tempdir().unwrap();
    // A complete run first, so that the stopped one has a manifest to contradict.
    let config = bar(dir.path(), 9, "");
    assert!(
        psi(dir.path(), &["run", config.to_str().unwrap(), "-q"])
            .status
            .success()
    );
    assert_eq!(manifests_agree(&dir.path().join("out")), 1);
    // Then a slower re-run of other frames (another easing), stopped after its second frame.
    let config = bar(
        dir.path(),
        9,
        r#"command = ["sh", "-c", "sleep 0.2", "{path}"]"#,
    );
    let text = std::fs::read_to_string(&config)
        .unwrap()
        .replace("smoothstep", "linear");
    std::fs::write(&config, text).unwrap();
    let child = Command::new(env!("CARGO_BIN_EXE_psi"))
        .args(["run", config.to_str().unwrap(), "--threads", "2"])
        .current_dir(dir.path())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let start = Instant::now();
    let lock = dir.path().join("out/.psi.lock");
    let second = dir.path().join("out/frames/0001.ply");
    let modified = |p: &Path| std::fs::metadata(p).and_then(|m| m.modified()).ok();
    let before = modified(&second);
    while !(lock.exists() && modified(&second) != before) {
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "no frame written"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .unwrap();
    assert!(kill.success());
    let out = child.wait_with_output().unwrap();
    let message = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{message}");
    assert!(message.contains("interrupted after"), "{message}");
    let left = files(&dir.path().join("out"));
    assert!(
        left.keys()
            .all(|p| !p.to_string_lossy().ends_with(".tmp") && !p.ends_with(".psi.lock")),
        "{:?}",
        left.keys().collect::<Vec<_>>()
    );
    assert_eq!(manifests_agree(&dir.path().join("out")), 0);
}

#[test]
fn a_folder_held_by_another_writer_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar(dir.path(), 4, "");
    std::fs::create_dir_all(dir.path().join("out")).unwrap();
    std::fs::write(
        dir.path().join("out/.psi.lock"),
        "run other\naccess whole\npid 4242\n",
    )
    .unwrap();
    // util-linux's flock holds the lock as another psi would.
    let Ok(mut holder) = Command::new("flock")
        .args(["out/.psi.lock", "sleep", "30"])
        .current_dir(dir.path())
        .spawn()
    else {
        eprintln!("skipped: no flock command");
        return;
    };
    std::thread::sleep(Duration::from_millis(300));
    let out = psi(dir.path(), &["run", config.to_str().unwrap(), "-q"]);
    holder.kill().unwrap();
    holder.wait().unwrap();
    assert_eq!(out.status.code(), Some(1));
    let message = stderr(&out, dir.path());
    assert!(
        message.contains("the output folder <tmp>/out is in use by another psi run (pid 4242)"),
        "{message}"
    );
    assert!(!dir.path().join("out/frames").exists());
}

#[test]
fn a_command_that_hangs_is_stopped_after_its_timeout() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar(
        dir.path(),
        3,
        // `tail -f` runs until it is stopped, in one process.
        "command = [\"tail\", \"-f\", \"{path}\"]\ncommand_timeout = 0.5",
    );
    let start = Instant::now();
    let out = psi(dir.path(), &["run", config.to_str().unwrap(), "-q"]);
    assert!(start.elapsed() < Duration::from_secs(25));
    assert_eq!(out.status.code(), Some(1));
    assert!(
        stderr(&out, dir.path()).contains(
            "the command for frame 0 (tail) ran longer than output.command_timeout (0.5 s) and was stopped"
        ),
        "{}",
        stderr(&out, dir.path())
    );
}

#[test]
fn morph_writes_its_config_beside_the_frames_once_the_inputs_are_read() {
    let dir = tempfile::tempdir().unwrap();
    let meshes = crate::util::root().join("configs/meshes/bar");
    std::fs::write(dir.path().join("broken.ply"), "ply\nformat ascii 1.0\n").unwrap();
    let straight = meshes.join("straight.ply");
    let out = psi(
        dir.path(),
        &[
            "morph",
            straight.to_str().unwrap(),
            "broken.ply",
            "--frames",
            "3",
            "--out",
            "m",
        ],
    );
    assert_eq!(out.status.code(), Some(1));
    assert!(!dir.path().join("m/morph.toml").exists());
    let bent = meshes.join("bent.ply");
    let out = psi(
        dir.path(),
        &[
            "morph",
            straight.to_str().unwrap(),
            bent.to_str().unwrap(),
            "--frames",
            "3",
            "--out",
            "x/../m",
            "-q",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    assert!(dir.path().join("m/morph.toml").is_file());
    assert!(dir.path().join("m/frames/0002.ply").is_file());
    let toml = std::fs::read_to_string(dir.path().join("m/morph.toml")).unwrap();
    assert!(!toml.contains(".."), "{toml}");
}

#[test]
fn paths_print_normalized() {
    let dir = tempfile::tempdir().unwrap();
    let config = bar(dir.path(), 3, "");
    std::fs::create_dir_all(dir.path().join("configs")).unwrap();
    let out = psi(
        dir.path(),
        &["run", "configs/../bar.toml", "--out", "configs/../other"],
    );
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    let message = stderr(&out, dir.path());
    assert!(message.contains("to <tmp>/other in"), "{message}");
    assert!(!message.contains("/.."), "{message}");
    let _ = config;
}
