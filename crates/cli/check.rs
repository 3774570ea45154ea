//! `psi check CONFIG | MESH…`: prints the report of [`psi_pipeline::check`].

use std::process::ExitCode;

use crate::Failure;
use crate::args::CheckArgs;
use crate::run::pipeline_failure;

/// Loads the inputs (fitting a config's fitted models), prints a report per mesh, each fit's
/// quality and whether they correspond; exits 1 when they do not.
pub fn check(args: &CheckArgs) -> Result<ExitCode, Failure> {
    let is_config = args.inputs.len() == 1
        && args.inputs[0]
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let plan = if is_config {
        let plan = psi_config::load(&args.inputs[0])?.plan;
        println!("{}: configuration is valid", plan.config_path.display());
        if let Some(curves) = plan.sequence.curves() {
            print_take(curves);
        }
        Some(plan)
    } else {
        None
    };
    let (files, report) = match &plan {
        Some(plan) => {
            let inputs = plan.input_files();
            let threads = std::thread::available_parallelism().map_or(1, usize::from);
            let report = psi_pipeline::check_inputs(&inputs, threads).map_err(pipeline_failure)?;
            let files: Vec<_> = inputs.into_iter().map(|f| (f.name, f.path)).collect();
            (files, report)
        }
        None => {
            let files: Vec<(String, std::path::PathBuf)> = args
                .inputs
                .iter()
                .map(|p| (p.display().to_string(), p.clone()))
                .collect();
            let report = psi_pipeline::check(&files).map_err(pipeline_failure)?;
            (files, report)
        }
    };
    for mesh in &report.meshes {
        println!("{} ({}):", mesh.path.display(), mesh.name);
        for line in mesh.report.lines() {
            println!("  {line}");
        }
        for note in &mesh.notes {
            println!("  note: {note}");
        }
    }
    for fit in &report.fits {
        println!(
            "{}: the reference model fitted onto {} from {}{}:",
            fit.model,
            fit.target.display(),
            fit.landmarks.display(),
            if fit.cached { " (from the cache)" } else { "" }
        );
        for line in fit.quality.to_string().lines() {
            println!("  {line}");
        }
    }
    for mismatch in &report.mismatches {
        println!("incompatible: {mismatch}");
    }
    if !report.mismatches.is_empty() {
        println!(
            "{} of {} inputs do not correspond to {}",
            report.mismatches.len(),
            report.meshes.len() - 1,
            files[0].1.display()
        );
        return Ok(ExitCode::from(1));
    }
    if let Some(models) = &report.models {
        println!(
            "all {} inputs correspond (same vertex count and faces)",
            report.meshes.len()
        );
        println!("models against the first: {models}");
    }
    if let Some(plan) = &plan {
        println!("a run writes to {}:", plan.output.dir.display());
        for line in psi_pipeline::planned_files(plan).map_err(pipeline_failure)? {
            println!("  {line}");
        }
    }
    let first = report.meshes.first().map_or("", |m| m.name.as_str());
    for turns in &report.turns {
        println!(
            "warning: {first} → {}: {}; such parts may tear with rotation = \"shortest\", try rotation = \"consistent\"",
            turns.model, turns.summary
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A rig's take: its rows and rate, every column's role, and the mapping's warnings.
fn print_take(curves: &psi_config::Curves) {
    let take = &curves.take;
    let rate = match (take.rate(), curves.fps) {
        (Some(rate), _) => format!("{rate} frames per second from its time column"),
        (None, Some(fps)) => format!("{fps} frames per second from `fps`"),
        (None, None) => "no frame rate (no time column, no `fps`)".to_string(),
    };
    println!(
        "{}: take of {} rows (one frame each), {rate}",
        take.path().display(),
        take.len()
    );
    for line in take.mapping().describe() {
        println!("  {line}");
    }
    for warning in take.mapping().warnings() {
        println!("warning: {warning}");
    }
}
