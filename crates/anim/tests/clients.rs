//! The animation files read by the libraries their users' tools use: pxr (PyPI `usd-core`)
//! opens and validates the USD, the Khronos glTF-Validator (npm `gltf-validator`) checks the
//! glb, Debian's Chromium plays `viewer.html` from disk (driven by npm `playwright-core`),
//! three.js's `MDDLoader` reads the MDD, Blender (Debian's) plays the point caches through its
//! Mesh Cache modifier and imports the glb, and both point caches are read by the layout
//! readers of `common`.
//!
//! The clients come from `.ci/install-clients.sh` (into `.clients/` at the workspace root, or
//! `PSI_CLIENTS`). Without them each test passes with a message saying what is missing, unless
//! `PSI_REQUIRE_CLIENTS=1` (which `.ci/run` sets): then it fails. The files of each case stay in
//! `target/tmp/anim-clients/CASE/` for a look (the screenshots too).

mod common;

use common::{Run, bending_bar, f32s, morph, read_mdd, read_pc2};
use psi_anim::{Animations, Format, GltfOptions, UpAxis};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Where the installed clients are.
struct Clients {
    python: PathBuf,
    node_modules: PathBuf,
    chromium: PathBuf,
    blender: PathBuf,
}

fn clients() -> Option<Clients> {
    let dir = std::env::var_os("PSI_CLIENTS")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::root().join(".clients"));
    let found = Clients {
        python: dir.join("venv/bin/python"),
        node_modules: dir.join("node/node_modules"),
        chromium: std::env::var_os("PSI_CHROMIUM")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("/usr/bin/chromium")),
        blender: std::env::var_os("PSI_BLENDER")
            .map(PathBuf::from)
            .unwrap_or_else(|| PathBuf::from("/usr/bin/blender")),
    };
    let missing: Vec<String> = [
        found.python.clone(),
        found.node_modules.join("gltf-validator"),
        found.node_modules.join("playwright-core"),
        found.chromium.clone(),
        found.blender.clone(),
    ]
    .into_iter()
    .filter(|p| !p.exists())
    .map(|p| p.display().to_string())
    .chain(
        Command::new("node")
            .arg("--version")
            .output()
            .is_err()
            .then(|| "node".to_owned()),
    )
    .collect();
    if missing.is_empty() {
        return Some(found);
    }
    let message = format!(
        "the test clients are missing ({}); run .ci/install-clients.sh",
        missing.join(", ")
    );
    if std::env::var_os("PSI_REQUIRE_CLIENTS").is_some_and(|v| v == "1") {
        panic!("{message} (PSI_REQUIRE_CLIENTS=1)");
    }
    eprintln!("skipped: {message}");
    None
}

