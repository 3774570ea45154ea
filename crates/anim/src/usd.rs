//! USD in its text form (`.usda`): one UsdGeom Mesh whose points are sampled at every frame.
//!
//! The layer, as pxr (PyPI `usd-core`) reads and validates it:
//!
//! ```text
//! #usda 1.0
//! (
//!     defaultPrim = "heads"
//!     doc = "psi animation \"heads\": 61 frames at 24 fps"
//!     startTimeCode = 0
//!     endTimeCode = 60
//!     timeCodesPerSecond = 24.0
//!     framesPerSecond = 24.0
//!     upAxis = "Y"
//!     metersPerUnit = 1.0
//! )
//!
//! def Xform "heads" (
//!     kind = "component"
//! )
//! {
//!     def Mesh "mesh"
//!     {
//!         uniform token subdivisionScheme = "none"
//!         int[] faceVertexCounts = [3, 3, …]
//!         int[] faceVertexIndices = [0, 1, 2, …]
//!         texCoord2f[] primvars:st = [(0.5, 0.25), …] (
//!             interpolation = "faceVarying"
//!         )
//!         int[] primvars:st:indices = [0, 1, 2, …]
//!         color3f[] primvars:displayColor = [(1.0, 0.5, 0.5), …] (
//!             interpolation = "vertex"
//!         )
//!         point3f[] points.timeSamples = {
//!             0: [(0.1, 1.0, 0.02), …],
//!             1: […],
//!         }
//!         float3[] extent.timeSamples = {
//!             0: [(-1.0, 0.0, -0.5), (1.0, 2.0, 0.5)],
//!             1: […],
//!         }
//!     }
//! }
//! ```
//!
//! Frame `k` is at time code `first_frame + k`; `timeCodesPerSecond` and `framesPerSecond` are
//! the header's fps. The faces are the triangles psi solves on. UVs are `primvars:st`:
//! `faceVarying` with `primvars:st:indices` (one per triangle corner) for OBJ's per-corner UVs,
//! `vertex` for per-vertex ones; USD, like OBJ, puts `v = 0` at the bottom of the image.
//! Vertex colours are `primvars:displayColor` (linear, `vertex`). Numbers are the positions
//! rounded to `f32`, printed with the shortest digits that read back as the same `f32`
//! ([`ryu`]), so pxr reads exactly the values the point caches hold.
//!
//! Streaming: the static part is written at once, each frame's points as it arrives; the
//! extents (two points a frame) go to a scratch file beside the output and are appended at the
//! end, since USD's text format keeps each attribute's samples together.

use crate::frames::{Finished, Frames, Written, write_error};
use crate::header::{Header, UpAxis, Uvs};
use crate::text::{identifier, push_f64, push_tuple, quoted};
use psi_io::{AtomicFile, IoError};
use psi_mesh::DVec3;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

/// A `.usda` file being written frame by frame.
#[derive(Debug)]
pub struct UsdWriter {
    file: AtomicFile,
    extents: BufWriter<File>,
    frames: Frames,
    first_frame: i64,
    buf: Vec<u8>,
}

impl UsdWriter {
    /// Starts `path` (its temporary file) and writes everything but the time samples.
    pub fn create(path: impl AsRef<Path>, header: &Header) -> Result<Self, IoError> {
        let path = path.as_ref();
        header.check(path)?;
        let mut file = AtomicFile::create(path)?;
        let extents = BufWriter::new(file.scratch()?);
        let mut buf = Vec::with_capacity(1 << 20);
        write_static(&mut file, &mut buf, header).map_err(write_error(path))?;
        Ok(Self {
            file,
            extents,
            frames: Frames::new(path, header.vertex_count(), header.frame_count),
            first_frame: header.first_frame,
            buf,
        })
    }

