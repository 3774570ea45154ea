//! `report.png`: volume and area over t, the way the paper's Fig. 7 shows them.

use std::ops::Range;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::register_font;

use crate::{FrameMetrics, Thresholds};

/// Smallest width and height [`report_png_rgb`] draws (room for the labels of two panels).
pub const MIN_SIZE: (u32, u32) = (320, 240);
/// Largest width and height [`report_png_rgb`] draws.
pub const MAX_SIZE: (u32, u32) = (8192, 8192);

/// The Poisson frames' curve: solid blue.
const POISSON: RGBColor = RGBColor(31, 88, 180);
/// The linear blend's curve: dashed orange.
const LINEAR: RGBColor = RGBColor(230, 120, 20);
/// Markers of flagged frames.
const FLAGGED: RGBColor = RGBColor(215, 25, 28);

/// Why the plot could not be drawn.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum PlotError {
    /// The requested size is outside [`MIN_SIZE`] ..= [`MAX_SIZE`].
    #[error(
        "a plot of {width} × {height} pixels is outside the supported {}–{} × {}–{}",
        MIN_SIZE.0, MAX_SIZE.0, MIN_SIZE.1, MAX_SIZE.1
    )]
    Size {
        /// Requested width.
        width: u32,
        /// Requested height.
        height: u32,
    },
    /// The bundled font could not be loaded.
    #[error("the bundled DejaVu Sans font could not be loaded")]
    Font,
    /// plotters reported an error.
    #[error("drawing the plot failed: {0}")]
    Draw(String),
}

/// Registers the bundled DejaVu Sans as plotters' `sans-serif` (once per process); false if the
/// font does not parse.
fn font_ready() -> bool {
    static READY: OnceLock<bool> = OnceLock::new();
    *READY.get_or_init(|| {
        register_font("sans-serif", FontStyle::Normal, dejavu::sans::regular()).is_ok()
    })
}

fn draw_error(e: impl std::fmt::Display) -> PlotError {
    PlotError::Draw(e.to_string())
}

/// One panel's data: its title and the `(t, value)` points of the frames, of the linear blend
/// and of the flagged frames, in frame order.
struct Curves {
    title: &'static str,
    poisson: Vec<(f64, f64)>,
    linear: Vec<(f64, f64)>,
    flagged: Vec<(f64, f64)>,
}

impl Curves {
    /// The curves of `value` and `linear` of the rows (sorted by frame), each divided by its
    /// first frame's value when both of those are finite and non-zero (the paper's Fig. 7 shows
    /// ratios); `name` is the title for relative and for absolute values.
    fn new(
        name: &'static [&'static str; 2],
        rows: &[&FrameMetrics],
        flagged: &[bool],
        value: fn(&FrameMetrics) -> f64,
        linear: fn(&FrameMetrics) -> f64,
    ) -> Self {
        let usable = |v: f64| v != 0.0 && v.is_finite();
        let (p0, l0) = (value(rows[0]), linear(rows[0]));
        let relative = usable(p0) && usable(l0);
        let (p0, l0) = if relative { (p0, l0) } else { (1.0, 1.0) };
        let curve = |get: fn(&FrameMetrics) -> f64, by: f64, keep: &dyn Fn(usize) -> bool| {
            rows.iter()
                .enumerate()
                .filter(|(i, _)| keep(*i))
                .map(|(_, r)| (r.t, get(r) / by))
                .filter(|(t, v)| t.is_finite() && v.is_finite())
                .collect()
        };
        Self {
            title: name[usize::from(!relative)],
            poisson: curve(value, p0, &|_| true),
            linear: curve(linear, l0, &|_| true),
            flagged: curve(value, p0, &|i| flagged[i]),
        }
    }

    /// The x and y ranges that hold every point, with a margin; a single value gets a range
    /// around it.
    fn ranges(&self) -> (Range<f64>, Range<f64>) {
        let all = || self.poisson.iter().chain(&self.linear);
        let span = |values: &mut dyn Iterator<Item = f64>| {
            let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            if lo > hi {
                return 0.0..1.0;
            }
            let pad = match (hi > lo, lo != 0.0) {
                (true, _) => 0.05 * (hi - lo),
                (false, true) => 0.05 * lo.abs(),
                (false, false) => 0.5,
            };
            (lo - pad)..(hi + pad)
        };
        let x = span(&mut all().map(|p| p.0));
        let y = span(&mut all().map(|p| p.1));
        (x, y)
    }
}

