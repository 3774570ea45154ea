//! The folder watches: a debounced notify watcher (native or polling) and the set of folders it
//! watches.

use std::collections::BTreeSet;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, channel};

use notify::{PollWatcher, RecommendedWatcher, RecursiveMode};
use notify_debouncer_full::{
    DebounceEventResult, Debouncer, NoCache, RecommendedCache, new_debouncer_opt,
};

use crate::{Options, WatchError};

/// The debouncer with the watcher chosen by [`Options::poll`]. Dropping it stops watching, so
/// it lives as long as [`Watches`].
enum Debounced {
    Native(Debouncer<RecommendedWatcher, RecommendedCache>),
    Poll(Debouncer<PollWatcher, NoCache>),
}

/// What a [`Watches::sync`] did.
#[derive(Default)]
pub(crate) struct Synced {
    /// Folders watched again after their watch had failed or their folder had gone: their
    /// files may have changed meanwhile.
    pub recovered: Vec<PathBuf>,
    /// Folders that could not be watched (each reported once, until it recovers).
    pub failures: Vec<WatchError>,
}

/// The watched folders, each non-recursively.
pub(crate) struct Watches {
    debouncer: Debounced,
    active: BTreeSet<PathBuf>,
    /// Folders wanted but not watched: their watch failed, or the folder went away.
    failed: BTreeSet<PathBuf>,
}

impl Watches {
    /// A watcher with no folder yet, and the channel its batches of events arrive on.
    pub fn new(options: &Options) -> Result<(Self, Receiver<DebounceEventResult>), WatchError> {
        let (tx, rx) = channel();
        let tick = Some(options.debounce / 4);
        let debouncer = if options.poll {
            let config = notify::Config::default()
                .with_poll_interval(options.poll_interval)
                // Modification times are compared in whole seconds: hash the contents too, so
                // two saves within a second are seen.
                .with_compare_contents(true);
            new_debouncer_opt(options.debounce, tick, tx, NoCache, config).map(Debounced::Poll)
        } else {
            new_debouncer_opt(
                options.debounce,
                tick,
                tx,
                RecommendedCache::new(),
                notify::Config::default(),
            )
            .map(Debounced::Native)
        }
        .map_err(WatchError::Start)?;
        let watches = Self {
            debouncer,
            active: BTreeSet::new(),
            failed: BTreeSet::new(),
        };
        Ok((watches, rx))
    }

    /// Watches exactly the folders in `wanted`: stops watching the others, starts on the new
    /// ones, and tries again those whose watch had failed.
    pub fn sync(&mut self, wanted: &BTreeSet<PathBuf>) -> Synced {
        let mut synced = Synced::default();
        for folder in self.active.difference(wanted).cloned().collect::<Vec<_>>() {
            // The folder may be gone already; its watch is then gone too.
            let _ = match &mut self.debouncer {
                Debounced::Native(d) => d.unwatch(&folder),
                Debounced::Poll(d) => d.unwatch(&folder),
            };
            self.active.remove(&folder);
        }
        self.failed.retain(|f| wanted.contains(f));
        for folder in wanted.difference(&self.active).cloned().collect::<Vec<_>>() {
            let result = match &mut self.debouncer {
                Debounced::Native(d) => d.watch(&folder, RecursiveMode::NonRecursive),
                Debounced::Poll(d) => d.watch(&folder, RecursiveMode::NonRecursive),
            };
            match result {
                Ok(()) => {
                    if self.failed.remove(&folder) {
                        synced.recovered.push(folder.clone());
                    }
                    self.active.insert(folder);
                }
                Err(error) => {
                    if self.failed.insert(folder.clone()) {
                        synced.failures.push(WatchError::watching(&folder, error));
                    }
                }
            }
        }
        synced
    }

    /// True while some wanted folder is not watched (worth another [`Watches::sync`] soon).
    pub fn incomplete(&self) -> bool {
        !self.failed.is_empty()
    }

    /// Notes that an event named `path`: when it is a watched folder that no longer exists,
    /// its watch is gone with it, and the folder is watched again once it is back.
    pub fn saw(&mut self, path: &Path) {
        if self.active.contains(path) && !path.is_dir() {
            let _ = match &mut self.debouncer {
                Debounced::Native(d) => d.unwatch(path),
                Debounced::Poll(d) => d.unwatch(path),
            };
            self.active.remove(path);
            self.failed.insert(path.to_path_buf());
        }
    }

    /// The folders watched now.
    pub fn folders(&self) -> Vec<PathBuf> {
        self.active.iter().cloned().collect()
    }
}
