//! `bmtl-tui reproduce`: the paper's two experiments, each a validated configuration → a
//! parallel run over independent jobs ([`crate::experiment::parallel`]) → a [`Report`].
//!
//! - [`regression`] — the regression benchmark of the paper's §6.1 (docs/model.md §7).
//! - [`pendulum`] — multi-task policy iteration on pendulum tasks, §6.2 (docs/model.md §8).
//!
//! Both reports print the same way (Markdown) and write the same files: `results.json`
//! (configuration, seed and every run), CSV tables, `results.md` and the paper's figures
//! as SVG and PNG, as one set ([`output`]).
//! The progress bar of both runners is [`ProgressBar`].
//!
//! Runs are independent and seeded by their index, so a [`Shard`] (`--shard I/N`) computes
//! exactly its block of runs, and [`merge`] ([`pendulum::merge`], [`regression::merge`])
//! reassembles the blocks, read back from their `results.json` as [`AnyReport`]s, into the
//! report of a single run (docs/model.md §9.5).

pub mod output;
pub mod pendulum;
pub mod regression;

use std::io::IsTerminal;
use std::ops::Range;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::benchmark::MeanSe;
use crate::error::{Error, Result};
use crate::experiment::files;
use crate::figures::{self, Figure};
use pendulum::PendulumReport;
use regression::RegressionReport;

/// What a reproduction produced: a serialisable record with a Markdown summary and CSV
/// tables.
pub trait Report: Serialize {
    /// The Markdown summary (printed on stdout and written as `results.md`).
    fn markdown(&self) -> String;

    /// The CSV tables: `(file name, contents)`.
    fn csv_files(&self) -> Vec<(&'static str, String)>;

    /// The paper's figures: `(file stem, figure)`, written as `<stem>.svg` and `<stem>.png`.
    fn figures(&self) -> Vec<(&'static str, Figure)>;

    /// Writes `results.json`, the CSV tables, `results.md` and the figures into `dir`
    /// (created if missing) as one set ([`output`]: the previous set, the new set or a
    /// directory marked incomplete, whenever the writer stops).
    fn write(&self, dir: &Path) -> Result<()> {
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| Error::Internal(format!("cannot serialise the report: {e}")))?;
        let mut set = vec![("results.json".to_string(), json.into_bytes())];
        for (name, text) in self.csv_files() {
            set.push((name.to_string(), text.into_bytes()));
        }
        set.push(("results.md".to_string(), self.markdown().into_bytes()));
        for (stem, figure) in self.figures() {
            set.push((format!("{stem}.svg"), figures::svg(&figure)?.into_bytes()));
            set.push((format!("{stem}.png"), figures::png(&figure)?));
        }
        output::write_set(dir, &set)
    }
}

/// Shard `index` of `count` (1-based): the contiguous block of runs
/// `⌊(index−1)·R/count⌋ .. ⌊index·R/count⌋` of R runs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// Which shard, `1..=count`.
    pub index: usize,
    /// How many shards the runs are split into, `1..=R`.
    pub count: usize,
}

impl Shard {
    /// Parses `I/N`; errors name the field `shard`.
    pub fn parse(text: &str) -> Result<Shard> {
        let bad = || Error::invalid("shard", format!("{text:?} must be I/N with 1 ≤ I ≤ N"));
        let (index, count) = text.split_once('/').ok_or_else(bad)?;
        let shard = Shard {
            index: index.trim().parse().map_err(|_| bad())?,
            count: count.trim().parse().map_err(|_| bad())?,
        };
        if shard.index == 0 || shard.index > shard.count {
            return Err(bad());
        }
        Ok(shard)
    }

    /// Checks that every shard of `count` gets at least one of `runs` runs.
    pub fn validate(self, runs: usize) -> Result<Shard> {
        if self.index == 0 || self.index > self.count || self.count > runs {
            return Err(Error::invalid(
                "shard",
                format!(
                    "{}/{} must satisfy 1 ≤ I ≤ N ≤ runs = {runs}",
                    self.index, self.count
                ),
            ));
        }
        Ok(self)
    }

    /// The runs of this shard out of `total`, computed in `u128` so that no product
    /// overflows.
    pub fn runs(self, total: usize) -> Range<usize> {
        let bound = |i: usize| {
            let at = i as u128 * total as u128 / self.count.max(1) as u128;
            // at ≤ total, since i ≤ count.
            usize::try_from(at).unwrap_or(total)
        };
        bound(self.index - 1)..bound(self.index)
    }
}

/// The settings of a runner whose runs can be split into [`Shard`]s.
pub(crate) trait ShardedSettings: Serialize + Clone {
    /// The shard of the runs, `None` for every run.
    fn shard(&self) -> Option<Shard>;

