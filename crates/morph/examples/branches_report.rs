//! Is the consistent choice of rotation branches ever worse than the paper's shortest one?
//!
//! For every real pose pair in the data folder (each set's reference → every other model, and
//! each sequence's consecutive keys), computes frames t = 0.1 … 0.9 under both choices and
//! measures them with [`TearCheck`]: the worst edge-length factor and dihedral deviation from the
//! linear blend of the two models' values, over all frames, the number of edges and hinges beyond
//! the limits of issue 9 (1.5×, 30°; the most in any frame), and the mean dihedral deviation
//! (averaged over frames). Prints a Markdown table. "changed" counts the faces whose branch the
//! consistent choice moves; "time", for consecutive keys of a sequence, the faces whose branch
//! changes further when the previous pair's consistent field is given as time reference.
//! The verdict compares the five measures: "same" (bit-identical frames), "equal", "better" or
//! "worse" (on every measure that differs), "mixed".
//!
//! ```text
//! cargo run --release -p psi-morph --example branches_report [DATA_DIR] [SET…]
//! ```
//!
//! `DATA_DIR` defaults to `$PSI_DATA`, then `../shared/data` next to the workspace.

use std::path::{Path, PathBuf};
use std::time::Instant;

use psi_mesh::{Adjacency, TriMesh};
use psi_morph::branches::{LARGE_TURN, RotationBranch, consistent_rotations};
use psi_morph::{FaceTransforms, Frame, FrameSpec, Interpolator, Model, MorphOptions};
use tear::{TearCheck, TearMeasure};

/// The tear detector of the tests.
#[path = "../tests/tear/mod.rs"]
mod tear;

const TIMES: [f64; 9] = [0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9];

/// Sets whose files form a sequence: consecutive keys are measured as well.
const SEQUENCES: [&str; 4] = [
    "dt-horse-gallop",
    "dt-horse-collapse",
    "vlasic-crane",
    "vlasic-samba",
];

/// The worst of the frames of one choice.
#[derive(Debug, Clone, Copy)]
struct Worst {
    edge_ratio: f64,
    dihedral: f64,
    edges_beyond: usize,
    hinges_beyond: usize,
    mean_dihedral: f64,
}

impl Worst {
    fn of(measures: &[TearMeasure]) -> Self {
        let mut w = Worst {
            edge_ratio: 1.0,
            dihedral: 0.0,
            edges_beyond: 0,
            hinges_beyond: 0,
            mean_dihedral: 0.0,
        };
        for m in measures {
            w.edge_ratio = w.edge_ratio.max(m.max_edge_ratio);
            w.dihedral = w.dihedral.max(m.max_dihedral);
            w.edges_beyond = w.edges_beyond.max(m.edges_beyond);
            w.hinges_beyond = w.hinges_beyond.max(m.hinges_beyond);
            w.mean_dihedral += m.mean_dihedral / measures.len() as f64;
        }
        w
    }

    fn cells(&self) -> String {
        format!(
            "{:.3} | {:.1} | {} | {} | {:.3}",
            self.edge_ratio,
            self.dihedral.to_degrees(),
            self.edges_beyond,
            self.hinges_beyond,
            self.mean_dihedral.to_degrees()
        )
    }

    /// The five measures, for comparing choices (all "smaller is better").
    fn values(&self) -> [f64; 5] {
        [
            self.edge_ratio,
            self.dihedral,
            self.edges_beyond as f64,
            self.hinges_beyond as f64,
            self.mean_dihedral,
        ]
    }
}

/// Sums over all pairs (shortest, consistent), and how often consistent is worse.
#[derive(Debug, Default)]
struct Totals {
    edges: (usize, usize),
    hinges: (usize, usize),
    more_edges: usize,
    more_hinges: usize,
    higher_mean: usize,
}

