//! Test helpers: inputs (bundled, shared and procedural meshes, frames from psi's
//! interpolator) and readers of PC2, MDD and GLB written from the published layouts alone,
//! sharing no code with the writers.

#![allow(dead_code)]

use psi_anim::{DVec3, Header};
use psi_io::read_mesh;
use psi_morph::{FrameSpec, Interpolator, Model, MorphOptions};
use std::path::{Path, PathBuf};

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The shared data folder (`PSI_DATA`, or `../shared/data` beside the repository), if present.
pub fn data() -> Option<PathBuf> {
    let dir = std::env::var_os("PSI_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| root().join("../shared/data"));
    if dir.join("README.md").is_file() {
        Some(dir)
    } else {
        eprintln!(
            "skipped: no shared data at {} (set PSI_DATA)",
            dir.display()
        );
        None
    }
}

/// A header and its frames.
pub struct Run {
    pub header: Header,
    pub frames: Vec<Vec<DVec3>>,
}

/// `frames` frames of psi's Poisson interpolation from `source` to `target` (mesh files),
/// `t = k / (frames − 1)`, with the source's UVs and colours.
pub fn morph(name: &str, source: &Path, target: &Path, frames: usize) -> Run {
    let a = read_mesh(source).unwrap();
    let b = read_mesh(target).unwrap();
    let interpolator = Interpolator::new(
        vec![
            Model {
                name: "source".into(),
                mesh: a.mesh.clone(),
            },
            Model {
                name: "target".into(),
                mesh: b.mesh,
            },
        ],
        &MorphOptions::default(),
    )
    .unwrap();
    let specs: Vec<FrameSpec> = (0..frames)
        .map(|k| FrameSpec::pair(0, 1, k as f64 / (frames.max(2) - 1) as f64))
        .collect();
    let frames: Vec<Vec<DVec3>> = interpolator
        .frames(&specs)
        .unwrap()
        .into_iter()
        .map(|f| f.positions)
        .collect();
    let mut header = Header::new(
        name,
        a.mesh.positions().to_vec(),
        a.mesh.faces().to_vec(),
        frames.len(),
    );
    header.carry_attributes(&a.attributes);
    Run { header, frames }
}

/// A bar that bends from straight to 150° over `frames` frames (psi's procedural shapes),
/// with per-vertex UVs and colours made from the positions.
pub fn bending_bar(frames: usize) -> Run {
    let bar = psi_mesh::shapes::bar(16, 24, 0.1, 1.0, true);
    let positions = bar.positions().to_vec();
    let frames: Vec<Vec<DVec3>> = (0..frames)
        .map(|k| {
            let t = k as f64 / (frames.max(2) - 1) as f64;
            psi_mesh::shapes::bend_bar(&bar, 1.0, t * 150f64.to_radians())
                .positions()
                .to_vec()
        })
        .collect();
    let (lo, hi) = psi_mesh::bounds_of(&positions).unwrap();
    let unit = |p: DVec3| (p - lo) / (hi - lo);
    let mut header = Header::new(
        "bending bar",
        positions.clone(),
        bar.faces().to_vec(),
        frames.len(),
    );
    header.uvs = Some(psi_anim::Uvs::PerVertex(
        positions
            .iter()
            .map(|&p| [unit(p).x as f32, unit(p).z as f32])
            .collect(),
    ));
    header.colors = Some(
        positions
            .iter()
            .map(|&p| {
                let u = unit(p);
                [u.x as f32, u.y as f32, 1.0 - u.z as f32]
            })
            .collect(),
    );
    Run { header, frames }
}

/// A frame rounded to `f32`, as every format stores it.
pub fn f32s(frame: &[DVec3]) -> Vec<[f32; 3]> {
    frame
        .iter()
        .map(|p| [p.x as f32, p.y as f32, p.z as f32])
        .collect()
}

fn le_i32(b: &[u8], at: usize) -> i32 {
    i32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn le_u32(b: &[u8], at: usize) -> u32 {
    u32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn le_f32(b: &[u8], at: usize) -> f32 {
    f32::from_le_bytes(b[at..at + 4].try_into().unwrap())
}
fn be_i32(b: &[u8], at: usize) -> i32 {
    i32::from_be_bytes(b[at..at + 4].try_into().unwrap())
}
fn be_f32(b: &[u8], at: usize) -> f32 {
    f32::from_be_bytes(b[at..at + 4].try_into().unwrap())
}

/// A point cache as its header and frames.
#[derive(Debug)]
pub struct Cache {
    /// PC2: start frame and sample rate; MDD: none.
    pub start_rate: Option<(f32, f32)>,
    /// MDD: the time of each frame; PC2: empty.
    pub times: Vec<f32>,
    pub frames: Vec<Vec<[f32; 3]>>,
}

/// Reads a PC2 file by its layout: `"POINTCACHE2\0"`, i32 version 1, i32 vertices, f32 start,
/// f32 sample rate, i32 samples, then f32 xyz per vertex per sample, little-endian.
pub fn read_pc2(b: &[u8]) -> Cache {
    assert_eq!(&b[..12], b"POINTCACHE2\0");
    assert_eq!(le_i32(b, 12), 1, "version");
    let n = le_i32(b, 16) as usize;
    let (start, rate) = (le_f32(b, 20), le_f32(b, 24));
    let samples = le_i32(b, 28) as usize;
    assert_eq!(
        b.len(),
        32 + 12 * n * samples,
        "the file is exactly header + samples"
    );
    let frames = (0..samples)
        .map(|s| {
            (0..n)
                .map(|v| {
                    let at = 32 + 12 * (s * n + v);
                    [le_f32(b, at), le_f32(b, at + 4), le_f32(b, at + 8)]
                })
                .collect()
        })
        .collect();
    Cache {
        start_rate: Some((start, rate)),
        times: Vec::new(),
        frames,
    }
}

/// Reads an MDD file by its layout: i32 frames, i32 vertices, f32 time per frame, then f32 xyz
/// per vertex per frame, big-endian.
pub fn read_mdd(b: &[u8]) -> Cache {
    let frames = be_i32(b, 0) as usize;
    let n = be_i32(b, 4) as usize;
    assert_eq!(
        b.len(),
        8 + 4 * frames + 12 * n * frames,
        "the file is exactly header + data"
    );
    let times = (0..frames).map(|k| be_f32(b, 8 + 4 * k)).collect();
    let data = 8 + 4 * frames;
    let frames = (0..frames)
        .map(|k| {
            (0..n)
                .map(|v| {
                    let at = data + 12 * (k * n + v);
                    [be_f32(b, at), be_f32(b, at + 4), be_f32(b, at + 8)]
                })
                .collect()
        })
        .collect();
    Cache {
        start_rate: None,
        times,
        frames,
    }
}

/// A GLB file's JSON and binary chunk, checked against the GLB layout: 12-byte header (`glTF`,
/// version 2, total length), a JSON chunk padded with spaces, a BIN chunk padded to 4 bytes.
pub struct Glb {
    pub json: serde_json::Value,
    pub bin: Vec<u8>,
}

pub fn read_glb(b: &[u8]) -> Glb {
    assert_eq!(&b[..4], b"glTF");
    assert_eq!(le_u32(b, 4), 2, "GLB version");
    assert_eq!(le_u32(b, 8) as usize, b.len(), "stated length");
    let json_len = le_u32(b, 12) as usize;
    assert_eq!(&b[16..20], b"JSON");
    assert_eq!(json_len % 4, 0);
    let json: serde_json::Value = serde_json::from_slice(&b[20..20 + json_len]).unwrap();
    let at = 20 + json_len;
    let bin_len = le_u32(b, at) as usize;
    assert_eq!(&b[at + 4..at + 8], b"BIN\0");
    assert_eq!(bin_len % 4, 0);
    assert_eq!(at + 8 + bin_len, b.len(), "the BIN chunk ends the file");
    Glb {
        json,
        bin: b[at + 8..].to_vec(),
    }
}

impl Glb {
    /// Accessor `i` as rows of `f32` (it must be FLOAT, tightly packed).
    pub fn floats(&self, i: usize) -> Vec<Vec<f32>> {
        let a = &self.json["accessors"][i];
        assert_eq!(a["componentType"], 5126);
        let width = match a["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" => 4,
            t => panic!("type {t}"),
        };
        let (start, count) = self.view(a, 4 * width);
        (0..count)
            .map(|r| {
                (0..width)
                    .map(|c| le_f32(&self.bin, start + 4 * (r * width + c)))
                    .collect()
            })
            .collect()
    }

    /// Accessor `i` as `u32` (UNSIGNED_INT).
    pub fn u32s(&self, i: usize) -> Vec<u32> {
        let a = &self.json["accessors"][i];
        assert_eq!(a["componentType"], 5125);
        let (start, count) = self.view(a, 4);
        (0..count)
            .map(|r| le_u32(&self.bin, start + 4 * r))
            .collect()
    }

    /// Where an accessor's data starts in the BIN chunk, and its count (checked to fit its view).
    fn view(&self, a: &serde_json::Value, element: usize) -> (usize, usize) {
        let view = &self.json["bufferViews"][a["bufferView"].as_u64().unwrap() as usize];
        assert_eq!(view["buffer"], 0);
        let start = view["byteOffset"].as_u64().unwrap_or(0) as usize
            + a["byteOffset"].as_u64().unwrap_or(0) as usize;
        let count = a["count"].as_u64().unwrap() as usize;
        assert!(
            count * element
                <= view["byteLength"].as_u64().unwrap() as usize
                    - a["byteOffset"].as_u64().unwrap_or(0) as usize
        );
        (start, count)
    }

    /// The one primitive of the one mesh.
    pub fn primitive(&self) -> &serde_json::Value {
        &self.json["meshes"][0]["primitives"][0]
    }

    /// Positions at morph target `j` with weight 1: base + delta, as a renderer computes them.
    pub fn target_positions(&self, j: usize) -> Vec<[f32; 3]> {
        let p = self.primitive();
        let base = self.floats(p["attributes"]["POSITION"].as_u64().unwrap() as usize);
        let delta = self.floats(p["targets"][j]["POSITION"].as_u64().unwrap() as usize);
        base.iter()
            .zip(&delta)
            .map(|(b, d)| [b[0] + d[0], b[1] + d[1], b[2] + d[2]])
            .collect()
    }
}

/// The largest distance between corresponding points, over the bounding-box diagonal of `a`.
pub fn relative_gap(a: &[[f32; 3]], b: &[[f32; 3]]) -> f64 {
    assert_eq!(a.len(), b.len());
    let pts: Vec<DVec3> = a
        .iter()
        .map(|p| DVec3::new(p[0].into(), p[1].into(), p[2].into()))
        .collect();
    let (lo, hi) = psi_mesh::bounds_of(&pts).unwrap();
    let gap = a
        .iter()
        .zip(b)
        .map(|(p, q)| {
            (0..3)
                .map(|i| f64::from(p[i] - q[i]).powi(2))
                .sum::<f64>()
                .sqrt()
        })
        .fold(0.0, f64::max);
    gap / (hi - lo).length()
}
