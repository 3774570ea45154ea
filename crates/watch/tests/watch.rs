//! The watch loop with real files in a temporary folder and the real watcher: every kind of save
//! ends with the outputs a fresh run on the final inputs writes, byte for byte; a broken edit
//! keeps every output; a config edit takes effect. Every wait is bounded: a test waits for the
//! loop's events, at most [`PATIENCE`] each, and never sleeps longer than an edit needs.

use std::collections::BTreeMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, channel};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use psi_pipeline::Silent;
use psi_watch::{Event, Options, Stop, WatchError};

/// The longest any test waits for one event.
const PATIENCE: Duration = Duration::from_secs(20);

const MESHES: [&str; 3] = ["straight.ply", "bent.ply", "bulged.ply"];

fn config_text(frames: usize) -> String {
    format!(
        r#"
[models]
straight = "straight.ply"
bent = "bent.ply"
bulged = "bulged.ply"

[sequence]
frames = {frames}
keys = ["straight", "bent", "bulged"]

[output]
dir = "out"
"#
    )
}

fn bar(name: &str) -> Vec<u8> {
    let meshes = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/meshes/bar");
    std::fs::read(meshes.join(name)).unwrap()
}

/// The straight bar moved by `dy`: a valid edit of any key (same connectivity).
fn moved(dy: f64) -> Vec<u8> {
    let dir = tempfile::tempdir().unwrap();
    let straight = dir.path().join("straight.ply");
    std::fs::write(&straight, bar("straight.ply")).unwrap();
    let mesh = psi_io::read_mesh(&straight).unwrap();
    let positions: Vec<_> = mesh
        .mesh
        .positions()
        .iter()
        .map(|p| *p + psi_mesh::DVec3::Y * dy)
        .collect();
    let out = dir.path().join("moved.ply");
    psi_io::write_ply(
        &out,
        &positions,
        mesh.mesh.faces(),
        &mesh.attributes,
        Default::default(),
    )
    .unwrap();
    std::fs::read(out).unwrap()
}

/// A folder with the three bar meshes and `run.toml`.
fn setup(frames: usize) -> (tempfile::TempDir, PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    for name in MESHES {
        std::fs::write(dir.path().join(name), bar(name)).unwrap();
    }
    let config_path = dir.path().join("run.toml");
    std::fs::write(&config_path, config_text(frames)).unwrap();
    (dir, config_path)
}

/// Every file under `dir/out`, relative, but for the lock a running watch holds (`.psi.lock`,
/// removed when it ends); in the manifest, `dir` reads `<DIR>`.
fn outputs(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, at: &Path, into: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for entry in std::fs::read_dir(at).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                walk(root, &path, into);
            } else {
                into.insert(
                    path.strip_prefix(root).unwrap().to_path_buf(),
                    std::fs::read(&path).unwrap(),
                );
            }
        }
    }
    let out = dir.join("out");
    let mut files = BTreeMap::new();
    walk(&out, &out, &mut files);
    files.remove(Path::new(".psi.lock"));
    if let Some(manifest) = files.get_mut(Path::new("manifest.json")) {
        let text = String::from_utf8(manifest.clone()).unwrap();
        *manifest = text
            .replace(&dir.display().to_string(), "<DIR>")
            .into_bytes();
    }
    files
}

/// What a fresh run (`psi run`) writes for the inputs and config now in `dir`, run in another
/// folder.
fn fresh(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    let other = tempfile::tempdir().unwrap();
    for name in MESHES.iter().copied().chain(["run.toml"]) {
        std::fs::copy(dir.join(name), other.path().join(name)).unwrap();
    }
    let config = other.path().join("run.toml");
    let text = std::fs::read_to_string(&config).unwrap();
    let plan = psi_config::load(&config).unwrap().plan;
    let all: Vec<usize> = (0..plan.sequence.frames).collect();
    psi_pipeline::prepare(&plan, 1)
        .unwrap()
        .run_frames(&all, 1, &text, &Silent)
        .unwrap();
    outputs(other.path())
}

fn differences(a: &BTreeMap<PathBuf, Vec<u8>>, b: &BTreeMap<PathBuf, Vec<u8>>) -> Vec<String> {
    let mut out = Vec::new();
    for (path, bytes) in a {
        match b.get(path) {
            None => out.push(format!("{} only in the watched folder", path.display())),
            Some(other) if other != bytes => out.push(format!("{} differs", path.display())),
            Some(_) => {}
        }
    }
    for path in b.keys().filter(|p| !a.contains_key(*p)) {
        out.push(format!("{} only in the fresh run", path.display()));
    }
    out
}

