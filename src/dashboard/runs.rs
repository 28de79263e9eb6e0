//! The runs of one dashboard session side by side: a [`RunRow`] per run (its seed, N, τ,
//! model, latest scores, K and ARI, and whether its snapshot was exported), kept by a
//! [`RunLedger`] that every snapshot updates. Every restart, new N (`]` / `[`) and model
//! switch (`m`) starts a run and so adds a row. The dashboard's runs table and the
//! summary printed on leaving (and at the end of `--headless`) read it.

use crate::dashboard::config::{Scenario, tau_text};
use crate::dashboard::snapshot::{LogKind, MethodScores, PolicyChange, RunState, Snapshot};

/// One run of the session, as of the latest snapshot of it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Run number ([`Snapshot::run`]).
    pub run: u64,
    /// Its seed.
    pub seed: u64,
    /// The scenario.
    pub scenario: Scenario,
    /// Samples per task N.
    pub samples: usize,
    /// DP concentration τ (the latest applied).
    pub tau: f64,
    /// The model's label.
    pub model: String,
    /// Balanced steps of the latest policy iteration (pendulum).
    pub scores: Option<MethodScores>,
    /// MSE improvement over STL of SCMTL and MCMTL, latest (fractions).
    pub improvement: Option<(f64, f64)>,
    /// The latest policy change of each method (`transitions` scenario).
    pub policy_change: Option<PolicyChange>,
    /// Classes found K.
    pub classes: usize,
    /// Adjusted Rand index vs the true classes.
    pub ari: Option<f64>,
    /// Where it was.
    pub state: RunState,
    /// Whether a snapshot of it was exported (`e`, or the end of `--headless`).
    pub saved: bool,
    /// Whether a later run replaced it before it ended (a restart, `m`, `]` / `[`).
    pub stopped: bool,
}

impl RunRow {
    /// `run 2 (seed 1, N 350, extended)`.
    pub fn name(&self) -> String {
        format!(
            "run {} (seed {}, N {}, {})",
            self.run, self.seed, self.samples, self.model
        )
    }
}

/// The runs seen so far, oldest first.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct RunLedger {
    /// One row per run.
    pub rows: Vec<RunRow>,
    /// [`Snapshot::logged`] of the last snapshot observed.
    logged_seen: u64,
}

impl RunLedger {
    /// Updates the row of the snapshot's run (adding it when new) from `snapshot`; an
    /// export logged since the last snapshot marks the run saved.
    pub fn observe(&mut self, snapshot: &Snapshot) {
        let new_lines = snapshot.logged.saturating_sub(self.logged_seen);
        self.logged_seen = snapshot.logged;
        let exported = snapshot
            .log
            .iter()
            .rev()
            .take(usize::try_from(new_lines).unwrap_or(usize::MAX))
            .any(|e| {
                matches!(&e.kind, LogKind::Command { outcome, .. }
                    if outcome.starts_with("exported to "))
            });
        let row = RunRow {
            run: snapshot.run,
            seed: snapshot.seed,
            scenario: snapshot.config.scenario,
            samples: snapshot.config.samples_per_task,
            tau: snapshot.config.tau,
            model: snapshot.config.model.label(),
            scores: snapshot.balanced_steps.last().cloned(),
            improvement: snapshot.mse_improvement.last().map(|i| (i.scmtl, i.mcmtl)),
            policy_change: snapshot.policy_change.last().cloned(),
            classes: snapshot.class_count(),
            ari: snapshot.ari,
            state: snapshot.state,
            saved: exported,
            stopped: false,
        };
        match self.rows.iter_mut().find(|r| r.run == row.run) {
            Some(old) => {
                let saved = old.saved || row.saved;
                *old = RunRow { saved, ..row };
            }
            None => {
                for old in &mut self.rows {
                    old.stopped |= matches!(old.state, RunState::Running | RunState::Paused);
                }
                self.rows.push(row);
            }
        }
    }

    /// Marks run `run` saved (an export made outside the worker's log).
    pub fn mark_saved(&mut self, run: u64) {
        if let Some(row) = self.rows.iter_mut().find(|r| r.run == run) {
            row.saved = true;
        }
    }

