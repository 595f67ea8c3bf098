//! Brute-force reference: Eq. 11 evaluated by enumerating every segmentation.
//!
//! Exponential in `N` (`2^N` segmentations), so refused for more than [`MAX_CUTS`] candidate
//! cuts. It shares nothing with the message passing of [`crate::posterior`] but the graph's
//! segment order ([`SegmentGraph::index`]); tests of this crate and of the EM driver compare
//! against it. All sums are done in log space (shifted by the best score), so factors of any
//! finite magnitude are handled exactly.
//!
//! [`enumerate_labelled`] does the same for the semi-Markov model of [`crate::semi_markov`]:
//! every segmentation times every labelling of its segments.

use crate::error::{Error, Result};
use crate::graph::{Segment, SegmentGraph};
use crate::messages::{Segmentation, check_factors};
use crate::semi_markov::{LabelledSegment, LabelledSegmentation, Transitions};

/// Largest number of interior candidate cuts `N` the enumerator accepts (`2^20` ≈ 10⁶
/// segmentations).
pub const MAX_CUTS: usize = 20;

/// Largest bound `K (K+1)^N` on the number of labelled segmentations that
/// [`enumerate_labelled`] accepts (`2^23` ≈ 8.4 · 10⁶; `N = 10`, `K = 3` gives 3.1 · 10⁶).
pub const MAX_LABELLINGS: usize = 1 << 23;

/// The result of enumerating every segmentation.
#[derive(Clone, Debug, PartialEq)]
pub struct Enumeration {
    /// Eq. 11: `log Z = log Σ_S ∏_{s∈S} f(s)`.
    pub log_z: f64,
    /// Eq. 11: `α_s = Σ_{S ∋ s} ∏_{s'∈S} f(s') / Z`, in graph order.
    pub alpha: Vec<f64>,
    /// The segmentation with the highest `Σ log f(s)` (the first one found on ties, in
    /// the order of [`segmentations`]).
    pub most_probable: Segmentation,
    /// Number of segmentations the graph admits (`2^N` without a maximum span).
    pub count: usize,
}

/// Every segmentation the graph admits (each segment skipping at most the graph's maximum
/// span), in the order of the bit mask of active cuts (`bit k − 1` set = cut point `k`
/// active).
///
/// # Errors
/// [`Error::TooManyCuts`] when `N > MAX_CUTS`.
pub fn segmentations(graph: &SegmentGraph) -> Result<Vec<Vec<Segment>>> {
    let mut all = Vec::new();
    for_each_segmentation(graph, |segments| all.push(segments.to_vec()))?;
    Ok(all)
}

fn for_each_segmentation(graph: &SegmentGraph, mut visit: impl FnMut(&[Segment])) -> Result<()> {
    let n = graph.cuts().count();
    if n > MAX_CUTS {
        return Err(Error::TooManyCuts {
            count: n,
            max: MAX_CUTS,
        });
    }
    let mut segments = Vec::with_capacity(n + 1);
    'masks: for mask in 0u32..(1u32 << n) {
        segments.clear();
        let mut previous = 0;
        for point in 1..=n + 1 {
            if point == n + 1 || mask & (1 << (point - 1)) != 0 {
                let segment = Segment::new(previous, point);
                if graph
                    .max_span()
                    .is_some_and(|span| segment.skipped() > span)
                {
                    continue 'masks;
                }
                segments.push(segment);
                previous = point;
            }
        }
        visit(&segments);
    }
    Ok(())
}

