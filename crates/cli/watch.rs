//! `psi watch CONFIG`: a full run like `psi run`, then one generation per saved change (see
//! `psi_watch`), one line each.
//!
//! Ctrl-C (or SIGTERM) ends the loop: a generation being written stops between frames, the
//! output folder's lock is released, and psi exits 130 (see `signals`).

use std::io::IsTerminal;
use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};

use psi_pipeline::Reporter;
use psi_watch::{Event, Options, Stop, WatchError};

use crate::Failure;
use crate::args::WatchArgs;
use crate::report::Console;
use crate::run::pipeline_failure;

/// Runs the config, then watches until the process is stopped.
pub fn watch(args: &WatchArgs) -> Result<ExitCode, Failure> {
    let console = Console::new(args.common.quiet);
    let progress = Progress {
        console: &console,
        watching: AtomicBool::new(false),
    };
    let options = Options {
        threads: args.common.thread_count(),
        poll: args.poll,
        ..Options::default()
    };
    let mut on_event = |event: Event| {
        if matches!(event, Event::Started { .. }) {
            progress.watching.store(true, Ordering::Relaxed);
        }
        match event {
            Event::Failed { error, .. } => eprintln!("error: {}", psi_watch::one_line(&error)),
            Event::Warning { message } => console.warn(&message),
            other => {
                for line in lines(&other) {
                    console.info(&line);
                }
            }
        }
    };
    let stop = Stop::new();
    let raise = stop.clone();
    crate::signals::on_stop(move || raise.stop());
    let _writing = crate::signals::Writing::begin();
    psi_watch::watch(&args.config, &options, &progress, &mut on_event, &stop).map_err(
        |e| match e {
            WatchError::Pipeline(e) => pipeline_failure(e),
            other => Failure::from(other),
        },
    )?;
    Ok(ExitCode::from(crate::signals::EXIT_INTERRUPTED))
}

/// The console, except that once watching, frames are counted only on a terminal (its bar is
/// cleared at the end): a generation leaves one line, not one per tenth of its frames.
struct Progress<'a> {
    console: &'a Console,
    watching: AtomicBool,
}

impl Reporter for Progress<'_> {
    fn warn(&self, message: &str) {
        self.console.warn(message);
    }

    fn begin(&self, total: usize) {
        self.console.begin(total);
    }

    fn frame(&self, index: usize) {
        if !self.watching.load(Ordering::Relaxed) || std::io::stderr().is_terminal() {
            self.console.frame(index);
        }
    }

    fn end(&self) {
        self.console.end();
    }

    fn cancelled(&self) -> bool {
        self.console.cancelled()
    }
}

/// What the console says about an event (failures and warnings aside).
fn lines(event: &Event) -> Vec<String> {
    match event {
        Event::Started {
            report,
            notes,
            folders,
            elapsed,
        } => {
            let mut lines: Vec<String> = notes.iter().map(|n| format!("note: {n}")).collect();
            lines.extend(report.summaries.iter().cloned());
            lines.push(format!(
                "wrote frames {}..{} ({} files) in {:.1} s; watching {} folder{} (Ctrl-C stops)",
                report.frames.start,
                report.frames.end,
                report.files.len(),
                elapsed.as_secs_f64(),
                folders.len(),
                if folders.len() == 1 { "" } else { "s" },
            ));
            lines
        }
        Event::Regenerated {
            changed,
            frames,
            elapsed,
        } if frames.is_empty() => vec![format!(
            "rewrote the manifest ({} changed, same plan) in {:.2} s",
            names(changed),
            elapsed.as_secs_f64()
        )],
        Event::Regenerated {
            changed,
            frames,
            elapsed,
        } => vec![format!(
            "regenerated frames {} ({} changed) in {:.2} s",
            ranges(frames),
            names(changed),
            elapsed.as_secs_f64()
        )],
        Event::Unchanged { files } => {
            vec![format!(
                "{} saved with no change to regenerate",
                names(files)
            )]
        }
        Event::Failed { .. } | Event::Warning { .. } => Vec::new(),
    }
}

/// File names, comma-separated.
fn names(paths: &[PathBuf]) -> String {
    let names: Vec<String> = paths
        .iter()
        .map(|p| {
            p.file_name()
                .unwrap_or(p.as_os_str())
                .to_string_lossy()
                .into_owned()
        })
        .collect();
    names.join(", ")
}

/// Sorted frames as ranges in the syntax of `--frames` (`A..B`, B excluded, or a single `A`).
fn ranges(frames: &[usize]) -> String {
    let mut runs: Vec<(usize, usize)> = Vec::new();
    for &f in frames {
        match runs.last_mut() {
            Some((_, end)) if *end == f => *end = f + 1,
            _ => runs.push((f, f + 1)),
        }
    }
    let runs: Vec<String> = runs
        .into_iter()
        .map(|(a, b)| {
            if b == a + 1 {
                a.to_string()
            } else {
                format!("{a}..{b}")
            }
        })
        .collect();
    runs.join(", ")
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::Duration;

    #[test]
    fn frames_read_as_ranges() {
        assert_eq!(ranges(&[4, 5, 6, 7, 8]), "4..9");
        assert_eq!(ranges(&[0, 1, 5, 7, 8]), "0..2, 5, 7..9");
        assert_eq!(ranges(&[3]), "3");
    }

    #[test]
    fn one_line_per_generation() {
        let event = Event::Regenerated {
            changed: vec![PathBuf::from("/p/bulged.ply")],
            frames: vec![4, 5, 6, 7, 8],
            elapsed: Duration::from_millis(310),
        };
        assert_eq!(
            lines(&event),
            ["regenerated frames 4..9 (bulged.ply changed) in 0.31 s"]
        );
        let event = Event::Unchanged {
            files: vec![PathBuf::from("/p/a.ply"), PathBuf::from("/p/b.ply")],
        };
        assert_eq!(
            lines(&event),
            ["a.ply, b.ply saved with no change to regenerate"]
        );
    }
}
