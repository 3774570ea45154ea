//! Time to render one 512 × 512 preview of a ~50k-face mesh on one thread.
//!
//! Run with `cargo bench -p psi-render`; prints the median over several runs, per mesh.

use std::time::Instant;

use psi_mesh::{TriMesh, shapes};
use psi_render::{Camera, CameraSettings, Style, render};

fn bench(name: &str, mesh: &TriMesh, runs: usize) {
    let settings = CameraSettings::default();
    let camera =
        Camera::try_new(&settings, mesh.bounds().expect("non-empty mesh")).expect("valid camera");
    let style = Style::default();
    let mut times: Vec<f64> = (0..runs)
        .map(|_| {
            let start = Instant::now();
            let frame = render(mesh.positions(), mesh.faces(), &camera, &style).expect("renders");
            let ms = start.elapsed().as_secs_f64() * 1e3;
            std::hint::black_box(frame);
            ms
        })
        .collect();
    times.sort_by(f64::total_cmp);
    println!(
        "{name}: {} faces, {}×{} at {s}×{s} samples per pixel: median {:.2} ms per frame (min {:.2}, max {:.2}, {runs} runs)",
        mesh.face_count(),
        settings.width,
        settings.height,
        times[runs / 2],
        times[0],
        times[runs - 1],
        s = style.supersampling,
    );
}

fn main() {
    let runs = 31;
    bench("torus 250×100", &shapes::torus(2.0, 0.6, 250, 100), runs);
    bench("icosphere(6)", &shapes::icosphere(6), runs);
    let bar = shapes::bar(128, 195, 0.25, 4.0, true);
    bench(
        "capped bar 128×195, bent 120°",
        &shapes::bend_bar(&bar, 4.0, 120f64.to_radians()),
        runs,
    );
}
