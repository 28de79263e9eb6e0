//! The crate's error type: small enums whose variants carry the offending values.

use std::fmt;

/// Numerical trouble detected in a linear-algebra or special-function routine.
#[derive(Debug, Clone, PartialEq)]
pub enum NumericalError {
    /// A matrix that must be symmetric positive definite is not (Cholesky failed).
    NotPositiveDefinite {
        /// What the matrix is, e.g. "Λ_m (task 3 posterior precision)".
        what: String,
    },
    /// A NaN or infinity appeared where a finite value was required.
    NonFinite {
        /// What the value is.
        what: String,
    },
}

/// A setting or input outside its allowed range.
#[derive(Debug, Clone, PartialEq)]
pub struct InvalidSetting {
    /// The field, e.g. `hyperprior.nu0`.
    pub field: String,
    /// What is wrong and what is allowed, e.g. `5 must be > d − 1 = 5`.
    pub problem: String,
}

/// Everything that can go wrong in bmtl.
#[derive(Debug, Clone, PartialEq)]
pub enum Error {
    /// Numerical failure (non-SPD matrix, NaN).
    Numerical(NumericalError),
    /// A setting or an input out of range; names the field.
    Invalid(InvalidSetting),
    /// The run was cancelled by its observer.
    Cancelled,
    /// Reading or writing a file or stream failed.
    Io {
        /// The file, directory or stream (`stdout`, `stdin`).
        path: String,
        /// The operating system's description of the failure.
        source: String,
    },
    /// A bug: an invariant of bmtl itself was broken (a worker thread panicked, say).
    Internal(String),
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

impl Error {
    /// An [`Error::Invalid`] for `field` with the given problem.
    pub fn invalid(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Error::Invalid(InvalidSetting {
            field: field.into(),
            problem: problem.into(),
        })
    }

    /// An [`Error::Numerical`] for a matrix that is not SPD.
    pub fn not_spd(what: impl Into<String>) -> Self {
        Error::Numerical(NumericalError::NotPositiveDefinite { what: what.into() })
    }

    /// An [`Error::Io`] for `path`.
    pub fn io(path: impl std::fmt::Display, source: &std::io::Error) -> Self {
        Error::Io {
            path: path.to_string(),
            source: source.to_string(),
        }
    }

    /// The exit code of the command line: 2 for bad input, 1 for every other failure.
    pub fn exit_code(&self) -> u8 {
        match self {
            Error::Invalid(_) => 2,
            _ => 1,
        }
    }

    /// An [`Error::Numerical`] for a non-finite value.
    pub fn non_finite(what: impl Into<String>) -> Self {
        Error::Numerical(NumericalError::NonFinite { what: what.into() })
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Error::Numerical(NumericalError::NotPositiveDefinite { what }) => {
                write!(
                    f,
                    "numerical error: {what} is not symmetric positive definite"
                )
            }
            Error::Numerical(NumericalError::NonFinite { what }) => {
                write!(f, "numerical error: {what} is not finite (NaN or infinity)")
            }
            Error::Invalid(InvalidSetting { field, problem }) => write!(f, "{field}: {problem}"),
            Error::Cancelled => write!(f, "cancelled"),
            Error::Io { path, source } => write!(f, "{path}: {source}"),
            Error::Internal(what) => write!(f, "internal error (a bug in bmtl): {what}"),
        }
    }
}

impl std::error::Error for Error {}
