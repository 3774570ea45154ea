//! Which column of a take drives which target of the rig.
//!
//! Every header cell gets one [`Role`]. A column named in `[sequence.columns]` drives what it is
//! mapped to; otherwise a `Timecode`, `time` or `frame` column is the time column; otherwise
//! the automatic rules of [`crate::names`] are tried in order (same name, other case, the ARKit
//! convention, a left/right pair); otherwise Live Link Face's `BlendShapeCount` and its head
//! and eye rotations are read and ignored (psi has no head or eye joints to turn); anything
//! else drives nothing and is named in a warning. A target driven by two columns, or a column
//! that matches two targets by case or convention, is an error: `[sequence.columns]` settles
//! it.

use std::path::Path;

use crate::CurveError;
use crate::names::{Rule, automatic};
use crate::time::TimeKind;

/// Live Link Face columns that are read and ignored: the blend shape count and the head and eye
/// rotations (radians).
pub const IGNORED: &[&str] = &[
    "BlendShapeCount",
    "HeadYaw",
    "HeadPitch",
    "HeadRoll",
    "LeftEyeYaw",
    "LeftEyePitch",
    "LeftEyeRoll",
    "RightEyeYaw",
    "RightEyePitch",
    "RightEyeRoll",
];

/// What one column of a take is.
#[derive(Debug, Clone, PartialEq)]
pub enum Role {
    /// The time column.
    Time(TimeKind),
    /// Read and ignored ([`IGNORED`]).
    Ignored,
    /// Drives these targets (indices into the target names the mapping was made with).
    Drives {
        /// The targets, in target order.
        targets: Vec<usize>,
        /// The rule that matched.
        rule: Rule,
    },
    /// Drives nothing.
    Unmatched,
}

/// One header cell and its role.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// The header cell.
    pub name: String,
    /// What the column is.
    pub role: Role,
}

/// An entry of `[sequence.columns]`: a column and the targets it drives (none: the column is
/// ignored).
#[derive(Debug, Clone, PartialEq)]
pub struct ColumnMap {
    /// The column's header.
    pub column: String,
    /// The targets it drives.
    pub targets: Vec<String>,
    /// Where the entry was written (`face-rig.toml, line 12`), for messages.
    pub origin: String,
}

/// The roles of a take's columns.
#[derive(Debug, Clone, PartialEq)]
pub struct Mapping {
    columns: Vec<Column>,
    targets: Vec<String>,
    /// Per target, the column that drives it.
    driver: Vec<Option<usize>>,
}

