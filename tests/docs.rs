//! Keeps the documentation true where a machine can check it:
//!
//! - every subcommand of `bmtl-tui` has a section in `docs/usage.md`, and the flags of that
//!   section are exactly the flags of the subcommand's `--help` (read from the built binary,
//!   so a new flag without documentation fails here);
//! - every flag any document mentions exists in some `--help`;
//! - every key of the dashboard's key table (`bmtl::ui::keys::BINDINGS`, which also builds
//!   the help overlay and the hint bar) is in the key table of `docs/usage.md`, and back;
//! - the configuration keys and environment variables of `docs/usage.md` are exactly those of
//!   the code;
//! - every JSON example of `docs/formats.md` parses and loads with bmtl's own loader, and an
//!   example of an output has exactly the keys bmtl writes (`policies.json` included);
//! - every relative link of README.md, CHANGELOG.md and `docs/*.md` points to a file and
//!   heading that exist;
//! - no document, `--help` text or source comment speaks of how bmtl was made.
//!
//! Each test gathers every problem before failing, and names the document, section and
//! flag (or key) concerned.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use bmtl::benchmark::RegressionClasses;
use bmtl::dashboard::config::{RunConfig, Scenario};
use bmtl::dashboard::snapshot;
use bmtl::env::PendulumClasses;
use bmtl::experiment::fit::{FitInput, FitOutput};
use bmtl::experiment::fit_transfer::NewTaskOutput;
use bmtl::experiment::learn::output::Policies;
use bmtl::experiment::paper;
use bmtl::experiment::reproduce::AnyReport;
use bmtl::model::{ClassMeans, ModelSettings};
use bmtl::ui::keys::{BINDINGS, Key};
use crossterm::event::KeyCode;
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_bmtl-tui");
const USAGE: &str = "docs/usage.md";
const FORMATS: &str = "docs/formats.md";

/// Flags of other programs that the documents mention (cargo, criterion, Slurm, GNU parallel).
const FOREIGN_FLAGS: &[&str] = &[
    "--release",
    "--test",
    "--bench",
    "--ignored",
    "--noplot",
    "--warm-up-time",
    "--measurement-time",
    "--all-targets",
    "--all",
    "--locked",
    "--check",
    "--array",
    "--cpus-per-task",
    "--wrap",
    "--wd",
    "--lib",
    "--nocapture",
];

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn read(relative: &str) -> String {
    std::fs::read_to_string(root().join(relative))
        .unwrap_or_else(|e| panic!("cannot read {relative}: {e}"))
}

/// Fails with every problem found, one per line.
fn report(what: &str, problems: &[String]) {
    assert!(
        problems.is_empty(),
        "{} problem(s) with {what}:\n- {}",
        problems.len(),
        problems.join("\n- ")
    );
}

/// The documents a user reads.
fn documents() -> Vec<String> {
    let mut docs = vec!["README.md".to_string(), "CHANGELOG.md".to_string()];
    let mut entries: Vec<String> = std::fs::read_dir(root().join("docs"))
        .expect("docs/ exists")
        .filter_map(|e| e.ok())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name.ends_with(".md"))
        .map(|name| format!("docs/{name}"))
        .collect();
    entries.sort();
    docs.extend(entries);
    docs
}

// --- the binary's --help --------------------------------------------------------------

/// `bmtl-tui <path> --help`.
fn help(path: &[String]) -> String {
    let output = Command::new(BIN)
        .args(path)
        .arg("--help")
        .output()
        .expect("bmtl-tui runs");
    assert!(output.status.success(), "bmtl-tui {path:?} --help failed");
    String::from_utf8(output.stdout).expect("--help is UTF-8")
}

