//! `bmtl-tui reproduce regression|pendulum|merge`: the clap flags of the two runners, mapped
//! to the library's raw configurations ([`RegressionConfig`], [`PendulumConfig`]); field
//! names in the library's errors are mapped back to flag names (`grid_n` → `--grid-n`). The
//! files go to `--out`, the tables are returned for the caller to print on stdout (the one
//! writer that ends quietly on a closed pipe), a progress bar goes to stderr when it is a
//! terminal.
//! `merge` reads the `results.json` of the shards (`--shard I/N`) of either runner and writes
//! the report of the single run they add up to.

use std::path::{Path, PathBuf};

use crate::cli::Failure;
use crate::cli::averaging::AveragingArgs;
use crate::cli::model::{self, ModelArgs};
use bmtl::Error;
use bmtl::error::InvalidSetting;
use bmtl::experiment::paper;
use bmtl::experiment::reproduce::pendulum::{self, Figure, PendulumConfig};
use bmtl::experiment::reproduce::regression::{self, Experiment, RegressionConfig};
use bmtl::experiment::reproduce::{self, AnyReport, ProgressBar, Report, Shard, output};
use bmtl::inference::TransferMode;
use clap::{Args, Subcommand, ValueEnum};

/// The experiments of `bmtl-tui reproduce`.
#[derive(Debug, Subcommand)]
pub enum Reproduce {
    /// The regression benchmark (paper §6.1): experiments E1, E2, E3.
    Regression(RegressionArgs),
    /// Inverted pendulum, paper Fig. 5b/5c (docs/model.md §8).
    Pendulum(PendulumArgs),
    /// Merge the results.json of `reproduce regression|pendulum --shard I/N` runs into one
    /// report.
    Merge(MergeArgs),
}

/// Flags of `bmtl-tui reproduce merge`.
#[derive(Debug, Clone, Args)]
pub struct MergeArgs {
    /// The `--out` directories of the shards, each holding a results.json.
    #[arg(required = true, value_name = "DIR")]
    pub dirs: Vec<PathBuf>,
    /// Directory for the merged results.json, CSV files and results.md.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
}

/// Parses `--shard I/N`.
fn parse_shard(text: &str) -> Result<Shard, String> {
    Shard::parse(text).map_err(|e| match e {
        Error::Invalid(InvalidSetting { problem, .. }) => problem,
        other => other.to_string(),
    })
}

/// Which regression experiments to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ExperimentArg {
    /// One class: SCMTL vs STL.
    E1,
    /// Four classes: SCMTL, MCMTL, oracle vs STL.
    E2,
    /// Transfer to new tasks.
    E3,
    /// E1, E2 and E3.
    All,
}

/// Flags of `bmtl-tui reproduce regression`.
#[derive(Debug, Clone, Args)]
pub struct RegressionArgs {
    /// Which experiment(s) to run.
    #[arg(long, value_enum, default_value_t = ExperimentArg::All)]
    pub experiment: ExperimentArg,
    /// Independent runs per cell, 1..=1000000 [default: 100, or 10 with --quick].
    #[arg(long)]
    pub runs: Option<usize>,
    /// Samples per task N, comma-separated [default: 20,30,40,60,100, or 20,100 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub grid_n: Option<Vec<usize>>,
    /// Tasks M, comma-separated [default: 20,40,60,80,100, or 20,40 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub grid_m: Option<Vec<usize>>,
    /// Training tasks M of E3, comma-separated [default: 4,8,16,24,32, or 4,16,32 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub grid_m_transfer: Option<Vec<usize>>,
    /// The seed of every random stream.
    #[arg(long, default_value_t = paper::SEED)]
    pub seed: u64,
    /// Worker threads, 1..=256 [default: all cores]; results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Directory for results.json, results.csv, results.md and the figures (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A reduced grid and run count that still shows every claim of the paper.
    #[arg(long)]
    pub quick: bool,
    /// A task-classes JSON file instead of the built-in classes of docs/model.md §7.
    #[arg(long, value_name = "FILE")]
    pub classes: Option<PathBuf>,
    /// New tasks per E3 run [default: 100, docs/model.md §7].
    #[arg(long)]
    pub transfer_tasks: Option<usize>,
    /// Gibbs sweeps per task and outer iteration [default: 100, the paper's Table 1].
    #[arg(long)]
    pub gibbs_per_task: Option<usize>,
    /// E3's MCMTL transfer: the mixture over the kept draws, or the paper's last draw.
    #[arg(long, value_enum, default_value_t = TransferArg::Averaged)]
    pub transfer: TransferArg,
    /// Run only shard I of N (1 ≤ I ≤ N ≤ runs): a contiguous block of the runs, for
    /// `reproduce merge`.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    #[command(flatten)]
    pub averaging: AveragingArgs,
    #[command(flatten)]
    pub model: ModelArgs,
}

