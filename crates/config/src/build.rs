//! From the spanned document to a [`Plan`], section by section.

use std::ops::Range;
use std::path::{Path, PathBuf};

use psi_io::FileKind;
use psi_morph::branches::RotationBranch;
use psi_morph::{Method, SolverKind, Translation};
use toml::de::DeValue;

use crate::plan::*;
use crate::reader::{self, Choices, Reader, Section, Value, as_section, type_name};
use crate::rig;

const TOP: &[&str] = &[
    "models",
    "sequence",
    "method",
    "solver",
    "output",
    "regions",
    "deformation",
];
const SEQUENCE: &[&str] = &[
    "frames",
    "mode",
    "keys",
    "times",
    "easing",
    "weights",
    "normalize",
    "extrapolate",
    "rest",
    "curves",
    "fps",
    "columns",
];
const METHOD: &[&str] = &["interpolator", "domain", "translation", "rotation"];
const SOLVER: &[&str] = &["kind", "tolerance", "max_iterations"];
const OUTPUT: &[&str] = &[
    "dir",
    "mesh",
    "ply",
    "precision",
    "metrics",
    "preview",
    "command",
    "animation",
    "fps",
    "first_frame",
    "command_timeout",
];
const PREVIEW: &[&str] = &[
    "format",
    "width",
    "height",
    "azimuth",
    "elevation",
    "fov",
    "projection",
    "every",
    "sheet",
    "animation",
];
const REGION: &[&str] = &[
    "name", "vertices", "sphere", "property", "falloff", "start", "end", "turns",
];
const DEFORMATION: &[&str] = &["edited", "weight"];
/// Keys of a model given as a table (`b = { path = "rabbit.obj", fit = "marks.txt" }`).
const MODEL: &[&str] = &["path", "fit"];
/// Keys of `fit` given as a table: the landmarks and `psi fit`'s bounds.
const FIT: &[&str] = &[
    "landmarks",
    "max_distance",
    "mean_distance",
    "max_landmark",
    "max_flipped",
    "max_stretch",
    "max_stretched",
];

/// `sequence.mode`.
#[derive(Clone, Copy, PartialEq)]
enum ModeName {
    Keys,
    Blend,
    Rig,
}
const MODES: &Choices<ModeName> = &[
    ("keys", ModeName::Keys),
    ("blend", ModeName::Blend),
    ("rig", ModeName::Rig),
];
const EASINGS: &Choices<Easing> = &[
    ("linear", Easing::Linear),
    ("smoothstep", Easing::Smoothstep),
];
const RESTS: &Choices<Rest> = &[("global", Rest::Global), ("frozen", Rest::Frozen)];
const INTERPOLATORS: &Choices<Method> = &[("poisson", Method::Poisson), ("linear", Method::Linear)];
const ROTATIONS: &Choices<RotationBranch> = &[
    ("shortest", RotationBranch::Shortest),
    ("consistent", RotationBranch::Consistent),
];
const TRANSLATIONS: &Choices<()> = &[("barycenter", ())];
/// `solver.kind`.
#[derive(Clone, Copy, PartialEq)]
enum SolverName {
    Cholesky,
    ConjugateGradient,
}
const SOLVERS: &Choices<SolverName> = &[
    ("cholesky", SolverName::Cholesky),
    ("cg", SolverName::ConjugateGradient),
];
const ANIMATION_FORMATS: &Choices<psi_anim::Format> = &[
    ("usd", psi_anim::Format::Usd),
    ("pc2", psi_anim::Format::Pc2),
    ("mdd", psi_anim::Format::Mdd),
    ("gltf", psi_anim::Format::Gltf),
];
const MESH_FORMATS: &Choices<FileKind> = &[("ply", FileKind::Ply), ("obj", FileKind::Obj)];
/// `output.ply`: whether PLY is ascii.
const PLY_ENCODINGS: &Choices<bool> = &[("binary", false), ("ascii", true)];
/// `output.precision`: whether positions are doubles.
const PRECISIONS: &Choices<bool> = &[("float", false), ("double", true)];
/// `output.preview.format`.
#[derive(Clone, Copy, PartialEq)]
enum ImageFormat {
    Exr,
    Png,
}
const IMAGE_FORMATS: &Choices<ImageFormat> =
    &[("exr", ImageFormat::Exr), ("png", ImageFormat::Png)];
/// `output.preview.projection`: whether it is orthographic.
const PROJECTIONS: &Choices<bool> = &[("perspective", false), ("orthographic", true)];

/// Names of the models, for resolving references.
pub(crate) struct Models {
    pub(crate) names: Vec<String>,
}

