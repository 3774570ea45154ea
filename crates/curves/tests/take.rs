//! Takes read from files: a Live Link Face take against the ICT-FaceKit rig's target names, plain
//! takes, and every kind of bad cell.

use std::path::PathBuf;

use psi_curves::{Role, Rule, Take, TimeKind};

/// ARKit's 52 blend shapes, in Live Link Face's column order.
const ARKIT: &[&str] = &[
    "EyeBlinkLeft",
    "EyeLookDownLeft",
    "EyeLookInLeft",
    "EyeLookOutLeft",
    "EyeLookUpLeft",
    "EyeSquintLeft",
    "EyeWideLeft",
    "EyeBlinkRight",
    "EyeLookDownRight",
    "EyeLookInRight",
    "EyeLookOutRight",
    "EyeLookUpRight",
    "EyeSquintRight",
    "EyeWideRight",
    "JawForward",
    "JawRight",
    "JawLeft",
    "JawOpen",
    "MouthClose",
    "MouthFunnel",
    "MouthPucker",
    "MouthRight",
    "MouthLeft",
    "MouthSmileLeft",
    "MouthSmileRight",
    "MouthFrownLeft",
    "MouthFrownRight",
    "MouthDimpleLeft",
    "MouthDimpleRight",
    "MouthStretchLeft",
    "MouthStretchRight",
    "MouthRollLower",
    "MouthRollUpper",
    "MouthShrugLower",
    "MouthShrugUpper",
    "MouthPressLeft",
    "MouthPressRight",
    "MouthLowerDownLeft",
    "MouthLowerDownRight",
    "MouthUpperUpLeft",
    "MouthUpperUpRight",
    "BrowDownLeft",
    "BrowDownRight",
    "BrowInnerUp",
    "BrowOuterUpLeft",
    "BrowOuterUpRight",
    "CheekPuff",
    "CheekSquintLeft",
    "CheekSquintRight",
    "NoseSneerLeft",
    "NoseSneerRight",
    "TongueOut",
];

/// Live Link Face's columns after the 52 shapes: the rotations psi reads and ignores.
const ROTATIONS: &[&str] = psi_curves::IGNORED.split_at(1).1;

/// The ICT-FaceKit rig's 57 targets (the files of ict-facekit-rig but the neutral).
const ICT: &[&str] = &[
    "PupilDilate_L",
    "PupilDilate_R",
    "browDown_L",
    "browDown_R",
    "browInnerUp_L",
    "browInnerUp_R",
    "browOuterUp_L",
    "browOuterUp_R",
    "cheekPuff_L",
    "cheekPuff_R",
    "cheekRaiser_L",
    "cheekRaiser_R",
    "cheekSquint_L",
    "cheekSquint_R",
    "eyeBlink_L",
    "eyeBlink_R",
    "eyeLookDown_L",
    "eyeLookDown_R",
    "eyeLookIn_L",
    "eyeLookIn_R",
    "eyeLookOut_L",
    "eyeLookOut_R",
    "eyeLookUp_L",
    "eyeLookUp_R",
    "eyeSquint_L",
    "eyeSquint_R",
    "eyeWide_L",
    "eyeWide_R",
    "jawForward",
    "jawLeft",
    "jawOpen",
    "jawRight",
    "mouthClose",
    "mouthDimple_L",
    "mouthDimple_R",
    "mouthFrown_L",
    "mouthFrown_R",
    "mouthFunnel",
    "mouthLeft",
    "mouthLowerDown_L",
    "mouthLowerDown_R",
    "mouthPress_L",
    "mouthPress_R",
    "mouthPucker",
    "mouthRight",
    "mouthRollLower",
    "mouthRollUpper",
    "mouthShrugLower",
    "mouthShrugUpper",
    "mouthSmile_L",
    "mouthSmile_R",
    "mouthStretch_L",
    "mouthStretch_R",
    "mouthUpperUp_L",
    "mouthUpperUp_R",
    "noseSneer_L",
    "noseSneer_R",
];

