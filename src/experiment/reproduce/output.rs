//! The `--out` directory of `reproduce`: checked (and created) before the first run, written
//! as one set, and checked by every reader of a set (`reproduce merge`).
//!
//! A set is written so that a reader finds the previous set, the new set, or a directory
//! marked incomplete, whenever the writer is killed:
//!
//! 1. [`INCOMPLETE`] is written (atomically) before any file of the set; it lists every file
//!    a set may have left in the directory: the new set's, the previous set's (as its
//!    [`MANIFEST`] lists them) and those an interrupted writer's [`INCOMPLETE`] listed;
//! 2. every file of the set is written atomically (a temporary file renamed into place);
//! 3. the listed files that the new set does not hold are removed;
//! 4. [`MANIFEST`] (the new set's file names) is written;
//! 5. [`INCOMPLETE`] is removed, last.
//!
//! Before step 1 the previous set is untouched; from step 1 to step 5 the marker is there;
//! after step 5 the whole new set is, and nothing of an earlier set.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::experiment::files;

/// The marker of a set being written, or whose writing was interrupted.
pub const INCOMPLETE: &str = "INCOMPLETE";

/// The list of a complete set's files, written just before [`INCOMPLETE`] is removed.
pub const MANIFEST: &str = "manifest.json";

/// What [`INCOMPLETE`] says to whoever opens it.
const INCOMPLETE_NOTE: &str = "The report set in this directory is being written, or its \
writing was interrupted: its files may come from two runs. Rerun the command to replace it.";

/// The contents of [`MANIFEST`] and [`INCOMPLETE`].
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct FileList {
    /// What the file is, for whoever opens it ([`INCOMPLETE`] only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    note: Option<String>,
    /// The file names: the set's ([`MANIFEST`]), or all a set may have left ([`INCOMPLETE`]).
    files: Vec<String>,
}

/// Checks that `dir` can take the report set, creating it if missing: it must be (or become)
/// a directory in which a new file can be created. Errors name `out <dir>`.
pub fn prepare_out_dir(dir: &Path) -> Result<()> {
    let bad = |problem: String| Error::invalid(format!("out {}", dir.display()), problem);
    if dir.exists() && !dir.is_dir() {
        return Err(bad("exists and is not a directory".into()));
    }
    std::fs::create_dir_all(dir).map_err(|e| bad(format!("cannot create the directory: {e}")))?;
    let probe = dir.join(format!(".bmtl-write-probe-{}", std::process::id()));
    std::fs::File::create(&probe).map_err(|e| bad(format!("not writable: {e}")))?;
    // The probe is empty and ours; a failure to remove it leaves an empty hidden file.
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Checks that `out` is none of the directories `inputs` (compared as canonical paths, so
/// `a`, `./a` and a link to `a` are one directory). Errors name `out <dir>`.
pub fn check_out_is_not_an_input(out: &Path, inputs: &[PathBuf]) -> Result<()> {
    let Ok(out_canonical) = out.canonicalize() else {
        // A directory that does not exist yet is none of the inputs.
        return Ok(());
    };
    for input in inputs {
        if input.canonicalize().is_ok_and(|p| p == out_canonical) {
            return Err(Error::invalid(
                format!("out {}", out.display()),
                format!(
                    "is the input directory {}, whose files the merged report would replace; \
                     choose another directory",
                    input.display()
                ),
            ));
        }
    }
    Ok(())
}

/// Checks that `dir` holds no interrupted set ([`INCOMPLETE`]); errors name the directory.
pub fn check_complete(dir: &Path) -> Result<()> {
    if dir.join(INCOMPLETE).exists() {
        return Err(Error::invalid(
            dir.display().to_string(),
            format!(
                "holds an incomplete report set (the file {INCOMPLETE}: its writing was \
                 interrupted); rerun the command that wrote it"
            ),
        ));
    }
    Ok(())
}

/// Writes the report set `files` (`(name, contents)`) into `dir`, created if missing,
/// following steps 1–5 of the module's protocol.
pub fn write_set(dir: &Path, files: &[(String, Vec<u8>)]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir.display(), &e))?;
    let names: Vec<String> = files.iter().map(|(name, _)| name.clone()).collect();
    let mut listed = listed_files(&dir.join(MANIFEST));
    listed.extend(listed_files(&dir.join(INCOMPLETE)));
    listed.extend(names.iter().cloned());
    listed.sort();
    listed.dedup();
    let marker = FileList {
        note: Some(INCOMPLETE_NOTE.to_string()),
        files: listed.clone(),
    };
    write_list(dir, INCOMPLETE, &marker)?;
    for (name, contents) in files {
        write_file(dir, name, contents)?;
    }
    for stale in listed.iter().filter(|n| !names.contains(*n)) {
        let path = dir.join(stale);
        match std::fs::remove_file(&path) {
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                return Err(Error::io(path.display(), &e));
            }
            _ => {}
        }
    }
    let manifest = FileList {
        note: None,
        files: names,
    };
    write_list(dir, MANIFEST, &manifest)?;
    let marker = dir.join(INCOMPLETE);
    std::fs::remove_file(&marker).map_err(|e| Error::io(marker.display(), &e))
}

