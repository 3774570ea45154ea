//! The messages users read when a configuration is wrong, snapshot by snapshot, and the plans
//! made from correct ones.

use std::path::{Path, PathBuf};

use psi_config::{Easing, InputRole, Keyframe, Mode, Rest, Selection, WeightPolicy};
use psi_io::FileKind;
use psi_morph::{SolverKind, Translation};

/// A folder with two (empty) model files, `a.ply` and `b.ply`, and `c.ply`.
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for name in ["a.ply", "b.ply", "c.ply", "edit.ply", "arm.txt"] {
            std::fs::write(dir.path().join(name), "").unwrap();
        }
        Self { dir }
    }

    fn file(&self) -> PathBuf {
        self.dir.path().join("run.toml")
    }

    fn plan(&self, toml: &str) -> psi_config::Plan {
        psi_config::parse(toml, &self.file()).unwrap_or_else(|e| panic!("{e}"))
    }

    /// The error text with the folder replaced by `<dir>`.
    fn errors(&self, toml: &str) -> String {
        let err = psi_config::parse(toml, &self.file()).unwrap_err();
        err.to_string()
            .replace(&self.dir.path().display().to_string(), "<dir>")
    }
}

const MODELS: &str = "[models]\na = \"a.ply\"\nb = \"b.ply\"\nc = \"c.ply\"\n";

#[test]
fn minimal_config_gets_the_defaults() {
    let f = Fixture::new();
    let plan = f.plan(&format!("{MODELS}[sequence]\nframes = 10\n"));
    assert_eq!(plan.models.len(), 3);
    assert_eq!(plan.models[0].path, f.dir.path().join("a.ply"));
    assert_eq!(plan.sequence.frames, 10);
    assert_eq!(
        plan.sequence.mode,
        Mode::Keys {
            keys: vec![0, 1, 2],
            times: vec![0.0, 0.5, 1.0],
            easing: Easing::Linear
        }
    );
    assert_eq!(plan.solver, SolverKind::Cholesky);
    assert_eq!(plan.output.dir, f.dir.path().join("out"));
    assert_eq!(plan.output.mesh, vec![FileKind::Ply]);
    assert!(plan.output.metrics && plan.output.preview.is_none());
    assert_eq!(plan.method.domain, 0);
    assert_eq!(plan.method.translation, None);
}

#[test]
fn full_config_is_read_in_every_part() {
    let f = Fixture::new();
    let plan = f.plan(&format!(
        r#"{MODELS}
[sequence]
frames = 30
keys = ["a", "c"]
times = [0.0, 1.0]
easing = "smoothstep"
rest = "frozen"

[method]
interpolator = "poisson"
domain = "c"
translation = {{ anchor = [1, 2, 3] }}
rotation = "consistent"

[solver]
kind = "cg"
tolerance = 1e-8

[output]
dir = "renders/run1"
mesh = ["ply", "obj"]
ply = "ascii"
precision = "double"
command = ["echo", "{{path}}"]

[output.preview]
format = ["exr", "png"]
width = 320
height = 240
projection = "orthographic"
every = 2

[[regions]]
name = "arm"
vertices = "arm.txt"
falloff = 0.05
start = 0.2
end = 0.6
turns = 1

[deformation]
edited = "edit.ply"
weight = [{{ at = 0.0, weight = 0.0 }}, {{ at = 1.0, weight = 1.0 }}]
"#
    ));
    assert_eq!(plan.sequence.rest, Rest::Frozen);
    assert_eq!(
        plan.sequence.mode,
        Mode::Keys {
            keys: vec![0, 2],
            times: vec![0.0, 1.0],
            easing: Easing::Smoothstep
        }
    );
    assert_eq!(plan.method.domain, 2);
    assert_eq!(
        plan.method.translation,
        Some(Translation::Anchor(vec![1, 2, 3]))
    );
    assert_eq!(
        plan.solver,
        SolverKind::ConjugateGradient {
            tolerance: 1e-8,
            max_iterations: 20_000
        }
    );
    assert_eq!(plan.output.dir, f.dir.path().join("renders/run1"));
    assert!(plan.output.ply.ascii && plan.output.ply.double);
    assert_eq!(
        plan.output.command.as_deref(),
        Some(&["echo".to_string(), "{path}".to_string()][..])
    );
    let p = plan.output.preview.unwrap();
    assert!(p.exr && p.png && p.fov.is_none());
    assert_eq!((p.width, p.height, p.every), (320, 240, 2));
    assert_eq!(plan.regions.len(), 1);
    assert_eq!(
        plan.regions[0].selection,
        Selection::Vertices(f.dir.path().join("arm.txt"))
    );
    assert_eq!(
        (
            plan.regions[0].start,
            plan.regions[0].end,
            plan.regions[0].turns
        ),
        (0.2, 0.6, 1)
    );
    assert_eq!(
        plan.deformation.unwrap().weight,
        vec![
            Keyframe {
                at: 0.0,
                value: 0.0
            },
            Keyframe {
                at: 1.0,
                value: 1.0
            }
        ]
    );
}

