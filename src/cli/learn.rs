//! `bmtl-tui learn`: policy iteration with STL, SCMTL and MCMTL on tasks read from a
//! transitions CSV (docs/learn.md); and `bmtl-tui transitions pendulum`, which writes the
//! built-in pendulum's samples in that format. Flags map to [`LearnConfig`]; field names in
//! the library's errors map back to flags. The dashboard's `--transitions` shares the flags
//! of [`TaskFileArgs`] and the reading and validation of [`learn_config`].

use std::io::BufReader;
use std::path::PathBuf;

use bmtl::experiment::files::{max_input_bytes, read_json_text};
use bmtl::experiment::learn::csv::{TransitionsFile, read_transitions, write_transitions};
use bmtl::experiment::learn::{
    FeatureChoice, LearnConfig, LearnObserver, LearnProblem, StepRecord, learn_new_tasks, output,
    run_learn,
};
use bmtl::experiment::parallel::resolve_threads;
use bmtl::inference::{AveragingSettings, EmSettings, InitialAssignment, McmtlSettings, Method};
use bmtl::model::ModelSettings;
use bmtl::rl::{PendulumTask, RbfConfig, TaskTransitions};
use clap::{Args, Subcommand, ValueEnum};

use crate::cli::Failure;
use crate::cli::averaging::{self, AveragingArgs};
use crate::cli::model::{self, ModelArgs};

/// The flags of a transitions file's learning problem, shared by `learn` and the
/// dashboard's `--transitions` (which they need).
#[derive(Debug, Args)]
pub struct TaskFileArgs {
    /// `rbf`: a grid of --rbf-grid RBFs per state dimension over the 5 %–95 % quantiles of
    /// the states; or a JSON file with `centres`, `widths`, `constant`.
    #[arg(
        long,
        default_value = "rbf",
        value_name = "rbf|FILE",
        requires = "transitions"
    )]
    features: String,
    /// Grid points G per state dimension of `--features rbf` (d = A·(1 + G^k)), ≥ 1.
    #[arg(long, default_value_t = 3, value_name = "G", requires = "transitions")]
    rbf_grid: usize,
    /// The number of actions A [default: the largest action in the file + 1].
    #[arg(long, value_name = "A", requires = "transitions")]
    actions: Option<usize>,
    /// The discount γ ∈ [0, 1).
    #[arg(
        long,
        default_value_t = 0.9,
        allow_negative_numbers = true,
        requires = "transitions"
    )]
    gamma: f64,
    /// Policy-iteration steps, ≥ 1.
    #[arg(
        long,
        default_value_t = 10,
        value_parser = clap::value_parser!(u64).range(1..),
        requires = "transitions"
    )]
    iterations: u64,
}

/// Flags of `bmtl-tui learn`.
#[derive(Debug, Args)]
pub struct LearnArgs {
    /// The transitions CSV (format in docs/learn.md); `-` reads standard input.
    #[arg(long, value_name = "FILE")]
    transitions: String,
    #[command(flatten)]
    file: TaskFileArgs,
    /// Which learners to run, each on the same samples.
    #[arg(long, value_enum, default_value_t = MethodArg::All)]
    method: MethodArg,
    /// τ > 0, the DP concentration of MCMTL (the paper's pendulum value: 2).
    #[arg(long, default_value_t = 2.0, allow_negative_numbers = true)]
    tau: f64,
    /// Gibbs sweeps per outer iteration = this × number of tasks (MCMTL), ≥ 1.
    #[arg(long, default_value_t = 20, value_parser = clap::value_parser!(u64).range(1..))]
    gibbs_per_task: u64,
    /// EM/Gibbs alternations (MCMTL), ≥ 1.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    outer: u64,
    /// Seed of every random stream (step 1's next actions, MCMTL's sampler).
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Worker threads (the methods run in parallel) [default: all cores].
    #[arg(long)]
    threads: Option<usize>,
    /// New tasks, a second transitions CSV of the same format (same k, actions below A): each
    /// learns alone (stl, lspi) and under SCMTL's and MCMTL's transferred prior.
    #[arg(long, value_name = "FILE")]
    new: Option<String>,
    /// Directory for policies.json, tasks.csv, summary.md and the figures (written
    /// atomically); without it only the summary is printed.
    #[arg(long, value_name = "DIR")]
    out: Option<PathBuf>,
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
    All,
}

