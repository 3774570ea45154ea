//! Numbers and strings for the text formats.

/// Appends `x` with the shortest digits that read back as the same `f32` (ryu: `0.1`, `1.0`,
/// `1e-7`, `3.4028235e38`), the form USD's text parser and JSON readers accept. `x` must be
/// finite (the writers check every value before).
pub(crate) fn push_f32(out: &mut Vec<u8>, x: f32) {
    debug_assert!(x.is_finite());
    out.extend_from_slice(ryu::Buffer::new().format_finite(x).as_bytes());
}

/// Appends `x` with the shortest digits that read back as the same `f64`.
pub(crate) fn push_f64(out: &mut Vec<u8>, x: f64) {
    debug_assert!(x.is_finite());
    out.extend_from_slice(ryu::Buffer::new().format_finite(x).as_bytes());
}

/// Appends `(a, b, …)`.
pub(crate) fn push_tuple(out: &mut Vec<u8>, values: &[f32]) {
    out.push(b'(');
    for (i, &x) in values.iter().enumerate() {
        if i > 0 {
            out.extend_from_slice(b", ");
        }
        push_f32(out, x);
    }
    out.push(b')');
}

/// `s` as a double-quoted string of USD's text format (and of C): backslash escapes for the
/// quote, the backslash and control characters; other characters as they are (the format is
/// UTF-8).
pub(crate) fn quoted(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            '\n' => out.push_str("\\n"),
            '\t' => out.push_str("\\t"),
            c if (c as u32) < 0x20 || c == '\u{7f}' => {
                out.push_str(&format!("\\x{:02x}", c as u32));
            }
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

/// `s` made a valid USD prim name (an identifier: an ASCII letter or `_`, then letters, digits
/// and `_`): every other character becomes `_`, a leading digit gets a `_` before it, and an
/// empty name becomes `psi`.
pub(crate) fn identifier(s: &str) -> String {
    let mut out: String = s
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect();
    if out.is_empty() {
        out.push_str("psi");
    } else if out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn floats_read_back_exactly() {
        let values = [
            0.1f32,
            1.0,
            -0.0,
            1e-7,
            1e-45,
            3.4028235e38,
            123456790.0,
            1.0 / 3.0,
            -2.5e-3,
        ];
        for x in values {
            let mut s = Vec::new();
            push_f32(&mut s, x);
            let text = String::from_utf8(s).unwrap();
            assert_eq!(
                text.parse::<f32>().unwrap().to_bits(),
                x.to_bits(),
                "{text}"
            );
        }
        let mut s = Vec::new();
        push_tuple(&mut s, &[1.0, 0.5, 1e-7]);
        assert_eq!(s, b"(1.0, 0.5, 1e-7)");
    }

    #[test]
    fn strings_and_names() {
        assert_eq!(quoted("a \"b\"\\\n\u{1}é"), r#""a \"b\"\\\n\x01é""#);
        assert_eq!(identifier("heads-blend v2"), "heads_blend_v2");
        assert_eq!(identifier("2pose"), "_2pose");
        assert_eq!(identifier(""), "psi");
        assert_eq!(identifier("tête"), "t_te");
    }
}