#[track_caller]
fn assert_same(a: &BTreeMap<PathBuf, Vec<u8>>, b: &BTreeMap<PathBuf, Vec<u8>>) {
    let diff = differences(a, b);
    assert!(diff.is_empty(), "{diff:#?}");
}

/// A watch loop on its own thread, observed through its events.
struct Watching {
    events: Receiver<Event>,
    stop: Stop,
    thread: Option<JoinHandle<Result<(), WatchError>>>,
}

impl Watching {
    fn start(config: &Path, poll: bool) -> Self {
        Self::with(
            config,
            Options {
                threads: 2,
                poll,
                ..Options::default()
            },
        )
    }

    fn with(config: &Path, options: Options) -> Self {
        let (tx, events) = channel();
        let stop = Stop::new();
        let (config, flag) = (config.to_path_buf(), stop.clone());
        let thread = std::thread::spawn(move || {
            psi_watch::watch(
                &config,
                &options,
                &Silent,
                &mut |e| {
                    let _ = tx.send(e);
                },
                &flag,
            )
        });
        let watching = Self {
            events,
            stop,
            thread: Some(thread),
        };
        match watching.next() {
            Event::Started { report, .. } => {
                assert_eq!(report.manifest, Path::new("manifest.json"))
            }
            other => panic!("expected the first run, got {other:?}"),
        }
        watching
    }

    /// The next event, within [`PATIENCE`].
    #[track_caller]
    fn next(&self) -> Event {
        self.events
            .recv_timeout(PATIENCE)
            .unwrap_or_else(|e| panic!("no event within {PATIENCE:?}: {e}"))
    }

    /// The next event that is not a warning.
    #[track_caller]
    fn outcome(&self) -> Event {
        loop {
            match self.next() {
                Event::Warning { message } => eprintln!("warning: {message}"),
                other => return other,
            }
        }
    }

    /// Waits for generations until the outputs of `dir` equal `expected`, within [`PATIENCE`] in
    /// all; returns the events of the generations so far.
    #[track_caller]
    fn until_outputs(&self, dir: &Path, expected: &BTreeMap<PathBuf, Vec<u8>>) -> Vec<Event> {
        let start = Instant::now();
        let mut seen = Vec::new();
        while let Some(left) = PATIENCE.checked_sub(start.elapsed()) {
            if let Ok(event) = self.events.recv_timeout(left) {
                let warning = matches!(event, Event::Warning { .. });
                seen.push(event);
                if !warning && differences(&outputs(dir), expected).is_empty() {
                    // The outputs may come from a later generation whose event is queued.
                    seen.extend(self.events.try_iter());
                    return seen;
                }
            }
        }
        assert_same(&outputs(dir), expected);
        seen
    }

    fn finish(mut self) {
        self.stop.stop();
        let thread = self.thread.take().unwrap();
        let start = Instant::now();
        while !thread.is_finished() {
            assert!(start.elapsed() < PATIENCE, "the loop did not stop");
            std::thread::sleep(Duration::from_millis(10));
        }
        thread.join().unwrap().unwrap();
    }
}

impl Drop for Watching {
    fn drop(&mut self) {
        self.stop.stop();
    }
}

/// Saves like most editors: a new file beside it, renamed over the old one.
fn save_by_rename(path: &Path, bytes: &[u8]) {
    let partial = path.with_extension("saving");
    std::fs::write(&partial, bytes).unwrap();
    std::fs::rename(&partial, path).unwrap();
}

#[track_caller]
fn regenerated(event: Event) -> (Vec<PathBuf>, Vec<usize>) {
    match event {
        Event::Regenerated {
            changed, frames, ..
        } => (changed, frames),
        other => panic!("expected a regeneration, got {other:?}"),
    }
}

#[track_caller]
fn failed(event: Event) -> String {
    match event {
        Event::Failed { error, .. } => error.to_string(),
        other => panic!("expected a failure, got {other:?}"),
    }
}

#[test]
fn a_rename_over_save_regenerates_the_segment_next_to_its_key() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, false);
    let bulged = dir.path().join("bulged.ply");
    let saved = Instant::now();
    save_by_rename(&bulged, &moved(1.0));
    let event = watching.outcome();
    eprintln!("save to regeneration: {:?} ({event:?})", saved.elapsed());
    let (changed, frames) = regenerated(event);
    assert_eq!(changed, vec![bulged]);
    // Frames 4..9 read the segment bent → bulged.
    assert_eq!(frames, vec![4, 5, 6, 7, 8]);
    assert_same(&outputs(dir.path()), &fresh(dir.path()));
    // The generation read every input and wrote the outputs: neither is a change. (Half a
    // second is more than a batch and its stability wait.)
    let quiet = watching.events.recv_timeout(Duration::from_millis(500));
    assert!(quiet.is_err(), "a generation set off another: {quiet:?}");
    watching.finish();
}

