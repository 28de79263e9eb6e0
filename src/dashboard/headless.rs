//! `bmtl-tui --headless`: the dashboard's job without a terminal. Progress lines go to a
//! writer (stderr in `main`), the final snapshot is exported, the caller prints a summary.

use std::io::Write;
use std::path::{Path, PathBuf};

use crate::dashboard::config::{JobConfig, tau_text};
use crate::dashboard::protocol::Pace;
use crate::dashboard::runs::percent;
use crate::dashboard::snapshot::{self, RunState, Snapshot, computing_time};
use crate::dashboard::worker::{Job, WorkerHandle};

/// The end of a headless run.
#[derive(Debug)]
pub struct HeadlessOutcome {
    /// The last snapshot (`DONE` or `ERROR`).
    pub snapshot: Snapshot,
    /// Where it was exported, or why that failed.
    pub export: Result<PathBuf, snapshot::SnapshotError>,
}

/// Runs `job` to its end on a worker thread, writing a progress line to `progress` each
/// time a snapshot shows a new (policy iteration, outer MCMTL iteration) pair — snapshots
/// go out at most every 50 ms, so quicker iterations share a line — then exports the final
/// snapshot into `out_dir`.
pub fn run_headless(
    job: Box<dyn Job>,
    config: JobConfig,
    seed: u64,
    out_dir: &Path,
    progress: &mut impl Write,
) -> std::io::Result<HeadlessOutcome> {
    // Headless runs never wait for a pace.
    let worker = WorkerHandle::spawn(job, config, seed, Pace::Full, out_dir.to_path_buf())?;
    let mut last_line = (usize::MAX, usize::MAX);
    loop {
        let Ok(snapshot) = worker.snapshots().recv() else {
            return Err(std::io::Error::other("the worker stopped without a result"));
        };
        let p = &snapshot.progress;
        if (p.policy_iteration, p.mcmtl_iteration) != last_line {
            last_line = (p.policy_iteration, p.mcmtl_iteration);
            writeln!(progress, "{}", progress_line(&snapshot))?;
        }
        if matches!(snapshot.state, RunState::Done | RunState::Error) {
            let export = snapshot::export(&snapshot, out_dir);
            return Ok(HeadlessOutcome {
                snapshot: *snapshot,
                export,
            });
        }
    }
}

/// `[   12.3 s] policy iteration 3/10 · MCMTL 4/10 · sweep 812 · K 2 · ARI 1.00`.
pub fn progress_line(s: &Snapshot) -> String {
    let ari = s.ari.map_or("–".to_string(), |a| format!("{a:.2}"));
    format!(
        "[{:>9}] policy iteration {}/{} · MCMTL {}/{} · sweep {} · K {} · ARI {ari}",
        computing_time(s.elapsed_seconds),
        s.progress.policy_iteration,
        s.config.policy_iterations,
        s.progress.mcmtl_iteration,
        s.config.n_outer,
        s.progress.gibbs_sweep,
        s.class_count()
    )
}

/// The stdout summary of a finished run: settings, final balanced steps, K and ARI.
pub fn summary(s: &Snapshot) -> String {
    // The model is named unless it is the paper's, as in the snapshot's JSON.
    let model = if s.config.model.is_paper() {
        String::new()
    } else {
        format!(" · model {}", s.config.model.label())
    };
    let mut text = format!(
        "{}{model} · seed {} · M {} · N {} · τ {}: {} · computing time {}",
        s.config.scenario.name(),
        s.seed,
        s.tasks.len(),
        s.config.samples_per_task,
        tau_text(s.config.tau),
        s.state.label(),
        computing_time(s.elapsed_seconds)
    );
    if let Some(b) = s.balanced_steps.last() {
        let scores: Vec<String> = b
            .named()
            .iter()
            .map(|(name, v)| format!("{name} {v:.1}"))
            .collect();
        text.push_str(&format!(
            "\nfinal balanced steps (policy iteration {}): {}",
            b.iteration,
            scores.join(" · ")
        ));
    }
    if let Some(f) = &s.config.source {
        text.push_str(&format!(
            "\nfile {} · φ {} · A {} · k {} · d {} · γ {}",
            f.file, f.features, f.actions, f.state_dim, f.dim, f.gamma
        ));
    }
    if let Some(p) = s.policy_change.last() {
        text.push_str(&format!(
            "\ngreedy actions changed in policy iteration {}: {}",
            p.iteration,
            p.percents()
        ));
    }
    if let Some(i) = s.mse_improvement.last() {
        text.push_str(&format!(
            "\nMSE improvement over STL: SCMTL {} · MCMTL {}",
            percent(i.scmtl),
            percent(i.mcmtl)
        ));
    }
    let ari = if s.config.has_true_classes() {
        s.ari.map_or("–".to_string(), |a| format!("{a:.2}"))
    } else {
        "– (no class column)".to_string()
    };
    text.push_str(&format!(
        "\nMCMTL classes: K {} · ARI {ari}",
        s.class_count()
    ));
    if let Some(error) = &s.error {
        text.push_str(&format!("\nerror: {error}"));
    }
    text
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::config::RunConfig;
    use crate::dashboard::jobs::fake::fast;

    #[test]
    fn headless_run_reports_progress_and_exports_the_final_snapshot() {
        let temp = crate::testing::temp_dir();
        let dir = temp.path();
        let (config, _) = RunConfig::default().validate().unwrap();
        let mut lines = Vec::new();
        let outcome = run_headless(Box::new(fast(3, 4)), config, 9, dir, &mut lines).unwrap();
        assert_eq!(outcome.snapshot.state, RunState::Done);
        let path = outcome.export.unwrap();
        assert_eq!(
            path,
            dir.join("bmtl-snapshot-run1-seed9-N300-extended-k3.json")
        );
        assert_eq!(snapshot::load(&path).unwrap(), outcome.snapshot);
        let text = String::from_utf8(lines).unwrap();
        assert!(text.contains("policy iteration 3/10"), "{text}");
        let summary = summary(&outcome.snapshot);
        assert!(
            summary.contains("seed 9")
                && summary.contains("MCMTL 302.0 · lspi 299.0")
                && summary.contains("SCMTL +0.0 %"),
            "{summary}"
        );
    }
}
