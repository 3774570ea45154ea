//! A tiny 5 × 7 bitmap font for the labels of the contact sheet (`t = 0.25`).

/// Glyph width in font pixels.
pub(crate) const GLYPH_W: usize = 5;
/// Glyph height in font pixels.
pub(crate) const GLYPH_H: usize = 7;
/// Horizontal distance between the starts of two glyphs (one blank column between them).
const ADVANCE: usize = GLYPH_W + 1;

/// The characters the font can draw.
#[cfg(test)]
const CHARSET: &str = "0123456789.=t- ";

/// The rows of a glyph, top first; bit 4 is the leftmost column. `None` for a character
/// outside the font (it is drawn as a blank).
fn glyph(c: char) -> Option<[u8; GLYPH_H]> {
    Some(match c {
        '0' => [
            0b01110, 0b10001, 0b10011, 0b10101, 0b11001, 0b10001, 0b01110,
        ],
        '1' => [
            0b00100, 0b01100, 0b00100, 0b00100, 0b00100, 0b00100, 0b01110,
        ],
        '2' => [
            0b01110, 0b10001, 0b00001, 0b00010, 0b00100, 0b01000, 0b11111,
        ],
        '3' => [
            0b11111, 0b00010, 0b00100, 0b00010, 0b00001, 0b10001, 0b01110,
        ],
        '4' => [
            0b00010, 0b00110, 0b01010, 0b10010, 0b11111, 0b00010, 0b00010,
        ],
        '5' => [
            0b11111, 0b10000, 0b11110, 0b00001, 0b00001, 0b10001, 0b01110,
        ],
        '6' => [
            0b00110, 0b01000, 0b10000, 0b11110, 0b10001, 0b10001, 0b01110,
        ],
        '7' => [
            0b11111, 0b00001, 0b00010, 0b00100, 0b01000, 0b01000, 0b01000,
        ],
        '8' => [
            0b01110, 0b10001, 0b10001, 0b01110, 0b10001, 0b10001, 0b01110,
        ],
        '9' => [
            0b01110, 0b10001, 0b10001, 0b01111, 0b00001, 0b00010, 0b01100,
        ],
        '.' => [0, 0, 0, 0, 0, 0b01100, 0b01100],
        '=' => [0, 0, 0b11111, 0, 0b11111, 0, 0],
        't' => [
            0b00100, 0b00100, 0b11111, 0b00100, 0b00100, 0b00101, 0b00010,
        ],
        '-' => [0, 0, 0, 0b11111, 0, 0, 0],
        ' ' => [0; GLYPH_H],
        _ => return None,
    })
}

/// Width in image pixels of `text` drawn at `scale` (no trailing blank column).
pub(crate) fn text_width(text: &str, scale: usize) -> usize {
    (text.chars().count() * ADVANCE).saturating_sub(1) * scale
}

/// Draws `text` into an RGBA8 image `width` pixels wide with its top-left corner at `(x, y)`,
/// each font pixel a `scale × scale` square of `color`. Whatever falls outside the image is
/// clipped.
pub(crate) fn draw_text(
    image: &mut [u8],
    width: usize,
    (x, y): (usize, usize),
    text: &str,
    scale: usize,
    color: [u8; 4],
) {
    let height = image.len() / (4 * width);
    for (k, c) in text.chars().enumerate() {
        let Some(rows) = glyph(c) else { continue };
        for (gy, bits) in rows.iter().enumerate() {
            for gx in 0..GLYPH_W {
                if bits >> (GLYPH_W - 1 - gx) & 1 == 0 {
                    continue;
                }
                let left = x + (k * ADVANCE + gx) * scale;
                let top = y + gy * scale;
                for py in top..(top + scale).min(height) {
                    for px in left..(left + scale).min(width) {
                        let i = 4 * (py * width + px);
                        image[i..i + 4].copy_from_slice(&color);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const WHITE: [u8; 4] = [255; 4];

    fn lit(image: &[u8]) -> Vec<bool> {
        image.chunks_exact(4).map(|p| p[3] != 0).collect()
    }

    #[test]
    fn every_glyph_renders_and_is_distinct() {
        let mut seen = Vec::new();
        for c in CHARSET.chars() {
            let mut image = vec![0u8; 4 * GLYPH_W * GLYPH_H];
            draw_text(&mut image, GLYPH_W, (0, 0), &c.to_string(), 1, WHITE);
            let on = lit(&image);
            let count = on.iter().filter(|&&b| b).count();
            let rows = glyph(c).unwrap();
            let expected: u32 = rows.iter().map(|r| r.count_ones()).sum();
            assert_eq!(count, expected as usize, "{c:?}");
            assert_eq!(count == 0, c == ' ', "{c:?}");
            assert!(rows.iter().all(|&r| r < 1 << GLYPH_W), "{c:?} is too wide");
            assert!(!seen.contains(&on), "{c:?} looks like another glyph");
            seen.push(on);
        }
        assert_eq!(glyph('x'), None);
    }

    #[test]
    fn scales_places_and_clips() {
        // "1" at scale 2: its top row is one lit font pixel in column 2, so image pixels
        // x = 4..6, y = 0..2 relative to the origin.
        let (w, h) = (20, 20);
        let mut image = vec![0u8; 4 * w * h];
        draw_text(&mut image, w, (3, 5), "1", 2, WHITE);
        let on = lit(&image);
        let at = |x: usize, y: usize| on[y * w + x];
        assert!(at(7, 5) && at(8, 6) && !at(6, 5) && !at(9, 5));
        assert_eq!(on.iter().filter(|&&b| b).count(), 10 * 4);
        assert_eq!(text_width("t = 1", 2), (5 * 6 - 1) * 2);
        // Text running off the right and bottom edges is clipped, not wrapped.
        let mut small = vec![0u8; 4 * 8 * 8];
        draw_text(&mut small, 8, (4, 4), "88", 3, WHITE);
        assert!(lit(&small).iter().any(|&b| b));
    }
}
