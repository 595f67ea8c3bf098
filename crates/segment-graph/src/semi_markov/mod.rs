//! Semi-Markov ProbS: exact inference over all segmentations *and* labellings of one
//! trajectory (issue 18; the paper's model, Eqs. 11–18, is the special case `K = 1`,
//! `log A ≡ 0`).
//!
//! Every segment `s` of a segmentation carries a primitive label `k ∈ 0..K`. A labelled
//! segmentation `(s_1, k_1), …, (s_m, k_m)` (segments in time order, from cut point `0` to
//! `N + 1`) scores
//!
//! `log f = Σ_i score(s_i, k_i) + log A[START, k_1] + Σ_{i>1} log A[k_{i−1}, k_i] + log A[k_m, END]`
//!
//! with `score(s, k)` a caller-given log-factor per (segment of the graph, label) — e.g.
//! `log p(shape | θ_k) + log p(duration | k) + log p(c_s)` — and `log A` the
//! `(K+1) × (K+1)` log-transition table of [`Transitions`], whose row `K` is START and whose
//! column `K` is END. `−∞` is allowed in both (an impossible pair, a forbidden transition).
//!
//! Scores are laid out segment-major: `log_scores[s · K + k] = score(s, k)` for the segment
//! `graph.segments()[s]`; every per-(segment, label) vector of this module follows that
//! layout, and every per-(cut point, label) one the layout `[j · K + k]`, `j = 0..=N+1`.
//!
//! # Messages (cut point `j`, label `k`)
//! * entering: `log G[0, k] = log A[START, k]`,
//!   `log G[i, k] = logsumexp_{k'} (log F[i, k'] + log A[k', k])` for `1 ≤ i ≤ N` — all that
//!   comes before a `k`-segment starting at cut point `i`;
//! * forward: `log F[j, k] = logsumexp_{i : s_{i,j} ∈ graph} (log G[i, k] + score(s_{i,j}, k))`
//!   — every labelled segmentation of `c_0..c_j` whose last segment ends at `j` with label `k`
//!   (`log F[0, k] = −∞`);
//! * `log Z = logsumexp_k (log F[N+1, k] + log A[k, END])`;
//! * backward: `log H[N+1, k] = log A[k, END]`,
//!   `log H[j, k] = logsumexp_{k'} (log A[k, k'] + log E[j, k'])` for `1 ≤ j ≤ N` — all that
//!   comes after a `k`-segment ending at cut point `j` (`log H[0, k] = −∞`);
//! * outgoing: `log E[i, k] = logsumexp_{j : s_{i,j} ∈ graph} (score(s_{i,j}, k) + log H[j, k])`,
//!   and `log Z = logsumexp_k (log A[START, k] + log E[0, k])` (checked against the forward).
//!
//! The `K²` transition sums (`G`, `H`, expected transitions) are done once per cut point,
//! the segment sums once per (segment, label): `O(|A| · K + (N + 2) · K²)` work, i.e.
//! `O(N · L · K + N · K²)` with a maximum span `L`. Exponentials, the bulk of the time: two
//! per (segment, label) — the forward and the backward sums; the marginals reuse the
//! backward's — against the paper's three per segment in [`crate::posterior`], and `O(K)`
//! per cut point: the transition sums factor `exp(log F − max) · exp(log A − max)` with the
//! second factor computed once, falling back to the log-space sum wherever a term that
//! matters would leave the normal range of `f64` (so the results are those of the plain
//! log-space sums to rounding, checked against enumeration).
//!
//! [`posterior`] gives `log Z`, every (segment, label) marginal, every segment's marginal
//! and the expected transition counts; [`most_probable`] the MAP labelled segmentation
//! (Viterbi); [`filter`] the normalised forward messages (online use).
//! [`crate::reference::enumerate_labelled`] evaluates all of it by brute force, for tests.
//!
//! # Example
//! ```
//! use probseg_segment_graph::{semi_markov, Cuts, SegmentGraph, Transitions};
//!
//! // 10 samples, candidate cuts at samples 3 and 6; two labels.
//! let graph = SegmentGraph::new(Cuts::new(10, vec![3, 6])?, None)?;
//! let labels = 2;
//! // Label 0 fits the first third, label 1 the rest; everything else scores −2.
//! let log_scores: Vec<f64> = graph
//!     .segments()
//!     .iter()
//!     .flat_map(|&s| {
//!         let first = if (s.start, s.end) == (0, 1) { 3.0 } else { -2.0 };
//!         let rest = if (s.start, s.end) == (1, 3) { 3.0 } else { -2.0 };
//!         [first, rest]
//!     })
//!     .collect();
//! // Label 0 must come first and be followed by label 1 (log A = −∞ forbids the rest).
//! let never = f64::NEG_INFINITY;
//! let transitions = Transitions::new(
//!     labels,
//!     vec![
//!         never, 0.0, never, // from 0: to 0, to 1, to END
//!         never, never, 0.0, // from 1
//!         0.0, never, never, // from START
//!     ],
//! )?;
//! let result = semi_markov::posterior(&graph, &log_scores, &transitions)?;
//! let best = semi_markov::most_probable(&graph, &log_scores, &transitions)?;
//! assert_eq!(best.cuts(&graph), vec![3]);
//! assert_eq!(best.labels(), vec![0, 1]);
//! assert!((best.log_score - 6.0).abs() < 1e-12);
//! // Exactly one transition 0 → 1 in every allowed labelled segmentation.
//! assert!((result.expected_transitions[1] - 1.0).abs() < 1e-12);
//! # Ok::<(), probseg_segment_graph::Error>(())
//! ```