impl Totals {
    fn add(&mut self, s: &Worst, c: &Worst) {
        self.edges.0 += s.edges_beyond;
        self.edges.1 += c.edges_beyond;
        self.hinges.0 += s.hinges_beyond;
        self.hinges.1 += c.hinges_beyond;
        self.more_edges += usize::from(c.edges_beyond > s.edges_beyond);
        self.more_hinges += usize::from(c.hinges_beyond > s.hinges_beyond);
        self.higher_mean += usize::from(c.mean_dihedral > s.mean_dihedral);
    }
}

/// "same" (bit-identical frames), "better", "worse" or "mixed", comparing consistent with
/// shortest on every measure (a relative difference below 1e-9 counts as equal).
fn verdict(identical: bool, shortest: &Worst, consistent: &Worst) -> &'static str {
    if identical {
        return "same";
    }
    let (mut better, mut worse) = (false, false);
    for (s, c) in shortest.values().iter().zip(consistent.values()) {
        let tol = 1e-9 * s.abs().max(c.abs()).max(1e-300);
        better |= c < s - tol;
        worse |= c > s + tol;
    }
    match (better, worse) {
        (false, false) => "equal",
        (true, false) => "better",
        (false, true) => "**worse**",
        (true, true) => "mixed",
    }
}

fn frames(a: &TriMesh, b: &TriMesh, rotation: RotationBranch) -> Vec<Frame> {
    let models = vec![
        Model {
            name: "a".into(),
            mesh: a.clone(),
        },
        Model {
            name: "b".into(),
            mesh: b.clone(),
        },
    ];
    let options = MorphOptions {
        rotation,
        ..MorphOptions::default()
    };
    let interp = Interpolator::new(models, &options).expect("corresponding models");
    let specs: Vec<FrameSpec> = TIMES.iter().map(|&t| FrameSpec::pair(0, 1, t)).collect();
    interp.frames(&specs).expect("frames")
}

fn measure(check: &TearCheck, frames: &[Frame]) -> Worst {
    let m: Vec<TearMeasure> = frames
        .iter()
        .zip(TIMES)
        .map(|(f, t)| check.measure(&f.positions, t))
        .collect();
    Worst::of(&m)
}

fn mesh_files(set: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(set)
        .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
        .unwrap_or_default();
    files.retain(|p| {
        p.is_file()
            && p.extension()
                .is_some_and(|e| ["obj", "ply", "off"].contains(&e.to_str().unwrap_or("")))
    });
    // The reference model first: named so (or "neutral"), or, in a set of numbered files, the one
    // without a number (`elephant-poses` before `1`); then natural order (`cactus2` before
    // `cactus10`).
    let numbered = |p: &PathBuf| name(p).chars().all(|c| c.is_ascii_digit());
    let any_numbered = files.iter().any(numbered);
    let key = |p: &PathBuf| {
        let stem = name(p);
        let digits: String = stem.chars().filter(char::is_ascii_digit).collect();
        let number: u64 = digits.parse().unwrap_or(0);
        let letters: String = stem.chars().filter(|c| !c.is_ascii_digit()).collect();
        let reference = stem.contains("reference")
            || stem.contains("neutral")
            || (any_numbered && digits.is_empty());
        (!reference, letters, number, stem)
    };
    files.sort_by_key(key);
    files
}

