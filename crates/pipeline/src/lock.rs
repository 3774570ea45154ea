//! The output folder's lock, `.psi.lock`: one run writes into a folder at a time, except the
//! parts (shards, frame ranges) of one run, which write side by side.
//!
//! The lock is an advisory `flock` on `.psi.lock` ([`std::fs::File::try_lock`]). The file
//! records who holds it: the run (a hash of psi's version, the config's text and every input's
//! hash) and the holders' process ids. A whole-sequence run holds it exclusively. A part takes
//! it exclusively too while it tidies the folder (see `cleanup`), then shares it; another part
//! of the same run joins the shared lock, waiting while the first is still tidying. Anything
//! else is refused with [`PipelineError::Busy`], naming the folder and the holders. The system
//! drops the lock when its process ends, however it ends; the last holder to leave removes the
//! file, so a finished folder holds only outputs.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use psi_io::IoError;

use crate::PipelineError;

/// The lock file's name in the output folder.
pub(crate) const LOCK_FILE: &str = ".psi.lock";

/// How long a part of a run waits for another part of the same run to finish tidying.
const PART_WAIT: Duration = Duration::from_secs(60);
/// How long anyone waits for a holder to write its record (a holder writes it at once).
const RECORD_WAIT: Duration = Duration::from_millis(500);
/// Pause between tries.
const RETRY: Duration = Duration::from_millis(20);

/// How a run uses its output folder.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Access {
    /// The whole sequence: nobody else writes.
    Whole,
    /// Part of the sequence: other parts of the same run may write beside it.
    Part,
}

/// A held lock on an output folder; dropping it releases it.
#[derive(Debug)]
pub(crate) struct FolderLock {
    file: File,
    path: PathBuf,
    /// The folder.
    pub(crate) dir: PathBuf,
    access: Access,
    /// True while this holder holds the lock exclusively (it may tidy the folder).
    pub(crate) alone: bool,
}

/// What a lock file says about its holders.
#[derive(Debug, Default, PartialEq)]
struct Record {
    run: String,
    access: Option<Access>,
    pids: Vec<u32>,
}

impl Record {
    fn parse(text: &str) -> Self {
        let mut record = Record::default();
        for line in text.lines() {
            match line.split_once(' ') {
                Some(("run", id)) => record.run = id.to_string(),
                Some(("access", "whole")) => record.access = Some(Access::Whole),
                Some(("access", "part")) => record.access = Some(Access::Part),
                Some(("pid", pid)) => record.pids.extend(pid.parse::<u32>().ok()),
                _ => {}
            }
        }
        record
    }
}

/// Takes the lock of `dir` for `run` (exclusively, [`FolderLock::alone`], when nobody holds
/// it).
pub(crate) fn acquire(dir: &Path, run: &str, access: Access) -> Result<FolderLock, PipelineError> {
    let path = dir.join(LOCK_FILE);
    let io = |e: std::io::Error| IoError::from_io(&path, "cannot lock the output folder with", e);
    let start = Instant::now();
    loop {
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) if still_at(&file, &path) => {
                write_record(&file, run, access).map_err(io)?;
                return Ok(FolderLock {
                    file,
                    path,
                    dir: dir.to_path_buf(),
                    access,
                    alone: true,
                });
            }
            // The last holder removed the file after this one opened it: open the new one.
            Ok(()) => continue,
            Err(TryLockError::WouldBlock) => {}
            Err(TryLockError::Error(e)) => return Err(io(e).into()),
        }
        let record = read_record(&path);
        let same_part =
            access == Access::Part && record.run == run && record.access == Some(Access::Part);
        if same_part {
            match file.try_lock_shared() {
                Ok(()) if still_at(&file, &path) => {
                    OpenOptions::new()
                        .append(true)
                        .open(&path)
                        .and_then(|mut f| writeln!(f, "pid {}", std::process::id()))
                        .map_err(io)?;
                    return Ok(FolderLock {
                        file,
                        path,
                        dir: dir.to_path_buf(),
                        access,
                        alone: false,
                    });
                }
                Ok(()) => continue,
                Err(TryLockError::WouldBlock) => {}
                Err(TryLockError::Error(e)) => return Err(io(e).into()),
            }
        }
        let waited = start.elapsed();
        if waited >= PART_WAIT || (!same_part && waited >= RECORD_WAIT) {
            return Err(PipelineError::Busy {
                dir: dir.to_path_buf(),
                pids: record.pids,
                same_run: record.run == run,
            });
        }
        std::thread::sleep(RETRY);
    }
}

