//! Errors of the segment-graph crate.

/// Result alias of this crate.
pub type Result<T> = std::result::Result<T, Error>;

/// Everything that can go wrong when building or scoring a segment graph.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A trajectory needs at least two samples to hold one segment.
    #[error("trajectory of {len} samples is too short: a segment needs at least 2 samples")]
    TooShort {
        /// Number of samples in the trajectory.
        len: usize,
    },
    /// Cut candidates must be strictly increasing.
    #[error(
        "cut candidates must be strictly increasing: cut #{position} ({cut}) follows {previous}"
    )]
    Unsorted {
        /// Position of the offending cut in the list.
        position: usize,
        /// The offending cut.
        cut: usize,
        /// The cut before it.
        previous: usize,
    },
    /// A cut candidate lies on an end point or outside the trajectory.
    #[error(
        "cut candidate #{position} ({cut}) is outside the interior 1..={max} of a trajectory of {len} samples"
    )]
    OutOfRange {
        /// Position of the offending cut in the list.
        position: usize,
        /// The offending cut.
        cut: usize,
        /// Largest allowed cut (`len - 2`).
        max: usize,
        /// Number of samples in the trajectory.
        len: usize,
    },
}
