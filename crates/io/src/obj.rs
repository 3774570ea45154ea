//! Wavefront OBJ: reader and writer.

use crate::attributes::{Attributes, NormalCorners, ObjStatement, TexCoords};
use crate::encode::Part;
use crate::error::{ErrorKind, ParseError, ParseResult};
use crate::text::{self, Lines};
use crate::{Format, Parsed, fan_note};
use psi_mesh::DVec3;
use std::io::Write;

/// One corner of a face: vertex, texture-coordinate and normal indices (0-based, resolved).
#[derive(Clone, Copy)]
struct Corner {
    v: u32,
    vt: Option<u32>,
    vn: Option<u32>,
}

/// An index that pointed past what had been read when its face was read; checked at the end.
struct Forward {
    line: u64,
    what: &'static str,
    index: u32,
}

/// Strips a `#` comment (at the start of the line or after white space).
fn strip_comment(line: &[u8]) -> &[u8] {
    let mut prev_space = true;
    for (i, &b) in line.iter().enumerate() {
        if b == b'#' && prev_space {
            return line.get(..i).unwrap_or_default();
        }
        prev_space = b.is_ascii_whitespace();
    }
    line
}

fn trim(bytes: &[u8]) -> &[u8] {
    bytes.trim_ascii()
}

pub(crate) fn parse(data: &[u8]) -> ParseResult<Parsed> {
    let mut positions: Vec<DVec3> = Vec::new();
    let mut colors: Vec<[f64; 3]> = Vec::new();
    let mut texcoords: Vec<[f64; 3]> = Vec::new();
    let mut tc_dim = 0usize;
    let mut normal_count = 0usize;
    let mut faces: Vec<[u32; 3]> = Vec::new();
    let mut tc_corners: Vec<Option<[u32; 3]>> = Vec::new();
    let mut n_corners: Vec<Option<[u32; 3]>> = Vec::new();
    let mut any_n_face = false;
    let mut any_tc_face = false;
    let mut statements = Vec::new();
    let mut comments = Vec::new();
    let mut header_done = false;
    let mut forward: Vec<Forward> = Vec::new();
    let mut polygons_split = 0usize;
    let mut w_ignored = 0usize;
    let mut extra_ignored = 0usize;
    let mut skipped: Vec<(String, usize, u64)> = Vec::new();
    let mut corners: Vec<Corner> = Vec::new();

    for (line_no, raw) in Lines::new(data, 1) {
        let stripped = trim(raw);
        if stripped.is_empty() {
            continue;
        }
        if let Some(comment) = stripped.strip_prefix(b"#") {
            if !header_done {
                let c = String::from_utf8_lossy(comment);
                let c = c.strip_prefix(' ').unwrap_or(&c).trim_end();
                comments.push(c.to_owned());
            }
            continue;
        }
        header_done = true;
        let line = trim(strip_comment(stripped));
        let mut toks = text::tokens(line);
        let Some(keyword) = toks.next() else { continue };
        let err = |kind: ErrorKind, msg: String| ParseError::line(kind, line_no, msg);
        let number = |tok: &[u8], what: &str| {
            text::parse_f64(tok).ok_or_else(|| {
                err(
                    ErrorKind::BadNumber,
                    format!("{what}: {} is not a number", text::show(tok)),
                )
            })
        };
        match keyword {
            b"v" => {
                let what = format!("vertex {}", positions.len() + 1);
                let mut values = [0.0f64; 6];
                let mut n = 0usize;
                for tok in toks {
                    if let Some(slot) = values.get_mut(n) {
                        *slot = number(tok, &what)?;
                    } else {
                        number(tok, &what)?;
                    }
                    n += 1;
                }
                if n < 3 {
                    let axis = ["x", "y", "z"].get(n).copied().unwrap_or("z");
                    return Err(err(
                        ErrorKind::MissingCoordinate,
                        format!("{what}: no {axis} coordinate"),
                    ));
                }
                let [x, y, z, r, g, b] = values;
                let p = DVec3::new(x, y, z);
                if !p.is_finite() {
                    return Err(err(
                        ErrorKind::NonFinite,
                        format!("{what}: non-finite coordinate ({x}, {y}, {z})"),
                    ));
                }
                if u32::try_from(positions.len() + 1).is_err() {
                    return Err(err(
                        ErrorKind::CountTooLarge,
                        "more vertices than 32-bit indices can address".into(),
                    ));
                }
                positions.push(p);
                match n {
                    3 => {}
                    4 | 5 => w_ignored += 1,
                    _ => {
                        if n > 6 {
                            extra_ignored += 1;
                        }
                        // Colours are kept only if every vertex has them (checked below).
                        if colors.len() + 1 == positions.len() {
                            colors.push([r, g, b]);
                        }
                    }
                }
            }
            b"vt" => {
                let what = format!("texture coordinate {}", texcoords.len() + 1);
                let mut uvw = [0.0f64; 3];
                let mut n = 0usize;
                for tok in toks {
                    let x = number(tok, &what)?;
                    if let Some(slot) = uvw.get_mut(n) {
                        *slot = x;
                    }
                    n += 1;
                }
                if n == 0 {
                    return Err(err(ErrorKind::Syntax, format!("{what}: no values")));
                }
                tc_dim = tc_dim.max(n.min(3));
                texcoords.push(uvw);
            }
            b"vn" => {
                let what = format!("normal {}", normal_count + 1);
                let mut n = 0usize;
                for tok in toks {
                    number(tok, &what)?;
                    n += 1;
                }
                if n < 3 {
                    return Err(err(
                        ErrorKind::Syntax,
                        format!("{what}: {n} values (3 needed)"),
                    ));
                }
                normal_count += 1;
            }
            b"f" => {
                corners.clear();
                for tok in toks {
                    corners.push(parse_corner(
                        tok,
                        line_no,
                        [positions.len(), texcoords.len(), normal_count],
                        &mut forward,
                    )?);
                }
                if corners.len() < 3 {
                    return Err(err(
                        ErrorKind::TooFewCorners,
                        format!("a face with {} corners (at least 3 needed)", corners.len()),
                    ));
                }
                let with_tc = corners.iter().filter(|c| c.vt.is_some()).count();
                let with_n = corners.iter().filter(|c| c.vn.is_some()).count();
                if (with_tc != 0 && with_tc != corners.len())
                    || (with_n != 0 && with_n != corners.len())
                {
                    return Err(err(
                        ErrorKind::Syntax,
                        "the corners of this face mix forms (v, v/vt, v//vn, v/vt/vn)".into(),
                    ));
                }
                if corners.len() > 3 {
                    polygons_split += 1;
                }
                let Some(&first) = corners.first() else {
                    continue;
                };
                for pair in corners.get(1..).unwrap_or_default().windows(2) {
                    let [b, c] = pair else { continue };
                    let tri = [first.v, b.v, c.v];
                    if let Some(v) = repeated(tri) {
                        return Err(err(
                            ErrorKind::RepeatedCorner,
                            format!("the face uses vertex {} twice", u64::from(v) + 1),
                        ));
                    }
                    faces.push(tri);
                    let tc = match (first.vt, b.vt, c.vt) {
                        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                        _ => None,
                    };
                    any_tc_face |= tc.is_some();
                    tc_corners.push(tc);
                    let nc = match (first.vn, b.vn, c.vn) {
                        (Some(a), Some(b), Some(c)) => Some([a, b, c]),
                        _ => None,
                    };
                    any_n_face |= nc.is_some();
                    n_corners.push(nc);
                }
            }
            b"o" | b"g" | b"s" | b"usemtl" | b"mtllib" => {
                statements.push(ObjStatement {
                    before_face: faces.len(),
                    text: String::from_utf8_lossy(line).into_owned(),
                });
            }
            k if k.iter().all(|b| b.is_ascii_alphabetic() || *b == b'_') => {
                let k = String::from_utf8_lossy(k).into_owned();
                match skipped.iter_mut().find(|(name, _, _)| *name == k) {
                    Some(entry) => entry.1 += 1,
                    None => skipped.push((k, 1, line_no)),
                }
            }
            k => {
                return Err(err(
                    ErrorKind::Syntax,
                    format!("{} is not an OBJ statement", text::show(k)),
                ));
            }
        }
    }

    for f in &forward {
        let count = match f.what {
            "vertex" => positions.len(),
            "texture coordinate" => texcoords.len(),
            _ => normal_count,
        };
        if f.index as usize >= count {
            return Err(ParseError::line(
                ErrorKind::IndexOutOfRange,
                f.line,
                format!(
                    "{} index {} out of range (the file has {count})",
                    f.what,
                    u64::from(f.index) + 1
                ),
            ));
        }
    }
    if positions.is_empty() {
        return Err(ParseError::new(
            ErrorKind::Empty,
            "no vertex ('v' line) in the file",
        ));
    }

    let mut notes = Vec::new();
    notes.extend(fan_note(polygons_split, faces.len()));
    if normal_count > 0 && !any_n_face {
        notes.push(format!(
            "{normal_count} normals ('vn') that no face uses: no normals are written"
        ));
    }
    if w_ignored > 0 {
        notes.push(format!(
            "{w_ignored} vertices have a 4th (w) value: ignored"
        ));
    }
    if extra_ignored > 0 {
        notes.push(format!(
            "{extra_ignored} vertices have more than 6 values: extras ignored"
        ));
    }
    let vertex_colors = if colors.len() == positions.len() {
        Some(colors)
    } else {
        if !colors.is_empty() {
            notes.push(format!(
                "only {} of {} vertices have colours: colours not carried",
                colors.len(),
                positions.len()
            ));
        }
        None
    };
    for (k, n, line) in skipped {
        notes.push(format!(
            "{n} '{k}' statements skipped (first on line {line})"
        ));
    }
    let texcoords = (!texcoords.is_empty() || any_tc_face).then(|| {
        let dim = tc_dim.max(1);
        TexCoords {
            dim,
            values: texcoords
                .iter()
                .flat_map(|t| t.iter().take(dim).copied())
                .collect(),
            corners: tc_corners,
        }
    });
    Ok(Parsed {
        positions,
        faces,
        attributes: Attributes {
            has_normals: any_n_face,
            normal_corners: any_n_face.then_some(NormalCorners {
                count: normal_count,
                corners: n_corners,
            }),
            texcoords,
            vertex_colors,
            obj_statements: statements,
            comments,
            ..Attributes::default()
        },
        format: Format::Obj,
        notes,
    })
}