impl FolderLock {
    /// Ends the exclusive phase of a part: other parts of the same run may join from now on.
    pub(crate) fn share(&mut self) -> Result<(), PipelineError> {
        if self.access == Access::Part && self.alone {
            self.file.try_lock_shared().map_err(|e| {
                let e = match e {
                    TryLockError::Error(e) => e,
                    TryLockError::WouldBlock => std::io::ErrorKind::WouldBlock.into(),
                };
                IoError::from_io(&self.path, "cannot share the lock of the output folder", e)
            })?;
            self.alone = false;
        }
        Ok(())
    }
}

impl Drop for FolderLock {
    /// The last holder (the one that can hold the lock exclusively) removes the lock file;
    /// closing the file releases the lock.
    fn drop(&mut self) {
        if self.file.try_lock().is_ok() && still_at(&self.file, &self.path) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// True when `path` still names the open `file` (no leaving holder removed it in between).
fn still_at(file: &File, path: &Path) -> bool {
    #[cfg(unix)]
    {
        use std::os::unix::fs::MetadataExt;
        match (file.metadata(), std::fs::metadata(path)) {
            (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
            _ => false,
        }
    }
    #[cfg(not(unix))]
    {
        let _ = (file, path);
        true
    }
}

fn write_record(mut file: &File, run: &str, access: Access) -> std::io::Result<()> {
    file.set_len(0)?;
    file.seek(SeekFrom::Start(0))?;
    let access = match access {
        Access::Whole => "whole",
        Access::Part => "part",
    };
    write!(
        file,
        "psi output folder lock\nrun {run}\naccess {access}\npid {}\n",
        std::process::id()
    )?;
    file.flush()
}

fn read_record(path: &Path) -> Record {
    let mut text = String::new();
    match File::open(path).and_then(|mut f| f.read_to_string(&mut text)) {
        Ok(_) => Record::parse(&text),
        Err(_) => Record::default(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn one_whole_run_at_a_time() {
        let dir = tempfile::tempdir().unwrap();
        let first = acquire(dir.path(), "run-a", Access::Whole).unwrap();
        assert!(first.alone);
        for (run, access) in [
            ("run-a", Access::Whole),
            ("run-a", Access::Part),
            ("run-b", Access::Part),
        ] {
            match acquire(dir.path(), run, access) {
                Err(PipelineError::Busy { dir: d, pids, .. }) => {
                    assert_eq!(d, dir.path());
                    assert_eq!(pids, vec![std::process::id()]);
                }
                other => panic!("{other:?}"),
            }
        }
        drop(first);
        assert!(
            !dir.path().join(LOCK_FILE).exists(),
            "the last holder removes the file"
        );
        let again = acquire(dir.path(), "run-b", Access::Whole).unwrap();
        assert!(again.alone);
    }

    #[test]
    fn parts_of_one_run_share_and_others_are_refused() {
        let dir = tempfile::tempdir().unwrap();
        let mut first = acquire(dir.path(), "run-a", Access::Part).unwrap();
        assert!(first.alone);
        first.share().unwrap();
        let second = acquire(dir.path(), "run-a", Access::Part).unwrap();
        assert!(!second.alone, "a part joining another tidies nothing");
        assert!(matches!(
            acquire(dir.path(), "run-b", Access::Part),
            Err(PipelineError::Busy {
                same_run: false,
                ..
            })
        ));
        assert!(matches!(
            acquire(dir.path(), "run-a", Access::Whole),
            Err(PipelineError::Busy { same_run: true, .. })
        ));
        drop(first);
        assert!(
            dir.path().join(LOCK_FILE).exists(),
            "the second part still holds it"
        );
        drop(second);
        assert!(!dir.path().join(LOCK_FILE).exists());
    }

    #[test]
    fn a_part_waits_while_the_first_part_tidies() {
        let dir = tempfile::tempdir().unwrap();
        let mut first = acquire(dir.path(), "run-a", Access::Part).unwrap();
        let joiner = {
            let dir = dir.path().to_path_buf();
            std::thread::spawn(move || acquire(&dir, "run-a", Access::Part).map(|l| l.alone))
        };
        std::thread::sleep(Duration::from_millis(700));
        first.share().unwrap();
        assert!(!joiner.join().unwrap().unwrap());
    }

    #[test]
    fn records_read_back() {
        let r = Record::parse("psi output folder lock\nrun abc\naccess part\npid 12\npid 15\n");
        assert_eq!(
            r,
            Record {
                run: "abc".into(),
                access: Some(Access::Part),
                pids: vec![12, 15]
            }
        );
    }
}
