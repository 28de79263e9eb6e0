//! The three learners compared throughout bmtl, and their per-task weight estimates as
//! plain vectors (what policy iteration, the benchmarks and the dashboard consume).

use std::fmt;

use nalgebra::DVector;
use serde::{Deserialize, Serialize};

use crate::error::Result;
use crate::inference::em::{ClassFit, EmSettings, scmtl_with, stl_with};
use crate::model::{Hyperprior, ModelSettings, TaskStats};

/// A learner: STL, SCMTL or MCMTL.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Single-task learning: EM on each task alone (docs/model.md §4).
    Stl,
    /// One shared class: EM for its MAP parameters (docs/model.md §4).
    Scmtl,
    /// Dirichlet-process classes: EM per class alternated with Gibbs (docs/model.md §5).
    Mcmtl,
}

impl Method {
    /// The three methods in table order.
    pub const ALL: [Method; 3] = [Method::Stl, Method::Scmtl, Method::Mcmtl];

    /// The method's position in [`Method::ALL`] (for per-method arrays).
    pub fn index(self) -> usize {
        self as usize
    }
}

impl fmt::Display for Method {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Method::Stl => "STL",
            Method::Scmtl => "SCMTL",
            Method::Mcmtl => "MCMTL",
        })
    }
}

/// STL's posterior means `μ_wm` under `model`, each task fitted alone.
pub fn stl_means(
    stats: &[TaskStats],
    prior: &Hyperprior,
    model: &ModelSettings,
    em: &EmSettings,
) -> Result<Vec<DVector<f64>>> {
    Ok(stl_with(stats, prior, model, em)?
        .into_iter()
        .flat_map(ClassFit::means)
        .collect())
}

/// SCMTL's posterior means `μ_wm` under `model`, all tasks in one class.
pub fn scmtl_means(
    stats: &[TaskStats],
    prior: &Hyperprior,
    model: &ModelSettings,
    em: &EmSettings,
) -> Result<Vec<DVector<f64>>> {
    Ok(scmtl_with(stats, prior, model, em)?.means())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn index_matches_the_table_order() {
        for (i, m) in Method::ALL.iter().enumerate() {
            assert_eq!(m.index(), i);
        }
        assert_eq!(Method::Mcmtl.to_string(), "MCMTL");
        assert_eq!(serde_json::to_string(&Method::Scmtl).unwrap(), "\"scmtl\"");
    }
}
