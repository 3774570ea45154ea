//! Load (and write) times for a 1M-vertex mesh in every format.
//!
//! `CARGO_TARGET_DIR=/work/target-io cargo bench -p psi-io --bench io`
//!
//! A 999 × 999 grid (1,000,000 vertices, 1,996,002 triangles) bent into a wavy sheet so that
//! coordinates have full-length digits, written to a temporary folder in each format and read
//! back with `read_mesh`; the best of three reads is reported.

use psi_io::{
    Attributes, Column, DVec3, PlyOptions, Property, read_mesh, write_obj, write_off, write_ply,
};
use std::path::Path;
use std::time::{Duration, Instant};

fn best_of<T>(n: usize, mut f: impl FnMut() -> T) -> (Duration, T) {
    let mut best = Duration::MAX;
    let mut out = None;
    for _ in 0..n {
        let t = Instant::now();
        let r = f();
        best = best.min(t.elapsed());
        out = Some(r);
    }
    (best, out.expect("n > 0"))
}

fn main() {
    let grid = psi_mesh::shapes::grid(999, 999);
    let positions: Vec<DVec3> = grid
        .positions()
        .iter()
        .map(|p| {
            DVec3::new(
                1.2345 * p.x,
                0.9876 * p.y,
                0.1 * (10.0 * p.x).sin() * (7.0 * p.y).cos(),
            )
        })
        .collect();
    let faces = grid.faces();
    let n = positions.len();
    let colored = Attributes {
        vertex_properties: vec![
            Property {
                name: "red".into(),
                values: Column::U8((0..n).map(|i| (i % 251) as u8).collect()),
            },
            Property {
                name: "green".into(),
                values: Column::U8((0..n).map(|i| (i % 13) as u8).collect()),
            },
            Property {
                name: "blue".into(),
                values: Column::U8((0..n).map(|i| (i % 7) as u8).collect()),
            },
            Property {
                name: "s".into(),
                values: Column::F32(positions.iter().map(|p| p.x as f32).collect()),
            },
            Property {
                name: "t".into(),
                values: Column::F32(positions.iter().map(|p| p.y as f32).collect()),
            },
        ],
        ..Attributes::default()
    };
    let plain = Attributes::default();
    let dir = tempfile::tempdir().expect("temporary folder");
    let binary = PlyOptions::default();
    let ascii = PlyOptions {
        ascii: true,
        double: false,
    };
    type Writer<'a> = Box<dyn Fn(&Path) + 'a>;
    let cases: Vec<(&str, &str, Writer)> = vec![
        (
            "PLY binary LE, float xyz",
            "bin.ply",
            Box::new(|p| write_ply(p, &positions, faces, &plain, binary).expect("write")),
        ),
        (
            "PLY binary LE, xyz + rgb + st",
            "bin_attr.ply",
            Box::new(|p| write_ply(p, &positions, faces, &colored, binary).expect("write")),
        ),
        (
            "PLY ascii, float xyz",
            "ascii.ply",
            Box::new(|p| write_ply(p, &positions, faces, &plain, ascii).expect("write")),
        ),
        (
            "PLY ascii, xyz + rgb + st",
            "ascii_attr.ply",
            Box::new(|p| write_ply(p, &positions, faces, &colored, ascii).expect("write")),
        ),
        (
            "OBJ (v, f)",
            "mesh.obj",
            Box::new(|p| write_obj(p, &positions, faces, &plain).expect("write")),
        ),
        (
            "OFF",
            "mesh.off",
            Box::new(|p| write_off(p, &positions, faces).expect("write")),
        ),
    ];
    println!(
        "mesh: {} vertices, {} triangles; best of 3 reads",
        n,
        faces.len()
    );
    println!(
        "| {:<30} | {:>8} | {:>8} | {:>8} | {:>8} |",
        "format", "MB", "write s", "read s", "read MB/s"
    );
    println!(
        "|{:-<32}|{:->10}|{:->10}|{:->10}|{:->11}|",
        "", "", "", "", ""
    );
    for (label, file, write) in &cases {
        let path = dir.path().join(file);
        let t = Instant::now();
        write(&path);
        let write_s = t.elapsed().as_secs_f64();
        let mb = std::fs::metadata(&path).expect("written").len() as f64 / 1e6;
        let (read, mesh) = best_of(3, || read_mesh(&path).expect("read back"));
        assert_eq!(mesh.mesh.vertex_count(), n);
        assert_eq!(mesh.mesh.face_count(), faces.len());
        let read_s = read.as_secs_f64();
        println!(
            "| {:<30} | {:>8.1} | {:>8.3} | {:>8.3} | {:>9.0} |",
            label,
            mb,
            write_s,
            read_s,
            mb / read_s
        );
    }
}
