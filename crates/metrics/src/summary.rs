//! The one line `psi run` and `psi check` print at the end.

use crate::{FrameMetrics, Thresholds};

/// One line about a run: its worst frame (the most flipped faces, then the most distortion
/// added by the interpolation, then the largest distortion, then the lowest frame number), the
/// range of the volumes relative to the first frame, for the frames and for the linear blend,
/// and how many frames `thresholds` flags (with the first one's flags), e.g.
///
/// `worst frame 37 (t = 0.620): distortion 0.412 (0.020 beyond the keys'), 0 flipped faces; volume 0.998–1.002 of frame 0 (linear 0.067–1.000); no frame flagged`
///
/// When the first frame's volume is zero or not finite (a flat open mesh), the range is given in
/// absolute numbers instead. `"no frames"` for no rows.
pub fn summary(rows: &[FrameMetrics], thresholds: &Thresholds) -> String {
    let Some(first) = rows.iter().min_by_key(|r| r.frame) else {
        return "no frames".into();
    };
    let worst = rows
        .iter()
        .max_by(|a, b| {
            a.flipped
                .count
                .cmp(&b.flipped.count)
                .then(a.distortion_added.total_cmp(&b.distortion_added))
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
    let mut flagged: Vec<&FrameMetrics> = rows
        .iter()
        .filter(|r| !thresholds.flags(r).is_empty())
        .collect();
    flagged.sort_by_key(|r| r.frame);
    let flags = match flagged.first() {
        None => "no frame flagged".to_string(),
        Some(first) => {
            let reasons: Vec<String> = thresholds
                .flags(first)
                .iter()
                .map(ToString::to_string)
                .collect();
            format!(
                "{} of {} frames flagged (first: frame {}, {})",
                flagged.len(),
                rows.len(),
                first.frame,
                reasons.join(", ")
            )
        }
    };
    format!(
        "worst frame {} (t = {:.3}): distortion {:.3} ({:.3} beyond the keys'), {faces}; volume {volume}{of_first} (linear {linear}); {flags}",
        worst.frame, worst.t, worst.distortion_max, worst.distortion_added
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
