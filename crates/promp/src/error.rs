//! The crate's error type.

/// Everything that can go wrong in this crate. Every fallible public function returns
/// [`Result`]; bad input is reported here, never by a panic.
#[non_exhaustive]
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// A basis needs at least one function.
    #[error("a basis needs at least one function, got 0")]
    ZeroBasisFunctions,
    /// The basis width (relative to the centre spacing) must be positive and finite.
    #[error("basis width must be positive and finite, got {width}")]
    InvalidWidth {
        /// The rejected width.
        width: f64,
    },
    /// The ridge `ε` of Eq. 1 must be finite and non-negative.
    #[error("ridge must be finite and non-negative, got {ridge}")]
    InvalidRidge {
        /// The rejected ridge.
        ridge: f64,
    },
    /// The ridge normal matrix `ΦᵀΦ + εI` is (numerically) singular for this length; use a
    /// positive ridge or more time steps than basis functions.
    #[error("projection for {len} time steps is singular (use ridge > 0 or more steps)")]
    SingularProjection {
        /// The number of time steps.
        len: usize,
    },
    /// A segment or trajectory needs at least two time steps (the phase is `t / (n - 1)`).
    #[error("{what} has {rows} time steps, at least 2 are needed")]
    TooShort {
        /// What was too short.
        what: &'static str,
        /// Its number of rows.
        rows: usize,
    },
    /// A model needs at least one dimension.
    #[error("{what} has no dimensions")]
    ZeroDimensions {
        /// What had no dimensions.
        what: &'static str,
    },
    /// A NaN or infinite value.
    #[error("non-finite value {value} in {what} at row {row}, column {column}")]
    NonFinite {
        /// Where it was found.
        what: &'static str,
        /// Row (or element index for vectors).
        row: usize,
        /// Column (0 for vectors).
        column: usize,
        /// The value.
        value: f64,
    },
    /// Shapes that do not agree.
    #[error("dimension mismatch in {what}: expected {expected}, found {found}")]
    DimensionMismatch {
        /// Which quantity.
        what: &'static str,
        /// The expected size.
        expected: usize,
        /// The size found.
        found: usize,
    },
    /// A matrix that must be symmetric positive definite is not.
    #[error("{what} is not symmetric positive definite{}", index.map(|i| format!(" (index {i})")).unwrap_or_default())]
    NotPositiveDefinite {
        /// Which matrix.
        what: &'static str,
        /// Index of the time step / via point / item, when there is one.
        index: Option<usize>,
    },
    /// Observation noise variances must be positive and finite.
    #[error("observation noise of dimension {dimension} must be positive and finite, got {value}")]
    InvalidNoise {
        /// Dimension index.
        dimension: usize,
        /// The rejected variance.
        value: f64,
    },
    /// A scalar parameter outside its domain.
    #[error("parameter {name} = {value} is invalid: {reason}")]
    InvalidParameter {
        /// Parameter name.
        name: &'static str,
        /// The rejected value.
        value: f64,
        /// What it must satisfy.
        reason: &'static str,
    },
    /// A per-sample weight that is negative or non-finite.
    #[error("sample weight {index} must be finite and non-negative, got {value}")]
    InvalidSampleWeight {
        /// Sample index.
        index: usize,
        /// The rejected weight.
        value: f64,
    },
    /// The sample weights sum to zero (or there are no samples).
    #[error("sample weights sum to zero (or there are no samples)")]
    NoSamples,
    /// A via point phase outside `[0, 1]`.
    #[error("via point {index} has phase {phase}, which is not in [0, 1]")]
    InvalidPhase {
        /// Via point index.
        index: usize,
        /// The rejected phase.
        phase: f64,
    },
    /// Features of one basis given to a primitive of another.
    #[error(
        "features of a basis of {} functions of width {} given to a primitive whose basis has {} of width {}",
        features.0, features.1, primitive.0, primitive.1
    )]
    BasisMismatch {
        /// The primitive's basis: count and width.
        primitive: (usize, f64),
        /// The features' basis: count and width.
        features: (usize, f64),
    },
    /// A scored row range that does not lie inside the segment.
    #[error("scored range {start}..{end} is not inside 0..{rows}")]
    InvalidRange {
        /// Range start.
        start: usize,
        /// Range end.
        end: usize,
        /// Rows of the segment.
        rows: usize,
    },
}

/// The crate's result type.
pub type Result<T> = std::result::Result<T, Error>;

/// Checks that every entry of `values` is finite.
pub(crate) fn check_finite_slice(what: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        Some(row) => Err(Error::NonFinite {
            what,
            row,
            column: 0,
            value: values[row],
        }),
        None => Ok(()),
    }
}

/// Checks that every entry of `matrix` is finite (row-first error location).
pub(crate) fn check_finite_matrix(what: &'static str, matrix: faer::MatRef<'_, f64>) -> Result<()> {
    for column in 0..matrix.ncols() {
        for row in 0..matrix.nrows() {
            let value = matrix[(row, column)];
            if !value.is_finite() {
                return Err(Error::NonFinite {
                    what,
                    row,
                    column,
                    value,
                });
            }
        }
    }
    Ok(())
}
