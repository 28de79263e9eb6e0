//! The Q-function estimator of a policy-iteration step (docs/model.md §8, §11): plain LSTD-Q
//! on each task alone (`lspi`, the single-task baseline of Lagoudakis & Parr 2003), or one of
//! the Bayesian methods STL, SCMTL, MCMTL. Used by [`crate::rl::PolicyIteration`] and the
//! pendulum reproduction.

use std::fmt;

use serde::{Deserialize, Serialize};

use crate::inference::Method;

/// The Q-function estimator of a policy-iteration step: plain LSTD-Q, or a Bayesian
/// [`Method`].
///
/// `lspi` is kept beside [`Method`] rather than inside it: it has no prior, no EM and no
/// classes, so the inference layer (and everything that consumes a fitted model) never
/// meets it; only the evaluation step of policy iteration chooses between the two.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Estimator {
    /// Plain LSTD-Q on each task alone: `w = A⁺ b` (docs/model.md §11).
    Lspi,
    /// A Bayesian method on the tasks' `lstd` statistics.
    Bayesian(Method),
}

impl Estimator {
    /// Every estimator in table order: the Bayesian methods in [`Method::ALL`] order, then
    /// `lspi` (so a Bayesian method's position is its [`Method::index`]).
    pub const ALL: [Estimator; 4] = [
        Estimator::Bayesian(Method::Stl),
        Estimator::Bayesian(Method::Scmtl),
        Estimator::Bayesian(Method::Mcmtl),
        Estimator::Lspi,
    ];

    /// The estimator's position in [`Estimator::ALL`] (for per-estimator arrays and figure styles).
    pub fn index(self) -> usize {
        match self {
            Estimator::Bayesian(method) => method.index(),
            Estimator::Lspi => Method::ALL.len(),
        }
    }
}

impl From<Method> for Estimator {
    fn from(method: Method) -> Self {
        Estimator::Bayesian(method)
    }
}

impl fmt::Display for Estimator {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Estimator::Lspi => f.write_str("lspi"),
            Estimator::Bayesian(method) => method.fmt(f),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_matches_the_table_order_and_bayesian_methods_keep_theirs() {
        for (i, estimator) in Estimator::ALL.iter().enumerate() {
            assert_eq!(estimator.index(), i);
        }
        for method in Method::ALL {
            assert_eq!(Estimator::from(method).index(), method.index());
            assert_eq!(Estimator::from(method).to_string(), method.to_string());
        }
        assert_eq!(Estimator::Lspi.to_string(), "lspi");
        assert_eq!(serde_json::to_string(&Estimator::Lspi).unwrap(), "\"lspi\"");
    }
}
