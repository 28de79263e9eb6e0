//! Posterior averaging over MCMTL's kept Gibbs draws (docs/model.md §10.5): which sweeps of
//! the last outer iteration are kept, the co-clustering matrix `P_ij` they give, and the
//! point partition of least Binder loss. Used by [`crate::inference::mcmtl`] (the returned
//! partition) and by the averaged transfer ([`crate::inference::AveragedTransfer`]).
//!
//! Kept draws are stored once per distinct partition with a count, so memory and the
//! Binder search grow with the number of distinct partitions visited, not with L.

use std::collections::HashMap;

use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::inference::gibbs::canonical_labels;

/// Which kept draw MCMTL returns (and fits its classes on).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PointPartition {
    /// The kept draw of least Binder loss (docs/model.md §10.5; the default).
    #[default]
    Binder,
    /// The last Gibbs draw, as in the paper.
    LastDraw,
}

impl std::fmt::Display for PointPartition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            PointPartition::Binder => "binder",
            PointPartition::LastDraw => "last-draw",
        })
    }
}

/// Which sweeps of the last outer iteration are kept, and which partition is returned.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct AveragingSettings {
    /// B / S ∈ [0, 1): the fraction of the last outer iteration's S sweeps discarded as
    /// burn-in (B = ⌊fraction · S⌋).
    pub burn_in: f64,
    /// Δ ≥ 1: keep the draws of sweeps S, S − Δ, S − 2Δ, … after the burn-in.
    pub thin: usize,
    /// The returned partition.
    pub point: PointPartition,
}

impl Default for AveragingSettings {
    /// Half of the last outer iteration as burn-in, every later sweep kept, the Binder point.
    fn default() -> Self {
        AveragingSettings {
            burn_in: 0.5,
            thin: 1,
            point: PointPartition::Binder,
        }
    }
}

impl AveragingSettings {
    /// Checks every field; errors name it and the allowed range.
    pub fn validate(&self) -> Result<()> {
        if !(self.burn_in.is_finite() && (0.0..1.0).contains(&self.burn_in)) {
            return Err(Error::invalid(
                "averaging.burn_in",
                format!("{} must be in [0, 1)", self.burn_in),
            ));
        }
        if self.thin == 0 {
            return Err(Error::invalid("averaging.thin", "must be ≥ 1"));
        }
        Ok(())
    }

    /// Whether sweep `s` (from 1) of an outer iteration of `sweeps` sweeps is kept. The last
    /// sweep always is, so L ≥ 1.
    pub fn keeps(&self, s: usize, sweeps: usize) -> bool {
        let burn_in = (self.burn_in * sweeps as f64).floor() as usize;
        s > burn_in && (sweeps - s).is_multiple_of(self.thin)
    }
}

/// The kept draws `c^(1), …, c^(L)`: each distinct partition (canonical labels) once, in
/// order of first appearance, with how many kept draws it was.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct KeptDraws {
    partitions: Vec<Vec<usize>>,
    counts: Vec<usize>,
    index: HashMap<Vec<usize>, usize>,
    last: usize,
}

impl KeptDraws {
    /// No draws yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Keeps one draw (any labels; stored canonically).
    pub fn push(&mut self, assignment: &[usize]) {
        let labels = canonical_labels(assignment);
        let i = match self.index.get(&labels) {
            Some(&i) => i,
            None => {
                self.partitions.push(labels.clone());
                self.counts.push(0);
                self.index.insert(labels, self.partitions.len() - 1);
                self.partitions.len() - 1
            }
        };
        self.counts[i] += 1;
        self.last = i;
    }

    /// L, the number of kept draws.
    pub fn len(&self) -> usize {
        self.counts.iter().sum()
    }

    /// Whether no draw was kept.
    pub fn is_empty(&self) -> bool {
        self.counts.is_empty()
    }

    /// The distinct partitions with the fraction of kept draws each was, in order of first
    /// appearance; the fractions sum to 1.
    pub fn distinct(&self) -> impl Iterator<Item = (&[usize], f64)> {
        let total = self.len() as f64;
        self.partitions
            .iter()
            .zip(&self.counts)
            .map(move |(p, &c)| (p.as_slice(), c as f64 / total))
    }

    /// The last kept draw (the last sweep's), `None` when empty.
    pub fn last_draw(&self) -> Option<&[usize]> {
        self.partitions.get(self.last).map(Vec::as_slice)
    }

    /// `L · P_ij`: the number of kept draws with `c_i = c_j` (M×M, symmetric, diagonal L).
    fn pair_counts(&self) -> DMatrix<usize> {
        let m = self.partitions.first().map_or(0, Vec::len);
        let mut counts = DMatrix::zeros(m, m);
        for (p, &c) in self.partitions.iter().zip(&self.counts) {
            for i in 0..m {
                for j in 0..m {
                    if p[i] == p[j] {
                        counts[(i, j)] += c;
                    }
                }
            }
        }
        counts
    }

    /// The co-clustering matrix `P_ij = (1/L) Σ_l 1[c_i^(l) = c_j^(l)]` (M×M; empty when no
    /// draw was kept).
    pub fn co_clustering(&self) -> DMatrix<f64> {
        let total = self.len() as f64;
        self.pair_counts().map(|c| c as f64 / total)
    }

