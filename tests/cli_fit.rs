//! End-to-end tests of `bmtl-tui fit`: JSON in, JSON out, and every bad-input case gets a
//! one-line error naming the field on stderr, exit code 2 and nothing on stdout.

use std::io::Write;
use std::process::{Command, Output, Stdio};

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

const TASKS: &str = r#"{"noise": "white", "tasks": [
  {"name": "a", "features": [[1, 0], [1, 1], [1, 2]], "targets": [0.1, 1.0, 2.1]},
  {"name": "b", "features": [[1, 0.5], [1, 1.5]], "targets": [0.4, 1.6]},
  {"name": "c", "features": [[1, -1], [1, 0]], "targets": [-5.0, -4.1]}]}"#;

#[test]
fn fit_writes_json_for_every_method() {
    for method in ["stl", "scmtl", "mcmtl"] {
        let out = run(
            &[
                "fit",
                "--data",
                "-",
                "--method",
                method,
                "--gibbs-per-task",
                "3",
                "--outer",
                "2",
            ],
            TASKS,
        );
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
        assert_eq!(v["method"], method);
        assert_eq!(v["seed"], 0);
        assert_eq!(v["tasks"].as_array().unwrap().len(), 3);
        assert_eq!(v["tasks"][1]["name"], "b");
        assert!(
            v["objective"].is_f64() && v["em_iterations"].is_u64() && v["converged"].is_boolean()
        );
        assert_eq!(v.get("gibbs_trace").is_some(), method == "mcmtl");
    }
}

#[test]
fn same_seed_same_output() {
    let args = ["fit", "--data", "-", "--seed", "9", "--gibbs-per-task", "5"];
    assert_eq!(run(&args, TASKS).stdout, run(&args, TASKS).stdout);
}

fn assert_bad(args: &[&str], stdin: &str, needle: &str) {
    let out = run(args, stdin);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    assert!(out.stdout.is_empty(), "stdout not empty for {args:?}");
    assert!(err.contains(needle), "{args:?}: {err:?} lacks {needle:?}");
}

#[test]
fn bad_input_is_rejected_with_the_field_named() {
    let fit = ["fit", "--data", "-"];
    assert_bad(&fit, "{\"noise\": \"white\",\n \"tasks\": [}", "line 2");
    assert_bad(
        &fit,
        r#"{"noise": "white", "tasks": [{"features": [[1, 2], [3]], "targets": [1, 2]}]}"#,
        "tasks[0].features[1]",
    );
    assert_bad(
        &fit,
        r#"{"noise": "white", "tasks": [{"features": [], "targets": []}]}"#,
        "tasks[0].features",
    );
    assert_bad(
        &fit,
        r#"{"noise": "white", "tasks": [{"features": [[1, NaN]], "targets": [1]}]}"#,
        "line 1",
    );
    assert_bad(
        &fit,
        r#"{"noise": "white", "tasks": [{"features": [[1, 1e999]], "targets": [1]}]}"#,
        "line 1",
    );
    assert_bad(
        &fit,
        r#"{"noise": "white", "tasks": [{"features": [[1]], "targets": [1]}, {"features": [[1, 2]], "targets": [1]}]}"#,
        "tasks[1].features[0]",
    );
    assert_bad(&fit, r#"{"noise": "pink", "tasks": []}"#, "unknown variant");
    let prior = |nu0: &str, sigma0: &str| {
        format!(
            r#"{{"noise": "white", "hyperprior": {{"mu0": [0, 0], "k0": 1, "nu0": {nu0}, "sigma0": {sigma0}, "alpha0": 2, "beta0": 1}}, "tasks": [{{"features": [[1, 2]], "targets": [1]}}]}}"#
        )
    };
    assert_bad(&fit, &prior("1", "[[1, 0], [0, 1]]"), "hyperprior.nu0");
    assert_bad(&fit, &prior("3", "[[1, 2], [2, 1]]"), "hyperprior.sigma0");
    assert_bad(&["fit", "--data", "-", "--tau", "0"], TASKS, "--tau");
    assert_bad(&["fit", "--data", "-", "--tau", "-1"], TASKS, "--tau");
    assert_bad(
        &["fit", "--data", "-", "--method", "magic"],
        TASKS,
        "--method",
    );
    assert_bad(
        &["fit", "--data", "/nonexistent/tasks.json"],
        "",
        "/nonexistent/tasks.json",
    );
}

#[test]
fn last_draw_partition_reproduces_the_paper_algorithm_bit_for_bit() {
    let data = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/data/six_tasks.json");
    let common = [
        "fit",
        "--data",
        data,
        "--seed",
        "3",
        "--gibbs-per-task",
        "5",
        "--outer",
        "3",
    ];
    let last: Vec<&str> = common
        .iter()
        .copied()
        .chain(["--partition", "last-draw"])
        .collect();
    let out = run(&last, "");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    // Golden values: the same command without `--partition` by the build before kept draws
    // existed (commit e84d209), whose MCMTL always returned the last draw. Equal to rounding:
    // since then the posterior covariance's upper triangle is the mirror of its lower one
    // rather than the average of two solves (docs/model.md §3.1), which moves the last bits
    // (here 5e-16 relative); a different chain or partition would move them by far more.
    let close = |got: &serde_json::Value, want: f64| {
        let got = got.as_f64().unwrap();
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} vs {want}");
    };
    close(&v["tasks"][0]["mean"][0], 0.0056386925775897805);
    close(&v["tasks"][0]["mean"][1], 1.8892968900938498);
    close(&v["gibbs_trace"][89]["log_joint"], -2.3318181943913663);
    assert_eq!(v["partition"]["rule"], "last-draw");
    // The default point partition comes from the same chain and reports its kept draws.
    let binder = run(&common, "");
    let b: serde_json::Value = serde_json::from_slice(&binder.stdout).unwrap();
    assert_eq!(b["gibbs_trace"], v["gibbs_trace"]);
    assert_eq!(b["partition"]["rule"], "binder");
    assert_eq!(b["partition"]["kept_draws"], 15);
    assert_eq!(b["partition"]["thin_used"], 1);
    let p = b["co_clustering"].as_array().unwrap();
    assert_eq!(p.len(), 6);
    assert_eq!(p[2][2], 1.0);
}

