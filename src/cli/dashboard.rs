//! The dashboard's flags (the default action), `--headless`, `--transitions FILE` (the
//! dashboard on `learn`'s run, with `learn`'s flags and checks), and `replay FILE`.

use std::io::IsTerminal;
use std::path::{Path, PathBuf};

use bmtl::dashboard::config::{JobConfig, RunConfig, Scenario};
use bmtl::dashboard::figures::export_figures;
use bmtl::dashboard::headless::{run_headless, summary};
use bmtl::dashboard::jobs::{TransitionsJob, job_for};
use bmtl::dashboard::protocol::{NEW_SAMPLES_DEFAULT, Pace};
use bmtl::dashboard::runs::RunLedger;
use bmtl::dashboard::snapshot::{self, RunState};
use bmtl::dashboard::worker::Job;
use bmtl::dashboard::worker::WorkerHandle;
use bmtl::experiment::files::{max_input_bytes, read_json_text};
use bmtl::inference::{AveragingSettings, McmtlSettings, Method};
use bmtl::model::Samples;
use clap::{Args, ValueEnum};

use crate::cli::Failure;
use crate::cli::fit::MethodArg;
use crate::cli::learn::{self, Learners, TaskFileArgs};
use crate::cli::model::{self, ModelArgs};

/// Flags of the dashboard (the default action) and of `--headless`.
#[derive(Debug, Args)]
pub struct DashboardArgs {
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
    /// Experiment: pendulum (docs/model.md §8) or regression (§7) [default: pendulum].
    #[arg(long, value_enum)]
    scenario: Option<ScenarioArg>,
    /// JSON file with the same settings (scenario, tasks, samples_per_task, tau, seed,
    /// hyperprior, model; docs/usage.md); flags override it.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Directory for exported snapshots.
    #[arg(long, value_name = "DIR", default_value = ".")]
    out_dir: PathBuf,
    /// Run without the terminal UI: progress on stderr, final snapshot in --out-dir,
    /// summary on stdout (always at full speed).
    #[arg(long)]
    headless: bool,
    /// Gibbs sweeps per second in the dashboard: `full` or 1..=100000; `<` / `>` change it
    /// [default: 500].
    #[arg(long, value_parser = parse_pace)]
    pace: Option<Pace>,
    /// Samples N_new of each new task `n`, `1` and `2` draw in the pendulum dashboard,
    /// 10..=100000 [default: 50].
    #[arg(long, value_name = "N", value_parser = parse_new_samples)]
    new_samples: Option<usize>,
    /// Whose classes the new tasks are transferred from: MCMTL's mixture, SCMTL's one
    /// class, or none (stl: they learn alone only).
    #[arg(long, value_enum, default_value_t = MethodArg::Mcmtl)]
    transfer_from: MethodArg,
    /// Watch `learn` on the tasks of this transitions CSV (docs/learn.md) instead of a
    /// built-in scenario, with `learn`'s --features, --rbf-grid, --actions, --gamma,
    /// --iterations, --tau, --seed and model flags; `-` (standard input) only with
    /// --headless.
    #[arg(
        long,
        value_name = "FILE",
        conflicts_with_all = ["tasks", "samples", "scenario", "config"]
    )]
    transitions: Option<String>,
    #[command(flatten)]
    file: TaskFileArgs,
    #[command(flatten)]
    model: ModelArgs,
}

/// `--scenario`: the command-line names of [`Scenario`].
#[derive(Debug, Clone, Copy, ValueEnum)]
enum ScenarioArg {
    Pendulum,
    Regression,
}

impl ScenarioArg {
    fn scenario(self) -> Scenario {
        match self {
            ScenarioArg::Pendulum => Scenario::Pendulum,
            ScenarioArg::Regression => Scenario::Regression,
        }
    }
}

/// The flag that sets a field of [`RunConfig`] (the config file's key in parentheses).
fn flag_of(field: &str) -> Option<&'static str> {
    Some(match field {
        "tasks" => "--tasks (tasks)",
        "samples_per_task" => "--samples (samples_per_task)",
        "tau" => "--tau (tau)",
        other => return model::flag_of(other),
    })
}

