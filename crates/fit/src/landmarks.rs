//! The landmarks file: which source vertex goes where on the target.
//!
//! One landmark a line, either `source_vertex target_vertex` (0-based vertex ids) or
//! `source_vertex x y z` (a point on or near the target). `#` starts a comment; blank lines are
//! skipped. [`LandmarkFile::parse`] checks the syntax, [`LandmarkFile::resolve`] checks the ids
//! against the two meshes; both report every bad line, with the file and line number.

use std::fmt;
use std::path::{Path, PathBuf};

use psi_mesh::{Components, DVec3, TriMesh};

use crate::similarity::MIN_LANDMARKS;

/// Where a landmark's source vertex goes.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LandmarkTarget {
    /// A vertex of the target mesh, by id (as written; [`LandmarkFile::resolve`] checks it).
    Vertex(u64),
    /// A point in the target's coordinates.
    Point(DVec3),
}

/// One line of a landmarks file.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LandmarkEntry {
    /// The line it was read from (1-based).
    pub line: usize,
    /// The source vertex id (as written; [`LandmarkFile::resolve`] checks it).
    pub source: u64,
    /// Where it goes.
    pub target: LandmarkTarget,
}

/// A landmark ready for [`crate::fit`]: source vertex `source` belongs at `target`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Landmark {
    /// The source vertex id.
    pub source: u32,
    /// Its place, in the target's coordinates.
    pub target: DVec3,
}

/// A parsed landmarks file.
#[derive(Debug, Clone, PartialEq)]
pub struct LandmarkFile {
    /// The file's name, for messages.
    pub path: PathBuf,
    /// The landmarks in file order.
    pub entries: Vec<LandmarkEntry>,
}

/// What is wrong with one line (or with the file as a whole).
#[derive(Debug, Clone, PartialEq)]
pub enum LandmarkProblem {
    /// The file could not be read.
    Unreadable(String),
    /// A line with neither two nor four values.
    FieldCount(usize),
    /// A value that should be a vertex id.
    NotAnId(String),
    /// A coordinate that is not a finite number.
    NotANumber(String),
    /// A source vertex id past the source's vertices.
    SourceOutOfRange {
        /// The id as written.
        vertex: u64,
        /// The source's vertex count.
        count: usize,
    },
    /// A target vertex id past the target's vertices.
    TargetOutOfRange {
        /// The id as written.
        vertex: u64,
        /// The target's vertex count.
        count: usize,
    },
    /// A source vertex that no face uses (it takes no part in the fit).
    SourceUnused(u32),
    /// A source vertex named on an earlier line too.
    DuplicateSource {
        /// The vertex.
        vertex: u32,
        /// The earlier line.
        first: usize,
    },
    /// A target vertex named on an earlier line too (two source vertices cannot both go there).
    DuplicateTarget {
        /// The vertex.
        vertex: u32,
        /// The earlier line.
        first: usize,
    },
    /// Fewer landmarks than the initial similarity needs.
    TooFew {
        /// Landmarks in the file.
        found: usize,
    },
}

impl fmt::Display for LandmarkProblem {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Unreadable(e) => write!(f, "cannot read the landmarks: {e}"),
            Self::FieldCount(n) => write!(
                f,
                "expected `source_vertex target_vertex` or `source_vertex x y z`, found {n} values"
            ),
            Self::NotAnId(s) => write!(f, "\"{s}\" is not a vertex id (a whole number from 0)"),
            Self::NotANumber(s) => write!(f, "\"{s}\" is not a finite number"),
            Self::SourceOutOfRange { vertex, count } => write!(
                f,
                "source vertex {vertex} does not exist (the source has {count} vertices, numbered from 0)"
            ),
            Self::TargetOutOfRange { vertex, count } => write!(
                f,
                "target vertex {vertex} does not exist (the target has {count} vertices, numbered from 0)"
            ),
            Self::SourceUnused(v) => write!(f, "source vertex {v} is on no face"),
            Self::DuplicateSource { vertex, first } => {
                write!(
                    f,
                    "source vertex {vertex} already has a landmark on line {first}"
                )
            }
            Self::DuplicateTarget { vertex, first } => write!(
                f,
                "target vertex {vertex} is already the landmark of line {first}"
            ),
            Self::TooFew { found } => write!(
                f,
                "{found} landmark{} given; the initial similarity needs at least {MIN_LANDMARKS}, not all on one line",
                if *found == 1 { "" } else { "s" }
            ),
        }
    }
}

/// Every problem found in a landmarks file, each with its line (none for the file as a whole).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub struct LandmarkError {
    /// The file.
    pub path: PathBuf,
    /// `(line, problem)`, in line order.
    pub problems: Vec<(Option<usize>, LandmarkProblem)>,
}

