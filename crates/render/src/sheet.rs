//! The contact sheet: evenly spaced frames in a grid, each labelled with its `t`.

use crate::font::{GLYPH_H, draw_text, text_width};

/// Colour of the label text.
const LABEL_TEXT: [u8; 4] = [255, 255, 255, 255];
/// Colour of the box behind a label, so that it reads on any background.
const LABEL_BOX: [u8; 4] = [32, 32, 32, 255];

/// Indices of `tiles` evenly spaced frames out of `frame_count`, always including the first and
/// the last; every frame when `tiles ≥ frame_count`. Increasing and distinct; empty when either
/// count is 0.
pub fn sheet_picks(frame_count: usize, tiles: usize) -> Vec<usize> {
    match (frame_count, tiles) {
        (0, _) | (_, 0) => Vec::new(),
        (_, 1) => vec![0],
        _ if tiles >= frame_count => (0..frame_count).collect(),
        _ => {
            let (span, gaps) = (frame_count - 1, tiles - 1);
            (0..tiles).map(|i| (i * span + gaps / 2) / gaps).collect()
        }
    }
}

/// The label of a tile: `t = ` and `t` with at least two and at most three decimals
/// (`t = 0.25`, `t = 0.50`, `t = 0.333`, `t = 1.00`).
pub fn format_t(t: f64) -> String {
    // `+ 0.0` turns −0 into 0.
    let mut s = format!("{:.3}", t + 0.0);
    if s.ends_with('0') {
        s.pop();
    }
    format!("t = {s}")
}

/// Lays out RGBA8 images of `width × height` pixels (as from [`crate::to_srgb8`]) in a grid of
/// `columns` (fewer when there are fewer images), left to right then top to bottom, and labels
/// each tile with [`format_t`] of its `t` in its top-left corner (white on a dark box, scaled
/// with the tile). Returns the sheet's width, height and RGBA8 pixels; cells past the last image
/// are transparent.
///
/// # Panics
/// If `frames` is empty, `columns`, `width` or `height` is 0, or an image is not
/// `width × height × 4` bytes.
pub fn contact_sheet(
    frames: &[(f64, Vec<u8>)],
    width: u32,
    height: u32,
    columns: u32,
) -> (u32, u32, Vec<u8>) {
    assert!(
        !frames.is_empty(),
        "a contact sheet needs at least one frame"
    );
    assert!(
        columns > 0 && width > 0 && height > 0,
        "a contact sheet needs at least one column of non-empty tiles"
    );
    let (tw, th) = (width as usize, height as usize);
    let cols = (columns as usize).min(frames.len());
    let rows = frames.len().div_ceil(cols);
    let sheet_w = cols * tw;
    let mut sheet = vec![0u8; sheet_w * rows * th * 4];
    let scale = (tw.min(th) / 128).max(1);
    for (k, (t, image)) in frames.iter().enumerate() {
        assert_eq!(
            image.len(),
            tw * th * 4,
            "frame {k} is not {width} × {height} RGBA8"
        );
        let (x0, y0) = ((k % cols) * tw, (k / cols) * th);
        for (y, row) in image.chunks_exact(tw * 4).enumerate() {
            let start = ((y0 + y) * sheet_w + x0) * 4;
            sheet[start..start + tw * 4].copy_from_slice(row);
        }
        let label = format_t(*t);
        let (bw, bh) = (
            (text_width(&label, scale) + 4 * scale).min(tw),
            ((GLYPH_H + 4) * scale).min(th),
        );
        for y in y0..y0 + bh {
            let start = (y * sheet_w + x0) * 4;
            for px in sheet[start..start + bw * 4].chunks_exact_mut(4) {
                px.copy_from_slice(&LABEL_BOX);
            }
        }
        let mut tile = vec![0u8; bw * bh * 4];
        draw_text(
            &mut tile,
            bw,
            (2 * scale, 2 * scale),
            &label,
            scale,
            LABEL_TEXT,
        );
        for (y, row) in tile.chunks_exact(bw * 4).enumerate() {
            let start = ((y0 + y) * sheet_w + x0) * 4;
            for (dst, src) in sheet[start..start + bw * 4]
                .chunks_exact_mut(4)
                .zip(row.chunks_exact(4))
            {
                if src[3] != 0 {
                    dst.copy_from_slice(src);
                }
            }
        }
    }
    (sheet_w as u32, (rows * th) as u32, sheet)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn picks_are_even_and_keep_both_ends() {
        assert_eq!(sheet_picks(11, 6), [0, 2, 4, 6, 8, 10]);
        assert_eq!(sheet_picks(10, 4), [0, 3, 6, 9]);
        assert_eq!(sheet_picks(100, 3), [0, 50, 99]);
        assert_eq!(sheet_picks(3, 8), [0, 1, 2]);
        assert_eq!(sheet_picks(5, 1), [0]);
        assert!(sheet_picks(0, 4).is_empty() && sheet_picks(4, 0).is_empty());
        for n in 1..40 {
            for k in 1..=n {
                let p = sheet_picks(n, k);
                assert_eq!(p.len(), k);
                assert!(p.windows(2).all(|w| w[0] < w[1]));
                assert_eq!(*p.last().unwrap(), if k == 1 { 0 } else { n - 1 });
            }
        }
    }

    #[test]
    fn labels() {
        assert_eq!(format_t(0.25), "t = 0.25");
        assert_eq!(format_t(0.5), "t = 0.50");
        assert_eq!(format_t(1.0), "t = 1.00");
        assert_eq!(format_t(1.0 / 3.0), "t = 0.333");
        assert_eq!(format_t(0.125), "t = 0.125");
        assert_eq!(format_t(-0.5), "t = -0.50");
        assert_eq!(format_t(-0.0), "t = 0.00");
    }

    #[test]
    fn tiles_are_placed_and_labelled() {
        let (w, h) = (40u32, 30u32);
        let tile = |v: u8| (f64::from(v) / 10.0, vec![v; (w * h * 4) as usize]);
        let frames: Vec<_> = (1..=5).map(tile).collect();
        let (sw, sh, sheet) = contact_sheet(&frames, w, h, 3);
        assert_eq!((sw, sh), (3 * w, 2 * h));
        let at =
            |x: u32, y: u32| &sheet[((y * sw + x) * 4) as usize..((y * sw + x) * 4 + 4) as usize];
        // Bottom-right corner of each tile shows the tile's own pixels.
        for k in 0..5u32 {
            let (x, y) = ((k % 3) * w + w - 1, (k / 3) * h + h - 1);
            assert_eq!(at(x, y), [k as u8 + 1; 4]);
        }
        // The sixth cell is empty.
        assert_eq!(at(3 * w - 1, 2 * h - 1), [0; 4]);
        // Labels: a dark box with white text in each tile's corner.
        assert_eq!(at(0, 0), LABEL_BOX);
        let label_pixels = (0..(GLYPH_H as u32 + 4))
            .flat_map(|y| (0..w).map(move |x| (x, y)))
            .filter(|&(x, y)| at(x, y) == LABEL_TEXT)
            .count();
        assert!(label_pixels > 20, "{label_pixels}");
        assert_eq!(at(w + 2, h + 2), LABEL_BOX);
    }

    #[test]
    fn fewer_frames_than_columns_make_one_row() {
        let frames = vec![(0.0, vec![7u8; 16 * 16 * 4]); 2];
        let (sw, sh, sheet) = contact_sheet(&frames, 16, 16, 8);
        assert_eq!((sw, sh, sheet.len()), (32, 16, 32 * 16 * 4));
    }
}
