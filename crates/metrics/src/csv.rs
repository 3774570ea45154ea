//! The text of `metrics.csv`.

use std::fmt::Write;

use psi_mesh::EdgeTopology;

use crate::{Flips, FrameMetrics};

/// The column names of `metrics.csv`, in order.
pub const COLUMNS: [&str; 11] = [
    "frame",
    "t",
    "volume",
    "area",
    "linear_volume",
    "linear_area",
    "distortion_mean",
    "distortion_max",
    "distortion_added",
    "flipped_faces",
    "residual",
];

/// Whether the domain mesh bounds a volume: said in the header of `metrics.csv`, because the
/// volume columns of an open mesh are cone volumes, not enclosed ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Surface {
    /// No boundary edges: the volume is the enclosed volume.
    Closed,
    /// The mesh has boundary edges.
    Open {
        /// Number of boundary edges (edges with one face).
        boundary_edges: usize,
    },
}

impl Surface {
    /// Closed or open, from the faces alone.
    pub fn of(faces: &[[u32; 3]]) -> Self {
        match EdgeTopology::new(faces).boundary_edges().count() {
            0 => Surface::Closed,
            boundary_edges => Surface::Open { boundary_edges },
        }
    }
}

/// The header comment, one `# ` line each.
fn header(surface: Surface) -> String {
    let mesh = match surface {
        Surface::Closed => "mesh: closed (no boundary edges): volume is the enclosed volume".into(),
        Surface::Open { boundary_edges } => format!(
            "mesh: open ({boundary_edges} boundary edges): volume is a cone volume, not an enclosed one"
        ),
    };
    let lines = [
        "psi metrics",
        &mesh,
        "volume is signed and measured relative to the vertex centroid; for open meshes it is the volume of the cone from the centroid",
        "columns:",
        "  frame            frame number",
        "  t                time value of the frame",
        "  volume           signed volume of the frame (divergence theorem: the tetrahedra from the mean vertex position to every face)",
        "  area             surface area of the frame",
        "  linear_volume    volume of the vertex-wise linear blend at the same t",
        "  linear_area      surface area of that linear blend",
        "  distortion_mean  area-weighted mean over the domain faces of |s1 - s2| / sqrt(2 (s1^2 + s2^2)), s1 >= s2 the singular values of the face's Jacobian on the domain mesh: its relative distance to the nearest rotation times scale (0 for a similarity, 0.707 for a face collapsed to a segment)",
        "  distortion_max   largest per-face distortion",
        "  distortion_added largest amount by which a face's distortion exceeds that face's largest distortion in the models the frame lies between (0 if none does): what the interpolation adds",
        "  flipped_faces    faces whose normal points against the normal the morph asked for",
        "  residual         solver residual (largest Jacobi-scaled residual, a length; 0 for the linear method)",
        "numbers are in Rust's shortest round-trip scientific notation",
    ];
    lines.iter().map(|l| format!("# {l}\n")).collect()
}

/// The rows of a text [`csv`] wrote, in file order: each row exactly as it was (the numbers
/// parse back to the same `f64`), except [`Flips::faces`], which the file does not hold (it is
/// empty). An error names the 1-based line and what is wrong with it.
pub fn parse_csv(text: &str) -> Result<Vec<FrameMetrics>, String> {
    let mut lines = text
        .lines()
        .enumerate()
        .skip_while(|(_, l)| l.starts_with('#'));
    let columns = COLUMNS.join(",");
    match lines.next() {
        Some((_, l)) if l == columns => {}
        Some((n, _)) => return Err(format!("line {}: expected the columns {columns}", n + 1)),
        None => return Err("no column line".into()),
    }
    lines
        .map(|(n, line)| {
            let bad = |what: &str| format!("line {}: {what}", n + 1);
            let cells: Vec<&str> = line.split(',').collect();
            if cells.len() != COLUMNS.len() {
                return Err(bad(&format!(
                    "{} values, expected {}",
                    cells.len(),
                    COLUMNS.len()
                )));
            }
            let int = |i: usize| {
                cells[i]
                    .parse::<usize>()
                    .map_err(|_| bad(&format!("{}: \"{}\" is not a count", COLUMNS[i], cells[i])))
            };
            let num = |i: usize| {
                cells[i]
                    .parse::<f64>()
                    .map_err(|_| bad(&format!("{}: \"{}\" is not a number", COLUMNS[i], cells[i])))
            };
            Ok(FrameMetrics {
                frame: int(0)?,
                t: num(1)?,
                volume: num(2)?,
                area: num(3)?,
                linear_volume: num(4)?,
                linear_area: num(5)?,
                distortion_mean: num(6)?,
                distortion_max: num(7)?,
                distortion_added: num(8)?,
                flipped: Flips {
                    count: int(9)?,
                    faces: Vec::new(),
                },
                residual: num(10)?,
            })
        })
        .collect()
}

/// The text of `metrics.csv`: the header comment (each line starting with `#`), the column
/// names ([`COLUMNS`]), then one row per frame in increasing frame order (the order of `rows`
/// does not matter; frames with the same number keep their order).
///
/// Floating-point numbers are written with `{:e}`, the shortest text that parses back to the
/// same `f64` (`str::parse::<f64>`), so the file is exact; `NaN` and `inf` are written as such.
/// The same rows give the same bytes.
pub fn csv(rows: &[FrameMetrics], surface: Surface) -> String {
    let mut out = header(surface);
    out.push_str(&COLUMNS.join(","));
    out.push('\n');
    let mut order: Vec<&FrameMetrics> = rows.iter().collect();
    order.sort_by_key(|r| r.frame);
    for r in order {
        writeln!(
            out,
            "{},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{:e},{},{:e}",
            r.frame,
            r.t,
            r.volume,
            r.area,
            r.linear_volume,
            r.linear_area,
            r.distortion_mean,
            r.distortion_max,
            r.distortion_added,
            r.flipped.count,
            r.residual
        )
        .expect("writing to a String cannot fail");
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_read_back_exactly() {
        let row = |frame: usize, x: f64| FrameMetrics {
            frame,
            t: x / 3.0,
            volume: -0.0,
            area: f64::INFINITY,
            linear_volume: 1e-300 * x,
            linear_area: std::f64::consts::PI,
            distortion_mean: f64::NAN,
            distortion_max: 0.1 + 0.2,
            distortion_added: 5e-324,
            flipped: Flips {
                count: 3,
                faces: Vec::new(),
            },
            residual: 1.0 / 7.0,
        };
        let rows = vec![row(1001, 1.0), row(1002, 2.0)];
        let text = csv(&rows, Surface::Closed);
        let back = parse_csv(&text).unwrap();
        assert_eq!(csv(&back, Surface::Closed), text);
        assert_eq!(back[1].residual, rows[1].residual);
        assert!(back[0].volume.is_sign_negative() && back[0].distortion_mean.is_nan());
        let broken = text.replace("1002,", "x,");
        let err = parse_csv(&broken).unwrap_err();
        assert!(err.ends_with("frame: \"x\" is not a count"), "{err}");
        assert!(
            err.starts_with(&format!("line {}:", text.lines().count())),
            "{err}"
        );
    }
}