impl fmt::Display for LandmarkError {
    /// One line per problem: `marks.txt: line 4: source vertex 9000 does not exist (…)`.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (i, (line, problem)) in self.problems.iter().enumerate() {
            if i > 0 {
                writeln!(f)?;
            }
            write!(f, "{}", self.path.display())?;
            if let Some(line) = line {
                write!(f, ": line {line}")?;
            }
            write!(f, ": {problem}")?;
        }
        Ok(())
    }
}

impl LandmarkFile {
    /// Reads and parses a landmarks file.
    pub fn read(path: impl AsRef<Path>) -> Result<Self, LandmarkError> {
        let path = path.as_ref();
        let bytes = std::fs::read(path).map_err(|e| LandmarkError {
            path: path.to_path_buf(),
            problems: vec![(None, LandmarkProblem::Unreadable(e.to_string()))],
        })?;
        Self::parse(&String::from_utf8_lossy(&bytes), path)
    }

    /// Parses the text of a landmarks file named `path`: the syntax of every line and the
    /// count (see the module documentation). Ids are checked by [`LandmarkFile::resolve`].
    pub fn parse(text: &str, path: impl AsRef<Path>) -> Result<Self, LandmarkError> {
        let mut entries = Vec::new();
        let mut problems = Vec::new();
        for (index, raw) in text.lines().enumerate() {
            let line = index + 1;
            let content = raw.split('#').next().unwrap_or_default();
            let fields: Vec<&str> = content.split_whitespace().collect();
            if fields.is_empty() {
                continue;
            }
            match parse_fields(&fields) {
                Ok((source, target)) => entries.push((line, source, target)),
                Err(p) => problems.push((Some(line), p)),
            }
        }
        let file = LandmarkFile {
            path: path.as_ref().to_path_buf(),
            entries: entries
                .into_iter()
                .map(|(line, source, target)| LandmarkEntry {
                    line,
                    source,
                    target,
                })
                .collect(),
        };
        if problems.is_empty() && file.entries.len() < MIN_LANDMARKS {
            problems.push((
                None,
                LandmarkProblem::TooFew {
                    found: file.entries.len(),
                },
            ));
        }
        if problems.is_empty() {
            Ok(file)
        } else {
            Err(LandmarkError {
                path: file.path,
                problems,
            })
        }
    }

    /// Checks every id against `source` and `target` and turns the entries into [`Landmark`]s
    /// (a target vertex becomes its position). Reports ids out of range, source vertices on
    /// no face, and source or target vertices named twice.
    pub fn resolve(
        &self,
        source: &TriMesh,
        target: &TriMesh,
    ) -> Result<Vec<Landmark>, LandmarkError> {
        let components = Components::new(source.vertex_count(), source.faces());
        let mut problems = Vec::new();
        let mut landmarks = Vec::with_capacity(self.entries.len());
        let mut seen_source = std::collections::HashMap::new();
        let mut seen_target = std::collections::HashMap::new();
        for e in &self.entries {
            let mut bad = |p| problems.push((Some(e.line), p));
            let Some(s) = index_below(e.source, source.vertex_count()) else {
                bad(LandmarkProblem::SourceOutOfRange {
                    vertex: e.source,
                    count: source.vertex_count(),
                });
                continue;
            };
            if components.is_isolated(s as usize) {
                bad(LandmarkProblem::SourceUnused(s));
                continue;
            }
            if let Some(&first) = seen_source.get(&s) {
                bad(LandmarkProblem::DuplicateSource { vertex: s, first });
                continue;
            }
            seen_source.insert(s, e.line);
            let point = match e.target {
                LandmarkTarget::Point(p) => p,
                LandmarkTarget::Vertex(t) => {
                    let Some(t) = index_below(t, target.vertex_count()) else {
                        bad(LandmarkProblem::TargetOutOfRange {
                            vertex: t,
                            count: target.vertex_count(),
                        });
                        continue;
                    };
                    let p = target.positions()[t as usize];
                    if let Some(&first) = seen_target.get(&t) {
                        bad(LandmarkProblem::DuplicateTarget { vertex: t, first });
                        continue;
                    }
                    seen_target.insert(t, e.line);
                    p
                }
            };
            landmarks.push(Landmark {
                source: s,
                target: point,
            });
        }
        if problems.is_empty() {
            Ok(landmarks)
        } else {
            Err(LandmarkError {
                path: self.path.clone(),
                problems,
            })
        }
    }

    /// The line of the landmark of source vertex `source`, if it has one.
    pub fn line_of(&self, source: u32) -> Option<usize> {
        self.entries
            .iter()
            .find(|e| e.source == u64::from(source))
            .map(|e| e.line)
    }
}

/// `id` as a `u32` when it is below `count`.
fn index_below(id: u64, count: usize) -> Option<u32> {
    u32::try_from(id).ok().filter(|&i| (i as usize) < count)
}

