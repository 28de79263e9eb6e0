//! Task classes of the pendulum experiment (docs/model.md §8): each class gives a Gaussian
//! (mean, variance) per physical parameter; a task draws its class uniformly, then each
//! parameter, clamped to physically valid values.
//!
//! The paper's two classes ship in `assets/pendulum-classes.json`, embedded as the default;
//! `--task-classes FILE` loads another file with the same schema.

use std::path::Path;

use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

use crate::env::PendulumParams;
use crate::error::{Error, Result};

/// Smallest mass (kg) a draw is clamped to: a Gaussian with the paper's variances can go
/// negative (class c1's pole mass, 1.0 ± 0.45, is below 0 with probability ≈ 1.3 %).
pub const MIN_MASS: f64 = 0.05;
/// Smallest pole length (m) a draw is clamped to.
pub const MIN_LENGTH: f64 = 0.05;

const DEFAULT_CLASSES_JSON: &str = include_str!("../../assets/pendulum-classes.json");

/// A Gaussian `N(mean, var)` for one physical parameter.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamDistribution {
    /// Mean.
    pub mean: f64,
    /// Variance, ≥ 0 (0 = fixed value).
    pub var: f64,
}

/// One task class: a distribution for each physical parameter.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TaskClass {
    /// Display name, e.g. `c1`.
    pub name: String,
    /// Pole mass m (kg).
    pub pole_mass: ParamDistribution,
    /// Pole length l (m).
    pub pole_length: ParamDistribution,
    /// Cart mass M_c (kg).
    pub cart_mass: ParamDistribution,
    /// Noise half-width η (N).
    pub noise: ParamDistribution,
}

/// A validated, non-empty set of task classes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumClasses {
    /// The classes; a task's class is drawn uniformly among them.
    pub classes: Vec<TaskClass>,
}

/// The paper's two classes c1, c2 (docs/model.md §8 table), from the embedded asset.
pub fn default_classes() -> PendulumClasses {
    // The asset is part of the crate and covered by a test; failing here is a build bug.
    PendulumClasses::from_json(DEFAULT_CLASSES_JSON, "embedded pendulum-classes.json")
        .expect("the embedded pendulum-classes.json is valid")
}

impl PendulumClasses {
    /// Parses and validates classes from JSON text; `origin` names the source in errors.
    pub fn from_json(text: &str, origin: &str) -> Result<Self> {
        let classes: PendulumClasses = serde_json::from_str(text)
            .map_err(|e| Error::invalid(format!("task classes ({origin})"), e.to_string()))?;
        classes.validate()?;
        Ok(classes)
    }

    /// Reads, parses and validates a class file.
    pub fn from_file(path: &Path) -> Result<Self> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::invalid("task-classes", format!("cannot read {origin}: {e}")))?;
        Self::from_json(&text, &origin)
    }

    /// Checks that there is at least one class and that every mean is finite and every
    /// variance finite and ≥ 0; errors name the field, e.g. `classes[1].noise.var`.
    pub fn validate(&self) -> Result<()> {
        if self.classes.is_empty() {
            return Err(Error::invalid("classes", "must hold at least one class"));
        }
        for (i, class) in self.classes.iter().enumerate() {
            let fields = [
                ("pole_mass", class.pole_mass),
                ("pole_length", class.pole_length),
                ("cart_mass", class.cart_mass),
                ("noise", class.noise),
            ];
            for (name, dist) in fields {
                if !dist.mean.is_finite() {
                    return Err(Error::invalid(
                        format!("classes[{i}].{name}.mean"),
                        format!("{} must be finite", dist.mean),
                    ));
                }
                if !(dist.var.is_finite() && dist.var >= 0.0) {
                    return Err(Error::invalid(
                        format!("classes[{i}].{name}.var"),
                        format!("{} must be finite and ≥ 0", dist.var),
                    ));
                }
            }
        }
        Ok(())
    }

    /// Draws one task: its class index (uniform), then its parameters.
    pub fn draw(&self, rng: &mut impl Rng) -> (usize, PendulumParams) {
        let class = rng.random_range(0..self.classes.len());
        (class, self.classes[class].draw(rng))
    }
}

