//! PC2 and MDD point caches: a small header, then every frame's positions as `f32` triples.
//!
//! **PC2** (3ds Max's Point Cache 2; read by Blender's Mesh Cache modifier and 3ds Max's Point
//! Cache modifier), little-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 12 | `"POINTCACHE2\0"` |
//! | 4 | `i32` version, 1 |
//! | 4 | `i32` vertex count |
//! | 4 | `f32` start frame: the header's `first_frame` |
//! | 4 | `f32` sample rate, in frames per sample: 1 (a sample every frame) |
//! | 4 | `i32` sample count: the frame count |
//! | 12 × vertices × samples | `f32` x y z, vertex by vertex, sample by sample |
//!
//! Blender's Mesh Cache modifier uses the start and rate only in its *Seconds* time mode; in its
//! default *Frame* mode the modifier's own Frame Start says which scene frame shows the first
//! sample (`MOD_meshcache_pc2.cc`).
//!
//! **MDD** (LightWave's point cache; read by Blender's Mesh Cache modifier, Houdini's MDD SOP
//! and three.js's `MDDLoader`), big-endian:
//!
//! | bytes | field |
//! |---|---|
//! | 4 | `i32` frame count |
//! | 4 | `i32` vertex count |
//! | 4 × frames | `f32` time of each frame in seconds: `k / fps`, from 0 (as Blender's MDD exporter writes them; three.js plays them as the clip's key times) |
//! | 12 × vertices × frames | `f32` x y z, vertex by vertex, frame by frame |
//!
//! Both headers hold the frame count, which the [`Header`] declares up front, so each frame is
//! appended as it arrives and nothing is rewritten; a run that stops early leaves no file.

use crate::frames::{Finished, Frames, Written, write_error};
use crate::header::Header;
use psi_io::{AtomicFile, ErrorKind, IoError};
use psi_mesh::DVec3;
use std::io::Write;
use std::path::Path;

/// Which point cache.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum PointCache {
    /// PC2, little-endian, with a start frame and a sample rate.
    Pc2,
    /// MDD, big-endian, with a time per frame.
    Mdd,
}

impl PointCache {
    /// Size of the file for `vertices` and `frames`, in bytes.
    pub fn file_size(self, vertices: usize, frames: usize) -> u64 {
        let data = 12 * vertices as u64 * frames as u64;
        match self {
            PointCache::Pc2 => 32 + data,
            PointCache::Mdd => 8 + 4 * frames as u64 + data,
        }
    }

    fn put_f32(self, out: &mut Vec<u8>, x: f32) {
        out.extend_from_slice(&match self {
            PointCache::Pc2 => x.to_le_bytes(),
            PointCache::Mdd => x.to_be_bytes(),
        });
    }
}

/// Largest frame number that PC2's `f32` start frame holds exactly.
const PC2_EXACT_FRAME: i64 = 1 << 24;

/// A PC2 or MDD file being written frame by frame.
#[derive(Debug)]
pub struct PointCacheWriter {
    kind: PointCache,
    file: AtomicFile,
    frames: Frames,
    buf: Vec<u8>,
}

impl PointCacheWriter {
    /// Starts `path` (its temporary file) and writes the header.
    pub fn create(
        path: impl AsRef<Path>,
        header: &Header,
        kind: PointCache,
    ) -> Result<Self, IoError> {
        let path = path.as_ref();
        header.check(path)?;
        if kind == PointCache::Pc2 && header.first_frame.abs() > PC2_EXACT_FRAME {
            return Err(IoError::new(
                path,
                ErrorKind::Mismatch,
                format!(
                    "first frame {} does not fit PC2's 32-bit float start frame exactly",
                    header.first_frame
                ),
            ));
        }
        let n = header.vertex_count();
        let count = header.frame_count;
        let mut buf = Vec::with_capacity(12 * n);
        match kind {
            PointCache::Pc2 => {
                buf.extend_from_slice(b"POINTCACHE2\0");
                for x in [1, n as i32] {
                    buf.extend_from_slice(&x.to_le_bytes());
                }
                kind.put_f32(&mut buf, header.first_frame as f32);
                kind.put_f32(&mut buf, 1.0);
                buf.extend_from_slice(&(count as i32).to_le_bytes());
            }
            PointCache::Mdd => {
                for x in [count as i32, n as i32] {
                    buf.extend_from_slice(&x.to_be_bytes());
                }
            }
        }
        let mut file = AtomicFile::create(path)?;
        file.write_all(&buf).map_err(write_error(path))?;
        if kind == PointCache::Mdd {
            // The times, a block at a time, so that memory does not follow the frame count.
            for start in (0..count).step_by(1 << 14) {
                buf.clear();
                for k in start..count.min(start + (1 << 14)) {
                    kind.put_f32(&mut buf, (k as f64 / header.fps) as f32);
                }
                file.write_all(&buf).map_err(write_error(path))?;
            }
        }
        Ok(Self {
            kind,
            file,
            frames: Frames::new(path, n, count),
            buf,
        })
    }

    /// Appends the next frame.
    pub fn push(&mut self, positions: &[DVec3]) -> Result<(), IoError> {
        let (_, points) = self.frames.next(positions)?;
        self.buf.clear();
        for &x in points.iter().flatten() {
            self.kind.put_f32(&mut self.buf, x);
        }
        self.file
            .write_all(&self.buf)
            .map_err(write_error(self.file.path()))
    }

    /// Checks that every declared frame came and puts the file in place.
    pub fn finish(self) -> Result<Written, IoError> {
        self.complete()?.commit()
    }

    pub(crate) fn complete(self) -> Result<Finished, IoError> {
        self.frames.check_complete()?;
        Ok(Finished {
            file: self.file,
            notes: Vec::new(),
        })
    }
}