impl Mapping {
    /// Gives every column of `header` its role against the rig's `targets` (every model but the
    /// base), with the entries of `[sequence.columns]`. `path` names the take in errors.
    pub fn new(
        path: &Path,
        header: &[String],
        targets: &[String],
        explicit: &[ColumnMap],
    ) -> Result<Self, CurveError> {
        let error = |column: Option<&str>, message: String| CurveError {
            column: column.map(str::to_string),
            line: Some(1),
            ..CurveError::file(path, message)
        };
        for (i, name) in header.iter().enumerate() {
            if name.is_empty() {
                return Err(error(None, format!("header cell {} is empty", i + 1)));
            }
            if let Some(j) = header[..i].iter().position(|n| n == name) {
                return Err(error(
                    Some(name),
                    format!("columns {} and {} have the same name", j + 1, i + 1),
                ));
            }
        }
        for entry in explicit {
            if !header.contains(&entry.column) {
                return Err(CurveError::file(
                    path,
                    format!(
                        "[sequence.columns] ({}) names column \"{}\", which the take does not have{}",
                        entry.origin,
                        entry.column,
                        suggestion(&entry.column, header)
                    ),
                ));
            }
            if let Some(t) = entry.targets.iter().find(|t| !targets.contains(t)) {
                return Err(CurveError::file(
                    path,
                    format!(
                        "[sequence.columns] ({}) maps column \"{}\" to \"{t}\", which is not a target of the rig{}",
                        entry.origin,
                        entry.column,
                        suggestion(t, targets)
                    ),
                ));
            }
        }
        let mut columns = Vec::with_capacity(header.len());
        let mut time = None;
        for name in header {
            let role = if let Some(entry) = explicit.iter().find(|e| &e.column == name) {
                let mut ids: Vec<usize> = entry
                    .targets
                    .iter()
                    .filter_map(|t| targets.iter().position(|n| n == t))
                    .collect();
                ids.sort_unstable();
                ids.dedup();
                Role::Drives {
                    targets: ids,
                    rule: Rule::Config,
                }
            } else if let Some(kind) = TimeKind::of_header(name) {
                if let Some(first) = time.replace(name) {
                    return Err(error(
                        Some(name),
                        format!("a second time column (the first is {first})"),
                    ));
                }
                Role::Time(kind)
            } else if let Some((ids, rule)) = automatic(name, targets) {
                if rule != Rule::Pair && ids.len() > 1 {
                    let names: Vec<&str> = ids.iter().map(|&i| targets[i].as_str()).collect();
                    return Err(error(
                        Some(name),
                        format!(
                            "matches the targets {} alike; map it in [sequence.columns]",
                            names.join(" and ")
                        ),
                    ));
                }
                Role::Drives { targets: ids, rule }
            } else if IGNORED.contains(&name.as_str()) {
                Role::Ignored
            } else {
                Role::Unmatched
            };
            columns.push(Column {
                name: name.clone(),
                role,
            });
        }
        let mut driver: Vec<Option<usize>> = vec![None; targets.len()];
        for (c, column) in columns.iter().enumerate() {
            let Role::Drives { targets: ids, .. } = &column.role else {
                continue;
            };
            for &t in ids {
                if let Some(other) = driver[t].replace(c) {
                    return Err(error(
                        Some(&column.name),
                        format!(
                            "target {} is driven by both {} and {}; say which in [sequence.columns] (a column mapped to [] drives nothing)",
                            targets[t], columns[other].name, column.name
                        ),
                    ));
                }
            }
        }
        Ok(Self {
            columns,
            targets: targets.to_vec(),
            driver,
        })
    }

    /// The columns, in file order.
    pub fn columns(&self) -> &[Column] {
        &self.columns
    }

    /// The time column's index and kind, if the take has one.
    pub fn time(&self) -> Option<(usize, TimeKind)> {
        self.columns
            .iter()
            .enumerate()
            .find_map(|(i, c)| match c.role {
                Role::Time(kind) => Some((i, kind)),
                _ => None,
            })
    }

    /// The column driving target `t`, if any.
    pub fn driver(&self, t: usize) -> Option<usize> {
        self.driver[t]
    }

    /// The target names the mapping was made with.
    pub fn targets(&self) -> &[String] {
        &self.targets
    }

    /// Columns that drive nothing, and targets no column drives: one warning each kind, naming
    /// every one.
    pub fn warnings(&self) -> Vec<String> {
        let unmatched: Vec<&str> = self
            .columns
            .iter()
            .filter(|c| c.role == Role::Unmatched)
            .map(|c| c.name.as_str())
            .collect();
        let undriven: Vec<&str> = (0..self.targets.len())
            .filter(|&t| self.driver[t].is_none())
            .map(|t| self.targets[t].as_str())
            .collect();
        let mut out = Vec::new();
        if !unmatched.is_empty() {
            out.push(format!(
                "{} columns of the take drive no target: {}",
                unmatched.len(),
                unmatched.join(", ")
            ));
        }
        if !undriven.is_empty() {
            out.push(format!(
                "{} targets are driven by no column (weight 0 unless keyframed): {}",
                undriven.len(),
                undriven.join(", ")
            ));
        }
        out
    }

    /// One line per column: `EyeBlinkLeft → eyeBlink_L (ARKit name)`, for `psi check`.
    pub fn describe(&self) -> Vec<String> {
        self.columns
            .iter()
            .map(|c| match &c.role {
                Role::Time(kind) => format!("{} → time ({kind:?})", c.name),
                Role::Ignored => format!("{} → read and ignored", c.name),
                Role::Unmatched => format!("{} → nothing", c.name),
                Role::Drives { targets, rule } if targets.is_empty() => {
                    format!("{} → nothing ({})", c.name, rule.describe())
                }
                Role::Drives { targets, rule } => {
                    let names: Vec<&str> =
                        targets.iter().map(|&t| self.targets[t].as_str()).collect();
                    format!("{} → {} ({})", c.name, names.join(" + "), rule.describe())
                }
            })
            .collect()
    }
}

