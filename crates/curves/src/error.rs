//! What can be wrong with a take, located in the file.

use std::fmt;
use std::path::PathBuf;

/// A problem with a take: its file, and where in it (line, row, column) when it is one cell or
/// one row.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct CurveError {
    /// The CSV file.
    pub path: PathBuf,
    /// 1-based line of the file.
    pub line: Option<u64>,
    /// 1-based data row (the header is not a row): the frame is `row − 1`.
    pub row: Option<usize>,
    /// The column's header.
    pub column: Option<String>,
    /// What is wrong.
    pub message: String,
}

impl CurveError {
    /// A problem with the whole file.
    pub(crate) fn file(path: impl Into<PathBuf>, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            line: None,
            row: None,
            column: None,
            message: message.into(),
        }
    }
}

impl fmt::Display for CurveError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.path.display())?;
        if let Some(line) = self.line {
            write!(f, ", line {line}")?;
        }
        if let Some(row) = self.row {
            write!(f, " (row {row})")?;
        }
        if let Some(column) = &self.column {
            write!(f, ", column {column}")?;
        }
        write!(f, ": {}", self.message)
    }
}

impl std::error::Error for CurveError {}