/// Runs a client script; its stdout as JSON.
fn run_json(mut command: Command, what: &str) -> Value {
    let out = command
        .output()
        .unwrap_or_else(|e| panic!("{what}: cannot start: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}):\n{}\n{}",
        out.status,
        String::from_utf8_lossy(&out.stderr),
        String::from_utf8_lossy(&out.stdout)
    );
    serde_json::from_slice(&out.stdout).unwrap_or_else(|e| {
        panic!(
            "{what}: not JSON ({e}):\n{}",
            String::from_utf8_lossy(&out.stdout)
        )
    })
}

fn script(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/clients")
        .join(name)
}

fn node(clients: &Clients, name: &str) -> Command {
    let mut c = Command::new("node");
    c.arg(script(name))
        .env("NODE_PATH", &clients.node_modules)
        .env("PSI_CHROMIUM", &clients.chromium);
    c
}

/// Share of pixels of a screenshot that are not the viewer's background.
fn coverage(png: &Path) -> (f64, Vec<u8>) {
    let frame = psi_io::read_png_rgba8(png).unwrap();
    let rgba = frame.pixels;
    // The 3D view is the page above the 52-pixel control bar.
    let (w, h) = (frame.width as usize, frame.height as usize - 52);
    let view = &rgba[..4 * w * h];
    let background = [0x1d, 0x1f, 0x24];
    let covered = view
        .chunks(4)
        .filter(|p| (0..3).any(|c| p[c].abs_diff(background[c]) > 12))
        .count();
    (covered as f64 / (w * h) as f64, view.to_vec())
}

/// Writes every format for `run` into `target/tmp/anim-clients/CASE` and checks each file with
/// its client.
fn check_with_clients(case: &str, run: &Run, reference_obj: Option<&Path>) {
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("anim-clients")
        .join(case);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let header = &run.header;
    let mut all =
        Animations::create(&dir, header.clone(), &Format::ALL, &GltfOptions::default()).unwrap();
    for f in &run.frames {
        all.push(f).unwrap();
    }
    let written = all.finish().unwrap();
    for w in &written {
        eprintln!(
            "{case}: {} {} bytes {:?}",
            w.path.display(),
            w.bytes,
            w.notes
        );
    }
    let expected = dir.join("expected.f32");
    let bytes: Vec<u8> = run
        .frames
        .iter()
        .flat_map(|f| f32s(f))
        .flatten()
        .flat_map(f32::to_le_bytes)
        .collect();
    std::fs::write(&expected, bytes).unwrap();
    let (n, frames) = (header.vertex_count(), run.frames.len());

    // PC2 and MDD, by their layouts.
    for (name, cache) in [
        (
            "animation.pc2",
            read_pc2(&std::fs::read(dir.join("animation.pc2")).unwrap()),
        ),
        (
            "animation.mdd",
            read_mdd(&std::fs::read(dir.join("animation.mdd")).unwrap()),
        ),
    ] {
        assert_eq!(cache.frames.len(), frames, "{name}");
        for (k, f) in run.frames.iter().enumerate() {
            assert!(cache.frames[k] == f32s(f), "{name}: frame {k}");
        }
    }

    let Some(clients) = clients() else { return };

    // USD, read by pxr.
    let mut c = Command::new(&clients.python);
    c.arg(script("usd_check.py"))
        .arg(dir.join("animation.usda"))
        .arg(&expected);
    let usd = run_json(c, "usd_check.py");
    eprintln!("{case}: pxr: {usd}");
    let first = header.first_frame as f64;
    let last = first + frames as f64 - 1.0;
    assert_eq!(usd["meshes"].as_array().unwrap().len(), 1, "{usd}");
    assert_eq!(usd["timeSamples"], serde_json::json!([first, last, frames]));
    assert_eq!(usd["startTimeCode"], first);
    assert_eq!(usd["endTimeCode"], last);
    assert_eq!(usd["timeCodesPerSecond"], header.fps);
    assert_eq!(usd["framesPerSecond"], header.fps);
    let up = match header.up_axis {
        UpAxis::Y => "Y",
        UpAxis::Z => "Z",
    };
    assert_eq!(usd["upAxis"], up);
    assert_eq!(usd["metersPerUnit"], header.meters_per_unit);
    assert_eq!(usd["subdivisionScheme"], "none");
    assert_eq!(usd["faces"], header.faces.len());
    assert_eq!(usd["allTriangles"], true);
    assert_eq!(usd["vertices"], n);
    assert_eq!(usd["expectedFrames"], frames);
    assert_eq!(
        usd["mismatchedFrames"],
        serde_json::json!([]),
        "points at time code first + k are frame k, to the f32 bit"
    );
    assert_eq!(usd["extentTimeSamples"], frames);
    assert_eq!(usd["wrongExtents"], serde_json::json!([]));
    match &header.uvs {
        Some(psi_anim::Uvs::PerCorner { corners, .. }) => {
            let st = &usd["primvars"]["st"];
            assert_eq!(st["interpolation"], "faceVarying", "{usd}");
            assert_eq!(st["indices"], 3 * corners.len());
            assert_eq!(st["type"], "texCoord2f[]");
        }
        Some(psi_anim::Uvs::PerVertex(_)) => {
            assert_eq!(usd["primvars"]["st"]["interpolation"], "vertex");
            assert_eq!(usd["primvars"]["st"]["values"], n);
        }
        None => assert!(usd["primvars"].get("st").is_none()),
    }
    if header.colors.is_some() {
        assert_eq!(usd["primvars"]["displayColor"]["interpolation"], "vertex");
        assert_eq!(usd["primvars"]["displayColor"]["values"], n);
    }
    assert!(usd["validators"].as_u64().unwrap() > 10, "{usd}");
    assert_eq!(
        usd["issues"],
        serde_json::json!([]),
        "UsdValidation reports nothing"
    );

    // MDD, by three.js's MDDLoader: every frame, at k / fps.
    let mut c = Command::new("node");
    c.arg(script("mdd_three.mjs"))
        .arg(dir.join("animation.mdd"))
        .arg(&expected)
        .env("PSI_NODE_MODULES", &clients.node_modules);
    let mdd = run_json(c, "mdd_three.mjs");
    assert_eq!(mdd["frames"], frames);
    assert_eq!(mdd["vertices"], n);
    assert_eq!(mdd["mismatched"], serde_json::json!([]));
    let times: Vec<f32> = (0..frames)
        .map(|k| (k as f64 / header.fps) as f32)
        .collect();
    // The times are f32 values; serde_json's parser may miss the double by an ulp.
    let read: Vec<f32> = mdd["times"]
        .as_array()
        .unwrap()
        .iter()
        .map(|t| t.as_f64().unwrap() as f32)
        .collect();
    assert_eq!(read, times);

    // Blender: PC2 and MDD through the Mesh Cache modifier, the glb through its glTF importer
    // (and the USD through its importer where Blender was built with USD).
    let out = Command::new(&clients.blender)
        .args([
            "-b",
            "--factory-startup",
            "--python-exit-code",
            "1",
            "--python",
        ])
        .arg(script("blender_check.py"))
        .arg("--")
        .arg(&dir)
        .arg(header.first_frame.to_string())
        .arg(frames.to_string())
        .arg(header.fps.to_string())
        .args(reference_obj)
        .output()
        .expect("blender starts");
    let text = String::from_utf8_lossy(&out.stdout);
    let line = text.lines().find_map(|l| l.strip_prefix("PSI-RESULT "));
    let Some(line) = line.filter(|_| out.status.success()) else {
        panic!(
            "blender_check.py failed ({}):\n{text}\n{}",
            out.status,
            String::from_utf8_lossy(&out.stderr)
        );
    };
    let blender: Value = serde_json::from_str(line).unwrap();
    eprintln!("{case}: blender: {blender}");
    assert_eq!(blender["objectVertices"], n, "{blender}");
    for cache in ["PC2", "MDD"] {
        assert_eq!(
            blender[cache]["wrongFrames"],
            serde_json::json!([]),
            "{blender}"
        );
    }
    if !blender["USD"].is_null() {
        assert_eq!(blender["USD"]["meshes"], 1, "{blender}");
        assert_eq!(
            blender["USD"]["wrongFrames"],
            serde_json::json!([]),
            "{blender}"
        );
    }
    let kept = frames.min(psi_anim::MAX_MORPH_TARGETS);
    let gltf = &blender["glTF"];
    assert_eq!(gltf["meshes"], 1, "{blender}");
    assert_eq!(gltf["shapeKeys"], kept, "{blender}");
    assert_eq!(
        gltf["names"][0],
        format!("frame_{a}", a = header.first_frame)
    );
    assert_eq!(
        gltf["actionRange"],
        serde_json::json!([0.0, (frames - 1) as f64])
    );
    assert_eq!(gltf["notOneHot"], serde_json::json!([]), "{blender}");

    // glTF, by the Khronos validator.
    let mut c = node(&clients, "validate_gltf.cjs");
    c.arg(dir.join("animation.glb"));
    let report = run_json(c, "gltf-validator");
    let issues = &report["issues"];
    eprintln!(
        "{case}: gltf-validator {}: {} errors, {} warnings, {} infos, {} hints: {}",
        report["validatorVersion"],
        issues["numErrors"],
        issues["numWarnings"],
        issues["numInfos"],
        issues["numHints"],
        issues["messages"]
    );
    assert_eq!(issues["numErrors"], 0, "{issues}");
    assert_eq!(issues["numWarnings"], 0, "{issues}");
    assert_eq!(report["info"]["animationCount"], 1, "{report}");
    assert_eq!(report["info"]["hasMorphTargets"], true);
    assert_eq!(report["info"]["totalTriangleCount"], header.faces.len());
    // Infos and hints allowed: UNUSED_OBJECT for UVs that no texture uses yet.
    let unexpected: Vec<&Value> = issues["messages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|m| {
            m["code"] != "UNUSED_OBJECT" || !m["pointer"].as_str().unwrap().ends_with("TEXCOORD_0")
        })
        .collect();
    assert!(unexpected.is_empty(), "{unexpected:?}");

    // The page, in Chromium: the first and the last frame show the mesh, and differ.
    let (a, b) = (header.first_frame, header.first_frame + frames as i64 - 1);
    let mut c = node(&clients, "screenshot.cjs");
    c.arg(dir.join("viewer.html"))
        .arg(dir.join("frame-"))
        .arg(a.to_string())
        .arg(b.to_string());
    let shots = run_json(c, "screenshot.cjs");
    eprintln!("{case}: chromium: {shots}");
    let label = shots["shots"][1]["label"].as_str().unwrap();
    assert_eq!(label, format!("frame {b} · t = 1.000"));
    let (cover_a, pixels_a) = coverage(&dir.join(format!("frame-{a}.png")));
    let (cover_b, pixels_b) = coverage(&dir.join(format!("frame-{b}.png")));
    eprintln!("{case}: mesh covers {cover_a:.3} and {cover_b:.3} of the view");
    assert!(cover_a > 0.005 && cover_b > 0.005, "{cover_a} {cover_b}");
    let differing = pixels_a
        .chunks(4)
        .zip(pixels_b.chunks(4))
        .filter(|(p, q)| (0..3).any(|c| p[c].abs_diff(q[c]) > 24))
        .count();
    let share = differing as f64 / (pixels_a.len() / 4) as f64;
    eprintln!("{case}: the two frames differ in {share:.4} of the pixels");
    assert!(share > 0.002, "{share}");
}