fn repeated([a, b, c]: [u32; 3]) -> Option<u32> {
    if a == b || a == c {
        Some(a)
    } else if b == c {
        Some(b)
    } else {
        None
    }
}

/// Parses `v`, `v/vt`, `v//vn` or `v/vt/vn`; `counts` are the vertex, texture-coordinate and
/// normal counts read so far (negative indices count back from them).
fn parse_corner(
    tok: &[u8],
    line: u64,
    counts: [usize; 3],
    forward: &mut Vec<Forward>,
) -> ParseResult<Corner> {
    let err = |kind: ErrorKind, msg: String| ParseError::line(kind, line, msg);
    let mut parts = tok.split(|&b| b == b'/');
    let mut out = [None; 3];
    const WHAT: [&str; 3] = ["vertex", "texture coordinate", "normal"];
    for (k, slot) in out.iter_mut().enumerate() {
        let Some(part) = parts.next() else { break };
        if part.is_empty() {
            if k == 0 {
                return Err(err(
                    ErrorKind::Syntax,
                    format!("corner {} has no vertex index", text::show(tok)),
                ));
            }
            continue;
        }
        let what = WHAT.get(k).copied().unwrap_or("normal");
        let count = counts.get(k).copied().unwrap_or(0);
        let raw = text::parse_i64(part).ok_or_else(|| {
            err(
                ErrorKind::BadNumber,
                format!(
                    "corner {}: {} is not an index",
                    text::show(tok),
                    text::show(part)
                ),
            )
        })?;
        let index = if raw > 0 {
            let i = u32::try_from(raw - 1).map_err(|_| {
                err(
                    ErrorKind::IndexOutOfRange,
                    format!("{what} index {raw} out of range"),
                )
            })?;
            if i as usize >= count {
                forward.push(Forward {
                    line,
                    what,
                    index: i,
                });
            }
            i
        } else if raw < 0 {
            let back = usize::try_from(raw.unsigned_abs()).unwrap_or(usize::MAX);
            let i = count.checked_sub(back).ok_or_else(|| {
                err(
                    ErrorKind::IndexOutOfRange,
                    format!("relative {what} index {raw}, but only {count} precede it"),
                )
            })?;
            u32::try_from(i).map_err(|_| {
                err(
                    ErrorKind::IndexOutOfRange,
                    format!("{what} index {raw} out of range"),
                )
            })?
        } else {
            return Err(err(
                ErrorKind::IndexOutOfRange,
                format!("{what} index 0 (OBJ indices start at 1)"),
            ));
        };
        *slot = Some(index);
    }
    if parts.next().is_some() {
        return Err(err(
            ErrorKind::Syntax,
            format!("corner {} has more than three parts", text::show(tok)),
        ));
    }
    let [v, vt, vn] = out;
    let Some(v) = v else {
        return Err(err(
            ErrorKind::Syntax,
            format!("corner {} has no vertex index", text::show(tok)),
        ));
    };
    Ok(Corner { v, vt, vn })
}