fn strings(list: &[&str]) -> Vec<String> {
    list.iter().map(|s| s.to_string()).collect()
}

fn write(dir: &tempfile::TempDir, name: &str, text: &str) -> PathBuf {
    let path = dir.path().join(name);
    std::fs::write(&path, text).unwrap();
    path
}

/// A Live Link Face take of `rows` rows at 60 rows a second (timecodes at 30 frames a second
/// with half-frame fractions, as the app writes them); shape `s` has weight `(row + s) / 1000`.
fn live_link(rows: usize) -> String {
    let mut text = String::from("Timecode,BlendShapeCount");
    for name in ARKIT.iter().chain(ROTATIONS) {
        text.push(',');
        text.push_str(name);
    }
    text.push('\n');
    for r in 0..rows {
        let second = 7 + r / 60;
        let frame = (r % 60) / 2;
        let half = if r % 2 == 0 { "000" } else { "500" };
        text.push_str(&format!("07:44:{second:02}:{frame:02}.{half},61"));
        for s in 0..ARKIT.len() {
            text.push_str(&format!(",{}", (r + s) as f64 / 1000.0));
        }
        for _ in ROTATIONS {
            text.push_str(",0.01");
        }
        text.push('\n');
    }
    text
}

#[test]
fn a_live_link_take_drives_the_ict_rig() {
    assert_eq!(ARKIT.len(), 52);
    let dir = tempfile::tempdir().unwrap();
    let path = write(&dir, "take.csv", &live_link(200));
    let targets = strings(ICT);
    let take = Take::open(&path, &targets, &[]).unwrap();
    assert_eq!(take.len(), 200);
    assert_eq!(take.rate(), Some(60.0));
    let mapping = take.mapping();
    assert_eq!(mapping.time(), Some((0, TimeKind::Timecode)));
    let undriven: Vec<&str> = (0..ICT.len())
        .filter(|&t| mapping.driver(t).is_none())
        .map(|t| ICT[t])
        .collect();
    assert_eq!(
        undriven,
        [
            "PupilDilate_L",
            "PupilDilate_R",
            "cheekRaiser_L",
            "cheekRaiser_R"
        ]
    );
    let unmatched: Vec<&str> = mapping
        .columns()
        .iter()
        .filter(|c| c.role == Role::Unmatched)
        .map(|c| c.name.as_str())
        .collect();
    assert_eq!(unmatched, ["TongueOut"]);
    let column = |name: &str| mapping.columns().iter().find(|c| c.name == name).unwrap();
    assert!(matches!(
        column("EyeBlinkLeft").role,
        Role::Drives {
            rule: Rule::Convention,
            ..
        }
    ));
    assert!(matches!(
        column("CheekPuff").role,
        Role::Drives {
            rule: Rule::Pair,
            ..
        }
    ));
    assert!(matches!(
        column("JawOpen").role,
        Role::Drives {
            rule: Rule::Case,
            ..
        }
    ));
    assert_eq!(column("HeadYaw").role, Role::Ignored);

    let mut weights = vec![f64::NAN; targets.len()];
    let mut rows = take.rows().unwrap();
    rows.skip_to(150).unwrap();
    assert_eq!(rows.next_into(&mut weights).unwrap(), Some(150));
    let at = |name: &str| weights[ICT.iter().position(|t| *t == name).unwrap()];
    let arkit = |name: &str| ARKIT.iter().position(|t| *t == name).unwrap();
    assert_eq!(
        at("eyeBlink_L"),
        (150 + arkit("EyeBlinkLeft")) as f64 / 1000.0
    );
    assert_eq!(
        at("browInnerUp_R"),
        (150 + arkit("BrowInnerUp")) as f64 / 1000.0
    );
    assert_eq!(at("cheekRaiser_L"), 0.0);
    let mut last = None;
    while let Some(frame) = rows.next_into(&mut weights).unwrap() {
        last = Some(frame);
    }
    assert_eq!(last, Some(199));
}

