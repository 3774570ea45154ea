//! What a run promises about its output folder: no manifest that disagrees with the files,
//! one writer at a time (parts of one run side by side), no leftovers of earlier runs, and
//! config values found wrong with the meshes named by their line.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use psi_pipeline::{PipelineError, Reporter, Selection, Silent, prepare};

/// A folder with the bar meshes and configs written into it.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        common::copy_bar_meshes(dir.path());
        Self { dir }
    }

    /// A two-key sequence from `a` to `b` of `frames` frames into `out`, plus `extra` lines.
    fn config(&self, name: &str, a: &str, b: &str, frames: usize, extra: &str) -> Config {
        let text = format!(
            "[models]\na = \"{a}.ply\"\nb = \"{b}.ply\"\n\n[sequence]\nframes = {frames}\n{extra}\n\
             [output]\ndir = \"out\"\n"
        );
        let path = self.dir.path().join(name);
        std::fs::write(&path, &text).unwrap();
        let config = psi_config::load(&path).unwrap();
        Config {
            text: config.text,
            plan: config.plan,
        }
    }

    fn out(&self) -> PathBuf {
        self.dir.path().join("out")
    }
}

struct Config {
    text: String,
    plan: psi_config::Plan,
}

impl Config {
    fn run(&self, selection: &Selection, reporter: &dyn Reporter) -> Result<(), PipelineError> {
        prepare(&self.plan, 2)?.run(selection, 2, &self.text, reporter)?;
        Ok(())
    }
}

/// Asks the run to stop once `after` frames are written (what Ctrl-C does).
struct StopAfter {
    after: usize,
    written: AtomicUsize,
}

impl StopAfter {
    fn new(after: usize) -> Self {
        Self {
            after,
            written: AtomicUsize::new(0),
        }
    }
}

impl Reporter for StopAfter {
    fn warn(&self, _: &str) {}
    fn begin(&self, _: usize) {}
    fn frame(&self, _: usize) {
        self.written.fetch_add(1, Ordering::SeqCst);
    }
    fn end(&self) {}
    fn cancelled(&self) -> bool {
        self.written.load(Ordering::SeqCst) >= self.after
    }
}

/// Runs `during` once, while the run it reports on is writing its second frame (and holds its
/// output folder).
struct During<'a> {
    during: Mutex<Option<Box<dyn FnOnce() + Send + 'a>>>,
}

impl<'a> During<'a> {
    fn new(during: impl FnOnce() + Send + 'a) -> Self {
        Self {
            during: Mutex::new(Some(Box::new(during))),
        }
    }
}

impl Reporter for During<'_> {
    fn warn(&self, _: &str) {}
    fn begin(&self, _: usize) {}
    fn frame(&self, index: usize) {
        if index % 6 == 1
            && let Some(f) = self.during.lock().unwrap().take()
        {
            f();
        }
    }
    fn end(&self) {}
}

/// Every manifest in `out`, checked file by file: each listed file exists with the listed
/// hash. Returns the manifests' names.
fn check_manifests(out: &Path) -> Vec<String> {
    let mut names = Vec::new();
    for entry in std::fs::read_dir(out).unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if !(name.starts_with("manifest") && name.ends_with(".json")) {
            continue;
        }
        let manifest: serde_json::Value =
            serde_json::from_slice(&std::fs::read(entry.path()).unwrap()).unwrap();
        for file in manifest["files"].as_array().unwrap() {
            let path = out.join(file["path"].as_str().unwrap());
            let bytes = std::fs::read(&path)
                .unwrap_or_else(|e| panic!("{name} lists {}: {e}", path.display()));
            assert_eq!(
                blake3::hash(&bytes).to_hex().as_str(),
                file["blake3"].as_str().unwrap(),
                "{name} disagrees with {}",
                path.display()
            );
        }
        names.push(name);
    }
    names.sort();
    names
}

/// Every file under `dir`, relative, with its bytes.
fn files(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut out = BTreeMap::new();
    for entry in std::fs::read_dir(dir).unwrap().flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if entry.file_type().unwrap().is_dir() {
            for (n, b) in files(&entry.path()) {
                out.insert(format!("{name}/{n}"), b);
            }
        } else {
            out.insert(name, std::fs::read(entry.path()).unwrap());
        }
    }
    out
}

