//! glTF 2.0 binary (`.glb`): the reference mesh with one morph target per frame and an
//! animation of the mesh weights.
//!
//! # Layout
//!
//! One scene, one node (the run's name) with one mesh of one triangle primitive:
//! `POSITION` and `NORMAL` of the reference model, `TEXCOORD_0` when the header has UVs (with
//! `v` flipped: glTF puts `v = 0` at the top of the image), `COLOR_0` (linear RGB) when it has
//! colours, `UNSIGNED_INT` indices, and one morph target per kept frame with its `POSITION`
//! and `NORMAL` differences from the reference. The animation has one `weights` channel,
//! `LINEAR`, whose key `j` is at time `frame_j / fps` and is one-hot on target `j`: between two
//! keys exactly two targets blend, so every frame plays back exactly and in-betweens are the
//! linear mix of their neighbours. The mesh's default weights show frame 0. The targets are
//! named `frame_N` (`mesh.extras.targetNames`, which three.js and Blender read) with N the frame
//! number (`first_frame + k`). A Z-up header gets a node rotation that turns +Z onto +Y, a unit
//! other than the meter a node scale.
//!
//! Vertices: with per-corner UVs, glTF needs one vertex per distinct (vertex, UV) pair, in
//! order of first use by the triangles; otherwise the vertices are the input's that some
//! triangle uses, in input order (a vertex no face uses would only widen the bounds). Normals
//! are per input vertex (smooth across UV seams), area-weighted, recomputed for every frame.
//!
//! # How many frames
//!
//! Engines hold morph targets in a texture array (three.js) or a fixed table (Filament) and
//! take about 256 of them; WebGL 2 promises at least 256 array-texture layers
//! (`MAX_ARRAY_TEXTURE_LAYERS`). So a file holds at most [`GltfOptions::max_targets`] targets
//! (256 by default) and at most 4 GiB (GLB's 32-bit length). Past that, frames are picked
//! evenly, the first and the last always kept (`round(j (N − 1) / (K − 1))`): the time line
//! stays that of the whole run, the frames in between play as blends of their neighbours, and
//! [`Written::notes`] says so. The point caches and USD keep every frame.
//!
//! # Streaming
//!
//! The binary chunk (everything but the JSON) is spooled to a scratch file beside the output as
//! frames arrive; the JSON, whose accessors carry the bounds of every target, is written last,
//! then the spool is copied after it. Memory holds the reference mesh, not the frames.

use crate::frames::{Finished, Frames, Written, write_error};
use crate::header::{Header, UpAxis, Uvs};
use psi_io::{AtomicFile, ErrorKind, IoError};
use psi_mesh::DVec3;
use serde_json::{Value, json};
use std::collections::HashMap;
use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::Path;

/// Most morph targets a glTF file gets by default (what three.js and Filament take).
pub const MAX_MORPH_TARGETS: usize = 256;

/// Choices for the glTF file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct GltfOptions {
    /// Most morph targets (frames) in the file; at least 1.
    pub max_targets: usize,
}

impl Default for GltfOptions {
    fn default() -> Self {
        Self {
            max_targets: MAX_MORPH_TARGETS,
        }
    }
}

/// The largest GLB file: its header states the length in 32 bits.
const GLB_LIMIT: u64 = u32::MAX as u64;
/// Upper bound of the JSON chunk per target (two accessors with bounds, two views, a name).
const JSON_PER_TARGET: u64 = 1024;

/// glTF's numbers for component types, buffer targets and the primitive mode.
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;
const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const TRIANGLES: u32 = 4;

/// What a glTF file of a header will hold, known before any frame.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct GltfPlan {
    /// The frames that become morph targets (indices from 0), increasing.
    pub frames: Vec<usize>,
    /// glTF vertices (more than the input's where UV seams split vertices).
    pub vertices: usize,
    /// The file's size in bytes, within the JSON's length (which depends on the numbers).
    pub approximate_bytes: u64,
    /// What a user should know (frames left out), one sentence each.
    pub notes: Vec<String>,
}

/// How input vertices become glTF vertices.
struct Split {
    /// glTF vertex → input vertex.
    source: Vec<u32>,
    /// glTF vertex → UV entry (per-corner UVs only).
    uv: Option<Vec<u32>>,
    /// Triangles in glTF vertices.
    indices: Vec<[u32; 3]>,
}

