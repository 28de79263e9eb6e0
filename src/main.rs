//! `bmtl-tui` — the command line of bmtl. Parsing and exit codes live here; the work is in
//! the `bmtl` library.

use std::process::ExitCode;

use bmtl::experiment::pendulum::{PendulumArgs, reproduce};
use clap::{Parser, Subcommand};

/// Bayesian multi-task reinforcement learning (Lazaric & Ghavamzadeh, ICML 2010).
#[derive(Debug, Parser)]
#[command(name = "bmtl-tui", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Reproduce an experiment of the paper.
    #[command(subcommand)]
    Reproduce(Reproduce),
}

#[derive(Debug, Subcommand)]
enum Reproduce {
    /// Inverted pendulum, paper Fig. 5b/5c (SPEC §8).
    Pendulum(PendulumArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Reproduce(Reproduce::Pendulum(args)) => {
            let result = args.validate().and_then(|config| {
                let report = reproduce(&config)?;
                print!("{}", report.markdown());
                if let Some(dir) = &args.out {
                    report.write(dir)?;
                }
                Ok(())
            });
            match result {
                Ok(()) => ExitCode::SUCCESS,
                Err(e) => {
                    eprintln!("bmtl-tui reproduce pendulum: {e}");
                    ExitCode::FAILURE
                }
            }
        }
    }
}
