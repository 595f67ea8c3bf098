//! Exact message passing over all segmentations, in log space (paper Eqs. 11–18, Figure 5).
//!
//! The paper passes messages between segment nodes. The forward message `δ→` of `s_{i,j}`
//! (Eq. 17) depends only on its start `i` — it sums `γ→` over every segment ending at `c_i` —
//! and the backward message `δ←` (Eq. 15) only on its end `j`. So one message per cut point
//! suffices:
//!
//! * `log_forward[j] = log Σ_{S ∈ segmentations of c_0..c_j} ∏ f(s)`
//!   `= logsumexp_i (log_forward[i] + log f(s_{i,j}))`, `log_forward[0] = 0`;
//! * `log_backward[i] = logsumexp_j (log f(s_{i,j}) + log_backward[j])`,
//!   `log_backward[N+1] = 0`;
//!
//! so `δ→_{s_{i,j}} = exp(log_forward[i])`, `δ←_{s_{i,j}} = exp(log_backward[j])`,
//! `γ→_s = f(s) δ→_s` (Eq. 18), `γ←_s = f(s) δ←_s` (Eq. 16), and
//! `Z = exp(log_forward[N+1]) = exp(log_backward[0])`. Each pass touches every segment once:
//! O(|A|) work.

use crate::error::{Error, Result};
use crate::graph::{Segment, SegmentGraph};
use promp::log_sum_exp_iter;
use rand::{Rng, RngExt};
use serde::{Deserialize, Serialize};

/// Relative tolerance of the check that `log Z` from the forward and from the backward
/// messages agree: `|log Z→ − log Z←| ≤ 1e-9 · scale`, with
/// `scale = 1 + max_s |log f(s)| + max_k max(|log_forward[k]|, |log_backward[k]|)` the
/// magnitude of the numbers summed (rounding errors are relative to those, not to `log Z`,
/// which may be small after cancellation). Violation: [`Error::InconsistentLogZ`].
pub const LOG_Z_RELATIVE_TOLERANCE: f64 = 1e-9;

/// The posterior over segments of one trajectory (Eqs. 12–18).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Posterior {
    /// `log Z` (Eq. 11), the log-sum over all segmentations of the product of their factors;
    /// with factors `log p(c_s) + log p(s | Θ)` it is `log p(τ | Θ) − log p_c` (Eq. 6 and
    /// [`crate::CutPrior::log_p_cut`]). Taken from the forward messages, checked against
    /// the backward ones.
    pub log_z: f64,
    /// Eq. 12: `α_s = δ→_s f(s) δ←_s / Z`, one per segment in graph order, in `[0, 1]`.
    pub alpha: Vec<f64>,
    /// `log δ→` per cut point `k = 0..=N+1`: the log-sum over all segmentations of
    /// `c_0..c_k` (Eq. 17; `log_forward[0] = 0`, `log_forward[N+1] = log Z`).
    pub log_forward: Vec<f64>,
    /// `log δ←` per cut point `k = 0..=N+1`: the log-sum over all segmentations of
    /// `c_k..c_{N+1}` (Eq. 15; `log_backward[N+1] = 0`, `log_backward[0] = log Z`).
    pub log_backward: Vec<f64>,
}

/// One segmentation of a trajectory: consecutive segments from cut point `0` to `N + 1`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Segmentation {
    /// The segments, in time order.
    pub segments: Vec<Segment>,
    /// `Σ_{s∈S} log f(s)`: the segmentation's unnormalised log-score (its probability is
    /// `exp(log_score − log Z)`).
    pub log_score: f64,
}

impl Segmentation {
    /// The active interior cuts as sample indices (the cut points between consecutive
    /// segments, end points excluded), increasing.
    ///
    /// # Panics
    /// When a segment does not belong to `graph`'s cut points.
    pub fn cuts(&self, graph: &SegmentGraph) -> Vec<usize> {
        let interior = self.segments.len().saturating_sub(1);
        self.segments[..interior]
            .iter()
            .map(|segment| graph.cuts().point(segment.end))
            .collect()
    }
}

/// Checks that there is one finite log-factor per segment.
pub(crate) fn check_factors(graph: &SegmentGraph, log_factors: &[f64]) -> Result<()> {
    if log_factors.len() != graph.len() {
        return Err(Error::FactorCount {
            expected: graph.len(),
            found: log_factors.len(),
        });
    }
    match log_factors.iter().position(|value| !value.is_finite()) {
        Some(index) => Err(non_finite(graph, log_factors, index)),
        None => Ok(()),
    }
}