impl Models {
    /// The index of model `name`, or an error naming the defined models.
    pub(crate) fn resolve(
        &self,
        r: &mut Reader<'_>,
        name: &str,
        span: Range<usize>,
        key: &str,
    ) -> Option<usize> {
        match self.names.iter().position(|n| n == name) {
            Some(i) => Some(i),
            None => {
                let known: Vec<&str> = self.names.iter().map(String::as_str).collect();
                let hint = match reader::closest(name, &known) {
                    Some(c) => format!(" (did you mean \"{c}\"?)"),
                    None => format!(" (defined: {})", known.join(", ")),
                };
                r.error(
                    span,
                    key,
                    format!("model \"{name}\" is not defined in [models]{hint}"),
                );
                None
            }
        }
    }
}

/// Builds the plan; `base` is the folder relative paths are resolved against.
pub(crate) fn build(
    r: &mut Reader<'_>,
    doc: &toml::Spanned<toml::de::DeTable<'_>>,
    file: &Path,
    base: &Path,
) -> Option<Plan> {
    let mut root = Section::root(doc);
    let models = models(r, &mut root, base);
    let names = Models {
        names: models.iter().map(|m| m.name.clone()).collect(),
    };
    let sequence = sequence(r, &mut root, &names, base);
    let method = method(r, &mut root, &names);
    let solver = solver(r, &mut root);
    let output = output(r, &mut root, base);
    let regions = regions(r, &mut root, base);
    let deformation = deformation(r, &mut root, base);
    root.finish(r, TOP);
    if let (Some(sequence), Some(method)) = (&sequence, &method) {
        if !regions.is_empty() {
            match &sequence.mode {
                Mode::Keys { keys, .. } if keys.len() != 2 => r.error_nowhere(
                    "regions",
                    format!(
                        "local interpolation needs a two-key sequence; [sequence] keys has {} keys",
                        keys.len()
                    ),
                ),
                Mode::Blend { .. } => r.error_nowhere(
                    "regions",
                    "local interpolation works on a key sequence, not on mode = \"blend\"",
                ),
                Mode::Rig(_) => r.error_nowhere(
                    "regions",
                    "local interpolation works on a key sequence, not on mode = \"rig\"",
                ),
                _ => {}
            }
        }
        if matches!(sequence.mode, Mode::Rig(_)) && method.domain != 0 {
            r.error_nowhere(
                "method.domain",
                "in mode = \"rig\" the first model is the base and the domain",
            );
        }
        if method.interpolator == Method::Linear && method.rotation == RotationBranch::Consistent {
            r.error_nowhere(
                "method.rotation",
                "rotation = \"consistent\" needs interpolator = \"poisson\"",
            );
        }
    }
    if let (Some(sequence), Some(output)) = (&sequence, &output) {
        let last = output.first_frame.saturating_add(sequence.frames - 1);
        if last >= MAX_FRAME_NUMBER {
            r.error_nowhere(
                "output.first_frame",
                format!(
                    "the last frame would be number {last}; frame numbers must stay below {MAX_FRAME_NUMBER} (PC2 stores them as 32-bit floats)"
                ),
            );
        }
    }
    if !r.is_clean() {
        return None;
    }
    Some(Plan {
        config_path: file.to_path_buf(),
        models,
        sequence: sequence?,
        method: method?,
        solver: solver?,
        output: output?,
        regions,
        deformation,
        lines: KeyLines::default(),
    })
}

/// A path relative to `base`, checked to exist.
fn existing_file(
    r: &mut Reader<'_>,
    base: &Path,
    raw: &str,
    span: Range<usize>,
    key: &str,
) -> PathBuf {
    let path = crate::normalized(&base.join(raw));
    if !path.is_file() {
        let what = if path.exists() {
            "is not a file"
        } else {
            "does not exist"
        };
        r.error(span, key, format!("file {} {what}", path.display()));
    }
    path
}

fn models(r: &mut Reader<'_>, root: &mut Section<'_, '_>, base: &Path) -> Vec<ModelEntry> {
    let span = root.span();
    let Some(mut section) = root.table(r, "models") else {
        if root.get("models").is_none() {
            r.error(
                span.start..span.start,
                "models",
                "missing [models]: name = \"path\" for each input mesh",
            );
        }
        return Vec::new();
    };
    let mut models = Vec::new();
    for (key, value) in section.entries() {
        let name = key.get_ref().to_string();
        let path = section.key_path(&name);
        let entry = match value.get_ref() {
            DeValue::Table(_) => model_table(r, value, &name, path, base, models.is_empty()),
            _ => reader::string(r, value, &path).map(|raw| ModelEntry {
                path: existing_file(r, base, &raw, value.span(), &path),
                name,
                fit: None,
            }),
        };
        models.extend(entry);
    }
    if models.len() < 2 && r.is_clean() {
        r.error(
            section.span(),
            "models",
            format!("at least two models are needed, found {}", models.len()),
        );
    }
    section.finish(r, &[]);
    models
}

