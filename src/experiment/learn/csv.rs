//! The transitions CSV of `bmtl-tui learn` (docs/learn.md): reading it, bounded and streaming,
//! into per-task [`TaskTransitions`], with every error naming the line and column; and
//! writing one, floats in their shortest round-trip form (`bmtl-tui transitions`).
//!
//! Columns by name, in any order: `task`, `action`, `reward`, `done`, `s_0 … s_{k−1}`,
//! `next_s_0 … next_s_{k−1}`, an optional `class`; others are ignored.

use std::collections::HashMap;
use std::io::{BufRead, Read, Write};

use crate::error::{Error, Result};
use crate::experiment::files::MAX_INPUT_ENV;
use crate::rl::TaskTransitions;

/// The longest line read; a longer one (binary input, a missing newline) stops the reader.
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// The tasks of a transitions file, in order of first appearance.
#[derive(Debug, Clone, PartialEq)]
pub struct TransitionsFile {
    /// Task names.
    pub names: Vec<String>,
    /// Each task's transitions, rows in file order.
    pub tasks: Vec<TaskTransitions>,
    /// Each task's `class` label, if the file has that column.
    pub classes: Option<Vec<String>>,
    /// The first line of each task, for messages.
    pub first_lines: Vec<usize>,
    /// The largest action seen.
    pub max_action: usize,
}

/// What a column holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Column {
    Task,
    Action,
    Reward,
    Done,
    State(usize),
    NextState(usize),
    Class,
    Ignored,
}

/// The columns of the header, and k.
struct Header {
    columns: Vec<Column>,
    names: Vec<String>,
    state_dim: usize,
    has_class: bool,
}

impl Header {
    fn parse(fields: &[&str], origin: &str) -> Result<Self> {
        let at = |what: String| Error::invalid(origin, format!("line 1 (header): {what}"));
        let mut columns = Vec::with_capacity(fields.len());
        let (mut states, mut next_states) = (Vec::new(), Vec::new());
        for (c, &raw) in fields.iter().enumerate() {
            let name = raw.trim();
            let index = |prefix: &str| {
                name.strip_prefix(prefix)
                    .filter(|rest| !rest.is_empty() && rest.bytes().all(|b| b.is_ascii_digit()))
                    .and_then(|rest| rest.parse::<usize>().ok())
            };
            let column = match name {
                "task" => Column::Task,
                "action" => Column::Action,
                "reward" => Column::Reward,
                "done" => Column::Done,
                "class" => Column::Class,
                _ => match (index("s_"), index("next_s_")) {
                    (Some(j), _) => {
                        states.push(j);
                        Column::State(j)
                    }
                    (_, Some(j)) => {
                        next_states.push(j);
                        Column::NextState(j)
                    }
                    _ => Column::Ignored,
                },
            };
            if column != Column::Ignored && columns.contains(&column) {
                return Err(at(format!(
                    "column '{name}' appears twice (column {})",
                    c + 1
                )));
            }
            columns.push(column);
        }
        for required in ["task", "action", "reward", "done", "s_0", "next_s_0"] {
            if !fields.iter().any(|f| f.trim() == required) {
                return Err(at(format!(
                    "missing column '{required}' (needed: task, action, reward, done, s_0 … s_{{k−1}}, next_s_0 … next_s_{{k−1}})"
                )));
            }
        }
        let state_dim = states.len();
        for (prefix, found) in [("s_", &states), ("next_s_", &next_states)] {
            if let Some(j) = (0..found.len()).find(|j| !found.contains(j)) {
                return Err(at(format!(
                    "missing column '{prefix}{j}': the state columns must be {prefix}0 … {prefix}{}",
                    found.len() - 1
                )));
            }
        }
        if next_states.len() != state_dim {
            return Err(at(format!(
                "{} state columns s_0 … s_{} but {} next-state columns next_s_0 … next_s_{}: the widths must match",
                state_dim,
                state_dim - 1,
                next_states.len(),
                next_states.len() - 1
            )));
        }
        Ok(Header {
            has_class: columns.contains(&Column::Class),
            names: fields.iter().map(|f| f.trim().to_string()).collect(),
            columns,
            state_dim,
        })
    }
}