/// How E3's MCMTL transfers to a new task.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum TransferArg {
    /// Posterior averaging over the kept draws (docs/model.md §10.5).
    Averaged,
    /// The class of the last draw (docs/model.md §6.2, the paper's).
    LastDraw,
}

/// Which pendulum figure(s) to reproduce.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum FigureArg {
    /// Balanced steps vs N at fixed M.
    #[value(name = "5b")]
    Fig5b,
    /// Area ratio vs M.
    #[value(name = "5c")]
    Fig5c,
    /// Both (5b and 5c).
    All,
    /// New tasks learning from the training tasks' classes (docs/model.md §10.14).
    Transfer,
}

/// Flags of `bmtl-tui reproduce pendulum`.
#[derive(Debug, Clone, Args)]
pub struct PendulumArgs {
    /// Figure to reproduce.
    #[arg(long, value_enum, default_value = "all")]
    pub figure: FigureArg,
    /// Independent runs, 1..=1000000 [default: 100, or 4 with --quick].
    #[arg(long)]
    pub runs: Option<usize>,
    /// Tasks M of Fig. 5b [default: 10].
    #[arg(long)]
    pub tasks: Option<usize>,
    /// Samples per task N, comma-separated; Fig. 5c needs two or more [default:
    /// 100,200,300,400,500, or 100,300,500 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub samples: Option<Vec<usize>>,
    /// Task counts M of Fig. 5c, comma-separated [default: 2,4,…,20, or 2,6,10 with --quick].
    #[arg(long, value_delimiter = ',')]
    pub task_counts: Option<Vec<usize>>,
    /// Master seed; run r uses a seed derived from (seed, r).
    #[arg(long, default_value_t = paper::SEED)]
    pub seed: u64,
    /// Policy-iteration steps [default: 10, as in the paper].
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Worker threads, 1..=256 [default: all cores]; results do not depend on it.
    #[arg(long)]
    pub threads: Option<usize>,
    /// Directory for results.json, fig5b.csv, fig5c.csv, cells.csv, results.md and the figures
    /// (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// A small configuration (4 runs, N 100,300,500, M 2,6,10) that finishes in seconds.
    #[arg(long)]
    pub quick: bool,
    /// Task classes JSON [default: the paper's two classes, assets/pendulum-classes.json].
    #[arg(long, value_name = "FILE")]
    pub task_classes: Option<PathBuf>,
    /// Run only shard I of N (1 ≤ I ≤ N ≤ runs): a contiguous block of the runs, for
    /// `reproduce merge`.
    #[arg(long, value_name = "I/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// New tasks per run of --figure transfer [default: 100, or 10 with --quick].
    #[arg(long)]
    pub new_tasks: Option<usize>,
    /// Samples per new task N_new of --figure transfer, comma-separated [default:
    /// 25,50,100,200].
    #[arg(long, value_delimiter = ',')]
    pub new_samples: Option<Vec<usize>>,
    #[command(flatten)]
    pub averaging: AveragingArgs,
    #[command(flatten)]
    pub model: ModelArgs,
}

