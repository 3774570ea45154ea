//! Set-up and per-frame cost of Poisson Shape Interpolation against the linear baseline.
//!
//! Run with `cargo bench -p psi-morph --bench interpolate` (all sizes) or pass sizes in
//! thousands of vertices: `cargo bench -p psi-morph --bench interpolate -- 10 25 100`, and
//! `runs=N` for more timed runs on a busy machine.
//! Everything runs on one thread. The pair is a torus and the same torus twisted about the x
//! axis (a non-rigid deformation with large rotations), at about the requested vertex count.
//!
//! Columns: vertices; set-up (per-face transforms, Jacobians and the factorization); factor
//! non-zeros; one frame alone (blend + right-hand side + solve + translation, the frame's
//! buffers given back with `Interpolator::recycle` as the pipeline does); per frame in a
//! batch of 16 frames (solved `FRAMES_PER_PANEL` at a time, side by side); of these, the
//! time in the solver alone ([`psi_ops::PoissonSolver::solve`] for one frame,
//! [`psi_ops::PoissonSolver::solve_lanes`] per frame of the batch of 16: the calls the
//! interpolator makes), the rest being the frame's blend, right-hand side and translation; the
//! linear baseline per frame; and the peak resident memory of the process during that size's set-up and frames
//! (VmHWM, reset before each size, read before the solve-alone runs).
//!
//! Timings are the median of several runs with the best run in parentheses: on a shared
//! machine the best run is the better estimate of the cost, the median shows the noise.

use std::time::Instant;

use psi_mesh::shapes;
use psi_morph::{FRAMES_PER_PANEL, FrameSpec, Interpolator, Method, Model, MorphOptions};
use psi_ops::Lanes;

const BATCH: usize = 16;

/// Median and minimum of the timings of `runs` calls, in milliseconds.
fn time_ms(runs: usize, mut f: impl FnMut()) -> Timing {
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            f();
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    times.sort_by(f64::total_cmp);
    Timing {
        median: times[times.len() / 2],
        best: times[0],
    }
}

/// Median and best of several runs, in milliseconds.
#[derive(Clone, Copy)]
struct Timing {
    median: f64,
    best: f64,
}

impl Timing {
    fn per(self, count: usize) -> Self {
        Self {
            median: self.median / count as f64,
            best: self.best / count as f64,
        }
    }
}

impl std::fmt::Display for Timing {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let digits = if self.best < 10.0 { 2 } else { 1 };
        write!(f, "{:.*} ({:.*})", digits, self.median, digits, self.best)
    }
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
    let args: Vec<String> = std::env::args().skip(1).collect();
    // `runs=N`: timed runs per figure (default 11, and 3 from 400k vertices); the batch figures
    // take 5 of them, or a quarter of `N` if that is more (all of them if `N` is smaller).
    let runs: Option<usize> = args
        .iter()
        .find_map(|a| a.strip_prefix("runs=")?.parse().ok());
    let args: Vec<usize> = args.iter().filter_map(|a| a.parse().ok()).collect();
    let sizes = if args.is_empty() {
        vec![10, 25, 100, 400, 1000]
    } else {
        args
    };
    println!(
        "| vertices | set-up s | factor nnz | 1 frame ms | per frame in batch of {BATCH} ms | solve: 1 frame ms | solve: per frame in batch ms | linear ms | batch speed-up | peak MiB |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for k in sizes {
        let (a, b) = shapes::twisted_torus(k * 1000);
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
        let runs = runs.unwrap_or(if k >= 400 { 3 } else { 11 });
        // Frames are given back when done with, as the pipeline does once it has exported them.
        let one = time_ms(runs, || {
            interp.recycle(interp.frame(&FrameSpec::pair(0, 1, 0.37)).expect("frame"));
        });
        let specs: Vec<FrameSpec> = (0..BATCH)
            .map(|i| FrameSpec::pair(0, 1, i as f64 / (BATCH - 1) as f64))
            .collect();
        let batch = time_ms(runs.min(5).max(runs / 4), || {
            for frame in interp.frames(&specs).expect("frames") {
                interp.recycle(frame);
            }
        })
        .per(BATCH);
        // Before the solve-alone runs and their arrays.
        let peak = if have_peak { peak_mib() } else { None };
        // The solve alone, on the target's own divergence, from the linear blend.
        let solver = interp.solver().expect("Poisson method");
        let target = interp
            .geometry()
            .jacobians(a.faces(), interp.models()[1].mesh.positions());
        let rhs = interp
            .geometry()
            .divergence(a.faces(), &target, a.vertex_count());
        let start = interp.linear_positions(&FrameSpec::pair(0, 1, 0.37));
        // Side by side in every lane of a panel, as the interpolator hands them to the solver.
        let lanes: Vec<Lanes> = rhs
            .iter()
            .map(|b| b.to_array().map(|c| [c; FRAMES_PER_PANEL]))
            .collect();
        // The solve overwrites only the free vertices, so `x` can be reused between runs.
        let mut x = vec![start.clone()];
        let solve_one = time_ms(runs, || {
            solver
                .solve(std::slice::from_ref(&rhs), &mut x)
                .expect("solve");
        });
        let mut x: Vec<Lanes> = start
            .iter()
            .map(|p| p.to_array().map(|c| [c; FRAMES_PER_PANEL]))
            .collect();
        let solve_batch = time_ms(runs.min(5).max(runs / 4), || {
            for _ in 0..BATCH / FRAMES_PER_PANEL {
                solver
                    .solve_lanes(&lanes, &mut x, FRAMES_PER_PANEL)
                    .expect("solve");
            }
        })
        .per(BATCH);
        let linear = Interpolator::new(
            models,
            &MorphOptions {
                method: Method::Linear,
                ..MorphOptions::default()
            },
        )
        .expect("valid pair");
        let lin = time_ms(runs, || {
            linear.frame(&FrameSpec::pair(0, 1, 0.37)).expect("frame");
        });
        println!(
            "| {} | {:.2} | {} | {} | {} | {} | {} | {} | {:.1}× | {} |",
            a.vertex_count(),
            setup,
            nnz,
            one,
            batch,
            solve_one,
            solve_batch,
            lin,
            one.best / batch.best,
            peak.map_or("n/a".into(), |p| format!("{p:.0}")),
        );
    }
}