mod filtering;
mod forward_backward;
mod kernels;
mod viterbi;

pub use filtering::{Filtering, filter};
pub use forward_backward::{LabelledPosterior, posterior};
pub use viterbi::most_probable;

use crate::error::{Error, Result};
use crate::graph::{Segment, SegmentGraph};
use serde::{Deserialize, Serialize};

/// The `(K+1) × (K+1)` log-transition table `log A` of a semi-Markov model with `K` labels,
/// row-major: `log_table[from · (K+1) + to]`. Rows `0..K` are the label a segment has, row
/// `K` is START (before the first segment); columns `0..K` are the next segment's label,
/// column `K` is END (after the last segment). The entry `[K, K]` (START → END, a trajectory
/// without segments) is never used. `−∞` forbids a transition; the table need not be
/// normalised (any finite log-factors).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Transitions {
    labels: usize,
    log_table: Vec<f64>,
}

impl Transitions {
    /// The table `log_table` (`(labels + 1)²` entries, layout as above).
    ///
    /// # Errors
    /// [`Error::NoLabels`] for `labels = 0`; [`Error::TransitionShape`] unless
    /// `log_table.len() = (labels + 1)²`; [`Error::InvalidTransition`] for a NaN or `+∞`
    /// entry.
    pub fn new(labels: usize, log_table: Vec<f64>) -> Result<Self> {
        if labels == 0 {
            return Err(Error::NoLabels);
        }
        let width = labels + 1;
        if log_table.len() != width * width {
            return Err(Error::TransitionShape {
                labels,
                expected: width * width,
                found: log_table.len(),
            });
        }
        if let Some(index) = log_table.iter().position(|v| !is_log_factor(*v)) {
            return Err(Error::InvalidTransition {
                from: index / width,
                to: index % width,
                value: log_table[index],
            });
        }
        Ok(Self { labels, log_table })
    }

    /// `log A ≡ 0`: every transition, start and end has log-factor 0, so the labels carry no
    /// order. With `labels = 1` this is the paper's model of independent segments: the
    /// semi-Markov [`posterior`] equals [`crate::posterior`] on the same scores.
    ///
    /// # Errors
    /// [`Error::NoLabels`] for `labels = 0`.
    pub fn neutral(labels: usize) -> Result<Self> {
        Self::new(labels, vec![0.0; (labels + 1) * (labels + 1)])
    }

    /// Number of labels `K`.
    pub fn labels(&self) -> usize {
        self.labels
    }

    /// The whole table, row-major `(K+1) × (K+1)`.
    pub fn log_table(&self) -> &[f64] {
        &self.log_table
    }

    /// `log A[from, to]` between two labels `< K`.
    ///
    /// # Panics
    /// When `from` or `to` exceeds `K`.
    pub fn log_between(&self, from: usize, to: usize) -> f64 {
        assert!(
            from < self.labels && to < self.labels,
            "labels out of range"
        );
        self.log_table[from * (self.labels + 1) + to]
    }

    /// `log A[START, label]`: the first segment has label `label`.
    ///
    /// # Panics
    /// When `label ≥ K`.
    pub fn log_start(&self, label: usize) -> f64 {
        assert!(label < self.labels, "label out of range");
        self.log_table[self.labels * (self.labels + 1) + label]
    }

    /// `log A[label, END]`: the last segment has label `label`.
    ///
    /// # Panics
    /// When `label ≥ K`.
    pub fn log_end(&self, label: usize) -> f64 {
        assert!(label < self.labels, "label out of range");
        self.log_table[label * (self.labels + 1) + self.labels]
    }
}

/// A segment with its primitive label.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub struct LabelledSegment {
    /// The segment.
    pub segment: Segment,
    /// Its label `k < K`.
    pub label: usize,
}

