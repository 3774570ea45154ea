//! `psi finish CONFIG [--out DIR]`: the parts of a farm run made into the whole run.

use std::process::ExitCode;

use crate::Failure;
use crate::args::FinishArgs;
use crate::report::Console;
use crate::run::pipeline_failure;

/// Checks the parts in the output folder and writes the files of the whole run
/// ([`psi_pipeline::finish`]); exits 1, writing nothing, when a part is missing, from another
/// run or corrupt.
pub fn finish(args: &FinishArgs) -> Result<ExitCode, Failure> {
    let console = Console::new(args.common.quiet);
    let psi_config::Config { text, mut plan } = psi_config::load(&args.config)?;
    let mut redo = format!("psi run {}", shell_word(&args.config.display().to_string()));
    if let Some(out) = &args.out {
        plan.output.dir = std::path::absolute(out)?;
        redo += &format!(" --out {}", shell_word(&out.display().to_string()));
    }
    let start = std::time::Instant::now();
    let report = psi_pipeline::finish(&plan, &text, args.common.thread_count(), &redo)
        .map_err(pipeline_failure)?;
    for note in &report.notes {
        console.info(&format!("note: {note}"));
    }
    if report.parts.is_empty() {
        return Ok(ExitCode::SUCCESS);
    }
    if let Some(summary) = &report.summary {
        console.info(summary);
    }
    let files: Vec<String> = report
        .files
        .iter()
        .map(|f| f.display().to_string())
        .collect();
    console.info(&format!(
        "finished {} from {} parts in {:.1} s: wrote {}, manifest.json",
        plan.output.dir.display(),
        report.parts.len(),
        start.elapsed().as_secs_f64(),
        files.join(", ")
    ));
    Ok(ExitCode::SUCCESS)
}

/// `word`, quoted for a POSIX shell when it needs it.
fn shell_word(word: &str) -> String {
    if !word.is_empty()
        && word
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || "/._-+=:,@%".contains(c))
    {
        word.to_string()
    } else {
        format!("'{}'", word.replace('\'', r"'\''"))
    }
}
