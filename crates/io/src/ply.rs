//! PLY: a focused reader (ascii, binary little- and big-endian) and writer.

use crate::attributes::{Attributes, Column, Property, ScalarType};
use crate::encode::Part;
use crate::error::{ErrorKind, ParseError, ParseResult};
use crate::text::{self, Lines, Tokens};
use crate::{Format, Parsed, Triangulator};
use psi_mesh::DVec3;
use std::fmt::Write as _;
use std::io::{self, Write};

/// How a PLY file stores its data.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Encoding {
    Ascii,
    Little,
    Big,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PropType {
    Scalar(ScalarType),
    List { count: ScalarType, item: ScalarType },
}

#[derive(Debug)]
struct PropDef {
    name: String,
    ty: PropType,
}

#[derive(Debug)]
struct ElementDef {
    name: String,
    count: u64,
    props: Vec<PropDef>,
    line: u64,
}

#[derive(Debug)]
struct Header {
    encoding: Encoding,
    elements: Vec<ElementDef>,
    comments: Vec<String>,
    /// Byte offset of the first data byte.
    data_start: usize,
    /// Number of the last header line (`end_header`).
    end_line: u64,
}

fn header_err(kind: ErrorKind, line: u64, msg: impl Into<String>) -> ParseError {
    ParseError::line(kind, line, msg)
}

fn looks_like_data(line: &str) -> bool {
    line.trim_start()
        .starts_with(|c: char| c.is_ascii_digit() || c == '-' || c == '+' || c == '.')
}

fn parse_header(data: &[u8]) -> ParseResult<Header> {
    let mut pos = 0usize;
    let mut line_no = 0u64;
    let mut encoding = None;
    let mut elements: Vec<ElementDef> = Vec::new();
    let mut comments = Vec::new();
    loop {
        let Some(rest) = data.get(pos..).filter(|r| !r.is_empty()) else {
            return Err(ParseError::line(
                ErrorKind::MissingEndHeader,
                line_no,
                format!("the header has no end_header line (file ends after line {line_no})"),
            ));
        };
        let (raw, advance) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (rest.get(..i).unwrap_or_default(), i + 1),
            None => (rest, rest.len()),
        };
        pos += advance;
        line_no += 1;
        let raw = raw.strip_suffix(b"\r").unwrap_or(raw);
        let Ok(line) = std::str::from_utf8(raw) else {
            let kind = if elements.is_empty() {
                ErrorKind::BadHeader
            } else {
                ErrorKind::MissingEndHeader
            };
            return Err(header_err(
                kind,
                line_no,
                "binary bytes in the header: is end_header missing?",
            ));
        };
        if line_no == 1 {
            if line.trim() != "ply" {
                return Err(ParseError::new(
                    ErrorKind::UnknownFormat,
                    "not a PLY file: the first line is not 'ply'",
                ));
            }
            continue;
        }
        let mut words = line.split_ascii_whitespace();
        let keyword = words.next().unwrap_or("");
        match keyword {
            "" => {}
            "comment" | "obj_info" => {
                let text = line.trim_start();
                let text = text.get(keyword.len()..).unwrap_or("").trim();
                comments.push(if keyword == "obj_info" {
                    format!("obj_info {text}")
                } else {
                    text.to_owned()
                });
            }
            "format" => {
                let fmt = words.next().unwrap_or("");
                let version = words.next().unwrap_or("");
                encoding = Some(match fmt {
                    "ascii" => Encoding::Ascii,
                    "binary_little_endian" => Encoding::Little,
                    "binary_big_endian" => Encoding::Big,
                    _ => {
                        return Err(header_err(
                            ErrorKind::BadHeader,
                            line_no,
                            format!(
                                "unknown PLY format '{fmt}' (ascii, binary_little_endian or binary_big_endian)"
                            ),
                        ));
                    }
                });
                if !version.starts_with('1') {
                    return Err(header_err(
                        ErrorKind::Unsupported,
                        line_no,
                        format!("PLY version '{version}' (psi reads 1.0)"),
                    ));
                }
            }
            "element" => {
                let (Some(name), Some(count)) = (words.next(), words.next()) else {
                    return Err(header_err(
                        ErrorKind::BadHeader,
                        line_no,
                        "an element line needs a name and a count",
                    ));
                };
                let count: u64 = match count.parse() {
                    Ok(c) => c,
                    Err(_) if !count.is_empty() && count.bytes().all(|b| b.is_ascii_digit()) => {
                        return Err(header_err(
                            ErrorKind::CountTooLarge,
                            line_no,
                            format!("element '{name}' count {count} is too large"),
                        ));
                    }
                    Err(_) => {
                        return Err(header_err(
                            ErrorKind::BadHeader,
                            line_no,
                            format!("element '{name}' count \"{count}\" is not a number"),
                        ));
                    }
                };
                if elements.iter().any(|e| e.name == name) {
                    return Err(header_err(
                        ErrorKind::BadHeader,
                        line_no,
                        format!("element '{name}' is declared twice"),
                    ));
                }
                elements.push(ElementDef {
                    name: name.to_owned(),
                    count,
                    props: Vec::new(),
                    line: line_no,
                });
            }
            "property" => {
                let Some(element) = elements.last_mut() else {
                    return Err(header_err(
                        ErrorKind::BadHeader,
                        line_no,
                        "a property before any element",
                    ));
                };
                let ty_word = words.next().unwrap_or("");
                let scalar = |w: &str| {
                    ScalarType::from_ply_name(w).ok_or_else(|| {
                        header_err(
                            ErrorKind::BadHeader,
                            line_no,
                            format!("unknown property type '{w}'"),
                        )
                    })
                };
                let ty = if ty_word == "list" {
                    let count = scalar(words.next().unwrap_or(""))?;
                    let item = scalar(words.next().unwrap_or(""))?;
                    if !count.is_integer() {
                        return Err(header_err(
                            ErrorKind::BadHeader,
                            line_no,
                            format!(
                                "a list count of type {} (must be an integer type)",
                                count.ply_name()
                            ),
                        ));
                    }
                    PropType::List { count, item }
                } else {
                    PropType::Scalar(scalar(ty_word)?)
                };
                let Some(name) = words.next() else {
                    return Err(header_err(
                        ErrorKind::BadHeader,
                        line_no,
                        "a property without a name",
                    ));
                };
                if element.props.iter().any(|p| p.name == name) {
                    return Err(header_err(
                        ErrorKind::BadHeader,
                        line_no,
                        format!(
                            "property '{name}' of element '{}' is declared twice",
                            element.name
                        ),
                    ));
                }
                element.props.push(PropDef {
                    name: name.to_owned(),
                    ty,
                });
            }
            "end_header" => {
                let Some(encoding) = encoding else {
                    return Err(header_err(
                        ErrorKind::BadHeader,
                        line_no,
                        "the header has no format line",
                    ));
                };
                return Ok(Header {
                    encoding,
                    elements,
                    comments,
                    data_start: pos,
                    end_line: line_no,
                });
            }
            other => {
                let kind = if looks_like_data(line) {
                    ErrorKind::MissingEndHeader
                } else {
                    ErrorKind::BadHeader
                };
                let what = if kind == ErrorKind::MissingEndHeader {
                    "looks like data: is end_header missing?".to_owned()
                } else {
                    format!("unknown header keyword {}", text::show(other.as_bytes()))
                };
                return Err(header_err(kind, line_no, what));
            }
        }
    }
}