/// The field of the output directory and its flag, shared by the runners and merge.
const OUT_FLAG: &[(&str, &str)] = &[("out", "--out")];

/// Config fields of `reproduce regression` and their flags.
const REGRESSION_FLAGS: &[(&str, &str)] = &[
    ("experiments", "--experiment"),
    ("runs", "--runs"),
    ("grid_n", "--grid-n"),
    ("grid_m", "--grid-m"),
    ("grid_m_transfer", "--grid-m-transfer"),
    ("threads", "--threads"),
    ("classes", "--classes"),
    ("transfer_tasks", "--transfer-tasks"),
    ("gibbs_per_task", "--gibbs-per-task"),
    ("shard", "--shard"),
    ("averaging.burn_in", "--burn-in"),
    ("averaging.thin", "--thin"),
];

/// Config fields of `reproduce pendulum` and their flags.
const PENDULUM_FLAGS: &[(&str, &str)] = &[
    ("runs", "--runs"),
    ("tasks", "--tasks"),
    ("samples", "--samples"),
    ("task_counts", "--task-counts"),
    ("iterations", "--iterations"),
    ("threads", "--threads"),
    ("task_classes", "--task-classes"),
    ("new_tasks", "--new-tasks"),
    ("new_samples", "--new-samples"),
    ("shard", "--shard"),
    ("averaging.burn_in", "--burn-in"),
    ("averaging.thin", "--thin"),
];

impl RegressionArgs {
    /// The library configuration these flags describe.
    pub fn config(&self) -> RegressionConfig {
        let experiments = match self.experiment {
            ExperimentArg::E1 => vec![Experiment::E1],
            ExperimentArg::E2 => vec![Experiment::E2],
            ExperimentArg::E3 => vec![Experiment::E3],
            ExperimentArg::All => Experiment::ALL.to_vec(),
        };
        RegressionConfig {
            experiments,
            runs: self.runs,
            grid_n: self.grid_n.clone(),
            grid_m: self.grid_m.clone(),
            grid_m_transfer: self.grid_m_transfer.clone(),
            seed: self.seed,
            threads: self.threads,
            quick: self.quick,
            classes: self.classes.clone(),
            transfer_tasks: self.transfer_tasks,
            gibbs_per_task: self.gibbs_per_task,
            model: self.model.settings(),
            averaging: self.averaging.settings(),
            transfer: match self.transfer {
                TransferArg::Averaged => TransferMode::Averaged,
                TransferArg::LastDraw => TransferMode::LastDraw,
            },
            shard: self.shard,
        }
    }
}

impl PendulumArgs {
    /// The library configuration these flags describe.
    pub fn config(&self) -> PendulumConfig {
        PendulumConfig {
            figure: match self.figure {
                FigureArg::Fig5b => Figure::Fig5b,
                FigureArg::Fig5c => Figure::Fig5c,
                FigureArg::All => Figure::All,
                FigureArg::Transfer => Figure::Transfer,
            },
            runs: self.runs,
            tasks: self.tasks,
            samples: self.samples.clone(),
            task_counts: self.task_counts.clone(),
            seed: self.seed,
            iterations: self.iterations,
            threads: self.threads,
            quick: self.quick,
            task_classes: self.task_classes.clone(),
            model: self.model.settings(),
            shard: self.shard,
            averaging: self.averaging.settings(),
            new_tasks: self.new_tasks,
            new_samples: self.new_samples.clone(),
        }
    }
}

