//! One-file animations of a run, for the tools psi's users bring their morphs into.
//!
//! A run writes one mesh per frame; no DCC or engine imports a folder of meshes as an
//! animation. This crate writes the whole run as one file per kind of tool:
//!
//! | [`Format`] | file | read by |
//! |---|---|---|
//! | [`Format::Usd`] | `animation.usda` | pxr (Blender, Houdini, Maya, Unreal import USD) |
//! | [`Format::Pc2`] | `animation.pc2` | Blender's Mesh Cache modifier, 3ds Max's Point Cache |
//! | [`Format::Mdd`] | `animation.mdd` | Blender's Mesh Cache modifier, Houdini's MDD SOP, three.js |
//! | [`Format::Gltf`] | `animation.glb` + `viewer.html` | three.js, Babylon.js, Filament, Blender, engines |
//!
//! # Streaming
//!
//! A [`Header`] states what is known before the first frame (connectivity, UVs, colours, time
//! base, frame count). Each writer ([`UsdWriter`], [`PointCacheWriter`], [`GlbWriter`]) starts
//! its file in a temporary place beside the destination ([`psi_io::AtomicFile`]), takes the
//! frames **in order**, one `&[DVec3]` at a time, writing each as it comes, and at
//! `finish` checks that exactly the declared number of frames came before renaming the file
//! into place. Memory holds a frame and the reference mesh, never the sequence: the parts a
//! format wants before data that is still growing (USD's extents, glTF's JSON) wait in
//! scratch files beside the output. A run that stops early (an error, a dropped writer) leaves
//! no file and no temporary file. The output depends only on the header and the frames, so it
//! is byte-identical for any number of threads as long as the frames come in order.
//!
//! [`Animations`] drives several writers at once and puts all their files in place only when
//! every one of them is complete; with glTF it also writes `viewer.html` ([`write_viewer`]).
//!
//! # Numbers
//!
//! Every format stores `f32` (the positions rounded once); the text of USD prints them with the
//! shortest digits that read back as the same `f32`, so every file holds the same values.
//! Vertex order is the input's in USD, PC2 and MDD; glTF splits vertices at UV seams.

#![deny(missing_docs)]

mod cache;
mod frames;
mod gltf;
mod header;
mod text;
mod usd;
mod viewer;

pub use cache::{PointCache, PointCacheWriter};
pub use frames::Written;
pub use gltf::{GlbWriter, GltfOptions, GltfPlan, MAX_MORPH_TARGETS};
pub use header::{DEFAULT_FPS, Header, UpAxis, Uvs};
pub use psi_mesh::DVec3;
pub use usd::UsdWriter;
pub use viewer::{VIEWER_GLB_LIMIT, write_viewer};

use frames::Finished;
use psi_io::IoError;
use std::path::{Path, PathBuf};

/// The page that plays the glTF file, written beside it.
pub const VIEWER_FILE: &str = "viewer.html";

/// An animation format, by the name a config uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Format {
    /// USD text, `animation.usda`.
    Usd,
    /// PC2 point cache, `animation.pc2`.
    Pc2,
    /// MDD point cache, `animation.mdd`.
    Mdd,
    /// glTF binary with morph targets, `animation.glb`, and `viewer.html`.
    Gltf,
}

impl Format {
    /// Every format, in the order of the table above.
    pub const ALL: [Format; 4] = [Format::Usd, Format::Pc2, Format::Mdd, Format::Gltf];

    /// The config's name: `usd`, `pc2`, `mdd`, `gltf`.
    pub fn name(self) -> &'static str {
        match self {
            Format::Usd => "usd",
            Format::Pc2 => "pc2",
            Format::Mdd => "mdd",
            Format::Gltf => "gltf",
        }
    }

    /// The format a config names.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }

    /// The file it writes at the top of the output folder.
    pub fn file_name(self) -> &'static str {
        match self {
            Format::Usd => "animation.usda",
            Format::Pc2 => "animation.pc2",
            Format::Mdd => "animation.mdd",
            Format::Gltf => "animation.glb",
        }
    }
}

/// A file [`Animations`] will write, known before the run (for `psi check`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannedFile {
    /// The file name, relative to the output folder.
    pub name: &'static str,
    /// Its size in bytes: exact for the point caches, close for glTF (the JSON's numbers
    /// vary), `None` where it depends on the digits of every number (USD) or on the glTF file
    /// (the viewer).
    pub bytes: Option<u64>,
    /// What a user should know, one sentence each.
    pub notes: Vec<String>,
}

/// One writer of any format.
#[derive(Debug)]
enum Writer {
    Usd(UsdWriter),
    Cache(PointCacheWriter),
    Glb(Box<GlbWriter>),
}

