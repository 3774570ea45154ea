//! `psi fit` end to end: a quad OBJ target of another tessellation, scale and position; a real
//! pair of different connectivity (TOSCA wolf and dog, with the landmarks of
//! `tests/landmarks/`) fitted and then morphed; broken inputs that fail with a message and
//! write nothing.

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::Path;
use std::process::Output;

use psi_mesh::{DVec3, shapes};

use crate::util::{data, psi, root, stderr};

/// The target's shape: a torus point `(u, v)` stretched along z, scaled by 10, turned about y
/// and moved.
fn place(u: f64, v: f64) -> DVec3 {
    let (major, minor) = (2.0, 0.6);
    let r = major + minor * v.cos();
    let p = DVec3::new(r * u.cos(), r * u.sin(), 1.3 * minor * v.sin());
    let (s, c) = 0.7f64.sin_cos();
    10.0 * DVec3::new(c * p.x + s * p.z, p.y, -s * p.x + c * p.z) + DVec3::new(50.0, -20.0, 5.0)
}

/// A quad-mesh OBJ of the placed torus, `nu × nv` quads.
fn quad_torus_obj(nu: u32, nv: u32) -> String {
    let mut text = String::from("# a quad torus\n");
    for i in 0..nu {
        for j in 0..nv {
            let p = place(
                TAU * f64::from(i) / f64::from(nu),
                TAU * f64::from(j) / f64::from(nv),
            );
            writeln!(text, "v {} {} {}", p.x, p.y, p.z).unwrap();
        }
    }
    let at = |i: u32, j: u32| (i % nu) * nv + j % nv + 1;
    for i in 0..nu {
        for j in 0..nv {
            let (a, b, c, d) = (at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1));
            writeln!(text, "f {a} {b} {c} {d}").unwrap();
        }
    }
    text
}

/// The source: a 48 × 16 torus as an ascii PLY with a per-vertex `quality` that the fit
/// must carry.
fn source_ply() -> String {
    let mesh = shapes::torus(2.0, 0.6, 48, 16);
    let mut text = format!(
        "ply\nformat ascii 1.0\nelement vertex {}\nproperty double x\nproperty double y\nproperty double z\nproperty float quality\nelement face {}\nproperty list uchar int vertex_indices\nend_header\n",
        mesh.vertex_count(),
        mesh.face_count()
    );
    for (i, p) in mesh.positions().iter().enumerate() {
        writeln!(text, "{} {} {} {}", p.x, p.y, p.z, i % 7).unwrap();
    }
    for [a, b, c] in mesh.faces() {
        writeln!(text, "3 {a} {b} {c}").unwrap();
    }
    text
}

/// Landmarks of the source's vertices `(i, j)` at their places on the target.
fn landmarks() -> String {
    let mut text = String::from("# source_vertex x y z\n");
    for i in [0u32, 12, 24, 36] {
        for j in [0u32, 8] {
            let p = place(TAU * f64::from(i) / 48.0, TAU * f64::from(j) / 16.0);
            writeln!(text, "{} {} {} {}", i * 16 + j, p.x, p.y, p.z).unwrap();
        }
    }
    text
}

/// Writes the procedural inputs into `dir`.
fn inputs(dir: &Path) {
    std::fs::write(dir.join("source.ply"), source_ply()).unwrap();
    std::fs::write(dir.join("target.obj"), quad_torus_obj(60, 20)).unwrap();
    std::fs::write(dir.join("marks.txt"), landmarks()).unwrap();
}

#[test]
fn fit_onto_a_quad_obj_keeps_the_source_connectivity_and_attributes() {
    let dir = tempfile::tempdir().unwrap();
    inputs(dir.path());
    let out = psi_fit(dir.path(), &[]);
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    let report = String::from_utf8_lossy(&out.stdout);
    assert!(report.contains("distance to the target: max"), "{report}");
    assert!(report.contains("flipped faces: 0 of 1536"), "{report}");
    assert!(
        stderr(&out, dir.path())
            .contains("note: target.obj: 1200 polygons with more than 3 corners fan-triangulated"),
        "{}",
        stderr(&out, dir.path())
    );
    let source = psi_io::read_mesh(dir.path().join("source.ply")).unwrap();
    let fitted = psi_io::read_mesh(dir.path().join("fitted.ply")).unwrap();
    assert_eq!(fitted.mesh.faces(), source.mesh.faces());
    assert_eq!(fitted.attributes, source.attributes);
    // Every fitted vertex lies on the target's shape (the exact torus, up to its facets), and
    // the landmarks' vertices are where the landmarks put them.
    let target = psi_io::read_mesh(dir.path().join("target.obj"))
        .unwrap()
        .mesh;
    let diag = target.bbox_diagonal();
    let surface = psi_fit::TargetSurface::new(&target).unwrap();
    for p in fitted.mesh.positions() {
        let d = surface.closest(*p).distance;
        assert!(
            d < 0.01 * diag,
            "{p} is {d} from the target (diagonal {diag})"
        );
    }
    let v = 12 * 16 + 8;
    let expected = place(TAU * 12.0 / 48.0, TAU * 8.0 / 16.0);
    assert!(fitted.mesh.positions()[v].distance(expected) < 1e-3 * diag);
}

