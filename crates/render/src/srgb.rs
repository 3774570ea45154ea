//! Linear premultiplied float to straight-alpha sRGB bytes.

use crate::Frame;

/// The sRGB decoding function (IEC 61966-2-1): encoded value in [0, 1] to linear.
fn srgb_to_linear(e: f64) -> f64 {
    if e <= 0.04045 {
        e / 12.92
    } else {
        ((e + 0.055) / 1.055).powf(2.4)
    }
}

/// `THRESHOLDS[k]` is the linear value halfway (in encoded terms) between codes `k` and `k+1`:
/// the code of a linear value is the number of thresholds at or below it, which is the sRGB
/// encoding rounded to the nearest code, found without a transcendental per pixel.
fn thresholds() -> [f32; 255] {
    std::array::from_fn(|k| srgb_to_linear((k as f64 + 0.5) / 255.0) as f32)
}

/// The frame as RGBA8 for PNG: colour un-premultiplied and sRGB-encoded, alpha linear.
///
/// Colour is divided by alpha, clamped to [0, 1] and rounded to the nearest sRGB code; alpha is
/// rounded to the nearest of 0 to 255. Fully transparent pixels are `[0, 0, 0, 0]`. Row-major,
/// top row first, `width × height × 4` bytes.
pub fn to_srgb8(frame: &Frame) -> Vec<u8> {
    let table = thresholds();
    let encode = |c: f32| table.partition_point(|&t| t <= c) as u8;
    let mut out = Vec::with_capacity(frame.rgba.len());
    for px in frame.rgba.chunks_exact(4) {
        let alpha = px[3].clamp(0.0, 1.0);
        if alpha > 0.0 {
            let rgb = [px[0], px[1], px[2]].map(|c| encode(c / alpha));
            out.extend_from_slice(&rgb);
            out.push((alpha * 255.0).round() as u8);
        } else {
            out.extend_from_slice(&[0; 4]);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one_pixel(rgba: [f32; 4]) -> Vec<u8> {
        to_srgb8(&Frame {
            width: 1,
            height: 1,
            rgba: rgba.to_vec(),
            depth: vec![1.0],
        })
    }

    #[test]
    fn known_values() {
        assert_eq!(one_pixel([0.0, 1.0, 0.5, 1.0]), [0, 255, 188, 255]);
        // Premultiplied 0.25 at half coverage is straight 0.5.
        assert_eq!(one_pixel([0.25, 0.25, 0.25, 0.5]), [188, 188, 188, 128]);
        assert_eq!(one_pixel([0.3, 0.2, 0.1, 0.0]), [0, 0, 0, 0]);
        // Out of range colour clamps.
        assert_eq!(one_pixel([2.0, -1.0, 0.002, 1.0]), [255, 0, 7, 255]);
    }

    #[test]
    fn matches_the_rounded_encoding() {
        let encode = |l: f64| {
            let e = if l <= 0.0031308 {
                12.92 * l
            } else {
                1.055 * l.powf(1.0 / 2.4) - 0.055
            };
            (e * 255.0).round() as u8
        };
        for i in 0..=1000 {
            let l = f64::from(i) / 1000.0;
            assert_eq!(one_pixel([l as f32, 0.0, 0.0, 1.0])[0], encode(l), "{l}");
        }
    }
}
