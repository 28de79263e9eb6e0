//! End-to-end checks of the regression benchmark (docs/model.md §7) through the public API and the
//! `bmtl-tui reproduce regression` binary: the paper's qualitative claims on small fixed-seed
//! problems, reproducibility across thread counts and grids, shards merged by `reproduce
//! merge` into the whole run, and clear errors.

use bmtl::experiment::reproduce::Report;
use bmtl::experiment::reproduce::regression::{
    CellKey, ClassScope, Experiment, Metric, RegressionConfig, RegressionReport, run,
};

fn args(experiments: &[Experiment]) -> RegressionConfig {
    RegressionConfig {
        experiments: experiments.to_vec(),
        runs: Some(3),
        seed: 11,
        threads: Some(2),
        ..RegressionConfig::default()
    }
}

fn report(config: &RegressionConfig) -> RegressionReport {
    run(&config.validate().unwrap(), |_, _| {}).unwrap()
}

fn values(
    r: &RegressionReport,
    experiment: Experiment,
    class: ClassScope,
    (n, m): (usize, usize),
    metric: Metric,
) -> &[f64] {
    let key = CellKey {
        experiment,
        class,
        n,
        m,
        metric,
    };
    &r.find(&key).unwrap().values
}

#[test]
fn scmtl_beats_stl_on_one_class_data() {
    let mut a = args(&[Experiment::E1]);
    a.grid_n = Some(vec![20]);
    a.grid_m = Some(vec![40]);
    let r = report(&a);
    for class in ["c1", "c2", "c3", "c4"] {
        let scope = ClassScope::One(class.into());
        let v = values(&r, Experiment::E1, scope, (20, 40), Metric::Scmtl);
        // Every run, not just on average: with 40 tasks of one class the shared prior is
        // far better than STL's vague one (quick runs give 60–90 %).
        assert!(v.iter().all(|&v| v > 0.3), "{class}: {v:?}");
    }
}

#[test]
fn mcmtl_beats_scmtl_and_recovers_the_classes() {
    let mut a = args(&[Experiment::E2]);
    a.grid_n = Some(vec![60]);
    a.grid_m = Some(vec![32]);
    // 20 sweeps per task and outer iteration keep the test short; the four classes are far
    // apart at N = 60, so the chain settles within a few sweeps.
    a.gibbs_per_task = Some(20);
    let r = report(&a);
    let cell = |metric| values(&r, Experiment::E2, ClassScope::All, (60, 32), metric);
    let (mcmtl, scmtl, ari) = (cell(Metric::Mcmtl), cell(Metric::Scmtl), cell(Metric::Ari));
    for run in 0..3 {
        assert!(mcmtl[run] > scmtl[run], "run {run}: {mcmtl:?} vs {scmtl:?}");
        assert!(ari[run] > 0.8, "run {run}: ARI {ari:?}");
    }
    let gap = cell(Metric::OracleMinusMcmtl);
    let oracle_gap = gap.iter().sum::<f64>() / gap.len() as f64;
    assert!(oracle_gap.abs() < 0.05, "{gap:?}");
}

fn small_all(threads: usize) -> RegressionConfig {
    let mut a = args(&Experiment::ALL);
    a.grid_n = Some(vec![20, 40]);
    a.grid_m = Some(vec![8, 16]);
    a.grid_m_transfer = Some(vec![4, 8]);
    a.gibbs_per_task = Some(3);
    a.transfer_tasks = Some(10);
    a.runs = Some(2);
    a.threads = Some(threads);
    a
}

#[test]
fn thread_count_does_not_change_results() {
    let one = report(&small_all(1));
    let three = report(&small_all(3));
    assert!(!one.rows.is_empty());
    assert_eq!(one.rows, three.rows);
}

#[test]
fn growing_the_grid_does_not_change_existing_cells() {
    let base = report(&small_all(2));
    let mut bigger = small_all(2);
    bigger.grid_m = Some(vec![8, 12, 16]);
    bigger.runs = Some(3);
    let bigger = report(&bigger);
    for row in base.rows.iter().filter(|r| r.experiment != Experiment::E3) {
        let other = bigger.find(&row.key()).unwrap();
        // Same tasks, samples and Gibbs streams: the first 2 runs agree exactly.
        assert_eq!(
            row.values[..],
            other.values[..2],
            "{} {}",
            row.experiment,
            row.metric
        );
    }
}

#[test]
fn outputs_record_the_configuration_and_seed() {
    let r = report(&small_all(2));
    let temp = tempfile::tempdir().unwrap();
    let dir = temp.path();
    r.write(dir).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("results.json")).unwrap()).unwrap();
    assert_eq!(json["config"]["seed"], 11);
    assert_eq!(json["config"]["hyperprior"]["nu0"], 6.0);
    assert_eq!(json["config"]["classes"]["classes"][3]["name"], "c4");
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    assert!(csv.starts_with("experiment,class,n,m,metric,mean,se,runs\n"));
    assert_eq!(csv.lines().count(), r.rows.len() + 1);
    let md = std::fs::read_to_string(dir.join("results.md")).unwrap();
    assert_eq!(md, r.markdown());
    assert!(md.contains("## E1") && md.contains("## E2") && md.contains("## E3"));
}