/// Evaluates Eq. 11 by brute force: `log Z`, every `α_s` and the most probable segmentation.
///
/// # Errors
/// [`Error::TooManyCuts`] when `N > MAX_CUTS`; [`Error::FactorCount`] and
/// [`Error::NonFiniteFactor`] as for [`crate::posterior`].
pub fn enumerate(graph: &SegmentGraph, log_factors: &[f64]) -> Result<Enumeration> {
    check_factors(graph, log_factors)?;
    let score = |segments: &[Segment]| -> f64 {
        segments
            .iter()
            .map(|&segment| log_factors[graph.index(segment).expect("segment of the graph")])
            .sum()
    };
    let mut scores = Vec::new();
    let mut best: Option<Segmentation> = None;
    for_each_segmentation(graph, |segments| {
        let log_score = score(segments);
        scores.push(log_score);
        if best.as_ref().is_none_or(|b| log_score > b.log_score) {
            best = Some(Segmentation {
                segments: segments.to_vec(),
                log_score,
            });
        }
    })?;
    let max = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let log_z = max + scores.iter().map(|s| (s - max).exp()).sum::<f64>().ln();
    let mut alpha = vec![0.0; graph.len()];
    let mut next = 0;
    for_each_segmentation(graph, |segments| {
        let probability = (scores[next] - log_z).exp();
        next += 1;
        for &segment in segments {
            alpha[graph.index(segment).expect("segment of the graph")] += probability;
        }
    })?;
    Ok(Enumeration {
        log_z,
        alpha,
        most_probable: best.expect("at least one segmentation"),
        count: scores.len(),
    })
}

/// The result of enumerating every labelled segmentation (semi-Markov model).
#[derive(Clone, Debug, PartialEq)]
pub struct LabelledEnumeration {
    /// `log Z = log Σ_{(S, labels)} exp(log f)`.
    pub log_z: f64,
    /// `p(s, k)`: the total probability of the labelled segmentations holding `s` with label
    /// `k`, layout `[s · K + k]`.
    pub marginals: Vec<f64>,
    /// `α_s`: the total probability of the labelled segmentations holding `s`.
    pub alpha: Vec<f64>,
    /// Expected transition counts `(K+1) × (K+1)`, START row and END column at index `K`
    /// (layout of [`Transitions`]).
    pub expected_transitions: Vec<f64>,
    /// The labelled segmentation with the highest score (the first one found on ties:
    /// segmentations in the order of [`segmentations`], labellings in lexicographic order).
    pub most_probable: LabelledSegmentation,
    /// The second-highest score (`−∞` when there is a single labelled segmentation): the
    /// maximum is unique when it lies below [`LabelledSegmentation::log_score`].
    pub runner_up_log_score: f64,
    /// Number of labelled segmentations enumerated.
    pub count: usize,
}

/// `log f` of one labelled segmentation, straight from the definition:
/// `Σ_i score(s_i, k_i) + log A[START, k_1] + Σ_{i>1} log A[k_{i−1}, k_i] + log A[k_m, END]`.
///
/// # Panics
/// When a segment is not in `graph`, a label is `≥ K`, `segments` is empty or `log_scores`
/// is too short.
pub fn labelled_score(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
    segments: &[LabelledSegment],
) -> f64 {
    let labels = transitions.labels();
    let mut total = transitions.log_start(segments[0].label);
    for (position, labelled) in segments.iter().enumerate() {
        let index = graph.index(labelled.segment).expect("segment of the graph");
        total += log_scores[index * labels + labelled.label];
        if position > 0 {
            total += transitions.log_between(segments[position - 1].label, labelled.label);
        }
    }
    total + transitions.log_end(segments[segments.len() - 1].label)
}

/// Calls `visit` with every labelled segmentation: segmentations in the order of
/// [`segmentations`], for each every labelling in lexicographic order (first segment's
/// label most significant).
fn for_each_labelling(
    graph: &SegmentGraph,
    labels: usize,
    mut visit: impl FnMut(&[LabelledSegment]),
) -> Result<()> {
    let mut labelled = Vec::new();
    for_each_segmentation(graph, |segments| {
        labelled.clear();
        labelled.extend(
            segments
                .iter()
                .map(|&segment| LabelledSegment { segment, label: 0 }),
        );
        loop {
            visit(&labelled);
            // Odometer, last segment fastest.
            let mut position = labelled.len();
            loop {
                if position == 0 {
                    return;
                }
                position -= 1;
                labelled[position].label += 1;
                if labelled[position].label < labels {
                    break;
                }
                labelled[position].label = 0;
            }
        }
    })
}

