//! Snapshot files: the atomic export, the bounded load (schema versions
//! [`OLDEST_SCHEMA_VERSION`]..=[`SCHEMA_VERSION`]) and the check of what a file could hold
//! but no run writes.

use std::fmt;
use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::dashboard::snapshot::schema::{
    MethodScores, OLDEST_SCHEMA_VERSION, SCHEMA_VERSION, Snapshot,
};
use crate::error::{Error, InvalidSetting};
use crate::experiment::files;

/// Failure to export or load a snapshot; always names the file.
#[derive(Debug)]
pub enum SnapshotError {
    /// Reading, writing or renaming failed.
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: io::Error,
    },
    /// The file is not valid snapshot JSON.
    Malformed {
        /// The file.
        path: PathBuf,
        /// 1-based line of the error.
        line: usize,
        /// 1-based column of the error.
        column: usize,
        /// What serde found.
        message: String,
    },
    /// The file is valid JSON but holds what no run writes and the dashboard cannot draw
    /// (see [`Snapshot::check`]), or it is not a JSON document at all.
    Invalid {
        /// The file.
        path: PathBuf,
        /// The field, e.g. `gibbs_trace[3].log_joint`.
        field: String,
        /// What is wrong and what is allowed.
        problem: String,
    },
    /// The file has another [`SCHEMA_VERSION`].
    WrongVersion {
        /// The file.
        path: PathBuf,
        /// The version in the file.
        found: u32,
    },
}

impl fmt::Display for SnapshotError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SnapshotError::Io { path, source } => write!(f, "{}: {source}", path.display()),
            SnapshotError::Malformed {
                path,
                line,
                column,
                message,
            } => write!(
                f,
                "{}: line {line}, column {column}: not a bmtl snapshot: {message}",
                path.display()
            ),
            SnapshotError::Invalid {
                path,
                field,
                problem,
            } => write!(f, "{}: {field}: {problem}", path.display()),
            SnapshotError::WrongVersion { path, found } => write!(
                f,
                "{}: schema_version {found} is not supported (this build reads {OLDEST_SCHEMA_VERSION}..={SCHEMA_VERSION})",
                path.display()
            ),
        }
    }
}

impl std::error::Error for SnapshotError {}

/// Writes `snapshot` atomically as `dir/bmtl-snapshot-<key>.json` (the key of
/// `Snapshot::file_key`) and returns the path.
///
/// Through [`files::write_atomic`]: a reader never sees a partial file, and a failure
/// leaves no file behind.
pub fn export(snapshot: &Snapshot, dir: &Path) -> Result<PathBuf, SnapshotError> {
    let path = dir.join(snapshot.file_name());
    serde_json::to_vec_pretty(snapshot)
        .map_err(io::Error::other)
        .and_then(|json| files::write_atomic(&path, &json))
        .map_err(|source| SnapshotError::Io {
            path: path.clone(),
            source,
        })?;
    Ok(path)
}

/// Reads a snapshot written by [`export`] (at most [`files::MAX_INPUT_BYTES`]); see
/// [`load_bounded`].
pub fn load(path: &Path) -> Result<Snapshot, SnapshotError> {
    load_bounded(path, files::MAX_INPUT_BYTES)
}