/// `--pace`: `full` or a number of sweeps per second in [`Pace::RATE_RANGE`].
fn parse_pace(text: &str) -> Result<Pace, String> {
    let range = Pace::RATE_RANGE;
    let allowed = || format!("allowed: full or {}..={}", range.start(), range.end());
    if text == "full" {
        return Ok(Pace::Full);
    }
    let rate: u32 = text
        .parse()
        .map_err(|_| format!("{text:?} is not a pace ({})", allowed()))?;
    if range.contains(&rate) {
        Ok(Pace::PerSecond(rate))
    } else {
        Err(format!(
            "{rate} is outside the allowed range ({})",
            allowed()
        ))
    }
}

/// `--new-samples`: a sample count in [`Samples::RANGE`].
fn parse_new_samples(text: &str) -> Result<usize, String> {
    let range = Samples::RANGE;
    let allowed = format!("{}..={}", range.start(), range.end());
    let n: usize = text
        .parse()
        .map_err(|_| format!("{text:?} is not a sample count (allowed: {allowed})"))?;
    if range.contains(&n) {
        Ok(n)
    } else {
        Err(format!("{n} is outside the allowed range {allowed}"))
    }
}

/// Both standard input and output must be a terminal for the dashboard and replay; `hint`
/// says what to do instead.
fn require_terminal(what: &str, hint: &str) -> Result<(), Failure> {
    if std::io::stdout().is_terminal() && std::io::stdin().is_terminal() {
        Ok(())
    } else {
        Err(Failure::bad_input(format!(
            "{what} needs a terminal, but standard input or output is not one; \
             {hint}"
        )))
    }
}

/// The job and first run of `--transitions FILE`: `learn`'s run with `learn`'s defaults
/// for what the dashboard has no flag for (--outer, --gibbs-per-task, the kept draws).
fn transitions_job(
    path: &str,
    args: &DashboardArgs,
) -> Result<(Box<dyn Job>, JobConfig, u64), Failure> {
    if path == "-" && !args.headless {
        return Err(Failure::bad_input(
            "--transitions -: the dashboard reads keys from the terminal, so it takes no tasks \
             on standard input; give a file, or add --headless",
        ));
    }
    let defaults = McmtlSettings::pendulum();
    let learners = Learners {
        methods: Method::ALL.to_vec(),
        tau: args.tau.unwrap_or(defaults.tau),
        outer: defaults.n_outer,
        gibbs_per_task: defaults.gibbs_per_task,
        model: args.model.settings(),
        averaging: AveragingSettings::default(),
        seed: args.seed.unwrap_or(0),
    };
    let seed = learners.seed;
    let (file, config, _) = learn::learn_config(path, &args.file, learners)?;
    let (job, config) = TransitionsJob::new(file, config, path, args.file.features())
        .map_err(|e| Failure::from_error(e, |field| learn::features_flag(&args.file, field)))?;
    Ok((Box::new(job), config, seed))
}

/// Opens the dashboard, or runs headless.
pub fn run(args: &DashboardArgs) -> Result<String, Failure> {
    let (job, config, seed) = match &args.transitions {
        Some(path) => transitions_job(path, args)?,
        None => built_in_job(args)?,
    };
    check_out_dir(&args.out_dir)?;
    run_job(job, config, seed, args)
}

