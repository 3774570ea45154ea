//! The cost of a fit, and of its closest-point queries, at several sizes.
//!
//! Run with `cargo bench -p psi-fit --bench fit` (all sizes) or pass sizes in thousands of
//! source vertices: `cargo bench -p psi-fit --bench fit -- 10 25 100`, and `threads=N`
//! (default 2).
//!
//! The pair: the source is a torus of about the requested vertex count; the target is the same
//! torus twisted about the x axis by up to ±2 rad (large rotations, as in psi-morph's
//! benchmark), tessellated anew with 1.44 times as many vertices (segments 1.2 times finer
//! each way), scaled by 3, turned and moved. Landmarks: 12 source vertices far apart, each
//! with its true place. The truth of every source vertex is known (the source twisted the
//! same way), so the table also shows the fit's error against it.
//!
//! Columns: source and target vertices; unknowns per coordinate; factor non-zeros; the time
//! to build the target's hierarchy; the whole fit (CPU time of the process, user + system, and
//! wall time); the rounds; the mean and max error against the truth and the mean distance to
//! the target (fractions of the target's diagonal); then the closest-point queries: one round's
//! compatible queries (a point per source vertex) on one thread, per query, against parry's
//! own unfiltered `TriMesh` projection of the same points.

#[path = "../tests/common/mod.rs"]
mod common;

use std::time::Instant;

use glam::{DMat3, DQuat};
use parry3d_f64::math::{Pose, Vector};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::TriMesh as ParryMesh;
use psi_fit::{FitOptions, Landmark, TargetSurface, fit};
use psi_mesh::{DVec3, TriMesh, shapes};

/// CPU seconds (user + system) used by this process so far, from `/proc/self/stat`.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    let after = stat.rsplit_once(')').map_or("", |(_, rest)| rest);
    let fields: Vec<&str> = after.split_whitespace().collect();
    let ticks = |i: usize| {
        fields
            .get(i)
            .and_then(|s| s.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    // Fields 14 and 15 of the file (utime, stime) are 12 and 13 after the command name.
    (ticks(11) + ticks(12)) / 100.0
}

/// The source torus, its true twisted-and-moved positions, and the retessellated target.
fn pair(thousands: f64) -> (TriMesh, Vec<DVec3>, TriMesh) {
    let side = (thousands * 1000.0).sqrt().round().max(6.0) as u32;
    let place = |m: &TriMesh| -> Vec<DVec3> {
        let q = DMat3::from_quat(DQuat::from_axis_angle(
            DVec3::new(1.0, 2.0, -0.5).normalize(),
            0.8,
        ));
        let twisted = shapes::twist_bar(m, 2.0, 2.0);
        twisted
            .positions()
            .iter()
            .map(|&p| 3.0 * (q * p) + DVec3::new(10.0, -4.0, 7.0))
            .collect()
    };
    let source = shapes::torus(2.0, 0.6, side * 2, side / 2);
    let truth = place(&source);
    let fine = (f64::from(side) * 1.2).round() as u32;
    let target_shape = shapes::torus(2.0, 0.6, fine * 2, fine / 2);
    let target = target_shape.with_positions(place(&target_shape)).unwrap();
    (source, truth, target)
}

fn main() {
    let mut sizes: Vec<f64> = Vec::new();
    let mut threads = 2;
    for arg in std::env::args().skip(1) {
        if let Some(t) = arg.strip_prefix("threads=") {
            threads = t.parse().expect("threads=N");
        } else if let Ok(s) = arg.parse::<f64>() {
            sizes.push(s);
        }
    }
    if sizes.is_empty() {
        sizes = vec![10.0, 25.0, 50.0, 100.0];
    }
    println!(
        "| source | target | unknowns | factor | hierarchy s | fit CPU s | fit wall s | rounds | error mean / max | distance mean | query µs | parry unfiltered µs |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for size in sizes {
        let (source, truth, target) = pair(size);
        let start = Instant::now();
        let surface = TargetSurface::new(&target).unwrap();
        let hierarchy = start.elapsed().as_secs_f64();
        let landmarks: Vec<Landmark> = common::spread_vertices(&source, 12)
            .into_iter()
            .map(|s| Landmark {
                source: s,
                target: truth[s as usize],
            })
            .collect();
        let options = FitOptions {
            threads,
            ..FitOptions::default()
        };
        let (cpu, wall) = (cpu_seconds(), Instant::now());
        let result = fit(&source, &surface, &landmarks, &options);
        let (cpu, wall) = (cpu_seconds() - cpu, wall.elapsed().as_secs_f64());
        let result = match result {
            Ok(r) => r,
            Err(psi_fit::FitError::OutOfBounds(r)) => {
                eprintln!("{size}k: {r}");
                r.fit
            }
            Err(e) => panic!("{e}"),
        };
        let diag = surface.diagonal();
        let errors: Vec<f64> = result
            .positions
            .iter()
            .zip(&truth)
            .map(|(p, q)| p.distance(*q) / diag)
            .collect();
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let max = errors.iter().copied().fold(0.0, f64::max);

        // One round's queries, one thread: the fitted vertices with their normals.
        let normals = psi_mesh::vertex_normals(&result.positions, source.faces());
        let start = Instant::now();
        let mut found = 0usize;
        for (p, n) in result.positions.iter().zip(&normals) {
            found += usize::from(surface.closest_compatible(*p, *n, 0.1 * diag).is_some());
        }
        let ours = start.elapsed().as_secs_f64() * 1e6 / source.vertex_count() as f64;
        let parry = ParryMesh::new(
            target
                .positions()
                .iter()
                .map(|p| Vector::new(p.x, p.y, p.z))
                .collect(),
            target.faces().to_vec(),
        )
        .unwrap();
        let start = Instant::now();
        let mut sum = 0.0;
        for p in &result.positions {
            sum += parry.distance_to_point(&Pose::IDENTITY, Vector::new(p.x, p.y, p.z), false);
        }
        let theirs = start.elapsed().as_secs_f64() * 1e6 / source.vertex_count() as f64;
        std::hint::black_box((found, sum));
        println!(
            "| {} | {} | {} | {:.1} M | {:.2} | {:.1} | {:.1} | {} | {:.1e} / {:.1e} | {:.1e} | {:.2} | {:.2} |",
            source.vertex_count(),
            target.vertex_count(),
            result.unknowns,
            result.factor_nonzeros as f64 / 1e6,
            hierarchy,
            cpu,
            wall,
            result.rounds.len(),
            mean,
            max,
            result.quality.distance_mean,
            ours,
            theirs,
        );
    }
}
