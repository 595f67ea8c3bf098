//! The crate's error type.

use std::path::PathBuf;

/// Errors of the data loaders (the generators cannot fail).
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file or directory could not be read.
    #[error("cannot read {path}: {source}")]
    Io {
        /// The file or directory.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
    /// A CSV file is malformed (bad quoting, ragged rows, bad UTF-8, ...).
    #[error("malformed CSV in {path}: {source}")]
    Csv {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: csv::Error,
    },
    /// A required column is missing from a CSV header.
    #[error("{path}: missing column `{column}`")]
    MissingColumn {
        /// The file.
        path: PathBuf,
        /// The column name that was expected.
        column: String,
    },
    /// A field could not be parsed (number, label, index).
    #[error("{path}: data row {row}, column `{column}`: cannot parse `{value}`")]
    Parse {
        /// The file.
        path: PathBuf,
        /// 0-based data row (the header is not counted).
        row: usize,
        /// Column name.
        column: String,
        /// The offending text.
        value: String,
    },
    /// A numeric field is NaN or infinite.
    #[error("{path}: data row {row}, column `{column}` is not finite")]
    NonFinite {
        /// The file.
        path: PathBuf,
        /// 0-based data row.
        row: usize,
        /// Column name.
        column: String,
    },
    /// A file has fewer data rows than needed.
    #[error("{path}: {rows} data rows, at least {needed} needed")]
    TooShort {
        /// The file.
        path: PathBuf,
        /// Rows found.
        rows: usize,
        /// Rows needed.
        needed: usize,
    },
    /// Files disagree with each other or with the data set's documentation (manifest vs data,
    /// segments that do not tile a sequence, unknown labels, ...).
    #[error("{path}: {message}")]
    Inconsistent {
        /// The file where the inconsistency was found.
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
}

/// Result type of this crate.
pub type Result<T> = std::result::Result<T, Error>;
