//! Captured weight curves for psi rigs.
//!
//! Face capture (Apple ARKit apps, Epic's Live Link Face) writes a take as CSV: a header naming
//! the columns (`Timecode,BlendShapeCount,EyeBlinkLeft,…,TongueOut,HeadYaw,…`), then one row
//! per captured frame. Plain takes have a `frame` or `time` column and one column per target.
//! This crate turns such a file into per-frame weights for the targets of a rig:
//!
//! - [`Mapping`] gives every column a role: the time column, a column that drives one or more
//!   targets (matched by name, by the ARKit ↔ camelCase convention of [`Rule`], as a left/right
//!   pair, or by `[sequence.columns]`), a Live Link Face column read and ignored ([`IGNORED`]),
//!   or a column that drives nothing (warned about, like targets no column drives).
//! - [`Take::open`] checks the whole file once (every row as long as the header, every driving
//!   cell a finite number, every time readable), so that a bad cell stops a run before anything
//!   is written; errors name the file, line, row and column ([`CurveError`]).
//! - [`Take::rows`] then reads the weights row by row into a caller's buffer.
//!
//! Memory does not depend on the length of the take: nothing is kept per row.

#![deny(missing_docs)]

mod error;
mod mapping;
mod names;
mod take;
mod time;

pub use error::CurveError;
pub use mapping::{Column, ColumnMap, IGNORED, Mapping, Role};
pub use names::Rule;
pub use take::{Rows, Take};
pub use time::TimeKind;
