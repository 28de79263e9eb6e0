//! Tests of `fit.rs`.

use super::*;

fn input(json: &str) -> Result<FitData> {
    let parsed: FitInput =
        serde_json::from_str(json).map_err(|e| Error::invalid("json", e.to_string()))?;
    parsed.validate()
}

const TWO_TASKS: &str = r#"{"noise": "white", "tasks": [
        {"name": "a", "features": [[1, 0], [1, 1], [1, 2]], "targets": [0.1, 1.0, 2.1]},
        {"features": [[1, 0.5], [1, 1.5]], "targets": [0.4, 1.6]}]}"#;

#[test]
fn every_method_runs_and_names_tasks() {
    let data = input(TWO_TASKS).unwrap();
    for method in [Method::Stl, Method::Scmtl, Method::Mcmtl] {
        let out = run_fit(
            &data,
            None,
            method,
            &McmtlSettings {
                gibbs_per_task: 2,
                n_outer: 2,
                ..McmtlSettings::regression()
            },
            3,
            true,
        )
        .unwrap();
        assert_eq!(out.tasks.len(), 2);
        assert_eq!(out.tasks[1].name, "task1");
        match method {
            Method::Stl => assert_eq!(out.classes.len(), 2),
            Method::Scmtl => assert_eq!(out.classes.len(), 1),
            // The classes partition the tasks and agree with each task's label.
            Method::Mcmtl => {
                let mut members: Vec<usize> =
                    out.classes.iter().flat_map(|c| c.members.clone()).collect();
                members.sort_unstable();
                assert_eq!(members, vec![0, 1]);
                for (c, class) in out.classes.iter().enumerate() {
                    for &m in &class.members {
                        assert_eq!(out.tasks[m].class, c);
                    }
                }
            }
        }
        assert_eq!(out.gibbs_trace.is_empty(), method != Method::Mcmtl);
    }
}

#[test]
fn bad_inputs_name_the_field() {
    let cases = [
        (r#"{"noise": "white", "tasks": []}"#, "tasks"),
        (
            r#"{"noise": "white", "tasks": [{"features": [[1, 2], [1]], "targets": [1, 2]}]}"#,
            "tasks[0].features[1]",
        ),
        (
            r#"{"noise": "white", "tasks": [{"features": [[]], "targets": [1]}]}"#,
            "tasks[0].features[0]",
        ),
        (
            r#"{"noise": "white", "tasks": [{"features": [[1, 2]], "targets": [1, 2]}]}"#,
            "tasks[0].targets",
        ),
        (
            r#"{"noise": "white", "tasks": [{"features": [[1, 2]], "targets": [1]}, {"features": [[1, 2, 3]], "targets": [1]}]}"#,
            "tasks[1].features[0]",
        ),
        (
            r#"{"noise": "white", "gamma": 1.5, "tasks": [{"features": [[1]], "targets": [1]}]}"#,
            "gamma",
        ),
        (
            r#"{"noise": "lstd", "tasks": [{"features": [[1]], "targets": [1], "next_features": [[1], [2]]}]}"#,
            "tasks[0].next_features",
        ),
        (
            r#"{"noise": "white", "hyperprior": {"mu0": [0], "k0": 1, "nu0": 0, "sigma0": [[1]], "alpha0": 1, "beta0": 1}, "tasks": [{"features": [[1]], "targets": [1]}]}"#,
            "hyperprior.nu0",
        ),
        (
            r#"{"noise": "white", "hyperprior": {"mu0": [0, 0], "k0": 1, "nu0": 3, "sigma0": [[1, 0], [0, 1]], "alpha0": 1, "beta0": 1}, "tasks": [{"features": [[1]], "targets": [1]}]}"#,
            "hyperprior.mu0",
        ),
        (
            r#"{"noise": "white", "hyperprior": {"mu0": [0], "k0": 1, "nu0": 3, "sigma0": [[-1]], "alpha0": 1, "beta0": 1}, "tasks": [{"features": [[1]], "targets": [1]}]}"#,
            "hyperprior.sigma0",
        ),
    ];
    for (json, field) in cases {
        let err = input(json).unwrap_err().to_string();
        assert!(err.starts_with(field), "{json} → {err}");
    }
}

#[test]
fn lstd_transitions_are_accepted() {
    let json = r#"{"noise": "lstd", "gamma": 0.9, "tasks": [{"features": [[1, 0], [0, 1], [1, 1]],
            "next_features": [[0, 1], [1, 1], [0, 0]], "absorbing": [false, false, true], "targets": [0, 0, -1]}]}"#;
    let data = input(json).unwrap();
    let out = run_fit(
        &data,
        None,
        Method::Stl,
        &McmtlSettings::regression(),
        0,
        true,
    )
    .unwrap();
    assert!(out.tasks[0].mean.iter().all(|v| v.is_finite()));
}
