//! Forward–backward over (cut point, label): `log Z`, the (segment, label) marginals and the
//! expected transition counts (the E-step of a semi-Markov ProbS).

use super::kernels::{ColumnSums, Mixing};
use super::{Transitions, check_scores, finite_magnitude, overflowed};
use crate::error::{Error, Result};
use crate::graph::SegmentGraph;
use crate::messages::check_log_z;
use promp::log_sum_exp_iter;
use serde::{Deserialize, Serialize};

/// The posterior over labelled segmentations of one trajectory.
///
/// Layouts: per (segment, label) `[s · K + k]` in graph order; per (cut point, label)
/// `[j · K + k]`, `j = 0..=N+1`; transitions `[from · (K+1) + to]` as [`Transitions`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LabelledPosterior {
    /// Number of labels `K`.
    pub labels: usize,
    /// `log Z = log Σ_{segmentations S} Σ_{labellings} exp(log f)`, from the forward messages
    /// (`logsumexp_k (log F[N+1, k] + log A[k, END])`), checked against the backward ones.
    pub log_z: f64,
    /// `p(s, k) = exp(log G[i, k] + score(s_{i,j}, k) + log H[j, k] − log Z)`: the probability
    /// that segment `s = s_{i,j}` is in the segmentation with label `k`; `|A| · K` values.
    pub marginals: Vec<f64>,
    /// `α_s = Σ_k p(s, k)`: the probability that segment `s` is in the segmentation (the
    /// semi-Markov counterpart of [`crate::Posterior::alpha`], Eq. 12).
    pub alpha: Vec<f64>,
    /// `p(j, k) = exp(log F[j, k] + log H[j, k] − log Z)`: the probability that a segment
    /// with label `k` ends at cut point `j` (row 0 is zero; row `N + 1` is the last segment's
    /// label).
    pub end_marginals: Vec<f64>,
    /// Expected transition counts, `(K+1) × (K+1)`:
    /// `ξ[k, k'] = Σ_{j=1}^{N} exp(log F[j, k] + log A[k, k'] + log E[j, k'] − log Z)`, the
    /// expected number of times a `k`-segment is followed by a `k'`-segment;
    /// `ξ[START, k] = exp(log A[START, k] + log E[0, k] − log Z)` and
    /// `ξ[k, END] = exp(log F[N+1, k] + log A[k, END] − log Z)`, the probabilities that the
    /// first and the last segment have label `k`; `ξ[START, END] = 0`. Row `k` (END
    /// included) and column `k` (START included) each sum to the expected number of
    /// `k`-segments `Σ_s p(s, k)`; the START row and the END column each sum to one.
    pub expected_transitions: Vec<f64>,
    /// `log F[j, k]`, per cut point and label (see the module doc; row 0 is `−∞`).
    pub log_forward: Vec<f64>,
    /// `log H[j, k]`, per cut point and label (see the module doc; row 0 is `−∞`).
    pub log_backward: Vec<f64>,
}

impl LabelledPosterior {
    /// `p(s, k)` for the segment at `segment_index` in graph order.
    ///
    /// # Panics
    /// When the index or the label is out of range.
    pub fn marginal(&self, segment_index: usize, label: usize) -> f64 {
        assert!(label < self.labels, "label out of range");
        self.marginals[segment_index * self.labels + label]
    }

    /// `ξ[from, to]`, with `K` for START (as `from`) and END (as `to`).
    ///
    /// # Panics
    /// When `from` or `to` exceeds `K`.
    pub fn expected_transition(&self, from: usize, to: usize) -> f64 {
        assert!(
            from <= self.labels && to <= self.labels,
            "index out of range"
        );
        self.expected_transitions[from * (self.labels + 1) + to]
    }
}

/// Forward messages `(log F, log G)`, each `(N+2) × K`:
/// `log G[0, k] = log A[START, k]`, `log G[i, k] = logsumexp_{k'} (log F[i, k'] + log A[k', k])`
/// and `log F[j, k] = logsumexp_i (log G[i, k] + score(s_{i,j}, k))`. Row `N + 1` of `G` is
/// unused (`−∞`). Inputs are assumed checked.
pub(super) fn forward(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
) -> (Vec<f64>, Vec<f64>) {
    let labels = transitions.labels();
    let points = graph.point_count();
    let mut log_forward = vec![f64::NEG_INFINITY; points * labels];
    let mut log_entering = vec![f64::NEG_INFINITY; points * labels];
    for k in 0..labels {
        log_entering[k] = transitions.log_start(k);
    }
    let mut columns = ColumnSums::new(labels);
    let mut into = Mixing::new(transitions.log_table(), labels, true);
    for end in 1..points {
        // Segments ending at `end`: one row of K values per start.
        let starts = graph.starts_ending_at(end);
        let out = &mut log_forward[end * labels..(end + 1) * labels];
        columns.log_sum_exp(
            starts.len(),
            |row, values| {
                let start = starts.start + row;
                let segment = graph.starting_at(start).start + end - start - 1;
                let scores = &log_scores[segment * labels..(segment + 1) * labels];
                let entering = &log_entering[start * labels..(start + 1) * labels];
                for ((value, g), s) in values.iter_mut().zip(entering).zip(scores) {
                    *value = g + s;
                }
            },
            out,
        );
        if end + 1 < points {
            // The K² part, once per cut point.
            into.apply(out, &mut log_entering[end * labels..(end + 1) * labels]);
        }
    }
    (log_forward, log_entering)
}

