//! Every file read back by its published layout (the readers in `common`, which share no code
//! with the writers), and the all-or-nothing behaviour of a run that stops early.

mod common;

use common::{bending_bar, f32s, read_glb, read_mdd, read_pc2, relative_gap};
use psi_anim::{
    Animations, DVec3, Format, GlbWriter, GltfOptions, Header, PointCache, PointCacheWriter,
    UpAxis, UsdWriter, Uvs,
};
use std::path::Path;

fn names_in(dir: &Path) -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    names
}

#[test]
fn point_caches_hold_every_frame_in_f32_with_their_time_base() {
    let run = bending_bar(7);
    let mut header = run.header.clone();
    header.fps = 30.0;
    header.first_frame = 1001;
    let dir = tempfile::tempdir().unwrap();
    for kind in [PointCache::Pc2, PointCache::Mdd] {
        let path = dir.path().join(format!("a.{kind:?}"));
        let mut w = PointCacheWriter::create(&path, &header, kind).unwrap();
        for f in &run.frames {
            w.push(f).unwrap();
        }
        let written = w.finish().unwrap();
        let bytes = std::fs::read(&path).unwrap();
        assert_eq!(written.bytes, bytes.len() as u64);
        assert_eq!(kind.file_size(header.vertex_count(), 7), bytes.len() as u64);
        let cache = match kind {
            PointCache::Pc2 => read_pc2(&bytes),
            PointCache::Mdd => read_mdd(&bytes),
        };
        match kind {
            PointCache::Pc2 => assert_eq!(cache.start_rate, Some((1001.0, 1.0))),
            PointCache::Mdd => {
                let expected: Vec<f32> = (0..7).map(|k| (k as f64 / 30.0) as f32).collect();
                assert_eq!(cache.times, expected);
            }
        }
        assert_eq!(cache.frames.len(), 7);
        for (got, frame) in cache.frames.iter().zip(&run.frames) {
            assert_eq!(got, &f32s(frame), "{kind:?}: the same f32 bits");
        }
    }
}