/// A model given as a table: `path`, and `fit` (a landmarks file), which the reference model
/// (`first`) cannot have: its connectivity is the one every fit takes.
fn model_table(
    r: &mut Reader<'_>,
    value: &Value<'_>,
    name: &str,
    key: String,
    base: &Path,
    first: bool,
) -> Option<ModelEntry> {
    let mut t = as_section(r, value, key)?;
    let path = match t.string(r, "path") {
        Some((raw, span)) => Some(existing_file(r, base, &raw, span, &t.key_path("path"))),
        None => {
            if t.get("path").is_none() {
                r.error(
                    t.span(),
                    &t.key_path("path"),
                    "missing `path` (the model's mesh file)",
                );
            }
            None
        }
    };
    let fit = t.get("fit").and_then(|v| {
        let key = t.key_path("fit");
        if first {
            r.error(
                v.span(),
                &key,
                "the reference model (the first in [models]) cannot be fitted: every fit takes its connectivity",
            );
        }
        fit_plan(r, v, key, base)
    });
    t.finish(r, MODEL);
    Some(ModelEntry {
        name: name.to_string(),
        path: path?,
        fit,
    })
}

/// `fit = "landmarks.txt"` or `fit = { landmarks = "…", max_distance = …, … }`.
fn fit_plan(r: &mut Reader<'_>, v: &Value<'_>, key: String, base: &Path) -> Option<FitPlan> {
    if !matches!(v.get_ref(), DeValue::Table(_)) {
        let raw = reader::string(r, v, &key)?;
        return Some(FitPlan {
            landmarks: existing_file(r, base, &raw, v.span(), &key),
            bounds: FitBounds::default(),
        });
    }
    let mut t = as_section(r, v, key)?;
    let landmarks = match t.string(r, "landmarks") {
        Some((raw, span)) => Some(existing_file(r, base, &raw, span, &t.key_path("landmarks"))),
        None => {
            if t.get("landmarks").is_none() {
                r.error(
                    t.span(),
                    &t.key_path("landmarks"),
                    "missing `landmarks` (the landmarks file)",
                );
            }
            None
        }
    };
    let mut bounds = FitBounds::default();
    let fields: [(&str, &mut f64, bool); 6] = [
        ("max_distance", &mut bounds.max_distance, false),
        ("mean_distance", &mut bounds.mean_distance, false),
        ("max_landmark", &mut bounds.max_landmark, false),
        ("max_flipped", &mut bounds.max_flipped, true),
        ("max_stretch", &mut bounds.max_stretch, false),
        ("max_stretched", &mut bounds.max_stretched, true),
    ];
    for (name, field, zero_allowed) in fields {
        if let Some((value, span)) = t.float(r, name) {
            if value.is_finite() && (value > 0.0 || (zero_allowed && value == 0.0)) {
                *field = value;
            } else {
                let what = if zero_allowed {
                    "must be zero or positive"
                } else {
                    "must be positive"
                };
                r.error(span, &t.key_path(name), format!("{name} {what}"));
            }
        }
    }
    t.finish(r, FIT);
    Some(FitPlan {
        landmarks: landmarks?,
        bounds,
    })
}