    /// The worker threads (which do not affect the results).
    fn threads(&self) -> usize;

    /// A copy for every run (no shard) on `threads` threads.
    fn whole(&self, threads: usize) -> Self;
}

/// Checks that `parts` are the shards `1..=N` of one configuration (`settings` of each part;
/// the thread count may differ), each once, and sorts them by index. Returns the settings of
/// the whole run, with the first shard's thread count. Errors name the field `shard`.
pub(crate) fn sort_shards<T, S: ShardedSettings>(
    parts: &mut [T],
    settings: impl Fn(&T) -> &S,
) -> Result<S> {
    let shard_of = |p: &T| settings(p).shard();
    let config_of = |p: &T| serde_json::to_value(settings(p).whole(0));
    let not_a_shard = || Error::invalid("shard", "a report of every run is not a shard");
    let first = parts
        .first()
        .ok_or_else(|| Error::invalid("shard", "nothing to merge"))?;
    let count = shard_of(first).ok_or_else(not_a_shard)?.count;
    let config = |p: &T| config_of(p).map_err(|e| Error::Internal(e.to_string()));
    let reference = config(first)?;
    for p in parts.iter() {
        if config(p)? != reference {
            return Err(Error::invalid(
                "shard",
                "the shards were run with different configurations",
            ));
        }
    }
    parts.sort_by_key(|p| shard_of(p).map_or(0, |s| s.index));
    let indices = parts
        .iter()
        .map(|p| {
            shard_of(p)
                .map(|s| (s.index, s.count))
                .ok_or_else(not_a_shard)
        })
        .collect::<Result<Vec<_>>>()?;
    if indices != (1..=count).map(|i| (i, count)).collect::<Vec<_>>() {
        let found: Vec<String> = indices.iter().map(|(i, n)| format!("{i}/{n}")).collect();
        return Err(Error::invalid(
            "shard",
            format!(
                "need each of shards 1/{count} … {count}/{count} once, got {}",
                found.join(", ")
            ),
        ));
    }
    let first = settings(&parts[0]);
    Ok(first.whole(first.threads()))
}

/// The report of either runner, as read back from its `results.json` (by `reproduce
/// merge`); it serialises and writes exactly as the report it holds.
#[derive(Debug, Clone, Serialize)]
#[serde(untagged)]
pub enum AnyReport {
    /// From `reproduce pendulum`.
    Pendulum(Box<PendulumReport>),
    /// From `reproduce regression`.
    Regression(Box<RegressionReport>),
}

impl AnyReport {
    /// Parses the text of a `results.json` (a regression report holds `rows`, a pendulum
    /// report `runs`; no other top-level field) and checks it against its own configuration
    /// ([`PendulumReport::check`], [`RegressionReport::check`]). Errors name `origin` (the
    /// file) and the field, or the line and column.
    pub fn from_json(text: &str, origin: &str) -> Result<AnyReport> {
        let value: serde_json::Value = serde_json::from_str(text)
            .map_err(|e| Error::invalid(origin, format!("not valid JSON: {e}")))?;
        let bad = |kind: &str, e: serde_json::Error| {
            Error::invalid(origin, format!("not the results.json of a {kind} run: {e}"))
        };
        let report = if value.get("rows").is_some() {
            serde_json::from_str(text)
                .map(|r| AnyReport::Regression(Box::new(r)))
                .map_err(|e| bad("regression", e))?
        } else if value.get("runs").is_some() {
            serde_json::from_str(text)
                .map(|r| AnyReport::Pendulum(Box::new(r)))
                .map_err(|e| bad("pendulum", e))?
        } else {
            return Err(Error::invalid(
                origin,
                "not the results.json of a reproduce run: it has neither \"rows\" (regression) nor \"runs\" (pendulum)",
            ));
        };
        let checked = match &report {
            AnyReport::Pendulum(r) => r.check(),
            AnyReport::Regression(r) => r.check(),
        };
        checked.map_err(|e| match e {
            Error::Invalid(s) => Error::invalid(origin, format!("{}: {}", s.field, s.problem)),
            other => other,
        })?;
        Ok(report)
    }

    /// Reads `path` (at most [`files::max_input_bytes`]) with [`AnyReport::from_json`],
    /// refusing a directory whose set is incomplete ([`output::check_complete`]); errors name
    /// the path.
    pub fn read(path: &Path) -> Result<AnyReport> {
        let origin = path.display().to_string();
        if let Some(dir) = path.parent() {
            output::check_complete(dir)?;
        }
        let file = std::fs::File::open(path)
            .map_err(|e| Error::invalid(origin.clone(), format!("cannot read: {e}")))?;
        let text = files::read_json_text(file, &origin, files::max_input_bytes()?)?;
        AnyReport::from_json(&text, &origin)
    }