/// What to do with one property of an element.
#[derive(Debug, Clone, Copy)]
enum Action {
    Coord(usize),
    Normal,
    Column(usize),
    Indices,
    Skip,
}

struct ElementPlan {
    actions: Vec<(Action, PropType)>,
}

/// Minimal size of one element in the file, in bytes. Binary: the scalars and list counts.
/// Ascii: one value and a separator if `strict` is false (a lower bound even for a broken
/// line), a value and a separator per property if it is (the size of a valid line).
fn min_size(def: &ElementDef, encoding: Encoding, strict: bool) -> u64 {
    if encoding == Encoding::Ascii {
        let values = if strict {
            def.props.len()
        } else {
            def.props.len().min(1)
        };
        return 2 * values as u64;
    }
    def.props
        .iter()
        .map(|p| match p.ty {
            PropType::Scalar(t) => t.size() as u64,
            PropType::List { count, .. } => count.size() as u64,
        })
        .sum()
}

pub(crate) fn parse(data: &[u8]) -> ParseResult<Parsed> {
    let header = parse_header(data)?;
    let body = data.get(header.data_start..).unwrap_or_default();

    // Reject counts that the file cannot hold before allocating anything. Ascii: even a
    // broken line needs two bytes. Binary: a count that needs more than twice the bytes
    // there are is a wrong header; a smaller shortfall is a cut-off file, reported as
    // `Truncated` at the element where the data ends. Either way, preallocation below never
    // exceeds what the file can hold.
    let available = body.len() as u64 + u64::from(header.encoding == Encoding::Ascii);
    let tolerance = if header.encoding == Encoding::Ascii {
        1
    } else {
        2
    };
    let mut needed = 0u64;
    for e in &header.elements {
        let need = e
            .count
            .checked_mul(min_size(e, header.encoding, false))
            .and_then(|n| n.checked_add(needed));
        match need {
            Some(n) if n <= available.saturating_mul(tolerance) => needed = n,
            _ => {
                return Err(header_err(
                    ErrorKind::CountTooLarge,
                    e.line,
                    format!(
                        "element '{}' claims {} items, but the {} bytes of data can hold at most {}",
                        e.name,
                        e.count,
                        body.len(),
                        available.saturating_sub(needed)
                            / min_size(e, header.encoding, false).max(1)
                    ),
                ));
            }
        }
        if e.props.is_empty() && e.count > 0 && e.name == "vertex" {
            return Err(header_err(
                ErrorKind::MissingCoordinate,
                e.line,
                "element 'vertex' has no properties",
            ));
        }
    }

    let Some(vertex_def) = header.elements.iter().find(|e| e.name == "vertex") else {
        return Err(ParseError::new(
            ErrorKind::BadHeader,
            "the header declares no 'vertex' element",
        ));
    };
    let vertex_count = usize::try_from(vertex_def.count)
        .ok()
        .filter(|&n| u32::try_from(n).is_ok())
        .ok_or_else(|| {
            header_err(
                ErrorKind::CountTooLarge,
                vertex_def.line,
                format!("{} vertices do not fit 32-bit indices", vertex_def.count),
            )
        })?;

    let mut notes = Vec::new();
    let mut attributes = Attributes {
        comments: header.comments.clone(),
        ..Attributes::default()
    };
    let mut vertex_columns: Vec<Property> = Vec::new();
    let mut face_columns: Vec<Property> = Vec::new();

    // Plans: which property goes where.
    let has = |name: &str| {
        vertex_def
            .props
            .iter()
            .any(|p| p.name == name && matches!(p.ty, PropType::Scalar(_)))
    };
    let has_normals = has("nx") && has("ny") && has("nz");
    for axis in ["x", "y", "z"] {
        if !has(axis) {
            return Err(header_err(
                ErrorKind::MissingCoordinate,
                vertex_def.line,
                format!("element 'vertex' has no scalar property '{axis}'"),
            ));
        }
    }
    attributes.has_normals = has_normals;

    // Preallocate no more than a valid file of this size can hold.
    let capacity = |e: &ElementDef| {
        let most = available / min_size(e, header.encoding, true).max(1);
        usize::try_from(e.count.min(most)).unwrap_or(0)
    };
    let mut plans = Vec::with_capacity(header.elements.len());
    for e in &header.elements {
        let count = capacity(e);
        let mut actions = Vec::with_capacity(e.props.len());
        let mut seen_indices = false;
        for p in &e.props {
            let action = match (e.name.as_str(), p.name.as_str(), p.ty) {
                ("vertex", "x", PropType::Scalar(_)) => Action::Coord(0),
                ("vertex", "y", PropType::Scalar(_)) => Action::Coord(1),
                ("vertex", "z", PropType::Scalar(_)) => Action::Coord(2),
                ("vertex", "nx" | "ny" | "nz", PropType::Scalar(_)) if has_normals => {
                    Action::Normal
                }
                ("vertex", _, PropType::Scalar(t)) => {
                    vertex_columns.push(Property {
                        name: p.name.clone(),
                        values: Column::with_capacity(t, count),
                    });
                    Action::Column(vertex_columns.len() - 1)
                }
                ("face", "vertex_indices" | "vertex_index", PropType::List { item, .. })
                    if !seen_indices =>
                {
                    if !item.is_integer() {
                        return Err(header_err(
                            ErrorKind::BadHeader,
                            e.line,
                            format!(
                                "face indices '{}' of type {} (must be an integer type)",
                                p.name,
                                item.ply_name()
                            ),
                        ));
                    }
                    seen_indices = true;
                    Action::Indices
                }
                ("face", "vertex_indices" | "vertex_index", PropType::Scalar(_)) => {
                    notes.push(format!(
                        "scalar face property '{}' skipped (the name of the index list)",
                        p.name
                    ));
                    Action::Skip
                }
                ("face", _, PropType::Scalar(t)) => {
                    face_columns.push(Property {
                        name: p.name.clone(),
                        values: Column::with_capacity(t, count),
                    });
                    Action::Column(face_columns.len() - 1)
                }
                ("vertex" | "face", _, PropType::List { .. }) => {
                    notes.push(format!(
                        "list property '{}' of element '{}' skipped (not carried to outputs)",
                        p.name, e.name
                    ));
                    Action::Skip
                }
                _ => Action::Skip,
            };
            actions.push((action, p.ty));
        }
        match e.name.as_str() {
            "face" if !seen_indices => {
                return Err(header_err(
                    ErrorKind::BadHeader,
                    e.line,
                    "element 'face' has no 'vertex_indices' (or 'vertex_index') list",
                ));
            }
            "tristrips" if e.count > 0 => {
                return Err(header_err(
                    ErrorKind::Unsupported,
                    e.line,
                    "element 'tristrips' is not supported: convert the strips to faces",
                ));
            }
            "vertex" | "face" => {}
            _ => notes.push(format!("element '{}' ({} items) skipped", e.name, e.count)),
        }
        plans.push(ElementPlan { actions });
    }

    let face_capacity = header
        .elements
        .iter()
        .find(|e| e.name == "face")
        .map_or(0, capacity);
    let mut sink = Sink {
        positions: Vec::with_capacity(capacity(vertex_def)),
        tri: Triangulator::new(face_capacity, !face_columns.is_empty()),
        vertex_columns,
        face_columns,
        vertex_count,
    };

    match header.encoding {
        Encoding::Ascii => {
            let mut source = AsciiSource::new(body, &header);
            read_elements(&header, &plans, &mut sink, &mut source)?;
            source.finish()?;
        }
        Encoding::Little | Encoding::Big => {
            let mut source = BinarySource::new(body, &header);
            read_elements(&header, &plans, &mut sink, &mut source)?;
            let trailing = source.cursor.remaining();
            if trailing > 0 {
                notes.push(format!("{trailing} bytes after the last element ignored"));
            }
        }
    }

    let Sink {
        positions,
        tri,
        vertex_columns,
        face_columns,
        ..
    } = sink;
    let (faces, tris_per_polygon, tri_note) = tri.finish();
    notes.extend(tri_note);
    attributes.vertex_properties = vertex_columns;
    attributes.face_properties = match tris_per_polygon {
        Some(counts) => face_columns
            .into_iter()
            .map(|p| Property {
                name: p.name,
                values: p.values.repeat_each(&counts),
            })
            .collect(),
        None => face_columns,
    };
    let format = match header.encoding {
        Encoding::Ascii => Format::PlyAscii,
        Encoding::Little => Format::PlyBinaryLittleEndian,
        Encoding::Big => Format::PlyBinaryBigEndian,
    };
    let coord_type = vertex_def
        .props
        .iter()
        .find_map(|p| match (p.name.as_str(), p.ty) {
            ("x", PropType::Scalar(t)) => Some(t),
            _ => None,
        });
    if let Some(t) = coord_type {
        notes.insert(0, format!("positions stored as {}", t.ply_name()));
    }
    Ok(Parsed {
        positions,
        faces,
        attributes,
        format,
        notes,
    })
}

