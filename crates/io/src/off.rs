//! OFF (Object File Format, as in the TOSCA data): reader and writer.

use crate::attributes::Attributes;
use crate::encode::Part;
use crate::error::{ErrorKind, ParseError, ParseResult};
use crate::text::{self, Lines};
use crate::{Format, Parsed, Triangulator};
use psi_mesh::DVec3;
use std::io::Write;

/// Whether `keyword` is an OFF header keyword psi reads: `[ST][C][N]OFF`.
fn readable_keyword(keyword: &[u8]) -> bool {
    let k = keyword.strip_prefix(b"ST").unwrap_or(keyword);
    let k = k.strip_prefix(b"C").unwrap_or(k);
    let k = k.strip_prefix(b"N").unwrap_or(k);
    k == b"OFF"
}

/// Whether `keyword` looks like any OFF keyword (including the variants psi does not read).
pub(crate) fn is_off_keyword(keyword: &[u8]) -> bool {
    keyword.ends_with(b"OFF") && keyword.len() <= 8
}

/// The line without its `#` comment.
fn content(line: &[u8]) -> &[u8] {
    let end = line.iter().position(|&b| b == b'#').unwrap_or(line.len());
    line.get(..end).unwrap_or_default()
}

pub(crate) fn parse(data: &[u8]) -> ParseResult<Parsed> {
    // Where a truncation is reported: just past the last line.
    let end_line = data.iter().filter(|&&b| b == b'\n').count() as u64 + 1;
    let mut lines = Lines::new(data, 1);
    let mut comments = Vec::new();
    let mut next_content = |comments: &mut Vec<String>| {
        for (n, line) in lines.by_ref() {
            let c = content(line);
            if c.trim_ascii().is_empty() {
                if let Some(pos) = line.iter().position(|&b| b == b'#')
                    && let Some(rest) = line.get(pos + 1..)
                {
                    let s = String::from_utf8_lossy(rest);
                    comments.push(s.strip_prefix(' ').unwrap_or(&s).trim_end().to_owned());
                }
                continue;
            }
            return Some((n, c));
        }
        None
    };

    let Some((line_no, first)) = next_content(&mut comments) else {
        return Err(ParseError::new(
            ErrorKind::UnknownFormat,
            "empty file: no OFF header",
        ));
    };
    let mut toks = text::tokens(first);
    let keyword = toks.next().unwrap_or_default();
    if !is_off_keyword(keyword) {
        return Err(ParseError::line(
            ErrorKind::UnknownFormat,
            line_no,
            format!(
                "not an OFF file: the first word is {}, not OFF",
                text::show(keyword)
            ),
        ));
    }
    if !readable_keyword(keyword) {
        return Err(ParseError::line(
            ErrorKind::Unsupported,
            line_no,
            format!(
                "{} files are not supported (OFF, COFF, NOFF, STOFF are)",
                text::show(keyword)
            ),
        ));
    }
    let mut rest: Vec<&[u8]> = toks.collect();
    if rest
        .first()
        .is_some_and(|t| t.eq_ignore_ascii_case(b"BINARY"))
    {
        return Err(ParseError::line(
            ErrorKind::Unsupported,
            line_no,
            "binary OFF is not supported",
        ));
    }
    let mut counts_line = line_no;
    if rest.is_empty() {
        let Some((n, line)) = next_content(&mut comments) else {
            return Err(ParseError::line(
                ErrorKind::Truncated,
                end_line,
                "the file ends before the vertex and face counts",
            ));
        };
        counts_line = n;
        rest = text::tokens(line).collect();
    }
    let count = |i: usize, what: &str| -> ParseResult<u64> {
        let Some(tok) = rest.get(i) else {
            return Err(ParseError::line(
                ErrorKind::Syntax,
                counts_line,
                format!("the counts line has no {what} count"),
            ));
        };
        text::parse_i64(tok)
            .and_then(|c| u64::try_from(c).ok())
            .ok_or_else(|| {
                let kind = if tok.iter().all(u8::is_ascii_digit) {
                    ErrorKind::CountTooLarge
                } else {
                    ErrorKind::BadNumber
                };
                ParseError::line(
                    kind,
                    counts_line,
                    format!("{what} count {} is not a valid count", text::show(tok)),
                )
            })
    };
    let nv = count(0, "vertex")?;
    let nf = count(1, "face")?;
    if rest.len() > 3 {
        return Err(ParseError::line(
            ErrorKind::Syntax,
            counts_line,
            "the counts line has more than 3 values",
        ));
    }
    // Every vertex and face line needs two bytes, even a broken one; preallocation is
    // bounded by what a valid file of this size holds ("0 0 0\n", "3 0 1 2\n").
    let available = data.len() as u64;
    let needed = nv.checked_add(nf).and_then(|n| n.checked_mul(2));
    if needed.is_none_or(|n| n > available) || u32::try_from(nv).is_err() {
        return Err(ParseError::line(
            ErrorKind::CountTooLarge,
            counts_line,
            format!("{nv} vertices and {nf} faces cannot fit in a file of {available} bytes"),
        ));
    }
    let vertex_count = usize::try_from(nv).unwrap_or(0);
    let face_count = usize::try_from(nf).unwrap_or(0);
    let vertex_capacity = usize::try_from(nv.min(available / 6)).unwrap_or(0);
    let face_capacity = usize::try_from(nf.min(available / 8)).unwrap_or(0);

    let mut notes = Vec::new();
    let mut positions = Vec::with_capacity(vertex_capacity);
    let mut extra_vertex_values = 0usize;
    for index in 0..vertex_count {
        let Some((n, line)) = next_content(&mut comments) else {
            return Err(ParseError::line(
                ErrorKind::Truncated,
                end_line,
                format!("the file ends after {index} of {nv} vertices"),
            ));
        };
        let err = |kind, msg: String| ParseError::line(kind, n, format!("vertex {index}: {msg}"));
        let mut p = [0.0f64; 3];
        let mut toks = text::tokens(line);
        for (axis, slot) in ["x", "y", "z"].iter().zip(p.iter_mut()) {
            let Some(tok) = toks.next() else {
                return Err(err(
                    ErrorKind::MissingCoordinate,
                    format!("no {axis} coordinate"),
                ));
            };
            *slot = text::parse_f64(tok).ok_or_else(|| {
                err(
                    ErrorKind::BadNumber,
                    format!("{} is not a number", text::show(tok)),
                )
            })?;
        }
        let mut extra = 0;
        for tok in toks {
            text::parse_f64(tok).ok_or_else(|| {
                err(
                    ErrorKind::BadNumber,
                    format!("{} is not a number", text::show(tok)),
                )
            })?;
            extra += 1;
        }
        if extra > 0 {
            extra_vertex_values += 1;
        }
        let v = DVec3::from_array(p);
        if !v.is_finite() {
            return Err(err(
                ErrorKind::NonFinite,
                format!("non-finite coordinate ({}, {}, {})", p[0], p[1], p[2]),
            ));
        }
        positions.push(v);
    }
    if positions.is_empty() {
        return Err(ParseError::new(
            ErrorKind::Empty,
            "the file declares no vertex",
        ));
    }

    let mut tri = Triangulator::new(face_capacity, false);
    let mut corners = Vec::new();
    let mut extra_face_values = 0usize;
    for index in 0..face_count {
        let Some((n, line)) = next_content(&mut comments) else {
            return Err(ParseError::line(
                ErrorKind::Truncated,
                end_line,
                format!("the file ends after {index} of {nf} faces"),
            ));
        };
        let err = |kind, msg: String| ParseError::line(kind, n, format!("face {index}: {msg}"));
        let mut toks = text::tokens(line);
        let tok = toks.next().unwrap_or_default();
        let k = text::parse_i64(tok).ok_or_else(|| {
            err(
                ErrorKind::BadNumber,
                format!("{} is not a corner count", text::show(tok)),
            )
        })?;
        if k < 3 {
            return Err(err(
                ErrorKind::TooFewCorners,
                format!("a face with {k} corners (at least 3 needed)"),
            ));
        }
        corners.clear();
        for c in 0..k {
            let Some(tok) = toks.next() else {
                return Err(err(
                    ErrorKind::Syntax,
                    format!("{k} corners declared, {c} found"),
                ));
            };
            let i = text::parse_i64(tok).ok_or_else(|| {
                err(
                    ErrorKind::BadNumber,
                    format!("{} is not an index", text::show(tok)),
                )
            })?;
            match u32::try_from(i)
                .ok()
                .filter(|&i| (i as usize) < vertex_count)
            {
                Some(i) => corners.push(i),
                None => {
                    return Err(err(
                        ErrorKind::IndexOutOfRange,
                        format!("vertex index {i} out of range ({vertex_count} vertices)"),
                    ));
                }
            }
        }
        if toks.next().is_some() {
            extra_face_values += 1;
        }
        tri.polygon(&corners).map_err(|v| {
            err(
                ErrorKind::RepeatedCorner,
                format!("the face uses vertex {v} twice"),
            )
        })?;
    }
    if let Some((n, line)) = next_content(&mut comments) {
        return Err(ParseError::line(
            ErrorKind::Syntax,
            n,
            format!(
                "data after the last face: {} (do the header counts match?)",
                text::show(line.trim_ascii())
            ),
        ));
    }
    let (faces, _, tri_note) = tri.finish();
    notes.extend(tri_note);
    if extra_vertex_values > 0 {
        notes.push(format!(
            "{extra_vertex_values} vertices have values after x y z (colours, normals or texture coordinates): not carried"
        ));
    }
    if extra_face_values > 0 {
        notes.push(format!(
            "{extra_face_values} faces have values after their indices (colours): not carried"
        ));
    }
    Ok(Parsed {
        positions,
        faces,
        attributes: Attributes {
            comments,
            ..Attributes::default()
        },
        format: Format::Off,
        notes,
    })
}

/// The parts of an OFF file: the counts and the faces, which do not depend on the positions,
/// around the vertex lines ([`vertices`]).
pub(crate) fn layout(vertex_count: usize, faces: &[[u32; 3]]) -> Vec<Part> {
    let head = format!("OFF\n{vertex_count} {} 0\n", faces.len());
    let mut lines = Vec::with_capacity(faces.len() * 24);
    for [a, b, c] in faces {
        let _ = writeln!(lines, "3 {a} {b} {c}");
    }
    vec![
        Part::Fixed(head.into_bytes().into()),
        Part::Vertices,
        Part::Fixed(lines.into()),
    ]
}

/// The vertex lines of a frame.
pub(crate) fn vertices(out: &mut Vec<u8>, positions: &[DVec3]) {
    for p in positions {
        for (k, x) in p.to_array().into_iter().enumerate() {
            if k > 0 {
                out.push(b' ');
            }
            let _ = text::write_f64(out, x);
        }
        out.push(b'\n');
    }
}