/// Splits one CSV line into fields; a field in double quotes may hold commas and `""`.
/// `Err` names the problem (an unterminated quote).
fn split_fields<'a>(
    line: &'a str,
    out: &mut Vec<std::borrow::Cow<'a, str>>,
) -> std::result::Result<(), &'static str> {
    out.clear();
    if !line.contains('"') {
        out.extend(line.split(',').map(std::borrow::Cow::Borrowed));
        return Ok(());
    }
    let mut rest = line;
    loop {
        if let Some(quoted) = rest.strip_prefix('"') {
            let mut value = String::new();
            let mut chars = quoted.char_indices();
            let end = loop {
                match chars.next() {
                    Some((i, '"')) if quoted[i + 1..].starts_with('"') => {
                        value.push('"');
                        chars.next();
                    }
                    Some((i, '"')) => break i + 1,
                    Some((_, c)) => value.push(c),
                    None => return Err("a quoted field is not closed"),
                }
            };
            out.push(std::borrow::Cow::Owned(value));
            rest = &quoted[end..];
            match rest.strip_prefix(',') {
                Some(next) => rest = next,
                None if rest.is_empty() => return Ok(()),
                None => return Err("text after a closing quote"),
            }
        } else {
            match rest.find(',') {
                Some(i) => {
                    out.push(std::borrow::Cow::Borrowed(&rest[..i]));
                    rest = &rest[i + 1..];
                }
                None => {
                    out.push(std::borrow::Cow::Borrowed(rest));
                    return Ok(());
                }
            }
        }
    }
}

/// Reads a transitions CSV from `reader`, at most `limit` bytes and lines of at most
/// [`MAX_LINE_BYTES`]; blank lines are skipped. Errors name `origin` (the flag and file),
/// the line and the column, and stop reading at once.
pub fn read_transitions(reader: impl BufRead, origin: &str, limit: u64) -> Result<TransitionsFile> {
    let mut lines = LineReader {
        reader,
        buffer: Vec::new(),
        line: 0,
        read: 0,
        limit,
        origin,
    };
    let header = read_header(&mut lines, origin)?;
    let mut tasks = TaskTable::new(header.has_class);
    let k = header.state_dim;
    let (mut state, mut next_state) = (vec![0.0; k], vec![0.0; k]);
    while let Some((line_number, text)) = lines.next_line()? {
        if text.trim().is_empty() {
            continue;
        }
        let mut fields = Vec::with_capacity(header.columns.len());
        split_fields(text, &mut fields)
            .map_err(|why| Error::invalid(origin, format!("line {line_number}: {why}")))?;
        let row = header.parse_row(&fields, line_number, origin, &mut state, &mut next_state)?;
        let m = tasks.index(&row, line_number, k);
        tasks.check_class(&row, m, line_number, origin)?;
        let out = &mut tasks.out;
        out.max_action = out.max_action.max(row.action);
        out.tasks[m].push(&state, row.action, row.reward, &next_state, row.done);
    }
    if tasks.out.tasks.is_empty() {
        return Err(Error::invalid(origin, "has a header but no transitions"));
    }
    Ok(tasks.out)
}

/// Reads lines up to the first non-blank one and parses it as the header.
fn read_header<R: BufRead>(lines: &mut LineReader<'_, R>, origin: &str) -> Result<Header> {
    loop {
        let Some((line_number, text)) = lines.next_line()? else {
            return Err(Error::invalid(origin, "is empty: expected a header line"));
        };
        if text.trim().is_empty() {
            continue;
        }
        let mut fields = Vec::new();
        split_fields(text, &mut fields)
            .map_err(|why| Error::invalid(origin, format!("line {line_number}: {why}")))?;
        let names: Vec<&str> = fields.iter().map(|f| f.as_ref()).collect();
        return Header::parse(&names, origin);
    }
}

