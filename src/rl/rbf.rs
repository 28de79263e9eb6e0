//! Radial-basis feature maps φ(s, a) for any state dimension k and A discrete actions
//! (docs/learn.md): per action one block of an optional constant and C Gaussian RBFs of the
//! state, zeros in the other actions' blocks. The pendulum's Lagoudakis–Parr features are
//! one instance ([`RbfFeatures::lagoudakis_parr`]); `bmtl-tui learn` builds others from a
//! features file ([`RbfConfig`]) or a quantile grid ([`RbfFeatures::grid`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::rl::features::RBF_CENTRES;

/// The largest feature dimension d accepted: the d×d statistics and their products grow
/// as d² in memory and d³ in time, so beyond this a run would not fit the machine.
pub const MAX_FEATURE_DIM: usize = 2000;

/// The raw features file: explicit centres, widths and whether a constant is included.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RbfConfig {
    /// The RBF centres `c_i`, C × k, one row per centre.
    pub centres: Vec<Vec<f64>>,
    /// The widths `w_j`, one per state dimension (k), each > 0.
    pub widths: Vec<f64>,
    /// Whether each action's block starts with the constant 1.
    pub constant: bool,
}

/// A validated RBF feature map over k-dimensional states and A actions.
///
/// # Formula
///
/// `φ(s, a)` has `A` blocks of `B = [constant] + C` entries; block `a` holds
/// `(1, b_1(s), …, b_C(s))` (without the 1 when `constant` is false), the others zeros, with
/// `b_i(s) = exp(−½ Σ_j ((s_j − c_ij)/w_j)²) = Π_j exp(−½ ((s_j − c_ij)/w_j)²)`.
/// The product form is what is computed: each distinct centre coordinate of a dimension
/// costs one exponential per state, so a grid of G points in k dimensions costs k·G
/// exponentials for its G^k RBFs. d = A·B.
#[derive(Debug, Clone, PartialEq)]
pub struct RbfFeatures {
    actions: usize,
    centres: Vec<Vec<f64>>,
    widths: Vec<f64>,
    constant: bool,
    /// Per dimension j, its distinct centre coordinates.
    levels: Vec<Vec<f64>>,
    /// Per centre i, for each dimension j, the index of `c_ij` in `levels[j]`.
    level_of: Vec<Vec<usize>>,
}