    /// The kept draw of least Binder loss `Σ_{i<j} |1[c_i = c_j] − P_ij|`, ties to the
    /// earliest draw, with its loss; `None` when empty. The loss is compared in whole
    /// counts (`L ×` the loss), so ties are exact.
    pub fn binder_point(&self) -> Option<(&[usize], f64)> {
        let counts = self.pair_counts();
        let total = self.len();
        let mut best: Option<(usize, usize)> = None;
        for (k, p) in self.partitions.iter().enumerate() {
            let loss = binder_counts(p, &counts, total);
            if best.is_none_or(|(_, b)| loss < b) {
                best = Some((k, loss));
            }
        }
        best.map(|(k, loss)| (self.partitions[k].as_slice(), loss as f64 / total as f64))
    }

    /// The partition `rule` picks, `None` when empty.
    pub fn point(&self, rule: PointPartition) -> Option<&[usize]> {
        match rule {
            PointPartition::Binder => self.binder_point().map(|(p, _)| p),
            PointPartition::LastDraw => self.last_draw(),
        }
    }

    /// The Binder loss of any partition `c` against these draws.
    pub fn binder_loss(&self, c: &[usize]) -> f64 {
        let total = self.len();
        binder_counts(c, &self.pair_counts(), total) as f64 / total as f64
    }
}

/// `L · Binder(c) = Σ_{i<j} |L · 1[c_i = c_j] − L · P_ij|`, from the pair counts.
fn binder_counts(c: &[usize], counts: &DMatrix<usize>, total: usize) -> usize {
    let mut loss = 0;
    for i in 0..c.len() {
        for j in i + 1..c.len() {
            let n = counts[(i, j)];
            loss += if c[i] == c[j] { total - n } else { n };
        }
    }
    loss
}

#[cfg(test)]
mod tests {
    use super::*;

    fn draws(list: &[&[usize]]) -> KeptDraws {
        let mut kept = KeptDraws::new();
        for d in list {
            kept.push(d);
        }
        kept
    }

    #[test]
    fn co_clustering_counts_pairs_over_draws() {
        let kept = draws(&[&[0, 0, 1], &[3, 3, 3], &[1, 0, 0], &[0, 0, 1]]);
        assert_eq!(kept.len(), 4);
        assert_eq!(kept.distinct().count(), 3);
        let p = kept.co_clustering();
        let expected =
            DMatrix::from_row_slice(3, 3, &[1.0, 0.75, 0.25, 0.75, 1.0, 0.5, 0.25, 0.5, 1.0]);
        assert_eq!(p, expected);
        assert_eq!(kept.last_draw(), Some(&[0, 0, 1][..]));
    }

    #[test]
    fn binder_picks_the_draw_closest_to_the_pairwise_posterior() {
        // Four tasks; {0,1} are together in 4 of 5 draws, {2,3} in 3 of 5, and {0,1,2,3}
        // only once. P: p01 = 0.8, p23 = 0.6, p02 = p03 = p12 = p13 = 0.2.
        // Loss of {01}{23}: 0.2 + 0.4 + 4·0.2 = 1.4; of {01}{2}{3}: 0.2 + 0.6 + 0.8 = 1.6;
        // of {0123}: 0.2 + 0.4 + 4·0.8 = 3.8; of {0}{1}{23}: 0.8 + 0.4 + 0.8 = 2.0.
        let kept = draws(&[
            &[0, 1, 2, 2],
            &[0, 0, 1, 2],
            &[0, 0, 0, 0],
            &[0, 0, 1, 1],
            &[0, 0, 1, 2],
        ]);
        let (point, loss) = kept.binder_point().unwrap();
        assert_eq!(point, &[0, 0, 1, 1]);
        assert!((loss - 1.4).abs() < 1e-12, "{loss}");
        assert!((kept.binder_loss(&[0, 0, 1, 2]) - 1.6).abs() < 1e-12);
        assert!((kept.binder_loss(&[0, 0, 0, 0]) - 3.8).abs() < 1e-12);
        assert!((kept.binder_loss(&[0, 1, 2, 2]) - 2.0).abs() < 1e-12);
        assert_eq!(
            kept.point(PointPartition::LastDraw),
            Some(&[0, 0, 1, 2][..])
        );
    }

    #[test]
    fn binder_ties_go_to_the_earliest_draw() {
        let kept = draws(&[&[0, 1], &[0, 0]]);
        assert_eq!(kept.binder_point().unwrap().0, &[0, 1]);
        let kept = draws(&[&[0, 0], &[0, 1]]);
        assert_eq!(kept.binder_point().unwrap().0, &[0, 0]);
    }

    #[test]
    fn kept_sweeps_follow_burn_in_and_thinning_and_include_the_last() {
        let s = AveragingSettings {
            burn_in: 0.5,
            thin: 3,
            point: PointPartition::Binder,
        };
        let kept: Vec<usize> = (1..=10).filter(|&k| s.keeps(k, 10)).collect();
        assert_eq!(kept, vec![7, 10]);
        let every = AveragingSettings {
            burn_in: 0.0,
            thin: 1,
            ..s
        };
        assert_eq!((1..=4).filter(|&k| every.keeps(k, 4)).count(), 4);
        let last = AveragingSettings {
            thin: usize::MAX,
            ..s
        };
        assert_eq!(
            (1..=4).filter(|&k| last.keeps(k, 4)).collect::<Vec<_>>(),
            [4]
        );
        assert!(AveragingSettings { burn_in: 1.0, ..s }.validate().is_err());
        assert!(AveragingSettings { thin: 0, ..s }.validate().is_err());
    }
}