fn sequence(
    r: &mut Reader<'_>,
    root: &mut Section<'_, '_>,
    models: &Models,
    base: &Path,
) -> Option<Sequence> {
    let span = root.span();
    let Some(mut s) = root.table(r, "sequence") else {
        if root.get("sequence").is_none() {
            r.error(
                span.start..span.start,
                "sequence",
                "missing [sequence] (at least `frames`)",
            );
        }
        return None;
    };
    let frames = s.count(r, "frames");
    let mode_name = s
        .choice(r, "mode", MODES)
        .map_or(ModeName::Keys, |(m, _)| m);
    let easing = s
        .choice(r, "easing", EASINGS)
        .map(|c| c.0)
        .unwrap_or_default();
    let rest = s.choice(r, "rest", RESTS).map(|c| c.0).unwrap_or_default();
    let normalize = s.boolean(r, "normalize").unwrap_or(false);
    let extrapolate = s.boolean(r, "extrapolate").unwrap_or(false);
    if mode_name != ModeName::Rig {
        for key in rig::KEYS {
            if let Some(v) = s.get(key) {
                r.error(v.span(), &s.key_path(key), "only used with mode = \"rig\"");
            }
        }
    }
    // The take's rows, which are the frames, when the weights come from one.
    let mut rows = None;
    let mode = match mode_name {
        ModeName::Rig => {
            for key in ["keys", "times", "normalize", "extrapolate"] {
                if let Some(v) = s.get(key) {
                    r.error(
                        v.span(),
                        &s.key_path(key),
                        "not used with mode = \"rig\" (weights are neither normalised nor limited)",
                    );
                }
            }
            let (mode, take_rows) = rig::rig(r, &mut s, models, base);
            rows = take_rows;
            mode
        }
        ModeName::Blend => {
            for key in ["keys", "times"] {
                if let Some(v) = s.get(key) {
                    r.error(
                        v.span(),
                        &s.key_path(key),
                        "only used with mode = \"keys\"; a blend uses [[sequence.weights]]",
                    );
                }
            }
            let policy = match (normalize, extrapolate) {
                (true, true) => {
                    r.error(
                        s.span(),
                        &s.key_path("normalize"),
                        "choose one of `normalize` and `extrapolate`",
                    );
                    WeightPolicy::default()
                }
                (true, false) => WeightPolicy::Normalize,
                (false, true) => WeightPolicy::Extrapolate,
                (false, false) => WeightPolicy::default(),
            };
            let keyframes = weights(r, &mut s, models, policy, false);
            Some(Mode::Blend {
                keyframes: keyframes?,
                policy,
            })
        }
        ModeName::Keys => {
            if let Some(v) = s.get("weights") {
                r.error(
                    v.span(),
                    &s.key_path("weights"),
                    "only used with mode = \"blend\" or \"rig\"",
                );
            }
            for key in ["normalize", "extrapolate"] {
                if let Some(v) = s.get(key) {
                    r.error(
                        v.span(),
                        &s.key_path(key),
                        "only used with mode = \"blend\"",
                    );
                }
            }
            keys(r, &mut s, models, easing)
        }
    };
    let frames = match (frames, rows) {
        (Some((0, sp)), _) => {
            r.error(sp, &s.key_path("frames"), "at least one frame is needed");
            None
        }
        (Some((n, sp)), _) if n > MAX_FRAMES as u64 => {
            r.error(
                sp,
                &s.key_path("frames"),
                format!(
                    "{n} frames is more than psi writes in one sequence (at most {MAX_FRAMES}); \
                     split the sequence into several configs"
                ),
            );
            None
        }
        (Some((n, sp)), Some(rows)) if n as usize != rows => {
            r.error(
                sp,
                &s.key_path("frames"),
                format!("frames = {n}, but the take has {rows} rows (one frame per row); leave `frames` out"),
            );
            None
        }
        (Some((n, _)), _) => Some(n as usize),
        (None, Some(rows)) => Some(rows),
        (None, None) => {
            let from_take = mode_name == ModeName::Rig && s.get("curves").is_some();
            if s.get("frames").is_none() && !from_take {
                r.error(
                    s.span(),
                    &s.key_path("frames"),
                    "missing `frames` (the number of frames to write)",
                );
            }
            None
        }
    };
    s.finish(r, SEQUENCE);
    Some(Sequence {
        frames: frames?,
        mode: mode?,
        rest,
    })
}

fn keys(
    r: &mut Reader<'_>,
    s: &mut Section<'_, '_>,
    models: &Models,
    easing: Easing,
) -> Option<Mode> {
    let path = s.key_path("keys");
    let keys: Vec<usize> = match s.array(r, "keys") {
        Some((items, span)) => {
            let mut keys = Vec::new();
            for item in items {
                if let Some(name) = reader::string(r, item, &path) {
                    keys.extend(models.resolve(r, &name, item.span(), &path));
                }
            }
            if keys.len() < 2 && r.is_clean() {
                r.error(
                    span.clone(),
                    &path,
                    "a key sequence needs at least two keys",
                );
            }
            if let Some(w) = keys.windows(2).position(|w| w[0] == w[1]) {
                r.error(
                    span,
                    &path,
                    format!("key {} repeats the key before it", w + 1),
                );
            }
            keys
        }
        None => (0..models.names.len()).collect(),
    };
    let n = keys.len();
    let times = match s.array(r, "times") {
        Some((items, span)) => {
            let key = s.key_path("times");
            let times: Vec<f64> = items
                .iter()
                .filter_map(|v| reader::float(r, v, &key))
                .collect();
            if times.len() == items.len() {
                if times.len() != n {
                    r.error(
                        span.clone(),
                        &key,
                        format!("{} times for {n} keys", times.len()),
                    );
                } else if times.first() != Some(&0.0) || times.last() != Some(&1.0) {
                    r.error(span.clone(), &key, "times must start at 0.0 and end at 1.0");
                } else if times.windows(2).any(|w| w[1] <= w[0]) {
                    r.error(span.clone(), &key, "times must be strictly increasing");
                }
            }
            times
        }
        None => even_times(n),
    };
    Some(Mode::Keys {
        keys,
        times,
        easing,
    })
}