/// Where the backward pass writes the (segment, label) marginals as it goes, given the
/// entering messages and `log Z` of the forward pass.
struct Marginals<'a> {
    log_entering: &'a [f64],
    log_z: f64,
    /// `p(s, k)`, `|A| · K`.
    pairs: &'a mut [f64],
    /// `α_s`, `|A|`.
    alpha: &'a mut [f64],
    /// `exp(log G[i, k] + max_k − log Z)` of the current start `i`.
    factors: Vec<f64>,
}

impl Marginals<'_> {
    /// `p(s_{i,j}, k) = exp(v − max_k) · exp(log G[i, k] + max_k − log Z)` for the segments
    /// starting at `start`, with `v = score(s_{i,j}, k) + log H[j, k]` and its shifted
    /// exponentials left by the log-sum-exp of `log E[i, k]`: one exponential per label
    /// instead of one per (segment, label). Both factors are at most one (`log G[i, k] +
    /// log E[i, k] − log Z ≤ 0` and `max_k ≤ log E[i, k]`), so nothing overflows, and a
    /// product that loses precision to underflow is below `1e-300`.
    fn add(&mut self, start: usize, segments: std::ops::Range<usize>, columns: &ColumnSums) {
        let labels = self.factors.len();
        let (exponentials, maxima) = columns.exponentials();
        let entering = &self.log_entering[start * labels..(start + 1) * labels];
        for ((factor, g), max) in self.factors.iter_mut().zip(entering).zip(maxima) {
            let exponent = g + max - self.log_z;
            *factor = if exponent > f64::NEG_INFINITY {
                exponent.exp().min(1.0)
            } else {
                0.0
            };
        }
        let pairs = &mut self.pairs[segments.start * labels..segments.end * labels];
        for ((pair, alpha), shifted) in pairs
            .chunks_exact_mut(labels)
            .zip(&mut self.alpha[segments])
            .zip(exponentials.chunks_exact(labels))
        {
            let mut total = 0.0;
            for ((p, &factor), &e) in pair.iter_mut().zip(&self.factors).zip(shifted) {
                *p = if factor > 0.0 {
                    (e * factor).min(1.0)
                } else {
                    0.0
                };
                total += *p;
            }
            *alpha = total.min(1.0);
        }
    }
}

/// Backward messages `(log H, log E)`, each `(N+2) × K`:
/// `log H[N+1, k] = log A[k, END]`, `log H[j, k] = logsumexp_{k'} (log A[k, k'] + log E[j, k'])`
/// and `log E[i, k] = logsumexp_j (score(s_{i,j}, k) + log H[j, k])`. Row 0 of `H` and row
/// `N + 1` of `E` are `−∞`. With `marginals`, also every `p(s, k)` and `α_s`. Inputs are
/// assumed checked.
fn backward(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
    out_of: &mut Mixing,
    mut marginals: Option<Marginals<'_>>,
) -> (Vec<f64>, Vec<f64>) {
    let labels = transitions.labels();
    let points = graph.point_count();
    let mut log_backward = vec![f64::NEG_INFINITY; points * labels];
    let mut log_outgoing = vec![f64::NEG_INFINITY; points * labels];
    for k in 0..labels {
        log_backward[(points - 1) * labels + k] = transitions.log_end(k);
    }
    let mut columns = ColumnSums::new(labels);
    for start in (0..points - 1).rev() {
        // Segments starting at `start` are contiguous, as are the H rows of their ends.
        let range = graph.starting_at(start);
        let scores = &log_scores[range.start * labels..range.end * labels];
        let later = &log_backward[(start + 1) * labels..(start + 1 + range.len()) * labels];
        let out = &mut log_outgoing[start * labels..(start + 1) * labels];
        columns.log_sum_exp(
            range.len(),
            |row, values| {
                let scores = &scores[row * labels..(row + 1) * labels];
                let later = &later[row * labels..(row + 1) * labels];
                for ((value, s), h) in values.iter_mut().zip(scores).zip(later) {
                    *value = s + h;
                }
            },
            out,
        );
        if let Some(marginals) = marginals.as_mut() {
            marginals.add(start, range, &columns);
        }
        if start > 0 {
            // The K² part, once per cut point.
            out_of.apply(out, &mut log_backward[start * labels..(start + 1) * labels]);
        }
    }
    (log_backward, log_outgoing)
}

