//! `psi watch`: the design card's watch-folder regeneration. An artist edits a mesh, saves, and
//! the in-between frames and previews update by themselves.
//!
//! [`watch`] runs the whole pipeline once, like `psi run`, then waits for changes and runs
//! *generations*, one after another:
//!
//! ```text
//!  notify (inotify, FSEvents, … or polling)   folders of the config and of every input
//!    └▶ debouncer (~100 ms)                   renames stitched, bursts merged
//!        └▶ filter                            inputs and config by exact path; no temp files,
//!            │                                nothing inside the output folder, no reads
//!            └▶ batch (~100 ms quiet, ≤ 1 s)  several files saved together: one generation
//!                └▶ stability wait            size and mtime the same twice, 50 ms apart
//!                    └▶ generation            Prepared::update, then only the frames that
//!                                             read a changed input are written
//! ```
//!
//! **Folders, not files.** Editors save by writing a new file and renaming it over the old one
//! (or by truncating and writing in place, or by deleting and recreating); a watch on the file
//! would end with the first rename. Every folder that holds the config or an input is watched,
//! non-recursively, and the pure [`Filter`] keeps the events of the files that matter. A config
//! edit that moves a model to another folder changes the watched folders after its generation;
//! a watched folder that is deleted is watched again once it is back.
//!
//! **What a generation redoes.** The pipeline's [`Prepared::update`] re-reads the inputs,
//! compares content hashes, and returns the frames that read a changed model (in a key
//! sequence, the segments next to the changed key); a new reference or domain model, or a
//! different plan, means every frame. A config change re-loads the plan first. Frames no
//! longer written by the new plan (a shorter sequence) are removed, so the output folder ends as
//! a fresh `psi run` into an empty folder would leave it.
//!
//! **A broken edit** (a mesh that does not parse, a wrong vertex count, non-finite values, a
//! config with errors) is a failed generation: [`Event::Failed`] carries the error, the session
//! and every output stay as they were, and watching goes on; the next good save regenerates. A
//! broken config is re-read at every following generation until it loads.
//!
//! **Nothing is dropped, nothing stale wins.** Events that arrive while a generation runs wait
//! in the channel and make the next batch; since every generation re-reads the files, the
//! newest content is what the next generation sees. Generations run one after another on the
//! thread that called [`watch`], so frames of an outdated generation can never be written after
//! those of a newer one.
//!
//! **Known limits of file watching** (`notify`'s documentation): network drives often send no
//! events, so [`Options::poll`] scans the folders instead (every 500 ms, comparing contents);
//! inotify has a per-user limit of watches, and reaching it is reported with how to raise
//! `fs.inotify.max_user_watches` ([`WatchError::Limit`]).
//!
//! Tests observe the loop through its [`Event`]s (wait on them with a timeout, never sleep) and
//! end it with a [`Stop`].

#![deny(missing_docs)]

mod filter;
mod generation;
mod settle;
mod watches;

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc::{Receiver, RecvTimeoutError};
use std::time::{Duration, Instant};

use notify_debouncer_full::DebounceEventResult;
use psi_pipeline::{PipelineError, Prepared, Reporter, RunReport};

pub use filter::{Filter, changes_content, is_temporary};
pub use settle::{Signature, settle, signature, wait_until_stable};

use generation::{State, load_config};
use watches::Watches;

/// How often the loop looks at the [`Stop`] flag while nothing happens.
const TICK: Duration = Duration::from_millis(100);

/// How [`watch`] watches.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Options {
    /// Worker threads for reading and for frames.
    pub threads: usize,
    /// Scan the folders instead of asking the system for events (network drives).
    pub poll: bool,
    /// How often a scan runs with [`Options::poll`].
    pub poll_interval: Duration,
    /// The debouncer's delay, and how long a batch waits for more events after the last one.
    pub debounce: Duration,
    /// The longest a batch waits for more events from its first one on.
    pub batch_cap: Duration,
    /// The pause between two looks at a changed file's size and modification time.
    pub settle_interval: Duration,
    /// How many more looks are taken at most before loading the file anyway.
    pub settle_checks: usize,
    /// How long a file must stay unchanged after a generation that failed on it before the
    /// failure is reported (a program writing a file in pieces fails the generations of its
    /// pieces; only the end counts).
    pub failure_quiet: Duration,
}

