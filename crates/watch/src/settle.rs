//! Waiting until saved files stop changing.

use std::path::{Path, PathBuf};
use std::time::{Duration, SystemTime};

/// What is compared between two looks at a file: its size and modification time, or `None`
/// while it does not exist.
pub type Signature = Option<(u64, Option<SystemTime>)>;

/// The signature of the file at `path` now.
pub fn signature(path: &Path) -> Signature {
    std::fs::metadata(path)
        .ok()
        .map(|m| (m.len(), m.modified().ok()))
}

/// Looks with `probe`, then `pause`s and looks again until two looks in a row agree, at most
/// `checks` more times. True when the looks agreed; false when the value was still changing
/// after the last check (the caller goes on anyway: a half-written file fails to load, and the
/// event of the rest of the write brings another generation).
pub fn settle<S: PartialEq>(
    mut probe: impl FnMut() -> S,
    mut pause: impl FnMut(),
    checks: usize,
) -> bool {
    let mut last = probe();
    for _ in 0..checks {
        pause();
        let now = probe();
        if now == last {
            return true;
        }
        last = now;
    }
    false
}

/// Waits until the size and modification time of every file in `paths` are the same twice in a
/// row, `interval` apart, trying at most `checks` times (see [`settle`]). A missing file counts
/// as stable while it stays missing.
pub fn wait_until_stable(paths: &[PathBuf], interval: Duration, checks: usize) -> bool {
    settle(
        || paths.iter().map(|p| signature(p)).collect::<Vec<_>>(),
        || std::thread::sleep(interval),
        checks,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs `settle` over a scripted sequence of looks; returns its answer and the number of
    /// pauses.
    fn run(looks: &[u32], checks: usize) -> (bool, usize) {
        let mut next = looks.iter().copied();
        let mut pauses = 0;
        let settled = settle(|| next.next(), || pauses += 1, checks);
        (settled, pauses)
    }

    #[test]
    fn settles_after_two_equal_looks() {
        let table: [(&[u32], usize, (bool, usize)); 5] = [
            (&[1, 1], 5, (true, 1)),
            (&[1, 2, 3, 3], 5, (true, 3)),
            (&[1, 2, 2, 2], 5, (true, 2)),
            // Still growing when the checks run out.
            (&[1, 2, 3, 4, 5, 6, 7], 3, (false, 3)),
            // No checks: no pause, not settled.
            (&[1, 1], 0, (false, 0)),
        ];
        for (looks, checks, expected) in table {
            assert_eq!(
                run(looks, checks),
                expected,
                "{looks:?} with {checks} checks"
            );
        }
    }

    #[test]
    fn files_settle() {
        let dir = tempfile::tempdir().unwrap();
        let (a, b) = (dir.path().join("a"), dir.path().join("missing"));
        std::fs::write(&a, "x").unwrap();
        assert!(signature(&a).is_some_and(|(len, _)| len == 1));
        assert_eq!(signature(&b), None);
        assert!(wait_until_stable(&[a, b], Duration::from_millis(1), 3));
    }
}