/// Evaluates the semi-Markov model by brute force: `log Z`, every `p(s, k)` and `α_s`, the
/// expected transition counts and the most probable labelled segmentation.
///
/// # Errors
/// [`Error::TooManyCuts`] when `N > MAX_CUTS`; [`Error::TooManyLabellings`] when
/// `K (K+1)^N > MAX_LABELLINGS`; [`Error::ScoreShape`] and [`Error::InvalidScore`] as for
/// [`crate::semi_markov::posterior`]; [`Error::Infeasible`] when every labelled
/// segmentation scores `−∞`.
pub fn enumerate_labelled(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
) -> Result<LabelledEnumeration> {
    crate::semi_markov::check_scores(graph, log_scores, transitions)?;
    let labels = transitions.labels();
    let cuts = graph.cuts().count();
    let bound = u32::try_from(cuts)
        .ok()
        .and_then(|n| (labels as u128 + 1).checked_pow(n))
        .and_then(|power| power.checked_mul(labels as u128))
        .unwrap_or(u128::MAX);
    if cuts <= MAX_CUTS && bound > MAX_LABELLINGS as u128 {
        return Err(Error::TooManyLabellings {
            cuts,
            labels,
            count: usize::try_from(bound).unwrap_or(usize::MAX),
            max: MAX_LABELLINGS,
        });
    }
    let mut scores = Vec::new();
    let mut best: Option<LabelledSegmentation> = None;
    for_each_labelling(graph, labels, |segments| {
        let log_score = labelled_score(graph, log_scores, transitions, segments);
        scores.push(log_score);
        if best.as_ref().is_none_or(|b| log_score > b.log_score) {
            best = Some(LabelledSegmentation {
                segments: segments.to_vec(),
                log_score,
            });
        }
    })?;
    let max = scores.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return Err(Error::Infeasible {
            segments: graph.len(),
            labels,
        });
    }
    let log_z = max + scores.iter().map(|s| (s - max).exp()).sum::<f64>().ln();
    let best_position = scores.iter().position(|s| *s == max).expect("a maximum");
    let runner_up_log_score = scores
        .iter()
        .enumerate()
        .filter(|(position, _)| *position != best_position)
        .map(|(_, s)| *s)
        .fold(f64::NEG_INFINITY, f64::max);
    let width = labels + 1;
    let mut marginals = vec![0.0; graph.len() * labels];
    let mut alpha = vec![0.0; graph.len()];
    let mut expected_transitions = vec![0.0; width * width];
    let mut next = 0;
    for_each_labelling(graph, labels, |segments| {
        let probability = (scores[next] - log_z).exp();
        next += 1;
        let mut previous = labels; // START
        for labelled in segments {
            let index = graph.index(labelled.segment).expect("segment of the graph");
            marginals[index * labels + labelled.label] += probability;
            alpha[index] += probability;
            expected_transitions[previous * width + labelled.label] += probability;
            previous = labelled.label;
        }
        expected_transitions[previous * width + labels] += probability; // END
    })?;
    Ok(LabelledEnumeration {
        log_z,
        marginals,
        alpha,
        expected_transitions,
        most_probable: best.expect("at least one labelled segmentation"),
        runner_up_log_score,
        count: scores.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Cuts;

    #[test]
    fn counts_segmentations() {
        for n in 0..8 {
            let cuts = Cuts::new(n + 2, (1..=n).collect()).unwrap();
            let graph = SegmentGraph::new(cuts.clone(), None).unwrap();
            assert_eq!(segmentations(&graph).unwrap().len(), 1 << n);
            // With L = 0 only the all-cuts segmentation; with L = 1 no two consecutive
            // inactive cuts: Fibonacci numbers.
            let graph = SegmentGraph::new(cuts.clone(), Some(0)).unwrap();
            assert_eq!(segmentations(&graph).unwrap().len(), 1);
            let graph = SegmentGraph::new(cuts, Some(1)).unwrap();
            let fibonacci = [1, 2, 3, 5, 8, 13, 21, 34];
            assert_eq!(segmentations(&graph).unwrap().len(), fibonacci[n]);
        }
    }

    #[test]
    fn refuses_too_many_cuts() {
        let cuts = Cuts::new(30, (1..=21).collect()).unwrap();
        let graph = SegmentGraph::new(cuts, Some(2)).unwrap();
        let factors = vec![0.0; graph.len()];
        assert_eq!(
            enumerate(&graph, &factors),
            Err(Error::TooManyCuts { count: 21, max: 20 })
        );
    }

    #[test]
    fn one_cut_closed_form() {
        // N = 1: Z = f(s01) f(s12) + f(s02).
        let graph = SegmentGraph::new(Cuts::new(5, vec![2]).unwrap(), None).unwrap();
        let (a, b, c) = (0.3_f64, 1.2_f64, -0.4_f64); // s01, s02, s12 in graph order
        let result = enumerate(&graph, &[a, b, c]).unwrap();
        let z = (a + c).exp() + b.exp();
        assert!((result.log_z - z.ln()).abs() < 1e-14);
        assert!((result.alpha[1] - b.exp() / z).abs() < 1e-14);
        assert!((result.alpha[0] - (a + c).exp() / z).abs() < 1e-14);
        assert_eq!(result.most_probable.segments, vec![Segment::new(0, 2)]);
    }

    #[test]
    fn counts_labelled_segmentations() {
        // Σ over segmentations of K^m = K (K+1)^N without a maximum span.
        for n in 0..6 {
            let cuts = Cuts::new(n + 2, (1..=n).collect()).unwrap();
            let graph = SegmentGraph::new(cuts, None).unwrap();
            for labels in 1..4 {
                let transitions = Transitions::neutral(labels).unwrap();
                let scores = vec![0.0; graph.len() * labels];
                let result = enumerate_labelled(&graph, &scores, &transitions).unwrap();
                assert_eq!(result.count, labels * (labels + 1).pow(n as u32));
                // Uniform: Z = K (K+1)^N; the START row and END column sum to one.
                assert!((result.log_z - (result.count as f64).ln()).abs() < 1e-12);
                let start: f64 = result.expected_transitions[labels * (labels + 1)..]
                    .iter()
                    .sum();
                assert!((start - 1.0).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn labelled_closed_form_one_cut() {
        // N = 1, K = 2, segments s01, s02, s12. Only label 0 may start, only 1 may end, and
        // 0 → 1 is the only transition: the labelled segmentations are (s01,0)(s12,1) and
        // (s02, …) would need a label that both starts and ends: none.
        let graph = SegmentGraph::new(Cuts::new(5, vec![2]).unwrap(), None).unwrap();
        let never = f64::NEG_INFINITY;
        let transitions = Transitions::new(
            2,
            vec![never, -0.5, never, never, never, -0.25, 0.0, never, never],
        )
        .unwrap();
        let scores = [0.3, 0.1, 1.2, 1.5, -0.4, 0.7];
        let result = enumerate_labelled(&graph, &scores, &transitions).unwrap();
        assert!((result.log_z - (0.3 - 0.5 + 0.7 - 0.25)).abs() < 1e-14);
        assert_eq!(result.marginals, vec![1.0, 0.0, 0.0, 0.0, 0.0, 1.0]);
        assert_eq!(result.alpha, vec![1.0, 0.0, 1.0]);
        assert_eq!(result.most_probable.labels(), vec![0, 1]);
        assert_eq!(result.expected_transitions[1], 1.0);
        // With every start forbidden nothing is possible.
        let closed =
            Transitions::new(2, vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, never, never, 0.0]).unwrap();
        assert_eq!(
            enumerate_labelled(&graph, &scores, &closed),
            Err(Error::Infeasible {
                segments: 3,
                labels: 2
            })
        );
    }

    #[test]
    fn refuses_too_many_labellings() {
        let cuts = Cuts::new(30, (1..=12).collect()).unwrap();
        let graph = SegmentGraph::new(cuts, None).unwrap();
        let transitions = Transitions::neutral(3).unwrap();
        let scores = vec![0.0; graph.len() * 3];
        assert!(matches!(
            enumerate_labelled(&graph, &scores, &transitions),
            Err(Error::TooManyLabellings {
                cuts: 12,
                labels: 3,
                count: 50_331_648,
                ..
            })
        ));
    }
}
