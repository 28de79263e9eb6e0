//! Posterior averaging over MCMTL's kept Gibbs draws (docs/model.md §10.5): which sweeps of
//! the last outer iteration are kept, the co-clustering matrix `P_ij` they give, and the
//! point partition of least Binder loss. Used by [`crate::inference::mcmtl`] (the returned
//! partition) and by the averaged transfer ([`crate::inference::AveragedTransfer`]).
//!
//! Kept draws are stored once per distinct partition with a count, within a label budget
//! (the thinning doubles past it), and the Binder loss is computed from contingency tables
//! when M is large, so memory stays bounded (no M×M matrix) however many tasks.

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
        Schedule {
            burn_in: self.burn_in_sweeps(sweeps),
            sweeps,
            thin: self.thin,
        }
        .keeps(s)
    }

    /// B = ⌊burn_in · S⌋ of an outer iteration of `sweeps` = S sweeps.
    fn burn_in_sweeps(&self, sweeps: usize) -> usize {
        (self.burn_in * sweeps as f64).floor() as usize
    }
}

/// The most task labels [`KeptDraws::offer`] stores (U distinct partitions × M tasks ≤ this,
/// 64 MB of labels): past it the thinning is doubled (see [`KeptDraws`]). A run whose
/// distinct kept draws fit is unaffected.
pub const KEPT_LABEL_BUDGET: usize = 1 << 23;

/// Up to this many tasks the Binder search may count pairs in an M×M matrix (8 MB at 1024);
/// beyond it, or when there are fewer distinct draws than tasks, it uses contingency tables.
/// The two routes give the same integer loss, so the choice never changes a result: it only
/// picks the cheaper one (`O(U·M²)` time and `M²` memory against `O(U²·M)` time).
pub const PAIR_COUNTS_MAX_TASKS: usize = 1024;

/// Which sweeps are kept: after `burn_in`, those `s ≤ sweeps` with `(sweeps − s) % thin = 0`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Schedule {
    burn_in: usize,
    sweeps: usize,
    thin: usize,
}

impl Schedule {
    fn keeps(&self, s: usize) -> bool {
        s > self.burn_in
            && self
                .sweeps
                .checked_sub(s)
                .is_some_and(|d| d.is_multiple_of(self.thin))
    }
}

/// The kept draws `c^(1), …, c^(L)`: each distinct partition (canonical labels) once, in
/// order of first appearance, with how many kept draws it was, and the sweep of every kept
/// draw.
///
/// [`KeptDraws::offer`] keeps the sweeps [`AveragingSettings::keeps`] names, within
/// [`KEPT_LABEL_BUDGET`]: when a new distinct draw would take U·M past it, the thinning Δ is
/// doubled — only the kept sweeps with `(S − s) % 2Δ = 0` stay (the last sweep among them),
/// the partitions no longer used are dropped, and later sweeps are kept on 2Δ — as often as
/// needed. The draws are then exactly those of a run with that thinning from the start
/// ([`KeptDraws::thin_used`]).
#[derive(Debug, Clone, PartialEq)]
pub struct KeptDraws {
    partitions: Vec<Vec<usize>>,
    hashes: Vec<u64>,
    counts: Vec<usize>,
    /// Hash of the labels → the partitions with that hash.
    index: HashMap<u64, Vec<usize>>,
    /// `(sweep, partition)` of every kept draw, in order.
    draws: Vec<(usize, usize)>,
    schedule: Schedule,
    /// The most labels stored, [`KEPT_LABEL_BUDGET`] unless set otherwise.
    label_budget: usize,
}

impl Default for KeptDraws {
    fn default() -> Self {
        Self::new()
    }
}

impl KeptDraws {
    /// No draws yet, for draws the caller chooses ([`KeptDraws::push`]); thinning 1.
    pub fn new() -> Self {
        Self::with_schedule(Schedule {
            burn_in: 0,
            sweeps: 0,
            thin: 1,
        })
    }

    /// No draws yet, for an outer iteration of `sweeps` sweeps kept as `settings` says.
    pub fn for_sweeps(settings: &AveragingSettings, sweeps: usize) -> Self {
        Self::with_schedule(Schedule {
            burn_in: settings.burn_in_sweeps(sweeps),
            sweeps,
            thin: settings.thin,
        })
    }

    /// The same with another label budget (≥ M keeps at least one draw in any case).
    pub fn with_label_budget(mut self, labels: usize) -> Self {
        self.label_budget = labels;
        self
    }

    fn with_schedule(schedule: Schedule) -> Self {
        KeptDraws {
            partitions: Vec::new(),
            hashes: Vec::new(),
            counts: Vec::new(),
            index: HashMap::new(),
            draws: Vec::new(),
            schedule,
            label_budget: KEPT_LABEL_BUDGET,
        }
    }