/// One labelled segmentation: consecutive segments from cut point `0` to `N + 1`, each with
/// its label.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelledSegmentation {
    /// The labelled segments, in time order.
    pub segments: Vec<LabelledSegment>,
    /// `log f = Σ_i score(s_i, k_i) + log A[START, k_1] + Σ_{i>1} log A[k_{i−1}, k_i]
    /// + log A[k_m, END]`: the unnormalised log-score (probability `exp(log_score − log Z)`).
    pub log_score: f64,
}

impl LabelledSegmentation {
    /// The segments without their labels.
    pub fn segments(&self) -> Vec<Segment> {
        self.segments.iter().map(|s| s.segment).collect()
    }

    /// The labels, in time order.
    pub fn labels(&self) -> Vec<usize> {
        self.segments.iter().map(|s| s.label).collect()
    }

    /// The active interior cuts as sample indices, increasing (as
    /// [`crate::Segmentation::cuts`]).
    ///
    /// # Panics
    /// When a segment does not belong to `graph`'s cut points.
    pub fn cuts(&self, graph: &SegmentGraph) -> Vec<usize> {
        let interior = self.segments.len().saturating_sub(1);
        self.segments[..interior]
            .iter()
            .map(|s| graph.cuts().point(s.segment.end))
            .collect()
    }
}

/// A usable log-factor: finite or `−∞` (not NaN, not `+∞`).
fn is_log_factor(value: f64) -> bool {
    value < f64::INFINITY
}

/// Checks that there is one score per (segment, label), each finite or `−∞`.
pub(crate) fn check_scores(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
) -> Result<()> {
    let labels = transitions.labels();
    let expected = graph.len() * labels;
    if log_scores.len() != expected {
        return Err(Error::ScoreShape {
            segments: graph.len(),
            labels,
            expected,
            found: log_scores.len(),
        });
    }
    match log_scores.iter().position(|v| !is_log_factor(*v)) {
        Some(index) => Err(Error::InvalidScore {
            index,
            segment: graph.segments()[index / labels],
            label: index % labels,
            value: log_scores[index],
        }),
        None => Ok(()),
    }
}

/// Largest magnitude among the finite values (0 when there are none).
fn finite_magnitude(values: &[f64]) -> f64 {
    values
        .iter()
        .map(|v| if v.is_finite() { v.abs() } else { 0.0 })
        .fold(0.0_f64, f64::max)
}

/// True when a message overflowed (`+∞`) or is NaN; with inputs finite or `−∞`, a NaN can
/// only follow an overflow.
fn overflowed(messages: &[f64]) -> bool {
    messages.iter().any(|v| !is_log_factor(*v))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Cuts;

    #[test]
    fn transitions_layout_and_validation() {
        let table: Vec<f64> = (0..9).map(|n| -(n as f64)).collect();
        let transitions = Transitions::new(2, table).unwrap();
        assert_eq!(transitions.log_between(0, 1), -1.0);
        assert_eq!(transitions.log_between(1, 0), -3.0);
        assert_eq!(transitions.log_end(0), -2.0);
        assert_eq!(transitions.log_end(1), -5.0);
        assert_eq!(transitions.log_start(0), -6.0);
        assert_eq!(transitions.log_start(1), -7.0);
        assert_eq!(Transitions::new(0, vec![0.0]), Err(Error::NoLabels));
        assert_eq!(
            Transitions::new(2, vec![0.0; 8]),
            Err(Error::TransitionShape {
                labels: 2,
                expected: 9,
                found: 8
            })
        );
        for value in [f64::NAN, f64::INFINITY] {
            let mut table = vec![0.0; 9];
            table[5] = value;
            assert!(matches!(
                Transitions::new(2, table),
                Err(Error::InvalidTransition { from: 1, to: 2, .. })
            ));
        }
        let mut table = vec![0.0; 9];
        table[5] = f64::NEG_INFINITY;
        assert!(Transitions::new(2, table).is_ok());
    }

    #[test]
    fn score_validation() {
        let graph = SegmentGraph::new(Cuts::new(6, vec![2]).unwrap(), None).unwrap();
        let transitions = Transitions::neutral(2).unwrap();
        assert!(matches!(
            check_scores(&graph, &[0.0; 5], &transitions),
            Err(Error::ScoreShape {
                segments: 3,
                labels: 2,
                expected: 6,
                found: 5
            })
        ));
        let mut scores = [f64::NEG_INFINITY; 6];
        assert_eq!(check_scores(&graph, &scores, &transitions), Ok(()));
        scores[3] = f64::NAN;
        assert!(matches!(
            check_scores(&graph, &scores, &transitions),
            Err(Error::InvalidScore { index: 3, label: 1, segment, .. }) if segment == Segment::new(0, 2)
        ));
    }
}
