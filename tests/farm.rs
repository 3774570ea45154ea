//! Farm runs on a real scheduler: a one-node Slurm cluster (`tests/farm/slurm.sh`: Debian's
//! slurm-wlm and munge) runs `psi run CONFIG --out B --shard auto` as job arrays
//! (`tests/farm/shard.sbatch`), and folder B holds, byte for byte, the frames and previews of
//! one `psi run` of the whole sequence, with partial manifests and metrics that list exactly
//! what each shard wrote. The cluster is started by the test and stopped by it (by pid), also
//! when the test fails, and by the script's watcher when the test process is killed. Without
//! Slurm the test is skipped with a message, unless `PSI_REQUIRE_SLURM=1` (as in `.ci/run`)
//! makes that a failure.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Instant;

use serde_json::Value;

use crate::util::{config_copy, files, psi, root, stderr};

/// Frames of the test sequence: four shards of 5, 6, 5 and 6 frames.
const FRAMES: usize = 22;
/// Seconds a `sbatch --wait` may take before the test gives up.
const JOB_TIMEOUT_S: &str = "300";

/// `tests/farm/slurm.sh ARGS`, its output captured (stdin closed).
fn script<S: AsRef<std::ffi::OsStr>>(args: &[S]) -> Output {
    Command::new("bash")
        .arg(root().join("tests/farm/slurm.sh"))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("bash runs")
}

/// A running test cluster; dropping it stops its daemons and removes its folder.
struct Slurm {
    dir: tempfile::TempDir,
    /// When the cluster was up.
    started: Instant,
}

impl Slurm {
    /// The cluster's folder (its config, state, logs, and the jobs' output in `jobs/`).
    fn path(&self) -> &Path {
        self.dir.path()
    }

    /// Starts a cluster, or returns `None` (with a message) when Slurm is not installed and
    /// not required.
    fn start() -> Option<Slurm> {
        let check = script(&["check"]);
        if !check.status.success() {
            let message = String::from_utf8_lossy(&check.stderr).trim().to_string();
            if std::env::var_os("PSI_REQUIRE_SLURM").is_some_and(|v| v == "1") {
                panic!("PSI_REQUIRE_SLURM=1 but {message}");
            }
            eprintln!("skipped: {message}");
            return None;
        }
        let dir = tempfile::Builder::new()
            .prefix("psi-slurm-")
            .tempdir()
            .unwrap();
        let started = Instant::now();
        // This process as the owner: a test killed before its guard runs still stops it.
        let owner = std::process::id().to_string();
        let out = script(&["start".as_ref(), dir.path().as_os_str(), owner.as_ref()]);
        let slurm = Slurm {
            dir,
            started: Instant::now(),
        };
        assert!(
            out.status.success(),
            "the test cluster did not start:\n{}",
            String::from_utf8_lossy(&out.stderr)
        );
        eprintln!(
            "slurm: one-node cluster up in {:.1} s",
            (slurm.started - started).as_secs_f64()
        );
        Some(slurm)
    }

    /// `sbatch --wait ARGS`, started now, bounded by [`JOB_TIMEOUT_S`]; `psi` and the cluster's
    /// config reach the jobs through their environment, and nothing of a scheduler this test
    /// may itself run under (its `SLURM_*`, `SBATCH_*` and `JOB_COMPLETION_INDEX`) does.
    fn submit(&self, args: &[&str]) -> std::process::Child {
        let mut command = Command::new("timeout");
        for (key, _) in std::env::vars_os() {
            let key = key.to_string_lossy();
            if key.starts_with("SLURM_")
                || key.starts_with("SBATCH_")
                || key == "JOB_COMPLETION_INDEX"
            {
                command.env_remove(&*key);
            }
        }
        command
            .args([
                "--kill-after=10",
                JOB_TIMEOUT_S,
                "sbatch",
                "--wait",
                "--quiet",
            ])
            .arg(format!(
                "--output={}/jobs/%x-%A_%a.out",
                self.path().display()
            ))
            .args(args)
            .env("SLURM_CONF", self.path().join("slurm.conf"))
            .env("PSI", env!("CARGO_BIN_EXE_psi"))
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("timeout and sbatch run")
    }

    /// The jobs' output and the daemons' logs, for a failure message.
    fn logs(&self) -> String {
        let mut text = String::new();
        for (path, bytes) in files(&self.path().join("jobs")) {
            text += &format!("----- job output {} -----\n", path.display());
            text += &String::from_utf8_lossy(&bytes);
        }
        let out = script(&["logs".as_ref(), self.path().as_os_str()]);
        text + &String::from_utf8_lossy(&out.stderr)
    }

