//! Tests of `csv.rs`.

use super::*;

fn read(text: &str) -> Result<TransitionsFile> {
    read_transitions(text.as_bytes(), "--transitions t.csv", 1 << 20)
}

fn problem(text: &str) -> String {
    match read(text) {
        Err(Error::Invalid(e)) => {
            assert_eq!(e.field, "--transitions t.csv");
            e.problem
        }
        other => panic!("expected an input error, got {other:?}"),
    }
}

const GOOD: &str = "extra,next_s_1,task,s_1,action,reward,done,s_0,next_s_0\n\
        x,0.5,a,0.25,1,-1,0,1e-3,2\n\
        x,0.75,b,0.5,0,0.5,true,3,4\r\n\
        \n\
        x,1,a,2,2.0,0,False,5,6\n";

#[test]
fn columns_are_found_by_name_and_tasks_by_first_appearance() {
    let f = read(GOOD).unwrap();
    assert_eq!(f.names, ["a", "b"]);
    assert_eq!(f.first_lines, [2, 3]);
    assert_eq!(f.max_action, 2);
    assert!(f.classes.is_none());
    let a = &f.tasks[0];
    assert_eq!((a.len(), a.state_dim()), (2, 2));
    assert_eq!(a.state(0), [1e-3, 0.25]);
    assert_eq!(a.next_state(1), [6.0, 1.0]);
    assert_eq!(a.actions(), [1, 2]);
    assert_eq!(a.absorbing(), [false, false]);
    assert_eq!(f.tasks[1].absorbing(), [true]);
    assert_eq!(f.tasks[1].rewards(), [0.5]);
}

#[test]
fn quoted_fields_may_hold_commas() {
    let f =
        read("task,class,action,reward,done,s_0,next_s_0\n\"a,1\",\"say \"\"hi\"\"\",0,1,0,1,2\n")
            .unwrap();
    assert_eq!(f.names, ["a,1"]);
    assert_eq!(f.classes.unwrap(), ["say \"hi\""]);
}

#[test]
fn written_files_read_back_bit_for_bit() {
    let mut t = TaskTransitions::new(2);
    let awkward = [0.1 + 0.2, -1e-310, 1.0 / 3.0, 6.02e23, -0.0, f64::MAX];
    for (i, v) in awkward.iter().enumerate() {
        t.push(&[*v, -v], i % 3, v / 7.0, &[v * 0.5, 1.0], i % 2 == 0);
    }
    let mut bytes = Vec::new();
    let names = vec!["t0".to_string()];
    write_transitions(
        &mut bytes,
        &names,
        std::slice::from_ref(&t),
        Some(&["c".into()]),
    )
    .unwrap();
    let f = read_transitions(&bytes[..], "x", 1 << 20).unwrap();
    let back = &f.tasks[0];
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    assert_eq!(bits(back.states()), bits(t.states()));
    assert_eq!(bits(back.rewards()), bits(t.rewards()));
    assert_eq!(back.absorbing(), t.absorbing());
    assert_eq!(back.actions(), t.actions());
    assert_eq!(f.classes.unwrap(), ["c"]);
}

#[test]
fn every_bad_input_names_its_line_and_column() {
    let head = "task,action,reward,done,s_0,next_s_0\n";
    let cases: [(String, &str); 12] = [
        (
            "task,action,done,s_0,next_s_0\na,0,0,1,1\n".into(),
            "missing column 'reward'",
        ),
        (
            format!("{head}a,0,1,0,1\n"),
            "line 2: 5 fields, the header has 6",
        ),
        (
            format!("{head}a,0,1,0,1,2\na,1.5,1,0,1,2\n"),
            "line 3, column 'action': '1.5' is not an action",
        ),
        (
            format!("{head}a,-1,1,0,1,2\n"),
            "line 2, column 'action': '-1'",
        ),
        (
            format!("{head}a,0,NaN,0,1,2\n"),
            "line 2, column 'reward': 'NaN' is not finite",
        ),
        (
            format!("{head}a,0,1,0,inf,2\n"),
            "line 2, column 's_0': 'inf' is not finite",
        ),
        (
            format!("{head}a,0,1,maybe,1,2\n"),
            "line 2, column 'done': 'maybe'",
        ),
        (
            format!("{head}a,0,x,0,1,2\n"),
            "line 2, column 'reward': 'x' is not a number",
        ),
        (
            "task,action,reward,done,s_0,s_1,next_s_0\n".into(),
            "widths must match",
        ),
        (
            "task,action,reward,done,s_0,s_2,next_s_0,next_s_2\n".into(),
            "missing column 's_1'",
        ),
        (
            "task,task,action,reward,done,s_0,next_s_0\n".into(),
            "'task' appears twice",
        ),
        (
            format!("{head}\"a,0,1,0,1,2\n"),
            "line 2: a quoted field is not closed",
        ),
    ];
    for (text, expected) in cases {
        let p = problem(&text);
        assert!(p.contains(expected), "{expected:?} not in {p:?}");
    }
    assert!(problem("").contains("empty"));
    assert!(problem(head).contains("no transitions"));
    let classes = "task,class,action,reward,done,s_0,next_s_0\na,x,0,1,0,1,2\na,y,0,1,0,1,2\n";
    assert!(problem(classes).contains("line 3, column 'class': task 'a' has class 'y'"));
}

#[test]
fn binary_or_endless_input_stops_early() {
    let zeros = vec![0u8; 3 << 20];
    let p = match read_transitions(&zeros[..], "x", 1 << 30) {
        Err(Error::Invalid(e)) => e.problem,
        other => panic!("{other:?}"),
    };
    assert!(p.contains("line 1: longer than"), "{p}");
    let p = match read_transitions(&[0xff, b'\n'][..], "x", 1 << 30) {
        Err(Error::Invalid(e)) => e.problem,
        other => panic!("{other:?}"),
    };
    assert!(p.contains("not UTF-8"), "{p}");
    let big = format!(
        "task,action,reward,done,s_0,next_s_0\n{}",
        "a,0,1,0,1,2\n".repeat(100)
    );
    let p = match read_transitions(big.as_bytes(), "x", 500) {
        Err(Error::Invalid(e)) => e.problem,
        other => panic!("{other:?}"),
    };
    assert!(p.contains("input limit of 500 bytes"), "{p}");
}
