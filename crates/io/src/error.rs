//! The one error type of psi-io.

use std::fmt;
use std::path::{Path, PathBuf};

/// What went wrong, as a small closed set that tests and callers can match on.
///
/// The [`IoError`] message says the rest (which value, which property, which count).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[non_exhaustive]
pub enum ErrorKind {
    /// The file is none of PLY, OBJ or OFF, or its magic does not match its extension.
    UnknownFormat,
    /// A PLY header that never reaches `end_header`.
    MissingEndHeader,
    /// A header line that cannot be understood (unknown keyword, unknown type, duplicate
    /// element, missing face index list, …).
    BadHeader,
    /// A file or header feature that is valid but that psi does not read (binary OFF, 4OFF,
    /// `tristrips`, …).
    Unsupported,
    /// The data ends before the header's counts are satisfied.
    Truncated,
    /// A count in a header that the file is too small to hold (rejected before any allocation).
    CountTooLarge,
    /// A face refers to a vertex (or texture coordinate) that does not exist.
    IndexOutOfRange,
    /// A face with fewer than three corners.
    TooFewCorners,
    /// A face that uses one vertex twice (so one of its triangles spans no area at all).
    RepeatedCorner,
    /// A coordinate that is NaN or infinite.
    NonFinite,
    /// A vertex without an x, y or z.
    MissingCoordinate,
    /// A token that is not a number, or not one of the declared type.
    BadNumber,
    /// Anything else malformed in text data: extra tokens, a corner like `1/2/3/4`, data
    /// after the last element.
    Syntax,
    /// A mesh file without a single vertex.
    Empty,
    /// Arguments of a writer that do not fit together (attributes of another mesh, a pixel
    /// buffer of the wrong length, a face index out of range).
    Mismatch,
    /// An image could not be encoded or decoded.
    Image,
    /// The operating system refused (missing file, permission, disk full, …).
    Io,
}

/// Where in a file an error was found.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Location {
    /// A line of a text file (1-based).
    Line(u64),
    /// An element of a binary PLY file: its element name and its 0-based index.
    Element {
        /// Name of the PLY element (`vertex`, `face`, …).
        element: String,
        /// 0-based index of the element within its kind.
        index: u64,
    },
}

impl fmt::Display for Location {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Location::Line(line) => write!(f, "line {line}"),
            Location::Element { element, index } => write!(f, "{element} {index}"),
        }
    }
}

/// A file could not be read or written.
///
/// Displays as `path: location: what is wrong`, for example
/// `meshes/cat1.ply: line 14: vertex 3: "1.0e" is not a number`.
#[derive(Debug, thiserror::Error)]
pub struct IoError {
    path: PathBuf,
    location: Option<Location>,
    kind: ErrorKind,
    message: String,
    /// The system's reason, for an operating-system error.
    system: Option<std::io::ErrorKind>,
}

impl IoError {
    /// A new error about `path`.
    pub fn new(path: impl Into<PathBuf>, kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            path: path.into(),
            location: None,
            kind,
            message: message.into(),
            system: None,
        }
    }

    /// An operating-system error about `path`; `doing` says what was attempted
    /// ("cannot read", "cannot write"). The system's reason is part of the message (and not a
    /// separate link of the error chain, which would print it twice).
    pub fn from_io(path: impl Into<PathBuf>, doing: &str, source: std::io::Error) -> Self {
        Self {
            path: path.into(),
            location: None,
            kind: ErrorKind::Io,
            message: format!("{doing}: {source}"),
            system: Some(source.kind()),
        }
    }

    /// The same error, located.
    pub fn at(mut self, location: Location) -> Self {
        self.location = Some(location);
        self
    }

    /// What kind of problem this is.
    pub fn kind(&self) -> ErrorKind {
        self.kind
    }

    /// The file concerned.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Where in the file, when known.
    pub fn location(&self) -> Option<&Location> {
        self.location.as_ref()
    }

    /// True when the system ran out of memory (not the file's fault).
    pub fn is_out_of_memory(&self) -> bool {
        self.system == Some(std::io::ErrorKind::OutOfMemory)
    }

    /// The description without path and location.
    pub fn message(&self) -> &str {
        &self.message
    }
}

impl fmt::Display for IoError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: ", self.path.display())?;
        if let Some(location) = &self.location {
            write!(f, "{location}: ")?;
        }
        f.write_str(&self.message)
    }
}

/// An error without a path yet: parsers work on bytes and the entry point adds the name.
#[derive(Debug)]
pub(crate) struct ParseError {
    pub kind: ErrorKind,
    pub location: Option<Location>,
    pub message: String,
}

impl ParseError {
    pub fn new(kind: ErrorKind, message: impl Into<String>) -> Self {
        Self {
            kind,
            location: None,
            message: message.into(),
        }
    }

    pub fn line(kind: ErrorKind, line: u64, message: impl Into<String>) -> Self {
        Self {
            kind,
            location: Some(Location::Line(line)),
            message: message.into(),
        }
    }

    pub fn element(kind: ErrorKind, element: &str, index: u64, message: impl Into<String>) -> Self {
        Self {
            kind,
            location: Some(Location::Element {
                element: element.to_owned(),
                index,
            }),
            message: message.into(),
        }
    }

    pub fn with_path(self, path: &Path) -> IoError {
        IoError {
            path: path.to_owned(),
            location: self.location,
            kind: self.kind,
            message: self.message,
            system: None,
        }
    }
}

pub(crate) type ParseResult<T> = Result<T, ParseError>;
