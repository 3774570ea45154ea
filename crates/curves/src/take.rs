//! A take: a CSV file of weight curves, one frame per row, checked whole and then read row by
//! row in constant memory.

use std::fs::File;
use std::io::{BufReader, Read};
use std::path::{Path, PathBuf};

use crate::CurveError;
use crate::mapping::{ColumnMap, Mapping, Role};
use crate::time::{self, RateEstimate};

/// A checked take: its mapping and what the whole file holds. [`Take::rows`] reads the weights.
///
/// Two takes are equal when they have the same file, mapping, row count and rate, whatever
/// the rows hold ([`Take::blake3`] differs then): a watch session tells rows that changed by
/// their own hashes.
#[derive(Debug, Clone)]
pub struct Take {
    path: PathBuf,
    mapping: Mapping,
    rows: usize,
    rate: Option<f64>,
    blake3: String,
}

impl PartialEq for Take {
    fn eq(&self, other: &Self) -> bool {
        (&self.path, &self.mapping, self.rows, self.rate)
            == (&other.path, &other.mapping, other.rows, other.rate)
    }
}

impl Take {
    /// Reads the whole take once: the header is mapped to `targets` (with `[sequence.columns]`'s
    /// `explicit` entries), and every row must have as many cells as the header, a readable
    /// time (when there is a time column) and a finite number in every column that drives a
    /// target. The first bad cell is the error, with its line, row and column. Memory does not
    /// depend on the number of rows.
    pub fn open(
        path: &Path,
        targets: &[String],
        explicit: &[ColumnMap],
    ) -> Result<Self, CurveError> {
        let file = File::open(path)
            .map_err(|e| CurveError::file(path, format!("cannot open the take: {e}")))?;
        let mut reader = csv_reader(Hashing {
            file,
            hasher: blake3::Hasher::new(),
        });
        let header: Vec<String> = reader
            .headers()
            .map_err(|e| csv_error(path, e))?
            .iter()
            .map(str::to_string)
            .collect();
        if header.iter().all(String::is_empty) {
            return Err(CurveError::file(
                path,
                "the file is empty: a take starts with a header line naming its columns",
            ));
        }
        let mapping = Mapping::new(path, &header, targets, explicit)?;
        let mut record = csv::StringRecord::new();
        let mut rows = 0;
        let mut rate = RateEstimate::default();
        let mut weights = vec![0.0; targets.len()];
        while read_record(path, &mut reader, &mut record)? {
            rows += 1;
            if let Some(stamp) = parse_row(path, &mapping, &record, rows, &mut weights)? {
                rate.add(stamp);
            }
        }
        if rows == 0 {
            return Err(CurveError::file(
                path,
                "the take has a header but no rows (one row is one frame)",
            ));
        }
        // The whole file went through the reader (to the end, past any comment lines).
        let mut rest = reader.into_inner();
        std::io::copy(&mut rest, &mut std::io::sink())
            .map_err(|e| CurveError::file(path, format!("cannot read the take: {e}")))?;
        Ok(Self {
            path: path.to_path_buf(),
            mapping,
            rows,
            rate: rate.rate(),
            blake3: rest.into_inner().hasher.finalize().to_hex().to_string(),
        })
    }

    /// The BLAKE3 hash of the file's bytes as [`Take::open`] read them, in hex.
    pub fn blake3(&self) -> &str {
        &self.blake3
    }

    /// The file.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Which column drives which target.
    pub fn mapping(&self) -> &Mapping {
        &self.mapping
    }

    /// Number of rows, which is the number of frames.
    pub fn len(&self) -> usize {
        self.rows
    }

    /// Never true: a take has at least one row.
    pub fn is_empty(&self) -> bool {
        self.rows == 0
    }

    /// Rows per second as the time column tells (from seconds, or from how many rows share each
    /// whole second of a timecode); `None` without a time column, for frame numbers, or when
    /// the take is too short to tell.
    pub fn rate(&self) -> Option<f64> {
        self.rate
    }

    /// Reads the rows from the first, one at a time.
    pub fn rows(&self) -> Result<Rows<'_>, CurveError> {
        let file = File::open(&self.path)
            .map_err(|e| CurveError::file(&self.path, format!("cannot open the take: {e}")))?;
        let mut reader = csv_reader(file);
        reader.headers().map_err(|e| csv_error(&self.path, e))?;
        Ok(Rows {
            take: self,
            reader,
            record: csv::StringRecord::new(),
            row: 0,
        })
    }
}

/// The rows of a take, read in order into a caller's buffer.
pub struct Rows<'a> {
    take: &'a Take,
    reader: csv::Reader<BufReader<File>>,
    record: csv::StringRecord,
    /// Rows read so far.
    row: usize,
}