    /// Appends the next frame's points (and spools its extent).
    pub fn push(&mut self, positions: &[DVec3]) -> Result<(), IoError> {
        let (k, points) = self.frames.next(positions)?;
        let code = self.first_frame + k as i64;
        let buf = &mut self.buf;
        buf.clear();
        buf.extend_from_slice(format!("            {code}: [").as_bytes());
        let mut lo = [f32::INFINITY; 3];
        let mut hi = [f32::NEG_INFINITY; 3];
        for (i, p) in points.iter().enumerate() {
            if i > 0 {
                buf.extend_from_slice(b", ");
            }
            push_tuple(buf, p);
            for a in 0..3 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        buf.extend_from_slice(b"],\n");
        let path = self.file.path().to_owned();
        self.file.write_all(buf).map_err(write_error(&path))?;
        buf.clear();
        buf.extend_from_slice(format!("            {code}: [").as_bytes());
        push_tuple(buf, &lo);
        buf.extend_from_slice(b", ");
        push_tuple(buf, &hi);
        buf.extend_from_slice(b"],\n");
        self.extents.write_all(buf).map_err(write_error(&path))
    }

    /// Checks that every declared frame came and puts the file in place.
    pub fn finish(self) -> Result<Written, IoError> {
        self.complete()?.commit()
    }

    pub(crate) fn complete(self) -> Result<Finished, IoError> {
        self.frames.check_complete()?;
        let Self {
            mut file, extents, ..
        } = self;
        let path = file.path().to_owned();
        let mut spool = extents
            .into_inner()
            .map_err(|e| IoError::from_io(&path, "cannot write", e.into_error()))?;
        let mut tail = || -> std::io::Result<()> {
            file.write_all(b"        }\n        float3[] extent.timeSamples = {\n")?;
            spool.seek(SeekFrom::Start(0))?;
            std::io::copy(&mut spool, &mut file)?;
            file.write_all(b"        }\n    }\n}\n")
        };
        tail().map_err(write_error(&path))?;
        Ok(Finished {
            file,
            notes: Vec::new(),
        })
    }
}

/// Layer metadata, the prims, connectivity and primvars, up to the opening of the points'
/// time samples.
fn write_static(w: &mut dyn Write, buf: &mut Vec<u8>, header: &Header) -> std::io::Result<()> {
    let name = identifier(&header.name);
    let last = header.first_frame + header.frame_count as i64 - 1;
    let mut fps = Vec::new();
    push_f64(&mut fps, header.fps);
    let fps = String::from_utf8_lossy(&fps);
    let mut mpu = Vec::new();
    push_f64(&mut mpu, header.meters_per_unit);
    let mpu = String::from_utf8_lossy(&mpu);
    let doc = format!(
        "psi animation {}: {} frames at {fps} fps",
        quoted(&header.name),
        header.frame_count
    );
    let up = match header.up_axis {
        UpAxis::Y => "Y",
        UpAxis::Z => "Z",
    };
    write!(
        w,
        "#usda 1.0\n(\n    defaultPrim = \"{name}\"\n    doc = {}\n    startTimeCode = {}\n    endTimeCode = {last}\n    timeCodesPerSecond = {fps}\n    framesPerSecond = {fps}\n    upAxis = \"{up}\"\n    metersPerUnit = {mpu}\n)\n\n",
        quoted(&doc),
        header.first_frame,
    )?;
    write!(
        w,
        "def Xform \"{name}\" (\n    kind = \"component\"\n)\n{{\n    def Mesh \"mesh\"\n    {{\n        uniform token subdivisionScheme = \"none\"\n"
    )?;
    let faces = header.faces.len();
    write_ints(w, buf, "int[] faceVertexCounts", (0..faces).map(|_| 3))?;
    write_ints(
        w,
        buf,
        "int[] faceVertexIndices",
        header.faces.iter().flatten().copied(),
    )?;
    match &header.uvs {
        Some(Uvs::PerCorner { values, corners }) => {
            write_tuples(w, buf, "texCoord2f[] primvars:st", values, "faceVarying")?;
            write_ints(
                w,
                buf,
                "int[] primvars:st:indices",
                corners.iter().flatten().copied(),
            )?;
        }
        Some(Uvs::PerVertex(values)) => {
            write_tuples(w, buf, "texCoord2f[] primvars:st", values, "vertex")?;
        }
        None => {}
    }
    if let Some(colors) = &header.colors {
        write_tuples(w, buf, "color3f[] primvars:displayColor", colors, "vertex")?;
    }
    w.write_all(b"        point3f[] points.timeSamples = {\n")
}

/// `        DECLARATION = [a, b, …]`, in blocks so that the buffer stays small.
fn write_ints(
    w: &mut dyn Write,
    buf: &mut Vec<u8>,
    declaration: &str,
    values: impl Iterator<Item = u32>,
) -> std::io::Result<()> {
    buf.clear();
    buf.extend_from_slice(format!("        {declaration} = [").as_bytes());
    for (i, x) in values.enumerate() {
        if i > 0 {
            buf.extend_from_slice(b", ");
        }
        buf.extend_from_slice(x.to_string().as_bytes());
        if buf.len() > 1 << 16 {
            w.write_all(buf)?;
            buf.clear();
        }
    }
    buf.extend_from_slice(b"]\n");
    w.write_all(buf)
}

/// `        DECLARATION = [(…), …] (interpolation = "…")`.
fn write_tuples<const N: usize>(
    w: &mut dyn Write,
    buf: &mut Vec<u8>,
    declaration: &str,
    values: &[[f32; N]],
    interpolation: &str,
) -> std::io::Result<()> {
    buf.clear();
    buf.extend_from_slice(format!("        {declaration} = [").as_bytes());
    for (i, v) in values.iter().enumerate() {
        if i > 0 {
            buf.extend_from_slice(b", ");
        }
        push_tuple(buf, v);
        if buf.len() > 1 << 16 {
            w.write_all(buf)?;
            buf.clear();
        }
    }
    buf.extend_from_slice(
        format!("] (\n            interpolation = \"{interpolation}\"\n        )\n").as_bytes(),
    );
    w.write_all(buf)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn metadata_and_samples_are_laid_out_as_documented() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("animation.usda");
        let mut header = Header::new(
            "two \"frames\"",
            vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            vec![[0, 1, 2]],
            2,
        );
        header.first_frame = 1001;
        header.uvs = Some(Uvs::PerVertex(vec![[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]]));
        let mut w = UsdWriter::create(&path, &header).unwrap();
        w.push(&header.reference).unwrap();
        w.push(&[
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.0, 0.1, 1e-7),
        ])
        .unwrap();
        let written = w.finish().unwrap();
        let text = std::fs::read_to_string(&path).unwrap();
        assert_eq!(written.bytes, text.len() as u64);
        for line in [
            "defaultPrim = \"two__frames_\"",
            r#"doc = "psi animation \"two \\\"frames\\\"\": 2 frames at 24.0 fps""#,
            "startTimeCode = 1001",
            "endTimeCode = 1002",
            "timeCodesPerSecond = 24.0",
            "int[] faceVertexIndices = [0, 1, 2]",
            "texCoord2f[] primvars:st = [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)] (",
            "interpolation = \"vertex\"",
            "1001: [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (0.0, 1.0, 0.0)],",
            "1002: [(0.0, 0.0, 0.0), (2.0, 0.0, 0.0), (0.0, 0.1, 1e-7)],",
            "1002: [(0.0, 0.0, 0.0), (2.0, 0.1, 1e-7)],",
        ] {
            assert!(text.contains(line), "{line} missing from\n{text}");
        }
        assert!(
            text.find("points.timeSamples").unwrap() < text.find("extent.timeSamples").unwrap()
        );
    }
}
