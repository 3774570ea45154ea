//! `viewer.html`: one self-contained page that plays and scrubs `animation.glb`.
//!
//! Browsers refuse `fetch` and module imports from other files of a page opened from disk
//! (`file://`), so the page carries everything: three.js 0.187.0 (vendored from the npm
//! registry in `vendor/three`, MIT, its `LICENSE` beside it), the loader and orbit controls, as
//! `data:` URLs of an import map; the glb itself as base64 in a `<script>` element; and the
//! player (`viewer/viewer.js`). The vendored modules import each other by relative paths,
//! which cannot be resolved from a `data:` URL; they are rewritten to the import map's names
//! when the page is made (and a test checks that no relative import is left).
//!
//! Size: the page is the glb × 4/3 plus 3 MiB of script. Browsers cap one string (V8 at
//! 2²⁹ − 24 characters, about 512 MiB), so a glb larger than [`VIEWER_GLB_LIMIT`] is not
//! embedded: no page is written, and a note says so.

use crate::frames::{Finished, Written, write_error};
use crate::header::Header;
use base64::Engine;
use psi_io::{AtomicFile, IoError};
use serde_json::json;
use std::io::Write;
use std::path::Path;

/// The largest glb a page embeds (256 MiB: about 341 million base64 characters).
pub const VIEWER_GLB_LIMIT: u64 = 256 << 20;

const TEMPLATE: &str = include_str!("../viewer/viewer.html");
const PLAYER: &str = include_str!("../viewer/viewer.js");

/// A vendored module as the page's import map names it.
struct Module {
    /// Its name in the import map.
    name: &'static str,
    /// The file as published.
    source: &'static str,
    /// Relative import specifiers (quoted) and the names they become.
    rewrites: &'static [(&'static str, &'static str)],
}

/// The vendored modules.
const MODULES: [Module; 6] = [
    Module {
        name: "three/core",
        source: include_str!("../vendor/three/build/three.core.js"),
        rewrites: &[],
    },
    Module {
        name: "three",
        source: include_str!("../vendor/three/build/three.module.js"),
        rewrites: &[("'./three.core.js'", "'three/core'")],
    },
    Module {
        name: "three/addons/utils/BufferGeometryUtils.js",
        source: include_str!("../vendor/three/examples/jsm/utils/BufferGeometryUtils.js"),
        rewrites: &[],
    },
    Module {
        name: "three/addons/utils/SkeletonUtils.js",
        source: include_str!("../vendor/three/examples/jsm/utils/SkeletonUtils.js"),
        rewrites: &[],
    },
    Module {
        name: "three/addons/loaders/GLTFLoader.js",
        source: include_str!("../vendor/three/examples/jsm/loaders/GLTFLoader.js"),
        rewrites: &[
            (
                "'../utils/BufferGeometryUtils.js'",
                "'three/addons/utils/BufferGeometryUtils.js'",
            ),
            (
                "'../utils/SkeletonUtils.js'",
                "'three/addons/utils/SkeletonUtils.js'",
            ),
        ],
    },
    Module {
        name: "three/addons/controls/OrbitControls.js",
        source: include_str!("../vendor/three/examples/jsm/controls/OrbitControls.js"),
        rewrites: &[],
    },
];

/// The module sources as the page embeds them: `(name, source)` with relative imports
/// rewritten.
pub(crate) fn modules() -> Vec<(&'static str, String)> {
    MODULES
        .iter()
        .map(|m| {
            let mut text = m.source.to_owned();
            for &(from, to) in m.rewrites {
                text = text.replace(&format!("from {from}"), &format!("from {to}"));
            }
            (m.name, text)
        })
        .collect()
}

/// The import map: every module as a `data:` URL.
fn import_map() -> String {
    let b64 = base64::engine::general_purpose::STANDARD;
    let imports: serde_json::Map<String, serde_json::Value> = modules()
        .into_iter()
        .map(|(name, text)| {
            let url = format!("data:text/javascript;base64,{}", b64.encode(text));
            (name.to_owned(), json!(url))
        })
        .collect();
    json!({ "imports": imports }).to_string()
}

/// `s` safe inside an HTML `<script>` element holding JSON: `<` becomes `\u003c`, so no
/// `</script>` can close it (`<` only occurs inside JSON strings).
fn script_json(value: &serde_json::Value) -> String {
    value.to_string().replace('<', "\\u003c")
}

