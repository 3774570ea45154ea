//! `psi run CONFIG`.

use std::process::ExitCode;

use psi_pipeline::{Reporter, Selection};

use crate::Failure;
use crate::args::RunArgs;
use crate::report::Console;

/// Validates the config, prepares the per-model work, and writes the selected frames.
pub fn run(args: &RunArgs) -> Result<ExitCode, Failure> {
    let console = Console::new(args.common.quiet);
    let psi_config::Config { text, mut plan } = psi_config::load(&args.config)?;
    if let Some(out) = &args.out {
        plan.output.dir = std::path::absolute(out)?;
    }
    execute(
        &plan,
        &text,
        &Selection {
            frames: args.frames.clone(),
            shard: args.shard.map(|s| s.resolve_here()).transpose()?,
        },
        &args.common,
        &console,
    )
}

/// Runs a validated plan: shared by `psi run` and `psi morph`.
pub fn execute(
    plan: &psi_config::Plan,
    config_text: &str,
    selection: &Selection,
    common: &crate::args::Common,
    console: &Console,
) -> Result<ExitCode, Failure> {
    let threads = common.thread_count();
    let start = std::time::Instant::now();
    let prepared = psi_pipeline::prepare(plan, threads).map_err(pipeline_failure)?;
    for note in &prepared.notes {
        console.info(&format!("note: {note}"));
    }
    for w in &prepared.warnings {
        console.warn(w);
    }
    let report = prepared
        .run(selection, threads, config_text, console)
        .map_err(pipeline_failure)?;
    for summary in &report.summaries {
        console.info(summary);
    }
    console.info(&format!(
        "wrote frames {}..{} ({} files) to {} in {:.1} s; manifest {}",
        report.frames.start,
        report.frames.end,
        report.files.len(),
        plan.output.dir.display(),
        start.elapsed().as_secs_f64(),
        report.manifest.display()
    ));
    Ok(ExitCode::SUCCESS)
}

/// A pipeline error with its exit code.
pub fn pipeline_failure(e: psi_pipeline::PipelineError) -> Failure {
    let code = if e.is_user_error() { 1 } else { 2 };
    Failure {
        error: Box::new(e),
        code,
    }
}
