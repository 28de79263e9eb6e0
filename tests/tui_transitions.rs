//! End-to-end tests of `bmtl-tui --transitions FILE`: a headless run on a file written by
//! `bmtl-tui transitions pendulum` gives `learn`'s MCMTL partition, weights and policy
//! changes bit for bit on the same file and seed; its snapshot replays (`replay --figures`
//! draws it); bad flags are one line on stderr with exit code 2.

use std::path::Path;
use std::process::{Command, Output};

use bmtl::dashboard::config::Scenario;
use bmtl::dashboard::snapshot::{self, Snapshot};
use bmtl::experiment::learn::output::Policies;
use bmtl::inference::Method;

fn run(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_bmtl-tui"))
        .args(args)
        .output()
        .expect("spawn bmtl-tui")
}

fn ok(output: &Output) -> String {
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout.clone()).unwrap()
}

const FEATURES: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/lagoudakis-parr-features.json"
);

/// `transitions pendulum --tasks 4 --samples 60` written to `dir/t.csv`.
fn tiny_file(dir: &Path) -> String {
    let csv = ok(&run(&[
        "transitions",
        "pendulum",
        "--tasks",
        "4",
        "--samples",
        "60",
    ]));
    let path = dir.join("t.csv");
    std::fs::write(&path, csv).unwrap();
    path.to_str().unwrap().to_string()
}

fn bits(v: &[f64]) -> Vec<u64> {
    v.iter().map(|x| x.to_bits()).collect()
}

/// The flags both commands get: the features file, seed 3, four steps.
const SHARED: [&str; 6] = ["--features", FEATURES, "--seed", "3", "--iterations", "4"];

#[test]
fn a_headless_run_is_learns_run_and_its_snapshot_replays() {
    let dir = tempfile::tempdir().unwrap();
    let file = tiny_file(dir.path());
    let learned = dir.path().join("learned");
    let mut args = vec!["learn", "--transitions", &file, "--out"];
    args.push(learned.to_str().unwrap());
    args.extend(SHARED);
    ok(&run(&args));
    let policies = Policies::read(&learned.join("policies.json")).unwrap();

    let out = dir.path().join("out");
    std::fs::create_dir(&out).unwrap();
    let mut args = vec!["--transitions", &file, "--headless", "--out-dir"];
    args.push(out.to_str().unwrap());
    args.extend(SHARED);
    let summary = ok(&run(&args));
    for expected in [
        "transitions · seed 3 · M 4 · N 60",
        "· A 3 · k 2 · d 30 · γ 0.9",
        "greedy actions changed in policy iteration 4: STL ",
    ] {
        assert!(summary.contains(expected), "{expected:?} in {summary}");
    }
    let path = out.join("bmtl-snapshot-run1-seed3-N60-paper-k4.json");
    let snapshot: Snapshot = snapshot::load(&path).unwrap();
    assert_eq!(snapshot.config.scenario, Scenario::Transitions);
    let source = snapshot.config.source.as_ref().unwrap();
    assert_eq!(source.file, file);
    assert!(
        source
            .features
            .contains("lagoudakis-parr-features.json (9 centres)")
    );
    assert_eq!((source.actions, source.state_dim, source.dim), (3, 2, 30));

    let mcmtl = policies
        .methods
        .iter()
        .find(|m| m.method == Method::Mcmtl)
        .unwrap();
    let classes: Vec<usize> = mcmtl.tasks.iter().map(|t| t.class).collect();
    assert_eq!(snapshot.partition, classes);
    for (shown, learnt) in snapshot.tasks.iter().zip(&mcmtl.tasks) {
        assert_eq!(
            bits(&shown.weights),
            bits(&learnt.weights),
            "{}",
            learnt.name
        );
    }
    for method in &policies.methods {
        let learnt: Vec<f64> = method
            .iterations
            .iter()
            .filter_map(|r| r.policy_change)
            .collect();
        let shown: Vec<f64> = snapshot
            .policy_change
            .iter()
            .map(|p| p.named()[method.method.index()].1)
            .collect();
        assert_eq!(bits(&shown), bits(&learnt), "{}", method.method);
    }

    let figures = dir.path().join("figures");
    let drawn = ok(&run(&[
        "replay",
        path.to_str().unwrap(),
        "--figures",
        figures.to_str().unwrap(),
    ]));
    assert!(
        drawn.contains("bmtl-figures-run1-seed3-N60-paper-k4.svg"),
        "{drawn}"
    );
    let svg =
        std::fs::read_to_string(figures.join("bmtl-figures-run1-seed3-N60-paper-k4.svg")).unwrap();
    assert!(
        svg.contains("greedy actions changed"),
        "the policy-change chart"
    );
}

#[test]
fn bad_flags_are_one_line_and_exit_2() {
    let dir = tempfile::tempdir().unwrap();
    let file = tiny_file(dir.path());
    let missing = dir.path().join("missing.csv");
    let cases: Vec<(Vec<&str>, &str)> = vec![
        (vec!["--transitions", &file, "--gamma", "1.5"], "--gamma"),
        (vec!["--transitions", &file, "--actions", "2"], "--actions"),
        (
            vec!["--transitions", &file, "--rbf-grid", "0"],
            "--rbf-grid",
        ),
        (
            vec!["--transitions", &file, "--iterations", "0"],
            "--iterations",
        ),
        (vec!["--transitions", &file, "--tasks", "3"], "--tasks"),
        (vec!["--transitions", &file, "--tau", "0"], "--tau"),
        (vec!["--transitions", "-"], "--transitions -"),
        (
            vec!["--transitions", missing.to_str().unwrap()],
            "--transitions",
        ),
        (vec!["--gamma", "0.5"], "--transitions"),
        (vec!["--scenario", "transitions"], "--scenario"),
    ];
    for (args, names) in cases {
        let mut with_headless = args.clone();
        with_headless.extend(["--out-dir", dir.path().to_str().unwrap()]);
        let output = run(&with_headless);
        let stderr = String::from_utf8_lossy(&output.stderr);
        assert_eq!(output.status.code(), Some(2), "{args:?}: {stderr}");
        assert_eq!(stderr.lines().count(), 1, "{args:?}: {stderr}");
        assert!(
            stderr.starts_with("error: ") && stderr.contains(names),
            "{args:?}: {stderr}"
        );
    }
    let written: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
    assert_eq!(written.len(), 1, "only the input file: {written:?}");
}