impl Split {
    fn new(header: &Header) -> Self {
        match &header.uvs {
            Some(Uvs::PerCorner { corners, .. }) => {
                let mut ids: HashMap<(u32, u32), u32> = HashMap::new();
                let mut source = Vec::new();
                let mut uv = Vec::new();
                let indices = header
                    .faces
                    .iter()
                    .zip(corners)
                    .map(|(tri, c)| {
                        [0, 1, 2].map(|i| {
                            *ids.entry((tri[i], c[i])).or_insert_with(|| {
                                source.push(tri[i]);
                                uv.push(c[i]);
                                (source.len() - 1) as u32
                            })
                        })
                    })
                    .collect();
                Self {
                    source,
                    uv: Some(uv),
                    indices,
                }
            }
            _ => {
                // The vertices some triangle uses, in input order.
                let mut used = vec![false; header.vertex_count()];
                for &v in header.faces.iter().flatten() {
                    used[v as usize] = true;
                }
                let mut id = vec![u32::MAX; used.len()];
                let mut source = Vec::new();
                for v in (0..used.len()).filter(|&v| used[v]) {
                    id[v] = source.len() as u32;
                    source.push(v as u32);
                }
                let indices = header
                    .faces
                    .iter()
                    .map(|t| t.map(|v| id[v as usize]))
                    .collect();
                Self {
                    source,
                    uv: None,
                    indices,
                }
            }
        }
    }

    fn vertex_count(&self) -> usize {
        self.source.len()
    }
}

/// Bytes of the binary chunk that do not depend on the frames, and per morph target.
fn chunk_sizes(header: &Header, vertices: usize, targets: usize) -> (u64, u64) {
    let v = vertices as u64;
    let mut fixed = 12 * header.faces.len() as u64 + 24 * v;
    if header.uvs.is_some() {
        fixed += 8 * v;
    }
    if header.colors.is_some() {
        fixed += 12 * v;
    }
    let t = targets as u64;
    fixed += 4 * t + 4 * t * t;
    (fixed, 24 * v)
}

/// Which frames a file of at most `targets` morph targets keeps: all of them, or `targets`
/// frames evenly spaced with the first and the last.
fn pick_frames(frame_count: usize, targets: usize) -> Vec<usize> {
    if targets >= frame_count {
        return (0..frame_count).collect();
    }
    if targets <= 1 {
        return vec![0];
    }
    let (n, k) = ((frame_count - 1) as u64, (targets - 1) as u64);
    (0..=k)
        .map(|j| ((2 * j * n + k) / (2 * k)) as usize)
        .collect()
}

/// What the file of `header` will hold; `Err` when not even the reference mesh fits a GLB.
fn plan(header: &Header, options: &GltfOptions, split: &Split) -> Result<GltfPlan, String> {
    let vertices = split.vertex_count();
    let json_fixed = 4096 + 64 * header.name.len() as u64;
    let size = |k: usize| {
        let (fixed, per) = chunk_sizes(header, vertices, k);
        28 + json_fixed + fixed + k as u64 * (per + JSON_PER_TARGET)
    };
    let mut k = header.frame_count.min(options.max_targets.max(1));
    if size(1) > GLB_LIMIT {
        return Err(format!(
            "{vertices} vertices do not fit a 4 GiB glTF binary file even without animation"
        ));
    }
    while size(k) > GLB_LIMIT {
        k -= 1;
    }
    let frames = pick_frames(header.frame_count, k);
    let mut notes = Vec::new();
    if frames.len() < header.frame_count {
        let why = if k < options.max_targets.min(header.frame_count) {
            "the 4 GiB that a glTF binary file can hold"
        } else {
            "the morph targets that engines take"
        };
        notes.push(format!(
            "holds {} of the {} frames, evenly spaced with the first and the last ({why}); \
             the frames between play as blends of their neighbours; the USD, PC2 and MDD \
             files have every frame",
            frames.len(),
            header.frame_count
        ));
    }
    Ok(GltfPlan {
        approximate_bytes: size(frames.len()) - (JSON_PER_TARGET / 2) * frames.len() as u64,
        frames,
        vertices,
        notes,
    })
}