impl Default for Options {
    /// One thread per core, native events, 100 ms batches capped at 1 s, stability looks 50 ms
    /// apart (at most 20), a failure reported after 1 s without change, polling every 500 ms
    /// when asked.
    fn default() -> Self {
        Self {
            threads: std::thread::available_parallelism().map_or(1, |n| n.get()),
            poll: false,
            poll_interval: Duration::from_millis(500),
            debounce: Duration::from_millis(100),
            batch_cap: Duration::from_secs(1),
            settle_interval: Duration::from_millis(50),
            settle_checks: 20,
            failure_quiet: Duration::from_secs(1),
        }
    }
}

/// Ends a running [`watch`] from another thread (or a signal handler): the loop returns within
/// about 100 ms, or once the generation in progress is written.
#[derive(Debug, Clone, Default)]
pub struct Stop(Arc<AtomicBool>);

impl Stop {
    /// A flag not yet raised.
    pub fn new() -> Self {
        Self::default()
    }

    /// Asks the loop to end.
    pub fn stop(&self) {
        self.0.store(true, Ordering::Relaxed);
    }

    /// True once [`Stop::stop`] was called.
    pub fn is_stopped(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}

/// What the watch loop did, reported as it happens.
#[derive(Debug)]
pub enum Event {
    /// The first run wrote every frame; watching has begun.
    Started {
        /// What the run wrote.
        report: RunReport,
        /// What the readers noted about the inputs.
        notes: Vec<String>,
        /// The folders watched.
        folders: Vec<PathBuf>,
        /// How long loading and the first run took.
        elapsed: Duration,
    },
    /// A generation wrote the frames that depend on what changed.
    Regenerated {
        /// The files whose change led to it: the config, or the inputs whose content changed.
        changed: Vec<PathBuf>,
        /// The frames written again, sorted; empty when only the manifest was rewritten (the
        /// config's text changed but not its meaning).
        frames: Vec<usize>,
        /// From the start of the generation (after the batch and the stability wait) to the
        /// last file written.
        elapsed: Duration,
    },
    /// Files were saved with the content they had: nothing to do.
    Unchanged {
        /// The files the events named.
        files: Vec<PathBuf>,
    },
    /// A generation failed; the outputs and the session are those of the last good one.
    Failed {
        /// The files the events named.
        files: Vec<PathBuf>,
        /// Why.
        error: PipelineError,
    },
    /// A problem with watching itself (a folder that cannot be watched, the watch limit,
    /// events lost), or an input that is not watched; the loop goes on.
    Warning {
        /// What happened, in one line.
        message: String,
    },
}

/// Why [`watch`] could not start or had to end.
#[derive(Debug, thiserror::Error)]
pub enum WatchError {
    /// The config or an input is broken, or the first run failed.
    #[error(transparent)]
    Pipeline(#[from] PipelineError),
    /// The file watcher could not be created.
    #[error("cannot start watching files (`--poll` scans folders instead)")]
    Start(#[source] notify::Error),
    /// A folder could not be watched.
    #[error("cannot watch {}", folder.display())]
    Watch {
        /// The folder.
        folder: PathBuf,
        /// What notify said.
        #[source]
        source: notify::Error,
    },
    /// The system's limit of watches is reached (inotify's `max_user_watches`).
    #[error(
        "cannot watch {}: the system's limit of file watches is reached; raise it with \
         `sudo sysctl fs.inotify.max_user_watches=524288` (put the same setting in a file under \
         /etc/sysctl.d/ to keep it after a reboot), or scan the folders with `psi watch --poll`",
        folder.display()
    )]
    Limit {
        /// The folder that could not be watched.
        folder: PathBuf,
    },
    /// The file watcher stopped sending events.
    #[error("the file watcher stopped unexpectedly")]
    Ended,
}

impl WatchError {
    /// The error of watching `folder` failing with `error`: [`WatchError::Limit`] for the watch
    /// limit, [`WatchError::Watch`] otherwise.
    pub fn watching(folder: &Path, error: notify::Error) -> Self {
        match error.kind {
            notify::ErrorKind::MaxFilesWatch => WatchError::Limit {
                folder: folder.to_path_buf(),
            },
            _ => WatchError::Watch {
                folder: folder.to_path_buf(),
                source: error,
            },
        }
    }
}

/// An error and its causes on one line (a line per generation): the links of the chain joined
/// by `: `, leaving out a link whose text the line holds already (an I/O error quoted by the
/// error that wraps it); the lines of a link of several (a list of config problems) follow its
/// first after a space, separated by `; `.
pub fn one_line(error: &dyn std::error::Error) -> String {
    let mut line = String::new();
    let mut link = Some(error);
    while let Some(e) = link {
        let text = e.to_string();
        if !line.contains(&text) {
            for (i, part) in text.lines().map(str::trim).enumerate() {
                let separator = match i {
                    0 if line.is_empty() => "",
                    0 => ": ",
                    1 => " ",
                    _ => "; ",
                };
                line.push_str(separator);
                line.push_str(part);
            }
        }
        link = e.source();
    }
    line
}

/// Runs the config at `config` once, then regenerates whatever depends on each saved change
/// until `stop` is raised.
///
/// Progress of every run goes to `reporter`; what the loop does goes to `on_event`, on the
/// calling thread, as it happens (the first run's [`Event::Started`], then one event per
/// generation). A broken config or input at the start, or a folder that cannot be watched, is
/// an error; later, the same problems are [`Event::Failed`] or [`Event::Warning`] and the loop
/// goes on.
pub fn watch(
    config: &Path,
    options: &Options,
    reporter: &dyn Reporter,
    on_event: &mut dyn FnMut(Event),
    stop: &Stop,
) -> Result<(), WatchError> {
    let config = std::path::absolute(config).unwrap_or_else(|_| config.to_path_buf());
    let start = Instant::now();
    let (plan, text) = load_config(&config)?;
    // Watch before the first run, so that a save during it is not missed.
    let (mut watches, events) = Watches::new(options)?;
    let filter = Filter::new(&plan);
    if let Some(error) = watches.sync(&filter.folders()).failures.into_iter().next() {
        return Err(error);
    }
    warn_ignored(&filter, on_event);
    let session = psi_pipeline::prepare(&plan, options.threads)?;
    session.hold_folder(&text)?;
    for warning in &session.warnings {
        reporter.warn(warning);
    }
    let report = session.run(
        &psi_pipeline::Selection::default(),
        options.threads,
        &text,
        reporter,
    )?;
    let mut state = State::new(&session, text, &report, options.threads, reporter);
    on_event(Event::Started {
        report,
        notes: session.notes.clone(),
        folders: watches.folders(),
        elapsed: start.elapsed(),
    });
    let mut session: Prepared = session;
    while let Some(changed) = next_batch(
        &events,
        &state.filter,
        &mut watches,
        options,
        stop,
        on_event,
    )? {
        let files: Vec<PathBuf> = changed.iter().cloned().collect();
        wait_until_stable(&files, options.settle_interval, options.settle_checks);
        let signatures: Vec<Signature> = files.iter().map(|f| signature(f)).collect();
        let before = state.filter.clone();
        let (next, event) = state.generation(session, &changed);
        session = next;
        if matches!(event, Event::Failed { .. }) && still_written(&files, signatures, options, stop)
        {
            // A program is still writing the file: its next save brings the generation that
            // counts, and this failure says nothing about it.
            continue;
        }
        // Watch the folders of a changed config before saying the generation is done: a save
        // that follows the report must be seen.
        if state.filter != before {
            warn_ignored(&state.filter, on_event);
            let synced = watches.sync(&state.filter.folders());
            for error in synced.failures {
                on_event(Event::Warning {
                    message: one_line(&error),
                });
            }
        }
        on_event(event);
    }
    Ok(())
}

/// True when a file of `files` changes within [`Options::failure_quiet`] of `signatures` (taken
/// before a generation that failed): a program is still writing it.
fn still_written(
    files: &[PathBuf],
    signatures: Vec<Signature>,
    options: &Options,
    stop: &Stop,
) -> bool {
    let deadline = Instant::now() + options.failure_quiet;
    loop {
        if files
            .iter()
            .map(|f| signature(f))
            .ne(signatures.iter().cloned())
        {
            return true;
        }
        let now = Instant::now();
        if now >= deadline || stop.is_stopped() {
            return false;
        }
        std::thread::sleep(options.settle_interval.min(deadline - now));
    }
}

/// Reports the inputs that lie in the output folder (their changes are ignored).
fn warn_ignored(filter: &Filter, on_event: &mut dyn FnMut(Event)) {
    for path in filter.ignored() {
        on_event(Event::Warning {
            message: format!(
                "{} lies inside the output folder: psi watch ignores its changes",
                path.display()
            ),
        });
    }
}

/// Waits for the next batch of changes that matter: the first such event, then more until none
/// came for [`Options::debounce`] or [`Options::batch_cap`] has passed. `None` once `stop` is
/// raised. Meanwhile, folders whose watch failed are tried again; a folder watched again counts
/// as a change of every file in it.
fn next_batch(
    events: &Receiver<DebounceEventResult>,
    filter: &Filter,
    watches: &mut Watches,
    options: &Options,
    stop: &Stop,
    on_event: &mut dyn FnMut(Event),
) -> Result<Option<BTreeSet<PathBuf>>, WatchError> {
    let mut changed = BTreeSet::new();
    let mut first: Option<Instant> = None;
    let mut last: Option<Instant> = None;
    loop {
        if stop.is_stopped() {
            return Ok(None);
        }
        let wait = match (first, last) {
            (Some(first), Some(last)) => options
                .debounce
                .saturating_sub(last.elapsed())
                .min(options.batch_cap.saturating_sub(first.elapsed())),
            _ => TICK,
        };
        let mut mattered = false;
        match events.recv_timeout(wait) {
            Ok(Ok(batch)) => {
                for event in batch {
                    if event.need_rescan() {
                        changed.extend(filter.files().map(Path::to_path_buf));
                        mattered = true;
                    }
                    if !changes_content(&event.kind) {
                        continue;
                    }
                    for path in &event.paths {
                        if filter.matters(path) {
                            changed.insert(path.clone());
                            mattered = true;
                        } else {
                            watches.saw(path);
                        }
                    }
                }
            }
            Ok(Err(errors)) => {
                for error in errors {
                    let message = match error.paths.first().cloned() {
                        Some(folder) => one_line(&WatchError::watching(&folder, error)),
                        None => format!("file watching: {error}"),
                    };
                    on_event(Event::Warning { message });
                }
            }
            Err(RecvTimeoutError::Timeout) => {}
            Err(RecvTimeoutError::Disconnected) => return Err(WatchError::Ended),
        }
        if watches.incomplete() {
            let synced = watches.sync(&filter.folders());
            for folder in synced.recovered {
                mattered = true;
                changed.extend(
                    filter
                        .files()
                        .filter(|f| f.parent() == Some(folder.as_path()))
                        .map(Path::to_path_buf),
                );
            }
            for error in synced.failures {
                on_event(Event::Warning {
                    message: one_line(&error),
                });
            }
        }
        if mattered {
            let now = Instant::now();
            first.get_or_insert(now);
            last = Some(now);
        }
        if let (Some(f), Some(l)) = (first, last)
            && (l.elapsed() >= options.debounce || f.elapsed() >= options.batch_cap)
        {
            return Ok(Some(changed));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_watch_limit_says_how_to_raise_it() {
        let folder = Path::new("/p");
        let limit =
            WatchError::watching(folder, notify::Error::new(notify::ErrorKind::MaxFilesWatch));
        let text = one_line(&limit);
        assert!(matches!(limit, WatchError::Limit { .. }), "{text}");
        assert!(
            text.starts_with("cannot watch /p: the system's limit"),
            "{text}"
        );
        assert!(text.contains("fs.inotify.max_user_watches"), "{text}");
        assert!(text.contains("--poll"), "{text}");
        let missing = WatchError::watching(folder, notify::Error::path_not_found());
        assert_eq!(one_line(&missing), "cannot watch /p: No path was found.");
    }

    #[test]
    fn errors_fit_on_one_line() {
        let errors = psi_config::parse("[models]\na = 1\n", Path::new("/p/run.toml")).unwrap_err();
        assert_eq!(
            one_line(&PipelineError::Config(errors)),
            "2 problems in the configuration: /p/run.toml:2: models.a: expected a string, found \
             an integer; /p/run.toml:1: sequence: missing [sequence] (at least `frames`)"
        );
        // The I/O error's text is in its wrapper's message already: not twice.
        let io = std::io::Error::other("disk full");
        let error = PipelineError::Io(psi_io::IoError::from_io("/p/a.ply", "cannot read", io));
        assert_eq!(one_line(&error), "/p/a.ply: cannot read: disk full");
    }
}
