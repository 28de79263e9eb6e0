//! `bmtl-tui` — the command line of bmtl: without a subcommand it opens the dashboard (or
//! runs `--headless`); `replay FILE` opens an exported snapshot; `fit` runs STL, SCMTL or
//! MCMTL on tasks read from JSON; `reproduce` runs the paper's experiments. Parsing and exit
//! codes live here; the work is in the `bmtl` library.

use std::io::{IsTerminal, Read};
use std::path::PathBuf;
use std::process::ExitCode;

use bmtl::Error;
use bmtl::experiment::config::{RunConfig, Scenario};
use bmtl::experiment::fit::{FitInput, Method, run_fit};
use bmtl::experiment::headless::{run_headless, summary};
use bmtl::experiment::pendulum::{self, PendulumArgs};
use bmtl::experiment::regression::{self, RegressionArgs};
use bmtl::experiment::snapshot::{self, RunState};
use bmtl::experiment::worker::WorkerHandle;
use bmtl::inference::{EmSettings, InitialAssignment, McmtlSettings};
use clap::{Args, Parser, Subcommand, ValueEnum};

/// Bayesian multi-task reinforcement learning (Lazaric & Ghavamzadeh, ICML 2010).
#[derive(Debug, Parser)]
#[command(name = "bmtl-tui", version, about, long_about = None)]
#[command(args_conflicts_with_subcommands = true)]
struct Cli {
    #[command(subcommand)]
    command: Option<Command>,
    #[command(flatten)]
    dashboard: DashboardArgs,
}

/// Flags of the dashboard (the default action) and of `--headless`.
#[derive(Debug, Args)]
struct DashboardArgs {
    /// Number of tasks M, 2..=100 [default: 10].
    #[arg(long)]
    tasks: Option<usize>,
    /// Samples (transitions) per task N, 10..=100000 [default: 300].
    #[arg(long)]
    samples: Option<usize>,
    /// DP concentration τ, 1e-6..=1e6 [default: 2].
    #[arg(long, allow_negative_numbers = true)]
    tau: Option<f64>,
    /// Seed of the run; `r` in the dashboard moves to the next one [default: 0].
    #[arg(long)]
    seed: Option<u64>,
    /// Experiment: pendulum (SPEC §8) or regression (SPEC §7) [default: pendulum].
    #[arg(long, value_enum)]
    scenario: Option<Scenario>,
    /// JSON file with the same settings (tasks, samples_per_task, tau, seed, scenario,
    /// hyperprior); flags override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Directory for exported snapshots.
    #[arg(long, value_name = "DIR", default_value = ".")]
    out_dir: PathBuf,
    /// Run without the terminal UI: progress on stderr, final snapshot in --out-dir,
    /// summary on stdout.
    #[arg(long)]
    headless: bool,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Open an exported snapshot (bmtl-snapshot-<seed>-<k>.json) read-only in the dashboard.
    Replay {
        /// The snapshot file.
        file: PathBuf,
    },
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
        model: bmtl::model::ModelSettings::paper(),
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

/// Both standard input and output must be a terminal for the dashboard.
fn require_terminal(what: &str) -> Result<(), Failure> {
    if std::io::stdout().is_terminal() && std::io::stdin().is_terminal() {
        Ok(())
    } else {
        Err(Failure {
            message: format!(
                "{what} needs a terminal, but standard input or output is not one; \
                 use --headless (progress on stderr, final snapshot in --out-dir, summary on stdout)"
            ),
            code: 2,
        })
    }
}

fn dashboard(args: &DashboardArgs) -> Result<String, Failure> {
    let bad_input = |message: String| Failure { message, code: 2 };
    let file = match &args.config {
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .map_err(|e| bad_input(format!("--config {}: {e}", path.display())))?;
            RunConfig::from_json(&text, &path.display().to_string())?
        }
        None => RunConfig::default(),
    };
    let flags = RunConfig {
        scenario: args.scenario,
        tasks: args.tasks,
        samples_per_task: args.samples,
        tau: args.tau,
        seed: args.seed,
        hyperprior: None,
    };
    let (config, seed) = file.overridden_by(flags).validate()?;
    if !args.out_dir.is_dir() {
        return Err(bad_input(format!(
            "--out-dir {}: not an existing directory",
            args.out_dir.display()
        )));
    }
    let job = bmtl::experiment::jobs::job_for(config.scenario)?;
    if args.headless {
        let outcome = run_headless(job, config, seed, &args.out_dir, &mut std::io::stderr())
            .map_err(|e| Failure {
                message: format!("headless run: {e}"),
                code: 1,
            })?;
        let path = outcome.export.map_err(|e| Failure {
            message: format!("exporting the final snapshot: {e}"),
            code: 1,
        })?;
        let text = format!(
            "{}\nsnapshot: {}",
            summary(&outcome.snapshot),
            path.display()
        );
        if outcome.snapshot.state == RunState::Error {
            println!("{text}");
            return Err(Failure {
                message: "the run failed (see the summary)".into(),
                code: 1,
            });
        }
        return Ok(text);
    }
    require_terminal("the dashboard")?;
    let worker =
        WorkerHandle::spawn(job, config, seed, args.out_dir.clone()).map_err(|e| Failure {
            message: format!("starting the worker thread: {e}"),
            code: 1,
        })?;
    bmtl::ui::run_live(&worker).map_err(|e| Failure {
        message: format!("terminal: {e}"),
        code: 1,
    })?;
    Ok(String::new())
}

fn replay(file: &std::path::Path) -> Result<String, Failure> {
    let snapshot = snapshot::load(file).map_err(|e| Failure {
        message: format!("replay: {e}"),
        code: 2,
    })?;
    require_terminal("replay")?;
    bmtl::ui::run_replay(snapshot, &file.display().to_string()).map_err(|e| Failure {
        message: format!("terminal: {e}"),
        code: 1,
    })?;
    Ok(String::new())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match &cli.command {
        Some(Command::Fit(args)) => fit(args),
        Some(Command::Reproduce(Reproduce::Pendulum(args))) => reproduce_pendulum(args),
        // `reproduce regression` prints its tables as it finishes; nothing is left to print.
        Some(Command::Reproduce(Reproduce::Regression(args))) => regression::reproduce(args)
            .map(|_| String::new())
            .map_err(Failure::from),
        Some(Command::Replay { file }) => replay(file),
        None => dashboard(&cli.dashboard),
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
