//! The 30 features of the pendulum Q-function (docs/model.md §8): one block of 10 per action, a
//! constant then 9 Gaussian RBFs of the state.

use nalgebra::{DVector, Vector2};

use crate::env::N_ACTIONS;

/// Number of RBFs per block.
pub const N_RBF: usize = 9;
/// Length of one action's block: the constant 1 and the RBFs.
pub const BLOCK_LEN: usize = N_RBF + 1;
/// d = 30.
pub const FEATURE_DIM: usize = BLOCK_LEN * N_ACTIONS;

const ANGLE_CENTRES: [f64; 3] = [
    -std::f64::consts::FRAC_PI_4,
    0.0,
    std::f64::consts::FRAC_PI_4,
];
const VELOCITY_CENTRES: [f64; 3] = [-1.0, 0.0, 1.0];

/// The RBF centres `c_i ∈ {−π/4, 0, π/4} × {−1, 0, 1}`, angle-major: `c_{3a+v}`.
pub const RBF_CENTRES: [(f64, f64); N_RBF] = {
    let mut out = [(0.0, 0.0); N_RBF];
    let mut i = 0;
    while i < N_RBF {
        out[i] = (ANGLE_CENTRES[i / 3], VELOCITY_CENTRES[i % 3]);
        i += 1;
    }
    out
};

/// The block of one state, shared by the three actions: `(1, exp(−‖s − c_i‖²/2))`.
pub type StateBlock = [f64; BLOCK_LEN];

/// The state block, computed once per state and reused for every action.
///
/// # Formula
///
/// `exp(−‖s − c‖²/2) = exp(−(θ − c_θ)²/2) · exp(−(θ̇ − c_θ̇)²/2)`: 6 exponentials for the
/// 9 RBFs (docs/model.md §8).
#[inline]
pub fn state_block(state: Vector2<f64>) -> StateBlock {
    let angle = ANGLE_CENTRES.map(|c| (-(state.x - c).powi(2) / 2.0).exp());
    let velocity = VELOCITY_CENTRES.map(|c| (-(state.y - c).powi(2) / 2.0).exp());
    let mut block = [0.0; BLOCK_LEN];
    block[0] = 1.0;
    for i in 0..N_RBF {
        block[i + 1] = angle[i / 3] * velocity[i % 3];
    }
    block
}

/// The full feature vector φ(s, a) ∈ R^30: the state block at `10a..10a+9`, zeros elsewhere.
pub fn feature_vector(state: Vector2<f64>, action: usize) -> DVector<f64> {
    let mut phi = DVector::zeros(FEATURE_DIM);
    phi.as_mut_slice()[BLOCK_LEN * action..BLOCK_LEN * (action + 1)]
        .copy_from_slice(&state_block(state));
    phi
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn block_layout_follows_spec() {
        let s = Vector2::new(0.3, -0.7);
        for a in 0..N_ACTIONS {
            let phi = feature_vector(s, a);
            for (j, &v) in phi.iter().enumerate() {
                let (block, k) = (j / BLOCK_LEN, j % BLOCK_LEN);
                let expected = if block != a {
                    0.0
                } else if k == 0 {
                    1.0
                } else {
                    let (ct, cv) = RBF_CENTRES[k - 1];
                    (-((s.x - ct).powi(2) + (s.y - cv).powi(2)) / 2.0).exp()
                };
                assert!(
                    (v - expected).abs() < 1e-15,
                    "φ[{j}] = {v}, want {expected}"
                );
            }
        }
        // The RBF at the centre (0, 0) is entry 5 of the block and equals 1 at s = 0.
        assert_eq!(RBF_CENTRES[4], (0.0, 0.0));
        assert_eq!(state_block(Vector2::zeros())[5], 1.0);
    }
}