/// `source target` or `source x y z`.
fn parse_fields(fields: &[&str]) -> Result<(u64, LandmarkTarget), LandmarkProblem> {
    let id = |s: &str| {
        s.parse::<u64>()
            .map_err(|_| LandmarkProblem::NotAnId(s.to_string()))
    };
    let coordinate = |s: &str| match s.parse::<f64>() {
        Ok(x) if x.is_finite() => Ok(x),
        _ => Err(LandmarkProblem::NotANumber(s.to_string())),
    };
    match *fields {
        [s, t] => Ok((id(s)?, LandmarkTarget::Vertex(id(t)?))),
        [s, x, y, z] => {
            let source = id(s)?;
            let p = DVec3::new(coordinate(x)?, coordinate(y)?, coordinate(z)?);
            Ok((source, LandmarkTarget::Point(p)))
        }
        _ => Err(LandmarkProblem::FieldCount(fields.len())),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use psi_mesh::shapes;

    fn parse(text: &str) -> Result<LandmarkFile, LandmarkError> {
        LandmarkFile::parse(text, "marks.txt")
    }

    fn messages(e: &LandmarkError) -> Vec<String> {
        e.to_string().lines().map(str::to_string).collect()
    }

    #[test]
    fn reads_both_forms_comments_and_blank_lines() {
        let file = parse("# header\n\n0 5\n1 0.5 -1e-3 2 # a point\n  2\t7  \n").unwrap();
        assert_eq!(
            file.entries,
            vec![
                LandmarkEntry {
                    line: 3,
                    source: 0,
                    target: LandmarkTarget::Vertex(5)
                },
                LandmarkEntry {
                    line: 4,
                    source: 1,
                    target: LandmarkTarget::Point(DVec3::new(0.5, -1e-3, 2.0))
                },
                LandmarkEntry {
                    line: 5,
                    source: 2,
                    target: LandmarkTarget::Vertex(7)
                },
            ]
        );
        assert_eq!(file.line_of(1), Some(4));
        assert_eq!(file.line_of(9), None);
    }

    #[test]
    fn every_bad_line_is_reported_with_its_number() {
        let e = parse("0 1\n1 2 3\nx 4\n2 -1\n3 1 2 nan\n4 1 2 3 4\n5 inf 0 0\n").unwrap_err();
        assert_eq!(
            messages(&e),
            vec![
                "marks.txt: line 2: expected `source_vertex target_vertex` or `source_vertex x y z`, found 3 values",
                "marks.txt: line 3: \"x\" is not a vertex id (a whole number from 0)",
                "marks.txt: line 4: \"-1\" is not a vertex id (a whole number from 0)",
                "marks.txt: line 5: \"nan\" is not a finite number",
                "marks.txt: line 6: expected `source_vertex target_vertex` or `source_vertex x y z`, found 5 values",
                "marks.txt: line 7: \"inf\" is not a finite number",
            ]
        );
    }

    #[test]
    fn too_few_landmarks_says_how_many_are_needed() {
        let e = parse("# only two\n0 1\n1 2\n").unwrap_err();
        assert_eq!(
            messages(&e),
            vec![
                "marks.txt: 2 landmarks given; the initial similarity needs at least 3, not all on one line"
            ]
        );
        let e = parse("").unwrap_err();
        assert_eq!(
            e.problems,
            vec![(None, LandmarkProblem::TooFew { found: 0 })]
        );
    }

    #[test]
    fn resolve_checks_ranges_unused_vertices_and_duplicates() {
        let mut positions = shapes::icosphere(1).positions().to_vec();
        let faces = shapes::icosphere(1).faces().to_vec();
        positions.push(DVec3::splat(9.0)); // vertex 42: on no face
        let source = TriMesh::try_new(positions, faces).unwrap();
        let target = shapes::icosphere(0);
        let text = "0 1\n50 2\n42 3\n0 4\n5 1\n6 12\n7 0 0 0\n8 99999999999\n";
        let e = parse(text).unwrap().resolve(&source, &target).unwrap_err();
        assert_eq!(
            messages(&e),
            vec![
                "marks.txt: line 2: source vertex 50 does not exist (the source has 43 vertices, numbered from 0)",
                "marks.txt: line 3: source vertex 42 is on no face",
                "marks.txt: line 4: source vertex 0 already has a landmark on line 1",
                "marks.txt: line 5: target vertex 1 is already the landmark of line 1",
                "marks.txt: line 6: target vertex 12 does not exist (the target has 12 vertices, numbered from 0)",
                "marks.txt: line 8: target vertex 99999999999 does not exist (the target has 12 vertices, numbered from 0)",
            ]
        );
        let good = parse("0 1\n1 2\n2 0.5 0.5 0.5\n")
            .unwrap()
            .resolve(&source, &target)
            .unwrap();
        assert_eq!(good.len(), 3);
        assert_eq!(good[0].target, target.positions()[1]);
        assert_eq!(good[2].target, DVec3::splat(0.5));
    }

    #[test]
    fn an_unreadable_file_names_itself() {
        let e = LandmarkFile::read("/nonexistent/marks.txt").unwrap_err();
        assert!(
            e.to_string()
                .starts_with("/nonexistent/marks.txt: cannot read the landmarks:")
        );
    }
}
