//! The `psi` command-line tool: a thin shell over the psi crates.
//!
//! `main` parses the arguments, runs the command and maps the outcome to an exit code:
//! 0 on success, 1 when the input is at fault (a bad config, a broken mesh, a failing
//! `command`), 2 when psi itself failed. Errors are printed as `psi failed` followed by one
//! `Cause:` line per link of the error chain.

mod args;
mod check;
mod fit;
mod morph;
mod report;
mod run;
mod shard;
mod watch;

use std::process::ExitCode;

use clap::Parser;

/// An error with the exit code it deserves.
pub struct Failure {
    /// The error chain.
    pub error: Box<dyn std::error::Error>,
    /// 1 for a user error, 2 for an internal one.
    pub code: u8,
}

impl<E: std::error::Error + 'static> From<E> for Failure {
    fn from(error: E) -> Self {
        Failure {
            error: Box::new(error),
            code: 1,
        }
    }
}

fn main() -> ExitCode {
    let args = args::Args::parse();
    let outcome = match args.command {
        args::Command::Run(a) => run::run(&a),
        args::Command::Check(a) => check::check(&a),
        args::Command::Morph(a) => morph::morph(&a),
        args::Command::Fit(a) => fit::fit(&a),
        args::Command::Watch(a) => watch::watch(&a),
    };
    match outcome {
        Ok(code) => code,
        Err(failure) => {
            eprintln!("{}", report::failure_text(failure.error.as_ref()));
            ExitCode::from(failure.code)
        }
    }
}
