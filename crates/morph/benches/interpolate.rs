//! Set-up and per-frame cost of Poisson Shape Interpolation against the linear baseline.
//!
//! Run with `cargo bench -p psi-morph --bench interpolate` (all sizes) or pass sizes in
//! thousands of vertices: `cargo bench -p psi-morph --bench interpolate -- 10 25 100`.
//! Everything runs on one thread. The pair is a torus and the same torus twisted about the x
//! axis (a non-rigid deformation with large rotations), at about the requested vertex count.
//!
//! Columns: vertices; set-up (per-face transforms, Jacobians and the factorization); factor
//! non-zeros; one frame alone (blend + right-hand side + solve + translation); per frame in a
//! batch of 16 frames (one pass over the factor for 48 columns); the linear baseline per frame;
//! and the peak resident memory of the process during that size (VmHWM, reset before each
//! size).

use std::time::Instant;

use psi_mesh::{TriMesh, shapes};
use psi_morph::{FrameSpec, Interpolator, Method, Model, MorphOptions};

const BATCH: usize = 16;

fn twisted_torus(vertices: usize) -> (TriMesh, TriMesh) {
    let side = (vertices as f64).sqrt().round() as u32;
    let a = shapes::torus(2.0, 0.6, side * 2, side / 2);
    let b = shapes::twist_bar(&a, 2.0, 2.0);
    (a, b)
}

/// Median of the timings of `runs` calls, in milliseconds.
fn median_ms(runs: usize, mut f: impl FnMut()) -> f64 {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    times[times.len() / 2]
}

/// Resets the peak-RSS counter of this process (Linux `clear_refs`); false where unsupported.
fn reset_peak() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// Peak resident memory since the last reset, in MiB.
fn peak_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if args.is_empty() {
        vec![10, 25, 100, 400, 1000]
    } else {
        args
    };
    println!(
        "| vertices | set-up s | factor nnz | 1 frame ms | per frame in batch of {BATCH} ms | linear ms | batch speed-up | peak MiB |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|");
    for k in sizes {
        let (a, b) = twisted_torus(k * 1000);
        let models = vec![
            Model {
                name: "torus".into(),
                mesh: a.clone(),
            },
            Model {
                name: "twisted".into(),
                mesh: b,
            },
        ];
        let have_peak = reset_peak();
        let start = Instant::now();
        let interp =
            Interpolator::new(models.clone(), &MorphOptions::default()).expect("valid pair");
        interp.prepare(&[(0, 1)]).expect("valid pair");
        let setup = start.elapsed().as_secs_f64();
        let nnz = interp.solver().map_or(0, |s| s.factor_nonzeros());
        let runs = if k >= 400 { 3 } else { 7 };
        let one = median_ms(runs, || {
            interp.frame(&FrameSpec::pair(0, 1, 0.37)).expect("frame");
        });
        let specs: Vec<FrameSpec> = (0..BATCH)
            .map(|i| FrameSpec::pair(0, 1, i as f64 / (BATCH - 1) as f64))
            .collect();
        let batch = median_ms(runs.min(3), || {
            interp.frames(&specs).expect("frames");
        }) / BATCH as f64;
        let peak = if have_peak { peak_mib() } else { None };
        let linear = Interpolator::new(
            models,
            &MorphOptions {
                method: Method::Linear,
                ..MorphOptions::default()
            },
        )
        .expect("valid pair");
        let lin = median_ms(runs, || {
            linear.frame(&FrameSpec::pair(0, 1, 0.37)).expect("frame");
        });
        println!(
            "| {} | {:.2} | {} | {:.1} | {:.1} | {:.2} | {:.1}× | {} |",
            a.vertex_count(),
            setup,
            nnz,
            one,
            batch,
            lin,
            one / batch,
            peak.map_or("n/a".into(), |p| format!("{p:.0}")),
        );
    }
}
