//! The formatted outputs: CSV text, flags, the summary line and the plot.

use psi_metrics::{
    COLUMNS, Flag, Flips, FrameMetrics, PlotError, Surface, Thresholds, csv, report_png_rgb,
    summary,
};

/// A morph of 11 frames in the manner of the paper's Fig. 7: the Poisson volume stays at 2, the
/// linear one dips to a fraction at t = 0.5; frame 6 has two flipped faces and frame 8 a large
/// distortion, most of it added by the interpolation.
fn rows() -> Vec<FrameMetrics> {
    (0..=10)
        .map(|i| {
            let t = f64::from(i) / 10.0;
            let dip = 1.0 - 0.93 * (std::f64::consts::PI * t).sin().powi(2);
            FrameMetrics {
                frame: i as usize,
                t,
                volume: 2.0 * (1.0 + 1e-4 * t * (1.0 - t)),
                area: 9.0 + 0.1 * t,
                linear_volume: 2.0 * dip,
                linear_area: 9.0 * (0.6 + 0.4 * dip),
                distortion_mean: 0.01 * t,
                distortion_max: if i == 8 { 0.6 } else { 0.05 * t },
                distortion_added: if i == 8 { 0.4 } else { 0.01 * t },
                flipped: if i == 6 {
                    Flips {
                        count: 2,
                        faces: vec![17, 40],
                    }
                } else {
                    Flips::default()
                },
                residual: 1e-15 * f64::from(i + 1),
            }
        })
        .collect()
}

/// The numbers of a row, as the CSV has them.
fn fields(r: &FrameMetrics) -> [f64; 11] {
    [
        r.frame as f64,
        r.t,
        r.volume,
        r.area,
        r.linear_volume,
        r.linear_area,
        r.distortion_mean,
        r.distortion_max,
        r.distortion_added,
        r.flipped.count as f64,
        r.residual,
    ]
}

#[test]
fn csv_is_deterministic_ordered_and_parses_back_exactly() {
    let mut rows = rows();
    // Awkward values survive the trip: non-terminating fractions, extremes, signs, NaN.
    rows[3].volume = 0.1 + 0.2;
    rows[4].area = f64::MIN_POSITIVE / 3.0;
    rows[5].linear_volume = -f64::MAX;
    rows[7].residual = f64::NAN;
    rows[9].distortion_mean = -0.0;
    let text = csv(&rows, Surface::Closed);
    let mut shuffled = rows.clone();
    shuffled.reverse();
    shuffled.swap(2, 7);
    assert_eq!(csv(&shuffled, Surface::Closed).as_bytes(), text.as_bytes());

    let mut lines = text.lines();
    let comments: Vec<&str> = lines.by_ref().take_while(|l| l.starts_with('#')).collect();
    assert_eq!(comments[0], "# psi metrics");
    assert!(comments.iter().any(|l| l.contains(
        "volume is signed and measured relative to the vertex centroid; for open meshes it is the volume of the cone from the centroid"
    )));
    assert!(comments.iter().any(|l| l.contains("mesh: closed")));
    for column in COLUMNS {
        assert!(
            comments
                .iter()
                .any(|l| l.trim_start_matches("#   ").starts_with(column)),
            "{column}"
        );
    }
    // take_while consumed the column line.
    let header = text.lines().nth(comments.len()).unwrap();
    assert_eq!(
        header,
        "frame,t,volume,area,linear_volume,linear_area,distortion_mean,distortion_max,distortion_added,flipped_faces,residual"
    );
    let body: Vec<&str> = lines.collect();
    assert_eq!(body.len(), rows.len());
    for (line, row) in body.iter().zip(&rows) {
        let parsed: Vec<f64> = line.split(',').map(|v| v.parse().unwrap()).collect();
        for (p, e) in parsed.iter().zip(fields(row)) {
            assert!(
                p.to_bits() == e.to_bits() || (p.is_nan() && e.is_nan()),
                "{line}: {p} vs {e}"
            );
        }
    }
    assert!(text.ends_with('\n') && !text.contains('\r'));

    let open = csv(&rows, Surface::Open { boundary_edges: 24 });
    assert!(open.contains("# mesh: open (24 boundary edges)"));
    assert_eq!(
        open.lines().filter(|l| !l.starts_with('#')).count(),
        rows.len() + 1
    );
}