    /// `pendulum` or `regression`.
    pub fn kind(&self) -> &'static str {
        match self {
            AnyReport::Pendulum(_) => "pendulum",
            AnyReport::Regression(_) => "regression",
        }
    }
}

impl Report for AnyReport {
    fn markdown(&self) -> String {
        match self {
            AnyReport::Pendulum(r) => r.markdown(),
            AnyReport::Regression(r) => r.markdown(),
        }
    }

    fn csv_files(&self) -> Vec<(&'static str, String)> {
        match self {
            AnyReport::Pendulum(r) => r.csv_files(),
            AnyReport::Regression(r) => r.csv_files(),
        }
    }

    fn figures(&self) -> Vec<(&'static str, Figure)> {
        match self {
            AnyReport::Pendulum(r) => r.figures(),
            AnyReport::Regression(r) => r.figures(),
        }
    }
}

/// Merges the shards of one reproduction, all of one kind, with [`pendulum::merge`] or
/// [`regression::merge`]; a mix of kinds is an error naming `shard`.
pub fn merge(parts: Vec<AnyReport>) -> Result<AnyReport> {
    match parts.first() {
        None => Err(Error::invalid("shard", "nothing to merge")),
        Some(AnyReport::Pendulum(_)) => {
            let parts = all_of(parts, "pendulum", |p| match p {
                AnyReport::Pendulum(r) => Some(*r),
                AnyReport::Regression(_) => None,
            })?;
            pendulum::merge(parts).map(|r| AnyReport::Pendulum(Box::new(r)))
        }
        Some(AnyReport::Regression(_)) => {
            let parts = all_of(parts, "regression", |p| match p {
                AnyReport::Regression(r) => Some(*r),
                AnyReport::Pendulum(_) => None,
            })?;
            regression::merge(parts).map(|r| AnyReport::Regression(Box::new(r)))
        }
    }
}

/// The reports `pick` accepts, or an error naming `shard` if it rejects one.
fn all_of<T>(
    parts: Vec<AnyReport>,
    kind: &str,
    pick: fn(AnyReport) -> Option<T>,
) -> Result<Vec<T>> {
    parts
        .into_iter()
        .map(pick)
        .collect::<Option<Vec<_>>>()
        .ok_or_else(|| {
            Error::invalid(
                "shard",
                format!("cannot merge the shards of a {kind} run with those of another kind"),
            )
        })
}

/// [`files::write_atomic`] with a failure as [`Error::Io`] naming `path`.
pub fn write_atomic(path: &Path, contents: &str) -> Result<()> {
    files::write_atomic(path, contents.as_bytes()).map_err(|e| Error::io(path.display(), &e))
}

/// The progress bar of both runners: one line on stderr, drawn only when stderr is a
/// terminal.
pub struct ProgressBar(indicatif::ProgressBar);

impl ProgressBar {
    /// A bar labelled `name`, counting `unit`s (`jobs`, `runs`).
    pub fn stderr(name: &str, unit: &str) -> Self {
        if !std::io::stderr().is_terminal() {
            return ProgressBar(indicatif::ProgressBar::hidden());
        }
        let template = format!(
            "{name}: [{{bar:30}}] {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, ~{{eta}} left"
        );
        let style = indicatif::ProgressStyle::with_template(&template)
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar())
            .progress_chars("#>.");
        let bar = indicatif::ProgressBar::new(0);
        bar.set_style(style);
        ProgressBar(bar)
    }

    /// `done` of `total` finished; the bar stays on screen once `done == total`.
    pub fn update(&self, done: usize, total: usize) {
        self.0.set_length(total as u64);
        self.0.set_position(done as u64);
        if done == total {
            self.0.finish();
        }
    }
}

/// Sorts and de-duplicates a grid; field `field` must hold at least one value, each ≥ 1.
pub(crate) fn grid(values: Option<&[usize]>, default: &[usize], field: &str) -> Result<Vec<usize>> {
    let mut grid = values.unwrap_or(default).to_vec();
    grid.sort_unstable();
    grid.dedup();
    if grid.is_empty() {
        return Err(Error::invalid(field, "needs at least one value"));
    }
    if grid[0] == 0 {
        return Err(Error::invalid(field, "values must be ≥ 1"));
    }
    Ok(grid)
}

/// The most runs a reproduction takes (`--runs`): far beyond the paper's 100, and small
/// enough that what is allocated before the first run (a few words per job) stays below
/// what the finished runs' results take, and within memory.
pub const MAX_RUNS: usize = 1_000_000;

