//! Property tests (proptest) of the three JSON loaders — `fit` data, `--config`, `replay`
//! snapshots — from the bytes on: arbitrary JSON documents and valid documents mutated
//! (a node replaced by an arbitrary value, a number by an extreme one, a node removed, an
//! array grown to thousands of entries; then bytes replaced, cut, repeated, the end cut off)
//! never panic, end within a time bound, and either load or fail with an input error that
//! names a field or a line (the CLI's exit code 2). A snapshot that loads is also drawn, as
//! `replay` would. Fixed seeds, no persisted failures (proptest prints the minimal failing
//! input); a few seconds in all.

use std::sync::OnceLock;
use std::sync::mpsc;
use std::time::Duration;

use bmtl::Error;
use bmtl::dashboard::config::RunConfig;
use bmtl::dashboard::headless::run_headless;
use bmtl::dashboard::jobs::job_for;
use bmtl::dashboard::snapshot::{self, SnapshotError};
use bmtl::experiment::files::read_json_text;
use bmtl::experiment::fit::FitInput;
use bmtl::ui::app::{App, Message, Mode};
use proptest::prelude::*;
use proptest::sample::Index;
use proptest::test_runner::RngSeed;
use serde_json::Value;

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

/// The most one document may take to load (and, for a snapshot, to draw): far above the
/// milliseconds each takes, far below a hang.
const TIME_BOUND: Duration = Duration::from_secs(10);

/// `cases` cases from a fixed seed, nothing written into the source tree.
fn config(cases: u32) -> ProptestConfig {
    ProptestConfig {
        cases,
        failure_persistence: None,
        rng_seed: RngSeed::Fixed(13),
        ..ProptestConfig::default()
    }
}

/// Field names of the three documents, so that arbitrary objects reach the loaders' fields.
const KEYS: [&str; 32] = [
    "noise",
    "gamma",
    "hyperprior",
    "mu0",
    "k0",
    "nu0",
    "sigma0",
    "alpha0",
    "beta0",
    "tasks",
    "name",
    "features",
    "targets",
    "next_features",
    "absorbing",
    "scenario",
    "samples_per_task",
    "tau",
    "seed",
    "model",
    "noise_scope",
    "class_cov",
    "split_merge",
    "schema_version",
    "config",
    "progress",
    "state",
    "classes",
    "members",
    "gibbs_trace",
    "log_joint",
    "history",
];

/// Numbers (and stand-ins for numbers) at the edges: the largest, the smallest subnormal,
/// −0, integers beyond u32 and i64, strings a careless parser would read as NaN or ∞.
fn extreme() -> impl Strategy<Value = Value> {
    prop::sample::select(vec![
        serde_json::json!(1e308),
        serde_json::json!(-1e308),
        serde_json::json!(5e-324),
        serde_json::json!(-0.0),
        serde_json::json!(0),
        serde_json::json!(-1),
        serde_json::json!(4_294_967_296_u64),
        serde_json::json!(u64::MAX),
        serde_json::json!(i64::MIN),
        serde_json::json!(1e12 * 1.5),
        serde_json::json!("NaN"),
        serde_json::json!("inf"),
        serde_json::json!(null),
    ])
}

/// Any JSON value: scalars (extreme ones among them) nested up to four levels in arrays and
/// objects whose keys are mostly the loaders' field names.
fn arbitrary_json() -> impl Strategy<Value = Value> {
    let leaf = prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::Bool),
        any::<i64>().prop_map(Value::from),
        any::<f64>()
            .prop_map(|v| serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)),
        extreme(),
        "[a-z0-9_]{0,8}".prop_map(Value::String),
        prop::sample::select(vec![
            "white",
            "lstd",
            "regression",
            "pendulum",
            "task",
            "diag"
        ])
        .prop_map(|s| Value::String(s.into())),
    ];
    let key = prop_oneof![
        3 => prop::sample::select(KEYS.to_vec()).prop_map(String::from),
        1 => "[a-z_]{1,10}",
    ];
    leaf.prop_recursive(4, 64, 8, move |inner| {
        prop_oneof![
            prop::collection::vec(inner.clone(), 0..8).prop_map(Value::Array),
            prop::collection::btree_map(key.clone(), inner, 0..8)
                .prop_map(|map| Value::Object(map.into_iter().collect())),
        ]
    })
}

/// A change to a document's structure; `at` picks the node among those it applies to.
#[derive(Debug, Clone)]
enum Edit {
    /// Any node becomes an arbitrary value.
    Replace(Index, Value),
    /// A number becomes an extreme one.
    Extreme(Index, Value),
    /// An entry of an array or object is removed.
    Remove(Index, Index),
    /// An array is grown to `n` entries by repeating its own.
    Grow(Index, usize),
}