impl TaskClass {
    /// Draws parameters from the class's Gaussians, clamped to physically valid values:
    /// masses ≥ [`MIN_MASS`], length ≥ [`MIN_LENGTH`], noise ≥ 0 (a negative half-width
    /// would mean the same as its absolute value; clamping keeps the drawn value's meaning
    /// "less noise").
    pub fn draw(&self, rng: &mut impl Rng) -> PendulumParams {
        let mut gauss = |d: ParamDistribution| {
            let z: f64 = rng.sample(StandardNormal);
            d.mean + d.var.sqrt() * z
        };
        PendulumParams {
            pole_mass: gauss(self.pole_mass).max(MIN_MASS),
            pole_length: gauss(self.pole_length).max(MIN_LENGTH),
            cart_mass: gauss(self.cart_mass).max(MIN_MASS),
            noise: gauss(self.noise).max(0.0),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn default_classes_match_spec_table() {
        let c = default_classes();
        assert_eq!(c.classes.len(), 2);
        let (c1, c2) = (&c.classes[0], &c.classes[1]);
        assert_eq!((c1.pole_mass.mean, c1.pole_mass.var), (1.0, 0.2));
        assert_eq!((c2.pole_length.mean, c2.pole_length.var), (2.0, 0.2));
        assert_eq!(
            (c2.cart_mass.mean, c1.noise.mean, c1.noise.var),
            (10.0, 12.0, 0.1)
        );
    }

    #[test]
    fn draws_are_clamped_to_valid_values() {
        let wild = ParamDistribution {
            mean: 0.0,
            var: 100.0,
        };
        let class = TaskClass {
            name: "wild".into(),
            pole_mass: wild,
            pole_length: wild,
            cart_mass: wild,
            noise: wild,
        };
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let draws: Vec<_> = (0..200).map(|_| class.draw(&mut rng)).collect();
        assert!(draws.iter().all(|p| p.pole_mass >= MIN_MASS
            && p.cart_mass >= MIN_MASS
            && p.pole_length >= MIN_LENGTH
            && p.noise >= 0.0));
        // About half the draws are clamped, so the floors are actually hit.
        assert!(draws.iter().filter(|p| p.pole_mass == MIN_MASS).count() > 50);
        // Zero variance gives the mean exactly.
        let c2 = &default_classes().classes[1];
        assert_eq!(c2.draw(&mut rng).pole_mass, 3.0);
    }

    #[test]
    fn bad_class_files_are_rejected_with_the_field_named() {
        let err = PendulumClasses::from_json(r#"{"classes": []}"#, "t").unwrap_err();
        assert!(err.to_string().starts_with("classes:"), "{err}");
        let negative_var = DEFAULT_CLASSES_JSON.replacen("\"var\": 0.1", "\"var\": -0.1", 1);
        let err = PendulumClasses::from_json(&negative_var, "t").unwrap_err();
        assert!(err.to_string().starts_with("classes[0].noise.var"), "{err}");
        let missing = r#"{"classes": [{"name": "x", "pole_mass": {"mean": 1, "var": 0}}]}"#;
        let err = PendulumClasses::from_json(missing, "t").unwrap_err();
        assert!(err.to_string().contains("pole_length"), "{err}");
        let typo = DEFAULT_CLASSES_JSON.replacen("\"cart_mass\"", "\"cart_mas\"", 1);
        let err = PendulumClasses::from_json(&typo, "t").unwrap_err();
        assert!(err.to_string().contains("cart_mas"), "{err}");
        let err = PendulumClasses::from_file(Path::new("/nonexistent/classes.json")).unwrap_err();
        assert!(
            err.to_string().starts_with("task-classes: cannot read"),
            "{err}"
        );
    }
}