#[test]
fn an_in_place_write_regenerates() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, false);
    // Truncate, then write in two parts: the loop waits until the size stops changing.
    let bytes = moved(0.5);
    let mut file = truncated(&dir.path().join("bent.ply"));
    file.write_all(&bytes[..bytes.len() / 2]).unwrap();
    file.flush().unwrap();
    std::thread::sleep(Duration::from_millis(20));
    file.write_all(&bytes[bytes.len() / 2..]).unwrap();
    drop(file);
    // On a loaded machine the first half may still be loaded alone, and fail: the second half's
    // events then regenerate.
    let event = loop {
        match watching.outcome() {
            Event::Failed { error, .. } => eprintln!("half a file: {error}"),
            other => break other,
        }
    };
    let (changed, frames) = regenerated(event);
    assert_eq!(changed, vec![dir.path().join("bent.ply")]);
    assert_eq!(frames, (0..9).collect::<Vec<_>>());
    assert_same(&outputs(dir.path()), &fresh(dir.path()));
    watching.finish();
}

#[test]
fn a_deleted_then_recreated_input_fails_then_regenerates() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, false);
    let before = outputs(dir.path());
    let bulged = dir.path().join("bulged.ply");
    std::fs::remove_file(&bulged).unwrap();
    let message = failed(watching.outcome());
    assert!(message.contains("bulged.ply"), "{message}");
    assert_same(&outputs(dir.path()), &before);
    std::fs::write(&bulged, moved(-1.0)).unwrap();
    let (changed, _) = regenerated(watching.outcome());
    assert_eq!(changed, vec![bulged]);
    assert_same(&outputs(dir.path()), &fresh(dir.path()));
    watching.finish();
}

#[test]
fn a_slow_writer_gets_no_error_for_its_pieces() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, false);
    // A program writes the file in place in six pieces, 200 ms apart: longer than the stability
    // wait, so the loop loads half files; their failures are not reported while pieces keep
    // coming, and the end regenerates.
    let bytes = moved(0.5);
    let mut file = truncated(&dir.path().join("bent.ply"));
    for piece in bytes.chunks(bytes.len().div_ceil(6)) {
        file.write_all(piece).unwrap();
        file.flush().unwrap();
        std::thread::sleep(Duration::from_millis(200));
    }
    drop(file);
    let events = watching.until_outputs(dir.path(), &fresh(dir.path()));
    let failures: Vec<&Event> = events
        .iter()
        .filter(|e| matches!(e, Event::Failed { .. }))
        .collect();
    assert!(failures.is_empty(), "{failures:#?}");
    watching.finish();
}

#[test]
fn a_burst_of_edits_while_generations_run_ends_in_the_final_state() {
    let (dir, config) = setup(9);
    // Batches of at most 150 ms and a single stability look (by default the loop waits up to a
    // second for a file that keeps changing, longer than this burst): generations come out of
    // the burst while edits go on arriving.
    let watching = Watching::with(
        &config,
        Options {
            threads: 2,
            batch_cap: Duration::from_millis(150),
            settle_checks: 1,
            ..Options::default()
        },
    );
    let shapes = [bar("bulged.ply"), moved(2.0)];
    let bulged = dir.path().join("bulged.ply");
    // In place, 10 ms apart, until a generation has come out of the burst and ten edits more
    // (however slow the machine: the burst outlasts a generation), ending on the moved bar.
    let (mut edits, mut during, mut after) = (0, 0, 0);
    while after < 10 || edits % 2 == 1 {
        std::fs::write(&bulged, &shapes[edits % 2]).unwrap();
        edits += 1;
        std::thread::sleep(Duration::from_millis(10));
        during += watching
            .events
            .try_iter()
            .filter(|e| matches!(e, Event::Regenerated { .. } | Event::Unchanged { .. }))
            .count();
        after += usize::from(during > 0);
        assert!(edits < 3000, "no generation during {edits} edits");
    }
    // The last edit wrote the moved bar, which differs from the first run's input.
    let expected = fresh(dir.path());
    let seen = watching.until_outputs(dir.path(), &expected);
    let failures: Vec<_> = seen
        .iter()
        .filter(|e| matches!(e, Event::Failed { .. }))
        .collect();
    assert!(failures.is_empty(), "{failures:#?}");
    eprintln!("{edits} edits, {during} generations during them");
    watching.finish();
}

