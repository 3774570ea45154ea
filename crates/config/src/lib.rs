//! The psi configuration file.
//!
//! A run is described by a TOML file (the README's "config reference" lists every key). This
//! crate turns it into a [`Plan`]: the raw document and the resolved plan are different types,
//! as in ripgrep's low-level/high-level arguments. The plan has absolute paths (relative paths
//! in a config are relative to the config file), model names resolved to indices, defaults
//! filled in, and every cross-check done that needs no mesh: keys name defined models, key
//! times increase, blend weights sum to one unless normalisation or extrapolation is asked
//! for, regions select with exactly one rule, files exist.
//!
//! **Every error is collected** before anything runs, each with the file, the line and the
//! dotted key: `configs/cat.toml:7: sequence.frmes: unknown key (did you mean `frames`?)`. The
//! document is read from toml's spanned tree by hand ([`reader`](crate) internals) rather than
//! with serde, which stops at the first error and loses most positions.
//!
//! ```
//! let dir = tempfile::tempdir().unwrap();
//! std::fs::write(dir.path().join("a.ply"), "").unwrap();
//! std::fs::write(dir.path().join("b.ply"), "").unwrap();
//! let toml = "[models]\na = \"a.ply\"\nb = \"b.ply\"\n[sequence]\nframes = 5\n";
//! let plan = psi_config::parse(toml, &dir.path().join("run.toml")).unwrap();
//! assert_eq!(plan.sequence.frames, 5);
//! assert_eq!(plan.models[1].name, "b");
//! ```

#![deny(missing_docs)]

mod build;
mod paths;
mod plan;
mod reader;
mod rig;

use std::fmt;
use std::path::{Path, PathBuf};

pub use paths::normalized;
pub use plan::*;

/// One problem in a configuration file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ConfigError {
    /// The configuration file.
    pub file: PathBuf,
    /// 1-based line, when the problem has a place.
    pub line: Option<usize>,
    /// Dotted key (`sequence.frames`, `regions[1].falloff`); empty for syntax errors.
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if !self.key.is_empty() {
            write!(f, ": {}", self.key)?;
        }
        write!(f, ": {}", self.message)
    }
}

/// Every problem found in a configuration file, in the order they were found.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct ConfigErrors(pub Vec<ConfigError>);

impl fmt::Display for ConfigErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let n = self.0.len();
        writeln!(
            f,
            "{n} problem{} in the configuration:",
            if n == 1 { "" } else { "s" }
        )?;
        for (i, e) in self.0.iter().enumerate() {
            if i + 1 < n {
                writeln!(f, "  {e}")?;
            } else {
                write!(f, "  {e}")?;
            }
        }
        Ok(())
    }
}

/// A configuration file as read: its text and the plan made from exactly that text (what a
/// run's manifest hashes is what was parsed).
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    /// The file's text.
    pub text: String,
    /// The plan.
    pub plan: Plan,
}

/// Reads the configuration file at `path` once and validates it.
pub fn load(path: &Path) -> Result<Config, ConfigErrors> {
    let absolute = normalized(path);
    match std::fs::read_to_string(&absolute) {
        Ok(text) => {
            let plan = parse(&text, &absolute)?;
            Ok(Config { text, plan })
        }
        Err(e) => Err(ConfigErrors(vec![ConfigError {
            file: absolute,
            line: None,
            key: String::new(),
            message: format!("cannot read the configuration: {e}"),
        }])),
    }
}

/// Validates configuration text `src` as if read from `file` (relative paths are resolved
/// against `file`'s folder).
pub fn parse(src: &str, file: &Path) -> Result<Plan, ConfigErrors> {
    let file = normalized(file);
    let base = file.parent().map_or_else(PathBuf::new, Path::to_path_buf);
    let mut r = reader::Reader::new(&file, src);
    let doc = match toml::de::DeTable::parse(src) {
        Ok(doc) => doc,
        Err(e) => {
            let span = e.span().unwrap_or(0..0);
            r.error(span, "", format!("not valid TOML: {}", e.message()));
            return Err(r.finish().expect_err("an error was just recorded"));
        }
    };
    let plan = build::build(&mut r, &doc, &file, &base);
    r.finish()?;
    let mut plan = plan.expect("a plan is built whenever no error was recorded");
    plan.lines = reader::key_lines(&doc, src);
    Ok(plan)
}
