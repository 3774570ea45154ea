//! The one line `psi run` and `psi check` print at the end.

use crate::FrameMetrics;

/// One line about a run: its worst frame (the most flipped faces, then the largest distortion,
/// then the lowest frame number) and the range of the volumes relative to the first frame, for
/// the frames and for the linear blend, e.g.
///
/// `worst frame 37 (t = 0.620): distortion 0.412, 0 flipped faces; volume 0.998–1.002 of frame 0 (linear 0.067–1.000)`
///
/// When the first frame's volume is zero or not finite (a flat open mesh), the range is given in
/// absolute numbers instead. `"no frames"` for no rows.
pub fn summary(rows: &[FrameMetrics]) -> String {
    let Some(first) = rows.iter().min_by_key(|r| r.frame) else {
        return "no frames".into();
    };
    let worst = rows
        .iter()
        .max_by(|a, b| {
            a.flipped
                .count
                .cmp(&b.flipped.count)
                .then(a.distortion_max.total_cmp(&b.distortion_max))
                .then(b.frame.cmp(&a.frame))
        })
        .expect("rows is not empty");
    let faces = match worst.flipped.count {
        1 => "1 flipped face".to_string(),
        n => format!("{n} flipped faces"),
    };
    let volume = span(rows.iter().map(|r| r.volume), first.volume);
    let linear = span(rows.iter().map(|r| r.linear_volume), first.linear_volume);
    let of_first = if relative(first.volume) {
        format!(" of frame {}", first.frame)
    } else {
        String::new()
    };
    format!(
        "worst frame {} (t = {:.3}): distortion {:.3}, {faces}; volume {volume}{of_first} (linear {linear})",
        worst.frame, worst.t, worst.distortion_max
    )
}

/// Whether values can be shown relative to `reference`.
fn relative(reference: f64) -> bool {
    reference != 0.0 && reference.is_finite()
}

/// `min–max` of `values`, divided by `reference` where [`relative`] allows.
fn span(values: impl Iterator<Item = f64>, reference: f64) -> String {
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    if relative(reference) {
        let (a, b) = (lo / reference, hi / reference);
        format!("{:.3}–{:.3}", a.min(b), a.max(b))
    } else {
        format!("{lo:.4e}–{hi:.4e}")
    }
}
