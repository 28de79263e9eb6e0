//! Matching found clusters to true classes (docs/model.md §7, §8): the found × true
//! contingency table and the Hungarian algorithm on it, so that the dashboard can name each
//! found class after the true class it recovers. Used by the dashboard's snapshot.

/// The contingency table of two labelings of the same items: `table[f][t]` counts the items
/// with found label `f` and true label `t`; (max found + 1) × (max true + 1), zeros allowed.
pub fn contingency(found: &[usize], truth: &[usize]) -> Vec<Vec<usize>> {
    let rows = found.iter().max().map_or(0, |&f| f + 1);
    let cols = truth.iter().max().map_or(0, |&t| t + 1);
    let mut table = vec![vec![0; cols]; rows];
    for (&f, &t) in found.iter().zip(truth) {
        table[f][t] += 1;
    }
    table
}

/// A maximum-weight assignment of rows to columns of a non-negative `weights` matrix (rows
/// of equal length): `result[r]` is the column of row `r`, `None` when there are more rows
/// than columns and row `r` is left out. Each column is used at most once.
///
/// # Formula
///
/// ```text
/// maximise Σ_r w[r][σ(r)] over injective σ  ⇔  minimise Σ_r (W − w[r][σ(r)]),  W = max w
/// ```
///
/// solved by the Hungarian (Kuhn–Munkres) algorithm with row/column potentials on the
/// square matrix padded with zero-weight rows or columns: O(n³) for n = max(rows, cols).
pub fn max_weight_assignment(weights: &[Vec<usize>]) -> Vec<Option<usize>> {
    let rows = weights.len();
    let cols = weights.first().map_or(0, Vec::len);
    let n = rows.max(cols);
    if n == 0 {
        return Vec::new();
    }
    let top = weights.iter().flatten().copied().max().unwrap_or(0) as i64;
    let cost = |r: usize, c: usize| -> i64 {
        let w = if r < rows && c < cols {
            weights[r][c] as i64
        } else {
            0
        };
        top - w
    };
    // 1-based potentials u (rows), v (columns); way[c] = previous column on the
    // alternating path; owner[c] = row matched to column c (0 = none).
    let mut u = vec![0i64; n + 1];
    let mut v = vec![0i64; n + 1];
    let mut owner = vec![0usize; n + 1];
    let mut way = vec![0usize; n + 1];
    for r in 1..=n {
        owner[0] = r;
        let mut column = 0;
        let mut slack = vec![i64::MAX; n + 1];
        let mut used = vec![false; n + 1];
        loop {
            used[column] = true;
            let row = owner[column];
            let mut delta = i64::MAX;
            let mut next = 0;
            for c in 1..=n {
                if used[c] {
                    continue;
                }
                let reduced = cost(row - 1, c - 1) - u[row] - v[c];
                if reduced < slack[c] {
                    slack[c] = reduced;
                    way[c] = column;
                }
                if slack[c] < delta {
                    delta = slack[c];
                    next = c;
                }
            }
            for c in 0..=n {
                if used[c] {
                    u[owner[c]] += delta;
                    v[c] -= delta;
                } else {
                    slack[c] -= delta;
                }
            }
            column = next;
            if owner[column] == 0 {
                break;
            }
        }
        while column != 0 {
            let previous = way[column];
            owner[column] = owner[previous];
            column = previous;
        }
    }
    let mut result = vec![None; rows];
    for (c, &r) in owner.iter().enumerate().skip(1) {
        if (1..=rows).contains(&r) && c <= cols {
            result[r - 1] = Some(c - 1);
        }
    }
    result
}