#[test]
fn plain_takes_have_a_frame_or_time_column() {
    let dir = tempfile::tempdir().unwrap();
    let targets = strings(&["jaw", "smile"]);
    let path = write(
        &dir,
        "a.csv",
        "time,jaw,smile\n0.0,0,1\n0.5,1.5,-0.25\n1.0,0,0\n",
    );
    let take = Take::open(&path, &targets, &[]).unwrap();
    assert_eq!((take.len(), take.rate()), (3, Some(2.0)));
    let mut rows = take.rows().unwrap();
    let mut w = [0.0; 2];
    rows.next_into(&mut w).unwrap();
    rows.next_into(&mut w).unwrap();
    assert_eq!(w, [1.5, -0.25]);

    let path = write(&dir, "b.csv", "# a comment line\nframe,smile\n1,0.5\n2,1\n");
    let take = Take::open(&path, &targets, &[]).unwrap();
    assert_eq!((take.len(), take.rate()), (2, None));
    assert_eq!(take.mapping().driver(0), None);
}

#[test]
fn bad_cells_name_line_row_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let targets = strings(&["jaw", "smile"]);
    let cases = [
        (
            "frame,jaw,smile\n0,0.1,0.2\n1,abc,0.2\n",
            "line 3 (row 2), column jaw: \"abc\" is not a number",
        ),
        (
            "frame,jaw,smile\n0,NaN,0.2\n",
            "line 2 (row 1), column jaw: NaN is not a finite weight",
        ),
        (
            "frame,jaw,smile\n0,0.1,inf\n",
            "line 2 (row 1), column smile: inf is not a finite weight",
        ),
        (
            "frame,jaw,smile\n0,0.1\n",
            "line 2 (row 1): 2 cells, the header has 3",
        ),
        (
            "frame,jaw,smile\n0,0.1,0.2,7\n",
            "line 2 (row 1): 4 cells, the header has 3",
        ),
        (
            "frame,jaw,smile\n0,,0.2\n",
            "line 2 (row 1), column jaw: the cell is empty",
        ),
        (
            "frame,jaw,smile\nx,0.1,0.2\n",
            "line 2 (row 1), column frame: \"x\" is not a whole frame number",
        ),
        (
            "Timecode,jaw\n25:00:00:00,1\n",
            "column Timecode: \"25:00:00:00\" is not a timecode",
        ),
        ("frame,jaw,smile\n", "the take has a header but no rows"),
        ("", "the file is empty"),
        (
            "frame,jaw,jaw\n0,1,1\n",
            "line 1, column jaw: columns 2 and 3 have the same name",
        ),
    ];
    for (i, (text, expected)) in cases.iter().enumerate() {
        let path = write(&dir, &format!("bad{i}.csv"), text);
        let e = Take::open(&path, &targets, &[]).unwrap_err().to_string();
        assert!(e.starts_with(&path.display().to_string()), "{e}");
        assert!(e.contains(expected), "case {i}: {e}\nexpected: {expected}");
    }
    let missing = dir.path().join("missing.csv");
    let e = Take::open(&missing, &targets, &[]).unwrap_err().to_string();
    assert!(e.contains("missing.csv: cannot open the take"), "{e}");
}

#[test]
fn a_take_that_changes_while_read_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let targets = strings(&["jaw"]);
    let path = write(&dir, "t.csv", "frame,jaw\n0,0\n1,1\n2,0\n");
    let take = Take::open(&path, &targets, &[]).unwrap();
    std::fs::write(&path, "frame,jaw\n0,0\n1,oops\n").unwrap();
    let mut rows = take.rows().unwrap();
    let mut w = [0.0];
    assert_eq!(rows.next_into(&mut w).unwrap(), Some(0));
    let e = rows.next_into(&mut w).unwrap_err().to_string();
    assert!(e.contains("(row 2), column jaw"), "{e}");
    std::fs::write(&path, "frame,jaw\n0,0\n").unwrap();
    let mut rows = take.rows().unwrap();
    rows.next_into(&mut w).unwrap();
    let e = rows.next_into(&mut w).unwrap_err().to_string();
    assert!(e.contains("the take changed while it was read"), "{e}");
}