    /// Keeps one draw (any labels; stored canonically), whatever its sweep, without budget.
    pub fn push(&mut self, assignment: &[usize]) {
        let labels = canonical_labels(assignment);
        let sweep = self.draws.last().map_or(1, |d| d.0 + 1);
        let hash = hash_of(&labels);
        let found = self.find(hash, &labels);
        self.record(sweep, labels, hash, found);
    }

    /// Offers the draw of sweep `sweep` (from 1): kept if the sweep is on the schedule,
    /// doubling the thinning first when a new distinct draw would exceed the label budget.
    /// Returns whether it was kept.
    pub fn offer(&mut self, sweep: usize, assignment: &[usize]) -> bool {
        if !self.schedule.keeps(sweep) {
            return false;
        }
        let labels = canonical_labels(assignment);
        let hash = hash_of(&labels);
        let found = self.find(hash, &labels);
        if found.is_none() {
            while !self.partitions.is_empty()
                && (self.partitions.len() + 1).saturating_mul(labels.len()) > self.label_budget
                && self.schedule.keeps(sweep)
            {
                self.double_thin();
            }
            if !self.schedule.keeps(sweep) {
                return false;
            }
        }
        self.record(sweep, labels, hash, found);
        true
    }

    /// Δ actually used: the settings' thinning, doubled as often as the budget needed.
    pub fn thin_used(&self) -> usize {
        self.schedule.thin
    }

    fn find(&self, hash: u64, labels: &[usize]) -> Option<usize> {
        self.index
            .get(&hash)?
            .iter()
            .copied()
            .find(|&k| self.partitions[k] == labels)
    }

    fn record(&mut self, sweep: usize, labels: Vec<usize>, hash: u64, found: Option<usize>) {
        let k = found.unwrap_or_else(|| {
            self.partitions.push(labels);
            self.hashes.push(hash);
            self.counts.push(0);
            let k = self.partitions.len() - 1;
            self.index.entry(hash).or_default().push(k);
            k
        });
        self.counts[k] += 1;
        self.draws.push((sweep, k));
    }

    /// Doubles Δ and keeps only the draws on it, renumbered by first appearance.
    fn double_thin(&mut self) {
        self.schedule.thin = self.schedule.thin.saturating_mul(2);
        let mut old: Vec<Option<Vec<usize>>> = std::mem::take(&mut self.partitions)
            .into_iter()
            .map(Some)
            .collect();
        let hashes = std::mem::take(&mut self.hashes);
        let draws = std::mem::take(&mut self.draws);
        let mut renumbered: Vec<Option<usize>> = vec![None; old.len()];
        self.counts.clear();
        self.index.clear();
        for (sweep, k) in draws {
            if !self.schedule.keeps(sweep) {
                continue;
            }
            let found = renumbered[k];
            if found.is_none() {
                renumbered[k] = Some(self.partitions.len());
            }
            let labels = old[k].take().unwrap_or_default();
            self.record(sweep, labels, hashes[k], found);
        }
    }

    /// L, the number of kept draws.
    pub fn len(&self) -> usize {
        self.draws.len()
    }

    /// Whether no draw was kept.
    pub fn is_empty(&self) -> bool {
        self.draws.is_empty()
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
        self.draws
            .last()
            .map(|&(_, k)| self.partitions[k].as_slice())
    }

    fn tasks(&self) -> usize {
        self.partitions.first().map_or(0, Vec::len)
    }

