//! The multi-model modes through the whole pipeline: keys are hit exactly, a frozen rest stays
//! in place, blends and edits reduce to the two-model results, previews are valid EXR files.

use std::path::{Path, PathBuf};

use psi_mesh::{DVec3, TriMesh, shapes};
use psi_pipeline::{Silent, prepare};

/// The tear detector of psi-morph's tests.
#[path = "../../morph/tests/tear/mod.rs"]
mod tear;

/// Writes the meshes of a folder: a capped bar, the bar bent by 150°, and the bar twisted.
fn meshes(dir: &Path) -> (TriMesh, TriMesh, TriMesh) {
    let bar = shapes::bar(12, 30, 0.25, 4.0, true);
    let bent = shapes::bend_bar(&bar, 4.0, 150f64.to_radians());
    let twisted = shapes::twist_bar(&bar, 4.0, 1.0);
    let options = psi_io::PlyOptions {
        ascii: false,
        double: true,
    };
    for (name, m) in [("bar", &bar), ("bent", &bent), ("twisted", &twisted)] {
        psi_io::write_ply(
            dir.join(format!("{name}.ply")),
            m.positions(),
            m.faces(),
            &Default::default(),
            options,
        )
        .unwrap();
    }
    (bar, bent, twisted)
}

/// Runs `config` (models bar, bent, twisted in `dir`, double-precision output) and reads back
/// every frame.
fn run(dir: &Path, body: &str) -> Vec<TriMesh> {
    let config = format!(
        "[models]\nbar = \"bar.ply\"\nbent = \"bent.ply\"\ntwisted = \"twisted.ply\"\n{body}\n[output]\ndir = \"out\"\nprecision = \"double\"\nmetrics = false\n"
    );
    let path = dir.join("run.toml");
    std::fs::write(&path, &config).unwrap();
    let plan = psi_config::load(&path)
        .unwrap_or_else(|e| panic!("{e}"))
        .plan;
    let frames = plan.sequence.frames;
    let session = prepare(&plan, 2).unwrap_or_else(|e| panic!("{e}"));
    session
        .run_frames(&(0..frames).collect::<Vec<_>>(), 2, &config, &Silent)
        .unwrap();
    (0..frames)
        .map(|i| {
            psi_io::read_mesh(dir.join(format!("out/frames/{i:04}.ply")))
                .unwrap()
                .mesh
        })
        .collect()
}

fn max_dist(a: &[DVec3], b: &[DVec3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(p, q)| (*p - *q).length())
        .fold(0.0, f64::max)
}

#[test]
fn key_sequences_hit_every_key() {
    let dir = tempfile::tempdir().unwrap();
    let (bar, bent, twisted) = meshes(dir.path());
    let frames = run(
        dir.path(),
        "[sequence]\nframes = 9\nkeys = [\"bar\", \"bent\", \"twisted\"]\ntimes = [0.0, 0.25, 1.0]\neasing = \"smoothstep\"\n",
    );
    let diag = bar.bbox_diagonal();
    // t = 0, 0.25, 1 are frames 0, 2, 8.
    for (i, key) in [(0, &bar), (2, &bent), (8, &twisted)] {
        let d = max_dist(frames[i].positions(), key.positions());
        assert!(d <= 1e-9 * diag, "frame {i}: {d:e}");
    }
}

#[test]
fn two_model_blends_equal_the_pair_and_one_hot_weights_the_models() {
    let dir = tempfile::tempdir().unwrap();
    let (_, bent, twisted) = meshes(dir.path());
    let pair = run(
        dir.path(),
        "[sequence]\nframes = 5\nkeys = [\"bar\", \"bent\"]\n",
    );
    let blend = run(
        dir.path(),
        "[sequence]\nframes = 5\nmode = \"blend\"\n[[sequence.weights]]\nat = 0.0\nbar = 1.0\n[[sequence.weights]]\nat = 1.0\nbent = 1.0\n",
    );
    let diag = bent.bbox_diagonal();
    for (p, b) in pair.iter().zip(&blend) {
        assert!(max_dist(p.positions(), b.positions()) <= 1e-9 * diag);
    }
    let one_hot = run(
        dir.path(),
        "[sequence]\nframes = 2\nmode = \"blend\"\n[[sequence.weights]]\nat = 0.0\ntwisted = 1.0\n",
    );
    assert!(max_dist(one_hot[1].positions(), twisted.positions()) <= 1e-9 * diag);
}