/// The most wall time a report may record, in seconds (about 32 years): beyond it a
/// `results.json` was edited, and sums of such times would overflow.
pub const MAX_WALL_SECONDS: f64 = 1e9;

/// `value` runs, which field `field` requires to be in `1..=MAX_RUNS`.
pub(crate) fn runs_in_range(value: usize, field: &str) -> Result<usize> {
    if (1..=MAX_RUNS).contains(&value) {
        Ok(value)
    } else {
        Err(Error::invalid(
            field,
            format!("{value} must be in 1..={MAX_RUNS}"),
        ))
    }
}

/// Checks that `values` are a validated grid ([`grid`]: ascending, no repeats, each ≥ 1,
/// at least one), as a `results.json` records it; errors name `field`.
pub(crate) fn check_grid(values: &[usize], field: &str) -> Result<()> {
    if grid(Some(values), &[], field)? != values {
        return Err(Error::invalid(field, "must be ascending without repeats"));
    }
    Ok(())
}

/// Checks a recorded wall time: finite, in `0..=MAX_WALL_SECONDS`; errors name `field`.
pub(crate) fn check_wall_seconds(seconds: f64, field: &str) -> Result<()> {
    if (0.0..=MAX_WALL_SECONDS).contains(&seconds) {
        Ok(())
    } else {
        Err(Error::invalid(
            field,
            format!("{seconds} must be in [0, {MAX_WALL_SECONDS:e}] seconds"),
        ))
    }
}

/// `error` with its field prefixed by `prefix.` (a check of a nested record).
pub(crate) fn prefixed(error: Error, prefix: &str) -> Error {
    match error {
        Error::Invalid(s) => Error::invalid(format!("{prefix}.{}", s.field), s.problem),
        other => other,
    }
}

/// `value`, which field `field` requires to be ≥ 1.
pub(crate) fn at_least_one(value: usize, field: &str) -> Result<usize> {
    if value == 0 {
        Err(Error::invalid(field, "must be ≥ 1"))
    } else {
        Ok(value)
    }
}

/// `mean ± se` with `decimals` digits after scaling by `scale`; just the mean when the
/// standard error is undefined (a single run).
pub(crate) fn format_mean_se(s: &MeanSe, decimals: usize, scale: f64) -> String {
    if s.se.is_finite() {
        format!(
            "{:.decimals$} ± {:.decimals$}",
            s.mean * scale,
            s.se * scale
        )
    } else {
        format!("{:.decimals$}", s.mean * scale)
    }
}

