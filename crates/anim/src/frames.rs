//! What every writer shares: checking frames as they arrive, and files that wait for the end.

use psi_io::{AtomicFile, ErrorKind, IoError};
use psi_mesh::DVec3;
use std::io::Write;
use std::path::{Path, PathBuf};

/// Counts the frames a writer is given and turns each into `f32` positions, with the checks
/// every format needs: the vertex count, finite values that fit a 32-bit float, and no frame
/// past the header's count.
#[derive(Debug)]
pub(crate) struct Frames {
    path: PathBuf,
    vertex_count: usize,
    expected: usize,
    pushed: usize,
    f32s: Vec<[f32; 3]>,
}

impl Frames {
    pub fn new(path: &Path, vertex_count: usize, expected: usize) -> Self {
        Self {
            path: path.to_owned(),
            vertex_count,
            expected,
            pushed: 0,
            f32s: Vec::with_capacity(vertex_count),
        }
    }

    /// The next frame's index and its positions in single precision.
    pub fn next(&mut self, positions: &[DVec3]) -> Result<(usize, &[[f32; 3]]), IoError> {
        let k = self.pushed;
        let bad = |what: String| Err(IoError::new(&self.path, ErrorKind::Mismatch, what));
        if k == self.expected {
            return bad(format!(
                "frame {k} given, but the animation was declared with {} frames",
                self.expected
            ));
        }
        if positions.len() != self.vertex_count {
            return bad(format!(
                "frame {k} has {} vertices, the animation {}",
                positions.len(),
                self.vertex_count
            ));
        }
        self.f32s.clear();
        for (v, p) in positions.iter().enumerate() {
            let q = [p.x as f32, p.y as f32, p.z as f32];
            if !q.iter().all(|x| x.is_finite()) {
                return bad(format!(
                    "frame {k}, vertex {v}: {p} is not a finite 32-bit position"
                ));
            }
            self.f32s.push(q);
        }
        self.pushed += 1;
        Ok((k, &self.f32s))
    }

    /// Fails unless every declared frame was given.
    pub fn check_complete(&self) -> Result<(), IoError> {
        if self.pushed == self.expected {
            Ok(())
        } else {
            Err(IoError::new(
                &self.path,
                ErrorKind::Mismatch,
                format!(
                    "only {} of the {} declared frames were given; nothing written",
                    self.pushed, self.expected
                ),
            ))
        }
    }
}

/// A written file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Written {
    /// Where it is.
    pub path: PathBuf,
    /// Its size in bytes.
    pub bytes: u64,
    /// What a user should know about it (frames left out, …), one sentence each.
    pub notes: Vec<String>,
}

/// A file complete in its temporary place, waiting to be renamed over its destination (so that
/// a set of files goes into place only once all of them are complete).
#[derive(Debug)]
pub(crate) struct Finished {
    pub file: AtomicFile,
    pub notes: Vec<String>,
}

impl Finished {
    /// Flushes the file so that its temporary copy can be read.
    pub fn flush(&mut self) -> Result<(), IoError> {
        let path = self.file.path().to_owned();
        self.file
            .flush()
            .map_err(|e| IoError::from_io(path, "cannot write", e))
    }

    /// Renames the file into place.
    pub fn commit(mut self) -> Result<Written, IoError> {
        self.flush()?;
        let path = self.file.path().to_owned();
        let bytes = std::fs::metadata(self.file.temporary_path())
            .map_err(|e| IoError::from_io(&path, "cannot read back", e))?
            .len();
        self.file.commit()?;
        Ok(Written {
            path,
            bytes,
            notes: self.notes,
        })
    }
}

/// An I/O error about `path` while writing.
pub(crate) fn write_error(path: &Path) -> impl Fn(std::io::Error) -> IoError + '_ {
    move |e| IoError::from_io(path, "cannot write", e)
}