fn edit() -> impl Strategy<Value = Edit> {
    prop_oneof![
        (any::<Index>(), arbitrary_json()).prop_map(|(at, v)| Edit::Replace(at, v)),
        (any::<Index>(), extreme()).prop_map(|(at, v)| Edit::Extreme(at, v)),
        (any::<Index>(), any::<Index>()).prop_map(|(at, which)| Edit::Remove(at, which)),
        (any::<Index>(), 100..5_000usize).prop_map(|(at, n)| Edit::Grow(at, n)),
    ]
}

/// A change to a document's bytes; `at` picks the position.
#[derive(Debug, Clone)]
enum ByteEdit {
    /// One byte becomes `byte` (any byte: not UTF-8, control bytes).
    Set(Index, u8),
    /// Up to `len` bytes are cut out.
    Delete(Index, usize),
    /// Up to `len` bytes are repeated in place.
    Repeat(Index, usize),
    /// The document ends here.
    Truncate(Index),
    /// The number at or after the position becomes `text` (beyond f64: `1e400`, `-0`, `NaN`).
    Number(Index, &'static str),
}

fn byte_edit() -> impl Strategy<Value = ByteEdit> {
    prop_oneof![
        (any::<Index>(), any::<u8>()).prop_map(|(at, b)| ByteEdit::Set(at, b)),
        (any::<Index>(), 1..20usize).prop_map(|(at, n)| ByteEdit::Delete(at, n)),
        (any::<Index>(), 1..40usize).prop_map(|(at, n)| ByteEdit::Repeat(at, n)),
        any::<Index>().prop_map(ByteEdit::Truncate),
        (
            any::<Index>(),
            prop::sample::select(vec![
                "1e400", "-1e400", "-0", "NaN", "Infinity", "1e-400", "0x10"
            ])
        )
            .prop_map(|(at, text)| ByteEdit::Number(at, text)),
    ]
}

/// Applies `change` to the `at`-th node (pre-order) for which `wanted` holds, if any.
fn change_node(
    value: &mut Value,
    at: &Index,
    wanted: fn(&Value) -> bool,
    change: impl FnOnce(&mut Value),
) {
    fn count(v: &Value, wanted: fn(&Value) -> bool) -> usize {
        let inner = match v {
            Value::Array(a) => a.iter().map(|x| count(x, wanted)).sum(),
            Value::Object(o) => o.values().map(|x| count(x, wanted)).sum(),
            _ => 0,
        };
        usize::from(wanted(v)) + inner
    }
    fn nth<'v>(
        v: &'v mut Value,
        wanted: fn(&Value) -> bool,
        k: &mut usize,
    ) -> Option<&'v mut Value> {
        if wanted(v) {
            if *k == 0 {
                return Some(v);
            }
            *k -= 1;
        }
        match v {
            Value::Array(a) => a.iter_mut().find_map(|x| nth(x, wanted, k)),
            Value::Object(o) => o.values_mut().find_map(|x| nth(x, wanted, k)),
            _ => None,
        }
    }
    let n = count(value, wanted);
    if n > 0
        && let Some(node) = nth(value, wanted, &mut at.index(n))
    {
        change(node);
    }
}

fn apply(value: &mut Value, edit: Edit) {
    match edit {
        Edit::Replace(at, new) => change_node(value, &at, |_| true, |v| *v = new),
        Edit::Extreme(at, new) => change_node(value, &at, Value::is_number, |v| *v = new),
        Edit::Remove(at, which) => change_node(
            value,
            &at,
            |v| {
                matches!(v, Value::Array(a) if !a.is_empty())
                    || matches!(v, Value::Object(o) if !o.is_empty())
            },
            |v| match v {
                Value::Array(a) => {
                    a.remove(which.index(a.len()));
                }
                Value::Object(o) => {
                    if let Some(key) = o.keys().nth(which.index(o.len())).cloned() {
                        o.remove(&key);
                    }
                }
                _ => {}
            },
        ),
        Edit::Grow(at, n) => change_node(
            value,
            &at,
            |v| matches!(v, Value::Array(a) if !a.is_empty()),
            |v| {
                if let Value::Array(a) = v {
                    let own = a.clone();
                    a.extend(
                        own.iter()
                            .cycle()
                            .take(n.saturating_sub(own.len()))
                            .cloned(),
                    );
                }
            },
        ),
    }
}

