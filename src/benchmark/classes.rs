//! The task classes of the regression benchmark (docs/model.md §7), read from JSON.
//!
//! The default classes live in `assets/regression-classes.json` and are embedded in the
//! binary, so a fresh checkout needs nothing else; `bmtl-tui reproduce regression --classes
//! FILE` reads another file of the same shape:
//!
//! ```json
//! { "description": "optional text",
//!   "classes": [ { "name": "c1", "mean": [0, 10, 0, -10, 0, 5], "var": 0.01, "noise_var": 4.0 } ] }
//! ```
//!
//! `var` is either one number (every weight) or d numbers. Validation walks the JSON tree
//! itself rather than relying on serde's messages, so that every error names the offending
//! field by its path, e.g. `classes[2].mean: expected 6 numbers, got 5`.

use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

use crate::benchmark::features::POLYNOMIAL_DIM;
use crate::error::{Error, Result};

/// The default classes file, embedded at compile time.
pub const DEFAULT_CLASSES_JSON: &str = include_str!("../../assets/regression-classes.json");

/// One class: `w ~ N(mean, diag(var))`, `y = φ(x)ᵀw + N(0, noise_var)`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskClass {
    /// A short name, e.g. `c1`.
    pub name: String,
    /// The mean of the weights, length d.
    pub mean: Vec<f64>,
    /// The variance of each weight, length d, all > 0.
    pub var: Vec<f64>,
    /// The variance of the target noise, > 0.
    pub noise_var: f64,
}

/// A validated, non-empty set of task classes with unique names (none named `all`, which
/// the reports use for "tasks from every class"). Deserialising (a report's record of the
/// classes) reads the validated form back without checking it again.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RegressionClasses {
    /// Free text describing where the classes come from.
    pub description: String,
    /// The classes, in file order; a class's index is its label.
    pub classes: Vec<TaskClass>,
}

impl RegressionClasses {
    /// The classes of docs/model.md §7 (the embedded default file).
    pub fn spec_default() -> Result<Self> {
        Self::from_json(DEFAULT_CLASSES_JSON)
    }

    /// Parses and validates a classes file; errors name the field by its JSON path.
    pub fn from_json(text: &str) -> Result<Self> {
        let root: Value = serde_json::from_str(text)
            .map_err(|e| Error::invalid("classes file", format!("not valid JSON: {e}")))?;
        let root = as_object(&root, "(top level)")?;
        check_keys(root, "(top level)", &["description", "classes"])?;
        let description = match root.get("description") {
            None => String::new(),
            Some(Value::String(s)) => s.clone(),
            Some(other) => return Err(wrong_type("description", "a string", other)),
        };
        let list = match root.get("classes") {
            None => return Err(Error::invalid("classes", "missing")),
            Some(Value::Array(list)) => list,
            Some(other) => return Err(wrong_type("classes", "an array", other)),
        };
        if list.is_empty() {
            return Err(Error::invalid("classes", "must hold at least one class"));
        }
        let mut classes: Vec<TaskClass> = Vec::with_capacity(list.len());
        for (i, value) in list.iter().enumerate() {
            let class = parse_class(value, &format!("classes[{i}]"))?;
            if classes.iter().any(|c| c.name == class.name) {
                return Err(Error::invalid(
                    format!("classes[{i}].name"),
                    format!("\"{}\" is used by an earlier class", class.name),
                ));
            }
            classes.push(class);
        }
        Ok(RegressionClasses {
            description,
            classes,
        })
    }

    /// The number of classes.
    pub fn len(&self) -> usize {
        self.classes.len()
    }

    /// Always false: a validated set holds at least one class.
    pub fn is_empty(&self) -> bool {
        self.classes.is_empty()
    }
}

fn parse_class(value: &Value, path: &str) -> Result<TaskClass> {
    let object = as_object(value, path)?;
    check_keys(object, path, &["name", "mean", "var", "noise_var"])?;
    let name = match object.get("name") {
        None => return Err(Error::invalid(format!("{path}.name"), "missing")),
        Some(Value::String(s)) if s == "all" => {
            return Err(Error::invalid(
                format!("{path}.name"),
                "\"all\" is reserved for tasks from every class",
            ));
        }
        Some(Value::String(s)) if !s.trim().is_empty() => s.clone(),
        Some(Value::String(_)) => {
            return Err(Error::invalid(format!("{path}.name"), "must not be empty"));
        }
        Some(other) => return Err(wrong_type(&format!("{path}.name"), "a string", other)),
    };
    let mean_path = format!("{path}.mean");
    let mean = match object.get("mean") {
        None => return Err(Error::invalid(mean_path, "missing")),
        Some(v) => number_vector(v, &mean_path)?,
    };
    let var_path = format!("{path}.var");
    let var = match object.get("var") {
        None => return Err(Error::invalid(var_path, "missing")),
        Some(Value::Number(_)) => {
            vec![number(&object["var"], &var_path)?; POLYNOMIAL_DIM]
        }
        Some(v) => number_vector(v, &var_path)?,
    };
    if let Some(bad) = var.iter().find(|v| **v <= 0.0) {
        return Err(Error::invalid(var_path, format!("must be > 0, got {bad}")));
    }
    let noise_path = format!("{path}.noise_var");
    let noise_var = match object.get("noise_var") {
        None => return Err(Error::invalid(noise_path, "missing")),
        Some(v) => number(v, &noise_path)?,
    };
    if noise_var <= 0.0 {
        return Err(Error::invalid(
            noise_path,
            format!("must be > 0, got {noise_var}"),
        ));
    }
    Ok(TaskClass {
        name,
        mean,
        var,
        noise_var,
    })
}