impl Header {
    /// Parses the fields of one data line: the states into `state` and `next_state`, the
    /// rest into the returned [`Row`].
    fn parse_row<'a>(
        &self,
        fields: &'a [std::borrow::Cow<'a, str>],
        line_number: usize,
        origin: &str,
        state: &mut [f64],
        next_state: &mut [f64],
    ) -> Result<Row<'a>> {
        if fields.len() != self.columns.len() {
            return Err(Error::invalid(
                origin,
                format!(
                    "line {line_number}: {} fields, the header has {}",
                    fields.len(),
                    self.columns.len()
                ),
            ));
        }
        let mut row = Row::default();
        for (c, (field, column)) in fields.iter().zip(&self.columns).enumerate() {
            let name = &self.names[c];
            let bad = |why: String| {
                Error::invalid(
                    origin,
                    format!("line {line_number}, column '{name}': {why}"),
                )
            };
            let value = field.trim();
            match *column {
                Column::Task => row.task = Some(value),
                Column::Class => row.class = Some(value),
                Column::Action => row.action = parse_action(value).map_err(bad)?,
                Column::Reward => row.reward = parse_number(value).map_err(bad)?,
                Column::Done => row.done = parse_done(value).map_err(bad)?,
                Column::State(j) => state[j] = parse_number(value).map_err(bad)?,
                Column::NextState(j) => next_state[j] = parse_number(value).map_err(bad)?,
                Column::Ignored => {}
            }
        }
        Ok(row)
    }
}

/// The file being built, with the index of each task name seen so far.
struct TaskTable {
    out: TransitionsFile,
    index_of: HashMap<String, usize>,
    last_task: Option<(String, usize)>,
}

impl TaskTable {
    /// An empty table; `has_class` keeps a class per task.
    fn new(has_class: bool) -> Self {
        TaskTable {
            out: TransitionsFile {
                names: Vec::new(),
                tasks: Vec::new(),
                classes: has_class.then(Vec::new),
                first_lines: Vec::new(),
                max_action: 0,
            },
            index_of: HashMap::new(),
            last_task: None,
        }
    }

    /// The index of `row`'s task, adding the task (with `k` state dimensions) on its first
    /// line.
    fn index(&mut self, row: &Row<'_>, line_number: usize, k: usize) -> usize {
        let task = row.task.unwrap_or_default();
        match &self.last_task {
            Some((name, m)) if name == task => *m,
            _ => {
                let m = match self.index_of.get(task) {
                    Some(&m) => m,
                    None => self.add(task, row.class, line_number, k),
                };
                self.last_task = Some((task.to_string(), m));
                m
            }
        }
    }

    /// Adds a new task first seen on `line_number` and returns its index.
    fn add(&mut self, task: &str, class: Option<&str>, line_number: usize, k: usize) -> usize {
        let out = &mut self.out;
        let m = out.names.len();
        self.index_of.insert(task.to_string(), m);
        out.names.push(task.to_string());
        out.tasks.push(TaskTransitions::new(k));
        out.first_lines.push(line_number);
        if let Some(classes) = &mut out.classes {
            classes.push(class.unwrap_or_default().to_string());
        }
        m
    }

    /// Refuses a row whose class differs from the class of its task `m`.
    fn check_class(&self, row: &Row<'_>, m: usize, line_number: usize, origin: &str) -> Result<()> {
        if let (Some(classes), Some(class)) = (&self.out.classes, row.class)
            && classes[m] != class
        {
            let task = row.task.unwrap_or_default();
            return Err(Error::invalid(
                origin,
                format!(
                    "line {line_number}, column 'class': task '{task}' has class '{class}' here but '{}' on line {}; a task has one class",
                    classes[m], self.out.first_lines[m]
                ),
            ));
        }
        Ok(())
    }
}

/// The fields of one row that are not states.
#[derive(Default)]
struct Row<'a> {
    task: Option<&'a str>,
    class: Option<&'a str>,
    action: usize,
    reward: f64,
    done: bool,
}

/// Reads lines with a byte budget and a line-length cap.
struct LineReader<'o, R> {
    reader: R,
    buffer: Vec<u8>,
    line: usize,
    read: u64,
    limit: u64,
    origin: &'o str,
}