fn apply_bytes(bytes: &mut Vec<u8>, edit: ByteEdit) {
    let n = bytes.len();
    if n == 0 {
        return;
    }
    match edit {
        ByteEdit::Set(at, byte) => bytes[at.index(n)] = byte,
        ByteEdit::Delete(at, len) => {
            let at = at.index(n);
            bytes.drain(at..(at + len).min(n));
        }
        ByteEdit::Repeat(at, len) => {
            let at = at.index(n);
            let piece = bytes[at..(at + len).min(n)].to_vec();
            bytes.splice(at..at, piece);
        }
        ByteEdit::Truncate(at) => bytes.truncate(at.index(n)),
        ByteEdit::Number(at, text) => {
            let at = at.index(n);
            if let Some(start) = (at..n).find(|&i| bytes[i].is_ascii_digit()) {
                let end = (start..n)
                    .find(|&i| !matches!(bytes[i], b'0'..=b'9' | b'.' | b'e' | b'E' | b'-' | b'+'))
                    .unwrap_or(n);
                bytes.splice(start..end, text.bytes());
            }
        }
    }
}

/// `valid` with up to three structural edits, printed compact or pretty, then up to three
/// byte edits. The unchanged document is among the cases (no edits at all).
fn mutated(valid: Value) -> impl Strategy<Value = Vec<u8>> {
    (
        prop::collection::vec(edit(), 0..=3),
        any::<bool>(),
        prop::collection::vec(byte_edit(), 0..=3),
    )
        .prop_map(move |(edits, pretty, byte_edits)| {
            let mut value = valid.clone();
            for e in edits {
                apply(&mut value, e);
            }
            let text = if pretty {
                serde_json::to_string_pretty(&value)
            } else {
                serde_json::to_string(&value)
            };
            let mut bytes = text.expect("a Value always serialises").into_bytes();
            for e in byte_edits {
                apply_bytes(&mut bytes, e);
            }
            bytes
        })
}

/// An arbitrary document: usually an object, as every loader expects, sometimes anything.
fn arbitrary_document() -> impl Strategy<Value = Vec<u8>> {
    prop_oneof![
        4 => prop::collection::btree_map(prop::sample::select(KEYS.to_vec()), arbitrary_json(), 0..10)
            .prop_map(|map| Value::Object(map.into_iter().map(|(k, v)| (k.to_string(), v)).collect())),
        1 => arbitrary_json(),
    ]
    .prop_map(|v| v.to_string().into_bytes())
}

/// Runs `f` on another thread and returns what it returns; fails the case if it panics
/// (with the panic's message) or runs beyond [`TIME_BOUND`] (a hang).
fn bounded<T: Send + 'static>(f: impl FnOnce() -> T + Send + 'static) -> Result<T, TestCaseError> {
    let (tx, rx) = mpsc::channel();
    let worker = std::thread::spawn(move || {
        let _ = tx.send(f());
    });
    match rx.recv_timeout(TIME_BOUND) {
        Ok(value) => Ok(value),
        Err(mpsc::RecvTimeoutError::Timeout) => Err(TestCaseError::fail(format!(
            "still running after {TIME_BOUND:?}"
        ))),
        Err(mpsc::RecvTimeoutError::Disconnected) => {
            let why = worker.join().err().map(|p| {
                p.downcast_ref::<String>()
                    .cloned()
                    .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
                    .unwrap_or_default()
            });
            Err(TestCaseError::fail(format!("panicked: {why:?}")))
        }
    }
}

/// An input error (exit code 2) that names a field in one line.
fn names_a_field(error: &Error) -> Result<(), String> {
    match error {
        Error::Invalid(e)
            if !e.field.is_empty() && !e.problem.is_empty() && !e.problem.contains('\n') =>
        {
            if error.exit_code() == 2 {
                Ok(())
            } else {
                Err(format!("exit code {} for {e:?}", error.exit_code()))
            }
        }
        other => Err(format!("not an input error naming a field: {other:?}")),
    }
}

/// What loading a document came to.
#[derive(Debug, PartialEq)]
enum Outcome {
    Loaded,
    Refused,
}

/// `fit --data`: the bounded read, the JSON, the validation.
fn load_fit(bytes: Vec<u8>) -> Result<Outcome, String> {
    let text = match read_json_text(&bytes[..], "--data f", u64::MAX) {
        Ok(text) => text,
        Err(e) => return names_a_field(&e).map(|()| Outcome::Refused),
    };
    match serde_json::from_str::<FitInput>(&text) {
        Ok(input) => match input.validate() {
            Ok(_) => Ok(Outcome::Loaded),
            Err(e) => names_a_field(&e).map(|()| Outcome::Refused),
        },
        // The CLI prints it as `--data f: <serde's message with line and column>`, exit 2.
        Err(e) if e.line() >= 1 => Ok(Outcome::Refused),
        Err(e) => Err(format!("a JSON error without a line: {e}")),
    }
}

/// `--config`: the bounded read, the JSON (with unknown fields refused), the validation.
fn load_config(bytes: Vec<u8>) -> Result<Outcome, String> {
    let loaded = read_json_text(&bytes[..], "--config f", u64::MAX)
        .and_then(|text| RunConfig::from_json(&text, "--config f"))
        .and_then(|c| c.validate());
    match loaded {
        Ok(_) => Ok(Outcome::Loaded),
        Err(e) => names_a_field(&e).map(|()| Outcome::Refused),
    }
}