#[test]
fn a_frozen_rest_stays_at_the_source_beyond_the_falloff() {
    let dir = tempfile::tempdir().unwrap();
    let (bar, _, _) = meshes(dir.path());
    // The region: the far end of the bar, listed by vertex id (x > 3).
    let ids: Vec<String> = (0..bar.vertex_count())
        .filter(|&v| bar.positions()[v].x > 3.0)
        .map(|v| v.to_string())
        .collect();
    std::fs::write(dir.path().join("tip.txt"), ids.join("\n")).unwrap();
    let falloff = 0.1;
    let frames = run(
        dir.path(),
        &format!(
            "[sequence]\nframes = 5\nkeys = [\"bar\", \"bent\"]\nrest = \"frozen\"\n[[regions]]\nname = \"tip\"\nvertices = \"tip.txt\"\nfalloff = {falloff}\nend = 0.5\n"
        ),
    );
    let diag = bar.bbox_diagonal();
    let reach = 3.0 - falloff * diag;
    let far: Vec<usize> = (0..bar.vertex_count())
        .filter(|&v| bar.positions()[v].x < reach - 0.1)
        .collect();
    assert!(far.len() > bar.vertex_count() / 3);
    for (i, frame) in frames.iter().enumerate() {
        for &v in &far {
            let d = (frame.positions()[v] - bar.positions()[v]).length();
            assert!(d <= 1e-9 * diag, "frame {i}, vertex {v} moved by {d:e}");
        }
    }
    // The tip did move, and is done by t = 0.5 (frame 2).
    let tip = bar.vertex_count() - 1;
    assert!((frames[2].positions()[tip] - bar.positions()[tip]).length() > 0.2 * diag);
    assert!(max_dist(&frames[2].positions()[tip..], &frames[4].positions()[tip..]) <= 1e-9 * diag);
}

#[test]
fn an_edit_of_weight_zero_changes_nothing() {
    let dir = tempfile::tempdir().unwrap();
    meshes(dir.path());
    let plain = run(
        dir.path(),
        "[sequence]\nframes = 3\nkeys = [\"bar\", \"bent\"]\n",
    );
    let edited = run(
        dir.path(),
        "[sequence]\nframes = 3\nkeys = [\"bar\", \"bent\"]\n[deformation]\nedited = \"twisted.ply\"\nweight = 0.0\n",
    );
    for (a, b) in plain.iter().zip(&edited) {
        assert!(max_dist(a.positions(), b.positions()) <= 1e-12 * a.bbox_diagonal());
    }
}

#[test]
fn previews_are_single_part_exr_with_depth() {
    let dir = tempfile::tempdir().unwrap();
    meshes(dir.path());
    run(
        dir.path(),
        "[sequence]\nframes = 3\nkeys = [\"bar\", \"bent\"]\n[output.preview]\nformat = [\"exr\", \"png\"]\nwidth = 64\nheight = 48\n",
    );
    let out: PathBuf = dir.path().join("out/preview");
    let image = psi_io::read_exr_channels(out.join("0001.exr")).unwrap();
    assert_eq!((image.width, image.height), (64, 48));
    let names: Vec<&str> = image.channels.iter().map(|(n, _)| n.as_str()).collect();
    assert_eq!(names, ["A", "B", "G", "R", "Z"]);
    let alpha = image.channel("A").unwrap();
    let covered = alpha.iter().filter(|&&a| a > 0.0).count();
    assert!(
        covered > 64 * 48 / 50 && covered < 64 * 48,
        "{covered} pixels covered"
    );
    let depth = image.channel("Z").unwrap();
    assert!(
        alpha
            .iter()
            .zip(depth)
            .all(|(a, z)| (*a > 0.0) == z.is_finite())
    );
    let png = psi_io::read_png_rgba8(out.join("0001.png")).unwrap();
    assert_eq!((png.width, png.height), (64, 48));
    assert!(out.join("sheet.png").is_file() && out.join("animation.gif").is_file());
}