struct Sink {
    positions: Vec<DVec3>,
    tri: Triangulator,
    vertex_columns: Vec<Property>,
    face_columns: Vec<Property>,
    vertex_count: usize,
}

// ---------------------------------------------------------------- elements

/// What a value being read is, for the message when it is missing.
#[derive(Clone, Copy)]
enum Slot<'a> {
    /// Property `name` of the element; a coordinate of a vertex when `coordinate`.
    Property { name: &'a str, coordinate: bool },
    /// Corner `k` of a face declared with `n` corners.
    Corner { n: i64, k: i64 },
    /// Item `k` of the `n` of the skipped list `name`.
    Item { name: &'a str, n: i64, k: i64 },
}

/// Where the values of the elements come from: the tokens of ascii lines, or binary bytes.
/// [`read_elements`] reads every element the same way through it; a source only reads
/// values, says where an element starts and ends, and places errors.
trait Source<'h> {
    /// Starts element `index` of `def`.
    fn begin(&mut self, def: &'h ElementDef, index: u64) -> ParseResult<()>;
    /// Ends the element.
    fn end(&mut self) -> ParseResult<()>;
    /// A scalar of type `t`, as a float.
    fn real(&mut self, t: ScalarType, slot: Slot<'_>) -> ParseResult<f64>;
    /// A value of integer type `t` (a list count or item).
    fn int(&mut self, t: ScalarType, slot: Slot<'_>) -> ParseResult<i64>;
    /// Appends a scalar of the column's type to `column`.
    fn push(&mut self, column: &mut Column, t: ScalarType, slot: Slot<'_>) -> ParseResult<()>;
    /// Skips a scalar of type `t`.
    fn skip(&mut self, t: ScalarType, slot: Slot<'_>) -> ParseResult<()>;
    /// Checks, before they are read, that `n` face corners of type `item` can be there.
    fn corners(&mut self, n: i64, item: ScalarType) -> ParseResult<()>;
    /// Skips the `n` items of type `item` of the list `name`.
    fn skip_list(&mut self, n: i64, item: ScalarType, name: &str) -> ParseResult<()>;
    /// An error about the element being read.
    fn error(&self, kind: ErrorKind, message: String) -> ParseError;
}

/// Reads every element of the body from `source` into `sink`, following the plans.
fn read_elements<'h, S: Source<'h>>(
    header: &'h Header,
    plans: &[ElementPlan],
    sink: &mut Sink,
    source: &mut S,
) -> ParseResult<()> {
    let mut corners: Vec<u32> = Vec::new();
    for (def, plan) in header.elements.iter().zip(plans) {
        if def.props.is_empty() {
            continue;
        }
        let is_vertex = def.name == "vertex";
        for index in 0..def.count {
            source.begin(def, index)?;
            let mut p = [0.0f64; 3];
            for (pi, &(action, ty)) in plan.actions.iter().enumerate() {
                let name = def.props.get(pi).map_or("?", |p| p.name.as_str());
                let slot = Slot::Property {
                    name,
                    coordinate: matches!(action, Action::Coord(_)),
                };
                match (action, ty) {
                    (Action::Coord(axis), PropType::Scalar(t)) => {
                        let v = source.real(t, slot)?;
                        if let Some(c) = p.get_mut(axis) {
                            *c = v;
                        }
                    }
                    (Action::Column(c), PropType::Scalar(t)) => {
                        let columns = if is_vertex {
                            &mut sink.vertex_columns
                        } else {
                            &mut sink.face_columns
                        };
                        if let Some(col) = columns.get_mut(c) {
                            source.push(&mut col.values, t, slot)?;
                        }
                    }
                    (Action::Indices, PropType::List { count, item }) => {
                        let n = source.int(count, slot)?;
                        if n < 3 {
                            return Err(source.error(
                                ErrorKind::TooFewCorners,
                                format!("a face with {n} corners (at least 3 needed)"),
                            ));
                        }
                        source.corners(n, item)?;
                        corners.clear();
                        for k in 0..n {
                            let i = source.int(item, Slot::Corner { n, k })?;
                            match u32::try_from(i)
                                .ok()
                                .filter(|&i| (i as usize) < sink.vertex_count)
                            {
                                Some(i) => corners.push(i),
                                None => {
                                    return Err(source.error(
                                        ErrorKind::IndexOutOfRange,
                                        format!(
                                            "vertex index {i} out of range ({} vertices)",
                                            sink.vertex_count
                                        ),
                                    ));
                                }
                            }
                        }
                        sink.tri.polygon(&corners).map_err(|v| {
                            source.error(
                                ErrorKind::RepeatedCorner,
                                format!("the face uses vertex {v} twice"),
                            )
                        })?;
                    }
                    (_, PropType::Scalar(t)) => source.skip(t, slot)?,
                    (_, PropType::List { count, item }) => {
                        let n = source.int(count, slot)?;
                        source.skip_list(n, item, name)?;
                    }
                }
            }
            source.end()?;
            if is_vertex {
                let v = DVec3::from_array(p);
                if !v.is_finite() {
                    return Err(source.error(
                        ErrorKind::NonFinite,
                        format!("non-finite coordinate ({}, {}, {})", p[0], p[1], p[2]),
                    ));
                }
                sink.positions.push(v);
            }
        }
    }
    Ok(())
}

/// The values of a binary body.
struct BinarySource<'h> {
    cursor: Cursor<'h>,
    /// Offset of the body in the file.
    data_start: usize,
    /// The element being read, its index and its first byte.
    element: Option<(&'h ElementDef, u64, usize)>,
}

impl<'h> BinarySource<'h> {
    fn new(body: &'h [u8], header: &Header) -> Self {
        Self {
            cursor: Cursor {
                data: body,
                pos: 0,
                big: header.encoding == Encoding::Big,
            },
            data_start: header.data_start,
            element: None,
        }
    }

    fn truncated(&self) -> ParseError {
        let (name, index, count) = self
            .element
            .map_or(("", 0, 0), |(def, i, _)| (def.name.as_str(), i, def.count));
        self.error(
            ErrorKind::Truncated,
            format!("the data ends inside {name} {index} of {count}"),
        )
    }
}

impl<'h> Source<'h> for BinarySource<'h> {
    fn begin(&mut self, def: &'h ElementDef, index: u64) -> ParseResult<()> {
        self.element = Some((def, index, self.cursor.pos));
        Ok(())
    }

    fn end(&mut self) -> ParseResult<()> {
        Ok(())
    }

    fn real(&mut self, t: ScalarType, _slot: Slot<'_>) -> ParseResult<f64> {
        self.cursor.f64(t).ok_or_else(|| self.truncated())
    }

    fn int(&mut self, t: ScalarType, _slot: Slot<'_>) -> ParseResult<i64> {
        self.cursor.int(t).ok_or_else(|| self.truncated())
    }

    fn push(&mut self, column: &mut Column, _t: ScalarType, _slot: Slot<'_>) -> ParseResult<()> {
        self.cursor.push(column).ok_or_else(|| self.truncated())
    }

    fn skip(&mut self, t: ScalarType, _slot: Slot<'_>) -> ParseResult<()> {
        self.cursor.skip(t.size()).ok_or_else(|| self.truncated())
    }

    fn corners(&mut self, n: i64, item: ScalarType) -> ParseResult<()> {
        let n = usize::try_from(n).unwrap_or(usize::MAX);
        if n.saturating_mul(item.size()) > self.cursor.remaining() {
            return Err(self.error(
                ErrorKind::Truncated,
                format!(
                    "a face with {n} corners, but only {} bytes remain",
                    self.cursor.remaining()
                ),
            ));
        }
        Ok(())
    }

    fn skip_list(&mut self, n: i64, item: ScalarType, _name: &str) -> ParseResult<()> {
        let n = usize::try_from(n)
            .map_err(|_| self.error(ErrorKind::BadNumber, format!("a list with {n} items")))?;
        self.cursor
            .skip(n.saturating_mul(item.size()))
            .ok_or_else(|| self.truncated())
    }

    fn error(&self, kind: ErrorKind, message: String) -> ParseError {
        let (name, index, start) = self
            .element
            .map_or(("", 0, 0), |(def, i, start)| (def.name.as_str(), i, start));
        ParseError::element(
            kind,
            name,
            index,
            format!("{message} (at byte {})", self.data_start + start),
        )
    }
}

/// The values of an ascii body: one line per element, one token per value.
struct AsciiSource<'h> {
    lines: Lines<'h>,
    /// The rest of the element's line.
    tokens: Tokens<'h>,
    /// The element being read, its index and its line.
    element: Option<(&'h ElementDef, u64, u64)>,
}

impl<'h> AsciiSource<'h> {
    fn new(body: &'h [u8], header: &Header) -> Self {
        Self {
            lines: Lines::new(body, header.end_line + 1),
            tokens: Tokens::default(),
            element: None,
        }
    }

    /// The next token, or the error for a missing `slot`.
    fn token(&mut self, slot: Slot<'_>) -> ParseResult<&'h [u8]> {
        if let Some(token) = self.tokens.next() {
            return Ok(token);
        }
        let (kind, message) = match slot {
            Slot::Property { name, coordinate } => (
                if coordinate {
                    ErrorKind::MissingCoordinate
                } else {
                    ErrorKind::Syntax
                },
                format!("no value for property '{name}' (the line ends early)"),
            ),
            Slot::Corner { n, k } => (
                ErrorKind::Syntax,
                format!("{n} corners declared, {k} found"),
            ),
            Slot::Item { name, n, k } => (
                ErrorKind::Syntax,
                format!("list '{name}' declares {n} items, {k} found"),
            ),
        };
        Err(self.error(kind, message))
    }

    /// No line may follow the last element.
    fn finish(mut self) -> ParseResult<()> {
        match self.lines.next_nonblank() {
            Some((line_no, line)) => Err(ParseError::line(
                ErrorKind::Syntax,
                line_no,
                format!(
                    "data after the last element: {} (do the header counts match?)",
                    text::show(line)
                ),
            )),
            None => Ok(()),
        }
    }
}

impl<'h> Source<'h> for AsciiSource<'h> {
    fn begin(&mut self, def: &'h ElementDef, index: u64) -> ParseResult<()> {
        let Some((line_no, line)) = self.lines.next_nonblank() else {
            return Err(ParseError::line(
                ErrorKind::Truncated,
                self.lines.last_line() + 1,
                format!(
                    "the file ends after {index} of {} '{}' lines",
                    def.count, def.name
                ),
            ));
        };
        self.tokens = text::tokens(line);
        self.element = Some((def, index, line_no));
        Ok(())
    }

    fn end(&mut self) -> ParseResult<()> {
        match self.tokens.next() {
            Some(extra) => {
                let declared = self.element.map_or(0, |(def, ..)| def.props.len());
                Err(self.error(
                    ErrorKind::Syntax,
                    format!(
                        "unexpected {} after the {declared} declared properties",
                        text::show(extra)
                    ),
                ))
            }
            None => Ok(()),
        }
    }

    fn real(&mut self, t: ScalarType, slot: Slot<'_>) -> ParseResult<f64> {
        let token = self.token(slot)?;
        ascii_f64(t, token).ok_or_else(|| self.error(ErrorKind::BadNumber, not_a(token, t)))
    }

    fn int(&mut self, t: ScalarType, slot: Slot<'_>) -> ParseResult<i64> {
        let token = self.token(slot)?;
        ascii_int(t, token).ok_or_else(|| self.error(ErrorKind::BadNumber, not_a(token, t)))
    }

    fn push(&mut self, column: &mut Column, t: ScalarType, slot: Slot<'_>) -> ParseResult<()> {
        let token = self.token(slot)?;
        push_ascii(column, token).ok_or_else(|| self.error(ErrorKind::BadNumber, not_a(token, t)))
    }

    fn skip(&mut self, t: ScalarType, slot: Slot<'_>) -> ParseResult<()> {
        self.real(t, slot).map(|_| ())
    }

    fn corners(&mut self, _n: i64, _item: ScalarType) -> ParseResult<()> {
        Ok(())
    }

    fn skip_list(&mut self, n: i64, item: ScalarType, name: &str) -> ParseResult<()> {
        for k in 0..n.max(0) {
            self.real(item, Slot::Item { name, n, k })?;
        }
        Ok(())
    }

    fn error(&self, kind: ErrorKind, message: String) -> ParseError {
        let (name, index, line) = self
            .element
            .map_or(("", 0, 0), |(def, i, line)| (def.name.as_str(), i, line));
        ParseError::line(kind, line, format!("{name} {index}: {message}"))
    }
}

// ---------------------------------------------------------------- binary

struct Cursor<'a> {
    data: &'a [u8],
    pos: usize,
    big: bool,
}

impl Cursor<'_> {
    fn take<const N: usize>(&mut self) -> Option<[u8; N]> {
        let end = self.pos.checked_add(N)?;
        let bytes: [u8; N] = self.data.get(self.pos..end)?.try_into().ok()?;
        self.pos = end;
        Some(bytes)
    }

    fn remaining(&self) -> usize {
        self.data.len().saturating_sub(self.pos)
    }
}

macro_rules! read_num {
    ($cur:expr, $t:ty) => {{
        let b = $cur.take::<{ std::mem::size_of::<$t>() }>()?;
        if $cur.big {
            <$t>::from_be_bytes(b)
        } else {
            <$t>::from_le_bytes(b)
        }
    }};
}

impl Cursor<'_> {
    fn f64(&mut self, t: ScalarType) -> Option<f64> {
        Some(match t {
            ScalarType::I8 => f64::from(read_num!(self, i8)),
            ScalarType::U8 => f64::from(read_num!(self, u8)),
            ScalarType::I16 => f64::from(read_num!(self, i16)),
            ScalarType::U16 => f64::from(read_num!(self, u16)),
            ScalarType::I32 => f64::from(read_num!(self, i32)),
            ScalarType::U32 => f64::from(read_num!(self, u32)),
            ScalarType::F32 => f64::from(read_num!(self, f32)),
            ScalarType::F64 => read_num!(self, f64),
        })
    }

    /// An integer value; `None` at the end of the data (callers checked the type).
    fn int(&mut self, t: ScalarType) -> Option<i64> {
        Some(match t {
            ScalarType::I8 => i64::from(read_num!(self, i8)),
            ScalarType::U8 => i64::from(read_num!(self, u8)),
            ScalarType::I16 => i64::from(read_num!(self, i16)),
            ScalarType::U16 => i64::from(read_num!(self, u16)),
            ScalarType::I32 => i64::from(read_num!(self, i32)),
            ScalarType::U32 => i64::from(read_num!(self, u32)),
            ScalarType::F32 | ScalarType::F64 => return None,
        })
    }

    fn push(&mut self, column: &mut Column) -> Option<()> {
        match column {
            Column::I8(v) => v.push(read_num!(self, i8)),
            Column::U8(v) => v.push(read_num!(self, u8)),
            Column::I16(v) => v.push(read_num!(self, i16)),
            Column::U16(v) => v.push(read_num!(self, u16)),
            Column::I32(v) => v.push(read_num!(self, i32)),
            Column::U32(v) => v.push(read_num!(self, u32)),
            Column::F32(v) => v.push(read_num!(self, f32)),
            Column::F64(v) => v.push(read_num!(self, f64)),
        }
        Some(())
    }

    fn skip(&mut self, n: usize) -> Option<()> {
        let end = self.pos.checked_add(n).filter(|&e| e <= self.data.len())?;
        self.pos = end;
        Some(())
    }
}

// ---------------------------------------------------------------- ascii

fn push_ascii(column: &mut Column, token: &[u8]) -> Option<()> {
    fn int<T: TryFrom<i64>>(token: &[u8]) -> Option<T> {
        T::try_from(text::parse_i64(token)?).ok()
    }
    match column {
        Column::I8(v) => v.push(int(token)?),
        Column::U8(v) => v.push(int(token)?),
        Column::I16(v) => v.push(int(token)?),
        Column::U16(v) => v.push(int(token)?),
        Column::I32(v) => v.push(int(token)?),
        Column::U32(v) => v.push(int(token)?),
        Column::F32(v) => v.push(text::parse_f32(token)?),
        Column::F64(v) => v.push(text::parse_f64(token)?),
    }
    Some(())
}

fn ascii_f64(t: ScalarType, token: &[u8]) -> Option<f64> {
    match t {
        ScalarType::F32 => text::parse_f32(token).map(f64::from),
        ScalarType::F64 => text::parse_f64(token),
        _ => ascii_int(t, token).map(|i| i as f64),
    }
}

fn ascii_int(t: ScalarType, token: &[u8]) -> Option<i64> {
    let i = text::parse_i64(token)?;
    let ok = match t {
        ScalarType::I8 => i8::try_from(i).is_ok(),
        ScalarType::U8 => u8::try_from(i).is_ok(),
        ScalarType::I16 => i16::try_from(i).is_ok(),
        ScalarType::U16 => u16::try_from(i).is_ok(),
        ScalarType::I32 => i32::try_from(i).is_ok(),
        ScalarType::U32 => u32::try_from(i).is_ok(),
        ScalarType::F32 | ScalarType::F64 => false,
    };
    ok.then_some(i)
}

fn not_a(token: &[u8], t: ScalarType) -> String {
    if text::parse_f64(token).is_some() {
        format!("{} is not a valid {}", text::show(token), t.ply_name())
    } else {
        format!("{} is not a number", text::show(token))
    }
}

// ---------------------------------------------------------------- writer

/// How [`write_ply`](crate::write_ply) encodes a file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct PlyOptions {
    /// Write `format ascii 1.0` instead of binary little-endian.
    pub ascii: bool,
    /// Write positions (and normals) as `double` instead of `float`.
    pub double: bool,
}