/// Sources of `bmtl-tui transitions`.
#[derive(Debug, Subcommand)]
pub enum Transitions {
    /// The built-in pendulum's random-action samples, tasks drawn from its two classes
    /// (docs/model.md §8), as a transitions CSV with a `class` column on stdout.
    Pendulum(PendulumTransitionsArgs),
}

/// Flags of `bmtl-tui transitions pendulum`.
#[derive(Debug, Args)]
pub struct PendulumTransitionsArgs {
    /// Tasks M, ≥ 1.
    #[arg(long, default_value_t = 10, value_parser = clap::value_parser!(u64).range(1..))]
    tasks: u64,
    /// Transitions per task N, ≥ 1.
    #[arg(long, default_value_t = 300, value_parser = clap::value_parser!(u64).range(1..))]
    samples: u64,
    /// Seed of the task and sample streams.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

/// The flag that sets a field named in a library error.
fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "method" => "--method",
        "actions" => "--actions",
        "rbf_grid" => "--rbf-grid",
        "gamma" => "--gamma",
        "iterations" => "--iterations",
        "tau" => "--tau",
        "n_outer" => "--outer",
        "gibbs_per_task" => "--gibbs-per-task",
        "threads" => "--threads",
        "out" => "--out",
        other => return averaging::flag_of(other).or_else(|| model::flag_of(other)),
    })
}

/// Reads the transitions file `path` named by `flag` (`--transitions`, `--new`).
fn read_file(flag: &str, path: &str) -> Result<TransitionsFile, Failure> {
    let origin = format!("{flag} {path}");
    let limit = max_input_bytes()?;
    let file = if path == "-" {
        read_transitions(std::io::stdin().lock(), &origin, limit)
    } else {
        let file =
            std::fs::File::open(path).map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
        read_transitions(BufReader::with_capacity(1 << 16, file), &origin, limit)
    };
    Ok(file?)
}

/// Reads `--features`: `rbf` or a features file.
fn feature_choice(args: &TaskFileArgs) -> Result<FeatureChoice, Failure> {
    if args.features == "rbf" {
        return Ok(FeatureChoice::Grid {
            points: args.rbf_grid,
        });
    }
    let origin = format!("--features {}", args.features);
    let file = std::fs::File::open(&args.features)
        .map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
    let text = read_json_text(file, &origin, max_input_bytes()?)?;
    let config: RbfConfig =
        serde_json::from_str(&text).map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
    Ok(FeatureChoice::Explicit(config))
}

/// Prints each step on stderr when it is a terminal.
struct Progress {
    shown: bool,
}

impl LearnObserver for Progress {
    fn on_step(&mut self, r: &StepRecord) -> std::ops::ControlFlow<()> {
        if self.shown {
            eprintln!("{} step {}: {} classes", r.method, r.iteration, r.classes);
        }
        std::ops::ControlFlow::Continue(())
    }
}

/// What `learn` reads besides the file's problem: the learners and MCMTL's settings.
pub struct Learners {
    /// The methods run.
    pub methods: Vec<Method>,
    /// τ.
    pub tau: f64,
    /// Outer MCMTL iterations.
    pub outer: usize,
    /// Gibbs sweeps per task and outer iteration.
    pub gibbs_per_task: usize,
    /// Every method's model.
    pub model: ModelSettings,
    /// MCMTL's kept draws.
    pub averaging: AveragingSettings,
    /// The seed.
    pub seed: u64,
}

/// Reads `--features` and the file `path` and checks them with the learners' settings as
/// `learn` does: the file, the configuration and the problem it validates to, or the
/// error naming the flag.
pub fn learn_config(
    path: &str,
    args: &TaskFileArgs,
    learners: Learners,
) -> Result<(TransitionsFile, LearnConfig, LearnProblem), Failure> {
    let features = feature_choice(args)?;
    let file = read_file("--transitions", path)?;
    let config = LearnConfig {
        features,
        actions: args.actions,
        methods: learners.methods,
        iterations: args.iterations as usize,
        gamma: args.gamma,
        mcmtl: McmtlSettings {
            tau: learners.tau,
            n_outer: learners.outer,
            gibbs_per_task: learners.gibbs_per_task,
            init: InitialAssignment::Singletons,
            em: EmSettings::default(),
            model: learners.model,
            averaging: learners.averaging,
        },
        seed: learners.seed,
    };
    let problem = config
        .validate(&file, &format!("--transitions {path}"))
        .map_err(|e| Failure::from_error(e, |field| features_flag(args, field)))?;
    Ok((file, config, problem))
}

