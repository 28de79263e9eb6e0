//! The class births, deaths and merges between two consecutive Gibbs sweeps, for the event
//! log: old and new classes paired by the tasks they share (the matching is
//! [`crate::benchmark::max_weight_assignment`]'s).

use crate::benchmark::{contingency, max_weight_assignment};
use crate::dashboard::snapshot::schema::LogKind;

/// Births, deaths and merges of classes from one assignment to the next (raw labels, with
/// the matched labels each is shown under). Old and new classes are paired by the most
/// tasks they share ([`max_weight_assignment`] on the old × new contingency table); a new
/// class without a partner sharing a task is born; an old one without such a partner
/// merged into the new class that got all its tasks, or dissolved when they spread out.
pub fn class_changes(
    before: &[usize],
    before_labels: &[usize],
    after: &[usize],
    after_labels: &[usize],
) -> Vec<LogKind> {
    let label = |labels: &[usize], c: usize| labels.get(c).copied().unwrap_or(c);
    let sizes = |classes: &[usize]| {
        let mut sizes = vec![0; classes.iter().max().map_or(0, |&c| c + 1)];
        for &c in classes {
            sizes[c] += 1;
        }
        sizes
    };
    let new_sizes = sizes(after);
    if before.len() != after.len() {
        // The first sweep of a run: every class is new.
        return (0..new_sizes.len())
            .map(|c| LogKind::ClassBorn {
                class: label(after_labels, c),
                size: new_sizes[c],
            })
            .collect();
    }
    let table = contingency(before, after);
    let pairs = max_weight_assignment(&table);
    let mut partnered = vec![false; new_sizes.len()];
    let mut changes = Vec::new();
    for (old, partner) in pairs.iter().enumerate() {
        match partner {
            Some(new) if table[old][*new] > 0 => partnered[*new] = true,
            _ => {
                let size: usize = table[old].iter().sum();
                if size == 0 {
                    continue;
                }
                let targets: Vec<usize> = (0..new_sizes.len())
                    .filter(|&new| table[old][new] > 0)
                    .collect();
                changes.push(match targets[..] {
                    [into] => LogKind::Merged {
                        from: label(before_labels, old),
                        size,
                        into: label(after_labels, into),
                        total: new_sizes[into],
                    },
                    _ => LogKind::ClassDied {
                        class: label(before_labels, old),
                        size,
                    },
                });
            }
        }
    }
    for (new, &size) in new_sizes.iter().enumerate() {
        if !partnered[new] && size > 0 {
            changes.push(LogKind::ClassBorn {
                class: label(after_labels, new),
                size,
            });
        }
    }
    changes
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn class_changes_name_births_merges_and_dissolutions() {
        // Classes 0 = {0, 1}, 1 = {2}, 2 = {3, 4, 5}; labels shown as given.
        let before = [0, 0, 1, 2, 2, 2];
        let labels = [0, 1, 2];
        // Task 2 joins class 0 (class 1 merges into it); task 3 leaves class 2 for a new one.
        let after = [0, 0, 0, 1, 2, 2];
        let changes = class_changes(&before, &labels, &after, &[0, 3, 1]);
        assert_eq!(
            changes,
            [
                LogKind::Merged {
                    from: 1,
                    size: 1,
                    into: 0,
                    total: 3
                },
                LogKind::ClassBorn { class: 3, size: 1 },
            ]
        );
        // Class 2 = {6, 7} goes to both remaining classes.
        let spread = class_changes(
            &[0, 0, 0, 1, 1, 1, 2, 2],
            &[0, 1, 2],
            &[0, 0, 0, 1, 1, 1, 0, 1],
            &[0, 1],
        );
        assert!(
            spread == [LogKind::ClassDied { class: 2, size: 2 }],
            "{spread:?}"
        );
        assert!(class_changes(&after, &[0, 1, 2], &after, &[0, 1, 2]).is_empty());
        assert_eq!(
            class_changes(&[], &[], &[0, 0], &[1]),
            [LogKind::ClassBorn { class: 1, size: 2 }]
        );
    }
}