impl GltfPlan {
    /// What [`GlbWriter`] will write for `header`.
    pub fn new(header: &Header, options: &GltfOptions) -> Result<Self, String> {
        plan(header, options, &Split::new(header))
    }
}

/// A buffer view and its accessor, as the JSON will list them.
struct Entry {
    offset: u64,
    length: u64,
    target: Option<u32>,
    accessor: Value,
}

/// Componentwise bounds of `f32` triples (or pairs).
fn bounds<const N: usize>(values: &[[f32; N]]) -> ([f32; N], [f32; N]) {
    let mut lo = [f32::INFINITY; N];
    let mut hi = [f32::NEG_INFINITY; N];
    for v in values {
        for a in 0..N {
            lo[a] = lo[a].min(v[a]);
            hi[a] = hi[a].max(v[a]);
        }
    }
    (lo, hi)
}

/// Unit normals of `positions` in single precision, one per glTF vertex; a vertex whose faces
/// give no normal gets `fallback`'s.
fn normals(
    positions: &[DVec3],
    faces: &[[u32; 3]],
    source: &[u32],
    fallback: Option<&[[f32; 3]]>,
) -> Vec<[f32; 3]> {
    let n = psi_mesh::vertex_normals(positions, faces);
    source
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            let m = n[v as usize];
            if m == DVec3::ZERO {
                fallback.map_or([0.0, 1.0, 0.0], |f| f[i])
            } else {
                [m.x as f32, m.y as f32, m.z as f32]
            }
        })
        .collect()
}

/// A `.glb` file being written frame by frame.
pub struct GlbWriter {
    file: AtomicFile,
    bin: BufWriter<File>,
    bin_len: u64,
    entries: Vec<Entry>,
    frames: Frames,
    plan: GltfPlan,
    next_target: usize,
    split: Split,
    faces: Vec<[u32; 3]>,
    base_positions: Vec<[f32; 3]>,
    base_normals: Vec<[f32; 3]>,
    /// Indices of the static accessors: positions, normals, UVs, colours, indices.
    attributes: Vec<(&'static str, usize)>,
    indices: usize,
    name: String,
    fps: f64,
    first_frame: i64,
    up_axis: UpAxis,
    meters_per_unit: f64,
    bytes: Vec<u8>,
}

impl std::fmt::Debug for GlbWriter {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GlbWriter")
            .field("path", &self.file.path())
            .field("frames", &self.frames)
            .field("plan", &self.plan)
            .finish_non_exhaustive()
    }
}

impl GlbWriter {
    /// Starts `path` (its temporary file and the spool beside it) and spools the reference
    /// mesh.
    pub fn create(
        path: impl AsRef<Path>,
        header: &Header,
        options: &GltfOptions,
    ) -> Result<Self, IoError> {
        let path = path.as_ref();
        header.check(path)?;
        let split = Split::new(header);
        let plan = plan(header, options, &split)
            .map_err(|what| IoError::new(path, ErrorKind::Mismatch, what))?;
        let file = AtomicFile::create(path)?;
        let bin = BufWriter::with_capacity(1 << 16, file.scratch()?);
        let base_positions: Vec<[f32; 3]> = split
            .source
            .iter()
            .map(|&v| header.reference[v as usize])
            .map(|p| [p.x as f32, p.y as f32, p.z as f32])
            .collect();
        let base_normals = normals(&header.reference, &header.faces, &split.source, None);
        let mut w = Self {
            file,
            bin,
            bin_len: 0,
            entries: Vec::new(),
            frames: Frames::new(path, header.vertex_count(), header.frame_count),
            plan,
            next_target: 0,
            split,
            faces: header.faces.clone(),
            base_positions,
            base_normals,
            attributes: Vec::new(),
            indices: 0,
            name: header.name.clone(),
            fps: header.fps,
            first_frame: header.first_frame,
            up_axis: header.up_axis,
            meters_per_unit: header.meters_per_unit,
            bytes: Vec::new(),
        };
        let indices: Vec<u32> = w.split.indices.iter().flatten().copied().collect();
        w.indices = w.put_u32s(&indices)?;
        let positions = std::mem::take(&mut w.base_positions);
        let accessor = w.put_floats(&positions, "VEC3", true, Some(ARRAY_BUFFER))?;
        w.base_positions = positions;
        w.attributes.push(("POSITION", accessor));
        let normals = std::mem::take(&mut w.base_normals);
        let accessor = w.put_floats(&normals, "VEC3", false, Some(ARRAY_BUFFER))?;
        w.base_normals = normals;
        w.attributes.push(("NORMAL", accessor));
        if let Some(uvs) = &header.uvs {
            let values: Vec<[f32; 2]> = match (uvs, &w.split.uv) {
                (Uvs::PerCorner { values, .. }, Some(entry)) => entry
                    .iter()
                    .map(|&e| values[e as usize])
                    .map(|[u, v]| [u, 1.0 - v])
                    .collect(),
                (Uvs::PerVertex(values), _) => w
                    .split
                    .source
                    .iter()
                    .map(|&v| values[v as usize])
                    .map(|[u, v]| [u, 1.0 - v])
                    .collect(),
                (Uvs::PerCorner { .. }, None) => unreachable!("per-corner UVs always split"),
            };
            let accessor = w.put_floats(&values, "VEC2", false, Some(ARRAY_BUFFER))?;
            w.attributes.push(("TEXCOORD_0", accessor));
        }
        if let Some(colors) = &header.colors {
            let values: Vec<[f32; 3]> =
                w.split.source.iter().map(|&v| colors[v as usize]).collect();
            let accessor = w.put_floats(&values, "VEC3", false, Some(ARRAY_BUFFER))?;
            w.attributes.push(("COLOR_0", accessor));
        }
        Ok(w)
    }