/// `logsumexp_k (log F[N+1, k] + log A[k, END])`.
fn forward_log_z(log_forward: &[f64], transitions: &Transitions) -> f64 {
    let labels = transitions.labels();
    let last = &log_forward[log_forward.len() - labels..];
    log_sum_exp_iter(
        last.iter()
            .enumerate()
            .map(|(k, f)| f + transitions.log_end(k)),
    )
}

/// The exact posterior over all segmentations and labellings: `log Z`, `p(s, k)`, `α_s`,
/// `p(j, k)` and the expected transition counts `ξ` (see [`LabelledPosterior`] for the
/// formulas and the module doc for the messages). `O(|A| · K + (N + 2) · K²)`.
///
/// # Errors
/// [`Error::ScoreShape`] unless `log_scores.len() = |A| · K`; [`Error::InvalidScore`] for a
/// NaN or `+∞` score; [`Error::Infeasible`] when every labelled segmentation scores `−∞`;
/// [`Error::NonFiniteLogZ`] when a message overflows; [`Error::InconsistentLogZ`] when the
/// forward and backward `log Z` disagree beyond [`crate::LOG_Z_RELATIVE_TOLERANCE`] times
/// the magnitude of the numbers summed.
pub fn posterior(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
) -> Result<LabelledPosterior> {
    check_scores(graph, log_scores, transitions)?;
    let labels = transitions.labels();
    let width = labels + 1;
    let points = graph.point_count();
    let (log_forward, log_entering) = forward(graph, log_scores, transitions);
    let forward_z = forward_log_z(&log_forward, transitions);
    let mut marginals = vec![0.0; graph.len() * labels];
    let mut alpha = vec![0.0; graph.len()];
    let sink = forward_z.is_finite().then(|| Marginals {
        log_entering: &log_entering,
        log_z: forward_z,
        pairs: &mut marginals,
        alpha: &mut alpha,
        factors: vec![0.0; labels],
    });
    let mut out_of = Mixing::new(transitions.log_table(), labels, false);
    let (log_backward, log_outgoing) = backward(graph, log_scores, transitions, &mut out_of, sink);
    let backward_z =
        log_sum_exp_iter((0..labels).map(|k| transitions.log_start(k) + log_outgoing[k]));
    if [&log_forward, &log_entering, &log_backward, &log_outgoing]
        .iter()
        .any(|m| overflowed(m))
        || !(forward_z < f64::INFINITY && backward_z < f64::INFINITY)
    {
        return Err(Error::NonFiniteLogZ {
            forward: forward_z,
            backward: backward_z,
        });
    }
    if forward_z == f64::NEG_INFINITY && backward_z == f64::NEG_INFINITY {
        return Err(Error::Infeasible {
            segments: graph.len(),
            labels,
        });
    }
    let scale = 1.0
        + finite_magnitude(log_scores)
        + finite_magnitude(transitions.log_table())
        + [&log_forward, &log_entering, &log_backward, &log_outgoing]
            .iter()
            .map(|m| finite_magnitude(m))
            .fold(0.0, f64::max);
    // A −∞ on one side only is a disagreement too (infinite difference).
    let log_z = check_log_z(forward_z, backward_z, scale)?;
    let probability = |log_value: f64| (log_value - log_z).exp().min(1.0);

    let end_marginals: Vec<f64> = log_forward
        .iter()
        .zip(&log_backward)
        .map(|(f, h)| probability(f + h))
        .collect();

    // ξ[k, k'] at cut point j = p(j, k) · exp(log A[k, k'] + log E[j, k'] − log H[j, k]): the
    // end marginal times the conditional probability of the next label, K² products and K
    // exponentials per cut point.
    let mut expected_transitions = vec![0.0; width * width];
    let mut weights = vec![0.0; labels];
    for end in 1..points - 1 {
        let ends = &end_marginals[end * labels..(end + 1) * labels];
        if ends.iter().all(|p| *p == 0.0) {
            continue;
        }
        let outgoing = &log_outgoing[end * labels..(end + 1) * labels];
        out_of.prepare(outgoing);
        for (from, &p) in ends.iter().enumerate() {
            if p == 0.0 {
                continue;
            }
            out_of.weights(
                from,
                outgoing,
                log_backward[end * labels + from],
                &mut weights,
            );
            let counts = &mut expected_transitions[from * width..from * width + labels];
            for (count, weight) in counts.iter_mut().zip(&weights) {
                *count += p * weight;
            }
        }
    }
    for k in 0..labels {
        expected_transitions[labels * width + k] =
            probability(transitions.log_start(k) + log_outgoing[k]);
        expected_transitions[k * width + labels] =
            probability(log_forward[(points - 1) * labels + k] + transitions.log_end(k));
    }
    Ok(LabelledPosterior {
        labels,
        log_z,
        marginals,
        alpha,
        end_marginals,
        expected_transitions,
        log_forward,
        log_backward,
    })
}
