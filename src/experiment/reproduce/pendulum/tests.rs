//! Tests of `pendulum/mod.rs`.

use super::*;
use crate::experiment::reproduce::Report;
use crate::rl::PendulumTask;
use crate::testing::temp_dir;

fn tiny(runs: usize, threads: usize) -> PendulumSettings {
    let mut settings = PendulumConfig {
        figure: Figure::All,
        runs: Some(runs),
        tasks: Some(2),
        samples: Some(vec![20, 40]),
        task_counts: Some(vec![2]),
        seed: 9,
        iterations: Some(1),
        threads: Some(threads),
        ..PendulumConfig::default()
    }
    .validate()
    .unwrap();
    settings.evaluation = EvaluationSettings {
        episodes: 2,
        max_steps: 200,
    };
    settings
}

#[test]
fn cells_that_reuse_a_larger_cells_stl_equal_cells_run_alone() {
    let mut config = tiny(1, 1);
    config.task_counts = vec![1, 2, 3];
    config.figure = Figure::Fig5c;
    let run = run_one(&config, 0).unwrap();
    let settings = run_settings(&config).unwrap();
    let all = run_tasks(&config, run.seed);
    assert_eq!(run.cells.len(), 3 * config.samples.len());
    for cell in &run.cells {
        let tasks: Vec<PendulumTask> = all[..cell.tasks]
            .iter()
            .map(|t| t.truncated(cell.samples))
            .collect();
        let alone = run_cell(&tasks, &settings, &config.evaluation, run.seed).unwrap();
        let json = |c: &CellResult| serde_json::to_string(c).unwrap();
        assert_eq!(
            json(cell),
            json(&alone),
            "M = {}, N = {}",
            cell.tasks,
            cell.samples
        );
    }
}

#[test]
fn results_do_not_depend_on_the_thread_count() {
    let one = run(&tiny(2, 1), |_, _| {}).unwrap();
    let two = run(&tiny(2, 2), |_, _| {}).unwrap();
    let cells = |r: &PendulumReport| serde_json::to_string(&r.runs).unwrap();
    assert_eq!(cells(&one), cells(&two));
    assert!(one.markdown().contains("| 40 |"));
}

#[test]
fn a_single_run_prints_no_spread_and_leaves_the_cell_empty() {
    let report = run(&tiny(1, 1), |_, _| {}).unwrap();
    let markdown = report.markdown();
    assert!(!markdown.contains("NaN"), "{markdown}");
    let rows = markdown.lines().filter(|l| l.starts_with("| 2"));
    assert!(rows.clone().count() >= 4, "{markdown}");
    assert!(rows.clone().all(|l| !l.contains('±')), "{markdown}");
    let dir = temp_dir();
    report.write(dir.path()).unwrap();
    for name in ["fig5b.csv", "fig5c.csv"] {
        let csv = std::fs::read_to_string(dir.path().join(name)).unwrap();
        assert!(!csv.contains("NaN"), "{name}: {csv}");
        // Every data line ends with an empty standard-error cell.
        assert!(
            csv.lines().skip(2).all(|l| l.ends_with(',')),
            "{name}: {csv}"
        );
    }
    let json = std::fs::read_to_string(dir.path().join("results.json")).unwrap();
    let json: serde_json::Value = serde_json::from_str(&json).unwrap();
    assert_eq!(json["config"]["seed"], 9);
    assert_eq!(json["runs"].as_array().unwrap().len(), 1);
}

/// Shards `indices` of `count` of `settings`, each round-tripped through its
/// results.json as `reproduce merge` reads it.
fn shards(settings: &PendulumSettings, indices: &[usize], count: usize) -> Vec<PendulumReport> {
    indices
        .iter()
        .map(|&index| {
            let mut settings = settings.clone();
            settings.shard = Some(Shard { index, count });
            let part = run(&settings, |_, _| {}).unwrap();
            let dir = temp_dir();
            part.write(dir.path()).unwrap();
            let text = std::fs::read_to_string(dir.path().join("results.json")).unwrap();
            serde_json::from_str(&text).unwrap()
        })
        .collect()
}

/// Asserts that `whole` and `merged` write the files `names` byte for byte (timing aside).
fn assert_same_files(whole: &PendulumReport, mut merged: PendulumReport, names: &[&str]) {
    merged.wall_seconds = whole.wall_seconds;
    let (a, b) = (temp_dir(), temp_dir());
    whole.write(a.path()).unwrap();
    merged.write(b.path()).unwrap();
    for name in names {
        let left = std::fs::read(a.path().join(name)).unwrap();
        let right = std::fs::read(b.path().join(name)).unwrap();
        assert!(left == right, "{name} differs");
    }
}

