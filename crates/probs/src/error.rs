//! Errors of the probs crate: every variant names the file, row, trajectory or option at fault.

use std::path::PathBuf;

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong when loading demonstrations, learning or storing a library.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the operating system said.
        source: std::io::Error,
    },
    /// A demonstration file is malformed.
    #[error("{path}{}: {message}", line.map(|l| format!(", line {l}")).unwrap_or_default())]
    Parse {
        /// The file.
        path: PathBuf,
        /// 1-based line of the file (the header is line 1), when the problem is in one line.
        /// Rows of a trajectory's data, as elsewhere in messages, count from 0 after the header.
        line: Option<usize>,
        /// What is wrong.
        message: String,
    },
    /// A library file is malformed, of another format version or holds an invalid model.
    #[error("library {path}: {message}")]
    Library {
        /// The file (or `<memory>`).
        path: PathBuf,
        /// What is wrong.
        message: String,
    },
    /// An input is not a regular file (a FIFO, a device, a socket, a directory where a file
    /// is expected): reading it could block or never end.
    #[error("{path}: {kind}, not a regular file; only regular files are read")]
    NotRegularFile {
        /// The path.
        path: PathBuf,
        /// What it is instead.
        kind: &'static str,
    },
    /// The output folder cannot be replaced by a result folder.
    #[error("--out {path}: {reason}")]
    OutputFolder {
        /// The folder.
        path: PathBuf,
        /// Why not.
        reason: String,
    },
    /// A size taken from the input (a shape, a length, a count) is beyond what is allocated.
    #[error("{what}: {requested} is more than the limit {limit} {remedy}")]
    TooLarge {
        /// What was asked for, naming the file, field or flag.
        what: String,
        /// The size asked for.
        requested: u128,
        /// The limit.
        limit: u128,
        /// The unit and what changes the limit or the request.
        remedy: String,
    },
    /// The EM's estimated memory is beyond the budget (checked by `limits::check_memory`).
    #[error(
        "{segments} segments would need about {} of memory, more than the budget of {}{}; set --max-span to limit the segments, or raise --memory-limit",
        human_bytes(*estimate),
        human_bytes(*budget),
        suggestion.map(|s| format!(" (--max-span {s} fits)")).unwrap_or_default()
    )]
    Memory {
        /// Number of segments of all segment graphs.
        segments: u128,
        /// Estimated peak bytes.
        estimate: u128,
        /// The budget in bytes.
        budget: u128,
        /// The largest `--max-span` whose estimate fits, if any does.
        suggestion: Option<usize>,
    },
    /// No trajectories were given.
    #[error("no trajectories given")]
    NoTrajectories,
    /// A trajectory is unusable (too short, non-finite, wrong number of dimensions).
    #[error("trajectory {index} ({name}): {message}")]
    Trajectory {
        /// Index of the trajectory in the input.
        index: usize,
        /// Its name (file name for loaded data).
        name: String,
        /// What is wrong.
        message: String,
    },
    /// A setting is out of its valid range.
    #[error("invalid setting {name}: {message}")]
    Config {
        /// The setting (as named in [`crate::Params`] and on the command line).
        name: &'static str,
        /// What is wrong.
        message: String,
    },
    /// The cut candidates of a trajectory are invalid.
    #[error("trajectory {index} ({name}): cut candidates: {source}")]
    Cuts {
        /// Index of the trajectory.
        index: usize,
        /// Its name.
        name: String,
        /// The segment-graph error.
        source: Box<segment_graph::Error>,
    },
    /// A heuristic failed.
    #[error("trajectory {index} ({name}): {source}")]
    Heuristic {
        /// Index of the trajectory.
        index: usize,
        /// Its name.
        name: String,
        /// The heuristics error.
        source: Box<heuristics::Error>,
    },
    /// A ProMP operation failed.
    #[error("{context}: {source}")]
    Promp {
        /// Where it happened.
        context: String,
        /// The promp error.
        source: Box<promp::Error>,
    },
    /// The mixture fit failed.
    #[error("{context}: {source}")]
    Mixture {
        /// Where it happened.
        context: String,
        /// The mixture error.
        source: Box<mixture::Error>,
    },
    /// Message passing failed.
    #[error("{context}: {source}")]
    Graph {
        /// Where it happened.
        context: String,
        /// The segment-graph error.
        source: Box<segment_graph::Error>,
    },
    /// A worker of the fit panicked (an allocation that failed inside a linear-algebra
    /// routine, or a bug): caught and returned instead of unwinding into the caller.
    #[error(
        "the fit stopped: a worker failed ({message}); if memory ran out, lower --memory-limit or --max-span"
    )]
    Worker {
        /// The panic's message.
        message: String,
    },
}

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }

    pub(crate) fn parse(
        path: impl Into<PathBuf>,
        line: Option<usize>,
        message: impl Into<String>,
    ) -> Self {
        Self::Parse {
            path: path.into(),
            line,
            message: message.into(),
        }
    }

    pub(crate) fn too_large(
        what: impl Into<String>,
        requested: impl Into<u128>,
        limit: impl Into<u128>,
        remedy: impl Into<String>,
    ) -> Self {
        Self::TooLarge {
            what: what.into(),
            requested: requested.into(),
            limit: limit.into(),
            remedy: remedy.into(),
        }
    }

    pub(crate) fn config(name: &'static str, message: impl Into<String>) -> Self {
        Self::Config {
            name,
            message: message.into(),
        }
    }
}

/// A byte count for messages (also `limits::human_bytes`): `1.5 GiB`, `12 MiB`, `800 B`.
pub(crate) fn human_bytes(bytes: u128) -> String {
    const UNITS: [&str; 7] = ["B", "KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
    let mut value = bytes as f64;
    let mut unit = 0;
    while value >= 1024.0 && unit + 1 < UNITS.len() {
        value /= 1024.0;
        unit += 1;
    }
    if unit == 0 {
        format!("{bytes} B")
    } else if value >= 100.0 {
        format!("{value:.0} {}", UNITS[unit])
    } else {
        format!("{value:.1} {}", UNITS[unit])
    }
}