/// The vendored three.js is the npm package's, byte for byte.
#[test]
fn vendored_three_is_the_published_package() {
    let Some(clients) = clients() else { return };
    let vendor = Path::new(env!("CARGO_MANIFEST_DIR")).join("vendor/three");
    let package = clients.node_modules.join("three");
    let published: Value =
        serde_json::from_slice(&std::fs::read(package.join("package.json")).unwrap()).unwrap();
    assert_eq!(published["version"], "0.187.0");
    let mut files = vec![];
    let mut stack = vec![vendor.clone()];
    while let Some(dir) = stack.pop() {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path);
            } else if path.file_name().unwrap() != "VENDORED.md" {
                files.push(path.strip_prefix(&vendor).unwrap().to_owned());
            }
        }
    }
    assert!(files.len() >= 7, "{files:?}");
    for file in files {
        let ours = std::fs::read(vendor.join(&file)).unwrap();
        let theirs = std::fs::read(package.join(&file)).unwrap();
        assert!(
            ours == theirs,
            "vendor/three/{} differs from three@0.187.0",
            file.display()
        );
    }
}

/// The bundled head (ICT-FaceKit, triangulated, one component), neutral to jaw open, frames
/// numbered from 1001.
#[test]
fn bundled_head_in_every_client() {
    let meshes = common::root().join("configs/meshes/ict-facekit");
    let mut run = morph(
        "heads",
        &meshes.join("generic_neutral_mesh.obj"),
        &meshes.join("jawOpen.obj"),
        12,
    );
    run.header.first_frame = 1001;
    let reference = meshes.join("generic_neutral_mesh.obj");
    check_with_clients("bundled-head", &run, Some(&reference));
}

