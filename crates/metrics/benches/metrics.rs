//! Cost of one frame's metrics against the cost of computing the frame.
//!
//! Run with `cargo bench -p psi-metrics --bench metrics` (25k and 100k vertices) or pass sizes
//! in thousands of vertices: `cargo bench -p psi-metrics --bench metrics -- 10 400`. Everything
//! runs on one thread. The pair is the one of psi-morph's `interpolate` bench: a torus and the
//! same torus twisted about the x axis.
//!
//! Columns: vertices; faces; [`Metrics::frame`] for one frame alone (volume and area of the
//! frame and of the linear blend, distortion, the distortion added beyond the two keys', flips
//! against the normals of the frame's target gradient field, [`Expected::Normals`]: what the
//! pipeline does for a frame of the linear method, against the domain's normals);
//! [`Metrics::panel`] per frame, as the pipeline measures solved frames (a panel of
//! `FRAMES_PER_PANEL` frames side by side); [`Metrics::new`], once per run; one Poisson frame
//! alone; per frame in a batch of 16 (`Interpolator::frames`); the same batch with every panel
//! shown to [`Metrics::panel`] (`Interpolator::frames_inspected`: the expected normals, the
//! panel's linear blends kept, and the metrics); and what that adds, as a share of the batched
//! frame.
//!
//! The README gives the latest figures, with the command and the machine.

use std::time::Instant;

use psi_mesh::shapes;
use psi_metrics::{Expected, FrameInfo, Metrics, Panel, Sample, face_distortions};
use psi_morph::{FrameSpec, Interpolator, Model, MorphOptions};

const BATCH: usize = 16;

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

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let sizes = if args.is_empty() { vec![25, 100] } else { args };
    println!(
        "| vertices | faces | metrics alone ms | metrics in a panel ms | setup ms | 1 frame ms | per frame in batch of {BATCH} ms | the same, measured ms | added |"
    );
    println!("|---:|---:|---:|---:|---:|---:|---:|---:|---:|");
    for k in sizes {
        let (a, b) = shapes::twisted_torus(k * 1000);
        let interp = Interpolator::new(
            vec![
                Model {
                    name: "torus".into(),
                    mesh: a.clone(),
                },
                Model {
                    name: "twisted".into(),
                    mesh: b,
                },
            ],
            &MorphOptions::default(),
        )
        .expect("valid pair");
        interp.prepare(&[(0, 1)]).expect("valid pair");
        let spec = FrameSpec::pair(0, 1, 0.37);
        let mut frames = interp
            .frames_with_normals(std::slice::from_ref(&spec))
            .expect("frame");
        let frame = frames.remove(0);
        let geometry = interp.geometry();
        let runs = 9;
        let setup = median_ms(runs, || {
            std::hint::black_box(Metrics::new(geometry, a.faces()));
        });
        let metrics = Metrics::new(geometry, a.faces());
        let source = face_distortions(geometry, a.faces(), interp.models()[0].mesh.positions());
        let target = face_distortions(geometry, a.faces(), interp.models()[1].mesh.positions());
        let sample = Sample {
            info: FrameInfo {
                frame: 0,
                t: 0.37,
                keys: &[&source, &target],
                edit: None,
                residual: frame.stats.residual,
            },
            positions: &frame.positions,
            linear: &frame.linear,
            expected: Expected::Normals(frame.normals.as_deref().expect("normals were asked for")),
        };
        let alone = median_ms(runs, || {
            std::hint::black_box(metrics.frame(&sample));
        });
        let one = median_ms(5, || {
            interp.recycle(interp.frame(&spec).expect("frame"));
        });
        let specs: Vec<FrameSpec> = (0..BATCH)
            .map(|i| FrameSpec::pair(0, 1, i as f64 / (BATCH - 1) as f64))
            .collect();
        let batch = median_ms(3, || {
            for frame in interp.frames(&specs).expect("frames") {
                interp.recycle(frame);
            }
        }) / BATCH as f64;
        // The panels measured as the pipeline measures them, and the time in Metrics::panel.
        let mut in_panels = Vec::new();
        let measured = median_ms(3, || {
            let mut time = 0.0;
            let frames = interp
                .frames_inspected(&specs, &mut |view| {
                    let infos: Vec<FrameInfo<'_>> = view
                        .stats
                        .iter()
                        .map(|stats| FrameInfo {
                            residual: stats.residual,
                            ..sample.info
                        })
                        .collect();
                    let panel = Panel {
                        positions: view.positions,
                        linear: view.linear,
                        normals: view.normals,
                        centroids: view.centroids,
                        frames: &infos,
                    };
                    let t = Instant::now();
                    std::hint::black_box(metrics.panel(&panel));
                    time += t.elapsed().as_secs_f64() * 1e3;
                })
                .expect("frames");
            for frame in frames {
                interp.recycle(frame);
            }
            in_panels.push(time / BATCH as f64);
        }) / BATCH as f64;
        in_panels.sort_by(f64::total_cmp);
        let panel = in_panels[in_panels.len() / 2];
        println!(
            "| {} | {} | {:.2} | {:.2} | {:.2} | {:.1} | {:.2} | {:.2} | {:.1} % |",
            a.vertex_count(),
            a.face_count(),
            alone,
            panel,
            setup,
            one,
            batch,
            measured,
            100.0 * (measured - batch) / batch,
        );
    }
}