#[test]
fn flags_name_the_limits_a_frame_exceeds() {
    let rows = rows();
    let th = Thresholds::default();
    assert!(th.flags(&rows[2]).is_empty());
    assert_eq!(th.flags(&rows[6]), vec![Flag::Flipped { faces: 2 }]);
    assert_eq!(
        th.flags(&rows[8]),
        vec![Flag::Distorted {
            added: 0.4,
            limit: 0.1
        }]
    );
    assert_eq!(th.flags(&rows[6])[0].to_string(), "2 flipped faces");
    assert_eq!(
        th.flags(&rows[8])[0].to_string(),
        "distortion 0.400 beyond the keys' > 0.1"
    );
    let strict = Thresholds {
        distortion_added: 0.001,
        flipped_faces: 2,
        residual: 5e-15,
    };
    assert_eq!(
        strict.flags(&rows[6]).len(),
        2,
        "{:?}",
        strict.flags(&rows[6])
    );
    assert_eq!(
        strict.flags(&rows[6])[1],
        Flag::Residual {
            residual: 7e-15,
            limit: 5e-15
        }
    );
    let mut broken = rows[0].clone();
    broken.distortion_added = f64::NAN;
    assert_eq!(th.flags(&broken).len(), 1);
}

#[test]
fn summary_names_the_worst_frame_and_the_volume_ranges() {
    let rows = rows();
    assert_eq!(
        summary(&rows, &Thresholds::default()),
        "worst frame 6 (t = 0.600): distortion 0.030 (0.006 beyond the keys'), 2 flipped faces; volume 1.000–1.000 of frame 0 (linear 0.070–1.000); 2 of 11 frames flagged (first: frame 6, 2 flipped faces)"
    );
    let calm: Vec<FrameMetrics> = rows
        .iter()
        .filter(|r| r.flipped.count == 0)
        .cloned()
        .collect();
    assert!(summary(&calm, &Thresholds::default()).starts_with(
        "worst frame 8 (t = 0.800): distortion 0.600 (0.400 beyond the keys'), 0 flipped faces;"
    ));
    assert_eq!(summary(&[], &Thresholds::default()), "no frames");
    let mut flat = rows[..2].to_vec();
    for r in &mut flat {
        r.volume = 0.0;
        r.linear_volume = 0.0;
    }
    assert!(
        summary(&flat, &Thresholds::default())
            .ends_with("volume 0.0000e0–0.0000e0 (linear 0.0000e0–0.0000e0); no frame flagged"),
        "{}",
        summary(&flat, &Thresholds::default())
    );
}

/// Pixels of `buf` close to `rgb`.
fn count(buf: &[u8], rgb: [u8; 3]) -> usize {
    buf.chunks_exact(3)
        .filter(|p| p.iter().zip(rgb).all(|(a, b)| a.abs_diff(b) < 40))
        .count()
}

#[test]
fn plot_fills_a_buffer_of_the_right_size_with_curves_and_marks() {
    let rows = rows();
    let (w, h) = (800, 600);
    let buf = report_png_rgb(&rows, &Thresholds::default(), w, h).unwrap();
    assert_eq!(buf.len(), (w * h * 3) as usize);
    let white = count(&buf, [255, 255, 255]);
    assert!(
        white < buf.len() / 3 - 10_000,
        "mostly blank: {white} white pixels"
    );
    assert!(count(&buf, [31, 88, 180]) > 500, "no Poisson curve");
    assert!(count(&buf, [230, 120, 20]) > 300, "no linear curve");
    assert!(count(&buf, [215, 25, 28]) > 50, "no flagged markers");
    assert!(count(&buf, [0, 0, 0]) > 1000, "no axes or labels");
    assert_eq!(
        report_png_rgb(&rows, &Thresholds::default(), w, h).unwrap(),
        buf
    );

    // Nothing flagged: no red.
    let lenient = Thresholds {
        distortion_added: 1.0,
        flipped_faces: 10,
        ..Thresholds::default()
    };
    let calm = report_png_rgb(&rows, &lenient, w, h).unwrap();
    assert!(count(&calm, [215, 25, 28]) < 50);

    // No frames: a white image that says so; one frame: still drawn.
    let empty = report_png_rgb(&[], &Thresholds::default(), 320, 240).unwrap();
    assert!(count(&empty, [255, 255, 255]) > 320 * 240 - 2000);
    assert!(count(&empty, [255, 255, 255]) < 320 * 240 - 50, "no text");
    let one = report_png_rgb(&rows[..1], &Thresholds::default(), 320, 240).unwrap();
    assert_eq!(one.len(), 320 * 240 * 3);

    assert_eq!(
        report_png_rgb(&rows, &Thresholds::default(), 20, 600),
        Err(PlotError::Size {
            width: 20,
            height: 600
        })
    );
}