/// The `[[sequence.weights]]` keyframes; for a rig (`rig`), of the targets only, checked
/// with `policy` = extrapolate.
pub(crate) fn weights(
    r: &mut Reader<'_>,
    s: &mut Section<'_, '_>,
    models: &Models,
    policy: WeightPolicy,
    rig: bool,
) -> Option<Vec<Keyframe<Vec<f64>>>> {
    let tables = s.tables(r, "weights");
    if tables.is_empty() {
        r.error(
            s.span(),
            &s.key_path("weights"),
            if rig {
                "mode = \"rig\" needs `curves` (a take) or at least one [[sequence.weights]] keyframe"
            } else {
                "mode = \"blend\" needs at least one [[sequence.weights]] keyframe"
            },
        );
        return None;
    }
    let mut keyframes = Vec::new();
    for mut t in tables {
        let at = match t.float(r, "at") {
            Some((at, sp)) if !(0.0..=1.0).contains(&at) => {
                r.error(sp, &t.key_path("at"), "`at` must be within [0, 1]");
                None
            }
            Some((at, _)) => Some(at),
            None => {
                if t.get("at").is_none() {
                    r.error(
                        t.span(),
                        &t.key_path("at"),
                        "missing `at` (the time of this keyframe)",
                    );
                }
                None
            }
        };
        let mut w = vec![0.0; models.names.len()];
        let mut negative = Vec::new();
        for (key, value) in t.entries() {
            let name = key.get_ref();
            if name.as_ref() == "at" {
                continue;
            }
            let path = t.key_path(name);
            if let (Some(i), Some(v)) = (
                models.resolve(r, name, key.span(), &path),
                reader::float(r, value, &path),
            ) {
                if rig && i == 0 {
                    r.error(
                        key.span(),
                        &path,
                        format!("\"{name}\" is the rig's base: its weight is 1 minus the targets' weights"),
                    );
                    continue;
                }
                w[i] = v;
                if v < 0.0 {
                    negative.push(name.to_string());
                }
            }
        }
        let sum: f64 = w.iter().sum();
        let span = t.span();
        let at_text = at.map_or(String::new(), |a| format!(" at {a}"));
        if policy != WeightPolicy::Extrapolate && !negative.is_empty() {
            r.error(
                span.clone(),
                &t.key_path("at"),
                format!(
                    "keyframe{at_text} has negative weights for {}; set `extrapolate = true` in [sequence] to allow them",
                    negative.join(", ")
                ),
            );
        }
        if policy == WeightPolicy::Strict && (sum - 1.0).abs() > 1e-9 {
            let named: Vec<String> = w
                .iter()
                .enumerate()
                .filter(|(_, v)| **v != 0.0)
                .map(|(i, v)| format!("{} = {v}", models.names[i]))
                .collect();
            r.error(
                span.clone(),
                &t.key_path("at"),
                format!(
                    "keyframe{at_text} weights sum to {sum} ({}), not 1; set `normalize = true` or `extrapolate = true` in [sequence] to allow it",
                    named.join(", ")
                ),
            );
        }
        if policy == WeightPolicy::Normalize && sum <= 0.0 {
            r.error(
                span,
                &t.key_path("at"),
                format!("keyframe{at_text} weights sum to {sum}; nothing to normalise"),
            );
        }
        if let Some(at) = at {
            keyframes.push(Keyframe { at, value: w });
        }
    }
    if keyframes.windows(2).any(|k| k[1].at <= k[0].at) {
        r.error(
            s.span(),
            &s.key_path("weights"),
            "keyframes must have strictly increasing `at`",
        );
    }
    Some(keyframes)
}

fn method(r: &mut Reader<'_>, root: &mut Section<'_, '_>, models: &Models) -> Option<MethodPlan> {
    let mut plan = MethodPlan::default();
    let Some(mut m) = root.table(r, "method") else {
        return root.get("method").is_none().then_some(plan);
    };
    if let Some((method, _)) = m.choice(r, "interpolator", INTERPOLATORS) {
        plan.interpolator = method;
    }
    if let Some((name, span)) = m.string(r, "domain") {
        let key = m.key_path("domain");
        plan.domain = models.resolve(r, &name, span, &key).unwrap_or(0);
    }
    if let Some((rotation, _)) = m.choice(r, "rotation", ROTATIONS) {
        plan.rotation = rotation;
    }
    if let Some(v) = m.get("translation") {
        plan.translation = translation(r, v, &m.key_path("translation"));
    }
    m.finish(r, METHOD);
    Some(plan)
}

/// `"barycenter"` or `{ anchor = [vertex ids] }`.
fn translation(r: &mut Reader<'_>, v: &Value<'_>, key: &str) -> Option<Translation> {
    match v.get_ref() {
        DeValue::String(s) => match TRANSLATIONS.iter().find(|(name, _)| *name == s.as_ref()) {
            Some(_) => Some(Translation::Barycenter),
            None => {
                let names: Vec<&str> = TRANSLATIONS.iter().map(|(name, _)| *name).collect();
                r.error(
                    v.span(),
                    key,
                    format!(
                        "{} (or {{ anchor = [vertex ids] }})",
                        reader::unknown_choice(s, &names)
                    ),
                );
                None
            }
        },
        DeValue::Table(_) => {
            let mut t = as_section(r, v, key.to_string())?;
            let anchor_key = t.key_path("anchor");
            let mut ids = Vec::new();
            match t.array(r, "anchor") {
                Some((items, span)) => {
                    for item in items {
                        if let Some(n) = reader::count(r, item, &anchor_key) {
                            match u32::try_from(n) {
                                Ok(id) => ids.push(id),
                                Err(_) => r.error(
                                    item.span(),
                                    &anchor_key,
                                    format!("vertex id {n} is too large"),
                                ),
                            }
                        }
                    }
                    if ids.is_empty() {
                        r.error(span, &anchor_key, "anchor needs at least one vertex id");
                    }
                }
                None if t.get("anchor").is_none() => {
                    r.error(t.span(), &anchor_key, "missing `anchor = [vertex ids]`");
                }
                None => {}
            }
            t.finish(r, &["anchor"]);
            Some(Translation::Anchor(ids))
        }
        other => {
            r.error(
                v.span(),
                key,
                format!(
                    "expected \"barycenter\" or {{ anchor = [vertex ids] }}, found {}",
                    type_name(other)
                ),
            );
            None
        }
    }
}