    /// Waits for a submission and returns its output; a timeout is a failure with the logs.
    fn wait(&self, job: std::process::Child, what: &str) -> Output {
        let out = job.wait_with_output().expect("sbatch ends");
        eprintln!(
            "slurm: {what} done after {:.1} s",
            self.started.elapsed().as_secs_f64()
        );
        assert_ne!(
            out.status.code(),
            Some(124),
            "{what}: not done within {JOB_TIMEOUT_S} s\n{}",
            self.logs()
        );
        out
    }
}

impl Drop for Slurm {
    fn drop(&mut self) {
        let out = script(&["stop".as_ref(), self.path().as_os_str()]);
        if !out.status.success() {
            eprintln!(
                "slurm: stopping the test cluster failed:\n{}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
    }
}

/// Whether a file of an output folder belongs to one frame (and so to one shard): the frames
/// and the numbered previews. The rest (manifest, metrics, sheet, GIF, report) is the
/// sequence's.
fn per_frame(path: &Path) -> bool {
    path.starts_with("frames") || (path.starts_with("preview") && frame_of(path).is_some())
}

/// The frame number of `frames/NNNN.*` or `preview/NNNN.*`.
fn frame_of(path: &Path) -> Option<usize> {
    path.file_stem()?.to_str()?.parse().ok()
}

fn json(bytes: &[u8], name: &str) -> Value {
    serde_json::from_slice(bytes).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A metrics CSV as its comment and header lines, and its data rows.
fn csv_parts(bytes: &[u8]) -> (Vec<String>, Vec<String>) {
    let text = String::from_utf8(bytes.to_vec()).expect("UTF-8 metrics");
    let mut head: Vec<String> = text
        .lines()
        .take_while(|l| l.starts_with('#'))
        .map(String::from)
        .collect();
    let mut rows = text.lines().skip(head.len());
    head.extend(rows.next().map(String::from));
    (head, rows.map(String::from).collect())
}

/// Folder `sharded`, written by `shards` shards, holds the per-frame files of the single run
/// `whole` byte for byte, and one partial manifest and metrics file per shard, each listing
/// exactly its shard's frames, with their hashes; nothing else.
fn assert_shards_make_the_run(whole: &Path, sharded: &Path, shards: usize, what: &str) {
    let (one, parts) = (files(whole), files(sharded));
    let frames = |m: &BTreeMap<PathBuf, Vec<u8>>| -> BTreeMap<PathBuf, Vec<u8>> {
        m.iter()
            .filter(|(p, _)| per_frame(p))
            .map(|(p, b)| (p.clone(), b.clone()))
            .collect()
    };
    let (one_frames, part_frames) = (frames(&one), frames(&parts));
    // bar.toml writes a PLY, an EXR and a PNG per frame.
    assert_eq!(one_frames.len(), 3 * FRAMES, "{what}: the single run");
    assert_eq!(
        one_frames.keys().collect::<Vec<_>>(),
        part_frames.keys().collect::<Vec<_>>(),
        "{what}: the shards wrote other files than one run"
    );
    for (path, bytes) in &one_frames {
        assert!(
            bytes == &part_frames[path],
            "{what}: {} differs from one run's",
            path.display()
        );
    }

    // Partial manifests and metrics, one pair per shard: `--shard I/N` is frames
    // (I-1)·F/N .. I·F/N.
    let ranges: Vec<(usize, usize)> = (1..=shards)
        .map(|i| ((i - 1) * FRAMES / shards, i * FRAMES / shards))
        .collect();
    let mut expected: Vec<PathBuf> = ranges
        .iter()
        .flat_map(|(a, b)| {
            [
                PathBuf::from(format!("manifest.frames-{a}-{b}.json")),
                PathBuf::from(format!("metrics.frames-{a}-{b}.csv")),
            ]
        })
        .collect();
    expected.sort();
    let others: Vec<PathBuf> = parts.keys().filter(|p| !per_frame(p)).cloned().collect();
    assert_eq!(others, expected, "{what}: the sequence-level files");

    let whole_manifest = json(&one["manifest.json".as_ref() as &Path], "manifest.json");
    let (whole_head, whole_rows) = csv_parts(&one["metrics.csv".as_ref() as &Path]);
    let mut listed: Vec<Value> = Vec::new();
    let mut rows: Vec<String> = Vec::new();
    for (a, b) in &ranges {
        let name = format!("manifest.frames-{a}-{b}.json");
        let manifest = json(&parts[Path::new(&name)], &name);
        for key in ["psi_version", "config", "inputs", "frame_count"] {
            assert_eq!(manifest[key], whole_manifest[key], "{what}: {name}: {key}");
        }
        assert_eq!(
            manifest["frames"],
            serde_json::json!([a, b]),
            "{what}: {name}"
        );
        let metrics = format!("metrics.frames-{a}-{b}.csv");
        let mut lists_metrics = false;
        for entry in manifest["files"].as_array().expect("a file list") {
            let path = PathBuf::from(entry["path"].as_str().expect("a path"));
            let bytes = &parts[&path];
            assert_eq!(entry["bytes"], bytes.len(), "{what}: {name}: {path:?}");
            assert_eq!(
                entry["blake3"].as_str(),
                Some(blake3::hash(bytes).to_hex().as_str()),
                "{what}: {name}: {path:?}"
            );
            if per_frame(&path) {
                let frame = frame_of(&path).expect("a frame number");
                assert!((*a..*b).contains(&frame), "{what}: {name} lists {path:?}");
                listed.push(entry.clone());
            } else {
                assert_eq!(path, Path::new(&metrics), "{what}: {name} lists {path:?}");
                lists_metrics = true;
            }
        }
        assert!(lists_metrics, "{what}: {name} does not list {metrics}");
        let (head, part_rows) = csv_parts(&parts[Path::new(&metrics)]);
        assert_eq!(head, whole_head, "{what}: {metrics}: header");
        assert_eq!(part_rows.len(), b - a, "{what}: {metrics}: rows");
        rows.extend(part_rows);
    }
    // Every per-frame file listed once, in the single run's order and with its hashes.
    let whole_listed: Vec<&Value> = whole_manifest["files"]
        .as_array()
        .expect("a file list")
        .iter()
        .filter(|e| per_frame(Path::new(e["path"].as_str().unwrap_or_default())))
        .collect();
    assert_eq!(
        listed.iter().collect::<Vec<_>>(),
        whole_listed,
        "{what}: partial manifests"
    );
    assert_eq!(rows, whole_rows, "{what}: metrics rows");
}

#[test]
fn slurm_job_arrays_write_the_frames_of_one_run() {
    let Some(slurm) = Slurm::start() else {
        return;
    };
    let work = tempfile::tempdir().unwrap();
    let config = config_copy("bar.toml", work.path(), FRAMES);
    // Small previews: the test is about which files the shards write, not their size.
    let text = std::fs::read_to_string(&config).unwrap();
    let text = text
        .replace("width = 384", "width = 96")
        .replace("height = 384", "height = 96");
    std::fs::write(&config, text).unwrap();
    let config = config.to_str().unwrap();
    let script = root().join("tests/farm/shard.sbatch");
    let script = script.to_str().unwrap();
    let out = |name: &str| work.path().join(name).display().to_string();

    // The arrays go in at once (the node runs two tasks at a time); one run meanwhile.
    let arrays = [
        ("--array=1-4", "from-1"),
        ("--array=0-3", "from-0"),
        ("--array=0-9:3", "stepped"),
    ];
    let jobs: Vec<_> = arrays
        .iter()
        .map(|(array, name)| slurm.submit(&[array, script, config, &out(name)]))
        .collect();
    let not_array = slurm.submit(&[
        "--job-name=not-an-array",
        script,
        config,
        &out("not-an-array"),
    ]);
    let single = psi(work.path(), &["run", config, "--out", &out("whole"), "-q"]);
    assert!(single.status.success(), "{}", stderr(&single, work.path()));

    for (job, (array, name)) in jobs.into_iter().zip(arrays) {
        let done = slurm.wait(job, array);
        assert!(
            done.status.success(),
            "sbatch {array}: {}\n{}",
            String::from_utf8_lossy(&done.stderr),
            slurm.logs()
        );
        assert_shards_make_the_run(
            &work.path().join("whole"),
            &work.path().join(name),
            4,
            array,
        );
    }

    // A job that is not an array: psi exits 1 naming the variables, and writes nothing.
    let done = slurm.wait(not_array, "a job without --array");
    assert_eq!(done.status.code(), Some(1), "{}", slurm.logs());
    let logs = files(&slurm.path().join("jobs"));
    let (_, output) = logs
        .iter()
        .find(|(p, _)| p.to_string_lossy().starts_with("not-an-array-"))
        .expect("the job's output file");
    let output = String::from_utf8_lossy(output);
    assert!(
        output.contains(
            "is not an array job (SLURM_ARRAY_TASK_ID is unset): submit it with sbatch \
             --array=1-N, or give the shard as I/N"
        ),
        "{output}"
    );
    assert!(!work.path().join("not-an-array").exists());
}
