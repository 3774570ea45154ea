//! Ctrl-C (SIGINT) and SIGTERM.
//!
//! While psi writes (a run's frames, the whole of `psi watch`), the first signal asks it to
//! stop between frames: workers stop taking frames, every file written so far is whole, no
//! manifest is written for the run, and psi exits 130. Before anything is written (reading and
//! factoring), or at a second signal, psi exits 130 at once; what it leaves then is what a
//! kill leaves, and the next run tidies it (psi's temporary files, stale manifests).

use std::sync::OnceLock;
use std::sync::atomic::{AtomicBool, Ordering};

/// The exit code of a run stopped by a signal (128 + SIGINT, the shell's convention).
pub const EXIT_INTERRUPTED: u8 = 130;

static INTERRUPTED: AtomicBool = AtomicBool::new(false);
static WRITING: AtomicBool = AtomicBool::new(false);
static ON_STOP: OnceLock<Box<dyn Fn() + Send + Sync>> = OnceLock::new();

/// Installs the handler (once per process; later calls do nothing).
pub fn install() {
    let _ = ctrlc::set_handler(|| {
        if INTERRUPTED.swap(true, Ordering::SeqCst) || !WRITING.load(Ordering::SeqCst) {
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
        eprintln!("psi: stopping after the frame being written (Ctrl-C again stops at once)");
        if let Some(stop) = ON_STOP.get() {
            stop();
        }
    });
}

/// True once a signal asked psi to stop.
pub fn interrupted() -> bool {
    INTERRUPTED.load(Ordering::SeqCst)
}

/// Runs `stop` (once) when a signal arrives while writing (`psi watch` ends its loop).
pub fn on_stop(stop: impl Fn() + Send + Sync + 'static) {
    let _ = ON_STOP.set(Box::new(stop));
}

/// While alive, a signal stops psi between frames instead of at once.
pub struct Writing;

impl Writing {
    /// Starts the writing phase.
    pub fn begin() -> Self {
        WRITING.store(true, Ordering::SeqCst);
        Writing
    }
}

impl Drop for Writing {
    fn drop(&mut self) {
        WRITING.store(false, Ordering::SeqCst);
    }
}
