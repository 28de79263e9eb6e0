//! The regression benchmark of the paper's §6.1 (docs/model.md §7): task classes read from
//! `assets/`, polynomial features, task generation with prefix-stable random streams
//! (docs/model.md §9), and the metrics (MSE, relative improvement, adjusted Rand index, mean ± s.e.,
//! the Hungarian matching of found to true classes).
//!
//! It produces [`crate::model::TaskStats`] for inference and knows nothing about RL.

pub mod classes;
pub mod features;
pub mod matching;
pub mod metrics;
pub mod tasks;

pub use classes::{DEFAULT_CLASSES_JSON, RegressionClasses, TaskClass};
pub use features::{DEGREE, POLYNOMIAL_DIM, design_matrix, polynomial_features};
pub use matching::{contingency, matched_labels, max_weight_assignment};
pub use metrics::{MeanSe, MseMetric, adjusted_rand_index, relative_improvement};
pub use tasks::{
    ClassChoice, RegressionTask, StreamId, StreamPurpose, TaskGenerator, regression_stats,
    test_inputs,
};