/// The flag of a field named in an error of the file's problem.
pub fn features_flag(args: &TaskFileArgs, field: &str) -> Option<&'static str> {
    if field == "features" {
        return Some(if args.features == "rbf" {
            "--features"
        } else {
            "--features FILE"
        });
    }
    flag_of(field)
}

impl TaskFileArgs {
    /// The `--features` value as given.
    pub fn features(&self) -> &str {
        &self.features
    }
}

/// Runs `learn` and returns the Markdown summary.
pub fn run(args: &LearnArgs) -> Result<String, Failure> {
    let new_file = match &args.new {
        Some(path) if path == "-" && args.transitions == "-" => {
            return Err(Failure::bad_input(
                "--new: standard input is already --transitions; name a file".to_string(),
            ));
        }
        Some(path) => Some((read_file("--new", path)?, format!("--new {path}"))),
        None => None,
    };
    let methods = match args.method {
        MethodArg::Stl => vec![Method::Stl],
        MethodArg::Scmtl => vec![Method::Scmtl],
        MethodArg::Mcmtl => vec![Method::Mcmtl],
        MethodArg::All => Method::ALL.to_vec(),
    };
    let learners = Learners {
        methods,
        tau: args.tau,
        outer: args.outer as usize,
        gibbs_per_task: args.gibbs_per_task as usize,
        model: args.model.settings(),
        averaging: args.averaging.settings(),
        seed: args.seed,
    };
    let (_, _, problem) = learn_config(&args.transitions, &args.file, learners)?;
    let new_tasks = new_file
        .map(|(file, origin)| problem.new_tasks(&file, &origin))
        .transpose()
        .map_err(|e| Failure::from_error(e, |field| features_flag(&args.file, field)))?;
    let threads =
        resolve_threads(args.threads, "threads").map_err(|e| Failure::from_error(e, flag_of))?;
    use std::io::IsTerminal;
    let mut progress = Progress {
        shown: std::io::stderr().is_terminal(),
    };
    let result =
        run_learn(&problem, threads, &mut progress).map_err(|e| Failure::from_error(e, flag_of))?;
    let new = new_tasks
        .map(|new| learn_new_tasks(&problem, &new, &result))
        .transpose()
        .map_err(|e| Failure::from_error(e, flag_of))?;
    if let Some(dir) = &args.out {
        output::write_dir(dir, &problem, &result, new.as_ref())
            .map_err(|e| Failure::from_error(e, flag_of))?;
    }
    Ok(output::markdown(&problem, &result, new.as_ref()))
}

/// Runs `transitions pendulum`: the CSV on stdout.
pub fn transitions(command: &Transitions) -> Result<String, Failure> {
    let Transitions::Pendulum(args) = command;
    let classes = bmtl::env::default_classes();
    let tasks: Vec<PendulumTask> = (0..args.tasks)
        .map(|m| PendulumTask::draw(&classes, args.seed, m, args.samples as usize))
        .collect();
    let names: Vec<String> = (0..tasks.len()).map(|m| format!("pendulum-{m}")).collect();
    let labels: Vec<String> = tasks.iter().map(|t| t.class.to_string()).collect();
    let transitions: Vec<TaskTransitions> = tasks
        .iter()
        .map(|t| TaskTransitions::from_pendulum(&t.samples))
        .collect();
    let mut bytes = Vec::new();
    write_transitions(&mut bytes, &names, &transitions, Some(&labels))
        .map_err(|e| Failure::runtime(format!("writing the transitions: {e}")))?;
    String::from_utf8(bytes).map_err(|e| Failure::runtime(format!("writing the transitions: {e}")))
}