    /// What the file will hold.
    pub fn plan(&self) -> &GltfPlan {
        &self.plan
    }

    /// Takes the next frame: a morph target when it is one of the kept frames.
    pub fn push(&mut self, positions: &[DVec3]) -> Result<(), IoError> {
        let (k, _) = self.frames.next(positions)?;
        if self.plan.frames.get(self.next_target) != Some(&k) {
            return Ok(());
        }
        self.next_target += 1;
        let deltas: Vec<[f32; 3]> = self
            .split
            .source
            .iter()
            .zip(&self.base_positions)
            .map(|(&v, b)| {
                let p = positions[v as usize];
                [p.x as f32 - b[0], p.y as f32 - b[1], p.z as f32 - b[2]]
            })
            .collect();
        self.put_floats(&deltas, "VEC3", true, Some(ARRAY_BUFFER))?;
        let n = normals(
            positions,
            &self.faces,
            &self.split.source,
            Some(&self.base_normals),
        );
        let deltas: Vec<[f32; 3]> = n
            .iter()
            .zip(&self.base_normals)
            .map(|(n, b)| [n[0] - b[0], n[1] - b[1], n[2] - b[2]])
            .collect();
        self.put_floats(&deltas, "VEC3", false, Some(ARRAY_BUFFER))?;
        Ok(())
    }

    /// Checks that every declared frame came and puts the file in place.
    pub fn finish(self) -> Result<Written, IoError> {
        self.complete()?.commit()
    }

    pub(crate) fn complete(mut self) -> Result<Finished, IoError> {
        self.frames.check_complete()?;
        let kept = self.plan.frames.len();
        let times: Vec<[f32; 1]> = self
            .plan
            .frames
            .iter()
            .map(|&k| [(k as f64 / self.fps) as f32])
            .collect();
        // Sampler inputs must state their bounds.
        let input = self.put_floats(&times, "SCALAR", true, None)?;
        // The weights, key by key: one-hot on the key's own target.
        let offset = self.bin_len;
        let mut row = vec![[0.0f32; 1]; kept];
        for j in 0..kept {
            row[j][0] = 1.0;
            self.spool_floats(&row)?;
            row[j][0] = 0.0;
        }
        self.entries.push(Entry {
            offset,
            length: self.bin_len - offset,
            target: None,
            accessor: json!({
                "componentType": FLOAT,
                "count": kept * kept,
                "type": "SCALAR",
            }),
        });
        let output = self.entries.len() - 1;
        let json = self.json(input, output);
        let path = self.file.path().to_owned();
        let mut spool = self
            .bin
            .into_inner()
            .map_err(|e| IoError::from_io(&path, "cannot write", e.into_error()))?;
        let mut json = serde_json::to_vec(&json).expect("a JSON value serializes");
        while !json.len().is_multiple_of(4) {
            json.push(b' ');
        }
        let total = 12 + 8 + json.len() as u64 + 8 + self.bin_len;
        if total > GLB_LIMIT {
            return Err(IoError::new(
                &path,
                ErrorKind::Mismatch,
                format!("{total} bytes do not fit a glTF binary file (4 GiB at most)"),
            ));
        }
        let file = &mut self.file;
        let mut write = || -> std::io::Result<()> {
            file.write_all(b"glTF")?;
            file.write_all(&2u32.to_le_bytes())?;
            file.write_all(&(total as u32).to_le_bytes())?;
            file.write_all(&(json.len() as u32).to_le_bytes())?;
            file.write_all(b"JSON")?;
            file.write_all(&json)?;
            file.write_all(&(self.bin_len as u32).to_le_bytes())?;
            file.write_all(b"BIN\0")?;
            spool.seek(SeekFrom::Start(0))?;
            std::io::copy(&mut spool, file)?;
            Ok(())
        };
        write().map_err(write_error(&path))?;
        Ok(Finished {
            file: self.file,
            notes: self.plan.notes,
        })
    }

