//! Column names matched to target names: exactly, by the ARKit ↔ camelCase convention, and as
//! left/right pairs.
//!
//! Apple's ARKit and Live Link Face name a shape `EyeBlinkLeft`; rigs such as ICT-FaceKit name
//! the same shape `eyeBlink_L`. Both reduce to the same [`convention_key`], `eyeblink_l`, so a
//! column and a target match when their keys are equal. A column whose key has no target but
//! whose key with `_l` and `_r` does (`BrowInnerUp` ↔ `browInnerUp_L`, `browInnerUp_R`) drives
//! both sides.

/// How a column came to drive its targets, in the order the rules are tried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Rule {
    /// `[sequence.columns]` maps the column.
    Config,
    /// The column's name is a target's name.
    Exact,
    /// The names are equal ignoring case.
    Case,
    /// The names are equal by the ARKit ↔ camelCase convention (`EyeBlinkLeft` ↔ `eyeBlink_L`).
    Convention,
    /// The column drives both sides of a left/right pair (`BrowInnerUp` ↔ `browInnerUp_L` and
    /// `browInnerUp_R`).
    Pair,
}

impl Rule {
    /// A short word for reports (`psi check`).
    pub fn describe(self) -> &'static str {
        match self {
            Rule::Config => "[sequence.columns]",
            Rule::Exact => "same name",
            Rule::Case => "same name, other case",
            Rule::Convention => "ARKit name",
            Rule::Pair => "left and right",
        }
    }
}

/// The convention key of a name: lower case, with a trailing `Left`/`Right` (after an optional
/// `_`) written `_l`/`_r`, so that `EyeBlinkLeft`, `eyeBlink_L` and `eyeblink_left` all become
/// `eyeblink_l`.
pub(crate) fn convention_key(name: &str) -> String {
    let lower = name.to_lowercase();
    for (long, short) in [("left", "_l"), ("right", "_r"), ("_l", "_l"), ("_r", "_r")] {
        if let Some(stem) = lower.strip_suffix(long) {
            let stem = stem.trim_end_matches('_');
            if !stem.is_empty() {
                return format!("{stem}{short}");
            }
        }
    }
    lower
}

/// The targets a column name drives by the automatic rules, with the rule that matched; `None`
/// when no rule matches. `targets` are the names a column may drive.
pub(crate) fn automatic(column: &str, targets: &[String]) -> Option<(Vec<usize>, Rule)> {
    let all = |hit: &dyn Fn(&str) -> bool| -> Vec<usize> {
        (0..targets.len()).filter(|&i| hit(&targets[i])).collect()
    };
    let exact = all(&|t| t == column);
    if !exact.is_empty() {
        return Some((exact, Rule::Exact));
    }
    let case = all(&|t| t.eq_ignore_ascii_case(column));
    if !case.is_empty() {
        return Some((case, Rule::Case));
    }
    let key = convention_key(column);
    let convention = all(&|t| convention_key(t) == key);
    if !convention.is_empty() {
        return Some((convention, Rule::Convention));
    }
    let sides = [format!("{key}_l"), format!("{key}_r")];
    let pair = all(&|t| sides.contains(&convention_key(t)));
    (!pair.is_empty()).then_some((pair, Rule::Pair))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(list: &[&str]) -> Vec<String> {
        list.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn keys_agree_across_conventions() {
        for (a, b) in [
            ("EyeBlinkLeft", "eyeBlink_L"),
            ("MouthSmileRight", "mouthSmile_R"),
            ("eyeblink_left", "eyeBlink_L"),
            ("JawOpen", "jawOpen"),
            ("MouthLeft", "mouthLeft"),
        ] {
            assert_eq!(convention_key(a), convention_key(b), "{a} ~ {b}");
        }
        assert_ne!(convention_key("EyeBlinkLeft"), convention_key("eyeBlink_R"));
        assert_eq!(convention_key("Left"), "left");
    }

    #[test]
    fn rules_are_tried_in_order() {
        let t = names(&[
            "jawOpen",
            "JawOpen",
            "eyeBlink_L",
            "browInnerUp_L",
            "browInnerUp_R",
        ]);
        assert_eq!(automatic("JawOpen", &t), Some((vec![1], Rule::Exact)));
        assert_eq!(automatic("JAWOPEN", &t), Some((vec![0, 1], Rule::Case)));
        assert_eq!(
            automatic("EyeBlinkLeft", &t),
            Some((vec![2], Rule::Convention))
        );
        assert_eq!(automatic("BrowInnerUp", &t), Some((vec![3, 4], Rule::Pair)));
        assert_eq!(automatic("TongueOut", &t), None);
    }
}