#[test]
fn the_binary_rejects_a_bad_classes_file_naming_the_field() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("classes.json");
    let text = bmtl::benchmark::DEFAULT_CLASSES_JSON.replace(
        "\"noise_var\": 4.0 },\n    { \"name\": \"c3\"",
        "\"noise_var\": \"4\" },\n    { \"name\": \"c3\"",
    );
    assert_ne!(text, bmtl::benchmark::DEFAULT_CLASSES_JSON);
    std::fs::write(&path, text).unwrap();
    let output = std::process::Command::new(env!("CARGO_BIN_EXE_bmtl-tui"))
        .args(["reproduce", "regression", "--runs", "1", "--classes"])
        .arg(&path)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("classes[1].noise_var: expected a number, got a string"),
        "{stderr}"
    );
    assert!(output.stdout.is_empty());
}

#[test]
fn last_draw_options_make_mcmtl_the_paper_algorithm() {
    let mut config = small_all(2);
    config.experiments = vec![Experiment::E2, Experiment::E3];
    config.transfer = bmtl::inference::TransferMode::LastDraw;
    config.averaging.point = bmtl::inference::PointPartition::LastDraw;
    let r = report(&config);
    let mut compared = 0;
    for row in r.rows.iter().filter(|row| row.metric == Metric::Mcmtl) {
        let key = CellKey {
            metric: Metric::McmtlLastDraw,
            ..row.key()
        };
        assert_eq!(row.values, r.find(&key).unwrap().values, "{:?}", row.key());
        compared += 1;
    }
    assert_eq!(compared, 4 + 2);
}

#[test]
fn the_binary_merges_two_shards_into_the_whole_run() {
    let temp = tempfile::tempdir().unwrap();
    let bmtl = |args: &[&str]| {
        let output = std::process::Command::new(env!("CARGO_BIN_EXE_bmtl-tui"))
            .current_dir(temp.path())
            .args(args)
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr).into_owned();
        (output.status.code(), stderr)
    };
    let run = |extra: &[&str]| {
        let mut args = vec![
            "reproduce",
            "regression",
            "--experiment",
            "e1",
            "--runs",
            "3",
        ];
        args.extend(["--grid-n", "20", "--grid-m", "4", "--threads", "1"]);
        args.extend(extra);
        let (code, stderr) = bmtl(&args);
        assert_eq!(code, Some(0), "{stderr}");
    };
    run(&["--out", "whole"]);
    run(&["--shard", "2/2", "--out", "b"]);
    run(&["--shard", "1/2", "--out", "a"]);
    let (code, stderr) = bmtl(&["reproduce", "merge", "b", "a", "--out", "merged"]);
    assert_eq!(code, Some(0), "{stderr}");
    let read = |path: &str| std::fs::read(temp.path().join(path)).unwrap();
    assert!(read("whole/results.csv") == read("merged/results.csv"));
    let (code, stderr) = bmtl(&["reproduce", "merge", "a", "a"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("shard: need each of shards"), "{stderr}");
    std::fs::write(temp.path().join("b/results.json"), "{\n  \"rows\": 3\n}\n").unwrap();
    let (code, stderr) = bmtl(&["reproduce", "merge", "a", "b"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("b/results.json: not the results.json of a regression run"));
    assert!(stderr.contains("line 2"), "{stderr}");
}

#[test]
fn e3_runs_under_a_model_other_than_the_papers() {
    // docs/model.md §10.12: E3 under the extended model and under task noise with a diagonal
    // class covariance; with the last-draw partition and transfer both MCMTL columns are the
    // mixture over that one partition, so they agree run by run.
    let task_diag = bmtl::model::ModelSettings {
        noise_scope: bmtl::model::NoiseScope::Task,
        class_cov: bmtl::model::ClassCov::Diag,
        ..bmtl::model::ModelSettings::paper()
    };
    let mut paper = small_all(2);
    paper.experiments = vec![Experiment::E3];
    let paper = report(&paper);
    for model in [bmtl::model::ModelSettings::extended(), task_diag] {
        let mut config = small_all(2);
        config.experiments = vec![Experiment::E3];
        config.model = model;
        let r = report(&config);
        let mcmtl: Vec<_> = r
            .rows
            .iter()
            .filter(|row| row.metric == Metric::Mcmtl)
            .collect();
        assert_eq!(mcmtl.len(), 2, "{}", model.label());
        for row in &mcmtl {
            assert!(row.values.iter().all(|v| v.is_finite()), "{:?}", row.key());
        }
        let joined: Vec<f64> = r
            .rows
            .iter()
            .filter(|row| row.metric == Metric::JoinedTrueClass)
            .flat_map(|row| row.values.clone())
            .collect();
        assert!(
            !joined.is_empty() && joined.iter().all(|v| (0.0..=1.0).contains(v)),
            "{joined:?}"
        );
        // The model matters: its MCMTL transfer is not the paper model's.
        let key = mcmtl[1].key();
        assert_ne!(mcmtl[1].values, paper.find(&key).unwrap().values);

        config.transfer = bmtl::inference::TransferMode::LastDraw;
        config.averaging.point = bmtl::inference::PointPartition::LastDraw;
        let last = report(&config);
        for row in last.rows.iter().filter(|row| row.metric == Metric::Mcmtl) {
            let key = CellKey {
                metric: Metric::McmtlLastDraw,
                ..row.key()
            };
            assert_eq!(
                row.values,
                last.find(&key).unwrap().values,
                "{:?}",
                row.key()
            );
        }
    }
}