impl Rows<'_> {
    /// Reads the next row's weights into `weights` (one per target: the driving column's value,
    /// 0 for a target no column drives) and returns its frame index, or `None` after the last
    /// row. The file was checked by [`Take::open`]; a file that changed since is reported with
    /// the same errors.
    pub fn next_into(&mut self, weights: &mut [f64]) -> Result<Option<usize>, CurveError> {
        let path = &self.take.path;
        if !read_record(path, &mut self.reader, &mut self.record)? {
            if self.row != self.take.rows {
                return Err(CurveError::file(
                    path,
                    format!(
                        "the take changed while it was read: {} rows, {} before",
                        self.row, self.take.rows
                    ),
                ));
            }
            return Ok(None);
        }
        self.row += 1;
        parse_row(path, &self.take.mapping, &self.record, self.row, weights)?;
        Ok(Some(self.row - 1))
    }

    /// The frame the next row read is.
    pub fn position(&self) -> usize {
        self.row
    }

    /// Skips rows until the next one read is frame `frame`.
    pub fn skip_to(&mut self, frame: usize) -> Result<(), CurveError> {
        let path = &self.take.path;
        while self.row < frame {
            if !read_record(path, &mut self.reader, &mut self.record)? {
                return Err(CurveError::file(
                    path,
                    format!("the take has no frame {frame} (it has {} rows)", self.row),
                ));
            }
            self.row += 1;
        }
        Ok(())
    }
}

fn csv_reader<R: Read>(source: R) -> csv::Reader<BufReader<R>> {
    csv::ReaderBuilder::new()
        .flexible(true)
        .trim(csv::Trim::All)
        .comment(Some(b'#'))
        .from_reader(BufReader::new(source))
}

/// A file that hashes what is read of it.
struct Hashing {
    file: File,
    hasher: blake3::Hasher,
}

impl Read for Hashing {
    fn read(&mut self, buf: &mut [u8]) -> std::io::Result<usize> {
        let n = self.file.read(buf)?;
        self.hasher.update(&buf[..n]);
        Ok(n)
    }
}

/// Reads the next record; `false` at the end of the file.
fn read_record<R: Read>(
    path: &Path,
    reader: &mut csv::Reader<BufReader<R>>,
    record: &mut csv::StringRecord,
) -> Result<bool, CurveError> {
    reader.read_record(record).map_err(|e| csv_error(path, e))
}

fn csv_error(path: &Path, e: csv::Error) -> CurveError {
    let line = e.position().map(csv::Position::line);
    let message = match e.kind() {
        csv::ErrorKind::Io(io) => format!("cannot read the take: {io}"),
        csv::ErrorKind::Utf8 { err, .. } => format!("not UTF-8 text ({err})"),
        _ => e.to_string(),
    };
    CurveError {
        line,
        ..CurveError::file(path, message)
    }
}

/// Checks one data row (`row`, 1-based) and writes its weights; returns its time stamp when the
/// take has a time column.
fn parse_row(
    path: &Path,
    mapping: &Mapping,
    record: &csv::StringRecord,
    row: usize,
    weights: &mut [f64],
) -> Result<Option<time::Stamp>, CurveError> {
    let columns = mapping.columns();
    let at = |column: Option<&str>, message: String| CurveError {
        line: record.position().map(csv::Position::line),
        row: Some(row),
        column: column.map(str::to_string),
        ..CurveError::file(path, message)
    };
    if record.len() != columns.len() {
        return Err(at(
            None,
            format!("{} cells, the header has {}", record.len(), columns.len()),
        ));
    }
    weights.fill(0.0);
    let mut stamp = None;
    for (column, cell) in columns.iter().zip(record.iter()) {
        match &column.role {
            Role::Time(kind) => {
                stamp = Some(time::parse(*kind, cell).map_err(|m| at(Some(&column.name), m))?);
            }
            Role::Drives { targets, .. } if !targets.is_empty() => {
                let value = weight(cell).map_err(|m| at(Some(&column.name), m))?;
                for &t in targets {
                    weights[t] = value;
                }
            }
            _ => {}
        }
    }
    Ok(stamp)
}

/// A weight cell: any finite decimal number.
fn weight(cell: &str) -> Result<f64, String> {
    match cell.parse::<f64>() {
        Ok(w) if w.is_finite() => Ok(w),
        Ok(_) => Err(format!("{cell} is not a finite weight")),
        Err(_) if cell.is_empty() => Err("the cell is empty".to_string()),
        Err(_) => Err(format!("\"{cell}\" is not a number")),
    }
}
