//! `psi morph A B [C…] --frames N --out DIR`: a run without a config file.
//!
//! The command line becomes a config (absolute paths), which is validated like any other and,
//! once the meshes are read and found to correspond, written to `DIR/morph.toml` beside the
//! frames, so `psi run DIR/morph.toml` repeats the morph. Paths that are not UTF-8 cannot be
//! written into a config and are refused.

use std::path::Path;
use std::process::ExitCode;

use psi_pipeline::Selection;

use crate::Failure;
use crate::args::{MethodArg, MorphArgs};
use crate::report::Console;
use crate::run::execute;

/// Writes the frames of a key sequence through the given meshes.
pub fn morph(args: &MorphArgs) -> Result<ExitCode, Failure> {
    let console = Console::new(args.common.quiet);
    let out = utf8(&args.out, "--out")?;
    let mut names: Vec<String> = Vec::new();
    let mut toml = String::from(
        "# Written by psi morph; `psi run` on this file repeats the morph.\n[models]\n",
    );
    for (i, mesh) in args.meshes.iter().enumerate() {
        let stem = mesh
            .file_stem()
            .map_or_else(|| format!("model{i}"), |s| s.to_string_lossy().into_owned());
        let name = if names.contains(&stem) {
            format!("{stem}_{i}")
        } else {
            stem
        };
        toml.push_str(&format!(
            "{} = {}\n",
            quote(&name),
            quote(&utf8(mesh, "a mesh")?)
        ));
        names.push(name);
    }
    let Some(domain) = names.get(args.domain).cloned() else {
        return Err(Failure::from(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "--domain {}: there are {} meshes, numbered from 0",
                args.domain,
                names.len()
            ),
        )));
    };
    let method = match args.method {
        MethodArg::Poisson => "poisson",
        MethodArg::Linear => "linear",
    };
    toml.push_str(&format!(
        "\n[sequence]\nframes = {}\n\n[method]\ninterpolator = \"{method}\"\ndomain = {}\n\n[output]\ndir = {}\nmesh = [\"ply\"]\n",
        args.frames,
        quote(&domain),
        quote(&out),
    ));
    let plan = psi_config::parse(&toml, &Path::new(&out).join("morph.toml"))?;
    execute(
        &plan,
        &toml,
        &Selection::default(),
        &args.common,
        &console,
        &|| {
            std::fs::create_dir_all(&plan.output.dir)?;
            psi_io::write_atomic_bytes(&plan.config_path, toml.as_bytes())?;
            Ok(())
        },
    )
}

/// `path` made absolute and normalized, as UTF-8 (what a config file can hold).
fn utf8(path: &Path, what: &str) -> Result<String, Failure> {
    let path = psi_config::normalized(path);
    path.to_str().map(str::to_string).ok_or_else(|| {
        Failure::from(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{what} {}: the path is not valid UTF-8, which morph.toml cannot hold",
                path.display()
            ),
        ))
    })
}

/// A TOML basic string.
fn quote(s: &str) -> String {
    let mut out = String::with_capacity(s.len() + 2);
    out.push('"');
    for c in s.chars() {
        match c {
            '"' => out.push_str("\\\""),
            '\\' => out.push_str("\\\\"),
            c if c.is_control() => out.push_str(&format!("\\u{:04X}", c as u32)),
            c => out.push(c),
        }
    }
    out.push('"');
    out
}

#[cfg(test)]
mod tests {
    #[test]
    fn quoting_escapes() {
        assert_eq!(super::quote("a\"b\\c\n"), "\"a\\\"b\\\\c\\u000A\"");
    }
}