/// `psi fit source.ply target.obj --landmarks marks.txt --out fitted.ply`, then `extra`, in `dir`.
fn psi_fit(dir: &Path, extra: &[&str]) -> Output {
    let mut args = vec![
        "fit",
        "source.ply",
        "target.obj",
        "--landmarks",
        "marks.txt",
        "--out",
        "fitted.ply",
    ];
    args.extend_from_slice(extra);
    psi(dir, &args)
}

/// `psi fit SOURCE TARGET --landmarks MARKS --out OUT -q` in `dir`, after writing `marks`
/// (when given) to `bad.txt`; returns the exit code and stderr.
fn fit_failure(dir: &Path, files: [&str; 4], marks: Option<&str>) -> (Option<i32>, String) {
    if let Some(text) = marks {
        std::fs::write(dir.join("bad.txt"), text).unwrap();
    }
    let [source, target, landmarks, out] = files;
    let args = [
        "fit",
        source,
        target,
        "--landmarks",
        landmarks,
        "--out",
        out,
        "-q",
    ];
    let output = psi(dir, &args);
    (output.status.code(), stderr(&output, dir))
}

#[test]
fn bad_landmarks_fail_with_every_line_and_write_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    inputs(dir);
    let bad = ["source.ply", "target.obj", "bad.txt", "fitted.ply"];
    let failed = |text: &str| -> String {
        let (code, message) = fit_failure(dir, bad, Some(text));
        assert_eq!(code, Some(1), "{message}");
        message
    };
    assert_eq!(
        failed("0 1 2 3\n5000 1\n1 2\n2 x 0 0\n0 7\n3 1\n"),
        "psi failed\nCause: bad.txt: line 4: \"x\" is not a finite number\n"
    );
    assert_eq!(
        failed("0 1 2 3\n5000 1\n1 2\n0 7\n3 2\n"),
        "psi failed\n\
         Cause: bad.txt: line 2: source vertex 5000 does not exist (the source has 768 vertices, numbered from 0)\n\
         bad.txt: line 4: source vertex 0 already has a landmark on line 1\n\
         bad.txt: line 5: target vertex 2 is already the landmark of line 3\n"
    );
    assert_eq!(
        failed("0 1\n1 2\n"),
        "psi failed\nCause: bad.txt: 2 landmarks given; the initial similarity needs at least 3, not all on one line\n"
    );
    // Vertices 0, 384 and 8 lie on the x axis.
    assert_eq!(
        failed("0 1\n384 2\n8 3\n"),
        "psi failed\nCause: bad.txt\nCause: the source landmarks lie on one line (or coincide): a similarity needs at least 3 not on one line\n"
    );
    let (code, message) = fit_failure(
        dir,
        ["source.ply", "missing.obj", "marks.txt", "fitted.ply"],
        None,
    );
    assert_eq!(code, Some(1));
    assert!(message.contains("missing.obj"), "{message}");
    let (code, message) = fit_failure(
        dir,
        ["source.ply", "target.obj", "marks.txt", "fitted.stl"],
        None,
    );
    assert_eq!(code, Some(1));
    assert!(
        message.contains("--out fitted.stl: cannot tell the mesh format"),
        "{message}"
    );
    assert!(!dir.join("fitted.ply").exists());
    assert!(!dir.join("fitted.stl").exists());
}

#[test]
fn a_fit_beyond_its_bounds_says_where_and_writes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    inputs(dir.path());
    let out = psi_fit(dir.path(), &["--max-distance", "1e-6", "-q"]);
    assert_eq!(out.status.code(), Some(1));
    let text = stderr(&out, dir.path());
    assert!(
        text.starts_with("psi failed\nCause: the fit fails its bounds:\n  distance to the target "),
        "{text}"
    );
    assert!(
        text.contains("exceeds 1.000e-6; worst at source vertex "),
        "{text}"
    );
    assert!(text.contains("; region: vertices "), "{text}");
    assert!(text.ends_with("nothing was written\n"), "{text}");
    assert!(!dir.path().join("fitted.ply").exists());
}