/// Several animation files written together from one stream of frames.
#[derive(Debug)]
pub struct Animations {
    dir: PathBuf,
    header: Header,
    writers: Vec<Writer>,
}

impl Animations {
    /// What [`Animations::create`] would write for `header`, without writing anything.
    pub fn plan(
        header: &Header,
        formats: &[Format],
        gltf: &GltfOptions,
    ) -> Result<Vec<PlannedFile>, String> {
        let (n, frames) = (header.vertex_count(), header.frame_count);
        let mut out = Vec::new();
        for &format in &dedup(formats) {
            let name = format.file_name();
            match format {
                Format::Usd => out.push(PlannedFile {
                    name,
                    bytes: None,
                    notes: Vec::new(),
                }),
                Format::Pc2 | Format::Mdd => out.push(PlannedFile {
                    name,
                    bytes: Some(cache_kind(format).file_size(n, frames)),
                    notes: Vec::new(),
                }),
                Format::Gltf => {
                    let plan = GltfPlan::new(header, gltf)?;
                    let page = (plan.approximate_bytes > VIEWER_GLB_LIMIT).then(|| {
                        format!(
                            "not written: the glTF file (about {} MiB) is larger than the {} MiB a page can embed",
                            plan.approximate_bytes >> 20,
                            VIEWER_GLB_LIMIT >> 20
                        )
                    });
                    out.push(PlannedFile {
                        name,
                        bytes: Some(plan.approximate_bytes),
                        notes: plan.notes,
                    });
                    out.push(PlannedFile {
                        name: VIEWER_FILE,
                        bytes: None,
                        notes: page.into_iter().collect(),
                    });
                }
            }
        }
        Ok(out)
    }

    /// Starts the files of `formats` in `dir` (which must exist), each named by
    /// [`Format::file_name`]; nothing is in place until [`Animations::finish`].
    pub fn create(
        dir: impl AsRef<Path>,
        header: Header,
        formats: &[Format],
        gltf: &GltfOptions,
    ) -> Result<Self, IoError> {
        let dir = dir.as_ref().to_owned();
        let mut writers = Vec::new();
        for format in dedup(formats) {
            let path = dir.join(format.file_name());
            writers.push(match format {
                Format::Usd => Writer::Usd(UsdWriter::create(&path, &header)?),
                Format::Pc2 | Format::Mdd => Writer::Cache(PointCacheWriter::create(
                    &path,
                    &header,
                    cache_kind(format),
                )?),
                Format::Gltf => Writer::Glb(Box::new(GlbWriter::create(&path, &header, gltf)?)),
            });
        }
        Ok(Self {
            dir,
            header,
            writers,
        })
    }

    /// The header the files were started with.
    pub fn header(&self) -> &Header {
        &self.header
    }

    /// Gives the next frame to every file.
    pub fn push(&mut self, positions: &[DVec3]) -> Result<(), IoError> {
        for writer in &mut self.writers {
            match writer {
                Writer::Usd(w) => w.push(positions)?,
                Writer::Cache(w) => w.push(positions)?,
                Writer::Glb(w) => w.push(positions)?,
            }
        }
        Ok(())
    }

    /// Completes every file (and the viewer, with glTF), then puts them all in place; on any
    /// error none is. Returns the files in the order of the formats, the viewer after the glb.
    pub fn finish(self) -> Result<Vec<Written>, IoError> {
        let mut done: Vec<Finished> = Vec::new();
        for writer in self.writers {
            match writer {
                Writer::Usd(w) => done.push(w.complete()?),
                Writer::Cache(w) => done.push(w.complete()?),
                Writer::Glb(w) => {
                    let mut glb = w.complete()?;
                    glb.flush()?;
                    let page = viewer::viewer(
                        &self.dir.join(VIEWER_FILE),
                        glb.file.temporary_path(),
                        &self.header,
                    )?;
                    match page {
                        Ok(page) => {
                            done.push(glb);
                            done.push(page);
                        }
                        Err(note) => {
                            glb.notes.push(note);
                            done.push(glb);
                        }
                    }
                }
            }
        }
        done.into_iter().map(Finished::commit).collect()
    }
}

/// The point cache of a point-cache format.
fn cache_kind(format: Format) -> PointCache {
    match format {
        Format::Mdd => PointCache::Mdd,
        _ => PointCache::Pc2,
    }
}

/// `formats` without repeats, in their first order.
fn dedup(formats: &[Format]) -> Vec<Format> {
    let mut out: Vec<Format> = Vec::new();
    for &f in formats {
        if !out.contains(&f) {
            out.push(f);
        }
    }
    out
}