/// `template` with every `{{NAME}}` replaced by its value, in one pass (a value is never
/// searched for slots).
fn fill(template: &str, slots: &[(&str, &str)]) -> String {
    let mut out = String::with_capacity(template.len());
    let mut rest = template;
    while let Some(start) = rest.find("{{") {
        out.push_str(&rest[..start]);
        let after = &rest[start + 2..];
        let end = after
            .find("}}")
            .expect("every {{ of the template is closed");
        let name = &after[..end];
        let value = slots
            .iter()
            .find(|(slot, _)| *slot == name)
            .unwrap_or_else(|| panic!("the template's slot {{{{{name}}}}} has a value"));
        out.push_str(value.1);
        rest = &after[end + 2..];
    }
    out.push_str(rest);
    out
}

/// `s` as HTML text.
fn html_text(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

/// Writes `path`, the page that plays the glb file `glb` (complete, read from disk) made for
/// `header`.
pub fn write_viewer(
    path: impl AsRef<Path>,
    glb: impl AsRef<Path>,
    header: &Header,
) -> Result<Written, IoError> {
    match viewer(path.as_ref(), glb.as_ref(), header)? {
        Ok(page) => page.commit(),
        Err(note) => Err(IoError::new(
            path.as_ref(),
            psi_io::ErrorKind::Mismatch,
            note,
        )),
    }
}

/// The page in its temporary place, or why there is none.
pub(crate) fn viewer(
    path: &Path,
    glb: &Path,
    header: &Header,
) -> Result<Result<Finished, String>, IoError> {
    let mut source =
        std::fs::File::open(glb).map_err(|e| IoError::from_io(glb, "cannot read", e))?;
    let size = source
        .metadata()
        .map_err(|e| IoError::from_io(glb, "cannot read", e))?
        .len();
    if size > VIEWER_GLB_LIMIT {
        return Ok(Err(format!(
            "viewer.html not written: the glTF file ({} MiB) is larger than the {} MiB a page \
             can embed; open animation.glb in a glTF viewer instead",
            size >> 20,
            VIEWER_GLB_LIMIT >> 20
        )));
    }
    let config = json!({
        "name": header.name,
        "fps": header.fps,
        "firstFrame": header.first_frame,
        "frames": header.frame_count,
    });
    let (head, tail) = TEMPLATE
        .split_once("{{GLB}}")
        .expect("the template has a {{GLB}} slot");
    let title = html_text(&format!("{} · psi", header.name));
    let slots = [
        ("TITLE", title.as_str()),
        ("IMPORTMAP", &import_map()),
        ("CONFIG", &script_json(&config)),
        ("VIEWER", PLAYER),
    ];
    let (head, tail) = (fill(head, &slots), fill(tail, &slots));
    let mut file = AtomicFile::create(path)?;
    let mut write = || -> std::io::Result<()> {
        file.write_all(head.as_bytes())?;
        let mut encoder = base64::write::EncoderWriter::new(
            &mut file,
            &base64::engine::general_purpose::STANDARD,
        );
        std::io::copy(&mut source, &mut encoder)?;
        encoder.finish()?.write_all(tail.as_bytes())
    };
    write().map_err(write_error(path))?;
    Ok(Ok(Finished {
        file,
        notes: Vec::new(),
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_relative_import_is_left() {
        for (name, text) in modules() {
            for quote in ['\'', '"'] {
                for start in ["from ", "import ", "import("] {
                    for dot in [".", "/"] {
                        let pattern = format!("{start}{quote}{dot}");
                        assert!(!text.contains(&pattern), "{name} still has {pattern}");
                    }
                }
            }
        }
        // Every rewrite applied somewhere (a new three.js with other paths fails here).
        for m in MODULES {
            for (from, _) in m.rewrites {
                assert!(
                    m.source.contains(&format!("from {from}")),
                    "{}: {from}",
                    m.name
                );
            }
        }
    }

    #[test]
    fn names_cannot_break_out_of_the_page() {
        let value = json!({ "name": "</script><b>" });
        assert_eq!(script_json(&value), r#"{"name":"\u003c/script>\u003cb>"}"#);
        assert_eq!(html_text("a<b>&\""), "a&lt;b&gt;&amp;&quot;");
        assert_eq!(
            fill("<{{A}}|{{B}}>", &[("A", "{{B}}"), ("B", "b")]),
            "<{{B}}|b>"
        );
    }
}
