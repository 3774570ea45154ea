//! Atomic file output: every file psi writes goes through [`AtomicFile`] (or [`write_atomic`],
//! its one-call form).

use crate::error::IoError;
use std::io::{self, BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

/// A file being written in place of `path`, so that no reader ever sees half of it.
///
/// [`AtomicFile::create`] opens a new temporary file in the destination folder, named
/// `.NAME.XXXXXX.tmp` (hidden, so a folder watcher can ignore it), behind a 64 KiB buffer;
/// writes and seeks go to it. [`AtomicFile::commit`] flushes it and renames it over `path`
/// ([`tempfile::NamedTempFile::persist`]). Dropped without a commit (an error, a run that stops
/// half-way), the temporary file is removed and `path` is left as it was. The file gets the
/// usual permissions (`0o666` less the umask), not the owner-only mode of a temporary file.
///
/// This is the form for files written piece by piece over a long time (animation caches that
/// grow frame by frame); [`write_atomic`] is the form for one closure.
#[derive(Debug)]
pub struct AtomicFile {
    path: PathBuf,
    out: BufWriter<tempfile::NamedTempFile>,
}

impl AtomicFile {
    /// Starts a file that will replace `path` once committed.
    pub fn create(path: impl AsRef<Path>) -> Result<Self, IoError> {
        let path = path.as_ref();
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let prefix = format!(".{name}.");
        let mut builder = tempfile::Builder::new();
        builder.prefix(&prefix).suffix(".tmp");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            builder.permissions(std::fs::Permissions::from_mode(0o666));
        }
        let file = builder
            .tempfile_in(parent_dir(path))
            .map_err(|e| IoError::from_io(path, "cannot create a temporary file beside it", e))?;
        Ok(Self {
            path: path.to_owned(),
            out: BufWriter::with_capacity(1 << 16, file),
        })
    }

    /// The destination.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where the data is until the commit (the temporary file); readable after
    /// [`flush`](Write::flush).
    pub fn temporary_path(&self) -> &Path {
        self.out.get_ref().path()
    }

    /// A new unnamed temporary file in the destination folder, removed by the system when it
    /// is closed: room for data that the file gathers before it can place it (a part that
    /// comes after another still growing), on the same disk as the file itself.
    pub fn scratch(&self) -> Result<std::fs::File, IoError> {
        tempfile::tempfile_in(parent_dir(&self.path))
            .map_err(|e| IoError::from_io(&self.path, "cannot create a scratch file beside it", e))
    }

    /// Flushes the data and renames the temporary file over the destination.
    pub fn commit(self) -> Result<(), IoError> {
        let path = self.path;
        let file = self
            .out
            .into_inner()
            .map_err(|e| IoError::from_io(&path, "cannot write", e.into_error()))?;
        file.persist(&path).map_err(|e| {
            IoError::from_io(&path, "cannot rename the finished file into place", e.error)
        })?;
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.out.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.out.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.out.flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.out.seek(pos)
    }
}

/// The folder a file goes to (`.` for a bare name).
fn parent_dir(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Writes a file so that no reader ever sees half of it.
///
/// `write` fills an [`AtomicFile`] for `path`; once it returns `Ok`, the file is committed. On
/// any error the temporary file is removed and `path` is left as it was.
pub fn write_atomic<F>(path: impl AsRef<Path>, write: F) -> Result<(), IoError>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let mut file = AtomicFile::create(path)?;
    write(&mut file).map_err(|e| IoError::from_io(file.path(), "cannot write", e))?;
    file.commit()
}

/// [`write_atomic`] for bytes that are already in memory.
pub fn write_atomic_bytes(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic(path, |w| w.write_all(bytes))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn committed_files_appear_whole_and_dropped_ones_vanish() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("a.bin");
        std::fs::write(&path, b"old").unwrap();
        let mut file = AtomicFile::create(&path).unwrap();
        file.write_all(b"xxxxnew data").unwrap();
        file.seek(SeekFrom::Start(0)).unwrap();
        file.write_all(b"head").unwrap();
        file.flush().unwrap();
        let temporary = file.temporary_path().to_owned();
        assert!(temporary.starts_with(dir.path()));
        assert_eq!(std::fs::read(&temporary).unwrap(), b"headnew data");
        assert_eq!(
            std::fs::read(&path).unwrap(),
            b"old",
            "not replaced before the commit"
        );
        file.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"headnew data");
        assert!(!temporary.exists());

        let mut file = AtomicFile::create(&path).unwrap();
        file.write_all(b"half").unwrap();
        drop(file);
        assert_eq!(std::fs::read(&path).unwrap(), b"headnew data");
        let names: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(names.len(), 1, "the temporary file is gone");
    }
}