#[test]
fn a_wolf_fitted_onto_a_dog_morphs_into_it() {
    let Some(data) = data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let (wolf, dog) = (
        data.join("tosca-wolf/wolf0.off"),
        data.join("tosca-dog/dog0.off"),
    );
    let marks = root().join("tests/landmarks/wolf-dog.txt");
    let fitted = dir.path().join("dog-as-wolf.ply");
    let out = psi(
        dir.path(),
        &[
            "fit",
            wolf.to_str().unwrap(),
            dog.to_str().unwrap(),
            "--landmarks",
            marks.to_str().unwrap(),
            "--out",
            fitted.to_str().unwrap(),
        ],
    );
    let report = String::from_utf8_lossy(&out.stdout).into_owned();
    eprintln!("{report}{}", stderr(&out, dir.path()));
    assert!(out.status.success(), "{report}{}", stderr(&out, dir.path()));
    let source = psi_io::read_mesh(&wolf).unwrap().mesh;
    let result = psi_io::read_mesh(&fitted).unwrap().mesh;
    assert_eq!(result.faces(), source.faces());
    let out = psi(
        dir.path(),
        &[
            "morph",
            wolf.to_str().unwrap(),
            fitted.to_str().unwrap(),
            "--frames",
            "3",
            "--out",
            "morph",
            "-q",
        ],
    );
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    let last = psi_io::read_mesh(dir.path().join("morph/frames/0002.ply"))
        .unwrap()
        .mesh;
    let diag = result.bbox_diagonal();
    let off = last
        .positions()
        .iter()
        .zip(result.positions())
        .map(|(a, b)| a.distance(*b))
        .fold(0.0, f64::max);
    assert!(
        off < 1e-5 * diag,
        "the last frame is the fitted dog, off by {off}"
    );
}

/// A config morphing the source into the target fitted on load from `marks`.
fn fit_config(dir: &Path, marks: &str) {
    fit_config_with(dir, &format!("\"{marks}\""));
}

/// A config morphing the source into the target fitted on load as `fit` (a TOML value) says.
fn fit_config_with(dir: &Path, fit: &str) {
    std::fs::write(
        dir.join("run.toml"),
        format!(
            "[models]\nsource = \"source.ply\"\ntarget = {{ path = \"target.obj\", fit = {fit} }}\n[sequence]\nframes = 3\n[output]\ndir = \"out\"\nmetrics = false\n"
        ),
    )
    .unwrap();
}

/// The cache files under `dir/cache/fit`.
fn cache_files(dir: &Path) -> Vec<std::path::PathBuf> {
    std::fs::read_dir(dir.join("cache").join("fit"))
        .map(|entries| entries.map(|e| e.unwrap().path()).collect())
        .unwrap_or_default()
}

#[test]
fn a_config_model_is_fitted_on_load_once_and_checked() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    inputs(dir);
    fit_config(dir, "marks.txt");
    let out = psi(dir, &["run", "run.toml", "-q"]);
    assert!(out.status.success(), "{}", stderr(&out, dir));
    assert_eq!(cache_files(dir).len(), 1);
    // The manifest names the landmarks file the target was fitted from, with its hash.
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("out/manifest.json")).unwrap()).unwrap();
    let marks = &manifest["inputs"][1]["landmarks"];
    assert_eq!(
        marks["blake3"].as_str(),
        Some(blake3::hash(landmarks().as_bytes()).to_hex().as_str()),
        "{manifest}"
    );
    assert!(
        manifest["inputs"][0].get("landmarks").is_none(),
        "{manifest}"
    );
    // The last frame is the target model: the same positions as `psi fit` writes.
    let fit = psi_fit(dir, &["-q"]);
    assert!(fit.status.success(), "{}", stderr(&fit, dir));
    let fitted = psi_io::read_mesh(dir.join("fitted.ply")).unwrap().mesh;
    let last = psi_io::read_mesh(dir.join("out/frames/0002.ply")).unwrap();
    let source = psi_io::read_mesh(dir.join("source.ply")).unwrap();
    assert_eq!(last.mesh.faces(), source.mesh.faces());
    assert_eq!(last.attributes, source.attributes);
    let diag = fitted.bbox_diagonal();
    for (p, q) in last.mesh.positions().iter().zip(fitted.positions()) {
        assert!(p.distance(*q) < 1e-6 * diag, "{p} against {q}");
    }
    // `psi check` reports the fit's quality, from the cache.
    let check = psi(dir, &["check", "run.toml"]);
    assert!(check.status.success(), "{}", stderr(&check, dir));
    let text = crate::util::stdout(&check, dir);
    assert!(
        text.contains(
            "target: the reference model fitted onto <tmp>/target.obj from <tmp>/marks.txt (from the cache):\n  distance to the target: max "
        ),
        "{text}"
    );
    assert!(text.contains("flipped faces: 0 of 1536"), "{text}");
    assert!(text.contains("all 2 inputs correspond"), "{text}");
    // A changed landmarks file is another fit, with a cache file of its own.
    let moved: String = landmarks().replacen("0 ", "0  ", 1);
    std::fs::write(dir.join("marks2.txt"), moved).unwrap();
    fit_config(dir, "marks2.txt");
    let again = psi(dir, &["check", "run.toml"]);
    assert!(again.status.success(), "{}", stderr(&again, dir));
    assert!(!crate::util::stdout(&again, dir).contains("(from the cache)"));
    assert_eq!(cache_files(dir).len(), 2);
}

