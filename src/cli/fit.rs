//! `bmtl-tui fit`: its flags and their mapping to [`McmtlSettings`]; reads the tasks' JSON
//! (a file or standard input) and returns the fit as JSON.

use bmtl::error::{Error, NumericalError};
use bmtl::experiment::files::{max_input_bytes, read_json_text};
use std::io::Write;

use bmtl::experiment::fit::{COVARIANCE_MAX_ENTRIES, FitInput, ROUND_OFF_MAGNITUDE, run_fit};
use bmtl::experiment::fit_transfer::NewTasks;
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
    /// New tasks as JSON (the same format, no hyperprior): transfer to each from the fitted
    /// tasks (SCMTL, MCMTL), written under `new_tasks`.
    #[arg(long, value_name = "FILE")]
    new: Option<String>,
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
    /// Initial assignment (MCMTL): every task its own class, all in one, or seated one by one
    /// by the first sweep (O(M·K) where singletons cost O(M²)).
    #[arg(long, value_enum, default_value_t = InitArg::Singletons)]
    init: InitArg,
    /// EM stops when the objective's relative change is at most this (> 0).
    #[arg(long, default_value_t = 1e-4, value_parser = positive_f64, allow_negative_numbers = true)]
    tolerance: f64,
    /// EM iteration cap, ≥ 1.
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(1..))]
    max_em_iterations: u64,
    /// Write the means only: no `tasks[].cov` and `classes[].sigma` (d² numbers each).
    /// Without it, a fit whose covariances would pass 4 000 000 numbers (≈ 100 MB of JSON)
    /// is refused before it starts.
    #[arg(long)]
    no_covariances: bool,
    #[command(flatten)]
    averaging: AveragingArgs,
    #[command(flatten)]
    model: ModelArgs,
}

/// `--method` of `fit`, `--transfer-from` of the dashboard: the command-line names of
/// [`Method`].
#[derive(Debug, Clone, Copy, ValueEnum)]
pub(crate) enum MethodArg {
    Stl,
    Scmtl,
    Mcmtl,
}

impl MethodArg {
    /// The method named.
    pub(crate) fn method(self) -> Method {
        match self {
            MethodArg::Stl => Method::Stl,
            MethodArg::Scmtl => Method::Scmtl,
            MethodArg::Mcmtl => Method::Mcmtl,
        }
    }
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum InitArg {
    Singletons,
    One,
    Sequential,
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

/// Reads and parses a tasks file (`-`: standard input); errors start with `origin`.
fn read_input(path: &str, origin: &str) -> Result<FitInput, Failure> {
    let limit = max_input_bytes()?;
    let text = if path == "-" {
        read_json_text(std::io::stdin().lock(), origin, limit)?
    } else {
        let file =
            std::fs::File::open(path).map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
        read_json_text(file, origin, limit)?
    };
    serde_json::from_str(&text).map_err(|e| Failure::bad_input(format!("{origin}: {e}")))
}

/// The new tasks of `--new`, checked against the training tasks' d; errors name the field
/// after `--new FILE:`.
fn read_new(path: &str, d: usize, method: Method) -> Result<NewTasks, Failure> {
    let origin = format!("--new {path}");
    if method == Method::Stl {
        return Err(Failure::bad_input(format!(
            "{origin}: --method stl learns nothing to transfer; choose --method scmtl or mcmtl"
        )));
    }
    let input = read_input(path, &origin)?;
    let (names, stats) = input
        .validate_new(d)
        .map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
    Ok(NewTasks { names, stats })
}

/// Runs `fit` and returns its JSON output.
pub fn run(args: &FitArgs) -> Result<String, Failure> {
    let origin = format!("--data {}", args.data);
    let input = read_input(&args.data, &origin)?;
    let data = input.validate()?;
    let method = args.method.method();
    let new = match &args.new {
        Some(path) => Some(read_new(path, data.prior.dim(), method)?),
        None => None,
    };
    let settings = McmtlSettings {
        tau: args.tau,
        n_outer: args.outer as usize,
        gibbs_per_task: args.gibbs_per_task as usize,
        init: match args.init {
            InitArg::Singletons => InitialAssignment::Singletons,
            InitArg::One => InitialAssignment::One,
            InitArg::Sequential => InitialAssignment::Sequential,
        },
        em: EmSettings {
            tolerance: args.tolerance,
            max_iterations: args.max_em_iterations as usize,
        },
        model: args.model.settings(),
        averaging: args.averaging.settings(),
    };
    let covariances = !args.no_covariances;
    let entries = data.covariance_entries(method);
    if covariances && entries > COVARIANCE_MAX_ENTRIES {
        return Err(Failure::bad_input(format!(
            "{origin}: the covariances of {} tasks of d = {} would be up to {entries} numbers, \
             above the limit of {COVARIANCE_MAX_ENTRIES} (≈ 100 MB of JSON); pass \
             --no-covariances to write the means only",
            data.stats.len(),
            data.prior.dim()
        )));
    }
    let output = run_fit(
        &data,
        new.as_ref(),
        method,
        &settings,
        args.seed,
        covariances,
    )
    .map_err(|e| match e {
        Error::Numerical(NumericalError::NotPositiveDefinite { .. }) => {
            match input.numerical_hint() {
                Some(hint) => Failure::runtime(format!("{e}; {hint}")),
                None => Failure::runtime(e.to_string()),
            }
        }
        other => Failure::from_error(other, flag_of),
    })?;
    let largest = input.largest_magnitude();
    if largest >= ROUND_OFF_MAGNITUDE {
        // A warning only: the weights can still be right; the objective and σ² lose meaning.
        let _ = writeln!(
            std::io::stderr(),
            "warning: {origin}: features or targets reach {largest:e}; from about \
             {ROUND_OFF_MAGNITUDE:e} on the factorisations lose precision and the objective \
             and σ² their meaning: rescale the targets (and the prior with them)"
        );
    }
    serde_json::to_string_pretty(&output)
        .map_err(|e| Failure::runtime(format!("serialising the result: {e}")))
}