/// `replay FILE`: the loader, then (for a snapshot that loads) the dashboard drawn at
/// 80 × 24 and 200 × 60, as replay shows it.
fn load_snapshot(bytes: Vec<u8>) -> Result<Outcome, String> {
    let dir = tempfile::tempdir().map_err(|e| e.to_string())?;
    let path = dir.path().join("s.json");
    std::fs::write(&path, &bytes).map_err(|e| e.to_string())?;
    match snapshot::load(&path) {
        Ok(s) => {
            s.check()
                .map_err(|e| format!("loaded but fails its check: {e}"))?;
            let mut app = App::new(Mode::Replay("s.json".into()));
            app.update(Message::Snapshot(Box::new(s)));
            for (width, height) in [(80, 24), (200, 60)] {
                app.update(Message::Resize(width, height));
                let backend = ratatui::backend::TestBackend::new(width, height);
                let mut terminal = ratatui::Terminal::new(backend).map_err(|e| e.to_string())?;
                terminal
                    .draw(|frame| bmtl::ui::panels::draw(frame, &app))
                    .map_err(|e| e.to_string())?;
            }
            Ok(Outcome::Loaded)
        }
        Err(SnapshotError::Malformed { line, .. }) if line >= 1 => Ok(Outcome::Refused),
        Err(SnapshotError::Invalid { field, .. }) if !field.is_empty() => Ok(Outcome::Refused),
        Err(SnapshotError::WrongVersion { .. }) => Ok(Outcome::Refused),
        Err(e) => Err(format!("not an input error: {e}")),
    }
}

/// Checks one document against `load` within the time bound.
fn check(
    load: fn(Vec<u8>) -> Result<Outcome, String>,
    bytes: Vec<u8>,
) -> Result<Outcome, TestCaseError> {
    let shown = String::from_utf8_lossy(&bytes).into_owned();
    bounded(move || load(bytes))?.map_err(|why| TestCaseError::fail(format!("{why}\nfor {shown}")))
}

/// The final snapshot of a small headless regression run (its trace cut to three sweeps),
/// as its export would hold it.
fn valid_snapshot() -> Value {
    static SNAPSHOT: OnceLock<Value> = OnceLock::new();
    SNAPSHOT
        .get_or_init(|| {
            let settings = r#"{"scenario": "regression", "tasks": 3, "samples_per_task": 10}"#;
            let (config, seed) = RunConfig::from_json(settings, "test")
                .and_then(|c| c.validate())
                .unwrap();
            let dir = tempfile::tempdir().unwrap();
            let job = job_for(config.scenario, bmtl::inference::Method::Mcmtl).unwrap();
            let outcome =
                run_headless(job, config, seed, dir.path(), &mut std::io::sink()).unwrap();
            outcome.export.unwrap();
            let mut value = serde_json::to_value(&outcome.snapshot).unwrap();
            value["gibbs_trace"].as_array_mut().unwrap().truncate(3);
            value
        })
        .clone()
}

#[test]
fn the_valid_documents_load() {
    let fit = serde_json::from_str(FIT).unwrap();
    let config = serde_json::from_str(CONFIG).unwrap();
    for (load, value) in [
        (load_fit as fn(Vec<u8>) -> Result<Outcome, String>, fit),
        (load_config, config),
        (load_snapshot, valid_snapshot()),
    ] {
        assert_eq!(load(value.to_string().into_bytes()), Ok(Outcome::Loaded));
    }
}

proptest! {
    #![proptest_config(config(384))]

    #[test]
    fn mutated_fit_data_loads_or_names_a_field(bytes in mutated(serde_json::from_str(FIT).unwrap())) {
        check(load_fit, bytes)?;
    }

    #[test]
    fn arbitrary_fit_data_loads_or_names_a_field(bytes in arbitrary_document()) {
        check(load_fit, bytes)?;
    }

    #[test]
    fn mutated_configs_load_or_name_a_field(bytes in mutated(serde_json::from_str(CONFIG).unwrap())) {
        check(load_config, bytes)?;
    }

    #[test]
    fn arbitrary_configs_load_or_name_a_field(bytes in arbitrary_document()) {
        check(load_config, bytes)?;
    }
}

proptest! {
    #![proptest_config(config(192))]

    #[test]
    fn mutated_snapshots_load_and_draw_or_name_a_field_or_line(bytes in mutated(valid_snapshot())) {
        check(load_snapshot, bytes)?;
    }

    #[test]
    fn arbitrary_snapshots_are_refused_naming_a_field_or_line(bytes in arbitrary_document()) {
        check(load_snapshot, bytes)?;
    }
}