/// The parts of an OBJ file (with recomputed normals when `normals`): the header comments,
/// the texture coordinates and the faces with their statements, which do not depend on the
/// positions, around the `v` lines ([`vertices`]) and the `vn` lines ([`normals`]). Inputs were
/// checked by the caller.
pub(crate) fn layout(faces: &[[u32; 3]], normals: bool, attributes: &Attributes) -> Vec<Part> {
    let mut comments = Vec::new();
    for c in &attributes.comments {
        let _ = writeln!(comments, "# {}", c.replace('\n', " "));
    }
    // Texture coordinates: the OBJ table, or PLY per-vertex UVs.
    let vertex_uvs = match &attributes.texcoords {
        Some(_) => None,
        None => attributes.vertex_uvs(),
    };
    let mut vt = Vec::new();
    if let Some(tc) = &attributes.texcoords {
        for entry in tc.values.chunks(tc.dim.max(1)) {
            vt.extend_from_slice(b"vt");
            for &x in entry {
                vt.push(b' ');
                let _ = text::write_f64(&mut vt, x);
            }
            vt.push(b'\n');
        }
    } else if let Some(uvs) = &vertex_uvs {
        for [u, v] in uvs {
            vt.extend_from_slice(b"vt ");
            let _ = text::write_f64(&mut vt, *u);
            vt.push(b' ');
            let _ = text::write_f64(&mut vt, *v);
            vt.push(b'\n');
        }
    }
    let layout = attributes.normal_corners.as_ref();
    let mut f_lines = Vec::with_capacity(faces.len() * 24);
    let mut statements = attributes.obj_statements.iter().peekable();
    for (f, tri) in faces.iter().enumerate() {
        while let Some(s) = statements.next_if(|s| s.before_face <= f) {
            let _ = writeln!(f_lines, "{}", s.text);
        }
        let tc = match (&attributes.texcoords, &vertex_uvs) {
            (Some(tc), _) => tc.corners.get(f).copied().flatten(),
            (None, Some(_)) => Some(*tri),
            (None, None) => None,
        };
        let nc = match layout {
            Some(nc) => nc.corners.get(f).copied().flatten(),
            None if normals => Some(*tri),
            None => None,
        };
        f_lines.push(b'f');
        for (k, &v) in tri.iter().enumerate() {
            let v = u64::from(v) + 1;
            let t = tc.and_then(|t| t.get(k).copied()).map(|t| u64::from(t) + 1);
            let n = nc.and_then(|n| n.get(k).copied()).map(|n| u64::from(n) + 1);
            let _ = match (t, n) {
                (Some(t), Some(n)) => write!(f_lines, " {v}/{t}/{n}"),
                (Some(t), None) => write!(f_lines, " {v}/{t}"),
                (None, Some(n)) => write!(f_lines, " {v}//{n}"),
                (None, None) => write!(f_lines, " {v}"),
            };
        }
        f_lines.push(b'\n');
    }
    for s in statements {
        let _ = writeln!(f_lines, "{}", s.text);
    }
    let mut parts = vec![
        Part::Fixed(comments.into()),
        Part::Vertices,
        Part::Fixed(vt.into()),
    ];
    if normals {
        parts.push(Part::Normals);
    }
    parts.push(Part::Fixed(f_lines.into()));
    parts
}