/// Long flags of a clap help text: option lines are indented by 2 (`  -h, --help`) or 6
/// (`      --tasks <TASKS>`) spaces; descriptions and possible values are indented deeper.
fn help_flags(text: &str) -> BTreeSet<String> {
    text.lines()
        .filter(|line| {
            let indent = line.len() - line.trim_start().len();
            (indent == 2 || indent == 6) && line.trim_start().starts_with('-')
        })
        .flat_map(|line| {
            line.split([' ', ','])
                .take_while(|t| t.is_empty() || t.starts_with('-'))
                .filter(|t| t.starts_with("--"))
                .map(str::to_string)
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The subcommands under `Commands:` of a clap help text (without clap's own `help`).
fn help_subcommands(text: &str) -> Vec<String> {
    let Some(start) = text.find("\nCommands:\n") else {
        return Vec::new();
    };
    text[start + 11..]
        .lines()
        .take_while(|line| line.starts_with("  "))
        .filter_map(|line| line.split_whitespace().next())
        .filter(|name| *name != "help")
        .map(str::to_string)
        .collect()
}

/// Every command path (`[]`, `["fit"]`, `["reproduce", "merge"]`, …) with its flags.
fn commands() -> BTreeMap<Vec<String>, BTreeSet<String>> {
    let mut found = BTreeMap::new();
    let mut queue = vec![Vec::<String>::new()];
    while let Some(path) = queue.pop() {
        let text = help(&path);
        let subcommands = help_subcommands(&text);
        let flags: BTreeSet<String> = help_flags(&text)
            .into_iter()
            .filter(|f| f != "--help" && f != "--version")
            .collect();
        // A command that only groups subcommands (`reproduce`) needs no section of its own.
        if !flags.is_empty() || subcommands.is_empty() {
            found.insert(path.clone(), flags);
        }
        for sub in subcommands {
            let mut child = path.clone();
            child.push(sub);
            queue.push(child);
        }
    }
    found
}

fn command_name(path: &[String]) -> String {
    std::iter::once("bmtl-tui".to_string())
        .chain(path.iter().cloned())
        .collect::<Vec<_>>()
        .join(" ")
}

// --- Markdown -----------------------------------------------------------------------------

/// The `## ` sections of a document: title → text (subsections included), outside code.
fn sections(text: &str) -> BTreeMap<String, String> {
    let mut out: BTreeMap<String, String> = BTreeMap::new();
    let mut current: Option<String> = None;
    let mut in_code = false;
    for line in text.lines() {
        if line.starts_with("```") {
            in_code = !in_code;
        }
        if !in_code && let Some(title) = line.strip_prefix("## ") {
            current = Some(title.trim().to_string());
            out.entry(title.trim().to_string()).or_default();
            continue;
        }
        if let Some(title) = &current {
            let body = out.get_mut(title).expect("inserted above");
            body.push_str(line);
            body.push('\n');
        }
    }
    out
}

/// The first cell of every table row of `text` (header and separator rows aside).
fn first_cells(text: &str) -> Vec<String> {
    let mut cells = Vec::new();
    let mut header = true;
    for line in text.lines() {
        let line = line.trim();
        if !line.starts_with('|') {
            header = true;
            continue;
        }
        if line.starts_with("|---") {
            continue;
        }
        if header {
            header = false;
            continue;
        }
        let unescaped = line.replace("\\|", "\u{1}");
        if let Some(cell) = unescaped.split('|').nth(1) {
            cells.push(cell.replace('\u{1}', "|").trim().to_string());
        }
    }
    cells
}

/// The `--flag` words of a text.
fn flags_in(text: &str) -> BTreeSet<String> {
    let mut flags = BTreeSet::new();
    let bytes = text.as_bytes();
    let mut i = 0;
    while let Some(at) = text[i..].find("--") {
        let start = i + at;
        let before = start.checked_sub(1).map(|b| bytes[b]);
        let mut end = start + 2;
        while end < bytes.len()
            && (bytes[end].is_ascii_lowercase()
                || bytes[end].is_ascii_digit()
                || bytes[end] == b'-')
        {
            end += 1;
        }
        let word = &text[start..end];
        let starts_word = before.is_none_or(|b| !(b.is_ascii_alphanumeric() || b == b'-'));
        if starts_word && word.len() > 2 && bytes[start + 2].is_ascii_lowercase() {
            flags.insert(word.trim_end_matches('-').to_string());
        }
        i = end.max(start + 2);
    }
    flags
}

/// The `` `code` `` spans of a text.
fn code_spans(text: &str) -> Vec<String> {
    text.split('`')
        .enumerate()
        .filter(|(i, _)| i % 2 == 1)
        .map(|(_, s)| s.to_string())
        .collect()
}

/// GitHub's anchor of a heading: lower case, letters, digits, `_` and `-` kept, spaces to `-`.
fn slug(heading: &str) -> String {
    heading
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            c if c.is_alphanumeric() || c == '_' || c == '-' => Some(c),
            _ => None,
        })
        .collect()
}

/// Every anchor of a document: its headings' slugs (with GitHub's `-1`, `-2` for repeats)
/// and its `<a id="…">` tags.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut seen: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    let mut in_code = false;
    for line in text.lines() {
        if line.starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if in_code {
            continue;
        }
        if line.starts_with('#') {
            let base = slug(line.trim_start_matches('#').trim());
            let n = seen.entry(base.clone()).or_insert(0);
            out.insert(if *n == 0 {
                base.clone()
            } else {
                format!("{base}-{n}")
            });
            *n += 1;
        }
        let mut rest = line;
        while let Some(at) = rest.find("<a id=\"") {
            let tail = &rest[at + 7..];
            if let Some(end) = tail.find('"') {
                out.insert(tail[..end].to_string());
            }
            rest = &rest[at + 7..];
        }
    }
    out
}

/// The prose of a document: fenced code blocks removed.
fn prose(text: &str) -> String {
    let mut out = String::new();
    let mut in_code = false;
    for line in text.lines() {
        if line.starts_with("```") {
            in_code = !in_code;
            continue;
        }
        if !in_code {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

// --- flags ----------------------------------------------------------------------------------

/// The flags a section of docs/usage.md documents: the flags in the first cell of its table
/// rows, plus those of the sections its rows link to (`[model flags](#model-flags)`).
fn documented_flags(title: &str, all: &BTreeMap<String, String>) -> BTreeSet<String> {
    let by_slug: BTreeMap<String, &String> = all.iter().map(|(t, s)| (slug(t), s)).collect();
    let mut flags = BTreeSet::new();
    for cell in first_cells(&all[title]) {
        flags.extend(flags_in(&cell));
        if let Some(at) = cell.find("](#") {
            let target = cell[at + 3..].split(')').next().unwrap_or_default();
            if let Some(group) = by_slug.get(target) {
                for inner in first_cells(group) {
                    flags.extend(flags_in(&inner));
                }
            }
        }
    }
    flags
}

#[test]
fn every_flag_of_every_subcommand_is_documented_and_back() {
    let usage = read(USAGE);
    let all = sections(&usage);
    let commands = commands();
    let mut problems = Vec::new();
    for (path, help_flags) in &commands {
        let name = command_name(path);
        let title = format!("`{name}`");
        if !all.contains_key(&title) {
            problems.push(format!(
                "{USAGE} has no section `## {title}` for the subcommand `{name}` (its --help lists {})",
                help_flags.iter().cloned().collect::<Vec<_>>().join(", ")
            ));
            continue;
        }
        let documented = documented_flags(&title, &all);
        for flag in help_flags.difference(&documented) {
            problems.push(format!(
                "`{name} --help` has {flag}, but {USAGE}, section {title}, does not document it (add a row to its flag table)"
            ));
        }
        for flag in documented.difference(help_flags) {
            problems.push(format!(
                "{USAGE}, section {title}, documents {flag}, which `{name} --help` does not have"
            ));
        }
    }
    let names: BTreeSet<String> = commands
        .keys()
        .map(|p| format!("`{}`", command_name(p)))
        .collect();
    for title in all.keys().filter(|t| t.starts_with("`bmtl-tui")) {
        if !names.contains(title) {
            problems.push(format!(
                "{USAGE} has a section {title}, but bmtl-tui has no such subcommand"
            ));
        }
    }
    report("the flags of docs/usage.md", &problems);
}

#[test]
fn every_flag_the_documents_mention_exists() {
    let known: BTreeSet<String> = commands()
        .into_values()
        .flatten()
        .chain(["--help".to_string(), "--version".to_string()])
        .chain(FOREIGN_FLAGS.iter().map(|f| f.to_string()))
        .collect();
    let mut problems = Vec::new();
    for doc in documents().iter().filter(|d| *d != "CHANGELOG.md") {
        for flag in flags_in(&read(doc)) {
            if !known.contains(&flag) {
                problems.push(format!(
                    "{doc} mentions {flag}, which no `bmtl-tui … --help` lists"
                ));
            }
        }
    }
    report("flags mentioned in the documents", &problems);
}

// --- keys ---------------------------------------------------------------------------------

/// Every way the key table writes a key: the words of each label and each character key.
fn key_names() -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for binding in BINDINGS {
        names.extend(binding.label.split_whitespace().map(str::to_string));
        for key in binding.keys {
            if let Key::Plain(KeyCode::Char(c)) = key {
                names.insert(if *c == ' ' {
                    "space".into()
                } else {
                    c.to_string()
                });
            }
        }
    }
    names
}

#[test]
fn every_key_is_documented_and_back() {
    let usage = read(USAGE);
    let keys_section = usage
        .split("\n### Keys\n")
        .nth(1)
        .and_then(|rest| rest.split("\n## ").next())
        .expect("docs/usage.md has a `### Keys` section");
    let documented: BTreeSet<String> = first_cells(keys_section)
        .iter()
        .flat_map(|cell| code_spans(cell))
        .collect();
    let known = key_names();
    let mut problems = Vec::new();
    for binding in BINDINGS {
        for word in binding.label.split_whitespace() {
            if !documented.contains(word) {
                problems.push(format!(
                    "the key table has `{word}` ({}), but the key table of {USAGE} does not list it",
                    binding.help
                ));
            }
        }
    }
    for word in documented.difference(&known) {
        problems.push(format!(
            "{USAGE} lists the key `{word}`, which the dashboard's key table does not have"
        ));
    }
    let readme = read("README.md");
    let readme_keys = readme
        .split("\n## What a run shows\n")
        .nth(1)
        .and_then(|rest| rest.split("\n## ").next())
        .expect("README.md has a `## What a run shows` section");
    for cell in first_cells(readme_keys) {
        for word in cell.split([' ', ',']).map(|w| w.trim_matches('`')) {
            if !word.is_empty() && word != "/" && !known.contains(word) {
                problems.push(format!(
                    "README.md's key table lists `{word}`, which the dashboard's key table does not have"
                ));
            }
        }
    }
    report("the keys of docs/usage.md and README.md", &problems);
}

// --- configuration keys and environment variables -------------------------------------------

/// The keys of a JSON object, nested objects as `outer.inner`.
fn key_paths(value: &Value, prefix: &str, out: &mut BTreeSet<String>) {
    match value {
        Value::Object(map) => {
            for (key, inner) in map {
                let path = if prefix.is_empty() {
                    key.clone()
                } else {
                    format!("{prefix}.{key}")
                };
                out.insert(path.clone());
                key_paths(inner, &path, out);
            }
        }
        Value::Array(items) => {
            for item in items {
                key_paths(item, &format!("{prefix}[]"), out);
            }
        }
        _ => {}
    }
}

#[test]
fn every_configuration_key_is_documented_and_back() {
    let full = RunConfig {
        scenario: Some(Scenario::Pendulum),
        tasks: Some(10),
        samples_per_task: Some(300),
        tau: Some(2.0),
        seed: Some(0),
        hyperprior: Some(paper::PENDULUM_PRIOR.config()),
        // Every optional key set, so that every key is serialised.
        model: Some(ModelSettings {
            gibbs_sweeps: Some(100),
            class_means: ClassMeans::Pooled,
            ..ModelSettings::extended()
        }),
    };
    let mut keys = BTreeSet::new();
    key_paths(
        &serde_json::to_value(&full).expect("serialises"),
        "",
        &mut keys,
    );
    let keys: BTreeSet<String> = keys.into_iter().filter(|k| !k.contains("[]")).collect();
    let usage = read(USAGE);
    let section = &sections(&usage)["Configuration file"];
    let documented: BTreeSet<String> = first_cells(section)
        .iter()
        .flat_map(|cell| code_spans(cell))
        .collect();
    let mut problems = Vec::new();
    for key in keys.difference(&documented) {
        problems.push(format!("the --config file has the key `{key}`, but {USAGE}, section Configuration file, does not list it"));
    }
    for key in documented.difference(&keys) {
        problems.push(format!(
            "{USAGE}, section Configuration file, lists `{key}`, which a --config file cannot hold"
        ));
    }
    report("the configuration keys of docs/usage.md", &problems);
}

/// Every `"BMTL_…"` string literal in the sources: the environment variables bmtl reads.
fn environment_variables(dir: &Path, out: &mut BTreeSet<String>) {
    for entry in std::fs::read_dir(dir).expect("src/ is readable").flatten() {
        let path = entry.path();
        if path.is_dir() {
            environment_variables(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            let text = std::fs::read_to_string(&path).expect("a source file is UTF-8");
            for piece in text.split("\"BMTL_").skip(1) {
                let name: String = piece
                    .chars()
                    .take_while(|c| c.is_ascii_uppercase() || *c == '_')
                    .collect();
                out.insert(format!("BMTL_{name}"));
            }
        }
    }
}

#[test]
fn every_environment_variable_is_documented_and_back() {
    let mut read_by_code = BTreeSet::new();
    environment_variables(&root().join("src"), &mut read_by_code);
    let usage = read(USAGE);
    let documented: BTreeSet<String> = first_cells(&sections(&usage)["Environment variables"])
        .iter()
        .flat_map(|cell| code_spans(cell))
        .collect();
    let mut problems = Vec::new();
    for name in read_by_code.difference(&documented) {
        problems.push(format!(
            "src/ reads {name}, but {USAGE}, section Environment variables, does not list it"
        ));
    }
    for name in documented.difference(&read_by_code) {
        problems.push(format!(
            "{USAGE}, section Environment variables, lists {name}, which src/ does not read"
        ));
    }
    report("the environment variables of docs/usage.md", &problems);
}

// --- JSON examples ----------------------------------------------------------------------------

/// The ```` ```json TAG ```` blocks of a document: (line, tag, text).
fn json_blocks(text: &str) -> Vec<(usize, String, String)> {
    let mut blocks = Vec::new();
    let mut open: Option<(usize, String, String)> = None;
    for (i, line) in text.lines().enumerate() {
        match &mut open {
            None => {
                if let Some(info) = line.strip_prefix("```json") {
                    open = Some((i + 1, info.trim().to_string(), String::new()));
                }
            }
            Some(_) if line.starts_with("```") => {
                blocks.extend(open.take());
            }
            Some((_, _, body)) => {
                body.push_str(line);
                body.push('\n');
            }
        }
    }
    blocks
}

/// `Ok` if `example` has exactly the keys of `written` (what bmtl writes for it).
fn same_keys(example: &Value, written: &Value) -> Result<(), String> {
    let (mut a, mut b) = (BTreeSet::new(), BTreeSet::new());
    key_paths(example, "", &mut a);
    key_paths(written, "", &mut b);
    let extra: Vec<_> = a.difference(&b).cloned().collect();
    let missing: Vec<_> = b.difference(&a).cloned().collect();
    if extra.is_empty() && missing.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "keys bmtl does not write: {extra:?}; keys bmtl writes that the example lacks: {missing:?}"
        ))
    }
}

/// Loads one example with the loader its tag names.
fn load_example(tag: &str, text: &str, value: &Value) -> Result<(), String> {
    let show = |e: &dyn std::fmt::Display| e.to_string();
    match tag {
        "fit-input" => {
            let input: FitInput = serde_json::from_str(text).map_err(|e| show(&e))?;
            input.validate().map(|_| ()).map_err(|e| show(&e))
        }
        "fit-output" => {
            let output: FitOutput = serde_json::from_str(text).map_err(|e| show(&e))?;
            same_keys(value, &serde_json::to_value(&output).map_err(|e| show(&e))?)
        }
        "fit-new-task" => {
            let entry: NewTaskOutput = serde_json::from_str(text).map_err(|e| show(&e))?;
            same_keys(value, &serde_json::to_value(&entry).map_err(|e| show(&e))?)
        }
        "snapshot" => {
            let dir = tempfile::tempdir().map_err(|e| show(&e))?;
            let path = dir.path().join("bmtl-snapshot-example.json");
            std::fs::write(&path, text).map_err(|e| show(&e))?;
            let loaded = snapshot::load(&path).map_err(|e| show(&e))?;
            same_keys(value, &serde_json::to_value(&loaded).map_err(|e| show(&e))?)
        }
        "policies" => {
            let dir = tempfile::tempdir().map_err(|e| show(&e))?;
            let path = dir.path().join("policies.json");
            std::fs::write(&path, text).map_err(|e| show(&e))?;
            let loaded = Policies::read(&path).map_err(|e| show(&e))?;
            same_keys(value, &serde_json::to_value(&loaded).map_err(|e| show(&e))?)
        }
        "config" => {
            let config = RunConfig::from_json(text, "example").map_err(|e| show(&e))?;
            config.validate().map(|_| ()).map_err(|e| show(&e))
        }
        "regression-classes" => RegressionClasses::from_json(text)
            .map(|_| ())
            .map_err(|e| show(&e)),
        "pendulum-classes" => PendulumClasses::from_json(text, "example")
            .map(|_| ())
            .map_err(|e| show(&e)),
        "results-pendulum" | "results-regression" => {
            let report = AnyReport::from_json(text, "example").map_err(|e| show(&e))?;
            let kind = tag.trim_start_matches("results-");
            if report.kind() != kind {
                return Err(format!(
                    "loads as a {} report, not a {kind} one",
                    report.kind()
                ));
            }
            same_keys(value, &serde_json::to_value(&report).map_err(|e| show(&e))?)
        }
        other => Err(format!(
            "unknown tag `{other}`: tag every ```json block with the file it shows \
             (fit-input, fit-output, fit-new-task, snapshot, config, regression-classes, pendulum-classes, \
             results-pendulum, results-regression, policies)"
        )),
    }
}

#[test]
fn every_json_example_loads() {
    let mut problems = Vec::new();
    let mut tags = BTreeSet::new();
    for doc in documents() {
        for (line, tag, text) in json_blocks(&read(&doc)) {
            if doc != FORMATS {
                problems.push(format!(
                    "{doc}:{line}: JSON examples belong in {FORMATS}, where they are tested"
                ));
                continue;
            }
            let value: Value = match serde_json::from_str(&text) {
                Ok(v) => v,
                Err(e) => {
                    problems.push(format!("{doc}:{line} ({tag}): not valid JSON: {e}"));
                    continue;
                }
            };
            if let Err(e) = load_example(&tag, &text, &value) {
                problems.push(format!("{doc}:{line} ({tag}): {e}"));
            }
            tags.insert(tag);
        }
    }
    for needed in [
        "fit-input",
        "fit-output",
        "fit-new-task",
        "snapshot",
        "config",
        "results-pendulum",
        "results-regression",
        "policies",
    ] {
        if !tags.contains(needed) {
            problems.push(format!("{FORMATS} has no ```json {needed} example"));
        }
    }
    report("the JSON examples", &problems);
}

// --- links and words --------------------------------------------------------------------------

#[test]
fn every_relative_link_resolves() {
    let mut problems = Vec::new();
    for doc in documents() {
        let text = read(&doc);
        let dir = Path::new(&doc).parent().unwrap_or(Path::new(""));
        for piece in prose(&text).split("](").skip(1) {
            let target = piece.split(')').next().unwrap_or_default();
            if target.starts_with("http") || target.starts_with("mailto:") {
                continue;
            }
            let (file, anchor) = target.split_once('#').unwrap_or((target, ""));
            let file_path = if file.is_empty() {
                PathBuf::from(&doc)
            } else {
                dir.join(file)
            };
            if !root().join(&file_path).is_file() {
                problems.push(format!(
                    "{doc} links to {target}: no file {}",
                    file_path.display()
                ));
                continue;
            }
            if !anchor.is_empty() && !anchors(&read(&file_path.to_string_lossy())).contains(anchor)
            {
                problems.push(format!(
                    "{doc} links to {target}: {} has no heading or anchor `{anchor}`",
                    file_path.display()
                ));
            }
        }
    }
    report("the links between the documents", &problems);
}

/// Words that tell how bmtl was made rather than what it does.
const PROCESS_WORDS: &[&str] = &[
    "issue 1",
    "issue 2",
    "issue 3",
    "issue 4",
    "issue 5",
    "issue 6",
    "issue 7",
    "issue 8",
    "issue 9",
    "issue #",
    "this revision",
    "revision ago",
    "revisions ago",
    "the issue's",
    "throwaway",
    "this shared 2-core machine",
    "helper measurement",
];

fn process_words_in(text: &str) -> Vec<&'static str> {
    let lower = text.to_lowercase();
    PROCESS_WORDS
        .iter()
        .copied()
        .filter(|w| lower.contains(w))
        .collect()
}