#[test]
fn co_clustering_is_omitted_above_1000_tasks() {
    // 1 001 tasks of two classes, three exact samples each (deterministic, no noise).
    let tasks: Vec<serde_json::Value> = (0..1001)
        .map(|t| {
            let (a, b) = if t % 2 == 0 { (1.0, -1.0) } else { (4.0, 1.0) };
            let xs = [-0.5, 0.1 * (t % 7) as f64, 0.8];
            serde_json::json!({
                "features": xs.iter().map(|&x| [1.0, x]).collect::<Vec<_>>(),
                "targets": xs.iter().map(|&x| a + b * x).collect::<Vec<_>>(),
            })
        })
        .collect();
    let data = serde_json::json!({"noise": "white", "tasks": tasks}).to_string();
    let args = [
        "fit",
        "--data",
        "-",
        "--gibbs-per-task",
        "1",
        "--outer",
        "1",
    ];
    let out = run(&args, &data);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert!(v.get("co_clustering").is_none());
    assert_eq!(v["partition"]["labels"].as_array().unwrap().len(), 1001);
    assert!(v["partition"]["thin_used"].as_u64().unwrap() >= 1);
}

#[test]
fn bad_kept_draw_flags_are_rejected_naming_the_flag() {
    assert_bad(
        &["fit", "--data", "-", "--burn-in", "1"],
        TASKS,
        "--burn-in: 1 must be in [0, 1)",
    );
    assert_bad(
        &["fit", "--data", "-", "--thin", "0"],
        TASKS,
        "--thin: must be ≥ 1",
    );
}

/// `tasks` tasks of `d` features and one sample each.
fn wide_tasks(tasks: usize, d: usize) -> String {
    let task = |m: usize| {
        let row: Vec<String> = (0..d)
            .map(|j| format!("{}", ((j + m) % 7) as f64 / 7.0))
            .collect();
        format!(r#"{{"features": [[{}]], "targets": [{m}]}}"#, row.join(","))
    };
    let tasks: Vec<String> = (0..tasks).map(task).collect();
    format!(r#"{{"noise": "white", "tasks": [{}]}}"#, tasks.join(","))
}

#[test]
fn covariances_beyond_the_output_limit_are_refused_before_fitting() {
    // 8 tasks of d = 1000 under STL: up to 16 000 000 covariance entries.
    let started = std::time::Instant::now();
    let out = run(
        &["fit", "--data", "-", "--method", "stl"],
        &wide_tasks(8, 1000),
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(out.stdout.is_empty());
    assert_eq!(stderr.lines().count(), 1, "{stderr}");
    assert!(
        stderr.starts_with("error: --data -:")
            && stderr.contains("16000000")
            && stderr.contains("--no-covariances"),
        "{stderr}"
    );
    assert!(started.elapsed() < std::time::Duration::from_secs(10));
}

#[test]
fn no_covariances_writes_the_means_only() {
    let args = ["fit", "--data", "-", "--method", "scmtl"];
    let full = run(&args, TASKS);
    let means = run(&[&args[..], &["--no-covariances"]].concat(), TASKS);
    assert!(full.status.success() && means.status.success());
    let full: serde_json::Value = serde_json::from_slice(&full.stdout).unwrap();
    let mut means: serde_json::Value = serde_json::from_slice(&means.stdout).unwrap();
    assert!(means["tasks"][0].get("cov").is_none() && means["classes"][0].get("sigma").is_none());
    // Apart from the omitted keys, the output is the full one.
    for (m, task) in means["tasks"]
        .as_array_mut()
        .unwrap()
        .iter_mut()
        .enumerate()
    {
        task["cov"] = full["tasks"][m]["cov"].clone();
    }
    means["classes"][0]["sigma"] = full["classes"][0]["sigma"].clone();
    assert_eq!(means, full);
}

#[test]
fn huge_features_and_targets_get_a_warning() {
    // Exits 0 with an objective of −2.4e285 (the weight, 1, is right).
    let tasks = r#"{"noise": "white", "tasks": [
      {"features": [[1e150], [2e150]], "targets": [1e150, 2e150]}]}"#;
    let out = run(&["fit", "--data", "-", "--method", "stl"], tasks);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stderr}");
    assert!(
        stderr.starts_with("warning: --data -: features or targets reach 2e150")
            && stderr.contains("rescale"),
        "{stderr}"
    );
    let normal = run(&["fit", "--data", "-", "--method", "stl"], TASKS);
    assert!(normal.stderr.is_empty());
}