#[test]
fn three_shards_merged_are_the_single_run_byte_for_byte() {
    let whole = run(&tiny(4, 1), |_, _| {}).unwrap();
    let mut parts = shards(&tiny(4, 1), &[3, 1, 2], 3);
    assert_eq!(parts[0].runs.len(), 2, "shard 3/3 holds runs 2 and 3");
    let merged = merge(parts.clone()).unwrap();
    let files = [
        "results.json",
        "results.md",
        "fig5b.csv",
        "fig5c.csv",
        "cells.csv",
    ];
    assert_same_files(&whole, merged, &files);
    parts.pop();
    let err = merge(parts.clone()).unwrap_err().to_string();
    assert!(err.starts_with("shard: need each of shards"), "{err}");
    parts.push(parts[0].clone());
    assert!(merge(parts.clone()).is_err(), "a repeated shard");
    parts.pop();
    parts[0].config.seed += 1;
    let err = merge(parts).unwrap_err().to_string();
    assert!(err.contains("different configurations"), "{err}");
    assert!(merge(vec![whole]).is_err(), "a whole run is not a shard");
}

fn tiny_transfer(runs: usize, threads: usize) -> PendulumSettings {
    let mut settings = PendulumConfig {
        figure: Figure::Transfer,
        new_tasks: Some(2),
        new_samples: Some(vec![20, 10]),
        samples: Some(vec![40]),
        ..PendulumConfig::default()
    };
    settings.runs = Some(runs);
    settings.tasks = Some(2);
    settings.seed = 9;
    settings.iterations = Some(2);
    settings.threads = Some(threads);
    let mut settings = settings.validate().unwrap();
    settings.evaluation = EvaluationSettings {
        episodes: 2,
        max_steps: 200,
    };
    settings
}

#[test]
fn the_transfer_figure_is_thread_independent_and_its_shards_merge_byte_for_byte() {
    let one = run(&tiny_transfer(2, 1), |_, _| {}).unwrap();
    let two = run(&tiny_transfer(2, 2), |_, _| {}).unwrap();
    let runs = |r: &PendulumReport| serde_json::to_string(&r.runs).unwrap();
    assert_eq!(runs(&one), runs(&two));
    let t = one.runs[0].transfer.as_ref().unwrap();
    assert!(one.runs[0].cells.is_empty());
    assert_ne!(
        t.new_seed, one.runs[0].seed,
        "new tasks have their own seed"
    );
    assert_eq!(
        t.cells.iter().map(|c| c.new_samples).collect::<Vec<_>>(),
        [10, 20]
    );
    for c in &t.cells {
        assert!((0.0..=1.0).contains(&c.right_class), "{c:?}");
        assert!(c.right_class + c.new_class <= 1.0 + 1e-12, "{c:?}");
    }
    one.check().unwrap();
    let merged = merge(shards(&tiny_transfer(2, 1), &[2, 1], 2)).unwrap();
    merged.check().unwrap();
    assert_same_files(
        &one,
        merged,
        &["results.json", "results.md", "transfer.csv"],
    );
    let a = temp_dir();
    one.write(a.path()).unwrap();
    assert!(!a.path().join("cells.csv").exists());
    let csv = std::fs::read_to_string(a.path().join("transfer.csv")).unwrap();
    assert!(
        csv.contains("\n10,mcmtl_transfer_minus_scmtl_transfer,"),
        "{csv}"
    );
    let figures = one.figures();
    assert_eq!(figures.len(), 1);
    assert_eq!(figures[0].0, "transfer");
    assert_eq!(
        figures[0].1.legend_entries(),
        ["STL", "lspi", "SCMTL-transfer", "MCMTL-transfer"]
    );
    crate::figures::tests::assert_renders(&figures[0].1);
    let md = one.markdown();
    assert!(
        md.contains("| 20 |") && !md.contains("MCMTL classes"),
        "{md}"
    );
    let mut spoiled = one.clone();
    spoiled.runs[1].transfer = None;
    let err = spoiled.check().unwrap_err().to_string();
    assert!(err.starts_with("runs[1].transfer"), "{err}");
}

#[test]
fn defaults_are_the_paper_scale_and_quick_is_smaller() {
    let full = PendulumConfig::default().validate().unwrap();
    assert_eq!((full.runs, full.tasks, full.iterations), (100, 10, 10));
    assert_eq!(full.samples, [100, 200, 300, 400, 500]);
    assert_eq!(
        full.task_counts,
        (1..=10).map(|k| 2 * k).collect::<Vec<_>>()
    );
    assert_eq!(full.seed, 2010);
    let quick = PendulumConfig {
        quick: true,
        ..PendulumConfig::default()
    }
    .validate()
    .unwrap();
    assert!(quick.runs < full.runs);
}

#[test]
fn bad_fields_are_rejected_with_the_field_name() {
    type Spoil = fn(&mut PendulumConfig);
    let cases: [(&str, Spoil); 7] = [
        ("runs", |c| c.runs = Some(0)),
        ("samples", |c| c.samples = Some(vec![100])),
        ("task_counts", |c| c.task_counts = Some(vec![0, 2])),
        ("iterations", |c| c.iterations = Some(0)),
        ("tasks", |c| c.tasks = Some(0)),
        ("threads", |c| c.threads = Some(0)),
        ("task_classes", |c| {
            c.task_classes = Some("/nonexistent/classes.json".into())
        }),
    ];
    for (field, spoil) in cases {
        let mut config = PendulumConfig {
            quick: true,
            ..PendulumConfig::default()
        };
        spoil(&mut config);
        let err = config.validate().unwrap_err();
        assert!(
            matches!(&err, Error::Invalid(s) if s.field == field),
            "{field}: {err}"
        );
    }
}
