//! `psi check CONFIG | MESH…`.

use std::process::ExitCode;

use psi_mesh::ValidationReport;
use psi_pipeline::load::{Input, check_pair, read_input};

use crate::Failure;
use crate::args::CheckArgs;
use crate::run::pipeline_failure;

/// Loads the inputs, prints a report per mesh and checks that they correspond.
pub fn check(args: &CheckArgs) -> Result<ExitCode, Failure> {
    let is_config = args.inputs.len() == 1
        && args.inputs[0]
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("toml"));
    let files: Vec<(String, std::path::PathBuf)> = if is_config {
        let plan = psi_config::load(&args.inputs[0])?.plan;
        println!("{}: configuration is valid", plan.config_path.display());
        plan.input_files()
            .into_iter()
            .map(|f| (f.name, f.path))
            .collect()
    } else {
        args.inputs
            .iter()
            .map(|p| (p.display().to_string(), p.clone()))
            .collect()
    };
    let mut inputs: Vec<Input> = Vec::with_capacity(files.len());
    for (name, path) in &files {
        let input = read_input(name, path).map_err(pipeline_failure)?;
        print_report(&input);
        inputs.push(input);
    }
    let mut mismatched = 0;
    if let Some((reference, rest)) = inputs.split_first() {
        for other in rest {
            if let Err(e) = check_pair(reference, other) {
                println!("incompatible: {e}");
                mismatched += 1;
            }
        }
    }
    if mismatched > 0 {
        println!(
            "{mismatched} of {} inputs do not correspond to {}",
            inputs.len() - 1,
            files[0].1.display()
        );
        return Ok(ExitCode::from(1));
    }
    if inputs.len() > 1 {
        println!(
            "all {} inputs correspond (same vertex count and faces)",
            inputs.len()
        );
        println!("{}", model_summary(&inputs));
        for other in &inputs[1..] {
            let turns = psi_morph::branches::large_turns(
                &inputs[0].loaded.mesh,
                &other.loaded.mesh,
                psi_morph::branches::LARGE_TURN,
            );
            if turns.count > 0 {
                println!(
                    "warning: {} → {}: {turns}; such parts may tear with rotation = \"shortest\", try rotation = \"consistent\"",
                    inputs[0].name, other.name
                );
            }
        }
    }
    Ok(ExitCode::SUCCESS)
}

/// How far the models already are from the first: the range of their volumes relative to it
/// and the largest distortion of a face against it (both as `psi run` measures frames).
fn model_summary(inputs: &[Input]) -> String {
    let domain = &inputs[0].loaded.mesh;
    let geometry = psi_ops::FaceGeometry::new(domain);
    let v0 = psi_metrics::signed_volume(domain.positions(), domain.faces());
    let mut range = (f64::INFINITY, f64::NEG_INFINITY);
    let mut worst = (0.0, "");
    for input in inputs {
        let p = input.loaded.mesh.positions();
        let ratio = psi_metrics::signed_volume(p, domain.faces()) / v0;
        range = (range.0.min(ratio), range.1.max(ratio));
        let d = psi_metrics::distortion(&geometry, domain.faces(), p).max;
        if d > worst.0 {
            worst = (d, input.name.as_str());
        }
    }
    format!(
        "models against the first: volume {:.3}–{:.3} of it, largest face distortion {:.3}{}",
        range.0,
        range.1,
        worst.0,
        if worst.1.is_empty() {
            String::new()
        } else {
            format!(" ({})", worst.1)
        }
    )
}

fn print_report(input: &Input) {
    println!("{} ({}):", input.path.display(), input.name);
    for line in ValidationReport::new(&input.loaded.mesh)
        .to_string()
        .lines()
    {
        println!("  {line}");
    }
    for note in &input.loaded.notes {
        println!("  note: {note}");
    }
}
