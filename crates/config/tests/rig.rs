//! `[sequence] mode = "rig"`: plans from a take or from keyframes, and the messages of every
//! mistake, in the config or in the take.

use std::path::PathBuf;

use psi_config::{Keyframe, Mode, RigWeights};
use psi_curves::Role;

/// A folder with a base and two targets (empty files: the config does not read meshes).
struct Fixture {
    dir: tempfile::TempDir,
}

impl Fixture {
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        for name in ["neutral.ply", "eyeBlink_L.ply", "jawOpen.ply"] {
            std::fs::write(dir.path().join(name), "").unwrap();
        }
        std::fs::create_dir(dir.path().join("takes")).unwrap();
        Self { dir }
    }

    fn file(&self) -> PathBuf {
        self.dir.path().join("rig.toml")
    }

    fn take(&self, text: &str) {
        std::fs::write(self.dir.path().join("takes/take.csv"), text).unwrap();
    }

    fn plan(&self, sequence: &str) -> psi_config::Plan {
        psi_config::parse(&toml(sequence), &self.file()).unwrap_or_else(|e| panic!("{e}"))
    }

    fn errors(&self, sequence: &str) -> String {
        let err = psi_config::parse(&toml(sequence), &self.file()).unwrap_err();
        err.to_string()
            .replace(&self.dir.path().display().to_string(), "<dir>")
    }
}

fn toml(sequence: &str) -> String {
    format!(
        "[models]\nneutral = \"neutral.ply\"\neyeBlink_L = \"eyeBlink_L.ply\"\njawOpen = \"jawOpen.ply\"\n[sequence]\nmode = \"rig\"\n{sequence}"
    )
}

const TAKE: &str = "Timecode,BlendShapeCount,EyeBlinkLeft,JawOpen,HeadYaw\n\
    00:00:01:00.000,61,0.1,0.0,0.2\n\
    00:00:01:01.000,61,0.5,0.25,0.2\n\
    00:00:01:02.000,61,1.0,0.5,0.1\n";

#[test]
fn a_take_gives_the_frames_and_the_mapping() {
    let f = Fixture::new();
    f.take(TAKE);
    let plan = f.plan("curves = \"takes/take.csv\"\nfps = 30\n");
    assert_eq!(plan.sequence.frames, 3);
    let Mode::Rig(RigWeights::Curves(curves)) = &plan.sequence.mode else {
        panic!("{:?}", plan.sequence.mode);
    };
    assert_eq!(curves.take.path(), f.dir.path().join("takes/take.csv"));
    assert_eq!(curves.fps, Some(30.0));
    assert_eq!(curves.rate(), Some(30.0));
    let roles: Vec<&Role> = curves
        .take
        .mapping()
        .columns()
        .iter()
        .map(|c| &c.role)
        .collect();
    assert!(matches!(roles[1], Role::Ignored));
    assert!(matches!(roles[2], Role::Drives { targets, .. } if targets == &[0]));
    assert!(matches!(roles[3], Role::Drives { targets, .. } if targets == &[1]));
    // `frames` may repeat the row count.
    assert_eq!(
        f.plan("curves = \"takes/take.csv\"\nframes = 3\n")
            .sequence
            .frames,
        3
    );
}

#[test]
fn columns_map_what_the_names_miss() {
    let f = Fixture::new();
    f.take("frame,blink,Jaw_Open,other\n0,0.5,0.1,3\n1,0.2,0.3,4\n");
    let plan = f.plan(
        "curves = \"takes/take.csv\"\n[sequence.columns]\nblink = \"eyeBlink_L\"\nJaw_Open = [\"jawOpen\"]\nother = []\n",
    );
    let Mode::Rig(RigWeights::Curves(curves)) = &plan.sequence.mode else {
        panic!();
    };
    let describe = curves.take.mapping().describe();
    assert_eq!(describe[1], "blink → eyeBlink_L ([sequence.columns])");
    assert!(curves.take.mapping().warnings().is_empty(), "{describe:?}");
}

#[test]
fn keyframes_drive_a_rig_without_a_take() {
    let f = Fixture::new();
    let plan = f.plan(
        "frames = 5\n[[sequence.weights]]\nat = 0.0\n[[sequence.weights]]\nat = 1.0\njawOpen = 1.5\neyeBlink_L = -0.2\n",
    );
    assert_eq!(
        plan.sequence.mode,
        Mode::Rig(RigWeights::Keyframes(vec![
            Keyframe {
                at: 0.0,
                value: vec![0.0, 0.0, 0.0]
            },
            Keyframe {
                at: 1.0,
                value: vec![0.0, -0.2, 1.5]
            },
        ]))
    );
}