fn solver(r: &mut Reader<'_>, root: &mut Section<'_, '_>) -> Option<SolverKind> {
    let Some(mut s) = root.table(r, "solver") else {
        return root.get("solver").is_none().then_some(SolverKind::Cholesky);
    };
    let cg = s
        .choice(r, "kind", SOLVERS)
        .is_some_and(|(k, _)| k == SolverName::ConjugateGradient);
    let tolerance = s.float(r, "tolerance");
    let max_iterations = s.count(r, "max_iterations");
    let plan = if cg {
        let tolerance = match tolerance {
            Some((t, sp)) if t <= 0.0 => {
                r.error(sp, &s.key_path("tolerance"), "tolerance must be positive");
                CG_TOLERANCE
            }
            Some((t, _)) => t,
            None => CG_TOLERANCE,
        };
        SolverKind::ConjugateGradient {
            tolerance,
            max_iterations: max_iterations.map_or(CG_MAX_ITERATIONS, |(n, _)| n as usize),
        }
    } else {
        for (key, value) in [
            ("tolerance", tolerance.map(|t| t.1)),
            ("max_iterations", max_iterations.map(|m| m.1)),
        ] {
            if let Some(span) = value {
                r.error(span, &s.key_path(key), "only used with kind = \"cg\"");
            }
        }
        SolverKind::Cholesky
    };
    s.finish(r, SOLVER);
    Some(plan)
}

fn output(r: &mut Reader<'_>, root: &mut Section<'_, '_>, base: &Path) -> Option<OutputPlan> {
    let mut plan = OutputPlan::default_in(base);
    let Some(mut o) = root.table(r, "output") else {
        return root.get("output").is_none().then_some(plan);
    };
    if let Some((dir, _)) = o.string(r, "dir") {
        plan.dir = crate::normalized(&base.join(dir));
    }
    if let Some(formats) = o.choices(r, "mesh", MESH_FORMATS) {
        plan.mesh = formats;
    }
    if let Some((ascii, _)) = o.choice(r, "ply", PLY_ENCODINGS) {
        plan.ply.ascii = ascii;
    }
    if let Some((double, _)) = o.choice(r, "precision", PRECISIONS) {
        plan.ply.double = double;
    }
    if let Some(m) = o.boolean(r, "metrics") {
        plan.metrics = m;
    }
    if let Some((items, span)) = o.array(r, "command") {
        let key = o.key_path("command");
        let words: Vec<String> = items
            .iter()
            .filter_map(|v| reader::string(r, v, &key))
            .collect();
        if words.is_empty() {
            r.error(span, &key, "command needs at least the program to run");
        }
        plan.command = Some(words);
    }
    if let Some((seconds, sp)) = o.float(r, "command_timeout") {
        let key = o.key_path("command_timeout");
        if plan.command.is_none() {
            r.error(sp, &key, "command_timeout is only used with `command`");
        } else if !(seconds > 0.0 && seconds <= MAX_COMMAND_TIMEOUT_S) {
            r.error(
                sp,
                &key,
                format!("must be a number of seconds above 0 and at most {MAX_COMMAND_TIMEOUT_S}"),
            );
        } else {
            plan.command_timeout = Some(std::time::Duration::from_secs_f64(seconds));
        }
    }
    if let Some(p) = o.table(r, "preview") {
        plan.preview = preview(r, p);
    }
    if let Some(formats) = o.choices(r, "animation", ANIMATION_FORMATS) {
        plan.animation = formats;
    }
    let from_frames = [
        (!plan.animation.is_empty(), "animation files"),
        (
            plan.preview.as_ref().is_some_and(|p| p.sheet),
            "contact sheet",
        ),
        (
            plan.preview.as_ref().is_some_and(|p| p.animation),
            "animated preview",
        ),
    ];
    if plan.mesh.is_empty() {
        let wanted: Vec<&str> = from_frames.iter().filter(|w| w.0).map(|w| w.1).collect();
        if !wanted.is_empty() {
            r.error(
                o.span(),
                &o.key_path("mesh"),
                format!(
                    "mesh = [] writes no frame files, but the {} are made from them",
                    wanted.join(" and ")
                ),
            );
        }
    }
    if let Some((fps, sp)) = o.float(r, "fps") {
        if fps > 0.0 && fps <= 1000.0 {
            plan.fps = fps;
        } else {
            r.error(
                sp,
                &o.key_path("fps"),
                "fps must be a number of frames per second above 0 and at most 1000",
            );
        }
    }
    if let Some((first, sp)) = o.count(r, "first_frame") {
        match usize::try_from(first) {
            Ok(f) if f < MAX_FRAME_NUMBER => plan.first_frame = f,
            _ => r.error(
                sp,
                &o.key_path("first_frame"),
                format!(
                    "first_frame must be below {MAX_FRAME_NUMBER} (PC2 stores frame numbers as 32-bit floats)"
                ),
            ),
        }
    }
    o.finish(r, OUTPUT);
    Some(plan)
}