fn non_finite(graph: &SegmentGraph, log_factors: &[f64], index: usize) -> Error {
    Error::NonFiniteFactor {
        index,
        segment: graph.segments()[index],
        value: log_factors[index],
    }
}

/// Forward messages per cut point (Eq. 17 reduced to cut points).
fn forward(graph: &SegmentGraph, log_factors: &[f64]) -> Vec<f64> {
    let points = graph.point_count();
    let mut log_forward = vec![0.0; points];
    for end in 1..points {
        let starts = graph.starts_ending_at(end);
        let log_forward_so_far = &log_forward[..end];
        log_forward[end] = log_sum_exp_iter(starts.map(|start| {
            log_forward_so_far[start]
                + log_factors[graph.starting_at(start).start + end - start - 1]
        }));
    }
    log_forward
}

/// Backward messages per cut point (Eq. 15 reduced to cut points).
fn backward(graph: &SegmentGraph, log_factors: &[f64]) -> Vec<f64> {
    let points = graph.point_count();
    let mut log_backward = vec![0.0; points];
    for start in (0..points - 1).rev() {
        let range = graph.starting_at(start);
        let factors = &log_factors[range];
        let later = &log_backward[start + 1..start + 1 + factors.len()];
        log_backward[start] = log_sum_exp_iter(
            factors
                .iter()
                .zip(later)
                .map(|(factor, backward)| factor + backward),
        );
    }
    log_backward
}

/// The forward `log Z` when it agrees with the backward one within
/// [`LOG_Z_RELATIVE_TOLERANCE`]` · scale`.
pub(crate) fn check_log_z(forward: f64, backward: f64, scale: f64) -> Result<f64> {
    let tolerance = LOG_Z_RELATIVE_TOLERANCE * scale;
    if (forward - backward).abs() > tolerance {
        return Err(Error::InconsistentLogZ {
            forward,
            backward,
            tolerance,
        });
    }
    Ok(forward)
}

/// The posterior `α_s` of every segment (Eqs. 12–18), in log space.
///
/// `log_factors[k] = log f(s_k)` for `graph.segments()[k]`: the caller adds the prior
/// ([`SegmentGraph::log_priors`]) to the segment's log-likelihood `log p(s | Θ)`.
///
/// # Errors
/// [`Error::FactorCount`] for a length other than `graph.len()`, [`Error::NonFiniteFactor`]
/// for a NaN or infinite factor, [`Error::NonFiniteLogZ`] when `log Z` overflows,
/// [`Error::InconsistentLogZ`] when forward and backward `log Z` disagree beyond
/// [`LOG_Z_RELATIVE_TOLERANCE`].
pub fn posterior(graph: &SegmentGraph, log_factors: &[f64]) -> Result<Posterior> {
    check_factors(graph, log_factors)?;
    let log_forward = forward(graph, log_factors);
    let log_backward = backward(graph, log_factors);
    let forward_z = log_forward[graph.point_count() - 1];
    let backward_z = log_backward[0];
    if !(forward_z.is_finite() && backward_z.is_finite()) {
        return Err(Error::NonFiniteLogZ {
            forward: forward_z,
            backward: backward_z,
        });
    }
    let magnitude = |values: &[f64]| values.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    let scale =
        1.0 + magnitude(log_factors) + magnitude(&log_forward).max(magnitude(&log_backward));
    let log_z = check_log_z(forward_z, backward_z, scale)?;
    let mut alpha = Vec::with_capacity(graph.len());
    for start in 0..graph.point_count() - 1 {
        let factors = &log_factors[graph.starting_at(start)];
        let later = &log_backward[start + 1..start + 1 + factors.len()];
        let before = log_forward[start] - log_z;
        alpha.extend(
            factors
                .iter()
                .zip(later)
                .map(|(factor, backward)| (before + factor + backward).exp().min(1.0)),
        );
    }
    Ok(Posterior {
        log_z,
        alpha,
        log_forward,
        log_backward,
    })
}

