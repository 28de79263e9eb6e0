//! Validated quantities that travel from the command line and the dashboard down to the
//! numerics: τ, the Dirichlet-process concentration ([`Tau`]), and N, the samples per task
//! ([`Samples`]). Each range and its error message is defined here once; a value of these
//! types is in range, so no code below the boundary checks it again.

use std::fmt;
use std::ops::RangeInclusive;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// τ > 0, the concentration of the Dirichlet process (docs/model.md §5), in [`Tau::RANGE`].
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize)]
#[serde(try_from = "f64", into = "f64")]
pub struct Tau(f64);

impl Tau {
    /// The allowed τ: finite, positive, within six orders of magnitude of 1.
    pub const RANGE: RangeInclusive<f64> = 1e-6..=1e6;

    /// `tau` if it lies in [`Tau::RANGE`]; the error names `tau` and the range.
    pub fn new(tau: f64) -> Result<Self> {
        if tau.is_finite() && Self::RANGE.contains(&tau) {
            return Ok(Tau(tau));
        }
        // In exponent form far from 1: `{}` writes 1e-320 with 320 zeros.
        let value = if tau.is_finite() && tau != 0.0 && !(1e-3..1e7).contains(&tau.abs()) {
            format!("{tau:e}")
        } else {
            format!("{tau}")
        };
        Err(Error::invalid(
            "tau",
            format!(
                "{value} is outside the allowed range {:e}..={:e}",
                Self::RANGE.start(),
                Self::RANGE.end()
            ),
        ))
    }

    /// τ as a number.
    pub const fn get(self) -> f64 {
        self.0
    }
}

impl TryFrom<f64> for Tau {
    type Error = Error;
    fn try_from(tau: f64) -> Result<Self> {
        Tau::new(tau)
    }
}

impl From<Tau> for f64 {
    fn from(tau: Tau) -> f64 {
        tau.0
    }
}

impl fmt::Display for Tau {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

/// N, the number of samples (transitions or regression points) per task, in
/// [`Samples::RANGE`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[serde(try_from = "usize", into = "usize")]
pub struct Samples(usize);

impl Samples {
    /// The allowed N.
    pub const RANGE: RangeInclusive<usize> = 10..=100_000;

    /// `samples` if it lies in [`Samples::RANGE`]; the error names `samples` and the range.
    pub fn new(samples: usize) -> Result<Self> {
        if Self::RANGE.contains(&samples) {
            return Ok(Samples(samples));
        }
        Err(Error::invalid(
            "samples",
            format!(
                "{samples} is outside the allowed range {}..={}",
                Self::RANGE.start(),
                Self::RANGE.end()
            ),
        ))
    }

    /// N as a count.
    pub const fn get(self) -> usize {
        self.0
    }
}

impl TryFrom<usize> for Samples {
    type Error = Error;
    fn try_from(samples: usize) -> Result<Self> {
        Samples::new(samples)
    }
}

impl From<Samples> for usize {
    fn from(samples: Samples) -> usize {
        samples.0
    }
}

impl fmt::Display for Samples {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        self.0.fmt(f)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tau_accepts_its_range_only_and_names_it() {
        assert_eq!(Tau::new(2.0).unwrap().get(), 2.0);
        assert!(Tau::new(*Tau::RANGE.start()).is_ok() && Tau::new(*Tau::RANGE.end()).is_ok());
        for bad in [0.0, -1.0, 1e-7, 2e6, f64::NAN, f64::INFINITY] {
            let err = Tau::new(bad).unwrap_err().to_string();
            assert!(err.starts_with("tau"), "{err}");
            assert!(err.contains("1e-6..=1e6"), "{err}");
        }
        assert!(Tau::new(1e-320).unwrap_err().to_string().contains("1e-320"));
    }

    #[test]
    fn samples_accept_their_range_only_and_name_it() {
        assert_eq!(Samples::new(300).unwrap().get(), 300);
        for bad in [0, 9, 100_001] {
            let err = Samples::new(bad).unwrap_err().to_string();
            assert!(
                err.starts_with("samples") && err.contains("10..=100000"),
                "{err}"
            );
        }
    }

    #[test]
    fn serde_checks_the_range() {
        assert_eq!(
            serde_json::to_string(&Tau::new(3.0).unwrap()).unwrap(),
            "3.0"
        );
        assert_eq!(serde_json::from_str::<Tau>("2.5").unwrap().get(), 2.5);
        assert!(serde_json::from_str::<Tau>("0.0").is_err());
        assert!(serde_json::from_str::<Samples>("5").is_err());
        assert_eq!(serde_json::from_str::<Samples>("50").unwrap().get(), 50);
    }
}
