//! EXR, PNG and GIF writers, read back.

use psi_io::{
    ErrorKind, read_exr_channels, read_gif_frames, read_png_rgba8, write_exr_rgbaz, write_gif,
    write_png_rgba8,
};

#[test]
fn exr_has_one_layer_of_rgbaz_f32_channels() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("0001.exr");
    let (w, h) = (7u32, 5u32);
    let n = (w * h) as usize;
    let rgba: Vec<f32> = (0..n * 4).map(|i| i as f32 * 0.25 - 3.0).collect();
    let depth: Vec<f32> = (0..n)
        .map(|i| if i == 3 { f32::INFINITY } else { i as f32 })
        .collect();
    write_exr_rgbaz(&path, w, h, &rgba, &depth).unwrap();
    let img = read_exr_channels(&path).unwrap();
    assert_eq!((img.width, img.height), (7, 5));
    let names: Vec<&str> = img.channels.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["A", "B", "G", "R", "Z"]);
    for (k, name) in ["R", "G", "B", "A"].iter().enumerate() {
        let expected: Vec<f32> = rgba.iter().skip(k).step_by(4).copied().collect();
        assert_eq!(img.channel(name).unwrap(), expected, "{name}");
    }
    assert_eq!(img.channel("Z").unwrap(), depth);
    // One part, scan lines, every channel f32: the layout every EXR viewer reads.
    let meta = exr::meta::MetaData::read_from_file(&path, false).unwrap();
    assert_eq!(meta.headers.len(), 1);
    let header = &meta.headers[0];
    assert_eq!(header.blocks, exr::meta::BlockDescription::ScanLines);
    assert!(
        header
            .channels
            .list
            .iter()
            .all(|c| c.sample_type == exr::meta::attribute::SampleType::F32)
    );
    // Top row first: pixel (x = 1, y = 0) is value index 1.
    assert_eq!(img.channel("R").unwrap()[1], rgba[4]);

    let e = write_exr_rgbaz(&path, w, h, &rgba[1..], &depth).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Mismatch);
    let e = write_exr_rgbaz(&path, 0, h, &[], &[]).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Mismatch);
    assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
}

#[test]
fn png_round_trips_rgba8() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("0001.png");
    let (w, h) = (4u32, 3u32);
    let px: Vec<u8> = (0..w * h * 4).map(|i| (i * 7 % 256) as u8).collect();
    write_png_rgba8(&path, w, h, &px).unwrap();
    let back = read_png_rgba8(&path).unwrap();
    assert_eq!((back.width, back.height), (w, h));
    assert_eq!(back.pixels, px);
    assert_eq!(
        write_png_rgba8(&path, w, h, &px[4..]).unwrap_err().kind(),
        ErrorKind::Mismatch
    );
    let e = read_png_rgba8(dir.path().join("missing.png")).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Io);
}

#[test]
fn gif_preview_has_every_frame_with_its_delay() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("preview.gif");
    let (w, h) = (6u32, 4u32);
    let colors = [[255u8, 0, 0, 255], [0, 255, 0, 255], [0, 0, 255, 255]];
    let frames: Vec<Vec<u8>> = colors
        .iter()
        .map(|c| {
            c.iter()
                .copied()
                .cycle()
                .take((w * h * 4) as usize)
                .collect()
        })
        .collect();
    write_gif(&path, w, h, &frames, 40).unwrap();
    let back = read_gif_frames(&path).unwrap();
    assert_eq!(back.len(), 3);
    for ((frame, delay), c) in back.iter().zip(colors) {
        assert_eq!((frame.width, frame.height, *delay), (w, h, 40));
        for px in frame.pixels.chunks(4) {
            for k in 0..3 {
                assert!(px[k].abs_diff(c[k]) <= 8, "{px:?} vs {c:?}");
            }
        }
    }
    let none: [Vec<u8>; 0] = [];
    assert_eq!(
        write_gif(&path, w, h, &none, 40).unwrap_err().kind(),
        ErrorKind::Mismatch
    );
}
