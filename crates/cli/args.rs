//! The command line.

use std::ops::Range;
use std::path::PathBuf;

use clap::{Parser, Subcommand, ValueEnum};

/// Poisson Shape Interpolation of triangle meshes: in-between shapes that keep their volume.
#[derive(Debug, Parser)]
#[command(name = "psi", version, about, long_about = None)]
pub struct Args {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run the pipeline of a TOML config: write every frame, preview and metric.
    Run(RunArgs),
    /// Check a config or meshes: load them, check correspondence, report on each mesh.
    Check(CheckArgs),
    /// Morph between meshes without a config: `psi morph a.ply b.ply --frames 30 --out out`.
    Morph(MorphArgs),
    /// Fit a source onto a target of other connectivity: `psi fit a.ply b.obj --landmarks
    /// marks.txt --out b-fitted.ply` writes b's shape with a's vertices and faces.
    Fit(crate::fit::FitArgs),
    /// Run a config, then regenerate the frames that depend on every saved change until Ctrl-C.
    Watch(WatchArgs),
}

/// Options every frame-writing command shares.
#[derive(Debug, clap::Args)]
pub struct Common {
    /// Worker threads (default: every core).
    #[arg(long, value_name = "N")]
    pub threads: Option<usize>,
    /// Print only errors.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `psi run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The config file.
    pub config: PathBuf,
    /// Only these frames, `A..B` (B excluded) or a single frame `A`.
    #[arg(long, value_name = "A..B", value_parser = parse_frames)]
    pub frames: Option<Range<usize>>,
    /// Only shard I of N (1-based): the union of all shards equals one run. `auto` takes I and
    /// N from a Slurm job array; `auto/N` takes I from the scheduler (a Slurm array of N
    /// tasks, or a Kubernetes Indexed Job's JOB_COMPLETION_INDEX + 1).
    #[arg(long, value_name = "I/N|auto[/N]", value_parser = crate::shard::parse)]
    pub shard: Option<crate::shard::ShardArg>,
    /// Write to this folder instead of the config's `[output] dir`.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Thread and output options.
    #[command(flatten)]
    pub common: Common,
}

/// `psi watch`.
#[derive(Debug, clap::Args)]
pub struct WatchArgs {
    /// The config file.
    pub config: PathBuf,
    /// Scan the folders every 500 ms instead of waiting for the system's events (network
    /// drives, or when the inotify watch limit is reached).
    #[arg(long)]
    pub poll: bool,
    /// Thread and output options.
    #[command(flatten)]
    pub common: Common,
}

/// `psi check`.
#[derive(Debug, clap::Args)]
pub struct CheckArgs {
    /// A config file (`.toml`), or one or more meshes (the first is the reference).
    #[arg(required = true, value_name = "CONFIG | MESH")]
    pub inputs: Vec<PathBuf>,
}

/// The interpolation method on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// Poisson Shape Interpolation.
    Poisson,
    /// Vertex-wise linear blending.
    Linear,
}

/// `psi morph`.
#[derive(Debug, clap::Args)]
pub struct MorphArgs {
    /// The meshes, in sequence order: the first is the source and the reference.
    #[arg(required = true, num_args = 2.., value_name = "MESH")]
    pub meshes: Vec<PathBuf>,
    /// Number of frames (t = i / (N − 1)).
    #[arg(long, value_name = "N")]
    pub frames: usize,
    /// The output folder.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Interpolation method.
    #[arg(long, value_enum, default_value_t = MethodArg::Poisson)]
    pub method: MethodArg,
    /// Which mesh supplies the metric, by position (0 = the first).
    #[arg(long, default_value_t = 0, value_name = "K")]
    pub domain: usize,
    /// Thread and output options.
    #[command(flatten)]
    pub common: Common,
}

fn parse_frames(s: &str) -> Result<Range<usize>, String> {
    let number = |t: &str| {
        t.trim()
            .parse::<usize>()
            .map_err(|_| format!("\"{t}\" is not a frame number"))
    };
    match s.split_once("..") {
        Some((a, b)) => {
            let (a, b) = (number(a)?, number(b)?);
            if a >= b {
                return Err(format!("the range {a}..{b} is empty"));
            }
            Ok(a..b)
        }
        None => {
            let a = number(s)?;
            Ok(a..a + 1)
        }
    }
}

impl Common {
    /// The number of worker threads.
    pub fn thread_count(&self) -> usize {
        self.threads
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
            .max(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_parse() {
        assert_eq!(parse_frames("3..7"), Ok(3..7));
        assert_eq!(parse_frames("5"), Ok(5..6));
        assert!(parse_frames("7..3").is_err());
    }

    #[test]
    fn the_command_line_is_consistent() {
        use clap::CommandFactory;
        Args::command().debug_assert();
    }
}
