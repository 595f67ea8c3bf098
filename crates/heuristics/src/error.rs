//! Errors of the heuristics crate.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong when finding cut candidates.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A trajectory value is NaN or infinite.
    #[error("trajectory value at row {row}, column {column} is not finite ({value})")]
    NonFinite {
        /// Row (time index) of the value.
        row: usize,
        /// Column (dimension) of the value.
        column: usize,
        /// The offending value.
        value: f64,
    },
    /// The trajectory has too few samples for the requested computation.
    #[error("trajectory of {len} samples is too short: {what} needs at least {min}")]
    TooShort {
        /// Number of samples in the trajectory.
        len: usize,
        /// Minimum number of samples needed.
        min: usize,
        /// What needed them.
        what: String,
    },
    /// The trajectory has no columns.
    #[error("trajectory has no dimensions (0 columns)")]
    NoDimensions,
    /// A parameter has a value outside its valid range.
    #[error("bad parameter {name} = {value} for {context}: {expected}")]
    BadParameter {
        /// Heuristic or routine that owns the parameter.
        context: String,
        /// Parameter name.
        name: String,
        /// The value given, as text.
        value: String,
        /// What would have been valid.
        expected: String,
    },
    /// A dimension index is not a column of the trajectory.
    #[error("{context}: dimension {dim} does not exist in a trajectory of {columns} columns")]
    DimensionOutOfRange {
        /// Heuristic that asked for the dimension.
        context: String,
        /// The offending dimension.
        dim: usize,
        /// Number of columns of the trajectory.
        columns: usize,
    },
    /// A heuristic name in a specification string is unknown.
    #[error("unknown heuristic {name:?}; valid heuristics: {valid}")]
    UnknownHeuristic {
        /// The name given.
        name: String,
        /// The valid names, comma separated.
        valid: String,
    },
    /// A key in a specification string is unknown for its heuristic.
    #[error("unknown key {key:?} for heuristic {heuristic}; valid keys: {valid}")]
    UnknownKey {
        /// The heuristic.
        heuristic: String,
        /// The key given.
        key: String,
        /// The valid keys, comma separated.
        valid: String,
    },
    /// A specification string is not of the form `NAME[:key=value,...]`.
    #[error("malformed heuristic specification {spec:?}: {reason}")]
    MalformedSpec {
        /// The specification given.
        spec: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A heuristic produced more cut candidates than the cap allows.
    #[error(
        "heuristic {heuristic} produced {count} cuts for a trajectory of {len} samples, more than the cap {cap}; raise the threshold or the smoothing"
    )]
    TooManyCuts {
        /// The heuristic (or `union`) that over-fired.
        heuristic: String,
        /// Number of cuts it produced.
        count: usize,
        /// Number of samples of the trajectory.
        len: usize,
        /// The cap.
        cap: usize,
    },
    /// A file could not be opened or read.
    #[error("cannot read {path}: {message}")]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's message.
        message: String,
    },
    /// A row of a CSV file is malformed.
    #[error("{path}, line {line}: {message}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// Line number in the file (1-based, the header is line 1).
        line: u64,
        /// What is wrong.
        message: String,
    },
    /// The cut candidates are invalid for the trajectory.
    #[error(transparent)]
    Cuts(#[from] segment_graph::Error),
}

impl Error {
    pub(crate) fn bad_parameter(
        context: impl Into<String>,
        name: &str,
        value: impl ToString,
        expected: &str,
    ) -> Self {
        Self::BadParameter {
            context: context.into(),
            name: name.to_owned(),
            value: value.to_string(),
            expected: expected.to_owned(),
        }
    }
}