/// The `v` lines of a frame (with the reference's colours).
pub(crate) fn vertices(out: &mut Vec<u8>, positions: &[DVec3], attributes: &Attributes) {
    let colors = attributes.vertex_colors.as_deref();
    for (i, p) in positions.iter().enumerate() {
        out.push(b'v');
        for x in p.to_array() {
            out.push(b' ');
            let _ = text::write_f64(out, x);
        }
        if let Some(c) = colors.and_then(|c| c.get(i)) {
            for &x in c {
                out.push(b' ');
                let _ = text::write_f64(out, x);
            }
        }
        out.push(b'\n');
    }
}

/// The `vn` lines of a frame.
pub(crate) fn normals(out: &mut Vec<u8>, normals: &[DVec3]) {
    for n in normals {
        out.extend_from_slice(b"vn");
        for x in n.to_array() {
            out.push(b' ');
            let _ = text::write_f64(out, x);
        }
        out.push(b'\n');
    }
}

/// One unit normal per `vn` entry of the layout: the normalised sum of `(b − a) × (c − a)` of
/// the triangles whose corners use it (the weighting of [`psi_mesh::vertex_normals`]); the zero
/// vector for an entry no triangle uses. Inputs were checked by the caller.
pub(crate) fn layout_normals(
    positions: &[DVec3],
    faces: &[[u32; 3]],
    layout: &NormalCorners,
) -> Vec<DVec3> {
    let mut sums = vec![DVec3::ZERO; layout.count];
    let at = |i: u32| positions.get(i as usize).copied().unwrap_or(DVec3::ZERO);
    for (tri, corners) in faces.iter().zip(&layout.corners) {
        let Some(corners) = corners else { continue };
        let [a, b, c] = tri.map(at);
        let n = (b - a).cross(c - a);
        for &k in corners {
            if let Some(s) = sums.get_mut(k as usize) {
                *s += n;
            }
        }
    }
    sums.iter().map(|s| s.normalize_or_zero()).collect()
}
