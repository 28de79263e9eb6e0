//! Tests of `new_tasks.rs`: the updates that record new tasks, their log lines, the
//! snapshot file with and without them.

use std::path::Path;

use super::*;
use crate::dashboard::snapshot::tests::sample;
use crate::dashboard::snapshot::{Update, export, load};

/// `snapshot` with two new tasks by the updates a job emits: task 1 of class 2 transferred
/// from step 3 and scored, task 2 of class 1 just transferred, its balanced steps to come.
pub(crate) fn with_new_tasks(snapshot: &mut Snapshot) {
    for (number, class) in [(1, 1), (2, 0)] {
        let request = NewTaskRequest {
            class: Some(class),
            samples: 50,
        };
        let record = NewTaskRecord {
            number,
            true_class: class,
            samples: 50,
            params: snapshot.tasks[0].params.unwrap(),
            method: Method::Mcmtl,
            stl: None,
            transfer: None,
        };
        snapshot.apply(Update::NewTask { request, record });
        let p = if class == 1 { 0.93 } else { 0.05 };
        snapshot.apply(Update::NewTaskTransfer {
            number,
            transfer: NewTaskTransfer {
                step: 3,
                classes: vec![
                    ClassProbability {
                        label: 0,
                        probability: 0.97 - p,
                    },
                    ClassProbability {
                        label: 1,
                        probability: p,
                    },
                ],
                new_class: 0.03,
                balanced_steps: None,
            },
        });
    }
    snapshot.apply(Update::NewTaskSteps {
        number: 1,
        stl: 812.0,
        transferred: Some(2950.0),
    });
}

#[test]
fn updates_record_new_tasks_and_log_them() {
    let mut s = sample();
    with_new_tasks(&mut s);
    assert_eq!(s.new_tasks.len(), 2);
    let first = &s.new_tasks[0];
    assert_eq!(first.stl, Some(812.0));
    assert_eq!(
        first.transfer.as_ref().unwrap().balanced_steps,
        Some(2950.0)
    );
    assert_eq!(s.new_tasks[1].stl, None);
    let lines: Vec<String> = s.log.iter().skip(1).map(|e| e.kind.describe()).collect();
    assert_eq!(
        lines,
        [
            "new task 1 drawn from class 2, N_new = 50",
            "new task 1: P c1 0.04 · c2 0.93 · new 0.03 (step 3's classes)",
            "new task 2 drawn from class 1, N_new = 50",
            "new task 2: P c1 0.92 · c2 0.05 · new 0.03 (step 3's classes)",
            "new task 1: STL 812 · MCMTL-transfer 2950 steps",
        ]
    );
    for number in 3..=3 + NEW_TASKS_KEPT {
        let record = NewTaskRecord {
            number,
            ..s.new_tasks[0].clone()
        };
        let request = NewTaskRequest {
            class: None,
            samples: 50,
        };
        s.apply(Update::NewTask { request, record });
    }
    let kept: Vec<usize> = s.new_tasks.iter().map(|t| t.number).collect();
    assert_eq!(kept, [4, 5, 6, 7], "the latest {NEW_TASKS_KEPT}");
    // An update for a task no longer kept changes nothing and logs nothing.
    let logged = s.logged;
    s.apply(Update::NewTaskSteps {
        number: 1,
        stl: 1.0,
        transferred: None,
    });
    assert_eq!(s.logged, logged);
}

#[test]
fn new_tasks_round_trip_and_files_without_them_still_load() {
    let dir = crate::testing::temp_dir();
    let mut s = sample();
    with_new_tasks(&mut s);
    let path = export(&s, dir.path()).unwrap();
    assert_eq!(load(&path).unwrap(), s);
    let mut json: serde_json::Value =
        serde_json::from_slice(&std::fs::read(&path).unwrap()).unwrap();
    assert_eq!(json["new_tasks"][0]["transfer"]["classes"][1]["label"], 1);
    assert_eq!(json["new_tasks"][0]["method"], "mcmtl");
    json.as_object_mut().unwrap().remove("new_tasks");
    std::fs::write(&path, serde_json::to_string(&json).unwrap()).unwrap();
    let old = load(&path).unwrap();
    assert!(old.new_tasks.is_empty());
    assert_eq!(old.log, s.log, "the rest as it was");
    let v1 = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/snapshot-v1.json");
    assert!(load(&v1).unwrap().new_tasks.is_empty());
    let mut bad = s.clone();
    bad.new_tasks[0].transfer.as_mut().unwrap().new_class = 1.5;
    let error = bad.check().unwrap_err().to_string();
    assert!(
        error.starts_with("new_tasks[0].transfer.new_class: 1.5 is not a probability"),
        "{error}"
    );
}