impl RbfFeatures {
    /// Validates `config` for `actions` actions; errors name the field
    /// (`centres[3][1]`, `widths[0]`, `centres` for a d above [`MAX_FEATURE_DIM`]).
    pub fn new(config: &RbfConfig, actions: usize) -> Result<Self> {
        if actions == 0 {
            return Err(Error::invalid("actions", "must be ≥ 1"));
        }
        let k = config.widths.len();
        if k == 0 {
            return Err(Error::invalid(
                "widths",
                "must hold one width per state dimension",
            ));
        }
        for (j, &w) in config.widths.iter().enumerate() {
            if !(w.is_finite() && w > 0.0) {
                return Err(Error::invalid(
                    format!("widths[{j}]"),
                    format!("{w} must be > 0 and finite"),
                ));
            }
        }
        for (i, centre) in config.centres.iter().enumerate() {
            if centre.len() != k {
                return Err(Error::invalid(
                    format!("centres[{i}]"),
                    format!(
                        "has {} coordinates, expected k = {k} (one per width)",
                        centre.len()
                    ),
                ));
            }
            if let Some(j) = centre.iter().position(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    format!("centres[{i}][{j}]"),
                    "must be finite",
                ));
            }
        }
        let block_len = usize::from(config.constant) + config.centres.len();
        if block_len == 0 {
            return Err(Error::invalid(
                "centres",
                "no centres and no constant: the features would be empty",
            ));
        }
        let dim = actions.saturating_mul(block_len);
        if dim > MAX_FEATURE_DIM {
            return Err(Error::invalid(
                "centres",
                format!(
                    "d = A·(constant + C) = {actions}·{block_len} = {dim} exceeds {MAX_FEATURE_DIM}; use fewer centres"
                ),
            ));
        }
        Ok(Self::build(config, actions))
    }

    /// The map of a configuration already known to be valid.
    fn build(config: &RbfConfig, actions: usize) -> Self {
        let mut levels: Vec<Vec<f64>> = vec![Vec::new(); config.widths.len()];
        let level_of = config
            .centres
            .iter()
            .map(|centre| {
                centre
                    .iter()
                    .zip(&mut levels)
                    .map(|(&c, values)| {
                        match values.iter().position(|v| v.to_bits() == c.to_bits()) {
                            Some(l) => l,
                            None => {
                                values.push(c);
                                values.len() - 1
                            }
                        }
                    })
                    .collect()
            })
            .collect();
        RbfFeatures {
            actions,
            centres: config.centres.clone(),
            widths: config.widths.clone(),
            constant: config.constant,
            levels,
            level_of,
        }
    }

    /// The pendulum's features (Lagoudakis & Parr 2003; docs/model.md §8): 3 actions, the
    /// constant and 9 RBFs centred on `{−π/4, 0, π/4} × {−1, 0, 1}` (angle-major), widths 1.
    pub fn lagoudakis_parr() -> Self {
        let config = RbfConfig {
            centres: RBF_CENTRES.iter().map(|&(a, v)| vec![a, v]).collect(),
            widths: vec![1.0, 1.0],
            constant: true,
        };
        Self::build(&config, crate::env::N_ACTIONS)
    }

    /// A grid of `points` centres per dimension from `low[j]` to `high[j]` (the constant
    /// included), the last dimension varying fastest; `w_j` is the grid spacing of dimension
    /// j, or `high[j] − low[j]` for one point, or 1 where the range is empty. A d above
    /// [`MAX_FEATURE_DIM`] is refused naming `rbf_grid` and the largest G that fits.
    pub fn grid(actions: usize, low: &[f64], high: &[f64], points: usize) -> Result<Self> {
        if points == 0 {
            return Err(Error::invalid("rbf_grid", "must be ≥ 1"));
        }
        let k = low.len();
        let dim_for = |g: usize| {
            u32::try_from(k)
                .ok()
                .and_then(|k| g.checked_pow(k))
                .and_then(|c| c.checked_add(1))
                .and_then(|b| b.checked_mul(actions))
        };
        if dim_for(points).is_none_or(|d| d > MAX_FEATURE_DIM) {
            let fits = (1..points)
                .rev()
                .find(|&g| dim_for(g).is_some_and(|d| d <= MAX_FEATURE_DIM));
            let shown = dim_for(points).map_or("more than 2^64".to_string(), |d| d.to_string());
            let hint = match fits {
                Some(g) => format!("; try {g} (d = {})", dim_for(g).map_or(0, |d| d)),
                None => "; no grid fits: give a features file with fewer centres".into(),
            };
            return Err(Error::invalid(
                "rbf_grid",
                format!(
                    "{points} gives d = A·(1 + G^k) = {actions}·(1 + {points}^{k}) = {shown}, above {MAX_FEATURE_DIM}{hint}"
                ),
            ));
        }
        let axes: Vec<Vec<f64>> = low
            .iter()
            .zip(high)
            .map(|(&lo, &hi)| match points {
                1 => vec![0.5 * (lo + hi)],
                g => (0..g)
                    .map(|i| lo + (hi - lo) * i as f64 / (g - 1) as f64)
                    .collect(),
            })
            .collect();
        let widths = low
            .iter()
            .zip(high)
            .map(|(&lo, &hi)| {
                let spacing = (hi - lo) / (points.max(2) - 1) as f64;
                if spacing > 0.0 { spacing } else { 1.0 }
            })
            .collect();
        let count = axes.iter().map(Vec::len).product::<usize>();
        let centres = (0..count)
            .map(|mut index| {
                let mut centre = vec![0.0; k];
                for j in (0..k).rev() {
                    centre[j] = axes[j][index % points];
                    index /= points;
                }
                centre
            })
            .collect();
        let config = RbfConfig {
            centres,
            widths,
            constant: true,
        };
        Self::new(&config, actions)
    }

    /// A, the number of actions.
    pub fn actions(&self) -> usize {
        self.actions
    }

    /// k, the state dimension.
    pub fn state_dim(&self) -> usize {
        self.widths.len()
    }

    /// B, the length of one action's block.
    pub fn block_len(&self) -> usize {
        usize::from(self.constant) + self.centres.len()
    }

    /// d = A·B.
    pub fn dim(&self) -> usize {
        self.actions * self.block_len()
    }

    /// The raw form, as written to `policies.json` and read from a features file.
    pub fn config(&self) -> RbfConfig {
        RbfConfig {
            centres: self.centres.clone(),
            widths: self.widths.clone(),
            constant: self.constant,
        }
    }

    /// Writes the block of `state` (length k) into `out` (length B); see the type's formula.
    pub fn block(&self, state: &[f64], out: &mut [f64]) {
        let factors: Vec<Vec<f64>> = self
            .levels
            .iter()
            .zip(state.iter().zip(&self.widths))
            .map(|(values, (&s, &w))| {
                values
                    .iter()
                    .map(|&c| {
                        let z = (s - c) / w;
                        (-z.powi(2) / 2.0).exp()
                    })
                    .collect()
            })
            .collect();
        let offset = usize::from(self.constant);
        if self.constant {
            out[0] = 1.0;
        }
        for (slot, levels) in out[offset..].iter_mut().zip(&self.level_of) {
            let mut value = factors[0][levels[0]];
            for (j, &l) in levels.iter().enumerate().skip(1) {
                value *= factors[j][l];
            }
            *slot = value;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rl::features::{BLOCK_LEN, state_block};
    use nalgebra::Vector2;

    /// The generic map with the Lagoudakis–Parr centres reproduces the pendulum's own state
    /// block bit for bit, so learning on pendulum transitions through it matches the
    /// evaluator's features exactly.
    #[test]
    fn lagoudakis_parr_equals_the_pendulum_block_bit_for_bit() {
        let features = RbfFeatures::lagoudakis_parr();
        assert_eq!((features.dim(), features.block_len()), (30, BLOCK_LEN));
        let mut out = vec![0.0; BLOCK_LEN];
        for i in 0..400 {
            let s = Vector2::new(
                (i as f64 * 0.731).sin() * 1.6,
                (i as f64 * 1.37).cos() * 3.0 - 0.4,
            );
            features.block(&[s.x, s.y], &mut out);
            let expected = state_block(s);
            assert!(
                out.iter()
                    .zip(&expected)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
                "state {s:?}: {out:?} vs {expected:?}"
            );
        }
    }

    /// The product of per-dimension factors is the exponential of the summed squares.
    #[test]
    fn block_matches_the_exponential_of_the_scaled_distance() {
        let config = RbfConfig {
            centres: vec![
                vec![0.0, 1.0, -2.0],
                vec![0.5, 1.0, 3.0],
                vec![0.0, -1.0, 3.0],
            ],
            widths: vec![0.5, 2.0, 1.5],
            constant: false,
        };
        let features = RbfFeatures::new(&config, 2).unwrap();
        assert_eq!((features.block_len(), features.dim()), (3, 6));
        let state = [0.3, -0.2, 1.1];
        let mut out = [0.0; 3];
        features.block(&state, &mut out);
        for (i, centre) in config.centres.iter().enumerate() {
            let sum: f64 = (0..3)
                .map(|j| ((state[j] - centre[j]) / config.widths[j]).powi(2))
                .sum();
            let expected = (-0.5 * sum).exp();
            assert!(
                (out[i] - expected).abs() < 1e-15 * expected.max(1e-300),
                "{i}"
            );
        }
    }

    #[test]
    fn grid_spans_the_range_with_the_spacing_as_width() {
        let f = RbfFeatures::grid(2, &[-1.0, 0.0], &[1.0, 4.0], 3).unwrap();
        assert_eq!((f.block_len(), f.dim()), (10, 20));
        let config = f.config();
        assert_eq!(config.widths, [1.0, 2.0]);
        assert_eq!(config.centres[0], [-1.0, 0.0]);
        assert_eq!(config.centres[1], [-1.0, 2.0]);
        assert_eq!(config.centres[8], [1.0, 4.0]);
        let one = RbfFeatures::grid(1, &[2.0], &[2.0], 1).unwrap().config();
        assert_eq!((one.centres, one.widths), (vec![vec![2.0]], vec![1.0]));
    }

    #[test]
    fn too_large_a_grid_names_the_flag_and_a_grid_that_fits() {
        let err = RbfFeatures::grid(2, &[0.0; 4], &[1.0; 4], 6).unwrap_err();
        let Error::Invalid(e) = err else {
            panic!("{err:?}")
        };
        assert_eq!(e.field, "rbf_grid");
        // 2·(1 + 5⁴) = 1252 ≤ 2000 < 2·(1 + 6⁴) = 2594.
        assert!(
            e.problem.contains("2594") && e.problem.contains("try 5 (d = 1252)"),
            "{}",
            e.problem
        );
    }

    #[test]
    fn invalid_files_name_the_field() {
        let field = |config: RbfConfig| match RbfFeatures::new(&config, 2) {
            Err(Error::Invalid(e)) => e.field,
            other => panic!("{other:?}"),
        };
        let ok = RbfConfig {
            centres: vec![vec![0.0, 0.0]],
            widths: vec![1.0, 1.0],
            constant: true,
        };
        assert!(RbfFeatures::new(&ok, 2).is_ok());
        let mut c = ok.clone();
        c.widths[1] = 0.0;
        assert_eq!(field(c), "widths[1]");
        let mut c = ok.clone();
        c.centres.push(vec![1.0]);
        assert_eq!(field(c), "centres[1]");
        let mut c = ok.clone();
        c.centres[0][1] = f64::NAN;
        assert_eq!(field(c), "centres[0][1]");
        let c = RbfConfig {
            centres: vec![vec![0.0, 0.0]; 1000],
            ..ok
        };
        assert_eq!(field(c), "centres");
    }
}