    /// `L · P_ij`: the number of kept draws with `c_i = c_j` (M×M, symmetric, diagonal L).
    fn pair_counts(&self) -> DMatrix<usize> {
        let m = self.tasks();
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

    /// The co-clustering matrix `P_ij = (1/L) Σ_l 1[c_i^(l) = c_j^(l)]` (M×M, so M² memory:
    /// callers bound M; empty when no draw was kept).
    pub fn co_clustering(&self) -> DMatrix<f64> {
        let total = self.len() as f64;
        self.pair_counts().map(|c| c as f64 / total)
    }

    /// `L · Binder(c)` of every distinct partition, in order: by pair counts for few tasks
    /// (see [`PAIR_COUNTS_MAX_TASKS`]), else by contingency tables; the same integers.
    fn binder_counts_of_draws(&self) -> Vec<u128> {
        let m = self.tasks();
        if m <= PAIR_COUNTS_MAX_TASKS && m <= self.partitions.len() {
            self.binder_counts_by_pairs()
        } else {
            self.binder_counts_by_contingency()
        }
    }

    fn binder_counts_by_pairs(&self) -> Vec<u128> {
        let counts = self.pair_counts();
        let total = self.len();
        self.partitions
            .iter()
            .map(|p| binder_counts(p, &counts, total) as u128)
            .collect()
    }

    /// `L · Binder(c_k) = A + L·B_k − 2·C_k` with `A = Σ_l w_l B_l`, `B = pairs(·)` and
    /// `C_k = Σ_l w_l · pairs(c_k ∧ c_l)` (the pairs together in both), U²/2 tables.
    fn binder_counts_by_contingency(&self) -> Vec<u128> {
        let u = self.partitions.len();
        let mut table = Contingency::new(self.tasks());
        let mut shared = vec![0u64; u * u];
        for k in 0..u {
            let groups = Groups::of(&self.partitions[k]);
            for l in k..u {
                let c = table.shared_pairs(&groups, &self.partitions[l]);
                shared[k * u + l] = c;
                shared[l * u + k] = c;
            }
        }
        let pairs: Vec<u64> = (0..u).map(|k| shared[k * u + k]).collect();
        let weighted = |k: usize| -> u128 {
            self.counts
                .iter()
                .enumerate()
                .map(|(l, &w)| w as u128 * u128::from(shared[k * u + l]))
                .sum()
        };
        let a: u128 = (0..u)
            .map(|l| self.counts[l] as u128 * u128::from(pairs[l]))
            .sum();
        let total = self.len() as u128;
        (0..u)
            .map(|k| a + total * u128::from(pairs[k]) - 2 * weighted(k))
            .collect()
    }

    /// `L · Binder(c)` of any partition by contingency tables (`O(U·M)`).
    fn binder_counts_of(&self, c: &[usize]) -> u128 {
        let mut table = Contingency::new(c.len());
        let groups = Groups::of(&canonical_labels(c));
        let (mut a, mut shared) = (0u128, 0u128);
        for (p, &w) in self.partitions.iter().zip(&self.counts) {
            a += w as u128 * u128::from(Groups::of(p).pairs());
            shared += w as u128 * u128::from(table.shared_pairs(&groups, p));
        }
        a + self.len() as u128 * u128::from(groups.pairs()) - 2 * shared
    }

    /// The kept draw of least Binder loss `Σ_{i<j} |1[c_i = c_j] − P_ij|`, ties to the
    /// earliest draw, with its loss; `None` when empty. The loss is compared in whole
    /// counts (`L ×` the loss), so ties are exact.
    pub fn binder_point(&self) -> Option<(&[usize], f64)> {
        let total = self.len();
        let mut best: Option<(usize, u128)> = None;
        for (k, loss) in self.binder_counts_of_draws().into_iter().enumerate() {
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
        self.binder_counts_of(c) as f64 / self.len() as f64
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

fn hash_of(labels: &[usize]) -> u64 {
    use std::hash::{Hash, Hasher};
    let mut hasher = std::collections::hash_map::DefaultHasher::new();
    labels.hash(&mut hasher);
    hasher.finish()
}

/// The tasks of a partition grouped by class (canonical labels `0..K`).
struct Groups {
    /// Task indices, class by class.
    members: Vec<usize>,
    /// Class `k` is `members[ends[k − 1]..ends[k]]`.
    ends: Vec<usize>,
}

impl Groups {
    fn of(labels: &[usize]) -> Self {
        let classes = labels.iter().max().map_or(0, |&k| k + 1);
        let mut ends = vec![0usize; classes];
        for &k in labels {
            ends[k] += 1;
        }
        let mut start = 0;
        let mut next: Vec<usize> = ends
            .iter_mut()
            .map(|size| {
                let first = start;
                start += *size;
                *size = start;
                first
            })
            .collect();
        let mut members = vec![0usize; labels.len()];
        for (t, &k) in labels.iter().enumerate() {
            members[next[k]] = t;
            next[k] += 1;
        }
        Groups { members, ends }
    }

    fn classes(&self) -> impl Iterator<Item = &[usize]> {
        let starts = std::iter::once(0).chain(self.ends.iter().copied());
        starts.zip(&self.ends).map(|(s, &e)| &self.members[s..e])
    }

    /// `Σ_k size_k (size_k − 1) / 2`.
    fn pairs(&self) -> u64 {
        self.classes().map(|c| choose2(c.len() as u64)).sum()
    }
}

fn choose2(n: u64) -> u64 {
    n * n.saturating_sub(1) / 2
}

/// A scratch row of the contingency table of two partitions.
struct Contingency {
    cells: Vec<u64>,
}

impl Contingency {
    fn new(tasks: usize) -> Self {
        Contingency {
            cells: vec![0; tasks],
        }
    }

    /// The pairs of tasks together in both `groups`' partition and `labels` (canonical):
    /// `Σ_cells n (n − 1) / 2` over the contingency table, a class of `groups` at a time.
    fn shared_pairs(&mut self, groups: &Groups, labels: &[usize]) -> u64 {
        let mut pairs = 0;
        for class in groups.classes() {
            for &t in class {
                self.cells[labels[t]] += 1;
            }
            for &t in class {
                let cell = &mut self.cells[labels[t]];
                pairs += choose2(*cell);
                *cell = 0;
            }
        }
        pairs
    }
}

#[cfg(test)]
mod tests;
