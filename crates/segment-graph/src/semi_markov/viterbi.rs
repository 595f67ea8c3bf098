//! Viterbi over (cut point, label): the most probable labelled segmentation.

use super::{LabelledSegment, LabelledSegmentation, Transitions, check_scores};
use crate::error::{Error, Result};
use crate::graph::{Segment, SegmentGraph};

/// The most probable labelled segmentation `argmax log f` (max-product over the same
/// messages as [`super::posterior`]):
///
/// * `V_in[0, k] = log A[START, k]`, `V_in[i, k] = max_{k'} (V[i, k'] + log A[k', k])`;
/// * `V[j, k] = max_{i : s_{i,j} ∈ graph} (V_in[i, k] + score(s_{i,j}, k))`;
/// * `log f* = max_k (V[N+1, k] + log A[k, END])`, then back-pointers.
///
/// `O(|A| · K + (N + 2) · K²)`. Ties (exactly equal sums) are broken deterministically:
/// the smallest last label, then the earliest start of the last segment, then the smallest
/// label before it, and so on backwards — so with `K = 1` and `log A ≡ 0` the answer is
/// [`crate::most_probable`]'s, ties included.
///
/// # Errors
/// [`Error::ScoreShape`], [`Error::InvalidScore`] as for [`super::posterior`];
/// [`Error::Infeasible`] when every labelled segmentation scores `−∞`;
/// [`Error::NonFiniteScore`] when the best score overflows.
pub fn most_probable(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
) -> Result<LabelledSegmentation> {
    check_scores(graph, log_scores, transitions)?;
    let labels = transitions.labels();
    let points = graph.point_count();
    let table = transitions.log_table();
    let mut best = vec![f64::NEG_INFINITY; points * labels];
    let mut best_entering = vec![f64::NEG_INFINITY; points * labels];
    // Back-pointers: the start of the best k-segment ending at j, and the best label before a
    // k-segment starting at i.
    let mut from_start = vec![0usize; points * labels];
    let mut from_label = vec![0usize; points * labels];
    for k in 0..labels {
        best_entering[k] = transitions.log_start(k);
    }
    for end in 1..points {
        for start in graph.starts_ending_at(end) {
            let segment = graph.starting_at(start).start + end - start - 1;
            for k in 0..labels {
                let score = best_entering[start * labels + k] + log_scores[segment * labels + k];
                if score > best[end * labels + k] {
                    best[end * labels + k] = score;
                    from_start[end * labels + k] = start;
                }
            }
        }
        if end + 1 < points {
            for previous in 0..labels {
                let value = best[end * labels + previous];
                for k in 0..labels {
                    let score = value + table[previous * (labels + 1) + k];
                    if score > best_entering[end * labels + k] {
                        best_entering[end * labels + k] = score;
                        from_label[end * labels + k] = previous;
                    }
                }
            }
        }
    }
    let mut log_score = f64::NEG_INFINITY;
    let mut label = 0;
    for k in 0..labels {
        let score = best[(points - 1) * labels + k] + transitions.log_end(k);
        if score > log_score {
            log_score = score;
            label = k;
        }
    }
    if log_score == f64::NEG_INFINITY {
        return Err(Error::Infeasible {
            segments: graph.len(),
            labels,
        });
    }
    if !log_score.is_finite() {
        return Err(Error::NonFiniteScore { log_score });
    }
    let mut segments = Vec::new();
    let mut end = points - 1;
    while end > 0 {
        let start = from_start[end * labels + label];
        segments.push(LabelledSegment {
            segment: Segment::new(start, end),
            label,
        });
        label = from_label[start * labels + label];
        end = start;
    }
    segments.reverse();
    Ok(LabelledSegmentation {
        segments,
        log_score,
    })
}