/// Runs the experiment, writes its files into `--out` and returns its Markdown tables. Exit
/// codes follow [`Error::exit_code`]: 2 for bad flags or input files, 1 for failures while
/// running or writing; when the files cannot be written the tables still go to stdout.
pub fn run(command: &Reproduce) -> Result<String, Failure> {
    match command {
        Reproduce::Regression(args) => {
            let settings = args
                .config()
                .validate()
                .map_err(|e| flag_names(e, REGRESSION_FLAGS))?;
            prepare_out(args.out.as_deref())?;
            let bar = ProgressBar::stderr("regression", "jobs");
            let report = regression::run(&settings, |done, total| bar.update(done, total))?;
            publish(&report, args.out.as_deref())
        }
        Reproduce::Pendulum(args) => {
            let settings = args
                .config()
                .validate()
                .map_err(|e| flag_names(e, PENDULUM_FLAGS))?;
            prepare_out(args.out.as_deref())?;
            let bar = ProgressBar::stderr("pendulum", "runs");
            let report = pendulum::run(&settings, |done, total| bar.update(done, total))?;
            publish(&report, args.out.as_deref())
        }
        Reproduce::Merge(args) => {
            if let Some(out) = &args.out {
                output::check_out_is_not_an_input(out, &args.dirs)
                    .map_err(|e| flag_names(e, OUT_FLAG))?;
            }
            prepare_out(args.out.as_deref())?;
            let parts = args
                .dirs
                .iter()
                .map(|dir| AnyReport::read(&dir.join("results.json")))
                .collect::<Result<Vec<_>, Error>>()?;
            publish(&reproduce::merge(parts)?, args.out.as_deref())
        }
    }
}

/// Checks (and creates) `--out` before any work, so that a run never ends unable to write.
fn prepare_out(out: Option<&Path>) -> Result<(), Failure> {
    match out {
        Some(dir) => output::prepare_out_dir(dir).map_err(|e| flag_names(e, OUT_FLAG).into()),
        None => Ok(()),
    }
}

/// Writes the files into `out` and returns the Markdown tables (also with a failed write).
fn publish(report: &impl Report, out: Option<&Path>) -> Result<String, Failure> {
    let tables = report.markdown();
    match out.map(|dir| report.write(dir)) {
        Some(Err(e)) => Err(Failure::from(e).with_stdout(tables)),
        _ => Ok(tables),
    }
}