/// The most probable segmentation `S* = argmax_S Σ_{s∈S} log f(s)` (max-product/Viterbi over
/// the same graph): Algorithm 1's "underlying segmentation". Ties go to the segmentation
/// whose last differing segment starts earliest.
///
/// # Errors
/// [`Error::FactorCount`], [`Error::NonFiniteFactor`] as for [`posterior`];
/// [`Error::NonFiniteScore`] when the best score overflows.
pub fn most_probable(graph: &SegmentGraph, log_factors: &[f64]) -> Result<Segmentation> {
    check_factors(graph, log_factors)?;
    let points = graph.point_count();
    let mut best = vec![0.0; points];
    let mut from = vec![0usize; points];
    for end in 1..points {
        let mut best_score = f64::NEG_INFINITY;
        let mut best_start = end - 1;
        for start in graph.starts_ending_at(end) {
            let score = best[start] + log_factors[graph.starting_at(start).start + end - start - 1];
            if score > best_score {
                best_score = score;
                best_start = start;
            }
        }
        best[end] = best_score;
        from[end] = best_start;
    }
    let log_score = best[points - 1];
    if !log_score.is_finite() {
        return Err(Error::NonFiniteScore { log_score });
    }
    let mut segments = Vec::new();
    let mut end = points - 1;
    while end > 0 {
        segments.push(Segment::new(from[end], end));
        end = from[end];
    }
    segments.reverse();
    Ok(Segmentation {
        segments,
        log_score,
    })
}

/// One segmentation drawn from the posterior `p(S | τ) = ∏_{s∈S} f(s) / Z` (forward
/// filtering, backward sampling): the last segment given the forward messages, then its
/// predecessor, down to cut point 0. Deterministic for a seeded `rng`.
///
/// # Errors
/// As for [`posterior`] (forward messages only: no consistency check).
pub fn sample<R: Rng + ?Sized>(
    graph: &SegmentGraph,
    log_factors: &[f64],
    rng: &mut R,
) -> Result<Segmentation> {
    check_factors(graph, log_factors)?;
    let log_forward = forward(graph, log_factors);
    let log_z = log_forward[graph.point_count() - 1];
    if !log_z.is_finite() {
        return Err(Error::NonFiniteLogZ {
            forward: log_z,
            backward: f64::NAN,
        });
    }
    backward_sample(graph, log_factors, &log_forward, rng)
}

impl Posterior {
    /// One segmentation drawn from the posterior, reusing the forward messages (O(N·L) per
    /// draw instead of O(|A|)); the same draw as [`sample`] for the same `rng` state.
    ///
    /// # Errors
    /// [`Error::FactorCount`] when `log_factors` or the messages do not fit `graph`,
    /// [`Error::NonFiniteFactor`] when a factor on the sampled path is not finite.
    pub fn sample<R: Rng + ?Sized>(
        &self,
        graph: &SegmentGraph,
        log_factors: &[f64],
        rng: &mut R,
    ) -> Result<Segmentation> {
        if log_factors.len() != graph.len() {
            return Err(Error::FactorCount {
                expected: graph.len(),
                found: log_factors.len(),
            });
        }
        if self.log_forward.len() != graph.point_count() {
            return Err(Error::FactorCount {
                expected: graph.point_count(),
                found: self.log_forward.len(),
            });
        }
        backward_sample(graph, log_factors, &self.log_forward, rng)
    }
}

fn backward_sample<R: Rng + ?Sized>(
    graph: &SegmentGraph,
    log_factors: &[f64],
    log_forward: &[f64],
    rng: &mut R,
) -> Result<Segmentation> {
    let mut segments = Vec::new();
    let mut log_score = 0.0;
    let mut end = graph.point_count() - 1;
    while end > 0 {
        // p(previous cut = i | cut at end) = exp(log_forward[i] + log f(s_{i,end}) − log_forward[end]).
        let uniform: f64 = rng.random();
        let mut cumulative = 0.0;
        let mut chosen = None;
        for start in graph.starts_ending_at(end) {
            let index = graph.starting_at(start).start + end - start - 1;
            let factor = log_factors[index];
            if !factor.is_finite() {
                return Err(non_finite(graph, log_factors, index));
            }
            let probability = (log_forward[start] + factor - log_forward[end]).exp();
            if probability > 0.0 {
                cumulative += probability;
                chosen = Some((start, factor));
                if cumulative > uniform {
                    break;
                }
            }
        }
        // Rounding may leave the total a hair below `uniform`: the last possible start wins.
        let (start, factor) =
            chosen.unwrap_or((end - 1, log_factors[graph.starting_at(end - 1).start]));
        segments.push(Segment::new(start, end));
        log_score += factor;
        end = start;
    }
    segments.reverse();
    Ok(Segmentation {
        segments,
        log_score,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_z_check_flags_disagreement() {
        assert_eq!(check_log_z(-10.0, -10.0 + 1e-10, 11.0), Ok(-10.0));
        assert!(matches!(
            check_log_z(-10.0, -10.0 + 1e-7, 11.0),
            Err(Error::InconsistentLogZ { .. })
        ));
        // The tolerance is relative to the magnitudes summed, not to log Z.
        assert!(check_log_z(1e-3, 1e-3 + 1e-4, 1e6).is_ok());
    }
}
