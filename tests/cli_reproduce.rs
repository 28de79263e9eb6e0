//! End-to-end tests of the real `bmtl-tui reproduce` on what users and accidents do to it:
//! an `--out` that cannot take the files, a merge into one of its inputs, hand-edited shard
//! files, run and thread counts beyond any machine, class files that never end, a single N
//! for Fig. 5b, and a writer killed at random points while it writes its set.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use bmtl::experiment::reproduce::Report;
use bmtl::experiment::reproduce::pendulum::{
    CellResult, Figure, PartitionLogJoint, PendulumConfig, PendulumReport, RunResult, run_seed,
};
use rand::{Rng, SeedableRng};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");

/// The smallest regression run: E1 at one grid point, one thread.
const REGRESSION: &[&str] = &[
    "reproduce",
    "regression",
    "--experiment",
    "e1",
    "--grid-n",
    "20",
    "--grid-m",
    "20",
    "--threads",
    "1",
];

/// The smallest pendulum run: Fig. 5b, two tasks, one policy-iteration step.
const PENDULUM: &[&str] = &[
    "reproduce",
    "pendulum",
    "--figure",
    "5b",
    "--tasks",
    "2",
    "--iterations",
    "1",
    "--threads",
    "1",
];

/// Waits for `child` at most 120 s; kills it (by its own handle) and fails if it runs on.
fn finish(mut child: Child) -> Output {
    let deadline = Instant::now() + Duration::from_secs(120);
    while child.try_wait().unwrap().is_none() {
        if Instant::now() > deadline {
            let _ = child.kill();
            panic!("bmtl-tui still running after 120 s");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    child.wait_with_output().unwrap()
}

/// Runs `bmtl-tui` with `base` and `extra` to its end.
fn run(base: &[&str], extra: &[&str]) -> Output {
    let child = Command::new(BIN)
        .args(base)
        .args(extra)
        .stdin(Stdio::null())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    finish(child)
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// Asserts exit code 2 and one line `error: <starts>…` containing every one of `parts`.
fn assert_bad_input(out: &Output, starts: &str, parts: &[&str]) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with(&format!("error: {starts}")),
        "expected error: {starts}…, got {stderr}"
    );
    for part in parts {
        assert!(stderr.contains(part), "expected {part:?} in {stderr}");
    }
}

fn assert_success(out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
}

/// Shards 1/2 and 2/2 of two runs of `base`, in `root/s1` and `root/s2`.
fn shards(base: &[&str], root: &Path) -> [PathBuf; 2] {
    [1, 2].map(|i| {
        let dir = root.join(format!("s{i}"));
        let shard = format!("{i}/2");
        let out = run(
            base,
            &["--runs", "2", "--shard", &shard, "--out", path(&dir)],
        );
        assert_success(&out);
        dir
    })
}

#[test]
fn an_out_that_cannot_take_the_files_is_refused_before_the_first_run() {
    let temp = tempfile::tempdir().unwrap();
    let afile = temp.path().join("afile");
    std::fs::write(&afile, "x\n").unwrap();
    let pendulum = [PENDULUM, &["--samples", "20,40"]].concat();
    for base in [REGRESSION, &pendulum[..]] {
        for out in [path(&afile), "/proc/nope"] {
            let started = Instant::now();
            let result = run(base, &["--runs", "1", "--out", out]);
            assert_bad_input(&result, &format!("--out {out}:"), &[]);
            assert!(result.stdout.is_empty());
            assert!(started.elapsed() < Duration::from_secs(5), "{out}");
        }
    }
    assert_eq!(std::fs::read_to_string(&afile).unwrap(), "x\n");
    let [s1, s2] = shards(REGRESSION, temp.path());
    let merged = run(
        &["reproduce", "merge", path(&s1), path(&s2)],
        &["--out", path(&afile)],
    );
    assert_bad_input(&merged, "--out", &["not a directory"]);
}

#[test]
fn merge_refuses_an_out_that_is_one_of_its_inputs() {
    let temp = tempfile::tempdir().unwrap();
    let [s1, s2] = shards(REGRESSION, temp.path());
    let before = std::fs::read(s1.join("results.json")).unwrap();
    for out in [s1.clone(), s1.join("."), temp.path().join("s2/../s1")] {
        let merged = run(
            &["reproduce", "merge", path(&s1), path(&s2)],
            &["--out", path(&out)],
        );
        assert_bad_input(&merged, "--out", &["is the input directory"]);
    }
    assert_eq!(std::fs::read(s1.join("results.json")).unwrap(), before);
    let whole = temp.path().join("whole");
    let merged = run(
        &["reproduce", "merge", path(&s1), path(&s2)],
        &["--out", path(&whole)],
    );
    assert_success(&merged);
}

/// `dir/results.json` changed by `edit`, copied into a new directory under `root`.
fn edited_copy(dir: &Path, root: &Path, name: &str, edit: impl Fn(&mut Value)) -> PathBuf {
    let text = std::fs::read_to_string(dir.join("results.json")).unwrap();
    let mut json: Value = serde_json::from_str(&text).unwrap();
    edit(&mut json);
    let copy = root.join(name);
    std::fs::create_dir_all(&copy).unwrap();
    std::fs::write(copy.join("results.json"), json.to_string()).unwrap();
    copy
}

#[test]
fn merge_refuses_shard_files_that_contradict_their_configuration() {
    let temp = tempfile::tempdir().unwrap();
    let regression = shards(REGRESSION, &temp.path().join("regression"));
    let pendulum_base = [PENDULUM, &["--samples", "20,40"]].concat();
    let pendulum = shards(&pendulum_base, &temp.path().join("pendulum"));
    type Edit = fn(&mut Value);
    let cases: [(&str, &[PathBuf; 2], Edit, &str); 12] = [
        (
            "runs-max",
            &regression,
            |j| j["config"]["runs"] = u64::MAX.into(),
            "config.runs",
        ),
        (
            "runs-tera",
            &pendulum,
            |j| j["config"]["runs"] = 1_099_511_627_776u64.into(),
            "config.runs",
        ),
        (
            "no-samples",
            &pendulum,
            |j| j["config"]["samples"] = serde_json::json!([]),
            "config.samples",
        ),
        (
            "deleted-cell",
            &pendulum,
            |j| {
                j["runs"][0]["cells"].as_array_mut().unwrap().remove(0);
            },
            "runs[0].cells",
        ),
        (
            "balanced-huge",
            &pendulum,
            |j| j["runs"][0]["cells"][1]["balanced"][0] = 1e300.into(),
            "runs[0].cells[1].balanced[0]",
        ),
        (
            "row-n",
            &regression,
            |j| j["rows"][0]["n"] = 999.into(),
            "rows[0].n",
        ),
        (
            "row-deleted",
            &regression,
            |j| {
                j["rows"].as_array_mut().unwrap().pop();
            },
            "rows: holds",
        ),
        (
            "grid-zero",
            &regression,
            |j| j["config"]["grid_n"] = serde_json::json!([20, 0]),
            "config.grid_n",
        ),
        (
            "no-experiments",
            &regression,
            |j| j["config"]["experiments"] = serde_json::json!([]),
            "config.experiments",
        ),
        (
            "unknown-field",
            &regression,
            |j| j["comment"] = "edited".into(),
            "unknown field `comment`",
        ),
        (
            "negative-time",
            &pendulum,
            |j| j["wall_seconds"] = (-5.0).into(),
            "wall_seconds",
        ),
        (
            "huge-time",
            &regression,
            |j| j["wall_seconds"] = 1e308.into(),
            "wall_seconds",
        ),
    ];
    for (name, [s1, s2], edit, field) in cases {
        let edited = edited_copy(s1, temp.path(), name, edit);
        let merged = run(&["reproduce", "merge", path(&edited), path(s2)], &[]);
        assert_bad_input(&merged, path(&edited.join("results.json")), &[field]);
        assert!(merged.stdout.is_empty(), "{name}");
    }
    for [s1, s2] in [&regression, &pendulum] {
        assert_success(&run(&["reproduce", "merge", path(s1), path(s2)], &[]));
    }
}

#[test]
fn run_and_thread_counts_beyond_any_machine_are_refused_naming_the_flag() {
    let pendulum = [PENDULUM, &["--samples", "10,20"]].concat();
    for base in [REGRESSION, &pendulum[..]] {
        let out = run(base, &["--runs", "100000000000"]);
        assert_bad_input(&out, "--runs:", &["1..=1000000"]);
        let out = run(base, &["--runs", "18446744073709551615", "--shard", "2/2"]);
        assert_bad_input(&out, "--runs:", &["1..=1000000"]);
        let mut unthreaded = base.to_vec();
        let at = unthreaded.iter().position(|a| *a == "--threads").unwrap();
        unthreaded.drain(at..at + 2);
        let out = run(&unthreaded, &["--runs", "1", "--threads", "100000"]);
        assert_bad_input(&out, "--threads:", &["1..=256"]);
    }
}

#[test]
fn endless_class_files_are_refused_at_their_first_bytes() {
    let started = Instant::now();
    let out = run(
        &["reproduce", "pendulum", "--quick"],
        &["--task-classes", "/dev/zero"],
    );
    assert_bad_input(&out, "--task-classes /dev/zero:", &["control byte"]);
    let mut child = Command::new(BIN)
        .args([
            "reproduce",
            "regression",
            "--quick",
            "--classes",
            "/dev/stdin",
        ])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let mut stdin = child.stdin.take().unwrap();
    // `yes`: lines of "y" until the reader goes away.
    let feeder = std::thread::spawn(move || {
        let chunk = "y\n".repeat(32 * 1024);
        while stdin.write_all(chunk.as_bytes()).is_ok() {}
    });
    let out = finish(child);
    feeder.join().unwrap();
    assert_bad_input(&out, "--classes /dev/stdin:", &["not the '{'"]);
    assert!(started.elapsed() < Duration::from_secs(10));
}

#[test]
fn a_single_n_is_enough_for_fig_5b() {
    let temp = tempfile::tempdir().unwrap();
    let out = run(
        PENDULUM,
        &["--runs", "1", "--samples", "20", "--out", path(temp.path())],
    );
    assert_success(&out);
    let csv = std::fs::read_to_string(temp.path().join("fig5b.csv")).unwrap();
    // STL, SCMTL, MCMTL and lspi at N = 20.
    assert_eq!(csv.lines().filter(|l| l.starts_with("20,")).count(), 4);
    assert!(temp.path().join("fig5b.png").exists());
    let five_c = run(
        &["reproduce", "pendulum", "--figure", "5c"],
        &["--samples", "20"],
    );
    assert_bad_input(&five_c, "--samples:", &["Fig. 5c"]);
}

/// A Fig. 5c report of two runs at M = 2 and M = 4 where STL never balances (balanced
/// steps 0) at M = 2 in the first `never` runs.
fn stl_never_balances(never: usize) -> PendulumReport {
    let config = PendulumConfig {
        figure: Figure::Fig5c,
        runs: Some(2),
        samples: Some(vec![20, 40]),
        task_counts: Some(vec![2, 4]),
        threads: Some(1),
        ..PendulumConfig::default()
    }
    .validate()
    .unwrap();
    let log_joint = PartitionLogJoint {
        one_class: -1.0,
        true_classes: -1.0,
        singletons: -1.0,
        one_class_rank_n: -1.0,
        true_classes_rank_n: -1.0,
        residual_one_class: 0.5,
        prior_scale: None,
    };
    let runs = (0..2)
        .map(|run| RunResult {
            run,
            seed: run_seed(config.seed, run),
            cells: config
                .cells()
                .into_iter()
                .map(|(m, n)| CellResult {
                    tasks: m,
                    samples: n,
                    balanced: {
                        let stl = if m == 2 && run < never { 0.0 } else { 100.0 };
                        [stl, 150.0, 200.0]
                    },
                    lspi: 120.0,
                    mcmtl_classes: 1,
                    mcmtl_ari: 0.0,
                    true_classes: 1,
                    log_joint,
                    prior_scale: None,
                    pooling_strength: Vec::new(),
                })
                .collect(),
            transfer: None,
        })
        .collect();
    PendulumReport {
        config,
        wall_seconds: 1.0,
        runs,
    }
}

#[test]
fn fig_5c_leaves_out_the_runs_where_stl_never_balances_and_says_how_many() {
    for never in [1, 2] {
        let report = stl_never_balances(never);
        let dir = tempfile::tempdir().unwrap();
        report.write(dir.path()).unwrap();
        let markdown = report.markdown();
        let csv = std::fs::read_to_string(dir.path().join("fig5c.csv")).unwrap();
        let svg = std::fs::read_to_string(dir.path().join("fig5c.svg")).unwrap();
        let note = format!("M = 2: {never} of 2");
        for (name, text) in [("markdown", &markdown), ("fig5c.csv", &csv), ("svg", &svg)] {
            for bad in ["NaN", "inf"] {
                assert!(!text.contains(bad), "{name}: {text}");
            }
            assert!(text.contains(&note), "{name} lacks {note:?}: {text}");
        }
        assert!(dir.path().join("fig5c.png").exists());
        // M = 4 counts both runs: (150 − 100)/100 for SCMTL.
        assert!(markdown.contains("| 4 | 0.500 ± 0.000 |"), "{markdown}");
        if never == 2 {
            assert!(markdown.contains("| 2 | — | — |"), "{markdown}");
            assert!(csv.contains("\n2,SCMTL,,\n"), "{csv}");
        } else {
            assert!(markdown.contains("| 2 | 0.500 |"), "{markdown}");
        }
    }
    let all_defined = stl_never_balances(0).markdown();
    assert!(!all_defined.contains("left out"), "{all_defined}");
}

/// `markdown` with the number of its `wall time = … s` left out.
fn without_wall_time(markdown: &str) -> Vec<u8> {
    let Some(at) = markdown.find("wall time = ") else {
        return markdown.as_bytes().to_vec();
    };
    let rest = &markdown[at..];
    let end = rest.find(" s").map_or(rest.len(), |e| e + 2);
    format!("{}wall time{}", &markdown[..at], &rest[end..]).into_bytes()
}

/// The files of the set in `dir` (hidden temporary files aside), with the wall time left
/// out of `results.json` and `results.md`: all that differs between two runs of one
/// configuration.
fn set_contents(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| !name.starts_with('.'))
        .map(|name| {
            let bytes = std::fs::read(dir.join(&name)).unwrap();
            let bytes = match name.as_str() {
                "results.json" => {
                    let mut json: Value = serde_json::from_slice(&bytes).unwrap();
                    json["wall_seconds"] = 0.into();
                    json.to_string().into_bytes()
                }
                "results.md" => without_wall_time(&String::from_utf8(bytes).unwrap()),
                _ => bytes,
            };
            (name, bytes)
        })
        .collect();
    files.sort();
    files
}