/// `a` and `b` hold the same files with the same bytes, but for the manifests (which name
/// their config).
fn assert_same(a: &Path, b: &Path) {
    let outputs = |dir: &Path| -> BTreeMap<String, blake3::Hash> {
        files(dir)
            .into_iter()
            .filter(|(n, _)| !n.starts_with("manifest"))
            .map(|(n, bytes)| (n, blake3::hash(&bytes)))
            .collect()
    };
    assert_eq!(outputs(a), outputs(b));
}

fn names(dir: &Path) -> Vec<String> {
    files(dir).into_keys().collect()
}

#[test]
fn a_stopped_rerun_leaves_no_manifest_that_disagrees_with_the_folder() {
    let f = Fixture::new();
    let first = f.config("first.toml", "straight", "bent", 12, "");
    first.run(&Selection::default(), &Silent).unwrap();
    assert_eq!(check_manifests(&f.out()), ["manifest.json"]);
    let other = f.config("other.toml", "straight", "bulged", 12, "");
    match other.run(&Selection::default(), &StopAfter::new(4)) {
        Err(PipelineError::Interrupted { written: 4 }) => {}
        other => panic!("{other:?}"),
    }
    assert_eq!(check_manifests(&f.out()), Vec::<String>::new());
    assert!(
        names(&f.out()).iter().all(|n| !n.ends_with(".tmp")),
        "{:?}",
        names(&f.out())
    );

    // A part's own manifest goes too when the same frames are written again.
    let part = Selection {
        frames: Some(0..6),
        shard: None,
    };
    first.run(&part, &Silent).unwrap();
    assert_eq!(check_manifests(&f.out()), ["manifest.frames-0-6.json"]);
    assert!(matches!(
        other.run(&part, &StopAfter::new(2)),
        Err(PipelineError::Interrupted { written: 2 })
    ));
    assert_eq!(check_manifests(&f.out()), Vec::<String>::new());

    // Run to the end, the new manifest is there and right.
    other.run(&Selection::default(), &Silent).unwrap();
    assert_eq!(check_manifests(&f.out()), ["manifest.json"]);
}

#[test]
fn a_shorter_rerun_leaves_exactly_its_frames_and_no_temporary_files() {
    let f = Fixture::new();
    f.config("long.toml", "straight", "bent", 12, "")
        .run(&Selection::default(), &Silent)
        .unwrap();
    let out = f.out();
    std::fs::write(out.join("frames/0010.ply"), "edited by hand").unwrap();
    std::fs::write(out.join("frames/notes.txt"), "mine").unwrap();
    std::fs::write(out.join("frames/.0003.ply.Ab12Cd.tmp"), "killed").unwrap();
    std::fs::write(out.join(".metrics.csv.Zz99zz.tmp"), "killed").unwrap();
    std::fs::write(out.join("frames/.keep.tmp"), "not psi's name").unwrap();
    f.config("short.toml", "straight", "bent", 5, "")
        .run(&Selection::default(), &Silent)
        .unwrap();
    assert_eq!(
        names(&out),
        [
            "frames/.keep.tmp",
            "frames/0000.ply",
            "frames/0001.ply",
            "frames/0002.ply",
            "frames/0003.ply",
            "frames/0004.ply",
            "frames/0010.ply",
            "frames/notes.txt",
            "manifest.json",
            "metrics.csv",
            "report.png",
        ]
    );
    assert_eq!(check_manifests(&out), ["manifest.json"]);
}