/// The display label of every found class: the true class it is matched to by
/// [`max_weight_assignment`] on the [`contingency`] table, or — for found classes left
/// unmatched or matched to a true class they share no item with — new labels
/// `n_true, n_true + 1, …` in order of the found label. `result[f]` is the label of found
/// class `f`; labels are distinct.
pub fn matched_labels(found: &[usize], truth: &[usize]) -> Vec<usize> {
    let table = contingency(found, truth);
    let n_true = table.first().map_or(0, Vec::len);
    let assignment = max_weight_assignment(&table);
    let mut next = n_true;
    assignment
        .iter()
        .enumerate()
        .map(|(f, column)| match column {
            Some(t) if table[f][*t] > 0 => *t,
            _ => {
                next += 1;
                next - 1
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// The best total weight over every injective row → column map, by enumeration.
    fn brute_force_best(weights: &[Vec<usize>]) -> usize {
        fn go(weights: &[Vec<usize>], row: usize, used: &mut Vec<bool>) -> usize {
            if row == weights.len() {
                return 0;
            }
            // Leaving a row out is allowed only when it cannot get a column of its own.
            let free = used.iter().filter(|u| !**u).count();
            let rows_left = weights.len() - row;
            let mut best = if rows_left > free {
                go(weights, row + 1, used)
            } else {
                0
            };
            for c in 0..used.len() {
                if !used[c] {
                    used[c] = true;
                    best = best.max(weights[row][c] + go(weights, row + 1, used));
                    used[c] = false;
                }
            }
            best
        }
        let cols = weights.first().map_or(0, Vec::len);
        go(weights, 0, &mut vec![false; cols])
    }

    fn total(weights: &[Vec<usize>], assignment: &[Option<usize>]) -> usize {
        assignment
            .iter()
            .enumerate()
            .filter_map(|(r, c)| c.map(|c| weights[r][c]))
            .sum()
    }

    #[test]
    fn hungarian_matches_brute_force_on_random_rectangular_tables() {
        let mut rng = ChaCha8Rng::seed_from_u64(14);
        for _ in 0..300 {
            let rows = rng.random_range(1..=6);
            let cols = rng.random_range(1..=6);
            let weights: Vec<Vec<usize>> = (0..rows)
                .map(|_| (0..cols).map(|_| rng.random_range(0..8)).collect())
                .collect();
            let assignment = max_weight_assignment(&weights);
            assert_eq!(assignment.len(), rows);
            let mut columns: Vec<usize> = assignment.iter().flatten().copied().collect();
            assert_eq!(columns.len(), rows.min(cols), "{weights:?}");
            columns.sort_unstable();
            columns.dedup();
            assert_eq!(columns.len(), rows.min(cols), "columns used once");
            assert_eq!(
                total(&weights, &assignment),
                brute_force_best(&weights),
                "{weights:?}"
            );
        }
    }

    #[test]
    fn contingency_counts_pairs() {
        let table = contingency(&[0, 0, 1, 2, 2, 2], &[1, 1, 0, 0, 1, 0]);
        assert_eq!(table, [vec![0, 2], vec![1, 0], vec![2, 1]]);
        assert!(contingency(&[], &[]).is_empty());
    }

    #[test]
    fn a_perfect_recovery_reads_as_the_true_labels() {
        // Found labels by first appearance: found 0 is true 3, found 1 is true 0, …
        let truth = [3, 3, 0, 2, 1, 0];
        let found = [0, 0, 1, 2, 3, 1];
        let labels = matched_labels(&found, &truth);
        assert_eq!(labels, [3, 0, 2, 1]);
        let shown: Vec<usize> = found.iter().map(|&f| labels[f]).collect();
        assert_eq!(shown, truth);
    }

    #[test]
    fn extra_found_classes_get_new_labels_after_the_true_ones() {
        // Two true classes split into four found ones: the bigger part of each keeps its
        // true label, the others become c3 and c4 (labels 2 and 3) in found order.
        let truth = [0, 0, 0, 1, 1, 1, 1];
        let found = [0, 1, 1, 2, 3, 3, 3];
        assert_eq!(matched_labels(&found, &truth), [2, 0, 3, 1]);
        // One found class for two true ones: it takes the true class it holds most of.
        assert_eq!(matched_labels(&[0, 0, 0], &[1, 1, 0]), [1]);
    }
}
