//! Tests of `regression/mod.rs`.

use super::*;
use crate::experiment::reproduce::{AnyReport, Report};
use crate::testing::temp_dir;

#[test]
fn defaults_are_the_paper_scale_and_quick_is_smaller() {
    let full = RegressionConfig::default().validate().unwrap();
    assert_eq!(full.runs, 100);
    assert_eq!(full.grid_n, [20, 30, 40, 60, 100]);
    assert_eq!(full.grid_m, [20, 40, 60, 80, 100]);
    assert_eq!(full.mcmtl.gibbs_per_task, 100);
    assert_eq!(full.hyperprior.nu0, 6.0);
    assert_eq!(full.seed, 2010);
    let quick = RegressionConfig {
        quick: true,
        grid_n: Some(vec![30, 20, 20]),
        experiments: vec![Experiment::E2, Experiment::E1, Experiment::E2],
        ..RegressionConfig::default()
    }
    .validate()
    .unwrap();
    assert!(quick.runs < full.runs);
    assert_eq!(quick.grid_n, [20, 30]);
    assert_eq!(quick.experiments, [Experiment::E1, Experiment::E2]);
}

#[test]
fn bad_fields_are_rejected_with_the_field_name() {
    type Spoil = fn(&mut RegressionConfig);
    let cases: [(&str, Spoil); 8] = [
        ("runs", |c| c.runs = Some(0)),
        ("grid_m", |c| c.grid_m = Some(vec![0, 20])),
        ("threads", |c| c.threads = Some(0)),
        ("transfer_tasks", |c| c.transfer_tasks = Some(0)),
        ("gibbs_per_task", |c| c.gibbs_per_task = Some(0)),
        ("experiments", |c| c.experiments.clear()),
        ("shard", |c| {
            c.shard = Some(Shard {
                index: 1,
                count: 101,
            })
        }),
        ("classes", |c| {
            c.classes = Some("/nonexistent/classes.json".into())
        }),
    ];
    for (field, spoil) in cases {
        let mut config = RegressionConfig::default();
        spoil(&mut config);
        let err = config.validate().unwrap_err();
        assert!(
            matches!(&err, Error::Invalid(s) if s.field == field),
            "{field}: {err}"
        );
    }
}

#[test]
fn a_bad_classes_file_is_rejected_naming_the_field() {
    let dir = temp_dir();
    let path = dir.path().join("bad.json");
    let text = crate::benchmark::DEFAULT_CLASSES_JSON
        .replace("[5, -20, 0, 0, -10, 20]", "[5, -20, 0, 0, -10]");
    std::fs::write(&path, text).unwrap();
    let err = RegressionConfig {
        classes: Some(path),
        ..RegressionConfig::default()
    }
    .validate()
    .unwrap_err();
    assert!(
        err.to_string()
            .ends_with("classes[3].mean: expected 6 numbers, got 5"),
        "{err}"
    );
}

/// Every experiment on a grid of one cell each, small enough for a debug build.
fn tiny(shard: Option<Shard>) -> RegressionSettings {
    RegressionConfig {
        runs: Some(4),
        grid_n: Some(vec![20]),
        grid_m: Some(vec![4]),
        grid_m_transfer: Some(vec![4]),
        transfer_tasks: Some(2),
        gibbs_per_task: Some(2),
        threads: Some(1),
        seed: 3,
        shard,
        ..RegressionConfig::default()
    }
    .validate()
    .unwrap()
}

/// Runs shard `index` of `count` and reads it back from its results.json.
fn shard_through_json(index: usize, count: usize) -> RegressionReport {
    let part = run(&tiny(Some(Shard { index, count })), |_, _| {}).unwrap();
    let dir = temp_dir();
    part.write(dir.path()).unwrap();
    match AnyReport::read(&dir.path().join("results.json")).unwrap() {
        AnyReport::Regression(report) => *report,
        other => panic!("read back as {}", other.kind()),
    }
}

