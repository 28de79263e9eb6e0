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
mod learn;
mod model;
mod reproduce;

use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use bmtl::Error;
use clap::error::{ContextKind, ContextValue, ErrorKind};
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
    /// Open an exported snapshot (bmtl-snapshot-run<r>-seed<seed>-N<N>-<model>-k<k>.json)
    /// read-only in the dashboard.
    Replay {
        /// The snapshot file.
        file: PathBuf,
        /// Render the snapshot's charts as bmtl-figures-<same key>.svg and .png into DIR
        /// (created if missing) instead of opening the dashboard; needs no terminal.
        #[arg(long, value_name = "DIR")]
        figures: Option<PathBuf>,
    },
    /// Fit STL, SCMTL or MCMTL to tasks read from JSON; write the result as JSON on stdout.
    Fit(fit::FitArgs),
    /// Reproduce an experiment of the paper.
    #[command(subcommand)]
    Reproduce(reproduce::Reproduce),
    /// Multi-task policy iteration (STL, SCMTL, MCMTL) on tasks from a transitions CSV.
    Learn(learn::LearnArgs),
    /// Write a built-in source's transitions as a CSV for `learn`.
    #[command(subcommand)]
    Transitions(learn::Transitions),
}

/// A failure of the command, with its message and exit code, and what stdout still gets.
struct Failure {
    message: String,
    code: u8,
    stdout: String,
}

impl Failure {
    /// Bad input: exit code 2.
    fn bad_input(message: impl Into<String>) -> Self {
        Failure {
            message: message.into(),
            code: 2,
            stdout: String::new(),
        }
    }

    /// A runtime failure: exit code 1.
    fn runtime(message: impl Into<String>) -> Self {
        Failure {
            message: message.into(),
            code: 1,
            stdout: String::new(),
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
        Failure {
            message,
            code,
            stdout: String::new(),
        }
    }

    /// The same failure, with `text` printed on stdout before the error.
    fn with_stdout(self, text: String) -> Self {
        Failure {
            stdout: text,
            ..self
        }
    }
}

impl From<Error> for Failure {
    fn from(error: Error) -> Self {
        Failure::from_error(error, |_| None)
    }
}

/// Parses the command line, runs it and prints its output (stdout) or error (stderr).
///
/// A closed stdout (`| head`) ends the command quietly with exit code 0, as Unix filters do;
/// any other failure to write stdout is a runtime failure (exit 1). A failure to write the
/// error itself changes no exit code.
pub fn run() -> ExitCode {
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(error) => return flag_error(&error),
    };
    let result = match &cli.command {
        Some(Command::Fit(args)) => fit::run(args),
        Some(Command::Reproduce(command)) => reproduce::run(command),
        Some(Command::Learn(args)) => learn::run(args),
        Some(Command::Transitions(command)) => learn::transitions(command),
        Some(Command::Replay { file, figures }) => dashboard::replay(file, figures.as_deref()),
        None => dashboard::run(&cli.dashboard),
    };
    let (text, failure) = match result {
        Ok(text) => (text, None),
        Err(mut failure) => (std::mem::take(&mut failure.stdout), Some(failure)),
    };
    match (print_stdout(&text), failure) {
        (_, Some(failure)) => print_failure(&failure),
        (Ok(()), None) => ExitCode::SUCCESS,
        (Err(e), None) if e.kind() == std::io::ErrorKind::BrokenPipe => ExitCode::SUCCESS,
        (Err(e), None) => print_failure(&Failure::runtime(format!("stdout: {e}"))),
    }
}

/// Writes `text` (if any) and a final newline to stdout, flushed.
fn print_stdout(text: &str) -> std::io::Result<()> {
    if text.is_empty() {
        return Ok(());
    }
    let mut stdout = std::io::stdout().lock();
    writeln!(stdout, "{}", text.trim_end())?;
    stdout.flush()
}

/// Prints `error: <message>` on stderr (best effort) and returns the failure's exit code.
fn print_failure(failure: &Failure) -> ExitCode {
    // Nothing is left to report a failing stderr to; the exit code still tells.
    let _ = writeln!(std::io::stderr(), "error: {}", failure.message);
    ExitCode::from(failure.code)
}

/// A clap parse error as one line `error: <flag>: <problem>` (exit 2); `--help` and
/// `--version` print as clap formats them (exit 0).
fn flag_error(error: &clap::Error) -> ExitCode {
    if matches!(
        error.kind(),
        ErrorKind::DisplayHelp
            | ErrorKind::DisplayVersion
            | ErrorKind::DisplayHelpOnMissingArgumentOrSubcommand
    ) {
        let _ = error.print();
        return ExitCode::from(if error.use_stderr() { 2 } else { 0 });
    }
    print_failure(&Failure::bad_input(flag_error_line(error)))
}

/// `<flag>: <problem>` from a clap error: the flag from its context, the problem from the
/// first line of clap's message.
fn flag_error_line(error: &clap::Error) -> String {
    let rendered = error.render().to_string();
    let first = rendered.lines().next().unwrap_or_default();
    let problem = first.strip_prefix("error: ").unwrap_or(first);
    let arg = match error.get(ContextKind::InvalidArg) {
        Some(ContextValue::String(arg)) => arg,
        // Missing required arguments come as a list: name the first.
        Some(ContextValue::Strings(args)) if !args.is_empty() => &args[0],
        _ => return problem.to_string(),
    };
    let flag = arg.split_whitespace().next().unwrap_or(arg);
    if error.kind() == ErrorKind::MissingRequiredArgument {
        return format!("{flag}: is required");
    }
    let mut problem = problem
        .replace(&format!(" for '{arg}'"), "")
        .replace(&format!(" '{arg}'"), "");
    if let Some(ContextValue::Strings(allowed)) = error.get(ContextKind::ValidValue) {
        problem.push_str(&format!(" (allowed: {})", allowed.join(", ")));
    }
    format!("{flag}: {problem}")
}
