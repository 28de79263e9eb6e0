//! EM per class of a fixed partition (docs/model.md §5.2 step 2): [`ResolvedPrior::fit_partition`]
//! and the cache [`PartitionFits`] through which [`crate::inference::mcmtl`] refits only the
//! classes whose members changed between outer iterations.

use std::collections::HashMap;

use crate::error::{Error, Result};
use crate::inference::averaging::KeptDraws;
use crate::inference::em::{EmSettings, fit_class, fit_classes};
use crate::inference::empirical::ResolvedPrior;
use crate::inference::gibbs::canonical_labels;
use crate::inference::mcmtl::{McmtlClass, McmtlFit};
use crate::model::TaskStats;

impl ResolvedPrior {
    /// EM per class for a fixed assignment (docs/model.md §5 step 2) under this prior, e.g.
    /// the "oracle" MCMTL given the true classes ([`ResolvedPrior::paper`] for the paper's
    /// model). Labels are compacted by first appearance; the scale is recorded in
    /// `prior_scale`.
    pub fn fit_partition(
        &self,
        stats: &[TaskStats],
        assignment: &[usize],
        em: &EmSettings,
    ) -> Result<McmtlFit> {
        PartitionFits::default().fit(stats, self, assignment, em)
    }
}

/// The EM fits of the classes of the last partition fitted, so that [`mcmtl`]'s next EM
/// step refits only the classes whose members changed (docs/model.md §5.2, step 2).
///
/// Exact: EM per class is deterministic given its members in ascending order, the resolved
/// prior and the EM settings, so a class with the same members gets bit for bit the fit it
/// would get again. Under a tied covariance the classes are fitted jointly, so only an
/// identical partition is reused. Only the last partition's classes are held, so memory stays
/// that of one fit.
#[derive(Debug, Default)]
pub(crate) struct PartitionFits {
    /// The last partition's classes.
    classes: Vec<McmtlClass>,
    /// The last partition's canonical labels.
    labels: Vec<usize>,
}

impl PartitionFits {
    /// [`ResolvedPrior::fit_partition`], reusing the classes of the previous call whose
    /// members are unchanged; `resolved` and `em` must be those of every earlier call.
    pub(crate) fn fit(
        &mut self,
        stats: &[TaskStats],
        resolved: &ResolvedPrior,
        assignment: &[usize],
        em: &EmSettings,
    ) -> Result<McmtlFit> {
        if assignment.len() != stats.len() {
            return Err(Error::invalid(
                "assignment",
                format!("{} labels for {} tasks", assignment.len(), stats.len()),
            ));
        }
        let labels = canonical_labels(assignment);
        let k = labels.iter().copied().max().map_or(0, |v| v + 1);
        let mut members_of: Vec<Vec<usize>> = vec![Vec::new(); k];
        for (t, &c) in labels.iter().enumerate() {
            members_of[c].push(t);
        }
        let classes = if labels == self.labels {
            self.classes.clone()
        } else if resolved.prior.settings().tied {
            let refs: Vec<&TaskStats> = stats.iter().collect();
            fit_classes(&refs, &labels, &resolved.prior, em)?
                .into_iter()
                .zip(members_of)
                .map(|(mut fit, members)| {
                    fit.prior_scale = resolved.scale;
                    McmtlClass { members, fit }
                })
                .collect()
        } else {
            // A class is named by its first member: classes of one partition are disjoint.
            let old_by_first: HashMap<usize, &McmtlClass> = self
                .classes
                .iter()
                .filter_map(|old| old.members.first().map(|&t| (t, old)))
                .collect();
            members_of
                .into_iter()
                .map(|members| {
                    let old = members.first().and_then(|t| old_by_first.get(t));
                    if let Some(old) = old.filter(|old| old.members == members) {
                        return Ok((*old).clone());
                    }
                    let refs: Vec<&TaskStats> = members.iter().map(|&t| &stats[t]).collect();
                    fit_class(&refs, &resolved.prior, em).map(|mut fit| {
                        fit.prior_scale = resolved.scale;
                        McmtlClass { members, fit }
                    })
                })
                .collect::<Result<Vec<_>>>()?
        };
        self.classes = classes.clone();
        self.labels = labels.clone();
        Ok(McmtlFit {
            assignment: labels,
            classes,
            trace: Vec::new(),
            tau: None,
            prior_scale: resolved.scale,
            kept: KeptDraws::new(),
            pooling: None,
        })
    }
}