/// Renames the field of an [`Error::Invalid`] to its flag when the field (alone, or followed
/// by a space and a detail such as a file name) is one of `flags`.
fn flag_names(error: Error, flags: &[(&str, &str)]) -> Error {
    let Error::Invalid(InvalidSetting { field, problem }) = error else {
        return error;
    };
    let (head, rest) = field.split_once(' ').unwrap_or((&field, ""));
    let flag = flags
        .iter()
        .find(|(name, _)| *name == head)
        .map(|(_, flag)| *flag)
        .or_else(|| model::flag_of(head));
    let field = match flag {
        Some(flag) if rest.is_empty() => flag.to_string(),
        Some(flag) => format!("{flag} {rest}"),
        None => field,
    };
    Error::Invalid(InvalidSetting { field, problem })
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Parser)]
    struct TestCli {
        #[command(subcommand)]
        command: Reproduce,
    }

    fn parse(line: &str) -> Reproduce {
        TestCli::try_parse_from(std::iter::once("test").chain(line.split_whitespace()))
            .unwrap()
            .command
    }

    fn validation_error(line: &str) -> Error {
        match parse(line) {
            Reproduce::Regression(args) => args
                .config()
                .validate()
                .map(|_| ())
                .map_err(|e| flag_names(e, REGRESSION_FLAGS)),
            Reproduce::Pendulum(args) => args
                .config()
                .validate()
                .map(|_| ())
                .map_err(|e| flag_names(e, PENDULUM_FLAGS)),
            Reproduce::Merge(_) => panic!("merge has no configuration"),
        }
        .unwrap_err()
    }

    #[test]
    fn bad_flags_are_rejected_with_the_flag_name() {
        for (line, flag) in [
            ("regression --runs 0", "--runs:"),
            ("regression --grid-m 0,20", "--grid-m:"),
            ("regression --grid-m-transfer 0", "--grid-m-transfer:"),
            ("regression --threads 0", "--threads:"),
            ("regression --transfer-tasks 0", "--transfer-tasks:"),
            ("regression --gibbs-per-task 0", "--gibbs-per-task:"),
            ("regression --classes /nonexistent/c.json", "--classes:"),
            ("regression --runs 2 --shard 3/3", "--shard:"),
            ("pendulum --runs 0", "--runs:"),
            ("pendulum --samples 100", "--samples:"),
            ("pendulum --figure 5c --samples 100", "--samples:"),
            ("pendulum --runs 1000001", "--runs:"),
            (
                "regression --runs 18446744073709551615 --shard 2/2",
                "--runs:",
            ),
            ("regression --threads 100000", "--threads:"),
            ("pendulum --threads 257", "--threads:"),
            ("pendulum --task-counts 0", "--task-counts:"),
            ("pendulum --iterations 0", "--iterations:"),
            ("pendulum --figure transfer --new-tasks 0", "--new-tasks:"),
            (
                "pendulum --figure transfer --new-samples 0,25",
                "--new-samples:",
            ),
            ("pendulum --new-tasks 5", "--new-tasks:"),
            ("pendulum --runs 2 --shard 3/3", "--shard:"),
            ("pendulum --split-merge 1001", "--split-merge:"),
            ("regression --gibbs-sweeps 0", "--gibbs-sweeps:"),
            ("pendulum --empirical-from ml", "--empirical-from:"),
            (
                "pendulum --task-classes /nonexistent/c.json",
                "--task-classes:",
            ),
        ] {
            let err = validation_error(line);
            assert_eq!(err.exit_code(), 2, "{line}");
            assert!(err.to_string().starts_with(flag), "{line}: {err}");
        }
    }

    #[test]
    fn a_field_with_a_detail_keeps_the_detail() {
        let err = Error::invalid("classes /tmp/c.json", "classes[3].mean: bad");
        let err = flag_names(err, REGRESSION_FLAGS);
        assert_eq!(
            err.to_string(),
            "--classes /tmp/c.json: classes[3].mean: bad"
        );
        let inner = flag_names(Error::invalid("classes[3].mean", "bad"), REGRESSION_FLAGS);
        assert_eq!(inner.to_string(), "classes[3].mean: bad");
    }

    #[test]
    fn both_runners_default_to_the_papers_year_as_seed() {
        let seeds: Vec<u64> = ["regression", "pendulum"]
            .iter()
            .map(|line| match parse(line) {
                Reproduce::Regression(args) => args.config().seed,
                Reproduce::Pendulum(args) => args.config().seed,
                Reproduce::Merge(_) => panic!("not a runner"),
            })
            .collect();
        assert_eq!(seeds, [2010, 2010]);
    }

    #[test]
    fn flags_map_to_the_library_config() {
        let Reproduce::Regression(args) = parse("regression --experiment e2 --quick --runs 3")
        else {
            panic!("not regression")
        };
        let config = args.config();
        assert_eq!(config.experiments, [Experiment::E2]);
        assert_eq!((config.quick, config.runs), (true, Some(3)));
        let Reproduce::Regression(args) = parse("regression --shard 1/2") else {
            panic!("not regression")
        };
        assert_eq!(args.config().shard, Some(Shard { index: 1, count: 2 }));
        let Reproduce::Pendulum(args) = parse("pendulum --figure 5c --tasks 4") else {
            panic!("not pendulum")
        };
        let config = args.config();
        assert_eq!((config.figure, config.tasks), (Figure::Fig5c, Some(4)));
        let Reproduce::Pendulum(args) = parse("pendulum --shard 2/5") else {
            panic!("not pendulum")
        };
        assert_eq!(args.shard, Some(Shard { index: 2, count: 5 }));
        let Reproduce::Merge(args) = parse("merge a b --out c") else {
            panic!("not merge")
        };
        assert_eq!(args.dirs, [PathBuf::from("a"), PathBuf::from("b")]);
        assert!(TestCli::try_parse_from(["test", "pendulum", "--shard", "0/2"]).is_err());
    }
}