/// Draws one panel into `area`.
fn panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    curves: &Curves,
    font_px: u32,
) -> Result<(), PlotError>
where
    DB::ErrorType: 'static,
{
    let (x, y) = curves.ranges();
    let (w, h) = area.dim_in_pixel();
    let (x_ticks, y_ticks) = (
        (w / (5 * font_px)).clamp(2, 11) as usize,
        (h / (3 * font_px)).clamp(2, 11) as usize,
    );
    // Enough decimals to tell the ticks apart.
    let digits = (-((y.end - y.start) / y_ticks as f64).log10())
        .ceil()
        .clamp(1.0, 12.0) as usize;
    let mut chart = ChartBuilder::on(area)
        .caption(curves.title, ("sans-serif", font_px + 4))
        .margin(font_px / 2 + 4)
        .x_label_area_size(font_px * 2 + 6)
        .y_label_area_size(font_px * 4)
        .build_cartesian_2d(x, y)
        .map_err(draw_error)?;
    chart
        .configure_mesh()
        .x_desc("t")
        .x_labels(x_ticks)
        .y_labels(y_ticks)
        .label_style(("sans-serif", font_px))
        .x_label_formatter(&|v| format!("{v:.2}"))
        .y_label_formatter(&|v| format!("{v:.digits$}"))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(draw_error)?;
    let stroke = (font_px / 8).max(2);
    chart
        .draw_series(
            LineSeries::new(curves.poisson.iter().copied(), POISSON.stroke_width(stroke))
                .point_size(if curves.poisson.len() == 1 {
                    stroke + 2
                } else {
                    0
                }),
        )
        .map_err(draw_error)?
        .label("Poisson")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], POISSON.stroke_width(2)));
    chart
        .draw_series(DashedLineSeries::new(
            curves.linear.iter().copied(),
            8,
            5,
            LINEAR.stroke_width(stroke),
        ))
        .map_err(draw_error)?
        .label("linear")
        .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], LINEAR.stroke_width(2)));
    if !curves.flagged.is_empty() {
        let radius = (font_px / 3).max(3);
        chart
            .draw_series(
                curves
                    .flagged
                    .iter()
                    .map(|&p| Circle::new(p, radius, FLAGGED.filled())),
            )
            .map_err(draw_error)?
            .label("flagged")
            .legend(move |(x, y)| Circle::new((x + 10, y), radius, FLAGGED.filled()));
    }
    chart
        .configure_series_labels()
        .label_font(("sans-serif", font_px))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .position(SeriesLabelPosition::LowerLeft)
        .draw()
        .map_err(draw_error)?;
    Ok(())
}

/// Draws the report plot into an RGB8 buffer of `width × height` pixels (row-major, top row
/// first, 3 bytes a pixel), ready for a PNG encoder.
///
/// Two panels, as in the paper's Fig. 7: volume over t on top, surface area over t below; the
/// frames in a solid blue line, the linear blend in a dashed orange one, each relative to its
/// first frame (the lowest frame number), so a volume-preserving morph is a flat line at 1.
/// Frames that [`Thresholds::flags`] flags are marked with red dots on the frames' curves. When
/// the first frame's value is zero or not finite the panel shows absolute values and says so.
/// Non-finite points are left out. Rows may come in any order. Labels use DejaVu Sans, bundled
/// in the binary, so no system font or font library is needed; the same rows give the same
/// bytes.
pub fn report_png_rgb(
    rows: &[FrameMetrics],
    thresholds: &Thresholds,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, PlotError> {
    if !(MIN_SIZE.0..=MAX_SIZE.0).contains(&width) || !(MIN_SIZE.1..=MAX_SIZE.1).contains(&height) {
        return Err(PlotError::Size { width, height });
    }
    if !font_ready() {
        return Err(PlotError::Font);
    }
    let mut buf = vec![255u8; width as usize * height as usize * 3];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (width, height)).into_drawing_area();
        root.fill(&WHITE).map_err(draw_error)?;
        let mut sorted: Vec<&FrameMetrics> = rows.iter().collect();
        sorted.sort_by_key(|r| r.frame);
        if sorted.is_empty() {
            let font_px = (height / 20).clamp(12, 48);
            root.draw(&Text::new(
                "no frames",
                (width as i32 / 2 - 3 * font_px as i32, height as i32 / 2),
                ("sans-serif", font_px),
            ))
            .map_err(draw_error)?;
        } else {
            let flagged: Vec<bool> = sorted
                .iter()
                .map(|r| !thresholds.flags(r).is_empty())
                .collect();
            let font_px = (height / 40).min(width / 50).clamp(9, 32);
            let volume = Curves::new(
                &["volume relative to the first frame", "volume"],
                &sorted,
                &flagged,
                |r| r.volume,
                |r| r.linear_volume,
            );
            let area = Curves::new(
                &["surface area relative to the first frame", "surface area"],
                &sorted,
                &flagged,
                |r| r.area,
                |r| r.linear_area,
            );
            let panels = root.split_evenly((2, 1));
            panel(&panels[0], &volume, font_px)?;
            panel(&panels[1], &area, font_px)?;
        }
        root.present().map_err(draw_error)?;
    }
    Ok(buf)
}
