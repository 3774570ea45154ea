//! Small helpers shared by the text formats: lines with numbers, tokens, numbers out and in.

use std::io::{self, Write};

/// Lines of a byte buffer with their 1-based numbers; `\n` or `\r\n` endings.
pub(crate) struct Lines<'a> {
    data: &'a [u8],
    pos: usize,
    line: u64,
}

impl<'a> Lines<'a> {
    /// Lines of `data`, the first of which is number `first_line`.
    pub fn new(data: &'a [u8], first_line: u64) -> Self {
        Self {
            data,
            pos: 0,
            line: first_line.saturating_sub(1),
        }
    }

    /// Number of the last line returned (0 before the first).
    pub fn last_line(&self) -> u64 {
        self.line
    }

    /// The next line that holds anything but whitespace, with its number.
    pub fn next_nonblank(&mut self) -> Option<(u64, &'a [u8])> {
        loop {
            let (n, line) = self.next()?;
            if line.iter().any(|b| !b.is_ascii_whitespace()) {
                return Some((n, line));
            }
        }
    }
}

impl<'a> Iterator for Lines<'a> {
    type Item = (u64, &'a [u8]);

    fn next(&mut self) -> Option<Self::Item> {
        let rest = self.data.get(self.pos..)?;
        if rest.is_empty() {
            return None;
        }
        let (line, advance) = match rest.iter().position(|&b| b == b'\n') {
            Some(i) => (rest.get(..i).unwrap_or_default(), i + 1),
            None => (rest, rest.len()),
        };
        self.pos += advance;
        self.line += 1;
        let line = line.strip_suffix(b"\r").unwrap_or(line);
        Some((self.line, line))
    }
}

/// Whitespace-separated tokens of a line.
pub(crate) fn tokens(line: &[u8]) -> Tokens<'_> {
    Tokens { rest: line }
}

/// The tokens of a line ([`tokens`]).
#[derive(Debug, Clone, Default)]
pub(crate) struct Tokens<'a> {
    rest: &'a [u8],
}

impl<'a> Iterator for Tokens<'a> {
    type Item = &'a [u8];

    fn next(&mut self) -> Option<&'a [u8]> {
        let start = self.rest.iter().position(|b| !b.is_ascii_whitespace())?;
        let rest = self.rest.get(start..).unwrap_or_default();
        let end = rest
            .iter()
            .position(|b| b.is_ascii_whitespace())
            .unwrap_or(rest.len());
        let (token, tail) = rest.split_at(end);
        self.rest = tail;
        Some(token)
    }
}

/// A token for an error message: quoted, lossy, at most 40 characters.
pub(crate) fn show(token: &[u8]) -> String {
    let s = String::from_utf8_lossy(token);
    if s.chars().count() > 40 {
        format!("\"{}…\"", s.chars().take(40).collect::<String>())
    } else {
        format!("\"{s}\"")
    }
}

/// Parses a floating-point token (`1`, `-2.5e-3`, `inf`, `nan`, …).
pub(crate) fn parse_f64(token: &[u8]) -> Option<f64> {
    std::str::from_utf8(token).ok()?.parse().ok()
}

/// Parses a single-precision token directly (no double rounding through `f64`).
pub(crate) fn parse_f32(token: &[u8]) -> Option<f32> {
    std::str::from_utf8(token).ok()?.parse().ok()
}

/// Parses an integer token.
pub(crate) fn parse_i64(token: &[u8]) -> Option<i64> {
    std::str::from_utf8(token).ok()?.parse().ok()
}

/// Writes `x` so that it reads back bit for bit: shortest digits, exponent form only for very
/// large or small magnitudes.
pub(crate) fn write_f64(w: &mut dyn Write, x: f64) -> io::Result<()> {
    let a = x.abs();
    if a != 0.0 && a.is_finite() && !(1e-5..1e16).contains(&a) {
        write!(w, "{x:e}")
    } else {
        write!(w, "{x}")
    }
}

/// [`write_f64`] for single precision.
pub(crate) fn write_f32(w: &mut dyn Write, x: f32) -> io::Result<()> {
    let a = x.abs();
    if a != 0.0 && a.is_finite() && !(1e-5..1e16).contains(&a) {
        write!(w, "{x:e}")
    } else {
        write!(w, "{x}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_number_and_strip_cr() {
        let v: Vec<_> = Lines::new(b"a\r\n\nb", 5).collect();
        assert_eq!(v, vec![(5, &b"a"[..]), (6, &b""[..]), (7, &b"b"[..])]);
        let mut l = Lines::new(b"\n  \nx\n", 1);
        assert_eq!(l.next_nonblank(), Some((3, &b"x"[..])));
        assert_eq!(l.next_nonblank(), None);
    }

    #[test]
    fn floats_round_trip() {
        for x in [0.1, -1e-300, 1e300, 123456.789, 5e-324, -0.0, 1.0 / 3.0] {
            let mut s = Vec::new();
            write_f64(&mut s, x).unwrap();
            assert_eq!(parse_f64(&s).unwrap().to_bits(), x.to_bits(), "{x}");
        }
        for x in [0.1f32, 1e-40, 3.4e38, 1.0 / 3.0] {
            let mut s = Vec::new();
            write_f32(&mut s, x).unwrap();
            assert_eq!(parse_f32(&s).unwrap().to_bits(), x.to_bits(), "{x}");
        }
    }
}