fn write_list(dir: &Path, name: &str, list: &FileList) -> Result<()> {
    let json = serde_json::to_string_pretty(list)
        .map_err(|e| Error::Internal(format!("cannot serialise {name}: {e}")))?;
    write_file(dir, name, json.as_bytes())
}

fn write_file(dir: &Path, name: &str, contents: &[u8]) -> Result<()> {
    let path = dir.join(name);
    files::write_atomic(&path, contents).map_err(|e| Error::io(path.display(), &e))
}

/// The files a [`MANIFEST`] or [`INCOMPLETE`] at `path` lists; none if it is missing or
/// unreadable. Only plain names count (no path separator, not hidden, neither list itself),
/// so an edited list cannot reach outside the directory.
fn listed_files(path: &Path) -> Vec<String> {
    let Ok(text) = std::fs::read_to_string(path) else {
        return Vec::new();
    };
    let Ok(list) = serde_json::from_str::<FileList>(&text) else {
        return Vec::new();
    };
    list.files
        .into_iter()
        .filter(|name| {
            !name.starts_with('.')
                && name != MANIFEST
                && name != INCOMPLETE
                && name
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-'))
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::temp_dir;

    fn names(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    fn set(files: &[&str]) -> Vec<(String, Vec<u8>)> {
        files
            .iter()
            .map(|name| (name.to_string(), name.as_bytes().to_vec()))
            .collect()
    }

    #[test]
    fn a_new_set_replaces_the_previous_one_and_only_its_files() {
        let dir = temp_dir();
        std::fs::write(dir.path().join("notes.txt"), "the user's").unwrap();
        write_set(dir.path(), &set(&["a.csv", "results.json"])).unwrap();
        assert_eq!(
            names(dir.path()),
            ["a.csv", MANIFEST, "notes.txt", "results.json"]
        );
        write_set(dir.path(), &set(&["b.csv", "results.json"])).unwrap();
        assert_eq!(
            names(dir.path()),
            ["b.csv", MANIFEST, "notes.txt", "results.json"]
        );
        check_complete(dir.path()).unwrap();
    }

    #[test]
    fn files_of_an_interrupted_set_are_removed_by_the_next_complete_one() {
        let dir = temp_dir();
        write_set(dir.path(), &set(&["a.csv", "results.json"])).unwrap();
        // A writer of {b.csv, results.json} killed after writing b.csv.
        let marker = FileList {
            note: None,
            files: vec!["a.csv".into(), "b.csv".into(), "results.json".into()],
        };
        write_list(dir.path(), INCOMPLETE, &marker).unwrap();
        write_file(dir.path(), "b.csv", b"b").unwrap();
        let err = check_complete(dir.path()).unwrap_err();
        assert_eq!(err.exit_code(), 2);
        assert!(err.to_string().contains("incomplete report set"), "{err}");
        write_set(dir.path(), &set(&["c.csv", "results.json"])).unwrap();
        assert_eq!(names(dir.path()), ["c.csv", MANIFEST, "results.json"]);
        check_complete(dir.path()).unwrap();
    }

    #[test]
    fn a_manifest_naming_other_places_removes_nothing_there() {
        let dir = temp_dir();
        let outside = dir.path().join("keep");
        std::fs::write(&outside, "x").unwrap();
        let set_dir = dir.path().join("set");
        std::fs::create_dir(&set_dir).unwrap();
        std::fs::write(
            set_dir.join(MANIFEST),
            r#"{"files": ["../keep", "/etc/passwd", ".hidden"]}"#,
        )
        .unwrap();
        assert!(listed_files(&set_dir.join(MANIFEST)).is_empty());
        write_set(&set_dir, &set(&["results.json"])).unwrap();
        assert!(outside.exists());
    }

    #[test]
    fn an_out_dir_that_is_a_file_or_an_input_is_refused_naming_out() {
        let dir = temp_dir();
        let file = dir.path().join("afile");
        std::fs::write(&file, "x").unwrap();
        let err = prepare_out_dir(&file).unwrap_err();
        assert!(err.to_string().starts_with("out "), "{err}");
        assert!(err.to_string().contains("not a directory"), "{err}");
        let nested = dir.path().join("a/b");
        prepare_out_dir(&nested).unwrap();
        assert!(nested.is_dir());
        let inputs = [dir.path().join("a/b"), dir.path().join("c")];
        let same = dir.path().join("a/./b");
        let err = check_out_is_not_an_input(&same, &inputs).unwrap_err();
        assert!(err.to_string().contains("is the input directory"), "{err}");
        check_out_is_not_an_input(&dir.path().join("a"), &inputs).unwrap();
        check_out_is_not_an_input(&dir.path().join("new"), &inputs).unwrap();
    }
}