#[test]
fn a_second_writer_is_refused_and_the_first_stays_consistent() {
    let f = Fixture::new();
    let first = f.config("first.toml", "straight", "bent", 12, "");
    let other = f.config("other.toml", "straight", "bulged", 12, "");
    let refused = Mutex::new(None);
    let during = During::new(|| {
        *refused.lock().unwrap() = Some(other.run(&Selection::default(), &Silent));
    });
    first.run(&Selection::default(), &during).unwrap();
    drop(during);
    match refused.into_inner().unwrap() {
        Some(Err(e @ PipelineError::Busy { .. })) => {
            let message = e.to_string();
            assert!(
                message.contains(&f.out().display().to_string()),
                "{message}"
            );
            assert!(
                message.contains(&format!("pid {}", std::process::id())),
                "{message}"
            );
            assert!(e.is_user_error());
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(check_manifests(&f.out()), ["manifest.json"]);
    let whole = f.config("again.toml", "straight", "bent", 12, "");
    let copy = tempfile::tempdir().unwrap();
    let mut plan = whole.plan.clone();
    plan.output.dir = copy.path().to_path_buf();
    prepare(&plan, 1)
        .unwrap()
        .run(&Selection::default(), 1, &first.text, &Silent)
        .unwrap();
    assert_same(&f.out(), copy.path());

    // A session that holds its folder (psi watch) keeps others out between its runs.
    let session = prepare(&first.plan, 1).unwrap();
    session.hold_folder(&first.text).unwrap();
    assert!(matches!(
        other.run(&Selection::default(), &Silent),
        Err(PipelineError::Busy { .. })
    ));
    session
        .run_frames(&[3, 4], 1, &first.text, &Silent)
        .unwrap();
    drop(session);
    other.run(&Selection::default(), &Silent).unwrap();
}

#[test]
fn parts_of_one_run_write_side_by_side_and_others_wait_their_turn() {
    let f = Fixture::new();
    let config = f.config("run.toml", "straight", "bent", 12, "");
    let other = f.config("other.toml", "straight", "bulged", 12, "");
    let shard = |i: usize| Selection {
        frames: None,
        shard: Some((i, 2)),
    };
    let inner = Mutex::new(None);
    let second = During::new(|| {
        let refused = other.run(&shard(2), &Silent);
        let whole = config.run(&Selection::default(), &Silent);
        let joined = config.run(&shard(2), &Silent);
        *inner.lock().unwrap() = Some((refused, whole, joined));
    });
    config.run(&shard(1), &second).unwrap();
    drop(second);
    let (refused, whole, joined) = inner.into_inner().unwrap().unwrap();
    assert!(
        matches!(
            refused,
            Err(PipelineError::Busy {
                same_run: false,
                ..
            })
        ),
        "{refused:?}"
    );
    assert!(
        matches!(whole, Err(PipelineError::Busy { same_run: true, .. })),
        "{whole:?}"
    );
    joined.unwrap();
    assert_eq!(
        check_manifests(&f.out()),
        ["manifest.frames-0-6.json", "manifest.frames-6-12.json"]
    );
    let parts = files(&f.out());
    assert!(
        !parts.contains_key(".psi.lock"),
        "the last part removes the lock"
    );
    let single = tempfile::tempdir().unwrap();
    let mut plan = config.plan.clone();
    plan.output.dir = single.path().to_path_buf();
    prepare(&plan, 1)
        .unwrap()
        .run(&Selection::default(), 1, &config.text, &Silent)
        .unwrap();
    let frames = |all: BTreeMap<String, Vec<u8>>| -> BTreeMap<String, Vec<u8>> {
        all.into_iter()
            .filter(|(n, _)| n.starts_with("frames/"))
            .collect()
    };
    let whole = files(single.path());
    assert_eq!(frames(parts).len(), 12);
    assert!(
        frames(files(&f.out())) == frames(whole),
        "the parts' frames differ"
    );
}

#[test]
fn config_values_found_wrong_with_the_meshes_name_their_line() {
    let f = Fixture::new();
    let anchors = f.config(
        "anchor.toml",
        "straight",
        "bent",
        3,
        "\n[method]\ntranslation = { anchor = [0, 5000] }\n",
    );
    let message = match prepare(&anchors.plan, 1) {
        Err(e) => e.to_string(),
        Ok(_) => panic!("an anchor beyond the mesh was accepted"),
    };
    assert!(
        message.contains("anchor.toml:9: method.translation.anchor: vertex id 5000 is beyond the reference model's 1466 vertices"),
        "{message}"
    );
    let blend = f.config(
        "blend.toml",
        "straight",
        "bent",
        3,
        "mode = \"blend\"\nextrapolate = true\n[[sequence.weights]]\nat = 0.0\na = 1e308\nb = 1e308\n",
    );
    let message = match blend.run(&Selection::default(), &Silent) {
        Err(e) => e.to_string(),
        Ok(()) => panic!("non-finite positions were written"),
    };
    assert!(
        message.contains(
            "blend.toml:9: sequence.weights: the blend weights of frames 0..3 make vertex"
        ),
        "{message}"
    );
    assert_eq!(check_manifests(&f.out()), Vec::<String>::new());
}