fn write_scalar_ascii(w: &mut dyn Write, column: &Column, i: usize) -> io::Result<()> {
    match column {
        Column::I8(v) => write!(w, "{}", v.get(i).copied().unwrap_or_default()),
        Column::U8(v) => write!(w, "{}", v.get(i).copied().unwrap_or_default()),
        Column::I16(v) => write!(w, "{}", v.get(i).copied().unwrap_or_default()),
        Column::U16(v) => write!(w, "{}", v.get(i).copied().unwrap_or_default()),
        Column::I32(v) => write!(w, "{}", v.get(i).copied().unwrap_or_default()),
        Column::U32(v) => write!(w, "{}", v.get(i).copied().unwrap_or_default()),
        Column::F32(v) => text::write_f32(w, v.get(i).copied().unwrap_or_default()),
        Column::F64(v) => text::write_f64(w, v.get(i).copied().unwrap_or_default()),
    }
}

/// The parts of a PLY file of `vertex_count` vertices (with recomputed normals when `normals`):
/// the header and the face block, which do not depend on the positions, around the vertex block
/// ([`vertices`]). Inputs were checked by the caller.
pub(crate) fn layout(
    vertex_count: usize,
    faces: &[[u32; 3]],
    normals: bool,
    attributes: &Attributes,
    options: PlyOptions,
) -> Vec<Part> {
    vec![
        Part::Fixed(header(vertex_count, faces.len(), normals, attributes, options).into()),
        Part::Vertices,
        Part::Fixed(face_block(faces, attributes, options).into()),
    ]
}