    /// The JSON chunk, once every accessor is known.
    fn json(&self, input: usize, output: usize) -> Value {
        let kept = self.plan.frames.len();
        let mut attributes = serde_json::Map::new();
        for &(name, accessor) in &self.attributes {
            attributes.insert(name.into(), json!(accessor));
        }
        // The targets' accessors follow the static ones, two per target.
        let first_target = self.attributes.len() + 1;
        let targets: Vec<Value> = (0..kept)
            .map(|j| {
                json!({
                    "POSITION": first_target + 2 * j,
                    "NORMAL": first_target + 2 * j + 1,
                })
            })
            .collect();
        let names: Vec<String> = self
            .plan
            .frames
            .iter()
            .map(|&k| format!("frame_{}", self.first_frame + k as i64))
            .collect();
        let mut weights = vec![0.0; kept];
        weights[0] = 1.0;
        let mut node = json!({ "name": self.name, "mesh": 0 });
        if self.up_axis == UpAxis::Z {
            let h = std::f64::consts::FRAC_1_SQRT_2;
            node["rotation"] = json!([-h, 0.0, 0.0, h]);
        }
        if self.meters_per_unit != 1.0 {
            let m = self.meters_per_unit;
            node["scale"] = json!([m, m, m]);
        }
        let (views, accessors): (Vec<Value>, Vec<Value>) = self
            .entries
            .iter()
            .enumerate()
            .map(|(i, e)| {
                let mut view = json!({
                    "buffer": 0,
                    "byteOffset": e.offset,
                    "byteLength": e.length,
                });
                if let Some(target) = e.target {
                    view["target"] = json!(target);
                }
                let mut accessor = e.accessor.clone();
                accessor["bufferView"] = json!(i);
                (view, accessor)
            })
            .unzip();
        json!({
            "asset": {
                "version": "2.0",
                "generator": concat!("psi-anim ", env!("CARGO_PKG_VERSION")),
            },
            "scene": 0,
            "scenes": [{ "name": self.name, "nodes": [0] }],
            "nodes": [node],
            "meshes": [{
                "name": self.name,
                "primitives": [{
                    "attributes": attributes,
                    "indices": self.indices,
                    "material": 0,
                    "mode": TRIANGLES,
                    "targets": targets,
                }],
                "weights": weights,
                "extras": { "targetNames": names },
            }],
            "materials": [{
                "name": "psi",
                "pbrMetallicRoughness": {
                    "baseColorFactor": [0.8, 0.8, 0.8, 1.0],
                    "metallicFactor": 0.0,
                    "roughnessFactor": 0.6,
                },
                "doubleSided": true,
            }],
            "animations": [{
                "name": self.name,
                "channels": [{ "sampler": 0, "target": { "node": 0, "path": "weights" } }],
                "samplers": [{ "input": input, "output": output, "interpolation": "LINEAR" }],
            }],
            "accessors": accessors,
            "bufferViews": views,
            "buffers": [{ "byteLength": self.bin_len }],
        })
    }

