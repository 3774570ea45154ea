//! Bytes and time per frame of every animation format at 42k vertices.
//!
//! `cargo bench -p psi-anim --bench anim -- [FRAMES] [runs=N]` (defaults: 96 frames, 3 runs)
//!
//! The frames are psi's Poisson interpolation between the first two dt-elephant poses
//! (42,321 vertices, 84,638 triangles; from `$PSI_DATA` or `../shared/data`), computed once
//! and kept in memory. Each format is then written alone into a folder under the workspace's
//! `target/` (the same disk as a run's output), from `create` to `finish`; glTF alone
//! (`GlbWriter`) and with the viewer that embeds it (`Animations`). Reported per frame: bytes,
//! wall-clock milliseconds (median and best of the runs) and CPU milliseconds (user + system,
//! of the best run, from `/proc/self/stat`), and, for comparison, the interpolation's own time
//! per frame.

use psi_anim::{Animations, DVec3, Format, GlbWriter, GltfOptions, Header};
use psi_morph::{FrameSpec, Interpolator, Model, MorphOptions};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// CPU time of this process so far (user + system), from `/proc/self/stat`.
fn cpu_time() -> Duration {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let fields: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|f| f.parse::<u64>().ok())
            .unwrap_or(0)
    };
    // utime and stime are fields 14 and 15 of the line, 12 and 13 after the name, in clock
    // ticks of 1/100 s (USER_HZ on Linux).
    let hz = 100;
    Duration::from_millis((ticks(11) + ticks(12)) * 1000 / hz)
}

fn data_dir() -> PathBuf {
    std::env::var_os("PSI_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"))
}

fn main() {
    let mut frames = 96usize;
    let mut runs = 3usize;
    for arg in std::env::args().skip(1) {
        if let Some(n) = arg.strip_prefix("runs=") {
            runs = n.parse().expect("runs=N");
        } else if let Ok(n) = arg.parse() {
            frames = n;
        }
    }
    let set = data_dir().join("dt-elephant-poses");
    let (Ok(a), Ok(b)) = (
        psi_io::read_mesh(set.join("elephant-poses.obj")),
        psi_io::read_mesh(set.join("1.obj")),
    ) else {
        eprintln!(
            "skipped: dt-elephant-poses not found under {}",
            set.display()
        );
        return;
    };
    let n = a.mesh.vertex_count();
    let t = Instant::now();
    let interpolator = Interpolator::new(
        vec![
            Model {
                name: "rest".into(),
                mesh: a.mesh.clone(),
            },
            Model {
                name: "pose".into(),
                mesh: b.mesh,
            },
        ],
        &MorphOptions::default(),
    )
    .expect("the poses correspond");
    let setup = t.elapsed();
    let specs: Vec<FrameSpec> = (0..frames)
        .map(|k| FrameSpec::pair(0, 1, k as f64 / (frames - 1) as f64))
        .collect();
    let t = Instant::now();
    let positions: Vec<Vec<DVec3>> = interpolator
        .frames(&specs)
        .expect("frames")
        .into_iter()
        .map(|f| f.positions)
        .collect();
    let solve = t.elapsed();
    let mut header = Header::new(
        "elephant",
        a.mesh.positions().to_vec(),
        a.mesh.faces().to_vec(),
        frames,
    );
    header.carry_attributes(&a.attributes);
    println!(
        "dt-elephant: {n} vertices, {} triangles, {frames} frames, {runs} runs; interpolation: set-up {:.0} ms, {:.1} ms per frame",
        header.faces.len(),
        setup.as_secs_f64() * 1e3,
        solve.as_secs_f64() * 1e3 / frames as f64
    );
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/anim-bench");
    std::fs::create_dir_all(&root).unwrap();
    println!(
        "{:<16} {:>12} {:>14} {:>12} {:>12}",
        "format", "bytes/frame", "file MB", "ms/frame", "CPU ms/frame"
    );
    // Each format alone; glTF also without its viewer.
    let cases: [(&str, Option<Format>); 5] = [
        ("usd", Some(Format::Usd)),
        ("pc2", Some(Format::Pc2)),
        ("mdd", Some(Format::Mdd)),
        ("glb alone", None),
        ("gltf + viewer", Some(Format::Gltf)),
    ];
    for (label, format) in cases {
        let mut walls = Vec::new();
        let mut best = (Duration::MAX, Duration::ZERO);
        let mut written = Vec::new();
        for _ in 0..runs {
            let dir = tempfile::tempdir_in(&root).unwrap();
            let (t, c) = (Instant::now(), cpu_time());
            written = match format {
                Some(format) => {
                    let mut all = Animations::create(
                        dir.path(),
                        header.clone(),
                        &[format],
                        &GltfOptions::default(),
                    )
                    .unwrap();
                    for p in &positions {
                        all.push(p).unwrap();
                    }
                    all.finish().unwrap()
                }
                None => {
                    let path = dir.path().join("animation.glb");
                    let mut glb =
                        GlbWriter::create(&path, &header, &GltfOptions::default()).unwrap();
                    for p in &positions {
                        glb.push(p).unwrap();
                    }
                    vec![glb.finish().unwrap()]
                }
            };
            let (wall, cpu) = (t.elapsed(), cpu_time() - c);
            walls.push(wall);
            if wall < best.0 {
                best = (wall, cpu);
            }
        }
        walls.sort();
        let per = |d: Duration| d.as_secs_f64() * 1e3 / frames as f64;
        let bytes: u64 = written.iter().map(|w| w.bytes).sum();
        println!(
            "{:<16} {:>12} {:>14.1} {:>7.2} ({:.2}) {:>12.2}",
            label,
            bytes / frames as u64,
            bytes as f64 / 1e6,
            per(walls[walls.len() / 2]),
            per(best.0),
            per(best.1)
        );
        for w in &written {
            println!(
                "    {} {:.1} MB{}",
                w.path.file_name().unwrap().to_string_lossy(),
                w.bytes as f64 / 1e6,
                w.notes.iter().map(|n| format!("; {n}")).collect::<String>()
            );
        }
    }
}