fn header(
    vertex_count: usize,
    face_count: usize,
    normals: bool,
    attributes: &Attributes,
    options: PlyOptions,
) -> Vec<u8> {
    let real = if options.double { "double" } else { "float" };
    let mut h = String::from("ply\n");
    let format = if options.ascii {
        "ascii"
    } else {
        "binary_little_endian"
    };
    let _ = writeln!(h, "format {format} 1.0");
    for c in &attributes.comments {
        let c = c.replace('\n', " ");
        let _ = match c.strip_prefix("obj_info ") {
            Some(info) => writeln!(h, "obj_info {info}"),
            None => writeln!(h, "comment {c}"),
        };
    }
    let _ = writeln!(h, "element vertex {vertex_count}");
    let axes: &[&str] = if normals {
        &["x", "y", "z", "nx", "ny", "nz"]
    } else {
        &["x", "y", "z"]
    };
    for axis in axes {
        let _ = writeln!(h, "property {real} {axis}");
    }
    for p in &attributes.vertex_properties {
        let _ = writeln!(
            h,
            "property {} {}",
            p.values.scalar_type().ply_name(),
            p.name
        );
    }
    let _ = writeln!(h, "element face {face_count}");
    h.push_str("property list uchar int vertex_indices\n");
    for p in &attributes.face_properties {
        let _ = writeln!(
            h,
            "property {} {}",
            p.values.scalar_type().ply_name(),
            p.name
        );
    }
    h.push_str("end_header\n");
    h.into_bytes()
}

