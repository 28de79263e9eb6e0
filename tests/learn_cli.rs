//! End-to-end tests of `bmtl-tui learn` and `bmtl-tui transitions`: the pendulum's transitions
//! through the binary give the library's built-in run bit for bit; every bad input is one
//! line naming the line, column or field on stderr, exit code 2, and nothing written.

use std::io::Write;
use std::path::Path;
use std::process::{Command, Output, Stdio};

use bmtl::env::default_classes;
use bmtl::experiment::learn::output::Policies;
use bmtl::experiment::paper;
use bmtl::inference::{Method, NoObserver};
use bmtl::rl::{NoIterationObserver, PendulumTask, policy_iteration};

fn run(args: &[&str], stdin: &str) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_bmtl-tui"))
        .args(args)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn bmtl-tui");
    // The process may exit before reading (a bad flag): a broken pipe is expected then.
    let _ = child.stdin.take().unwrap().write_all(stdin.as_bytes());
    child.wait_with_output().unwrap()
}

const FEATURES: &str = concat!(
    env!("CARGO_MANIFEST_DIR"),
    "/assets/lagoudakis-parr-features.json"
);

const SMALL: [&str; 6] = ["--iterations", "2", "--outer", "2", "--gibbs-per-task", "2"];

#[test]
fn pendulum_transitions_through_the_binary_match_the_built_in_run() {
    let csv = run(
        &[
            "transitions",
            "pendulum",
            "--tasks",
            "3",
            "--samples",
            "60",
            "--seed",
            "5",
        ],
        "",
    );
    assert!(
        csv.status.success(),
        "{}",
        String::from_utf8_lossy(&csv.stderr)
    );
    let text = String::from_utf8(csv.stdout).unwrap();
    assert!(text.starts_with("task,class,action,reward,done,s_0,s_1,next_s_0,next_s_1\n"));
    assert_eq!(text.lines().count(), 1 + 3 * 60);
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut args = vec![
        "learn",
        "--transitions",
        "-",
        "--features",
        FEATURES,
        "--seed",
        "5",
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(SMALL);
    let learned = run(&args, &text);
    assert!(
        learned.status.success(),
        "{}",
        String::from_utf8_lossy(&learned.stderr)
    );
    let summary = String::from_utf8(learned.stdout).unwrap();
    assert!(
        summary.contains("| MCMTL |") && summary.contains("d = 30"),
        "{summary}"
    );
    let policies = Policies::read(&out.join("policies.json")).unwrap();
    let mut settings = paper::pendulum_policy_iteration().unwrap();
    settings.iterations = 2;
    settings.mcmtl.n_outer = 2;
    settings.mcmtl.gibbs_per_task = 2;
    let classes = default_classes();
    let tasks: Vec<PendulumTask> = (0..3)
        .map(|m| PendulumTask::draw(&classes, 5, m, 60))
        .collect();
    for record in &policies.methods {
        let built_in = policy_iteration(
            &tasks,
            record.method,
            &settings,
            5,
            None,
            &mut NoIterationObserver,
            &mut NoObserver,
        )
        .unwrap();
        for (w, task) in built_in.weights.iter().zip(&record.tasks) {
            let same = w
                .iter()
                .zip(&task.weights)
                .all(|(a, b)| a.to_bits() == b.to_bits());
            assert!(same, "{} {}", record.method, task.name);
        }
    }
    assert_eq!(policies.methods.len(), 3);
    assert_eq!(policies.true_classes.as_ref().map(Vec::len), Some(3));
    let mcmtl = policies
        .methods
        .iter()
        .find(|m| m.method == Method::Mcmtl)
        .unwrap();
    assert!(mcmtl.partition.is_some() && mcmtl.co_clustering.is_some());
    for file in [
        "tasks.csv",
        "summary.md",
        "policy-change.svg",
        "policy-change.png",
        "classes.svg",
    ] {
        assert!(out.join(file).is_file(), "{file}");
    }
    let tasks_csv = std::fs::read_to_string(out.join("tasks.csv")).unwrap();
    assert!(tasks_csv.starts_with("task,class_found,true_class,transitions,mean_max_q_stl"));
    // A second run replaces the previous output.
    let again = run(&args, &text);
    assert!(again.status.success());
    let leftovers = std::fs::read_dir(dir.path()).unwrap().count();
    assert_eq!(leftovers, 1, "only the output directory remains");
}

const HEAD: &str = "task,action,reward,done,s_0,next_s_0\n";

fn rows(task: &str, n: usize) -> String {
    (0..n)
        .map(|i| format!("{task},{},{}.5,0,{i}.25,{i}.75\n", i % 2, i))
        .collect()
}

/// Runs `learn` on `csv` with `extra` flags into a fresh `--out`; asserts exit 2, one line on
/// stderr containing `expected`, nothing on stdout, no output directory.
fn refused(csv: &str, extra: &[&str], expected: &str) {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let mut args = vec![
        "learn",
        "--transitions",
        "-",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(extra);
    args.extend(SMALL);
    let o = run(&args, csv);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{expected}: {stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(stderr.contains(expected), "{expected:?} not in {stderr:?}");
    assert!(o.stdout.is_empty());
    assert!(!Path::new(&out).exists());
    assert_eq!(
        std::fs::read_dir(dir.path()).unwrap().count(),
        0,
        "nothing written"
    );
}

#[test]
fn bad_input_is_one_line_exit_2_and_nothing_written() {
    let good = format!("{HEAD}{}{}", rows("a", 4), rows("b", 4));
    refused(
        "task,action,done,s_0,next_s_0\na,0,0,1,1\n",
        &[],
        "line 1 (header): missing column 'reward'",
    );
    refused(
        &format!("{HEAD}{}a,0,1,0\n", rows("a", 3)),
        &[],
        "line 5: 4 fields, the header has 6",
    );
    refused(
        &format!("{HEAD}a,0.5,1,0,1,2\n"),
        &[],
        "line 2, column 'action': '0.5' is not an action",
    );
    refused(
        &format!("{HEAD}a,-2,1,0,1,2\n"),
        &[],
        "line 2, column 'action': '-2'",
    );
    refused(
        &format!("{HEAD}a,0,nan,0,1,2\n"),
        &[],
        "line 2, column 'reward': 'nan' is not finite",
    );
    refused(
        &format!("{HEAD}a,0,1,0,1,-inf\n"),
        &[],
        "line 2, column 'next_s_0': '-inf' is not finite",
    );
    refused(
        &format!("{HEAD}{}b,0,1,0,1,2\n", rows("a", 3)),
        &[],
        "task 'b' (line 5) has 1 transition; every task needs ≥ 2",
    );
    refused(
        &format!("{HEAD}{}", rows("a", 4)),
        &["--method", "mcmtl"],
        "--method: MCMTL shares",
    );
    refused(&format!("{HEAD}{}", rows("a", 4)), &[], "needs ≥ 2 tasks");
    refused(
        "task,action,reward,done,s_0,s_1,next_s_0\n",
        &[],
        "widths must match",
    );
    refused(
        &good,
        &["--actions", "1"],
        "--actions: 1, but --transitions - has action 1",
    );
    refused(&good, &["--gamma", "1"], "--gamma: 1 must be in [0, 1)");
    refused(
        &good,
        &["--rbf-grid", "2000"],
        "--rbf-grid: 2000 gives d = A·(1 + G^k) = 2·(1 + 2000^1) = 4002, above 2000; try 999 (d = 2000)",
    );
    let dir = tempfile::tempdir().unwrap();
    let broken = dir.path().join("f.json");
    std::fs::write(
        &broken,
        "{\"centres\": [[0.0]], \"widths\": [1.0], \"constant\": tru}",
    )
    .unwrap();
    refused(
        &good,
        &["--features", broken.to_str().unwrap()],
        "--features",
    );
    refused(
        &good,
        &["--features", FEATURES],
        "--features FILE: 2 widths (state dimensions) but the transitions have k = 1",
    );
    let zero_width = dir.path().join("w.json");
    std::fs::write(
        &zero_width,
        "{\"centres\": [[0.0]], \"widths\": [0.0], \"constant\": true}",
    )
    .unwrap();
    refused(
        &good,
        &["--features", zero_width.to_str().unwrap()],
        "--features FILE: widths[0]: 0 must be > 0",
    );
    let wide = dir.path().join("d.json");
    let centres = vec!["[0.0]"; 1001].join(",");
    std::fs::write(
        &wide,
        format!("{{\"centres\": [{centres}], \"widths\": [1.0], \"constant\": false}}"),
    )
    .unwrap();
    refused(
        &good,
        &["--features", wide.to_str().unwrap()],
        "d = A·(constant + C) = 2·1001 = 2002 exceeds 2000",
    );
}

/// `transitions pendulum` output of `tasks` tasks with `samples` samples from `seed`.
fn pendulum_csv(tasks: &str, samples: &str, seed: &str) -> String {
    let args = [
        "transitions",
        "pendulum",
        "--tasks",
        tasks,
        "--samples",
        samples,
        "--seed",
        seed,
    ];
    let o = run(&args, "");
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

#[test]
fn new_tasks_learn_alone_and_from_the_training_classes() {
    let dir = tempfile::tempdir().unwrap();
    let new = dir.path().join("new.csv");
    std::fs::write(&new, pendulum_csv("2", "30", "8")).unwrap();
    let out = dir.path().join("out");
    let mut args = vec![
        "learn",
        "--transitions",
        "-",
        "--new",
        new.to_str().unwrap(),
        "--features",
        FEATURES,
        "--threads",
        "1",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend(SMALL);
    let o = run(&args, &pendulum_csv("4", "60", "7"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let summary = String::from_utf8(o.stdout).unwrap();
    assert!(summary.contains("## New tasks (2)"), "{summary}");
    let policies = Policies::read(&out.join("policies.json")).unwrap();
    let new = policies.new_tasks.expect("new tasks in policies.json");
    assert_eq!(new.tasks, ["pendulum-0", "pendulum-1"]);
    let learners: Vec<String> = new.learners.iter().map(|l| l.learner.to_string()).collect();
    assert_eq!(
        learners,
        ["stl", "lspi", "scmtl-transfer", "mcmtl-transfer"]
    );
    for l in &new.learners {
        assert_eq!(l.policy_change.len(), 2);
        assert!(l.policy_change[0].is_none() && l.policy_change[1].is_some());
        for t in &l.tasks {
            assert_eq!(t.weights.len(), 30);
            let transferred = l.learner.to_string().ends_with("-transfer");
            assert_eq!(t.classes.is_some(), transferred, "{}", l.learner);
            if let Some(classes) = &t.classes {
                let total: f64 = classes.iter().map(|c| c.probability).sum();
                assert!((total - 1.0).abs() < 1e-9, "{classes:?}");
            }
        }
    }
    // The transferred policies are not the new tasks' own.
    assert_ne!(
        new.learners[0].tasks[0].weights,
        new.learners[2].tasks[0].weights
    );
}

#[test]
fn new_tasks_of_another_width_or_more_actions_are_refused() {
    let good = format!("{HEAD}{}{}", rows("a", 4), rows("b", 4));
    let dir = tempfile::tempdir().unwrap();
    let wide = dir.path().join("wide.csv");
    std::fs::write(
        &wide,
        "task,action,reward,done,s_0,s_1,next_s_0,next_s_1\nn,0,1,0,0,0,1,1\nn,1,1,0,1,1,0,0\n",
    )
    .unwrap();
    let origin = format!("--new {}", wide.display());
    refused(
        &good,
        &["--new", wide.to_str().unwrap()],
        &format!(
            "{origin}: state width: task 'n' (line 2) has k = 2 state columns, the training transitions k = 1"
        ),
    );
    let more = dir.path().join("more.csv");
    std::fs::write(&more, format!("{HEAD}n,0,1,0,0,1\nn,2,1,0,1,0\n")).unwrap();
    let origin = format!("--new {}", more.display());
    refused(
        &good,
        &["--new", more.to_str().unwrap()],
        &format!("{origin}: action: 2 is not below the training tasks' A = 2"),
    );
}