#[test]
fn nothing_a_user_reads_speaks_of_how_bmtl_was_made() {
    let mut problems = Vec::new();
    for doc in documents() {
        for word in process_words_in(&read(&doc)) {
            problems.push(format!(
                "{doc} says \"{word}\": describe the software, not how it was made"
            ));
        }
    }
    for path in commands().keys() {
        for word in process_words_in(&help(path)) {
            problems.push(format!("`{} --help` says \"{word}\"", command_name(path)));
        }
    }
    let mut sources = Vec::new();
    for dir in ["src", "benches", "tests"] {
        collect_rs(&root().join(dir), &mut sources);
    }
    for path in sources.iter().filter(|p| !p.ends_with("tests/docs.rs")) {
        let text = std::fs::read_to_string(path).expect("a source file is UTF-8");
        for word in process_words_in(&text) {
            problems.push(format!(
                "{} says \"{word}\"",
                path.strip_prefix(root()).unwrap_or(path).display()
            ));
        }
    }
    report("process words", &problems);
}

fn collect_rs(dir: &Path, out: &mut Vec<PathBuf>) {
    for entry in std::fs::read_dir(dir).into_iter().flatten().flatten() {
        let path = entry.path();
        if path.is_dir() {
            collect_rs(&path, out);
        } else if path.extension().is_some_and(|e| e == "rs") {
            out.push(path);
        }
    }
}

