//! `bmtl-tui fit`: its flags and their mapping to [`McmtlSettings`]; reads the tasks' JSON
//! (a file or standard input) and returns the fit as JSON.

use bmtl::error::{Error, NumericalError};
use bmtl::experiment::files::{max_input_bytes, read_json_text};
use bmtl::experiment::fit::{FitInput, run_fit};
use bmtl::inference::{EmSettings, InitialAssignment, McmtlSettings, Method};
use clap::{Args, ValueEnum};

use crate::cli::Failure;
use crate::cli::averaging::{self, AveragingArgs};
use crate::cli::model::{self, ModelArgs};

/// Flags of `bmtl-tui fit`.
#[derive(Debug, Args)]
pub struct FitArgs {
    /// Tasks as JSON (format: docs/formats.md); `-` reads standard input.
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
    #[command(flatten)]
    averaging: AveragingArgs,
    #[command(flatten)]
    model: ModelArgs,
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

/// The flag that sets a field of [`McmtlSettings`].
fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "tau" => "--tau",
        "n_outer" => "--outer",
        "gibbs_per_task" => "--gibbs-per-task",
        "em.tolerance" => "--tolerance",
        "em.max_iterations" => "--max-em-iterations",
        other => return averaging::flag_of(other).or_else(|| model::flag_of(other)),
    })
}

/// Runs `fit` and returns its JSON output.
pub fn run(args: &FitArgs) -> Result<String, Failure> {
    let origin = format!("--data {}", args.data);
    let limit = max_input_bytes()?;
    let text = if args.data == "-" {
        read_json_text(std::io::stdin().lock(), &origin, limit)?
    } else {
        let file = std::fs::File::open(&args.data)
            .map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
        read_json_text(file, &origin, limit)?
    };
    let input: FitInput =
        serde_json::from_str(&text).map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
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
        model: args.model.settings(),
        averaging: args.averaging.settings(),
    };
    let output = run_fit(&data, method, &settings, args.seed).map_err(|e| match e {
        Error::Numerical(NumericalError::NotPositiveDefinite { .. }) => Failure::runtime(format!(
            "{e}; with targets or weights of order 1e8 and beyond this is round-off: \
             rescaling the targets (and the prior with them) helps"
        )),
        other => Failure::from_error(other, flag_of),
    })?;
    serde_json::to_string_pretty(&output)
        .map_err(|e| Failure::runtime(format!("serialising the result: {e}")))
}
