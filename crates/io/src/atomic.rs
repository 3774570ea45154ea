//! Atomic file output: every file psi writes goes through [`write_atomic`].

use crate::error::IoError;
use std::io::{self, BufWriter, Write};
use std::path::Path;

/// Writes a file so that no reader ever sees half of it.
///
/// `write` fills a buffered writer on a new temporary file in the destination folder, named
/// `.NAME.XXXXXX.tmp` (hidden, so a folder watcher can ignore it); once it returns `Ok` and the
/// data is flushed, the temporary file is renamed over `path`
/// ([`tempfile::NamedTempFile::persist`]). On any error the temporary file is removed and
/// `path` is left as it was. The file gets the usual permissions (`0o666` less the umask), not
/// the owner-only mode of a temporary file.
pub fn write_atomic<F>(path: impl AsRef<Path>, write: F) -> Result<(), IoError>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let path = path.as_ref();
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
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
        .tempfile_in(dir)
        .map_err(|e| IoError::from_io(path, "cannot create a temporary file beside it", e))?;
    let mut out = BufWriter::with_capacity(1 << 16, file);
    write(&mut out).map_err(|e| IoError::from_io(path, "cannot write", e))?;
    let file = out
        .into_inner()
        .map_err(|e| IoError::from_io(path, "cannot write", e.into_error()))?;
    file.persist(path).map_err(|e| {
        IoError::from_io(path, "cannot rename the finished file into place", e.error)
    })?;
    Ok(())
}

/// [`write_atomic`] for bytes that are already in memory.
pub fn write_atomic_bytes(path: impl AsRef<Path>, bytes: &[u8]) -> Result<(), IoError> {
    write_atomic(path, |w| w.write_all(bytes))
}