#[test]
fn a_tiny_prior_is_named_as_the_cause_of_a_failed_factorisation() {
    let tasks = r#"{"noise": "white", "hyperprior": {"mu0": [0, 0], "k0": 1e-300, "nu0": 2,
      "sigma0": [[1e-300, 0], [0, 1e-300]], "alpha0": 1e-300, "beta0": 1e-300},
      "tasks": [{"features": [[1, 0], [1, 1]], "targets": [0.5, 1.0]},
                {"features": [[1, 2], [1, 3]], "targets": [2.0, 3.5]}]}"#;
    let out = run(&["fit", "--data", "-", "--method", "scmtl"], tasks);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("hyperprior.k0 = 1e-300") && !stderr.contains("targets"),
        "{stderr}"
    );
}

/// Writes `text` to a fresh file under the system's temporary directory and returns its path.
fn temp_file(name: &str, text: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("bmtl-cli-fit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    path
}

const NEW_TASKS: &str = r#"{"noise": "white", "tasks": [
  {"name": "n1", "features": [[1, 0], [1, 1]], "targets": [0.2, 1.1]},
  {"features": [[1, -1], [1, 0.5]], "targets": [-5.1, -4.4]}]}"#;

#[test]
fn new_tasks_get_class_probabilities_and_transferred_weights() {
    let new = temp_file("new.json", NEW_TASKS);
    let new = new.to_str().unwrap();
    for model in ["paper", "extended"] {
        for method in ["scmtl", "mcmtl"] {
            let args = [
                "fit",
                "--data",
                "-",
                "--new",
                new,
                "--method",
                method,
                "--model",
                model,
                "--gibbs-per-task",
                "3",
                "--outer",
                "2",
            ];
            let out = run(&args, TASKS);
            let err = String::from_utf8_lossy(&out.stderr);
            assert!(out.status.success(), "{method} {model}: {err}");
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            let tasks = v["new_tasks"].as_array().unwrap();
            assert_eq!(tasks.len(), 2);
            assert_eq!(
                (tasks[0]["name"].as_str(), tasks[1]["name"].as_str()),
                (Some("n1"), Some("task1"))
            );
            for t in tasks {
                for key in ["stl", "transferred"] {
                    assert_eq!(t[key]["mean"].as_array().unwrap().len(), 2);
                    assert_eq!(t[key]["cov"].as_array().unwrap().len(), 2);
                }
                let total: f64 = t["classes"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|c| c["probability"].as_f64().unwrap())
                    .sum();
                assert!((total - 1.0).abs() < 1e-9, "{method} {model}: {total}");
            }
            // Without --new the output has no new_tasks, and the fit itself is the same.
            let plain = run(
                &args[..3]
                    .iter()
                    .chain(&args[5..])
                    .copied()
                    .collect::<Vec<_>>(),
                TASKS,
            );
            let p: serde_json::Value = serde_json::from_slice(&plain.stdout).unwrap();
            assert!(p.get("new_tasks").is_none());
            assert_eq!(p["tasks"], v["tasks"]);
        }
    }
}

#[test]
fn bad_new_tasks_are_rejected_naming_the_field() {
    let wide = temp_file(
        "wide.json",
        r#"{"noise": "white", "tasks": [{"features": [[1, 0, 2]], "targets": [1]}]}"#,
    );
    let empty = temp_file("empty.json", r#"{"noise": "white", "tasks": []}"#);
    let good = temp_file("good.json", NEW_TASKS);
    let fit = |path: &std::path::Path, method: &str| {
        vec![
            "fit".to_string(),
            "--data".into(),
            "-".into(),
            "--new".into(),
            path.to_str().unwrap().to_string(),
            "--method".into(),
            method.into(),
        ]
    };
    let check = |args: Vec<String>, needle: &str| {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        assert_bad(&args, TASKS, needle);
        let out = run(&args, TASKS);
        assert_eq!(
            String::from_utf8_lossy(&out.stderr).trim().lines().count(),
            1
        );
    };
    check(fit(&wide, "mcmtl"), "tasks[0].features[0]");
    check(fit(&empty, "scmtl"), "tasks");
    check(fit(&good, "stl"), "--method stl");
    let mut pooled = fit(&good, "mcmtl");
    pooled.extend(["--class-means".into(), "pooled".into()]);
    check(pooled, "model.class_means");
}