/// Writes `bar.ply` and the bar twisted by `angle` at its far end as `twisted.ply` (the `bent`
/// model of [`run`] is the bar bent by 150°).
fn twisted_pair(dir: &Path, angle: f64) -> (TriMesh, TriMesh) {
    let (bar, _, _) = meshes(dir);
    let twisted = shapes::twist_bar(&bar, 4.0, angle);
    let options = psi_io::PlyOptions {
        ascii: false,
        double: true,
    };
    psi_io::write_ply(
        dir.join("twisted.ply"),
        twisted.positions(),
        twisted.faces(),
        &Default::default(),
        options,
    )
    .unwrap();
    (bar, twisted)
}

#[test]
fn consistent_rotations_do_not_tear_a_190_degree_twist() {
    let dir = tempfile::tempdir().unwrap();
    let (bar, twisted) = twisted_pair(dir.path(), 190f64.to_radians());
    let check = tear::TearCheck::new(&bar, &twisted);
    let body =
        "[sequence]\nframes = 5\nkeys = [\"bar\", \"twisted\"]\n[method]\nrotation = \"ROT\"\n";
    let tears = |rotation: &str| -> usize {
        let frames = run(dir.path(), &body.replace("ROT", rotation));
        (1..4)
            .map(|i| {
                check
                    .measure(frames[i].positions(), i as f64 / 4.0)
                    .edges_beyond
            })
            .sum()
    };
    assert_eq!(tears("consistent"), 0);
    assert!(
        tears("shortest") > 0,
        "the paper's shortest rotations tear here"
    );
}

#[test]
fn a_region_with_an_extra_turn_goes_round_once_more() {
    let dir = tempfile::tempdir().unwrap();
    // The far end turns by 60°; with `turns = 1` in a region holding the whole bar it turns by
    // 420°, so half-way the tip has turned by 210° instead of 30°.
    let (bar, _) = twisted_pair(dir.path(), 60f64.to_radians());
    let body = "[sequence]\nframes = 3\nkeys = [\"bar\", \"twisted\"]\n[[regions]]\nname = \"all\"\nsphere = { center = [2.0, 0.0, 0.0], radius = 10.0 }\nTURNS";
    let half = |turns: &str| run(dir.path(), &body.replace("TURNS", turns))[1].clone();
    // The far ring of the bar: its angle about the x axis, against the straight bar's.
    let ring: Vec<usize> = (0..bar.vertex_count())
        .filter(|&v| {
            (bar.positions()[v].x - 4.0).abs() < 1e-9
                && bar.positions()[v].y.abs() + bar.positions()[v].z.abs() > 0.1
        })
        .collect();
    let turn = |m: &TriMesh| -> f64 {
        let v = ring[0];
        let (p, q) = (bar.positions()[v], m.positions()[v]);
        let a = q.z.atan2(q.y) - p.z.atan2(p.y);
        a.rem_euclid(std::f64::consts::TAU).to_degrees()
    };
    assert!((turn(&half("")) - 30.0).abs() < 2.0, "{}", turn(&half("")));
    assert!(
        (turn(&half("turns = 1\n")) - 210.0).abs() < 2.0,
        "{}",
        turn(&half("turns = 1\n"))
    );
}
