//! The text of `metrics.csv`.

use std::fmt::Write;

use psi_mesh::EdgeTopology;

use crate::FrameMetrics;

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