/// ` (did you mean "x"?)` for the closest of `known`, or nothing when none is close.
fn suggestion(name: &str, known: &[String]) -> String {
    known
        .iter()
        .map(|k| {
            (
                strsim::jaro_winkler(&name.to_lowercase(), &k.to_lowercase()),
                k,
            )
        })
        .filter(|(score, _)| *score > 0.85)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, k)| format!(" (did you mean \"{k}\"?)"))
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn strings(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    fn map(header: &[&str], targets: &[&str], explicit: &[ColumnMap]) -> Result<Mapping, String> {
        Mapping::new(
            Path::new("take.csv"),
            &strings(header),
            &strings(targets),
            explicit,
        )
        .map_err(|e| e.to_string())
    }

    #[test]
    fn live_link_columns_find_ict_targets() {
        let m = map(
            &[
                "Timecode",
                "BlendShapeCount",
                "EyeBlinkLeft",
                "BrowInnerUp",
                "JawOpen",
                "TongueOut",
                "HeadYaw",
            ],
            &[
                "eyeBlink_L",
                "browInnerUp_L",
                "browInnerUp_R",
                "jawOpen",
                "cheekRaiser_L",
            ],
            &[],
        )
        .unwrap();
        assert_eq!(m.time(), Some((0, TimeKind::Timecode)));
        assert_eq!(m.columns()[1].role, Role::Ignored);
        assert_eq!(m.driver(0), Some(2));
        assert_eq!((m.driver(1), m.driver(2)), (Some(3), Some(3)));
        assert_eq!(m.driver(3), Some(4));
        assert_eq!(m.driver(4), None);
        assert_eq!(m.columns()[5].role, Role::Unmatched);
        assert_eq!(m.columns()[6].role, Role::Ignored);
        assert_eq!(
            m.warnings(),
            vec![
                "1 columns of the take drive no target: TongueOut".to_string(),
                "1 targets are driven by no column (weight 0 unless keyframed): cheekRaiser_L"
                    .to_string()
            ]
        );
        assert_eq!(
            m.describe()[3],
            "BrowInnerUp → browInnerUp_L + browInnerUp_R (left and right)"
        );
    }

    #[test]
    fn the_config_maps_what_the_rules_miss() {
        let entry = |column: &str, targets: &[&str]| ColumnMap {
            column: column.into(),
            targets: strings(targets),
            origin: "rig.toml, line 9".into(),
        };
        let m = map(
            &["frame", "TongueOut", "JawOpen"],
            &["tongueOut_custom", "jawOpen"],
            &[
                entry("TongueOut", &["tongueOut_custom"]),
                entry("JawOpen", &[]),
            ],
        )
        .unwrap();
        assert_eq!(m.driver(0), Some(1));
        assert_eq!(m.driver(1), None);
        let e = map(&["Tongue"], &["tongue"], &[entry("Tonge", &["tongue"])]).unwrap_err();
        assert!(
            e.contains("names column \"Tonge\"") && e.contains("did you mean \"Tongue\""),
            "{e}"
        );
        let e = map(&["Tongue"], &["tongue"], &[entry("Tongue", &["tonge"])]).unwrap_err();
        assert!(
            e.contains("to \"tonge\", which is not a target") && e.contains("\"tongue\""),
            "{e}"
        );
    }

    #[test]
    fn conflicts_are_errors() {
        let e = map(&["jawOpen", "JawOpen"], &["jawOpen"], &[]).unwrap_err();
        assert!(e.contains("driven by both jawOpen and JawOpen"), "{e}");
        let e = map(&["JAWOPEN"], &["jawOpen", "JawOpen"], &[]).unwrap_err();
        assert!(
            e.contains("matches the targets jawOpen and JawOpen alike"),
            "{e}"
        );
        let e = map(&["time", "frame"], &[], &[]).unwrap_err();
        assert!(e.contains("a second time column"), "{e}");
        let e = map(&["a", "a"], &[], &[]).unwrap_err();
        assert_eq!(
            e,
            "take.csv, line 1, column a: columns 1 and 2 have the same name"
        );
    }
}