#[test]
fn a_config_fit_that_fails_names_the_model_and_where() {
    let dir = tempfile::tempdir().unwrap();
    let dir = dir.path();
    inputs(dir);
    std::fs::write(dir.join("bad.txt"), "0 1 2\n5 x\n").unwrap();
    fit_config(dir, "bad.txt");
    let out = psi(dir, &["run", "run.toml", "-q"]);
    assert_eq!(out.status.code(), Some(1));
    let text = stderr(&out, dir);
    assert!(
        text.contains("model \"target\" (<tmp>/target.obj): fitting the reference model onto it failed: <tmp>/bad.txt: line 1: "),
        "{text}"
    );
    assert!(
        text.contains("<tmp>/bad.txt: line 2: \"x\" is not a vertex id"),
        "{text}"
    );
    // Landmarks that put two far vertices in each other's place: the fit folds.
    let mut lines: Vec<String> = landmarks().lines().map(str::to_string).collect();
    let (a, b) = (lines[1].clone(), lines[5].clone());
    let (ia, pa) = a.split_once(' ').unwrap();
    let (ib, pb) = b.split_once(' ').unwrap();
    lines[1] = format!("{ia} {pb}");
    lines[5] = format!("{ib} {pa}");
    std::fs::write(dir.join("swapped.txt"), lines.join("\n")).unwrap();
    fit_config(dir, "swapped.txt");
    for args in [&["run", "run.toml", "-q"][..], &["check", "run.toml"]] {
        let out = psi(dir, args);
        assert_eq!(out.status.code(), Some(1), "{args:?}");
        let text = stderr(&out, dir);
        assert!(
            text.contains(
                "model \"target\" (<tmp>/target.obj): fitting the reference model onto it failed: "
            ),
            "{text}"
        );
        assert!(text.contains("the fit fails its bounds:"), "{text}");
        assert!(text.contains("; region: vertices "), "{text}");
    }
    // The config's own bounds: the fit that passes the defaults fails a tighter one.
    fit_config_with(dir, "{ landmarks = \"marks.txt\", max_distance = 1e-6 }");
    let out = psi(dir, &["check", "run.toml"]);
    assert_eq!(out.status.code(), Some(1));
    let text = stderr(&out, dir);
    assert!(
        text.contains("the fit fails its bounds:\n  distance to the target "),
        "{text}"
    );
    assert!(
        text.contains("exceeds 1.000e-6; worst at source vertex "),
        "{text}"
    );
    assert!(cache_files(dir).is_empty());
    assert!(!dir.join("out/frames").exists());
}

/// The bundled example `configs/avatars-fit.toml` fits avatar_001 onto a remeshed avatar_005;
/// cfg-avatars' own avatar_005 (same connectivity as avatar_001) is the truth it must find.
#[test]
fn the_bundled_avatar_fit_finds_the_true_body() {
    let Some(data) = data() else { return };
    let dir = tempfile::tempdir().unwrap();
    let config = crate::util::config_copy("avatars-fit.toml", dir.path(), 2);
    let out = psi(dir.path(), &["check", config.to_str().unwrap()]);
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    assert!(
        crate::util::stdout(&out, dir.path()).contains("flipped faces: 0 of 55152"),
        "{}",
        crate::util::stdout(&out, dir.path())
    );
    let out = psi(dir.path(), &["run", config.to_str().unwrap(), "-q"]);
    assert!(out.status.success(), "{}", stderr(&out, dir.path()));
    let fitted = psi_io::read_mesh(dir.path().join("out/frames/0001.ply"))
        .unwrap()
        .mesh;
    let truth = psi_io::read_mesh(data.join("cfg-avatars/avatar_005.ply"))
        .unwrap()
        .mesh;
    let diag = truth.bbox_diagonal();
    let errors: Vec<f64> = fitted
        .positions()
        .iter()
        .zip(truth.positions())
        .map(|(p, q)| p.distance(*q) / diag)
        .collect();
    let mean = errors.iter().sum::<f64>() / errors.len() as f64;
    let max = errors.iter().copied().fold(0.0, f64::max);
    eprintln!("avatar fit against the truth: mean {mean:.2e}, max {max:.2e} of the diagonal");
    assert!(mean < 5e-3 && max < 4e-2, "mean {mean}, max {max}");
}