impl<R: BufRead> LineReader<'_, R> {
    fn error(&self, why: String) -> Error {
        Error::invalid(self.origin, format!("line {}: {why}", self.line))
    }

    /// The next line's number and text without its line ending, `None` at the end of the
    /// input.
    fn next_line(&mut self) -> Result<Option<(usize, &str)>> {
        self.buffer.clear();
        self.line += 1;
        let cap = (MAX_LINE_BYTES + 1) as u64;
        let n = self
            .reader
            .by_ref()
            .take(cap)
            .read_until(b'\n', &mut self.buffer)
            .map_err(|e| Error::invalid(self.origin, e.to_string()))?;
        if n == 0 {
            return Ok(None);
        }
        self.read += n as u64;
        if self.read > self.limit {
            return Err(Error::invalid(
                self.origin,
                format!(
                    "larger than the input limit of {} bytes (set {MAX_INPUT_ENV} to raise it)",
                    self.limit
                ),
            ));
        }
        if self.buffer.last() == Some(&b'\n') {
            self.buffer.pop();
            if self.buffer.last() == Some(&b'\r') {
                self.buffer.pop();
            }
        } else if n as u64 == cap {
            return Err(self.error(format!(
                "longer than {MAX_LINE_BYTES} bytes: not a transitions CSV; reading stopped there"
            )));
        }
        let line = self.line;
        match std::str::from_utf8(&self.buffer) {
            Ok(text) => Ok(Some((line, text))),
            Err(e) => Err(self.error(format!(
                "byte {} of the line is not UTF-8: not a transitions CSV; reading stopped there",
                e.valid_up_to() + 1
            ))),
        }
    }
}

/// A finite number.
fn parse_number(text: &str) -> std::result::Result<f64, String> {
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!(
            "'{text}' is not finite (NaN and infinities are refused)"
        )),
        Err(_) => Err(format!("'{text}' is not a number")),
    }
}

/// A non-negative integer action; an integral decimal such as `2.0` (as pandas writes
/// integer columns holding floats) is accepted.
fn parse_action(text: &str) -> std::result::Result<usize, String> {
    if let Ok(a) = text.parse::<usize>() {
        return Ok(a);
    }
    match text.parse::<f64>() {
        Ok(v) if v.fract() == 0.0 && (0.0..=1e9).contains(&v) => Ok(v as usize),
        _ => Err(format!(
            "'{text}' is not an action: an integer 0, 1, …, A − 1"
        )),
    }
}

/// `0`/`1`/`true`/`false` (any case; `0.0`/`1.0` too).
fn parse_done(text: &str) -> std::result::Result<bool, String> {
    match text.to_ascii_lowercase().as_str() {
        "1" | "1.0" | "true" => Ok(true),
        "0" | "0.0" | "false" => Ok(false),
        _ => Err(format!("'{text}' is not 0, 1, true or false")),
    }
}

/// Writes `tasks` as a transitions CSV: header, then every task's rows in sample order;
/// floats in Rust's shortest round-trip form, so reading the file gives the same bits.
/// `classes`, when given, fills the `class` column.
pub fn write_transitions(
    mut out: impl Write,
    names: &[String],
    tasks: &[TaskTransitions],
    classes: Option<&[String]>,
) -> std::io::Result<()> {
    let k = tasks.first().map_or(0, TaskTransitions::state_dim);
    let mut header = String::from("task");
    if classes.is_some() {
        header.push_str(",class");
    }
    header.push_str(",action,reward,done");
    for prefix in ["s_", "next_s_"] {
        for j in 0..k {
            header.push_str(&format!(",{prefix}{j}"));
        }
    }
    writeln!(out, "{header}")?;
    for (m, task) in tasks.iter().enumerate() {
        for i in 0..task.len() {
            write!(out, "{}", names[m])?;
            if let Some(classes) = classes {
                write!(out, ",{}", classes[m])?;
            }
            write!(
                out,
                ",{},{:?},{}",
                task.actions()[i],
                task.rewards()[i],
                u8::from(task.absorbing()[i])
            )?;
            for v in task.state(i).iter().chain(task.next_state(i)) {
                write!(out, ",{v:?}")?;
            }
            writeln!(out)?;
        }
    }
    out.flush()
}

#[cfg(test)]
mod tests;