fn preview(r: &mut Reader<'_>, mut p: Section<'_, '_>) -> Option<PreviewPlan> {
    let mut plan = PreviewPlan::default();
    if let Some(formats) = p.choices(r, "format", IMAGE_FORMATS) {
        plan.exr = formats.contains(&ImageFormat::Exr);
        plan.png = formats.contains(&ImageFormat::Png);
    }
    for (key, slot) in [("width", &mut plan.width), ("height", &mut plan.height)] {
        if let Some((n, sp)) = p.count(r, key) {
            match u32::try_from(n) {
                Ok(v) if (1..=8192).contains(&v) => *slot = v,
                _ => r.error(sp, &p.key_path(key), "must be between 1 and 8192 pixels"),
            }
        }
    }
    if let Some((a, _)) = p.float(r, "azimuth") {
        plan.azimuth = a;
    }
    if let Some((e, _)) = p.float(r, "elevation") {
        plan.elevation = e;
    }
    let ortho = p
        .choice(r, "projection", PROJECTIONS)
        .is_some_and(|(o, _)| o);
    if let Some((f, sp)) = p.float(r, "fov") {
        if ortho {
            r.error(
                sp,
                &p.key_path("fov"),
                "fov is not used with projection = \"orthographic\"",
            );
        } else if f <= 0.0 || f >= 180.0 {
            r.error(
                sp,
                &p.key_path("fov"),
                "fov must be between 0 and 180 degrees",
            );
        } else {
            plan.fov = Some(f);
        }
    }
    if ortho {
        plan.fov = None;
    }
    let pixels = u64::from(plan.width) * u64::from(plan.height);
    if pixels > MAX_PREVIEW_PIXELS {
        let key = if p.get("height").is_some() {
            "height"
        } else {
            "width"
        };
        let sp = p.get(key).map_or_else(|| p.span(), |v| v.span());
        r.error(
            sp,
            &p.key_path(key),
            format!(
                "{} × {} is {pixels} pixels, more than the {MAX_PREVIEW_PIXELS} a preview may have",
                plan.width, plan.height
            ),
        );
    }
    if let Some((k, sp)) = p.count(r, "every") {
        if k == 0 {
            r.error(sp, &p.key_path("every"), "every must be at least 1");
        } else {
            plan.every = k as usize;
        }
    }
    if let Some(b) = p.boolean(r, "sheet") {
        plan.sheet = b;
    }
    if let Some(b) = p.boolean(r, "animation") {
        plan.animation = b;
    }
    p.finish(r, PREVIEW);
    Some(plan)
}