/// The job and first run of a built-in scenario, from --config and the flags.
fn built_in_job(args: &DashboardArgs) -> Result<(Box<dyn Job>, JobConfig, u64), Failure> {
    let file = match &args.config {
        Some(path) => {
            let origin = format!("--config {}", path.display());
            let file = std::fs::File::open(path)
                .map_err(|e| Failure::bad_input(format!("{origin}: {e}")))?;
            let text = read_json_text(file, &origin, max_input_bytes()?)?;
            RunConfig::from_json(&text, &origin)?
        }
        None => RunConfig::default(),
    };
    let flags = RunConfig {
        scenario: args.scenario.map(ScenarioArg::scenario),
        tasks: args.tasks,
        samples_per_task: args.samples,
        tau: args.tau,
        seed: args.seed,
        hyperprior: None,
        model: args.model.given().then(|| args.model.settings()),
    };
    let (config, seed) = file
        .overridden_by(flags)
        .validate()
        .map_err(|e| Failure::from_error(e, flag_of))?;
    let job = job_for(config.scenario, args.transfer_from.method())?;
    Ok((job, config, seed))
}

/// Runs `job` headless or in the dashboard.
fn run_job(
    job: Box<dyn Job>,
    config: JobConfig,
    seed: u64,
    args: &DashboardArgs,
) -> Result<String, Failure> {
    if args.headless {
        let outcome = run_headless(job, config, seed, &args.out_dir, &mut std::io::stderr())
            .map_err(|e| Failure::runtime(format!("headless run: {e}")))?;
        let text = summary(&outcome.snapshot);
        let path = match outcome.export {
            Ok(path) => path,
            Err(e) => {
                return Err(
                    Failure::runtime(format!("exporting the final snapshot: {e}"))
                        .with_stdout(text),
                );
            }
        };
        let mut runs = RunLedger::default();
        runs.observe(&outcome.snapshot);
        runs.mark_saved(outcome.snapshot.run);
        let text = format!("{text}\nsnapshot: {}\n{}", path.display(), runs.summary());
        if outcome.snapshot.state == RunState::Error {
            return Err(Failure::runtime("the run failed (see the summary)").with_stdout(text));
        }
        return Ok(text);
    }
    require_terminal(
        "the dashboard",
        "use --headless (progress on stderr, final snapshot in --out-dir, summary on stdout)",
    )?;
    let pace = args.pace.unwrap_or(Pace::DEFAULT);
    let worker = WorkerHandle::spawn(job, config, seed, pace, args.out_dir.clone())
        .map_err(|e| Failure::runtime(format!("starting the worker thread: {e}")))?;
    let new_samples = args.new_samples.unwrap_or(NEW_SAMPLES_DEFAULT);
    bmtl::ui::run_live(worker, pace, new_samples, &args.out_dir)
        .map_err(|e| Failure::runtime(format!("terminal: {e}")))
}

/// `--out-dir` must be an existing directory that takes a new file: checked before a run,
/// so that its exports do not fail at the end.
fn check_out_dir(dir: &Path) -> Result<(), Failure> {
    let bad =
        |problem: String| Failure::bad_input(format!("--out-dir {}: {problem}", dir.display()));
    if !dir.is_dir() {
        return Err(bad("not an existing directory".into()));
    }
    let probe = dir.join(format!(".bmtl-write-probe-{}", std::process::id()));
    std::fs::File::create(&probe).map_err(|e| bad(format!("not writable: {e}")))?;
    // The probe is empty and ours; a failure to remove it leaves an empty hidden file.
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Opens an exported snapshot read-only, or renders its charts into `figures`.
pub fn replay(file: &Path, figures: Option<&Path>) -> Result<String, Failure> {
    let snapshot = snapshot::load_bounded(file, max_input_bytes()?)
        .map_err(|e| Failure::bad_input(format!("replay: {e}")))?;
    if let Some(dir) = figures {
        std::fs::create_dir_all(dir)
            .map_err(|e| Failure::runtime(format!("replay --figures {}: {e}", dir.display())))?;
        let [svg, png] = export_figures(&snapshot, dir)
            .map_err(|e| Failure::runtime(format!("replay --figures: {e}")))?;
        return Ok(format!("{}\n{}", svg.display(), png.display()));
    }
    require_terminal(
        "replay",
        "run it in a terminal, or read the snapshot's JSON directly",
    )?;
    bmtl::ui::run_replay(snapshot, &file.display().to_string())
        .map_err(|e| Failure::runtime(format!("terminal: {e}")))?;
    Ok(String::new())
}