#[test]
fn three_shards_merged_are_the_single_run_byte_for_byte() {
    let whole = run(&tiny(None), |_, _| {}).unwrap();
    let mut parts: Vec<RegressionReport> =
        [3, 1, 2].map(|index| shard_through_json(index, 3)).into();
    assert_eq!(parts[1].rows[0].values.len(), 1, "shard 1/3 holds run 0");
    for part in &parts {
        // Runs are seeded by their index: a shard's values are the single run's.
        let runs = part.config.run_indices();
        assert_eq!(part.rows.len(), whole.rows.len());
        for (row, all) in part.rows.iter().zip(&whole.rows) {
            assert_eq!(row.values, all.values[runs.clone()], "{:?}", row.key());
        }
    }
    let mut merged = merge(parts.clone()).unwrap();
    merged.wall_seconds = whole.wall_seconds;
    let (a, b) = (temp_dir(), temp_dir());
    whole.write(a.path()).unwrap();
    merged.write(b.path()).unwrap();
    let names = |dir: &std::path::Path| {
        let mut names: Vec<_> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name())
            .collect();
        names.sort();
        names
    };
    let files = names(a.path());
    assert_eq!(files, names(b.path()));
    // results.json, .csv and .md, manifest.json, and five figures as SVG and PNG.
    assert_eq!(files.len(), 4 + 2 * 5, "{files:?}");
    for name in files {
        let left = std::fs::read(a.path().join(&name)).unwrap();
        let right = std::fs::read(b.path().join(&name)).unwrap();
        assert!(left == right, "{name:?} differs");
    }
    parts[0].rows[0].values.pop();
    let err = merge(parts.clone()).unwrap_err().to_string();
    assert!(
        err.starts_with("shard: shard 3/3 does not hold 2 values"),
        "{err}"
    );
}

#[test]
fn shards_that_do_not_add_up_are_not_merged() {
    let report = |shard| RegressionReport::new(&tiny(shard), &[], 1.0);
    let shard = |index| report(Some(Shard { index, count: 3 }));
    let err = |parts| merge(parts).unwrap_err().to_string();
    let missing = err(vec![shard(1), shard(3)]);
    assert!(
        missing.starts_with("shard: need each of shards"),
        "{missing}"
    );
    let repeated = err(vec![shard(1), shard(2), shard(2), shard(3)]);
    assert!(repeated.ends_with("got 1/3, 2/3, 2/3, 3/3"), "{repeated}");
    let mut other = shard(2);
    other.config.seed += 1;
    assert!(err(vec![shard(1), other, shard(3)]).contains("different configurations"));
    assert!(err(vec![report(None)]).contains("not a shard"));
    assert!(err(vec![]).contains("nothing to merge"));
    let mut threads = shard(2);
    threads.config.threads += 1;
    assert!(
        merge(vec![shard(1), threads, shard(3)]).is_ok(),
        "threads may differ"
    );
}

#[test]
fn jobs_cover_every_experiment_run_and_n() {
    let settings = RegressionConfig {
        runs: Some(3),
        grid_n: Some(vec![20, 40]),
        grid_m: Some(vec![5]),
        grid_m_transfer: Some(vec![4]),
        ..RegressionConfig::default()
    }
    .validate()
    .unwrap();
    // E1: 4 classes × 3 runs × 2 N; E2: 3 runs × 2 N; E3: 3 runs.
    assert_eq!(settings.jobs().len(), 24 + 6 + 3);
    let last = RegressionSettings {
        shard: Some(Shard { index: 2, count: 2 }),
        ..settings
    };
    // Shard 2/2 of 3 runs: runs 1 and 2 only.
    assert_eq!(last.jobs().len(), 16 + 4 + 2);
    assert!(last.jobs().iter().all(|job| match *job {
        Job::OneClass { run, .. } | Job::FourClasses { run, .. } | Job::Transfer { run } =>
            run >= 1,
    }));
}
