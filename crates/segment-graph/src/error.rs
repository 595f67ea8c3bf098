//! Errors of the segment-graph crate.

use crate::graph::Segment;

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
    /// The graph would hold more segments than [`crate::MAX_SEGMENTS`].
    #[error(
        "{cuts} candidate cuts with a maximum span of {max_span:?} give {segments} segments, more than the limit {max}"
    )]
    TooManySegments {
        /// Number of interior candidate cuts `N`.
        cuts: usize,
        /// The requested maximum span `L`.
        max_span: Option<usize>,
        /// Number of segments the graph would hold (saturated at `usize::MAX`).
        segments: usize,
        /// The limit, [`crate::MAX_SEGMENTS`].
        max: usize,
    },
    /// The cut probability `p_c` of Eq. 8 must lie strictly inside `(0, 1)`.
    #[error("cut probability p_c = {p_cut} is outside the open interval (0, 1)")]
    InvalidCutProbability {
        /// The rejected value.
        p_cut: f64,
    },
    /// One log-factor per segment of the graph is needed.
    #[error("expected {expected} log-factors (one per segment of the graph), found {found}")]
    FactorCount {
        /// Number of segments `|A|` of the graph.
        expected: usize,
        /// Number of log-factors given.
        found: usize,
    },
    /// A log-factor is NaN or infinite.
    #[error("log-factor #{index} of segment {segment:?} is not finite: {value}")]
    NonFiniteFactor {
        /// Index of the segment in graph order.
        index: usize,
        /// The segment.
        segment: Segment,
        /// The offending value.
        value: f64,
    },
    /// `log Z` overflowed to an infinity: the log-factors are too large in magnitude.
    #[error("log Z is not finite (forward {forward}, backward {backward}): log-factors too large")]
    NonFiniteLogZ {
        /// `log Z` from the forward messages.
        forward: f64,
        /// `log Z` from the backward messages.
        backward: f64,
    },
    /// `log Z` from the forward and from the backward messages disagree beyond
    /// [`crate::LOG_Z_RELATIVE_TOLERANCE`] (an internal consistency check).
    #[error(
        "log Z disagrees between forward ({forward}) and backward ({backward}) messages beyond the tolerance {tolerance}"
    )]
    InconsistentLogZ {
        /// `log Z` from the forward messages.
        forward: f64,
        /// `log Z` from the backward messages.
        backward: f64,
        /// The absolute tolerance that was exceeded.
        tolerance: f64,
    },
    /// A segmentation's score overflowed to an infinity.
    #[error("the most probable segmentation's log-score is not finite: {log_score}")]
    NonFiniteScore {
        /// The overflowing score.
        log_score: f64,
    },
    /// A semi-Markov model needs at least one primitive label.
    #[error("a semi-Markov model needs at least one label, found 0")]
    NoLabels,
    /// The log-transition table of [`crate::Transitions`] must be `(K+1) × (K+1)`.
    #[error(
        "a log-transition table for {labels} labels needs ({labels}+1)² = {expected} entries, found {found}"
    )]
    TransitionShape {
        /// Number of labels `K`.
        labels: usize,
        /// `(K + 1)²`.
        expected: usize,
        /// Number of entries given.
        found: usize,
    },
    /// A log-transition is NaN or `+∞` (`−∞`, a forbidden transition, is allowed).
    #[error("log-transition from {from} to {to} is NaN or +∞: {value} (index K is START/END)")]
    InvalidTransition {
        /// Row of the entry (`K` for START).
        from: usize,
        /// Column of the entry (`K` for END).
        to: usize,
        /// The offending value.
        value: f64,
    },
    /// One score per (segment, label) is needed: `|A| · K` values, segment-major.
    #[error("expected {segments} segments × {labels} labels = {expected} scores, found {found}")]
    ScoreShape {
        /// Number of segments `|A|` of the graph.
        segments: usize,
        /// Number of labels `K`.
        labels: usize,
        /// `|A| · K`.
        expected: usize,
        /// Number of scores given.
        found: usize,
    },
    /// A (segment, label) score is NaN or `+∞` (`−∞`, an impossible pair, is allowed).
    #[error("score #{index} of segment {segment:?} with label {label} is NaN or +∞: {value}")]
    InvalidScore {
        /// Index `s · K + k` of the score.
        index: usize,
        /// The segment `s`.
        segment: Segment,
        /// The label `k`.
        label: usize,
        /// The offending value.
        value: f64,
    },
    /// Every labelled segmentation scores `−∞`: the scores and forbidden transitions leave
    /// no possible explanation of the trajectory.
    #[error(
        "every labelled segmentation of the {segments} segments with {labels} labels has probability zero"
    )]
    Infeasible {
        /// Number of segments `|A|` of the graph.
        segments: usize,
        /// Number of labels `K`.
        labels: usize,
    },
    /// Brute-force enumeration of labelled segmentations is refused above
    /// [`crate::reference::MAX_LABELLINGS`] (`K (K+1)^N` of them without a maximum span).
    #[error(
        "brute-force enumeration of {count} labelled segmentations ({cuts} cuts, {labels} labels) refused: at most {max}"
    )]
    TooManyLabellings {
        /// Number of interior candidate cuts `N`.
        cuts: usize,
        /// Number of labels `K`.
        labels: usize,
        /// The bound `K (K+1)^N` (saturated at `usize::MAX`).
        count: usize,
        /// The limit.
        max: usize,
    },
    /// Brute-force enumeration is refused for more than [`crate::reference::MAX_CUTS`] cuts.
    #[error("brute-force enumeration of {count} candidate cuts refused: at most {max}")]
    TooManyCuts {
        /// Number of interior candidate cuts `N`.
        count: usize,
        /// The limit.
        max: usize,
    },
}