fn name(p: &Path) -> String {
    p.file_stem().unwrap_or_default().to_string_lossy().into()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let dir = args
        .next()
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("PSI_DATA").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data"));
    let only: Vec<String> = args.collect();
    let subfolders = |d: &Path| -> Vec<PathBuf> {
        let mut v: Vec<PathBuf> = std::fs::read_dir(d)
            .unwrap_or_else(|e| panic!("{}: {e}", d.display()))
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.is_dir())
            .collect();
        v.sort();
        v
    };
    // Each set, and the derived sets inside it (`ict-facekit/derived-head-tri`).
    let sets: Vec<PathBuf> = subfolders(&dir)
        .into_iter()
        .flat_map(|s| std::iter::once(s.clone()).chain(subfolders(&s)))
        .collect();
    println!(
        "Frames t = 0.1 … 0.9; per choice: max edge factor | max dihedral deviation (°) | \
         edges beyond 1.5× | hinges beyond 30° (most in one frame) | mean dihedral deviation (°)\n\
         changed: faces off their shortest branch; time: faces changed further by the previous \
         pair's field as time reference (consecutive keys only)\n"
    );
    println!(
        "| set | pair | faces | >170° | changed | time | shortest: edge | dih° | e>1.5 | h>30° | mean° \
         | consistent: edge | dih° | e>1.5 | h>30° | mean° | verdict |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let started = Instant::now();
    let mut tally = std::collections::BTreeMap::<&str, usize>::new();
    let mut totals = Totals::default();
    for set in sets {
        let set_name = set
            .strip_prefix(&dir)
            .unwrap_or(&set)
            .to_string_lossy()
            .to_string();
        if !only.is_empty() && !only.contains(&set_name) {
            continue;
        }
        let files = mesh_files(&set);
        let meshes: Vec<(String, TriMesh)> = files
            .iter()
            .filter_map(|p| match psi_io::read_mesh(p) {
                Ok(l) => Some((name(p), l.mesh)),
                Err(e) => {
                    eprintln!("{}: {e}", p.display());
                    None
                }
            })
            .collect();
        let mut pairs: Vec<(usize, usize)> = (1..meshes.len()).map(|k| (0, k)).collect();
        if SEQUENCES.contains(&set_name.as_str()) {
            pairs.extend((2..meshes.len()).map(|k| (k - 1, k)));
        }
        for (i, j) in pairs {
            let (a, b) = (&meshes[i].1, &meshes[j].1);
            if a.faces() != b.faces() {
                eprintln!(
                    "{set_name}: {} and {} differ in faces",
                    meshes[i].0, meshes[j].0
                );
                continue;
            }
            let shortest = FaceTransforms::between(a, b);
            let beyond = shortest
                .rotations()
                .iter()
                .filter(|w| w.length() > LARGE_TURN)
                .count();
            let graph = Adjacency::of_faces(a.faces());
            let chosen = consistent_rotations(&graph, &shortest, None);
            // In a sequence, the branches chosen with the previous pair as time reference.
            let timed = (i + 1 == j && i > 0).then(|| {
                let before = FaceTransforms::between(&meshes[i - 1].1, a);
                let previous = consistent_rotations(&graph, &before, None);
                let with = consistent_rotations(&graph, &shortest, Some(&previous));
                with.iter().zip(&chosen).filter(|(w, c)| w != c).count()
            });
            let changed = chosen
                .iter()
                .zip(shortest.rotations())
                .filter(|(c, s)| c != s)
                .count();
            let check = TearCheck::new(a, b);
            let fs = frames(a, b, RotationBranch::Shortest);
            let fc = frames(a, b, RotationBranch::Consistent);
            let identical = fs == fc;
            let (ws, wc) = (measure(&check, &fs), measure(&check, &fc));
            let v = verdict(identical, &ws, &wc);
            *tally.entry(v).or_default() += 1;
            totals.add(&ws, &wc);
            println!(
                "| {set_name} | {} → {} | {} | {beyond} | {changed} | {} | {} | {} | {v} |",
                meshes[i].0,
                meshes[j].0,
                a.face_count(),
                timed.map_or("—".to_string(), |n| n.to_string()),
                ws.cells(),
                wc.cells()
            );
        }
    }
    println!(
        "\n{tally:?} in {:.1} s\n\
         over all pairs: edges beyond 1.5× {} (shortest) vs {} (consistent), more with consistent \
         in {} pairs; hinges beyond 30° {} vs {}, more in {} pairs; mean dihedral deviation \
         higher with consistent in {} pairs",
        started.elapsed().as_secs_f64(),
        totals.edges.0,
        totals.edges.1,
        totals.more_edges,
        totals.hinges.0,
        totals.hinges.1,
        totals.more_hinges,
        totals.higher_mean
    );
}
