//! The metrics flag what the interpolation adds to its keys: nothing on the bundled faces, whose
//! keys are already far from the domain; the collapse of a linear blend through a 150° bend.

use std::path::{Path, PathBuf};

use psi_metrics::Thresholds;
use psi_morph::Method;
use psi_pipeline::{Silent, prepare};

/// One row of `metrics.csv`: frame, distortion_max, distortion_added, flipped_faces.
struct Row {
    frame: usize,
    distortion_max: f64,
    distortion_added: f64,
    flipped: usize,
}

/// Runs `configs/NAME` with `frames` frames and `method` into `out`, returning the rows of its
/// `metrics.csv` and the summary line.
fn run(name: &str, frames: usize, method: Method, out: &Path) -> (Vec<Row>, String) {
    let file: PathBuf = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../configs")
        .join(name);
    let text = std::fs::read_to_string(&file).unwrap();
    let text = text
        .lines()
        .map(|l| {
            if l.starts_with("frames =") {
                format!("frames = {frames}")
            } else {
                l.to_string()
            }
        })
        .collect::<Vec<_>>()
        .join("\n");
    let mut plan = psi_config::parse(&text, &file).unwrap_or_else(|e| panic!("{e}"));
    plan.output.dir = out.to_path_buf();
    plan.method.interpolator = method;
    plan.output.preview = None;
    plan.output.mesh = vec![psi_io::FileKind::Ply];
    let session = prepare(&plan, 2).unwrap_or_else(|e| panic!("{e}"));
    let report = session
        .run_frames(&(0..frames).collect::<Vec<_>>(), 2, &text, &Silent)
        .unwrap();
    let csv = std::fs::read_to_string(out.join("metrics.csv")).unwrap();
    let mut lines = csv.lines().filter(|l| !l.starts_with('#'));
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let column = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (max, added, flipped) = (
        column("distortion_max"),
        column("distortion_added"),
        column("flipped_faces"),
    );
    let rows = lines
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            Row {
                frame: v[0].parse().unwrap(),
                distortion_max: v[max].parse().unwrap(),
                distortion_added: v[added].parse().unwrap(),
                flipped: v[flipped].parse().unwrap(),
            }
        })
        .collect();
    (rows, report.summaries.join("\n"))
}

#[test]
fn the_bundled_faces_are_not_flagged() {
    let out = tempfile::tempdir().unwrap();
    let (rows, summary) = run("heads.toml", 13, Method::Poisson, out.path());
    let limit = Thresholds::default();
    // The keys themselves are far from the domain (the jaw opens, the mouth smiles): an absolute
    // limit on the distortion would flag most frames and say nothing.
    let beyond_absolute = rows.iter().filter(|r| r.distortion_max > 0.45).count();
    assert!(beyond_absolute >= rows.len() / 2, "{beyond_absolute}");
    // What the interpolation adds stays well below the limit, and no face flips.
    for r in &rows {
        assert!(
            r.distortion_added < limit.distortion_added,
            "frame {}: {}",
            r.frame,
            r.distortion_added
        );
        assert_eq!(r.flipped, 0, "frame {}", r.frame);
    }
    assert!(summary.ends_with("; no frame flagged"), "{summary}");
}

#[test]
fn a_linear_blend_through_a_bend_is_flagged() {
    let out = tempfile::tempdir().unwrap();
    let (rows, summary) = run("bar.toml", 9, Method::Linear, out.path());
    let limit = Thresholds::default().distortion_added;
    let added: Vec<f64> = rows.iter().map(|r| r.distortion_added).collect();
    // The keys add nothing; half-way the blend squashes the turning faces.
    assert!(added[0] < 1e-9 && added[8] < 1e-9, "{added:?}");
    assert!(added[4] > 2.0 * limit, "{added:?}");
    assert!(
        summary.contains(" of 9 frames flagged (first: frame "),
        "{summary}"
    );
    // The Poisson frames of the same bend keep the faces' shapes.
    let poisson = tempfile::tempdir().unwrap();
    let (rows, summary) = run("bar.toml", 9, Method::Poisson, poisson.path());
    assert!(rows.iter().all(|r| r.distortion_added < limit));
    assert!(summary.ends_with("; no frame flagged"), "{summary}");
}