/// The regression run of the fault-injection test, without its experiment and seed.
const WRITER: &[&str] = &[
    "reproduce",
    "regression",
    "--runs",
    "1",
    "--grid-n",
    "20",
    "--grid-m",
    "20",
    "--threads",
    "1",
];

#[test]
fn a_writer_killed_at_random_points_leaves_the_old_set_the_new_set_or_a_marked_one() {
    let temp = tempfile::tempdir().unwrap();
    // Two configurations whose sets differ in every file (seed) and in their file names
    // (E1 alone, or E1 and E2 with E2's extra figures).
    let settings: [&[&str]; 2] = [
        &["--experiment", "e1", "--seed", "1"],
        &["--experiment", "e2", "--seed", "2", "--gibbs-per-task", "1"],
    ];
    let references: Vec<Vec<(String, Vec<u8>)>> = settings
        .iter()
        .enumerate()
        .map(|(k, extra)| {
            let dir = temp.path().join(format!("reference{k}"));
            assert_success(&run(WRITER, &[*extra, &["--out", path(&dir)]].concat()));
            set_contents(&dir)
        })
        .collect();
    assert_ne!(
        references[0].iter().map(|f| &f.0).collect::<Vec<_>>(),
        references[1].iter().map(|f| &f.0).collect::<Vec<_>>()
    );
    let out = temp.path().join("out");
    let started = Instant::now();
    assert_success(&run(
        WRITER,
        &[settings[0], &["--out", path(&out)]].concat(),
    ));
    let whole = started.elapsed();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(26);
    let (mut old_or_new, mut marked) = (0, 0);
    for kill in 0..12 {
        let extra = settings[(kill + 1) % 2];
        let child = Command::new(BIN)
            .args(WRITER)
            .args(extra)
            .arg("--out")
            .arg(&out)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap();
        // Most delays fall in the second half of a run, where the files are written.
        let delay = whole.mul_f64(rng.random_range(0.3..1.1));
        std::thread::sleep(delay);
        let mut child = child;
        let _ = child.kill();
        let _ = child.wait();
        if out.join("INCOMPLETE").exists() {
            marked += 1;
            continue;
        }
        let found = set_contents(&out);
        assert!(
            references.contains(&found),
            "kill {kill} after {delay:?}: neither set nor marked: {:?}",
            found.iter().map(|f| &f.0).collect::<Vec<_>>()
        );
        old_or_new += 1;
    }
    eprintln!("{old_or_new} complete sets, {marked} marked incomplete");
    // A merge refuses what a killed writer left unfinished.
    if out.join("INCOMPLETE").exists() {
        let merged = run(&["reproduce", "merge", path(&out), path(&out)], &[]);
        assert_bad_input(&merged, path(&out), &["incomplete report set"]);
    }
}