#[test]
fn a_broken_edit_keeps_every_output_and_the_next_good_save_regenerates() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, false);
    let before = outputs(dir.path());
    let bent = dir.path().join("bent.ply");
    let straight = psi_io::read_mesh(dir.path().join("straight.ply")).unwrap();
    let faces: String = straight
        .mesh
        .faces()
        .iter()
        .map(|f| format!("3 {} {} {}\n", f[0], f[1], f[2]))
        .collect();
    let ascii = |vertices: &[String], faces: &str, count: usize| {
        format!(
            "ply\nformat ascii 1.0\nelement vertex {}\nproperty float x\nproperty float y\n\
             property float z\nelement face {count}\nproperty list uchar int vertex_indices\n\
             end_header\n{}\n{faces}",
            vertices.len(),
            vertices.join("\n")
        )
    };
    let mut vertices: Vec<String> = straight
        .mesh
        .positions()
        .iter()
        .map(|p| format!("{} {} {}", p.x, p.y, p.z))
        .collect();
    vertices[7] = "nan 0 0".to_string();
    let broken = [
        // Does not parse.
        "ply\nformat ascii 1.0\nelement vertex 3\n".to_string(),
        // A valid mesh with the wrong vertex count.
        ascii(
            &["0 0 0", "1 0 0", "0 1 0"].map(String::from),
            "3 0 1 2\n",
            1,
        ),
        // A non-finite coordinate.
        ascii(&vertices, &faces, straight.mesh.faces().len()),
    ];
    for (i, text) in broken.iter().enumerate() {
        save_by_rename(&bent, text.as_bytes());
        let message = failed(watching.outcome());
        assert!(message.contains("bent.ply"), "edit {i}: {message}");
        assert_same(&outputs(dir.path()), &before);
    }
    save_by_rename(&bent, &moved(0.25));
    regenerated(watching.outcome());
    assert_same(&outputs(dir.path()), &fresh(dir.path()));
    watching.finish();
}

#[test]
fn a_config_edit_that_changes_the_frame_count_takes_effect() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, false);
    let before = outputs(dir.path());
    // A broken config is a failed generation: every output stays.
    save_by_rename(
        &config,
        b"[models]\nstraight = \"straight.ply\"\n[sequence]\nframes = \"x\"\n",
    );
    let message = failed(watching.outcome());
    assert!(message.contains("run.toml"), "{message}");
    assert_same(&outputs(dir.path()), &before);
    // Fewer frames: 0005 … 0008 go away, as from a fresh run into an empty folder.
    save_by_rename(&config, config_text(5).as_bytes());
    let (changed, frames) = regenerated(watching.outcome());
    assert_eq!(changed, vec![config.clone()]);
    assert_eq!(frames, (0..5).collect::<Vec<_>>());
    let now = outputs(dir.path());
    assert!(!now.contains_key(Path::new("frames/0005.ply")));
    assert_same(&now, &fresh(dir.path()));
    // Only a comment: same plan, but the manifest hashes the text.
    let mut commented = config_text(5);
    commented.push_str("# the same plan\n");
    save_by_rename(&config, commented.as_bytes());
    let (changed, frames) = regenerated(watching.outcome());
    assert_eq!((changed, frames), (vec![config.clone()], vec![]));
    assert_same(&outputs(dir.path()), &fresh(dir.path()));
    watching.finish();
}

#[test]
fn a_model_moved_to_another_folder_is_watched_there() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, false);
    let other = dir.path().join("other");
    std::fs::create_dir(&other).unwrap();
    let moved_bulged = other.join("bulged.ply");
    std::fs::write(&moved_bulged, bar("bulged.ply")).unwrap();
    let text = config_text(9).replace("\"bulged.ply\"", "\"other/bulged.ply\"");
    save_by_rename(&config, text.as_bytes());
    let (changed, _) = regenerated(watching.outcome());
    assert_eq!(changed, vec![config.clone()]);
    save_by_rename(&moved_bulged, &moved(1.5));
    let (changed, frames) = regenerated(watching.outcome());
    assert_eq!(changed, vec![moved_bulged]);
    assert_eq!(frames, vec![4, 5, 6, 7, 8]);
    watching.finish();
}

#[test]
fn polling_sees_a_save() {
    let (dir, config) = setup(9);
    let watching = Watching::start(&config, true);
    let bulged = dir.path().join("bulged.ply");
    save_by_rename(&bulged, &moved(1.0));
    let (changed, frames) = regenerated(watching.outcome());
    assert_eq!(changed, vec![bulged]);
    assert_eq!(frames, vec![4, 5, 6, 7, 8]);
    assert_same(&outputs(dir.path()), &fresh(dir.path()));
    watching.finish();
}

/// The file at `path`, emptied and open for writing in place (as an editor that does not
/// write a new file and rename it).
fn truncated(path: &Path) -> std::fs::File {
    std::fs::OpenOptions::new()
        .write(true)
        .truncate(true)
        .open(path)
        .unwrap()
}
