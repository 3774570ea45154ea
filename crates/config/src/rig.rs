//! `[sequence] mode = "rig"`: a base and targets mixed with per-frame weights from a take
//! (`curves`, `fps`, `[sequence.columns]`) or from `[[sequence.weights]]` keyframes.

use std::path::Path;

use psi_curves::{ColumnMap, CurveError, Take};

use crate::ConfigError;
use crate::build::{Models, weights};
use crate::plan::{Curves, Mode, RigWeights, WeightPolicy};
use crate::reader::{self, Reader, Section};

/// The `[sequence]` keys of rig mode only.
pub(crate) const KEYS: &[&str] = &["curves", "fps", "columns"];

/// The rig's weights, and the take's row count when they come from a take (`None` on error).
pub(crate) fn rig(
    r: &mut Reader<'_>,
    s: &mut Section<'_, '_>,
    models: &Models,
    base: &Path,
) -> (Option<Mode>, Option<usize>) {
    let fps = match s.float(r, "fps") {
        Some((fps, sp)) if !(fps.is_finite() && fps > 0.0) => {
            r.error(sp, &s.key_path("fps"), "`fps` must be a positive number");
            None
        }
        other => other.map(|(fps, _)| fps),
    };
    let columns = columns(r, s, models);
    let curves = s.string(r, "curves");
    let keyframed = s.get("weights").is_some();
    match curves {
        Some((raw, span)) => {
            if keyframed {
                let key = s.key_path("weights");
                r.error(
                    span.clone(),
                    &key,
                    "give the weights either as `curves` (a take) or as [[sequence.weights]] keyframes, not both",
                );
            }
            let path = base.join(&raw);
            let targets = models.names[1..].to_vec();
            match Take::open(&path, &targets, &columns) {
                Ok(take) => {
                    let rows = take.len();
                    let mode = Mode::Rig(RigWeights::Curves(Curves { take, fps }));
                    (Some(mode), Some(rows))
                }
                Err(e) => {
                    r.error_elsewhere(take_error(e, r.file(), r.line_of(&span)));
                    (None, None)
                }
            }
        }
        None => {
            if !columns.is_empty() {
                r.error(
                    s.span(),
                    &s.key_path("columns"),
                    "[sequence.columns] maps the columns of a take; set `curves`",
                );
            }
            let keyframes = weights(r, s, models, WeightPolicy::Extrapolate, true);
            (keyframes.map(|k| Mode::Rig(RigWeights::Keyframes(k))), None)
        }
    }
}

/// `[sequence.columns]`: column = "target", column = ["a", "b"], or column = [] (drives
/// nothing).
fn columns(r: &mut Reader<'_>, s: &mut Section<'_, '_>, models: &Models) -> Vec<ColumnMap> {
    let Some(mut table) = s.table(r, "columns") else {
        return Vec::new();
    };
    let mut out = Vec::new();
    for (key, value) in table.entries() {
        let column = key.get_ref().to_string();
        let path = table.key_path(&column);
        let names: Vec<(String, std::ops::Range<usize>)> = match value.get_ref() {
            toml::de::DeValue::String(_) => reader::string(r, value, &path)
                .map(|n| vec![(n, value.span())])
                .unwrap_or_default(),
            toml::de::DeValue::Array(items) => items
                .iter()
                .filter_map(|item| Some((reader::string(r, item, &path)?, item.span())))
                .collect(),
            other => {
                r.error(
                    value.span(),
                    &path,
                    format!(
                        "expected a target's name or a list of names, found {}",
                        reader::type_name(other)
                    ),
                );
                continue;
            }
        };
        let mut targets = Vec::new();
        for (name, span) in names {
            if let Some(i) = models.resolve(r, &name, span.clone(), &path) {
                if i == 0 {
                    r.error(
                        span,
                        &path,
                        format!("\"{name}\" is the rig's base, which no column drives"),
                    );
                } else {
                    targets.push(name);
                }
            }
        }
        let origin = format!("{}, line {}", r.file().display(), r.line_of(&key.span()));
        out.push(ColumnMap {
            column,
            targets,
            origin,
        });
    }
    table.finish(r, &[]);
    out
}

/// A take's error as a config error: in the take's file, at its line, with its row and column;
/// a problem with the whole file points at `curves` in the config.
fn take_error(e: CurveError, config: &Path, curves_line: usize) -> ConfigError {
    let mut place = Vec::new();
    if let Some(row) = e.row {
        place.push(format!("row {row}"));
    }
    if let Some(column) = &e.column {
        place.push(format!("column {column}"));
    }
    let message = if place.is_empty() {
        format!(
            "{} (the take of sequence.curves, {}:{curves_line})",
            e.message,
            config.display()
        )
    } else {
        format!("{}: {}", place.join(", "), e.message)
    };
    ConfigError {
        file: e.path,
        line: e.line.map(|l| l as usize),
        key: String::new(),
        message,
    }
}