/// The faces, each as `3 a b c` and its carried properties.
fn face_block(faces: &[[u32; 3]], attributes: &Attributes, options: PlyOptions) -> Vec<u8> {
    let props = &attributes.face_properties;
    if options.ascii {
        let mut out = Vec::with_capacity(faces.len() * 24);
        for (f, [a, b, c]) in faces.iter().enumerate() {
            let _ = write!(out, "3 {a} {b} {c}");
            for prop in props {
                out.push(b' ');
                let _ = write_scalar_ascii(&mut out, &prop.values, f);
            }
            out.push(b'\n');
        }
        return out;
    }
    let stride = 13 + scalar_bytes(props);
    let mut out = Vec::with_capacity(faces.len() * stride);
    for (f, tri) in faces.iter().enumerate() {
        out.push(3);
        for &i in tri {
            out.extend_from_slice(&(i as i32).to_le_bytes());
        }
        for prop in props {
            push_scalar_le(&mut out, &prop.values, f);
        }
    }
    out
}

/// The bytes of one value of each property.
fn scalar_bytes(props: &[Property]) -> usize {
    props.iter().map(|p| p.values.scalar_type().size()).sum()
}

/// The length of the vertex block of every frame in binary PLY; `None` for ascii.
pub(crate) fn vertex_block_len(
    vertex_count: usize,
    normals: bool,
    attributes: &Attributes,
    options: PlyOptions,
) -> Option<usize> {
    (!options.ascii).then(|| vertex_count * vertex_stride(normals, attributes, options))
}