#[test]
fn config_mistakes_name_the_file_line_and_key() {
    let f = Fixture::new();
    f.take(TAKE);
    insta_like(
        &f.errors("curves = \"takes/take.csv\"\nframes = 4\n"),
        "<dir>/rig.toml:8: sequence.frames: frames = 4, but the take has 3 rows (one frame per row); leave `frames` out",
    );
    insta_like(
        &f.errors(
            "curves = \"takes/take.csv\"\nfps = 0\n[[sequence.weights]]\nat = 0.0\njawOpen = 1.0\n",
        ),
        "<dir>/rig.toml:8: sequence.fps: `fps` must be a positive number\n  <dir>/rig.toml:7: sequence.weights: give the weights either as `curves` (a take) or as [[sequence.weights]] keyframes, not both",
    );
    insta_like(
        &f.errors("frames = 2\n[[sequence.weights]]\nat = 0.0\nneutral = 1.0\n"),
        "<dir>/rig.toml:10: sequence.weights[0].neutral: \"neutral\" is the rig's base: its weight is 1 minus the targets' weights",
    );
    insta_like(
        &f.errors("frames = 2\n"),
        "<dir>/rig.toml:5: sequence.weights: mode = \"rig\" needs `curves` (a take) or at least one [[sequence.weights]] keyframe",
    );
    insta_like(
        &f.errors("curves = \"takes/take.csv\"\n[sequence.columns]\nJawOpen = \"neutral\"\n"),
        "<dir>/rig.toml:9: sequence.columns.JawOpen: \"neutral\" is the rig's base, which no column drives",
    );
    let none = Fixture::new();
    assert!(
        none.errors("curves = \"takes/missing.csv\"\n")
            .contains("takes/missing.csv: cannot open the take"),
    );
    // Rig keys in another mode.
    let other = psi_config::parse(
        "[models]\na = \"neutral.ply\"\nb = \"jawOpen.ply\"\n[sequence]\nframes = 2\ncurves = \"x.csv\"\n",
        &f.file(),
    )
    .unwrap_err()
    .to_string();
    assert!(
        other.contains("sequence.curves: only used with mode = \"rig\""),
        "{other}"
    );
}

#[test]
fn a_bad_cell_names_the_take_its_line_row_and_column() {
    let f = Fixture::new();
    for (row, expected) in [
        (
            "00:00:01:01.000,61,x,0.25,0.2",
            "<dir>/takes/take.csv:3: row 2, column EyeBlinkLeft: \"x\" is not a number",
        ),
        (
            "00:00:01:01.000,61,NaN,0.25,0.2",
            "<dir>/takes/take.csv:3: row 2, column EyeBlinkLeft: NaN is not a finite weight",
        ),
        (
            "00:00:01:01.000,61,0.5",
            "<dir>/takes/take.csv:3: row 2: 3 cells, the header has 5",
        ),
        (
            "00:00:01:01.000,61,0.5,,0.2",
            "<dir>/takes/take.csv:3: row 2, column JawOpen: the cell is empty",
        ),
        (
            "1:01,61,0.5,0.25,0.2",
            "<dir>/takes/take.csv:3: row 2, column Timecode: \"1:01\" is not a timecode (HH:MM:SS:FF, e.g. 07:44:57:02.944)",
        ),
    ] {
        let lines: Vec<&str> = TAKE.lines().collect();
        f.take(&format!(
            "{}\n{}\n{row}\n{}\n",
            lines[0], lines[1], lines[3]
        ));
        insta_like(&f.errors("curves = \"takes/take.csv\"\n"), expected);
    }
    f.take("");
    assert!(
        f.errors("curves = \"takes/take.csv\"\n")
            .contains("the file is empty")
    );
    f.take("Timecode,EyeBlinkLeft\n");
    assert!(
        f.errors("curves = \"takes/take.csv\"\n")
            .contains("no rows")
    );
}

/// Compares a config error report with the expected problems (after its count line).
fn insta_like(report: &str, expected: &str) {
    let body = report.split_once('\n').map_or(report, |(_, b)| b).trim();
    assert_eq!(body, expected, "{report}");
}
