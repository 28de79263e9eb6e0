//! Numerical building blocks that know nothing about the model: an SPD factor
//! (Cholesky-based solve, ln-det, rank-one update), ln Γ and ln Γ_d, log-sum-exp and
//! sampling from log-weights, a two-way choice from two log weights, the symmetric
//! pseudo-inverse, a minimum-norm least-squares solve and an allocation-free squared
//! distance.

mod logistic;
mod sampling;
mod spd;
mod special;
mod vector;

pub use logistic::TwoWay;
pub use sampling::{Categorical, ln_sum_exp, sample_ln_weights};
pub use spd::{MIN_NORM_RCOND, SpdFactor, min_norm_solve, pseudo_inverse_sym, symmetrize};
pub use special::{ln_gamma, ln_multigamma};
pub use vector::{squared_distance, squared_distance_to};