fn as_object<'a>(value: &'a Value, path: &str) -> Result<&'a Map<String, Value>> {
    match value {
        Value::Object(map) => Ok(map),
        other => Err(wrong_type(path, "an object", other)),
    }
}

fn check_keys(object: &Map<String, Value>, path: &str, allowed: &[&str]) -> Result<()> {
    match object.keys().find(|k| !allowed.contains(&k.as_str())) {
        None => Ok(()),
        Some(key) => {
            let field = if path.starts_with('(') {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            Err(Error::invalid(
                field,
                format!("unknown field (allowed: {})", allowed.join(", ")),
            ))
        }
    }
}

/// A finite JSON number.
fn number(value: &Value, path: &str) -> Result<f64> {
    match value.as_f64() {
        Some(x) if x.is_finite() => Ok(x),
        Some(x) => Err(Error::invalid(path, format!("must be finite, got {x}"))),
        None => Err(wrong_type(path, "a number", value)),
    }
}

/// An array of exactly d finite numbers.
fn number_vector(value: &Value, path: &str) -> Result<Vec<f64>> {
    let Value::Array(items) = value else {
        return Err(wrong_type(
            path,
            &format!("an array of {POLYNOMIAL_DIM} numbers"),
            value,
        ));
    };
    if items.len() != POLYNOMIAL_DIM {
        return Err(Error::invalid(
            path,
            format!("expected {POLYNOMIAL_DIM} numbers, got {}", items.len()),
        ));
    }
    items
        .iter()
        .enumerate()
        .map(|(j, item)| number(item, &format!("{path}[{j}]")))
        .collect()
}

fn wrong_type(path: &str, expected: &str, got: &Value) -> Error {
    let kind = match got {
        Value::Null => "null",
        Value::Bool(_) => "a boolean",
        Value::Number(_) => "a number",
        Value::String(_) => "a string",
        Value::Array(_) => "an array",
        Value::Object(_) => "an object",
    };
    Error::invalid(path, format!("expected {expected}, got {kind}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error_of(text: &str) -> String {
        RegressionClasses::from_json(text).unwrap_err().to_string()
    }

    const GOOD: &str = r#"{"classes": [
        {"name": "a", "mean": [1, 2, 3, 4, 5, 6], "var": 0.5, "noise_var": 2},
        {"name": "b", "mean": [0, 0, 0, 0, 0, 0], "var": [1, 2, 3, 4, 5, 6], "noise_var": 1}]}"#;

    #[test]
    fn default_file_holds_the_spec_classes() {
        let classes = RegressionClasses::spec_default().unwrap();
        assert_eq!(classes.len(), 4);
        let c3 = &classes.classes[2];
        assert_eq!(c3.name, "c3");
        assert_eq!(c3.mean, [-10.0, -10.0, 10.0, 20.0, 0.0, -10.0]);
        assert!(c3.var.iter().all(|v| *v == 0.01));
        assert_eq!(c3.noise_var, 4.0);
        assert!(classes.description.contains("docs/model.md §7"));
    }

    #[test]
    fn scalar_and_vector_variances_are_accepted() {
        let classes = RegressionClasses::from_json(GOOD).unwrap();
        assert_eq!(classes.classes[0].var, vec![0.5; 6]);
        assert_eq!(classes.classes[1].var[5], 6.0);
    }

    #[test]
    fn errors_name_the_field() {
        let short = GOOD.replace("[0, 0, 0, 0, 0, 0]", "[0, 0, 0, 0, 0]");
        assert_eq!(
            error_of(&short),
            "classes[1].mean: expected 6 numbers, got 5"
        );
        let negative = GOOD.replace("\"noise_var\": 2", "\"noise_var\": -2");
        assert_eq!(
            error_of(&negative),
            "classes[0].noise_var: must be > 0, got -2"
        );
        let missing = GOOD.replace(", \"var\": 0.5", "");
        assert_eq!(error_of(&missing), "classes[0].var: missing");
        let typo = GOOD.replace("\"noise_var\": 1", "\"noise\": 1");
        assert!(error_of(&typo).starts_with("classes[1].noise: unknown field"));
        let text = GOOD.replace(
            "[1, 2, 3, 4, 5, 6], \"var\": 0.5",
            "[1, 2, \"x\", 4, 5, 6], \"var\": 0.5",
        );
        assert_eq!(
            error_of(&text),
            "classes[0].mean[2]: expected a number, got a string"
        );
        let duplicate = GOOD.replace("\"b\"", "\"a\"");
        assert!(error_of(&duplicate).starts_with("classes[1].name:"));
        let all = GOOD.replace("\"b\"", "\"all\"");
        assert!(error_of(&all).contains("reserved"), "{}", error_of(&all));
        assert_eq!(
            error_of(r#"{"classes": []}"#),
            "classes: must hold at least one class"
        );
        assert!(error_of("{").starts_with("classes file: not valid JSON"));
        assert_eq!(
            error_of("[]"),
            "(top level): expected an object, got an array"
        );
    }
}