#[test]
fn blend_weights_are_per_model() {
    let f = Fixture::new();
    let plan = f.plan(&format!(
        "{MODELS}[sequence]\nframes = 3\nmode = \"blend\"\n[[sequence.weights]]\nat = 0.0\na = 1.0\n[[sequence.weights]]\nat = 1.0\na = 0.2\nb = 0.3\nc = 0.5\n"
    ));
    match plan.sequence.mode {
        Mode::Blend { keyframes, policy } => {
            assert_eq!(policy, WeightPolicy::Strict);
            assert_eq!(keyframes[0].value, vec![1.0, 0.0, 0.0]);
            assert_eq!(keyframes[1].value, vec![0.2, 0.3, 0.5]);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn typo_names_line_key_and_suggestion() {
    let f = Fixture::new();
    assert_eq!(
        f.errors(&format!(
            "{MODELS}[sequence]\nframes = 10\nkyes = [\"a\", \"b\"]\n"
        )),
        "1 problem in the configuration:\n  <dir>/run.toml:7: sequence.kyes: unknown key (did you mean `keys`?)"
    );
}

#[test]
fn every_error_is_collected() {
    let f = Fixture::new();
    let text = f.errors(
        r#"[models]
a = "a.ply"
b = "missing.ply"

[sequence]
frames = "ten"
keys = ["a", "d"]
easing = "smoth"

[methd]
domain = "a"

[output]
mesh = ["ply", "stl"]
"#,
    );
    assert_eq!(
        text,
        "6 problems in the configuration:
  <dir>/run.toml:3: models.b: file <dir>/missing.ply does not exist
  <dir>/run.toml:6: sequence.frames: expected an integer, found a string
  <dir>/run.toml:8: sequence.easing: unknown value \"smoth\" (did you mean \"smoothstep\"?)
  <dir>/run.toml:7: sequence.keys: model \"d\" is not defined in [models] (defined: a, b)
  <dir>/run.toml:14: output.mesh: unknown value \"stl\" (expected one of `ply`, `obj`)
  <dir>/run.toml:10: methd: unknown key (did you mean `method`?)"
    );
}

#[test]
fn syntax_errors_have_a_line() {
    let f = Fixture::new();
    let text = f.errors("[models\na = 1\n");
    assert!(
        text.starts_with("1 problem in the configuration:\n  <dir>/run.toml:1: not valid TOML"),
        "{text}"
    );
}

#[test]
fn missing_sections_and_keys() {
    let f = Fixture::new();
    assert_eq!(
        f.errors("[output]\ndir = \"x\"\n"),
        "2 problems in the configuration:
  <dir>/run.toml:1: models: missing [models]: name = \"path\" for each input mesh
  <dir>/run.toml:1: sequence: missing [sequence] (at least `frames`)"
    );
    assert_eq!(
        f.errors(&format!("{MODELS}[sequence]\nframes = 0\n")),
        "1 problem in the configuration:\n  <dir>/run.toml:6: sequence.frames: at least one frame is needed"
    );
}

#[test]
fn blend_weights_that_do_not_sum_to_one_name_the_keyframe() {
    let f = Fixture::new();
    let text = f.errors(&format!(
        "{MODELS}[sequence]\nframes = 3\nmode = \"blend\"\n[[sequence.weights]]\nat = 0.5\na = 0.5\nb = 0.7\n[[sequence.weights]]\nat = 1.0\na = 1.5\nc = -0.5\n"
    ));
    assert_eq!(
        text,
        "2 problems in the configuration:
  <dir>/run.toml:8: sequence.weights[0].at: keyframe at 0.5 weights sum to 1.2 (a = 0.5, b = 0.7), not 1; set `normalize = true` or `extrapolate = true` in [sequence] to allow it
  <dir>/run.toml:12: sequence.weights[1].at: keyframe at 1 has negative weights for c; set `extrapolate = true` in [sequence] to allow them"
    );
    // Asking for it explicitly makes both fine.
    let ok = format!(
        "{MODELS}[sequence]\nframes = 3\nmode = \"blend\"\nextrapolate = true\n[[sequence.weights]]\nat = 0.5\na = 0.5\nb = 0.7\n[[sequence.weights]]\nat = 1.0\na = 1.5\nc = -0.5\n"
    );
    f.plan(&ok);
}

#[test]
fn keys_times_and_regions_are_cross_checked() {
    let f = Fixture::new();
    assert_eq!(
        f.errors(&format!("{MODELS}[sequence]\nframes = 3\nkeys = [\"a\", \"b\", \"c\"]\ntimes = [0.0, 1.0, 1.0]\n")),
        "1 problem in the configuration:\n  <dir>/run.toml:8: sequence.times: times must be strictly increasing"
    );
    assert_eq!(
        f.errors(&format!(
            "{MODELS}[sequence]\nframes = 3\n[[regions]]\nname = \"r\"\nsphere = {{ center = [0, 0], radius = 1 }}\nproperty = \"q\"\nstart = 0.5\nend = 0.5\n"
        )),
        "4 problems in the configuration:
  <dir>/run.toml:9: regions[0].sphere.center: center needs three coordinates
  <dir>/run.toml:7: regions[0].vertices: a region selects with exactly one of `vertices`, `sphere` and `property`; found 2
  <dir>/run.toml:7: regions[0].end: end (0.5) must be after start (0.5)
  <dir>: regions: local interpolation needs a two-key sequence; [sequence] keys has 3 keys"
            .replace("<dir>: regions", "<dir>/run.toml: regions")
    );
}

#[test]
fn solver_keys_belong_to_their_kind() {
    let f = Fixture::new();
    assert_eq!(
        f.errors(&format!(
            "{MODELS}[sequence]\nframes = 3\n[solver]\nkind = \"cholesky\"\ntolerance = 1e-6\n"
        )),
        "1 problem in the configuration:\n  <dir>/run.toml:9: solver.tolerance: only used with kind = \"cg\""
    );
}

#[test]
fn unreadable_file_is_reported() {
    let err = psi_config::load(Path::new("/nonexistent/psi.toml")).unwrap_err();
    assert!(
        err.to_string()
            .contains("/nonexistent/psi.toml: cannot read the configuration"),
        "{err}"
    );
}

#[test]
fn inline_tables_get_the_same_suggestions() {
    let f = Fixture::new();
    let text = f.errors(&format!(
        "{MODELS}[sequence]\nframes = 3\n[method]\ntranslation = {{ anchr = [1, 2] }}\n[deformation]\nedited = \"edit.ply\"\nweight = [{{ at = 0.0, wieght = 1.0 }}]\n"
    ));
    assert_eq!(
        text,
        "4 problems in the configuration:
  <dir>/run.toml:8: method.translation.anchor: missing `anchor = [vertex ids]`
  <dir>/run.toml:8: method.translation.anchr: unknown key (did you mean `anchor`?)
  <dir>/run.toml:11: deformation.weight[0].wieght: unknown key (did you mean `weight`?)
  <dir>/run.toml:11: deformation.weight[0]: each keyframe needs `at` and `weight`"
    );
}

#[test]
fn a_model_named_like_the_edit_is_another_input() {
    let f = Fixture::new();
    let plan = f.plan(
        "[models]\nedited = \"a.ply\"\nb = \"b.ply\"\n[sequence]\nframes = 3\n[deformation]\nedited = \"edit.ply\"\n",
    );
    let inputs = plan.input_files();
    let roles: Vec<_> = inputs.iter().map(|i| (i.name.as_str(), i.role)).collect();
    assert_eq!(
        roles,
        [
            ("edited", InputRole::Model(0)),
            ("b", InputRole::Model(1)),
            ("deformation.edited", InputRole::Edited)
        ]
    );
    assert_eq!(inputs[2].path, f.dir.path().join("edit.ply"));
}
