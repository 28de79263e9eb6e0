//! The binary's command line: without a subcommand it opens the dashboard (or runs
//! `--headless`); `replay FILE` opens an exported snapshot; `fit` runs STL, SCMTL or MCMTL
//! on tasks read from JSON; `reproduce` runs the paper's experiments.
//!
//! The library validates settings and names fields (`tasks`, `tau`); this module owns the
//! flags, maps field names back to flags in messages, and the exit codes: 2 for bad input,
//! 1 for a runtime failure, 0 otherwise.

mod averaging;
mod dashboard;
mod fit;
mod model;
mod reproduce;

use std::path::PathBuf;
use std::process::ExitCode;

use bmtl::Error;
use clap::{Parser, Subcommand};

/// Bayesian multi-task reinforcement learning (Lazaric & Ghavamzadeh, ICML 2010).
#[derive(Debug, Parser)]
#[command(name = "bmtl-tui", version, about, long_about = None)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    dashboard: dashboard::DashboardArgs,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Open an exported snapshot (bmtl-snapshot-<seed>-<k>.json) read-only in the dashboard.
    Replay {
        /// The snapshot file.
        file: PathBuf,
        /// Render the snapshot's charts as bmtl-figures-<seed>-<k>.svg and .png into DIR
        /// (created if missing) instead of opening the dashboard; needs no terminal.
        #[arg(long, value_name = "DIR")]
        figures: Option<PathBuf>,
    },
    /// Fit STL, SCMTL or MCMTL to tasks read from JSON; write the result as JSON on stdout.
    Fit(fit::FitArgs),
    /// Reproduce an experiment of the paper.
    #[command(subcommand)]
    Reproduce(reproduce::Reproduce),
}

/// A failure of the command, with its message and exit code.
struct Failure {
    message: String,
    code: u8,
}

impl Failure {
    /// Bad input: exit code 2.
    fn bad_input(message: impl Into<String>) -> Self {
        Failure {
            message: message.into(),
            code: 2,
        }
    }

    /// A runtime failure: exit code 1.
    fn runtime(message: impl Into<String>) -> Self {
        Failure {
            message: message.into(),
            code: 1,
        }
    }

    /// A library error, its field named by `flag_of` (a flag, or the field itself).
    fn from_error(error: Error, flag_of: impl Fn(&str) -> Option<&'static str>) -> Self {
        let code = error.exit_code();
        let message = match error {
            Error::Invalid(bmtl::error::InvalidSetting { field, problem }) => {
                match flag_of(&field) {
                    Some(flag) => format!("{flag}: {problem}"),
                    None => format!("{field}: {problem}"),
                }
            }
            other => other.to_string(),
        };
        Failure { message, code }
    }
}

impl From<Error> for Failure {
    fn from(error: Error) -> Self {
        Failure::from_error(error, |_| None)
    }
}

/// Parses the command line, runs it and prints its output (stdout) or error (stderr).
pub fn run() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Fit(args)) => fit::run(args),
        // `reproduce` prints its tables itself; nothing is left to print.
        Some(Command::Reproduce(command)) => reproduce::run(command)
            .map(|()| String::new())
            .map_err(Failure::from),
        Some(Command::Replay { file, figures }) => dashboard::replay(file, figures.as_deref()),
        None => dashboard::run(&cli.dashboard),
    };
    match result {
        Ok(text) => {
            if !text.is_empty() {
                println!("{}", text.trim_end());
            }
            ExitCode::SUCCESS
        }
        Err(failure) => {
            eprintln!("error: {}", failure.message);
            ExitCode::from(failure.code)
        }
    }
}