/// Reads a snapshot of at most `limit` bytes, checking [`SCHEMA_VERSION`] first and then
/// [`Snapshot::check`]: what the dashboard cannot draw is refused, not drawn.
pub fn load_bounded(path: &Path, limit: u64) -> Result<Snapshot, SnapshotError> {
    let file = fs::File::open(path).map_err(|source| SnapshotError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let invalid = |e: Error| match e {
        Error::Invalid(InvalidSetting { field, problem }) => SnapshotError::Invalid {
            path: path.to_path_buf(),
            field,
            problem,
        },
        other => SnapshotError::Io {
            path: path.to_path_buf(),
            source: io::Error::other(other.to_string()),
        },
    };
    let text = files::read_json_text(file, "file", limit).map_err(invalid)?;
    let malformed = |e: serde_json::Error| SnapshotError::Malformed {
        path: path.to_path_buf(),
        line: e.line(),
        column: e.column(),
        message: e.to_string(),
    };
    #[derive(Deserialize)]
    struct VersionOnly {
        schema_version: u32,
    }
    let version: VersionOnly = serde_json::from_str(&text).map_err(malformed)?;
    if !(OLDEST_SCHEMA_VERSION..=SCHEMA_VERSION).contains(&version.schema_version) {
        return Err(SnapshotError::WrongVersion {
            path: path.to_path_buf(),
            found: version.schema_version,
        });
    }
    let mut snapshot: Snapshot = serde_json::from_str(&text).map_err(malformed)?;
    // Read as the current layout from now on (an export of it is written as such).
    snapshot.schema_version = SCHEMA_VERSION;
    snapshot.check().map_err(invalid)?;
    Ok(snapshot)
}

/// The largest magnitude of a number a snapshot may hold for the dashboard to draw it: far
/// beyond any log joint, step count or MSE a run produces, far below where a chart's range
/// overflows.
pub const DRAWABLE_MAX: f64 = 1e12;

/// `Ok` if `value` is finite and within ±[`DRAWABLE_MAX`].
pub(super) fn check_drawable(field: impl FnOnce() -> String, value: f64) -> Result<(), Error> {
    if value.is_finite() && value.abs() <= DRAWABLE_MAX {
        Ok(())
    } else {
        Err(Error::invalid(
            field(),
            format!("{value:e} is outside the drawable range ±{DRAWABLE_MAX:e}"),
        ))
    }
}

/// `Ok` if `value` is a probability in [0, 1].
pub(super) fn check_probability(field: impl FnOnce() -> String, value: f64) -> Result<(), Error> {
    if (0.0..=1.0).contains(&value) {
        Ok(())
    } else {
        Err(Error::invalid(
            field(),
            format!("{value} is not a probability in [0, 1]"),
        ))
    }
}

/// `Ok` if `index < len`.
fn check_index(
    field: impl FnOnce() -> String,
    index: usize,
    len: usize,
    of: &str,
) -> Result<(), Error> {
    if index < len {
        Ok(())
    } else {
        Err(Error::invalid(
            field(),
            format!("{index} is out of range: there are {len} {of}"),
        ))
    }
}

impl Snapshot {
    /// Checks what a file could hold but no run writes: every number drawn or shown finite
    /// and within ±[`DRAWABLE_MAX`], class and task indices in range, weight vectors of the
    /// prior's dimension (or empty, before the first fit).
    pub fn check(&self) -> Result<(), Error> {
        let m = self.tasks.len();
        let d = self.config.hyperprior.mu0.len();
        check_drawable(|| "config.tau".into(), self.config.tau)?;
        check_drawable(|| "elapsed_seconds".into(), self.elapsed_seconds)?;
        if let Some(ari) = self.ari {
            check_drawable(|| "ari".into(), ari)?;
        }
        let length = |field: String, len: usize| {
            if len == 0 || len == d {
                Ok(())
            } else {
                Err(Error::invalid(
                    field,
                    format!("has {len} entries; the prior's dimension is {d}"),
                ))
            }
        };
        for (i, task) in self.tasks.iter().enumerate() {
            if let Some(c) = task.class {
                check_index(|| format!("tasks[{i}].class"), c, m, "tasks")?;
            }
            length(format!("tasks[{i}].weights"), task.weights.len())?;
            for (j, &w) in task.weights.iter().enumerate() {
                check_drawable(|| format!("tasks[{i}].weights[{j}]"), w)?;
            }
        }
        for (i, class) in self.classes.iter().enumerate() {
            for (j, &t) in class.members.iter().enumerate() {
                check_index(|| format!("classes[{i}].members[{j}]"), t, m, "tasks")?;
            }
            length(format!("classes[{i}].mu"), class.mu.len())?;
            check_drawable(|| format!("classes[{i}].sigma2"), class.sigma2)?;
        }
        self.check_co_clustering()?;
        for (i, e) in self.gibbs_trace.iter().enumerate() {
            check_drawable(|| format!("gibbs_trace[{i}].sweep"), e.sweep as f64)?;
            check_drawable(|| format!("gibbs_trace[{i}].log_joint"), e.log_joint)?;
        }
        let scores = |field: &str, s: &MethodScores| -> Result<(), Error> {
            for (name, v) in s.named() {
                check_drawable(|| format!("{field}.{}", name.to_lowercase()), v)?;
            }
            Ok(())
        };
        for (i, s) in self.balanced_steps.iter().enumerate() {
            scores(&format!("balanced_steps[{i}]"), s)?;
        }
        for (i, h) in self.history.iter().enumerate() {
            scores(&format!("history[{i}].balanced_steps"), &h.balanced_steps)?;
            check_drawable(|| format!("history[{i}].tau"), h.tau)?;
        }
        for (i, e) in self.mse_improvement.iter().enumerate() {
            check_drawable(|| format!("mse_improvement[{i}].scmtl"), e.scmtl)?;
            check_drawable(|| format!("mse_improvement[{i}].mcmtl"), e.mcmtl)?;
        }
        for (i, c) in self.class_mse.iter().enumerate() {
            for (name, v) in [("stl", c.stl), ("scmtl", c.scmtl), ("mcmtl", c.mcmtl)] {
                check_drawable(|| format!("class_mse[{i}].{name}"), v)?;
            }
        }
        self.check_new_tasks()
    }

    /// The co-clustering map is drawn from both fields: an M × M matrix of probabilities
    /// and one class index per task (below M), or neither (before the first fit ends).
    fn check_co_clustering(&self) -> Result<(), Error> {
        let m = self.tasks.len();
        if self.co_clustering.is_empty() && self.partition.is_empty() {
            return Ok(());
        }
        let per_task = |field: String, len: usize| {
            if len == m {
                Ok(())
            } else {
                Err(Error::invalid(
                    field,
                    format!("has {len} entries; there are {m} tasks"),
                ))
            }
        };
        per_task("partition".into(), self.partition.len())?;
        per_task("co_clustering".into(), self.co_clustering.len())?;
        for (i, row) in self.co_clustering.iter().enumerate() {
            per_task(format!("co_clustering[{i}]"), row.len())?;
            for (j, &p) in row.iter().enumerate() {
                check_probability(|| format!("co_clustering[{i}][{j}]"), p)?;
            }
        }
        for (i, &c) in self.partition.iter().enumerate() {
            check_index(|| format!("partition[{i}]"), c, m, "tasks")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::snapshot::tests::sample;
    use crate::dashboard::snapshot::{Improvement, MethodScores};

    #[test]
    fn failed_export_names_the_path_and_leaves_nothing() {
        // Tests may run as root, which ignores permissions: make the parent a regular file.
        let base = crate::testing::temp_dir();
        let not_a_dir = base.path().join("file");
        fs::write(&not_a_dir, b"x").unwrap();
        let error = export(&sample(), &not_a_dir).unwrap_err();
        assert!(
            error
                .to_string()
                .contains("bmtl-snapshot-run1-seed0-N300-extended-k1.json"),
            "{error}"
        );
        let left: Vec<_> = fs::read_dir(base.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "only the blocking file remains");
    }

    /// `tests/data/snapshot-v1.json`: an export of schema 1 by the previous build (`e` after
    /// `space` and `+` on `--scenario regression --tasks 4 --samples 20 --seed 2`), its trace
    /// and log cut to a few entries with jq.
    #[test]
    fn a_schema_1_file_still_loads_and_is_written_back_as_schema_2() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/snapshot-v1.json");
        let old = load(&path).unwrap();
        assert_eq!(old.schema_version, SCHEMA_VERSION);
        assert_eq!(old.config.tau, 4.5);
        let commands: Vec<_> = old.commands().collect();
        assert_eq!(commands, [(None, "paused"), (None, "τ 3 → 4.5")]);
        let dir = crate::testing::temp_dir();
        let again = load(&export(&old, dir.path()).unwrap()).unwrap();
        assert_eq!(again, old);
    }

    #[test]
    fn load_reports_line_and_version() {
        let temp = crate::testing::temp_dir();
        let dir = temp.path();
        let bad = dir.join("bad.json");
        fs::write(&bad, "{\n  \"schema_version\": 1,\n  \"seed\": x\n}").unwrap();
        let message = load(&bad).unwrap_err().to_string();
        assert!(
            message.contains("line 3") && message.contains("bad.json"),
            "{message}"
        );
        let old = dir.join("old.json");
        fs::write(&old, "{\"schema_version\": 99}").unwrap();
        let message = load(&old).unwrap_err().to_string();
        assert!(message.contains("schema_version 99"), "{message}");
    }

    /// `sample()` changed by `edit`, written as JSON and loaded: the refusal's text.
    fn refusal(edit: impl FnOnce(&mut Snapshot)) -> String {
        let temp = crate::testing::temp_dir();
        let mut snapshot = sample();
        edit(&mut snapshot);
        let path = temp.path().join("s.json");
        fs::write(&path, serde_json::to_vec(&snapshot).unwrap()).unwrap();
        match load(&path) {
            Err(e @ SnapshotError::Invalid { .. }) => e.to_string(),
            other => panic!("expected a refusal, got {other:?}"),
        }
    }

    #[test]
    fn load_refuses_what_the_dashboard_cannot_draw() {
        let message = refusal(|s| s.gibbs_trace[0].log_joint = 1e307);
        assert!(
            message.contains("gibbs_trace[0].log_joint: 1e307 is outside"),
            "{message}"
        );
        let message = refusal(|s| {
            s.balanced_steps.push(MethodScores {
                iteration: 1,
                stl: 1.0,
                scmtl: -3e300,
                mcmtl: 1.0,
                lspi: None,
            })
        });
        assert!(message.contains("balanced_steps[0].scmtl"), "{message}");
        let message = refusal(|s| {
            s.mse_improvement.push(Improvement {
                iteration: 1,
                scmtl: 0.5,
                mcmtl: 2e13,
            })
        });
        assert!(message.contains("mse_improvement[0].mcmtl"), "{message}");
        let message = refusal(|s| s.elapsed_seconds = 1e300);
        assert!(message.contains("elapsed_seconds"), "{message}");
    }

    #[test]
    fn load_refuses_indices_and_lengths_out_of_range() {
        let message = refusal(|s| s.tasks[1].class = Some(2));
        assert!(
            message.contains("tasks[1].class: 2 is out of range: there are 2 tasks"),
            "{message}"
        );
        let message = refusal(|s| s.classes[0].members.push(5));
        assert!(message.contains("classes[0].members[2]: 5"), "{message}");
        let message = refusal(|s| s.tasks[1].weights.push(1.0));
        assert!(
            message.contains("tasks[1].weights: has 31 entries; the prior's dimension is 30"),
            "{message}"
        );
        let message = refusal(|s| s.classes[0].mu.truncate(3));
        assert!(
            message.contains("classes[0].mu: has 3 entries"),
            "{message}"
        );
    }

    #[test]
    fn load_refuses_a_co_clustering_map_that_does_not_fit_the_tasks() {
        // Drawn as p[partition order][partition order]: a short row or partition panicked.
        let fitted = |s: &mut Snapshot| {
            s.partition = vec![0, 1];
            s.co_clustering = vec![vec![1.0, 0.25], vec![0.25, 1.0]];
        };
        let mut good = sample();
        fitted(&mut good);
        good.check().unwrap();
        for (edit, expected) in [
            (
                (|s: &mut Snapshot| s.partition.push(0)) as fn(&mut Snapshot),
                "partition: has 3 entries; there are 2 tasks",
            ),
            (
                |s| s.co_clustering.truncate(1),
                "co_clustering: has 1 entries",
            ),
            (
                |s| s.co_clustering[1].truncate(1),
                "co_clustering[1]: has 1 entries",
            ),
            (
                |s| s.co_clustering[0][1] = 1.5,
                "co_clustering[0][1]: 1.5 is not a probability",
            ),
            (|s| s.partition[1] = 2, "partition[1]: 2 is out of range"),
            (|s| s.partition.clear(), "partition: has 0 entries"),
        ] {
            let message = refusal(|s| {
                fitted(s);
                edit(s);
            });
            assert!(message.contains(expected), "{message}");
        }
    }

    #[test]
    fn load_stops_at_a_file_that_is_not_json_text() {
        let temp = crate::testing::temp_dir();
        let path = temp.path().join("zeros.json");
        fs::write(&path, vec![0u8; 1000]).unwrap();
        let message = load(&path).unwrap_err().to_string();
        assert!(message.contains("byte 0 (0x00)"), "{message}");
        fs::write(&path, serde_json::to_vec(&sample()).unwrap()).unwrap();
        let message = load_bounded(&path, 100).unwrap_err().to_string();
        assert!(message.contains("input limit of 100 bytes"), "{message}");
    }
}