/// The bytes of one binary vertex.
fn vertex_stride(normals: bool, attributes: &Attributes, options: PlyOptions) -> usize {
    let real = if options.double { 8 } else { 4 };
    let reals = if normals { 6 } else { 3 };
    real * reals + scalar_bytes(&attributes.vertex_properties)
}

/// The vertex block of a frame: positions, recomputed `normals` when the layout has them, and
/// the carried vertex properties. Inputs were checked by the caller.
pub(crate) fn vertices(
    out: &mut Vec<u8>,
    positions: &[DVec3],
    normals: Option<&[DVec3]>,
    attributes: &Attributes,
    options: PlyOptions,
) {
    let props = &attributes.vertex_properties;
    let count = if normals.is_some() { 6 } else { 3 };
    let mut reals = [0.0f64; 6];
    let mut load = |i: usize, p: &DVec3| {
        reals[..3].copy_from_slice(&p.to_array());
        if let Some(n) = normals.and_then(|n| n.get(i)) {
            reals[3..].copy_from_slice(&n.to_array());
        }
        reals
    };
    if options.ascii {
        for (i, p) in positions.iter().enumerate() {
            for (k, &x) in load(i, p)[..count].iter().enumerate() {
                if k > 0 {
                    out.push(b' ');
                }
                let _ = if options.double {
                    text::write_f64(out, x)
                } else {
                    text::write_f32(out, x as f32)
                };
            }
            for prop in props {
                out.push(b' ');
                let _ = write_scalar_ascii(out, &prop.values, i);
            }
            out.push(b'\n');
        }
        return;
    }
    let real = if options.double { 8 } else { 4 };
    let stride = vertex_stride(normals.is_some(), attributes, options);
    let start = out.len();
    out.resize(start + positions.len() * stride, 0);
    let block = out.get_mut(start..).unwrap_or_default();
    if normals.is_none() && props.is_empty() {
        // Positions only (most frames): one fixed-size store per coordinate.
        for (slot, p) in block.chunks_exact_mut(stride).zip(positions) {
            for (bytes, x) in slot.chunks_exact_mut(real).zip(p.to_array()) {
                if options.double {
                    bytes.copy_from_slice(&x.to_le_bytes());
                } else {
                    bytes.copy_from_slice(&(x as f32).to_le_bytes());
                }
            }
        }
        return;
    }
    for (i, (slot, p)) in block.chunks_exact_mut(stride).zip(positions).enumerate() {
        let (reals, rest) = slot.split_at_mut(real * count);
        let values = load(i, p);
        if options.double {
            for (bytes, x) in reals.chunks_exact_mut(8).zip(values) {
                bytes.copy_from_slice(&x.to_le_bytes());
            }
        } else {
            for (bytes, x) in reals.chunks_exact_mut(4).zip(values) {
                bytes.copy_from_slice(&(x as f32).to_le_bytes());
            }
        }
        if !props.is_empty() {
            let mut scalars = Vec::with_capacity(rest.len());
            for prop in props {
                push_scalar_le(&mut scalars, &prop.values, i);
            }
            rest.copy_from_slice(&scalars);
        }
    }
}

fn push_scalar_le(out: &mut Vec<u8>, column: &Column, i: usize) {
    fn at<T: Copy + Default>(v: &[T], i: usize) -> T {
        v.get(i).copied().unwrap_or_default()
    }
    match column {
        Column::I8(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
        Column::U8(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
        Column::I16(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
        Column::U16(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
        Column::I32(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
        Column::U32(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
        Column::F32(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
        Column::F64(v) => out.extend_from_slice(&at(v, i).to_le_bytes()),
    }
}
