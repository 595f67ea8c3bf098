//! Online filtering: the normalised forward messages.
//!
//! What a segment graph can give online, and what it cannot. The forward message
//! `log F[j, k]` sums over the labelled segmentations of `c_0..c_j` whose last segment ends at
//! cut point `j` with label `k`; it uses only the scores of segments that *end at or before*
//! `c_j`, so it is available as soon as the samples up to `c_j` are (a prefix of the
//! trajectory, cut at `c_j`, gives the same rows `0..=j`). The probability of each label
//! running at an arbitrary sample `t` given the data up to `t` is *not* available: the
//! segment covering `t` ends later, and its score (a ProMP shape likelihood of the whole
//! segment, a duration) is not a product of per-sample terms that could be split at `t`. So
//! the exact online quantities are per cut point, conditioned on a boundary at that cut.

use super::forward_backward::forward;
use super::{Transitions, check_scores};
use crate::error::Result;
use crate::graph::SegmentGraph;
use promp::log_sum_exp_iter;
use serde::{Deserialize, Serialize};

/// The normalised forward messages of one trajectory, per cut point `j = 0..=N+1` and label
/// `k`, layout `[j · K + k]`. Row 0 (no segment ends at `c_0`) and rows where every
/// `log F[j, ·]` is `−∞` (no labelled segmentation of the prefix has a boundary at `j`) are
/// zero.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Filtering {
    /// Number of labels `K`.
    pub labels: usize,
    /// `log F[j, k]` (module doc of [`crate::semi_markov`]).
    pub log_forward: Vec<f64>,
    /// `log Σ_k F[j, k]`: the log-sum over all labelled segmentations of the prefix
    /// `c_0..c_j` that end with a boundary at `j` (START factor and transitions included, no
    /// END factor); `−∞` at `j = 0`.
    pub log_evidence: Vec<f64>,
    /// `p(label k | a segment ends at c_j; scores of the segments ending at or before c_j)
    /// = F[j, k] / Σ_{k'} F[j, k']`: the label of the segment just ended, if a boundary is at
    /// `c_j`, with everything after `c_j` ignored (the prefix model with no END factor). At
    /// `j < N + 1` this is the filter; the offline [`crate::LabelledPosterior`] also uses the
    /// data after `c_j`.
    pub boundary_label: Vec<f64>,
    /// `p(label k | c_j is the trajectory's end; scores up to c_j)
    /// = F[j, k] A[k, END] / Σ_{k'} F[j, k'] A[k', END]`: the same with the END factor, the
    /// label of the last segment if the demonstration stopped at `c_j`. At `j = N + 1` it is
    /// the offline posterior of the last segment's label
    /// ([`crate::LabelledPosterior::end_marginals`] row `N + 1`); with `log A[·, END]`
    /// constant it equals [`Self::boundary_label`].
    pub final_label: Vec<f64>,
}

impl Filtering {
    /// [`Self::boundary_label`] of cut point `j`: `K` probabilities (zeros where undefined).
    ///
    /// # Panics
    /// When `j > N + 1`.
    pub fn boundary_label_at(&self, j: usize) -> &[f64] {
        &self.boundary_label[j * self.labels..(j + 1) * self.labels]
    }

    /// [`Self::final_label`] of cut point `j`.
    ///
    /// # Panics
    /// When `j > N + 1`.
    pub fn final_label_at(&self, j: usize) -> &[f64] {
        &self.final_label[j * self.labels..(j + 1) * self.labels]
    }
}

/// `exp(values[k] − logsumexp values)`, or zeros when every value is `−∞`; also returns the
/// log-sum.
fn normalise(values: impl Iterator<Item = f64> + Clone, out: &mut Vec<f64>) -> f64 {
    let total = log_sum_exp_iter(values.clone());
    if total == f64::NEG_INFINITY {
        out.extend(values.map(|_| 0.0));
    } else {
        out.extend(values.map(|v| (v - total).exp().min(1.0)));
    }
    total
}

/// The normalised forward messages [`Filtering`] of every cut point, from the forward pass
/// only (`O(|A| · K + (N + 2) · K²)`). Row `j` depends only on the scores of segments ending
/// at or before cut point `j`. Infeasibility is not an error here (online, a prefix can
/// have no explanation): such rows are zero and their `log_evidence` is `−∞`.
///
/// # Errors
/// [`crate::Error::ScoreShape`], [`crate::Error::InvalidScore`] as for
/// [`super::posterior`]; [`crate::Error::NonFiniteLogZ`] when a forward message overflows.
pub fn filter(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
) -> Result<Filtering> {
    check_scores(graph, log_scores, transitions)?;
    let labels = transitions.labels();
    let (log_forward, log_entering) = forward(graph, log_scores, transitions);
    if super::overflowed(&log_forward) || super::overflowed(&log_entering) {
        return Err(crate::error::Error::NonFiniteLogZ {
            forward: f64::INFINITY,
            backward: f64::NAN,
        });
    }
    let points = graph.point_count();
    let mut log_evidence = Vec::with_capacity(points);
    let mut boundary_label = Vec::with_capacity(points * labels);
    let mut final_label = Vec::with_capacity(points * labels);
    for row in log_forward.chunks_exact(labels) {
        log_evidence.push(normalise(row.iter().copied(), &mut boundary_label));
        normalise(
            row.iter()
                .enumerate()
                .map(|(k, f)| f + transitions.log_end(k)),
            &mut final_label,
        );
    }
    Ok(Filtering {
        labels,
        log_forward,
        log_evidence,
        boundary_label,
        final_label,
    })
}