/// A CSV cell: the number, or empty when it is undefined (NaN, the s.e. of a single run).
pub(crate) fn csv_number(x: f64) -> String {
    if x.is_finite() {
        x.to_string()
    } else {
        String::new()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::temp_dir;

    #[test]
    fn a_failed_write_leaves_no_partial_file() {
        let dir = temp_dir();
        let target = dir.path().join("results.csv");
        // A directory in the way makes the final rename fail after the data was written.
        std::fs::create_dir(&target).unwrap();
        let err = write_atomic(&target, "a,b\n1,2\n").unwrap_err();
        assert!(matches!(&err, Error::Io { path, .. } if path.ends_with("results.csv")));
        assert_eq!(err.exit_code(), 1);
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        assert_eq!(names, ["results.csv"]);
        assert!(target.is_dir());
    }

    #[test]
    fn a_write_replaces_the_whole_file() {
        let dir = temp_dir();
        let target = dir.path().join("results.md");
        std::fs::write(&target, "an older, longer report\n").unwrap();
        write_atomic(&target, "new\n").unwrap();
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "new\n");
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn a_single_run_has_no_spread() {
        let one = MeanSe::of(&[0.25]);
        assert_eq!(format_mean_se(&one, 1, 100.0), "25.0");
        assert_eq!(csv_number(one.se), "");
        let two = MeanSe::of(&[1.0, 3.0]);
        assert_eq!(format_mean_se(&two, 2, 1.0), "2.00 ± 1.00");
        assert_eq!(csv_number(two.mean), "2");
    }

    #[test]
    fn shards_split_the_runs_into_contiguous_blocks() {
        let blocks: Vec<Range<usize>> = (1..=3)
            .map(|i| Shard { index: i, count: 3 }.runs(10))
            .collect();
        assert_eq!(blocks, [0..3, 3..6, 6..10]);
        assert_eq!(Shard::parse("2/3").unwrap(), Shard { index: 2, count: 3 });
        for bad in ["0/3", "4/3", "3", "a/b", "1/0"] {
            let err = Shard::parse(bad).unwrap_err().to_string();
            assert!(err.starts_with("shard:"), "{bad}: {err}");
        }
        assert!(Shard { index: 1, count: 5 }.validate(4).is_err());
        assert!(Shard { index: 4, count: 4 }.validate(4).is_ok());
    }

    /// Shard `index` of 2 of each kind, without any run computed.
    fn empty_shards(index: usize) -> (AnyReport, AnyReport) {
        let shard = Some(Shard { index, count: 2 });
        let mut regression = regression::RegressionConfig {
            runs: Some(2),
            ..regression::RegressionConfig::default()
        }
        .validate()
        .unwrap();
        regression.shard = shard;
        let mut pendulum = pendulum::PendulumConfig {
            runs: Some(2),
            ..pendulum::PendulumConfig::default()
        }
        .validate()
        .unwrap();
        pendulum.shard = shard;
        (
            AnyReport::Regression(Box::new(RegressionReport::new(&regression, &[], 1.0))),
            AnyReport::Pendulum(Box::new(PendulumReport {
                config: pendulum,
                wall_seconds: 1.0,
                runs: Vec::new(),
            })),
        )
    }

    #[test]
    fn shards_of_two_kinds_are_not_merged() {
        let (regression, pendulum) = empty_shards(1);
        let (regression_2, pendulum_2) = empty_shards(2);
        let err = merge(vec![regression.clone(), pendulum_2]).unwrap_err();
        assert_eq!(
            err.to_string(),
            "shard: cannot merge the shards of a regression run with those of another kind"
        );
        let err = merge(vec![pendulum, regression_2.clone()]).unwrap_err();
        assert!(err.to_string().contains("of a pendulum run"), "{err}");
        let merged = merge(vec![regression_2, regression]).unwrap();
        assert_eq!(merged.kind(), "regression");
        assert!(matches!(&merged, AnyReport::Regression(r) if r.config.shard.is_none()));
    }

    #[test]
    fn a_results_file_is_read_back_as_its_kind_or_rejected_naming_it() {
        let dir = temp_dir();
        // A shard file without its runs' values contradicts its own configuration: read
        // back, it is refused naming the file (complete files are read back by the merge
        // tests of both runners).
        for report in <[AnyReport; 2]>::from(empty_shards(1)) {
            report.write(dir.path()).unwrap();
            let path = dir.path().join("results.json");
            let err = AnyReport::read(&path).unwrap_err().to_string();
            assert!(err.contains(&path.display().to_string()), "{err}");
        }
        let err = |text: &str| AnyReport::from_json(text, "a/results.json").unwrap_err();
        let broken = err("{\n  \"rows\": [\n");
        assert!(
            broken
                .to_string()
                .starts_with("a/results.json: not valid JSON")
        );
        assert!(broken.to_string().contains("line 3"), "{broken}");
        assert_eq!(broken.exit_code(), 2);
        let wrong = err("{\"config\": {},\n \"rows\": []}");
        assert!(
            wrong.to_string().starts_with(
                "a/results.json: not the results.json of a regression run: missing field"
            ),
            "{wrong}"
        );
        assert!(err("{}").to_string().contains("neither \"rows\""));
        let missing = AnyReport::read(&dir.path().join("none.json")).unwrap_err();
        assert!(
            missing.to_string().contains("none.json: cannot read"),
            "{missing}"
        );
    }

    #[test]
    fn shard_bounds_do_not_overflow_at_the_largest_run_count() {
        let half = usize::MAX / 2;
        assert_eq!(
            Shard { index: 2, count: 2 }.runs(usize::MAX),
            half..usize::MAX
        );
        assert_eq!(Shard { index: 1, count: 2 }.runs(usize::MAX), 0..half);
        assert_eq!(Shard { index: 3, count: 3 }.runs(10), 6..10);
        assert!(runs_in_range(MAX_RUNS, "runs").is_ok());
        let err = runs_in_range(MAX_RUNS + 1, "runs").unwrap_err().to_string();
        assert_eq!(err, "runs: 1000001 must be in 1..=1000000");
    }

    #[test]
    fn grids_are_sorted_deduplicated_and_positive() {
        assert_eq!(grid(Some(&[30, 20, 20]), &[1], "grid_n").unwrap(), [20, 30]);
        assert_eq!(grid(None, &[5, 4], "grid_n").unwrap(), [4, 5]);
        for bad in [&[][..], &[0, 20][..]] {
            let err = grid(Some(bad), &[1], "grid_m").unwrap_err().to_string();
            assert!(err.starts_with("grid_m:"), "{err}");
        }
    }
}