fn regions(r: &mut Reader<'_>, root: &mut Section<'_, '_>, base: &Path) -> Vec<Region> {
    let mut out: Vec<Region> = Vec::new();
    let defaults = Region::new(String::new(), Selection::Property(String::new()));
    for mut t in root.tables(r, "regions") {
        let name = match t.string(r, "name") {
            Some((n, sp)) => {
                if out.iter().any(|o| o.name == n) {
                    r.error(
                        sp,
                        &t.key_path("name"),
                        format!("region \"{n}\" is defined twice"),
                    );
                }
                n
            }
            None => {
                if t.get("name").is_none() {
                    r.error(t.span(), &t.key_path("name"), "missing `name`");
                }
                String::new()
            }
        };
        let mut selections = Vec::new();
        if let Some((file, sp)) = t.string(r, "vertices") {
            let key = t.key_path("vertices");
            selections.push(Selection::Vertices(existing_file(r, base, &file, sp, &key)));
        }
        if let Some(mut sphere) = t.table(r, "sphere") {
            let key = sphere.key_path("center");
            let center = match sphere.array(r, "center") {
                Some((items, sp)) => {
                    let c: Vec<f64> = items
                        .iter()
                        .filter_map(|v| reader::float(r, v, &key))
                        .collect();
                    if c.len() != 3 {
                        r.error(sp, &key, "center needs three coordinates");
                    }
                    [0, 1, 2].map(|i| c.get(i).copied().unwrap_or(0.0))
                }
                None => {
                    r.error(sphere.span(), &key, "missing `center = [x, y, z]`");
                    [0.0; 3]
                }
            };
            let radius = match sphere.float(r, "radius") {
                Some((v, sp)) if v <= 0.0 => {
                    r.error(sp, &sphere.key_path("radius"), "radius must be positive");
                    1.0
                }
                Some((v, _)) => v,
                None => {
                    r.error(
                        sphere.span(),
                        &sphere.key_path("radius"),
                        "missing `radius`",
                    );
                    1.0
                }
            };
            sphere.finish(r, &["center", "radius"]);
            selections.push(Selection::Sphere { center, radius });
        }
        if let Some((prop, _)) = t.string(r, "property") {
            selections.push(Selection::Property(prop));
        }
        if selections.len() != 1 {
            r.error(
                t.span(),
                &t.key_path("vertices"),
                format!("a region selects with exactly one of `vertices`, `sphere` and `property`; found {}", selections.len()),
            );
        }
        let unit = |r: &mut Reader<'_>, t: &mut Section<'_, '_>, key: &str, default: f64| match t
            .float(r, key)
        {
            Some((v, sp)) if !(0.0..=1.0).contains(&v) => {
                r.error(sp, &t.key_path(key), format!("{key} must be within [0, 1]"));
                default
            }
            Some((v, _)) => v,
            None => default,
        };
        let falloff = match t.float(r, "falloff") {
            Some((v, sp)) if v < 0.0 => {
                r.error(sp, &t.key_path("falloff"), "falloff must not be negative");
                defaults.falloff
            }
            Some((v, _)) => v,
            None => defaults.falloff,
        };
        let start = unit(r, &mut t, "start", defaults.start);
        let end = unit(r, &mut t, "end", defaults.end);
        if end <= start {
            r.error(
                t.span(),
                &t.key_path("end"),
                format!("end ({end}) must be after start ({start})"),
            );
        }
        let turns = match t.integer(r, "turns") {
            Some((v, sp)) => i32::try_from(v).unwrap_or_else(|_| {
                r.error(sp, &t.key_path("turns"), "turns is out of range");
                defaults.turns
            }),
            None => defaults.turns,
        };
        t.finish(r, REGION);
        if let Some(selection) = selections.into_iter().next() {
            out.push(Region {
                falloff,
                start,
                end,
                turns,
                ..Region::new(name, selection)
            });
        }
    }
    out
}

fn deformation(r: &mut Reader<'_>, root: &mut Section<'_, '_>, base: &Path) -> Option<Deformation> {
    let mut d = root.table(r, "deformation")?;
    let edited = match d.string(r, "edited") {
        Some((file, sp)) => {
            let key = d.key_path("edited");
            Some(existing_file(r, base, &file, sp, &key))
        }
        None => {
            if d.get("edited").is_none() {
                r.error(
                    d.span(),
                    &d.key_path("edited"),
                    "missing `edited` (the edited copy of the reference model)",
                );
            }
            None
        }
    };
    let key = d.key_path("weight");
    let weight = match d.get("weight") {
        None => vec![Keyframe {
            at: 0.0,
            value: DEFORMATION_WEIGHT,
        }],
        Some(v) => match v.get_ref() {
            DeValue::Array(items) => {
                let mut keys = Vec::new();
                for (i, item) in items.iter().enumerate() {
                    let path = format!("{key}[{i}]");
                    if !matches!(item.get_ref(), DeValue::Table(_)) {
                        r.error(
                            item.span(),
                            &path,
                            format!(
                                "expected {{ at = …, weight = … }}, found {}",
                                type_name(item.get_ref())
                            ),
                        );
                        continue;
                    }
                    let Some(mut t) = as_section(r, item, path.clone()) else {
                        continue;
                    };
                    let at = t.float(r, "at");
                    let w = t.float(r, "weight");
                    t.finish(r, &["at", "weight"]);
                    match (at, w) {
                        (Some((at, _)), Some((value, _))) => keys.push(Keyframe { at, value }),
                        _ => r.error(item.span(), &path, "each keyframe needs `at` and `weight`"),
                    }
                }
                if items.is_empty() {
                    r.error(v.span(), &key, "weight keyframes are empty");
                }
                if keys.windows(2).any(|k| k[1].at <= k[0].at) {
                    r.error(
                        v.span(),
                        &key,
                        "keyframes must have strictly increasing `at`",
                    );
                }
                keys
            }
            _ => reader::float(r, v, &key)
                .map_or_else(Vec::new, |value| vec![Keyframe { at: 0.0, value }]),
        },
    };
    d.finish(r, DEFORMATION);
    Some(Deformation {
        edited: edited?,
        weight,
    })
}
