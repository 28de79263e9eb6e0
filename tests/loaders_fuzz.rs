//! Mutation tests of the three JSON loaders — `fit` data, `--config`, `replay` snapshots:
//! valid documents, mutated at random (bytes replaced, ranges cut or repeated, numbers
//! swapped for extreme ones, the end cut off), never panic and either load or fail with a
//! message that names a field or a line. Fixed seeds; a few hundred cases each, well under a
//! second in all.

use std::time::{Duration, Instant};

use bmtl::Error;
use bmtl::experiment::dashboard::config::RunConfig;
use bmtl::experiment::dashboard::snapshot::{self, SnapshotError};
use bmtl::experiment::fit::FitInput;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const CASES: usize = 400;

const FIT: &str = r#"{"noise": "lstd", "gamma": 0.9,
 "hyperprior": {"mu0": [0, 0], "k0": 1, "nu0": 2, "sigma0": [[10, 0], [0, 10]], "alpha0": 2, "beta0": 1},
 "tasks": [{"name": "a", "features": [[1, 0.5], [1, -0.2]], "targets": [0.3, -0.1],
            "next_features": [[1, 0.4], [1, 0.0]], "absorbing": [false, true]},
           {"features": [[1, 2], [0.5, 1]], "targets": [1, 2]}]}"#;

const CONFIG: &str = r#"{"scenario": "regression", "tasks": 4, "samples_per_task": 30, "tau": 3.0, "seed": 1,
 "hyperprior": {"mu0": [0, 0, 0, 0, 0, 0], "k0": 1, "nu0": 6,
   "sigma0": [[10,0,0,0,0,0],[0,10,0,0,0,0],[0,0,10,0,0,0],[0,0,0,10,0,0],[0,0,0,0,10,0],[0,0,0,0,0,10]],
   "alpha0": 2, "beta0": 1},
 "model": {"noise_scope": "task", "class_cov": "diag", "hyperprior_scale": "empirical", "split_merge": 1}}"#;

const EXTREMES: [&str; 10] = [
    "1e308",
    "-1e308",
    "1e-320",
    "0",
    "-1",
    "-0.0",
    "4294967296",
    "18446744073709551616",
    "1e400",
    "null",
];

/// One random mutation of `text`.
fn mutate(text: &str, rng: &mut ChaCha8Rng) -> String {
    let mut bytes = text.as_bytes().to_vec();
    let n = bytes.len();
    let at = rng.random_range(0..n);
    match rng.random_range(0..5) {
        0 => {
            let pool = br#"{}[]",:0123456789eE.-+ntfalsu\ x"#;
            bytes[at] = pool[rng.random_range(0..pool.len())];
        }
        1 => {
            let end = (at + rng.random_range(1..20)).min(n);
            bytes.drain(at..end);
        }
        2 => {
            let end = (at + rng.random_range(1..40)).min(n);
            let piece = bytes[at..end].to_vec();
            bytes.splice(at..at, piece);
        }
        3 => bytes.truncate(at),
        _ => {
            // Swap the number starting at or after `at` for an extreme one.
            if let Some(start) = (at..n).find(|&i| bytes[i].is_ascii_digit()) {
                let end = (start..n)
                    .find(|&i| !matches!(bytes[i], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+'))
                    .unwrap_or(n);
                let value = EXTREMES[rng.random_range(0..EXTREMES.len())];
                bytes.splice(start..end, value.bytes());
            }
        }
    }
    String::from_utf8_lossy(&bytes).into_owned()
}

/// `text` and `CASES` mutations of it (one to three changes each).
fn documents(text: &str, seed: u64) -> Vec<String> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut out = vec![text.to_string()];
    for _ in 0..CASES {
        let mut doc = text.to_string();
        for _ in 0..rng.random_range(1..=3) {
            doc = mutate(&doc, &mut rng);
        }
        out.push(doc);
    }
    out
}

/// An input error must name a field (a non-empty `field`, no stray newline).
fn assert_names_a_field(error: &Error, doc: &str) {
    match error {
        Error::Invalid(e) => assert!(
            !e.field.is_empty() && !e.problem.is_empty() && !e.problem.contains('\n'),
            "{e:?} for {doc}"
        ),
        other => panic!("not an input error: {other:?} for {doc}"),
    }
}

#[test]
fn mutated_fit_data_loads_or_names_a_field() {
    let started = Instant::now();
    let mut loaded = 0;
    for doc in documents(FIT, 1) {
        match serde_json::from_str::<FitInput>(&doc) {
            Ok(input) => match input.validate() {
                Ok(_) => loaded += 1,
                Err(e) => assert_names_a_field(&e, &doc),
            },
            Err(e) => assert!(e.line() >= 1, "{e} for {doc}"),
        }
    }
    assert!(loaded >= 1, "the unmutated document loads");
    assert!(started.elapsed() < Duration::from_secs(10));
}

#[test]
fn mutated_configs_load_or_name_a_field() {
    let started = Instant::now();
    let mut loaded = 0;
    for doc in documents(CONFIG, 2) {
        match RunConfig::from_json(&doc, "--config f").and_then(|c| c.validate()) {
            Ok(_) => loaded += 1,
            Err(e) => assert_names_a_field(&e, &doc),
        }
    }
    assert!(loaded >= 1, "the unmutated document loads");
    assert!(started.elapsed() < Duration::from_secs(10));
}

#[test]
fn mutated_snapshots_load_or_name_a_field_or_line() {
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_bmtl-tui"))
        .args([
            "--headless",
            "--scenario",
            "regression",
            "--tasks",
            "3",
            "--samples",
            "10",
        ])
        .arg("--out-dir")
        .arg(dir.path())
        .stdin(std::process::Stdio::null())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let exported = dir.path().join("bmtl-snapshot-0-1.json");
    let text = std::fs::read_to_string(&exported).unwrap();
    // Keep the document small: the trace's first rows are enough to mutate.
    let mut value: serde_json::Value = serde_json::from_str(&text).unwrap();
    value["gibbs_trace"].as_array_mut().unwrap().truncate(3);
    let text = serde_json::to_string_pretty(&value).unwrap();
    let started = Instant::now();
    let mut loaded = 0;
    let path = dir.path().join("mutated.json");
    std::fs::write(&path, &text).unwrap();
    if let Err(e) = snapshot::load(&path) {
        panic!("the exported snapshot does not load: {e}");
    }
    for doc in documents(&text, 3) {
        std::fs::write(&path, &doc).unwrap();
        match snapshot::load(&path) {
            Ok(s) => {
                s.check().unwrap();
                loaded += 1;
            }
            Err(SnapshotError::Malformed { line, .. }) => assert!(line >= 1, "{doc}"),
            Err(SnapshotError::Invalid { field, .. }) => assert!(!field.is_empty(), "{doc}"),
            Err(SnapshotError::WrongVersion { .. }) => {}
            Err(e @ SnapshotError::Io { .. }) => panic!("{e} for {doc}"),
        }
    }
    assert!(loaded >= 1, "the unmutated document loads");
    assert!(started.elapsed() < Duration::from_secs(20));
}
