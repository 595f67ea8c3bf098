//! The crate's error type.

use thiserror::Error;

/// Everything that can go wrong in this crate. Variants carry the offending index.
#[derive(Debug, Clone, PartialEq, Error)]
#[non_exhaustive]
pub enum Error {
    /// The input has no points (or no values).
    #[error("empty input: {what} has no rows")]
    Empty {
        /// Which input was empty.
        what: &'static str,
    },
    /// A shape does not match.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// Which input or parameter.
        what: &'static str,
        /// The expected size.
        expected: usize,
        /// The size that was given.
        found: usize,
    },
    /// A NaN or infinite value.
    #[error("non-finite value in {what} at row {row}, column {column}")]
    NonFinite {
        /// Which input.
        what: &'static str,
        /// Row (point) index.
        row: usize,
        /// Column index.
        column: usize,
    },
    /// A sample weight that is negative, NaN or infinite.
    #[error("invalid sample weight {value} at index {index}: weights must be finite and >= 0")]
    InvalidWeight {
        /// Index of the point.
        index: usize,
        /// The weight given.
        value: f64,
    },
    /// All sample weights are zero.
    #[error("all sample weights are zero")]
    ZeroTotalWeight,
    /// Mixture weights that are negative, non-finite or do not sum to one.
    #[error("invalid mixture weights (sum {sum}): they must be finite, >= 0 and sum to 1")]
    InvalidMixtureWeights {
        /// Their sum.
        sum: f64,
    },
    /// A covariance matrix that is not symmetric.
    #[error("covariance of component {component} is not symmetric")]
    NotSymmetric {
        /// The component.
        component: usize,
    },
    /// A covariance matrix whose Cholesky factorisation fails.
    #[error(
        "covariance of component {component} is not positive definite (increase the regularization)"
    )]
    NotPositiveDefinite {
        /// The component.
        component: usize,
    },
    /// More components (clusters) than points with positive weight.
    #[error("{k} components requested but only {n} points are available")]
    TooManyComponents {
        /// Requested number of components.
        k: usize,
        /// Number of usable points.
        n: usize,
    },
    /// Too few values for a statistic.
    #[error("need at least {required} values with positive weight, found {found}")]
    TooFewPoints {
        /// Minimum required.
        required: usize,
        /// Number given.
        found: usize,
    },
    /// The sample has zero variance (all values identical), so it cannot be standardised.
    #[error("the sample has zero variance")]
    ZeroVariance,
    /// A responsibility that is negative or not finite.
    #[error("invalid responsibility {value} at row {row}, component {component}")]
    InvalidResponsibility {
        /// Row (point) index.
        row: usize,
        /// Component index.
        component: usize,
        /// The value.
        value: f64,
    },
    /// Every component lost all its weight.
    #[error("every mixture component lost its weight")]
    AllComponentsDropped,
    /// A parameter of a builder is out of range.
    #[error("invalid parameter {name}: {reason}")]
    InvalidParameter {
        /// The parameter.
        name: &'static str,
        /// Why it was rejected.
        reason: String,
    },
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;