    /// The runs whose snapshot was never exported.
    pub fn unsaved(&self) -> Vec<&RunRow> {
        self.rows.iter().filter(|r| !r.saved).collect()
    }

    /// The plain-text summary: a line per run, then the runs not saved (none: nothing).
    pub fn summary(&self) -> String {
        let mut lines: Vec<String> = self.rows.iter().map(summary_line).collect();
        let unsaved = self.unsaved();
        if !unsaved.is_empty() {
            let names: Vec<String> = unsaved.iter().map(|r| r.name()).collect();
            lines.push(format!(
                "not saved (no snapshot exported): {}",
                names.join(", ")
            ));
        }
        lines.join("\n")
    }
}

/// A number of balanced steps, or `–`.
fn steps(v: Option<f64>) -> String {
    v.map_or("–".into(), |v| format!("{v:.0}"))
}

/// An improvement fraction in percent with a sign, as `reproduce` writes it: `+44.1 %`.
pub fn percent(fraction: f64) -> String {
    format!("{:+.1} %", 100.0 * fraction)
}

/// `run 1 · seed 0 · N 300 · τ 2 · extended · DONE · STL 512 · SC 890 · MC 901 · lspi 700
/// · K 2 · ARI 1.00 · saved`.
fn summary_line(r: &RunRow) -> String {
    let scores = match (r.scenario, &r.scores, r.improvement) {
        (Scenario::Pendulum, Some(s), _) => format!(
            "balanced steps STL {} · SC {} · MC {} · lspi {}",
            steps(Some(s.stl)),
            steps(Some(s.scmtl)),
            steps(Some(s.mcmtl)),
            steps(s.lspi)
        ),
        (Scenario::Regression, _, Some((sc, mc))) => format!(
            "MSE improvement over STL: SC {} · MC {}",
            percent(sc),
            percent(mc)
        ),
        (Scenario::Transitions, _, _) if r.policy_change.is_some() => format!(
            "greedy actions changed {}",
            r.policy_change
                .as_ref()
                .map_or(String::new(), |p| p.percents())
        ),
        _ => "no scores yet".into(),
    };
    format!(
        "run {} · seed {} · N {} · τ {} · {} · {} · {scores} · K {} · ARI {} · {}",
        r.run,
        r.seed,
        r.samples,
        tau_text(r.tau),
        r.model,
        if r.stopped {
            "stopped by a new run"
        } else {
            r.state.label()
        },
        r.classes,
        r.ari.map_or("–".into(), |a| format!("{a:.2}")),
        if r.saved { "saved" } else { "not saved" }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dashboard::protocol::Command;
    use crate::dashboard::snapshot::Update;
    use crate::dashboard::snapshot::tests::sample;

    #[test]
    fn every_run_gets_a_row_and_exports_mark_it_saved() {
        let mut ledger = RunLedger::default();
        let mut s = sample();
        ledger.observe(&s);
        s.apply(Update::Command {
            command: Command::Export,
            outcome: "exported to /x.json".into(),
        });
        ledger.observe(&s);
        let config = s.config.clone();
        s.apply(Update::NewRun {
            seed: s.seed,
            config: crate::dashboard::config::JobConfig {
                samples_per_task: 350,
                ..config
            },
        });
        ledger.observe(&s);
        // The next snapshot of run 2 does not see run 1's export again.
        ledger.observe(&s);
        assert_eq!(ledger.rows.len(), 2);
        assert!(ledger.rows[0].stopped, "run 1 was running when run 2 began");
        assert!(
            ledger
                .summary()
                .contains("extended · stopped by a new run ·")
        );
        assert!(ledger.rows[0].saved);
        assert!(!ledger.rows[1].saved);
        assert_eq!(ledger.rows[1].samples, 350);
        let summary = ledger.summary();
        assert!(
            summary.ends_with("not saved (no snapshot exported): run 2 (seed 0, N 350, extended)"),
            "{summary}"
        );
        assert!(
            summary.starts_with("run 1 · seed 0 · N 300 · τ 2"),
            "{summary}"
        );
        ledger.mark_saved(2);
        assert!(ledger.unsaved().is_empty());
        assert!(!ledger.summary().contains("not saved ("));
        assert_eq!(percent(0.4412), "+44.1 %");
        assert_eq!(percent(-0.05), "-5.0 %");
    }
}