#[test]
fn glb_targets_rebuild_every_frame_and_the_weights_are_one_hot() {
    let run = bending_bar(9);
    let mut header = run.header.clone();
    header.first_frame = 100;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("animation.glb");
    let mut w = GlbWriter::create(&path, &header, &GltfOptions::default()).unwrap();
    for f in &run.frames {
        w.push(f).unwrap();
    }
    w.finish().unwrap();
    let glb = read_glb(&std::fs::read(&path).unwrap());
    let j = &glb.json;
    assert_eq!(j["asset"]["version"], "2.0");
    let prim = glb.primitive();
    assert_eq!(prim["mode"], 4);
    let targets = prim["targets"].as_array().unwrap();
    assert_eq!(targets.len(), 9);
    let names = j["meshes"][0]["extras"]["targetNames"].as_array().unwrap();
    assert_eq!(
        (names[0].as_str(), names[8].as_str()),
        (Some("frame_100"), Some("frame_108"))
    );
    // Every vertex of the bar is used and per-vertex UVs split none: the input's triangles.
    let indices = glb.u32s(prim["indices"].as_u64().unwrap() as usize);
    let faces: Vec<u32> = header.faces.iter().flatten().copied().collect();
    assert_eq!(indices, faces);
    for (k, frame) in run.frames.iter().enumerate() {
        let gap = relative_gap(&glb.target_positions(k), &f32s(frame));
        assert!(gap < 1e-6, "frame {k}: {gap}");
    }
    // Bounds: declared min/max are the data's (POSITION and every target's POSITION).
    let mut bounded = vec![prim["attributes"]["POSITION"].as_u64().unwrap()];
    bounded.extend(targets.iter().map(|t| t["POSITION"].as_u64().unwrap()));
    for i in bounded {
        let rows = glb.floats(i as usize);
        let a = &j["accessors"][i as usize];
        for c in 0..3 {
            let lo = rows.iter().map(|r| r[c]).fold(f32::INFINITY, f32::min);
            let hi = rows.iter().map(|r| r[c]).fold(f32::NEG_INFINITY, f32::max);
            assert_eq!(a["min"][c].as_f64().unwrap() as f32, lo);
            assert_eq!(a["max"][c].as_f64().unwrap() as f32, hi);
        }
    }
    // Normals are unit.
    let normals = glb.floats(prim["attributes"]["NORMAL"].as_u64().unwrap() as usize);
    assert!(
        normals
            .iter()
            .all(|n| ((n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt() - 1.0).abs() < 1e-5)
    );
    // UVs: v flipped (glTF's origin is the image's top left).
    let uv = glb.floats(prim["attributes"]["TEXCOORD_0"].as_u64().unwrap() as usize);
    let Some(Uvs::PerVertex(input)) = &header.uvs else {
        unreachable!()
    };
    assert!(
        uv.iter()
            .zip(input)
            .all(|(g, i)| g[0] == i[0] && g[1] == 1.0 - i[1])
    );
    let colors = glb.floats(prim["attributes"]["COLOR_0"].as_u64().unwrap() as usize);
    assert_eq!(colors[5], header.colors.as_ref().unwrap()[5].to_vec());
    // The animation: key k at k / fps, one-hot on target k.
    let sampler = &j["animations"][0]["samplers"][0];
    assert_eq!(sampler["interpolation"], "LINEAR");
    assert_eq!(
        j["animations"][0]["channels"][0]["target"]["path"],
        "weights"
    );
    let times = glb.floats(sampler["input"].as_u64().unwrap() as usize);
    let expected: Vec<Vec<f32>> = (0..9).map(|k| vec![(k as f64 / 24.0) as f32]).collect();
    assert_eq!(times, expected);
    let weights = glb.floats(sampler["output"].as_u64().unwrap() as usize);
    assert_eq!(weights.len(), 81);
    for (i, w) in weights.iter().enumerate() {
        assert_eq!(
            w[0],
            if i / 9 == i % 9 { 1.0 } else { 0.0 },
            "key {}, target {}",
            i / 9,
            i % 9
        );
    }
    // The mesh shows frame 0 when nothing plays.
    assert_eq!(j["meshes"][0]["weights"][0], 1.0);
}

#[test]
fn glb_past_the_target_limit_keeps_frames_evenly_and_says_so() {
    let run = bending_bar(300);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("animation.glb");
    let mut w = GlbWriter::create(&path, &run.header, &GltfOptions::default()).unwrap();
    let kept = w.plan().frames.clone();
    assert_eq!((kept.len(), kept[0], kept[255]), (256, 0, 299));
    for f in &run.frames {
        w.push(f).unwrap();
    }
    let written = w.finish().unwrap();
    assert!(
        written.notes[0].starts_with("holds 256 of the 300 frames"),
        "{:?}",
        written.notes
    );
    let glb = read_glb(&std::fs::read(&path).unwrap());
    let sampler = &glb.json["animations"][0]["samplers"][0];
    let times = glb.floats(sampler["input"].as_u64().unwrap() as usize);
    for (j, &k) in kept.iter().enumerate() {
        assert_eq!(times[j][0], (k as f64 / 24.0) as f32, "the run's time line");
        let gap = relative_gap(&glb.target_positions(j), &f32s(&run.frames[k]));
        assert!(gap < 1e-6, "target {j} is frame {k}");
    }
}

#[test]
fn per_corner_uvs_split_vertices_at_seams_and_keep_positions() {
    // Two triangles sharing an edge whose UVs differ on each side.
    let reference = vec![DVec3::ZERO, DVec3::X, DVec3::Y, DVec3::new(1.0, 1.0, 0.2)];
    let mut header = Header::new("seam", reference.clone(), vec![[0, 1, 2], [2, 1, 3]], 2);
    header.uvs = Some(Uvs::PerCorner {
        values: vec![
            [0.0, 0.0],
            [0.5, 0.0],
            [0.0, 0.5],
            [0.6, 0.1],
            [0.1, 0.6],
            [1.0, 1.0],
        ],
        corners: vec![[0, 1, 2], [4, 3, 5]],
    });
    header.up_axis = UpAxis::Z;
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("seam.glb");
    let mut w = GlbWriter::create(&path, &header, &GltfOptions::default()).unwrap();
    let moved: Vec<DVec3> = reference.iter().map(|&p| p * 2.0).collect();
    w.push(&reference).unwrap();
    w.push(&moved).unwrap();
    w.finish().unwrap();
    let glb = read_glb(&std::fs::read(&path).unwrap());
    let prim = glb.primitive();
    let indices = glb.u32s(prim["indices"].as_u64().unwrap() as usize);
    assert_eq!(indices, vec![0, 1, 2, 3, 4, 5], "six (vertex, UV) pairs");
    let uv = glb.floats(prim["attributes"]["TEXCOORD_0"].as_u64().unwrap() as usize);
    assert_eq!(uv[3], vec![0.1, 1.0 - 0.6f32]);
    let at1 = glb.target_positions(1);
    let source = [0, 1, 2, 2, 1, 3];
    for (g, &v) in at1.iter().zip(&source) {
        let p = moved[v];
        assert_eq!(g, &[p.x as f32, p.y as f32, p.z as f32]);
    }
    let h = std::f64::consts::FRAC_1_SQRT_2;
    assert_eq!(
        glb.json["nodes"][0]["rotation"],
        serde_json::json!([-h, 0.0, 0.0, h])
    );
}

/// Every format started in `dir`.
fn every_format(dir: &Path, header: &Header) -> Animations {
    Animations::create(dir, header.clone(), &Format::ALL, &GltfOptions::default()).unwrap()
}

#[test]
fn a_run_that_stops_early_leaves_nothing() {
    let run = bending_bar(4);
    let dir = tempfile::tempdir().unwrap();
    let mut all = every_format(dir.path(), &run.header);
    for f in &run.frames[..3] {
        all.push(f).unwrap();
    }
    let err = all.finish().unwrap_err();
    assert!(
        err.to_string().contains("only 3 of the 4 declared frames"),
        "{err}"
    );
    assert!(
        names_in(dir.path()).is_empty(),
        "{:?}",
        names_in(dir.path())
    );

    // Dropped half-way (a failed run): nothing either.
    let mut all = every_format(dir.path(), &run.header);
    all.push(&run.frames[0]).unwrap();
    drop(all);
    assert!(names_in(dir.path()).is_empty());

    // A frame of another mesh, a frame too many, a frame that does not fit f32.
    let path = dir.path().join("a.usda");
    let mut w = UsdWriter::create(&path, &run.header).unwrap();
    let err = w.push(&run.frames[0][1..]).unwrap_err().to_string();
    assert!(err.contains("frame 0 has"), "{err}");
    for f in &run.frames {
        w.push(f).unwrap();
    }
    let err = w.push(&run.frames[0]).unwrap_err().to_string();
    assert!(
        err.contains("frame 4 given, but the animation was declared with 4 frames"),
        "{err}"
    );
    let mut far = run.frames[0].clone();
    far[3].y = 1e39;
    let mut w =
        PointCacheWriter::create(dir.path().join("a.pc2"), &run.header, PointCache::Pc2).unwrap();
    let err = w.push(&far).unwrap_err().to_string();
    assert!(err.contains("frame 0, vertex 3"), "{err}");
}

#[test]
fn animations_write_every_format_and_the_viewer_deterministically() {
    let run = bending_bar(5);
    let write = |dir: &Path| {
        let mut all = every_format(dir, &run.header);
        for f in &run.frames {
            all.push(f).unwrap();
        }
        all.finish().unwrap()
    };
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let written = write(a.path());
    write(b.path());
    let names: Vec<String> = written
        .iter()
        .map(|w| w.path.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        [
            "animation.usda",
            "animation.pc2",
            "animation.mdd",
            "animation.glb",
            "viewer.html"
        ]
    );
    assert_eq!(names_in(a.path()), {
        let mut sorted = names.clone();
        sorted.sort();
        sorted
    });
    for name in &names {
        let x = std::fs::read(a.path().join(name)).unwrap();
        let y = std::fs::read(b.path().join(name)).unwrap();
        assert!(x == y, "{name} differs between two runs");
    }
    let planned = Animations::plan(&run.header, &Format::ALL, &GltfOptions::default()).unwrap();
    for (p, w) in planned.iter().zip(&written) {
        assert_eq!(w.path.file_name().unwrap().to_string_lossy(), p.name);
        match p.name {
            "animation.pc2" | "animation.mdd" => assert_eq!(p.bytes, Some(w.bytes)),
            "animation.glb" => {
                let est = p.bytes.unwrap() as f64;
                assert!(
                    (est / w.bytes as f64 - 1.0).abs() < 0.1,
                    "{est} vs {}",
                    w.bytes
                );
            }
            _ => assert_eq!(p.bytes, None),
        }
    }
}