    /// Spools `u32` indices; returns the accessor's index.
    fn put_u32s(&mut self, values: &[u32]) -> Result<usize, IoError> {
        self.bytes.clear();
        for x in values {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        let offset = self.bin_len;
        self.spool_bytes()?;
        self.entries.push(Entry {
            offset,
            length: 4 * values.len() as u64,
            target: Some(ELEMENT_ARRAY_BUFFER),
            accessor: json!({
                "componentType": UNSIGNED_INT,
                "count": values.len(),
                "type": "SCALAR",
            }),
        });
        Ok(self.entries.len() - 1)
    }

    /// Spools float tuples as one accessor of `kind` (`SCALAR`, `VEC2`, `VEC3`), with its
    /// bounds when `with_bounds`; returns the accessor's index.
    fn put_floats<const N: usize>(
        &mut self,
        values: &[[f32; N]],
        kind: &str,
        with_bounds: bool,
        target: Option<u32>,
    ) -> Result<usize, IoError> {
        let offset = self.bin_len;
        self.spool_floats(values)?;
        let mut accessor = json!({
            "componentType": FLOAT,
            "count": values.len(),
            "type": kind,
        });
        if with_bounds {
            let (lo, hi) = bounds(values);
            accessor["min"] = json!(lo.map(f64::from).to_vec());
            accessor["max"] = json!(hi.map(f64::from).to_vec());
        }
        self.entries.push(Entry {
            offset,
            length: 4 * (N * values.len()) as u64,
            target,
            accessor,
        });
        Ok(self.entries.len() - 1)
    }

    fn spool_floats<const N: usize>(&mut self, values: &[[f32; N]]) -> Result<(), IoError> {
        self.bytes.clear();
        for x in values.iter().flatten() {
            self.bytes.extend_from_slice(&x.to_le_bytes());
        }
        self.spool_bytes()
    }

    fn spool_bytes(&mut self) -> Result<(), IoError> {
        self.bin
            .write_all(&self.bytes)
            .map_err(write_error(self.file.path()))?;
        self.bin_len += self.bytes.len() as u64;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_picked_evenly_with_both_ends() {
        assert_eq!(pick_frames(5, 256), vec![0, 1, 2, 3, 4]);
        assert_eq!(pick_frames(1, 256), vec![0]);
        assert_eq!(pick_frames(10, 4), vec![0, 3, 6, 9]);
        assert_eq!(pick_frames(11, 3), vec![0, 5, 10]);
        let p = pick_frames(1000, 256);
        assert_eq!((p.len(), p[0], p[255]), (256, 0, 999));
        assert!(p.windows(2).all(|w| w[0] < w[1] && w[1] - w[0] <= 4));
        assert_eq!(pick_frames(7, 1), vec![0]);
    }

    #[test]
    fn per_corner_uvs_split_vertices_in_order_of_first_use() {
        let mut h = Header::new(
            "s",
            vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::ONE],
            vec![[0, 1, 2], [2, 1, 3]],
            1,
        );
        h.uvs = Some(Uvs::PerCorner {
            values: vec![[0.0; 2]; 5],
            corners: vec![[0, 1, 2], [3, 1, 4]],
        });
        let s = Split::new(&h);
        assert_eq!(s.source, vec![0, 1, 2, 2, 3]);
        assert_eq!(s.uv, Some(vec![0, 1, 2, 3, 4]));
        assert_eq!(s.indices, vec![[0, 1, 2], [3, 1, 4]]);
    }

    #[test]
    fn vertices_no_face_uses_are_left_out() {
        let h = Header::new(
            "u",
            vec![DVec3::Z, DVec3::ZERO, DVec3::X, DVec3::Z, DVec3::Y],
            vec![[1, 2, 4]],
            1,
        );
        let s = Split::new(&h);
        assert_eq!(s.source, vec![1, 2, 4]);
        assert_eq!(s.indices, vec![[0, 1, 2]]);
    }

    #[test]
    fn a_plan_names_the_frames_left_out() {
        let h = Header::new(
            "p",
            vec![DVec3::ZERO, DVec3::X, DVec3::Y],
            vec![[0, 1, 2]],
            300,
        );
        let plan = GltfPlan::new(&h, &GltfOptions::default()).unwrap();
        assert_eq!(plan.frames.len(), 256);
        assert!(
            plan.notes[0].starts_with("holds 256 of the 300 frames"),
            "{:?}",
            plan.notes
        );
        let plan = GltfPlan::new(&h, &GltfOptions { max_targets: 300 }).unwrap();
        assert!(plan.notes.is_empty());
    }
}
