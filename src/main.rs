//! `bmtl-tui` — the command line of bmtl: `fit` runs STL, SCMTL or MCMTL on tasks read
//! from JSON; `reproduce` runs the paper's experiments. Parsing and exit codes live here;
//! the work is in the `bmtl` library.

use std::io::Read;
use std::process::ExitCode;

use bmtl::Error;
use bmtl::experiment::fit::{FitInput, Method, run_fit};
use bmtl::experiment::pendulum::{self, PendulumArgs};
use bmtl::experiment::regression::{self, RegressionArgs};
use bmtl::inference::{EmSettings, InitialAssignment, McmtlSettings};
use clap::{Args, Parser, Subcommand, ValueEnum};

/// Bayesian multi-task reinforcement learning (Lazaric & Ghavamzadeh, ICML 2010).
#[derive(Debug, Parser)]
#[command(name = "bmtl-tui", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Fit STL, SCMTL or MCMTL to tasks read from JSON; write the result as JSON on stdout.
    Fit(FitArgs),
    /// Reproduce an experiment of the paper.
    #[command(subcommand)]
    Reproduce(Reproduce),
}

#[derive(Debug, Subcommand)]
enum Reproduce {
    /// The regression benchmark (paper §6.1): experiments E1, E2, E3.
    Regression(RegressionArgs),
    /// Inverted pendulum, paper Fig. 5b/5c (SPEC §8).
    Pendulum(PendulumArgs),
}

/// Flags of `bmtl-tui fit`.
#[derive(Debug, Args)]
struct FitArgs {
    /// Tasks as JSON (format in README, "fit"); `-` reads standard input.
    #[arg(long, value_name = "FILE")]
    data: String,
    /// stl: each task alone; scmtl: one shared class (EM); mcmtl: Dirichlet-process classes.
    #[arg(long, value_enum, default_value_t = MethodArg::Mcmtl)]
    method: MethodArg,
    /// τ > 0, the DP concentration (MCMTL); the paper's regression value is 3.
    #[arg(long, default_value_t = 3.0, value_parser = positive_f64, allow_negative_numbers = true)]
    tau: f64,
    /// Seed of the Gibbs sampler (MCMTL); the run is a pure function of input and seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Gibbs sweeps per outer iteration = this × number of tasks (MCMTL), ≥ 1.
    #[arg(long, default_value_t = 100, value_parser = clap::value_parser!(u64).range(1..))]
    gibbs_per_task: u64,
    /// EM/Gibbs alternations (MCMTL), ≥ 1.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    outer: u64,
    /// Initial assignment (MCMTL): every task its own class, or all in one.
    #[arg(long, value_enum, default_value_t = InitArg::Singletons)]
    init: InitArg,
    /// EM stops when the objective's relative change is at most this (> 0).
    #[arg(long, default_value_t = 1e-4, value_parser = positive_f64, allow_negative_numbers = true)]
    tolerance: f64,
    /// EM iteration cap, ≥ 1.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(1..))]
    max_em_iterations: u64,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum MethodArg {
    Stl,
    Scmtl,
    Mcmtl,
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum InitArg {
    Singletons,
    One,
}

fn positive_f64(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|_| format!("'{s}' is not a number"))?;
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        Err(format!("{v} must be > 0 and finite"))
    }
}

/// A failure of the command: exit code 2 for bad input, 1 for anything else.
struct Failure {
    message: String,
    code: u8,
}

impl From<Error> for Failure {
    fn from(e: Error) -> Self {
        let code = if matches!(e, Error::Invalid(_)) { 2 } else { 1 };
        Failure {
            message: e.to_string(),
            code,
        }
    }
}

fn fit(args: &FitArgs) -> Result<String, Failure> {
    let bad_input = |message: String| Failure { message, code: 2 };
    let mut text = String::new();
    if args.data == "-" {
        std::io::stdin()
            .read_to_string(&mut text)
            .map_err(|e| bad_input(format!("--data -: {e}")))?;
    } else {
        text = std::fs::read_to_string(&args.data)
            .map_err(|e| bad_input(format!("--data {}: {e}", args.data)))?;
    }
    let input: FitInput =
        serde_json::from_str(&text).map_err(|e| bad_input(format!("--data {}: {e}", args.data)))?;
    let data = input.validate()?;
    let method = match args.method {
        MethodArg::Stl => Method::Stl,
        MethodArg::Scmtl => Method::Scmtl,
        MethodArg::Mcmtl => Method::Mcmtl,
    };
    let settings = McmtlSettings {
        tau: args.tau,
        n_outer: args.outer as usize,
        gibbs_per_task: args.gibbs_per_task as usize,
        init: match args.init {
            InitArg::Singletons => InitialAssignment::Singletons,
            InitArg::One => InitialAssignment::One,
        },
        em: EmSettings {
            tolerance: args.tolerance,
            max_iterations: args.max_em_iterations as usize,
        },
    };
    let output = run_fit(&data, method, &settings, args.seed)?;
    serde_json::to_string_pretty(&output).map_err(|e| Failure {
        message: format!("serialising the result: {e}"),
        code: 1,
    })
}

fn reproduce_pendulum(args: &PendulumArgs) -> Result<String, Failure> {
    let config = args.validate()?;
    let report = pendulum::reproduce(&config)?;
    if let Some(dir) = &args.out {
        report.write(dir)?;
    }
    Ok(report.markdown())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Command::Fit(args) => fit(args),
        Command::Reproduce(Reproduce::Pendulum(args)) => reproduce_pendulum(args),
        // `reproduce regression` prints its tables as it finishes; nothing is left to print.
        Command::Reproduce(Reproduce::Regression(args)) => regression::reproduce(args)
            .map(|_| String::new())
            .map_err(Failure::from),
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