/// A bar bending by 150°, Z-up, 300 frames at 30 fps (the glb keeps 256), per-vertex UVs and
/// colours.
#[test]
fn procedural_bar_past_the_morph_target_limit() {
    let mut run = bending_bar(300);
    run.header.fps = 30.0;
    run.header.up_axis = UpAxis::Z;
    check_with_clients("bar-300", &run, None);
}

/// ICT-FaceKit as published: quads with per-corner UVs, 56 components (eyes, teeth, …).
#[test]
fn facekit_quads_with_uvs_and_many_components() {
    let Some(data) = common::data() else { return };
    let set = data.join("ict-facekit");
    let run = morph(
        "ict-facekit",
        &set.join("generic_neutral_mesh.obj"),
        &set.join("jawOpen.obj"),
        8,
    );
    assert!(matches!(
        run.header.uvs,
        Some(psi_anim::Uvs::PerCorner { .. })
    ));
    let reference = set.join("generic_neutral_mesh.obj");
    check_with_clients("facekit-quads", &run, Some(&reference));
}

/// TOSCA's gorilla: 38 components and 1,328 vertices that no face uses.
#[test]
fn gorilla_with_unreferenced_vertices() {
    let Some(data) = common::data() else { return };
    let set = data.join("tosca-gorilla");
    let run = morph(
        "gorilla",
        &set.join("gorilla1.off"),
        &set.join("gorilla5.off"),
        6,
    );
    check_with_clients("gorilla", &run, None);
}