// --- the parsers above, on known text ---------------------------------------------------------

#[test]
fn the_parsers_read_what_they_should() {
    let help_text = "Options:\n      --tasks <TASKS>\n          Number --not-a-flag\n  -h, --help\n          Print\n";
    let flags: Vec<String> = help_flags(help_text).into_iter().collect();
    assert_eq!(flags, ["--help", "--tasks"]);
    let table =
        "| flag | x |\n|---|---|\n| `--a B\\|C` | d |\n| [model flags](#model-flags) | e |\n";
    assert_eq!(
        first_cells(table),
        ["`--a B|C`", "[model flags](#model-flags)"]
    );
    assert_eq!(
        flags_in("`--grid-n 20,30` and x--y, `--quick`")
            .into_iter()
            .collect::<Vec<_>>(),
        ["--grid-n", "--quick"]
    );
    assert_eq!(
        slug("`bmtl-tui reproduce merge`"),
        "bmtl-tui-reproduce-merge"
    );
    assert_eq!(
        slug("The paper's claims (§6.1), one by one"),
        "the-papers-claims-61-one-by-one"
    );
    let doc = "# A\n## B b\n## B b\n<a id=\"x\"></a>\n```\n# not\n```\n";
    assert_eq!(
        anchors(doc),
        ["a", "b-b", "b-b-1", "x"].map(String::from).into()
    );
    assert_eq!(json_blocks("```json t\n{}\n```\n").len(), 1);
}
