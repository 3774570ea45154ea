//! What the user sees while psi works: progress, warnings, errors.

use std::error::Error;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressStyle};
use psi_pipeline::Reporter;

/// `psi failed` and one `Cause:` line per link of the error chain (a link of several lines,
/// such as a list of config problems, keeps its lines indented under its `Cause:`).
pub fn failure_text(error: &dyn Error) -> String {
    let mut text = String::from("psi failed");
    let mut link: Option<&dyn Error> = Some(error);
    while let Some(e) = link {
        text.push_str("\nCause: ");
        text.push_str(&e.to_string());
        link = e.source();
    }
    text
}

/// Progress on stderr: a bar on a terminal, a line per tenth of the frames otherwise, nothing
/// when quiet.
pub struct Console {
    quiet: bool,
    bar: Mutex<Option<ProgressBar>>,
    total: AtomicUsize,
    done: AtomicUsize,
}

impl Console {
    /// A reporter; `quiet` silences everything but errors.
    pub fn new(quiet: bool) -> Self {
        Self {
            quiet,
            bar: Mutex::new(None),
            total: AtomicUsize::new(0),
            done: AtomicUsize::new(0),
        }
    }

    /// Prints a line of information (not when quiet).
    pub fn info(&self, message: &str) {
        if !self.quiet {
            match self.bar.lock().ok().and_then(|b| b.clone()) {
                Some(bar) => bar.println(message),
                None => eprintln!("{message}"),
            }
        }
    }
}

impl Reporter for Console {
    fn warn(&self, message: &str) {
        self.info(&format!("warning: {message}"));
    }

    fn begin(&self, total: usize) {
        self.total.store(total, Ordering::Relaxed);
        self.done.store(0, Ordering::Relaxed);
        if self.quiet || !std::io::stderr().is_terminal() {
            return;
        }
        let bar = ProgressBar::new(total as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:40} {pos}/{len} frames  {elapsed} (eta {eta})")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        if let Ok(mut b) = self.bar.lock() {
            *b = Some(bar);
        }
    }

    fn frame(&self, index: usize) {
        if self.quiet {
            return;
        }
        if let Some(bar) = self.bar.lock().ok().and_then(|b| b.clone()) {
            bar.inc(1);
            return;
        }
        let total = self.total.load(Ordering::Relaxed);
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if total > 0 && done * 10 / total != (done - 1) * 10 / total {
            eprintln!("{done}/{total} frames written (last: frame {index})");
        }
    }

    fn end(&self) {
        if let Some(bar) = self.bar.lock().ok().and_then(|mut b| b.take()) {
            bar.finish_and_clear();
        }
    }

    fn cancelled(&self) -> bool {
        crate::signals::interrupted()
    }
}
