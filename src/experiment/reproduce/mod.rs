//! `bmtl-tui reproduce`: the paper's two experiments, each a validated configuration → a
//! parallel run over independent jobs ([`crate::experiment::parallel`]) → a [`Report`].
//!
//! - [`regression`] — the regression benchmark of the paper's §6.1 (docs/model.md §7).
//! - [`pendulum`] — multi-task policy iteration on pendulum tasks, §6.2 (docs/model.md §8).
//!
//! Both reports print the same way (Markdown) and write the same files: `results.json`
//! (configuration, seed and every run), CSV tables, `results.md` and the paper's figures
//! as SVG and PNG, each atomically.
//! The progress bar of both runners is [`ProgressBar`].
//!
//! Runs are independent and seeded by their index, so a [`Shard`] (`--shard I/N`) computes
//! exactly its block of runs and [`pendulum::merge`] reassembles the blocks into the report
//! of a single run (docs/model.md §9).

pub mod pendulum;
pub mod regression;

use std::io::IsTerminal;
use std::ops::Range;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::benchmark::MeanSe;
use crate::error::{Error, Result};
use crate::experiment::files;
use crate::figures::Figure;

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
    /// (created if missing), each through [`write_atomic`].
    fn write(&self, dir: &Path) -> Result<()> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir.display(), &e))?;
        let json = serde_json::to_string_pretty(self)
            .map_err(|e| Error::Internal(format!("cannot serialise the report: {e}")))?;
        write_atomic(&dir.join("results.json"), &json)?;
        for (name, text) in self.csv_files() {
            write_atomic(&dir.join(name), &text)?;
        }
        write_atomic(&dir.join("results.md"), &self.markdown())?;
        for (stem, figure) in self.figures() {
            files::write_figure(dir, stem, &figure)?;
        }
        Ok(())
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

    /// The runs of this shard out of `total`.
    pub fn runs(self, total: usize) -> Range<usize> {
        (self.index - 1) * total / self.count..self.index * total / self.count
    }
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
