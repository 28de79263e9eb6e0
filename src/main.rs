//! `bmtl-tui`: the command-line front end of bmtl. Parses arguments and hands off to the
//! library; prints errors with context and exits non-zero on failure.

use std::process::ExitCode;

use bmtl::experiment::regression::{RegressionArgs, reproduce};
use clap::{Parser, Subcommand};

/// Bayesian multi-task reinforcement learning (Lazaric & Ghavamzadeh, ICML 2010).
#[derive(Debug, Parser)]
#[command(name = "bmtl-tui", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reproduce an experiment of the paper and print its tables.
    #[command(subcommand)]
    Reproduce(Reproduce),
}

#[derive(Debug, Subcommand)]
enum Reproduce {
    /// The regression benchmark (paper §6.1): experiments E1, E2, E3.
    Regression(RegressionArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Reproduce(Reproduce::Regression(args)) => reproduce(args).map(|_| ()),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
