//! Tests of the snapshot module: export and load, matched labels, the log, computing times;
//! and the hand-built snapshots other tests start from.

use super::*;
use crate::dashboard::config::RunConfig;
use crate::dashboard::protocol::Command;

/// Sets the tasks' classes as a sweep would (for tests that build a snapshot by hand).
pub(crate) fn assign(snapshot: &mut Snapshot, assignment: &[usize]) {
    snapshot.set_assignment(assignment);
}

/// Appends a log entry at the current sweep (for tests that build a snapshot by hand).
pub(crate) fn log(snapshot: &mut Snapshot, kind: LogKind) {
    snapshot.push_log(kind);
}

/// A small snapshot with two tasks, one class, one of everything.
pub(crate) fn sample() -> Snapshot {
    let (config, seed) = RunConfig::default().validate().unwrap();
    let mut snapshot = Snapshot::new(seed, config, Vec::new());
    let params = TaskParams {
        pole_mass: 1.0,
        pole_length: 0.5,
        cart_mass: 6.0,
        noise: 12.0,
    };
    for true_class in [0, 1] {
        snapshot.tasks.push(TaskRecord {
            true_class,
            class: None,
            params: Some(params),
            weights: vec![0.5; 30],
        });
    }
    snapshot.set_assignment(&[0, 0]);
    snapshot.classes.push(ClassRecord {
        members: vec![0, 1],
        mu: vec![0.1; 30],
        sigma2: 0.3,
    });
    snapshot.gibbs_trace.push(TraceEntry {
        sweep: 1,
        policy_iteration: 1,
        outer: 1,
        classes: 1,
        log_joint: -12.5,
    });
    snapshot.progress.policy_iteration = 1;
    snapshot.progress.gibbs_sweep = 1;
    snapshot.apply(Update::Command {
        command: Command::SetTau(3.0),
        outcome: "τ 2 → 3".into(),
    });
    snapshot
}

#[test]
fn export_round_trips() {
    let dir = crate::testing::temp_dir();
    let snapshot = sample();
    use std::fs;
    let path = export(&snapshot, dir.path()).unwrap();
    assert_eq!(
        path.file_name().unwrap(),
        "bmtl-snapshot-run1-seed0-N300-extended-k1.json"
    );
    let mut next = snapshot.clone();
    next.run = 2;
    next.config.model = crate::model::ModelSettings::paper();
    assert_eq!(
        next.file_name(),
        "bmtl-snapshot-run2-seed0-N300-paper-k1.json",
        "another run of the same seed gets a name of its own"
    );
    assert_eq!(load(&path).unwrap(), snapshot);
    let json: serde_json::Value = serde_json::from_slice(&fs::read(&path).unwrap()).unwrap();
    for key in [
        "schema_version",
        "seed",
        "config",
        "progress",
        "tasks",
        "classes",
    ] {
        assert!(json.get(key).is_some(), "{key}");
    }
    assert_eq!(json["state"], "RUNNING");
    assert_eq!(json["schema_version"], SCHEMA_VERSION);
    let logged = &json["log"][0];
    assert_eq!(logged["sweep"], 1);
    assert_eq!(logged["kind"]["command"]["command"]["set_tau"], 3.0);
    assert_eq!(logged["kind"]["command"]["outcome"], "τ 2 → 3");
    assert_eq!(json["tasks"][0]["params"]["pole_mass"], 1.0);
}

#[test]
fn found_classes_are_shown_under_their_matched_labels() {
    let mut snapshot = sample();
    snapshot.tasks[0].true_class = 1;
    snapshot.tasks[1].true_class = 0;
    snapshot.set_assignment(&[0, 1]);
    assert_eq!(snapshot.matched_labels, [1, 0]);
    assert_eq!(snapshot.tasks[0].class, Some(0), "the raw label is kept");
    assert_eq!(snapshot.label_of(0), 1);
    assert_eq!(
        snapshot.matched_contingency(),
        [(0, vec![1, 0]), (1, vec![0, 1])]
    );
    snapshot.matched_labels.clear();
    assert_eq!(snapshot.label_of(0), 0, "without a matching the raw label");
}

#[test]
fn computing_times_read_the_same_everywhere() {
    assert_eq!(computing_time(0.0), "0.0 s");
    assert_eq!(computing_time(12.34), "12.3 s");
    assert_eq!(computing_time(59.96), "1 min 00.0 s");
    assert_eq!(computing_time(125.3), "2 min 05.3 s");
    assert_eq!(computing_time(3725.0), "1 h 02 min");
}

#[test]
fn the_log_keeps_the_newest_entries() {
    let mut snapshot = sample();
    for sweep in 0..LOG_CAPACITY + 5 {
        snapshot.progress.gibbs_sweep = sweep;
        snapshot.apply(Update::Command {
            command: Command::Export,
            outcome: "x".into(),
        });
    }
    assert_eq!(snapshot.log.len(), LOG_CAPACITY);
    // sample()'s one entry and the first five of these went first.
    assert_eq!(snapshot.log[0].sweep, 5);
    assert_eq!(snapshot.logged, LOG_CAPACITY as u64 + 6);
    let merged = LogKind::Merged {
        from: 2,
        size: 1,
        into: 0,
        total: 5,
    };
    assert_eq!(merged.describe(), "c3 (1 task) merged into c1 (now 5)");
    let em = LogKind::Em {
        policy_iteration: 2,
        outer: 4,
        classes: 2,
        iterations: 8,
        converged: true,
    };
    assert_eq!(
        em.describe(),
        "iteration 2 outer 4: EM ≤ 8 it. on 2 classes ✓"
    );
    let steps = LogKind::BalancedSteps(MethodScores {
        iteration: 10,
        stl: 1176.0,
        scmtl: 2559.4,
        mcmtl: 2400.6,
        lspi: None,
    });
    assert_eq!(
        steps.describe(),
        "iteration 10: STL 1176 · SC 2559 · MC 2401 steps"
    );
}
