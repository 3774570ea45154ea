//! Writes the procedural pair of the bundled bar examples: a capped round bar and the same
//! bar bent by 150° (`configs/meshes/bar/straight.ply`, `bent.ply`), plus a copy bulged in the
//! middle used as an edit (`bulged.ply`).
//!
//! `cargo run --example bar_pair` regenerates them; the files are committed, so the configs
//! work without this step.

use std::path::Path;

use psi_io::{Attributes, PlyOptions, write_ply};
use psi_mesh::{DVec3, shapes};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let length = 4.0;
    let bar = shapes::bar(24, 60, 0.25, length, true);
    let bent = shapes::bend_bar(&bar, length, 150f64.to_radians());
    let bulged: Vec<DVec3> = bar
        .positions()
        .iter()
        .map(|p| {
            let s = 1.0 + 0.5 * (-((p.x - 0.5 * length) / 0.5).powi(2)).exp();
            DVec3::new(p.x, p.y * s, p.z * s)
        })
        .collect();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/meshes/bar");
    std::fs::create_dir_all(&dir)?;
    let options = PlyOptions::default();
    let none = Attributes::default();
    write_ply(
        dir.join("straight.ply"),
        bar.positions(),
        bar.faces(),
        &none,
        options,
    )?;
    write_ply(
        dir.join("bent.ply"),
        bent.positions(),
        bar.faces(),
        &none,
        options,
    )?;
    write_ply(dir.join("bulged.ply"), &bulged, bar.faces(), &none, options)?;
    println!("wrote {}", dir.display());
    Ok(())
}
