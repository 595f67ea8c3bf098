//! The semi-Markov E-step (forward–backward over (cut point, label)), its Viterbi and its
//! filter against brute-force enumeration of every segmentation and labelling, the paper's
//! model as its special case `K = 1`, `log A ≡ 0`, invariants as properties, and typed
//! errors.
//!
//! Tolerances: `log Z` and MAP scores to `1e-9 · max(1, |value|)`; probabilities and
//! expected counts to `1e-9` relative (`|a − b| ≤ 1e-9 · max(|a|, |b|)`), with an absolute
//! floor of `1e-290`, near the subnormals, where `exp` loses relative precision (with scores
//! of a thousand nats most labelled segmentations have probabilities far below it, and both
//! sides round them to zero).

mod common;

use common::{graph_from_gaps, pseudo_random, row_scores};
use probseg_segment_graph::reference::{self, LabelledEnumeration};
use probseg_segment_graph::semi_markov::{self, filter, most_probable};
use probseg_segment_graph::{
    Cuts, Error, LabelledPosterior, LabelledSegment, Segment, SegmentGraph, Transitions,
};
use proptest::prelude::*;

const NEVER: f64 = f64::NEG_INFINITY;

/// `a` and `b` agree to `1e-9` relative (both may be `±∞` or zero).
fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs()) + 1e-290
}

/// Log-scores agree to `1e-9 · max(1, |b|)`.
fn close_log(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// A log-factor that is `−∞` with probability about `forbidden`, else uniform in `range`.
fn log_factor(forbidden: f64, low: f64, high: f64) -> impl Strategy<Value = f64> {
    (0.0..1.0_f64, low..=high).prop_map(move |(u, v)| if u < forbidden { NEVER } else { v })
}

/// A random model: `N ≤ max_cuts` candidate cuts with random spacing, an optional maximum
/// span, `1 ≤ K ≤ max_labels`, scores in `[−scale, scale/2]` (10 % of them `−∞`) and
/// log-transitions in `[−spread, 0]` (25 % of them `−∞`). The large scales and spreads
/// (1000 nats) reach the log-space fallbacks of the transition sums.
fn model(
    max_cuts: usize,
    max_labels: usize,
) -> impl Strategy<Value = (SegmentGraph, Vec<f64>, Transitions)> {
    (
        prop::collection::vec(1usize..4, 0..=max_cuts),
        1usize..4,
        prop::option::of(0usize..=max_cuts),
        1usize..=max_labels,
        prop::sample::select(vec![1.0, 10.0, 30.0, 1000.0]),
        prop::sample::select(vec![3.0, 3.0, 1000.0]),
    )
        .prop_flat_map(|(gaps, last_gap, max_span, labels, scale, spread)| {
            let graph = graph_from_gaps(&gaps, last_gap, max_span);
            let count = graph.len() * labels;
            let width = labels + 1;
            (
                Just(graph),
                prop::collection::vec(log_factor(0.1, -scale, scale / 2.0), count..=count),
                prop::collection::vec(
                    log_factor(0.25, -spread, 0.0),
                    width * width..=width * width,
                )
                .prop_map(move |table| Transitions::new(labels, table).unwrap()),
            )
        })
}

/// Indices (graph order) of the segments ending at cut point `end`.
fn ending_at(graph: &SegmentGraph, end: usize) -> Vec<usize> {
    graph
        .starts_ending_at(end)
        .map(|start| graph.index(Segment::new(start, end)).unwrap())
        .collect()
}

fn assert_posterior_matches(
    graph: &SegmentGraph,
    result: &LabelledPosterior,
    exact: &LabelledEnumeration,
) {
    let labels = result.labels;
    assert!(
        close_log(result.log_z, exact.log_z),
        "log Z {} vs enumeration {}",
        result.log_z,
        exact.log_z
    );
    assert_eq!(result.marginals.len(), graph.len() * labels);
    for (index, (p, expected)) in result.marginals.iter().zip(&exact.marginals).enumerate() {
        assert!(
            close(*p, *expected),
            "p({:?}, {}) = {p} vs enumeration {expected}",
            graph.segments()[index / labels],
            index % labels
        );
    }
    for (index, (alpha, expected)) in result.alpha.iter().zip(&exact.alpha).enumerate() {
        assert!(
            close(*alpha, *expected),
            "α of {:?}: {alpha} vs {expected}",
            graph.segments()[index]
        );
    }
    for (index, (xi, expected)) in result
        .expected_transitions
        .iter()
        .zip(&exact.expected_transitions)
        .enumerate()
    {
        assert!(
            close(*xi, *expected),
            "ξ[{}, {}] = {xi} vs enumeration {expected}",
            index / (labels + 1),
            index % (labels + 1)
        );
    }
    // The end marginals of every cut point: the (segment, label) marginals of the segments
    // ending there, summed.
    for end in 0..graph.point_count() {
        for k in 0..labels {
            let expected: f64 = ending_at(graph, end)
                .iter()
                .map(|s| exact.marginals[s * labels + k])
                .sum();
            let p = result.end_marginals[end * labels + k];
            assert!(close(p, expected), "p(end {end}, {k}) = {p} vs {expected}");
        }
    }
}

fn assert_viterbi_matches(
    graph: &SegmentGraph,
    log_scores: &[f64],
    transitions: &Transitions,
    exact: &LabelledEnumeration,
) {
    let best = most_probable(graph, log_scores, transitions).unwrap();
    let expected = &exact.most_probable;
    assert!(
        close_log(best.log_score, expected.log_score),
        "MAP {} vs enumeration {}",
        best.log_score,
        expected.log_score
    );
    // A chain from cut point 0 to N + 1 whose rescored value is the score it claims.
    let segments = best.segments();
    assert_eq!(segments.first().unwrap().start, 0);
    assert_eq!(segments.last().unwrap().end, graph.point_count() - 1);
    for pair in segments.windows(2) {
        assert_eq!(pair[0].end, pair[1].start);
    }
    let rescored = reference::labelled_score(graph, log_scores, transitions, &best.segments);
    assert!(close_log(rescored, best.log_score));
    let gap = expected.log_score - exact.runner_up_log_score;
    if gap > 1e-9 * expected.log_score.abs().max(1.0) {
        assert_eq!(&best.segments, &expected.segments);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]

    /// `log Z`, every (segment, label) and segment marginal, every expected transition count
    /// and the MAP labelled segmentation equal brute-force enumeration over all
    /// segmentations and labellings (N ≤ 10, K ≤ 3, −∞ scores and forbidden transitions,
    /// optional maximum span); the filter's last row equals the offline posterior of the last
    /// segment's label. An infeasible model is an error everywhere.
    #[test]
    fn matches_brute_force_enumeration((graph, log_scores, transitions) in model(10, 3)) {
        let exact = reference::enumerate_labelled(&graph, &log_scores, &transitions);
        let result = semi_markov::posterior(&graph, &log_scores, &transitions);
        let best = most_probable(&graph, &log_scores, &transitions);
        let filtered = filter(&graph, &log_scores, &transitions).unwrap();
        let labels = transitions.labels();
        let last = graph.point_count() - 1;
        let exact = match exact {
            Err(Error::Infeasible { .. }) => {
                prop_assert!(matches!(result, Err(Error::Infeasible { .. })), "{:?}", result);
                prop_assert!(matches!(best, Err(Error::Infeasible { .. })), "{:?}", best);
                prop_assert_eq!(filtered.final_label_at(last), &vec![0.0; labels][..]);
                return Ok(());
            }
            other => other.unwrap(),
        };
        let result = result.unwrap();
        assert_posterior_matches(&graph, &result, &exact);
        assert_viterbi_matches(&graph, &log_scores, &transitions, &exact);
        for k in 0..labels {
            let offline: f64 = ending_at(&graph, last)
                .iter()
                .map(|s| exact.marginals[s * labels + k])
                .sum();
            let online = filtered.final_label_at(last)[k];
            prop_assert!(close(online, offline), "label {}: filter {} vs offline {}", k, online, offline);
        }
        prop_assert_eq!(&filtered.log_forward, &result.log_forward);
    }

    /// Invariants on larger graphs (N ≤ 40, K ≤ 6): each sample is covered by one segment
    /// (`Σ α` over the segments scoring it is one); the START row and END column of `ξ` sum
    /// to one; the row and column sums of `ξ` are the expected number of segments of each
    /// label; the interior transitions number `E[#segments] − 1`; the MAP score is at most
    /// `log Z` and rescores to itself; every call is deterministic.
    #[test]
    fn invariants((graph, log_scores, transitions) in model(40, 6)) {
        let result = match semi_markov::posterior(&graph, &log_scores, &transitions) {
            Err(Error::Infeasible { .. }) => return Ok(()),
            other => other.unwrap(),
        };
        let labels = transitions.labels();
        let width = labels + 1;
        let tolerance = 1e-10 * graph.point_count() as f64;
        let mut covering = vec![0.0; graph.cuts().len()];
        for (segment, alpha) in graph.segments().iter().zip(&result.alpha) {
            prop_assert!((0.0..=1.0).contains(alpha));
            for sample in graph.scored_rows(*segment) {
                covering[sample] += alpha;
            }
        }
        for (sample, total) in covering.iter().enumerate() {
            prop_assert!((total - 1.0).abs() <= tolerance, "sample {}: Σα = {}", sample, total);
        }
        let xi = |from: usize, to: usize| result.expected_transition(from, to);
        let starts: f64 = (0..labels).map(|k| xi(labels, k)).sum();
        let ends: f64 = (0..labels).map(|k| xi(k, labels)).sum();
        prop_assert!((starts - 1.0).abs() <= tolerance && (ends - 1.0).abs() <= tolerance);
        prop_assert_eq!(xi(labels, labels), 0.0);
        for k in 0..labels {
            let count: f64 = (0..graph.len()).map(|s| result.marginal(s, k)).sum();
            let out: f64 = (0..width).map(|to| xi(k, to)).sum();
            let into: f64 = (0..width).map(|from| xi(from, k)).sum();
            prop_assert!((out - count).abs() <= tolerance * count.max(1.0), "{} vs {}", out, count);
            prop_assert!((into - count).abs() <= tolerance * count.max(1.0), "{} vs {}", into, count);
        }
        let segments: f64 = result.alpha.iter().sum();
        let interior: f64 = (0..labels).flat_map(|k| (0..labels).map(move |j| (k, j))).map(|(k, j)| xi(k, j)).sum();
        prop_assert!((interior - (segments - 1.0)).abs() <= tolerance * segments);
        let best = most_probable(&graph, &log_scores, &transitions).unwrap();
        prop_assert!(best.log_score <= result.log_z + 1e-12 * result.log_z.abs().max(1.0));
        let rescored = reference::labelled_score(&graph, &log_scores, &transitions, &best.segments);
        prop_assert!(close_log(rescored, best.log_score));
        prop_assert_eq!(&semi_markov::posterior(&graph, &log_scores, &transitions).unwrap(), &result);
        prop_assert_eq!(&most_probable(&graph, &log_scores, &transitions).unwrap(), &best);
        let filtered = filter(&graph, &log_scores, &transitions).unwrap();
        prop_assert_eq!(&filter(&graph, &log_scores, &transitions).unwrap(), &filtered);
        let last = graph.point_count() - 1;
        for k in 0..labels {
            let offline = result.end_marginals[last * labels + k];
            prop_assert!((filtered.final_label_at(last)[k] - offline).abs() <= tolerance);
        }
    }

    /// `K = 1`, `log A ≡ 0` is the paper's model: `log Z`, `α`, the forward messages and the
    /// MAP segmentation (ties included) are those of `posterior` / `most_probable`.
    #[test]
    fn one_label_is_the_papers_model(
        gaps in prop::collection::vec(1usize..4, 0..=30),
        max_span in prop::option::of(0usize..12),
        raw in prop::collection::vec(-50.0..10.0_f64, 600),
        ties in any::<bool>(),
    ) {
        let graph = graph_from_gaps(&gaps, 2, max_span);
        // Integer scores make exact ties common.
        let log_factors: Vec<f64> = raw[..graph.len()]
            .iter()
            .map(|v| if ties { v.round() / 8.0 } else { *v })
            .collect();
        let transitions = Transitions::neutral(1).unwrap();
        let paper = probseg_segment_graph::posterior(&graph, &log_factors).unwrap();
        let result = semi_markov::posterior(&graph, &log_factors, &transitions).unwrap();
        prop_assert!(close_log(result.log_z, paper.log_z));
        for (a, b) in result.alpha.iter().zip(&paper.alpha) {
            prop_assert!((a - b).abs() <= 1e-12, "{} vs {}", a, b);
        }
        prop_assert_eq!(&result.marginals, &result.alpha);
        for j in 1..graph.point_count() {
            prop_assert!(close_log(result.log_forward[j], paper.log_forward[j]));
            prop_assert!(close_log(result.log_backward[j], paper.log_backward[j]));
        }
        let best = most_probable(&graph, &log_factors, &transitions).unwrap();
        let paper_best = probseg_segment_graph::most_probable(&graph, &log_factors).unwrap();
        prop_assert_eq!(&best.segments(), &paper_best.segments);
        prop_assert_eq!(best.log_score, paper_best.log_score);
        prop_assert!(best.labels().iter().all(|&k| k == 0));
        prop_assert_eq!(best.cuts(&graph), paper_best.cuts(&graph));
        // One label: the expected number of cuts is ξ[0, 0].
        let cuts: f64 = result.alpha.iter().sum::<f64>() - 1.0;
        prop_assert!((result.expected_transition(0, 0) - cuts).abs() <= 1e-9 * cuts.max(1.0));
    }

    /// The filter is online: its rows `0..=j` computed on the prefix of the trajectory that
    /// ends at cut point `j` (same scores for the same segments) equal those of the whole
    /// trajectory, and the prefix's last `final_label` row is the prefix's offline posterior
    /// of its last label.
    #[test]
    fn filter_uses_only_the_past((graph, log_scores, transitions) in model(20, 4), at in 0.0..1.0_f64) {
        let labels = transitions.labels();
        let full = filter(&graph, &log_scores, &transitions).unwrap();
        let end = 1 + ((graph.point_count() - 1) as f64 * at) as usize % (graph.point_count() - 1);
        let cuts = graph.cuts();
        let prefix_cuts = Cuts::new(cuts.point(end) + 1, (1..end).map(|k| cuts.point(k)).collect()).unwrap();
        let prefix = SegmentGraph::new(prefix_cuts, graph.max_span()).unwrap();
        let prefix_scores: Vec<f64> = prefix
            .segments()
            .iter()
            .flat_map(|&s| {
                let index = graph.index(s).unwrap();
                log_scores[index * labels..(index + 1) * labels].to_vec()
            })
            .collect();
        let online = filter(&prefix, &prefix_scores, &transitions).unwrap();
        let rows = (end + 1) * labels;
        prop_assert_eq!(&online.log_forward[..], &full.log_forward[..rows]);
        prop_assert_eq!(&online.boundary_label[..], &full.boundary_label[..rows]);
        prop_assert_eq!(&online.final_label[..], &full.final_label[..rows]);
        prop_assert_eq!(&online.log_evidence[..], &full.log_evidence[..=end]);
        if let Ok(offline) = semi_markov::posterior(&prefix, &prefix_scores, &transitions) {
            for k in 0..labels {
                let p = offline.end_marginals[end * labels + k];
                prop_assert!((online.final_label_at(end)[k] - p).abs() <= 1e-12, "{} vs {}", online.final_label_at(end)[k], p);
            }
        }
    }
}

/// A left-to-right model of `labels` phases: START → 0 → 1 → … → K−1 → END, each phase one
/// segment (no self-transitions), every other transition forbidden.
fn left_to_right(labels: usize) -> Transitions {
    let width = labels + 1;
    let mut table = vec![NEVER; width * width];
    table[labels * width] = 0.0;
    for k in 0..labels {
        table[k * width + k + 1] = 0.0; // k → k+1, and K−1 → END
    }
    Transitions::new(labels, table).unwrap()
}

#[test]
fn left_to_right_phases_are_found_in_order() {
    // Eight candidate cuts, three phases whose scores favour the true segments
    // s_{0,3} (label 0), s_{3,6} (label 1), s_{6,9} (label 2).
    let graph = graph_from_gaps(&[4; 8], 4, None);
    let labels = 3;
    let truth = [(0, 3, 0), (3, 6, 1), (6, 9, 2)];
    let noise = pseudo_random(5, graph.len() * labels);
    let log_scores: Vec<f64> = graph
        .segments()
        .iter()
        .enumerate()
        .flat_map(|(s, segment)| {
            let noise = &noise;
            (0..labels).map(move |k| {
                let fits = truth.contains(&(segment.start, segment.end, k));
                (if fits { 4.0 } else { -1.0 }) - noise[s * labels + k]
            })
        })
        .collect();
    let transitions = left_to_right(labels);
    let best = most_probable(&graph, &log_scores, &transitions).unwrap();
    let expected: Vec<LabelledSegment> = truth
        .iter()
        .map(|&(start, end, label)| LabelledSegment {
            segment: Segment::new(start, end),
            label,
        })
        .collect();
    assert_eq!(best.segments, expected);
    assert_eq!(best.cuts(&graph), vec![12, 24]);
    let result = semi_markov::posterior(&graph, &log_scores, &transitions).unwrap();
    // Exactly one 0 → 1 and one 1 → 2 transition in every allowed labelled segmentation;
    // exactly three segments.
    assert!((result.expected_transition(0, 1) - 1.0).abs() < 1e-12);
    assert!((result.expected_transition(1, 2) - 1.0).abs() < 1e-12);
    assert!((result.alpha.iter().sum::<f64>() - 3.0).abs() < 1e-12);
    assert_eq!(result.expected_transition(1, 0), 0.0);
    assert_eq!(result.expected_transition(0, 0), 0.0);
    let exact = reference::enumerate_labelled(&graph, &log_scores, &transitions).unwrap();
    assert_posterior_matches(&graph, &result, &exact);
    // Online, at cut point 3 the segment just ended is the first phase (label 0): labels 1
    // and 2 would need two or three poorly scoring segments within its 12 samples.
    let filtered = filter(&graph, &log_scores, &transitions).unwrap();
    assert!(filtered.boundary_label_at(3)[0] > 0.9);
    assert_eq!(
        filtered.boundary_label_at(1)[1],
        0.0,
        "label 1 cannot end at cut 1"
    );
}

#[test]
fn scores_of_minus_a_million_match_log_space_enumeration() {
    // About −1e6 per scored sample plus a few nats of noise: every probability of the
    // model is far below 1e-300, yet the marginals are far from 0 and 1.
    let graph = graph_from_gaps(&[1; 8], 1, Some(4));
    let labels = 2;
    let log_scores = row_scores(&graph, labels, -1e6, 3.0, 9);
    let transitions =
        Transitions::new(2, vec![-0.5, -1.0, -2.0, -1.5, -0.2, -0.7, -0.1, -2.5, 0.0]).unwrap();
    let result = semi_markov::posterior(&graph, &log_scores, &transitions).unwrap();
    let exact = reference::enumerate_labelled(&graph, &log_scores, &transitions).unwrap();
    assert!((result.log_z - exact.log_z).abs() <= 1e-14 * exact.log_z.abs());
    // Relative to magnitudes of 1e7, absolute 1e-8 on probabilities is the precision
    // available (the enumeration's own rounding is of that order).
    for (a, b) in result.marginals.iter().zip(&exact.marginals) {
        assert!((a - b).abs() < 1e-8, "{a} vs {b}");
    }
    for (a, b) in result
        .expected_transitions
        .iter()
        .zip(&exact.expected_transitions)
    {
        assert!((a - b).abs() < 1e-8, "{a} vs {b}");
    }
    let non_trivial = exact
        .marginals
        .iter()
        .filter(|p| **p > 0.01 && **p < 0.99)
        .count();
    assert!(non_trivial >= 10);
    let best = most_probable(&graph, &log_scores, &transitions).unwrap();
    assert_eq!(best.segments, exact.most_probable.segments);
}

#[test]
fn ties_are_broken_deterministically() {
    // Every score and transition zero: every labelled segmentation ties. The smallest last
    // label, then the earliest start: the single segment s_{0,N+1} with label 0.
    let graph = graph_from_gaps(&[1, 1, 1], 1, None);
    let transitions = Transitions::neutral(3).unwrap();
    let scores = vec![0.0; graph.len() * 3];
    let best = most_probable(&graph, &scores, &transitions).unwrap();
    assert_eq!(
        best.segments,
        vec![LabelledSegment {
            segment: Segment::new(0, 4),
            label: 0
        }]
    );
    assert_eq!(
        reference::enumerate_labelled(&graph, &scores, &transitions)
            .unwrap()
            .most_probable,
        best
    );
    // With a maximum span of 1: the chain that starts each last segment earliest, labels 0.
    let graph = graph_from_gaps(&[1, 1, 1], 1, Some(1));
    let scores = vec![0.0; graph.len() * 3];
    let best = most_probable(&graph, &scores, &transitions).unwrap();
    assert_eq!(
        best.segments(),
        vec![Segment::new(0, 2), Segment::new(2, 4)]
    );
    assert_eq!(best.labels(), vec![0, 0]);
    for _ in 0..3 {
        assert_eq!(most_probable(&graph, &scores, &transitions).unwrap(), best);
    }
}

#[test]
fn infeasible_models_are_a_typed_error() {
    let graph = graph_from_gaps(&[2, 2, 2], 2, None);
    let labels = 2;
    let infeasible = Error::Infeasible {
        segments: graph.len(),
        labels,
    };
    // All scores −∞.
    let transitions = Transitions::neutral(labels).unwrap();
    let scores = vec![NEVER; graph.len() * labels];
    assert_eq!(
        semi_markov::posterior(&graph, &scores, &transitions).err(),
        Some(infeasible.clone())
    );
    assert_eq!(
        most_probable(&graph, &scores, &transitions).err(),
        Some(infeasible.clone())
    );
    let filtered = filter(&graph, &scores, &transitions).unwrap();
    assert!(filtered.boundary_label.iter().all(|p| *p == 0.0));
    assert!(filtered.log_evidence.iter().all(|e| *e == NEVER));
    // Finite scores, but no label may end.
    let scores = vec![-1.0; graph.len() * labels];
    let mut table = vec![0.0; 9];
    table[2] = NEVER;
    table[5] = NEVER;
    let no_end = Transitions::new(labels, table).unwrap();
    assert_eq!(
        semi_markov::posterior(&graph, &scores, &no_end).err(),
        Some(infeasible.clone())
    );
    assert_eq!(
        most_probable(&graph, &scores, &no_end).err(),
        Some(infeasible.clone())
    );
    // Only label 0 may start and only label 1 may end, but 0 → 1 is forbidden.
    let stuck = Transitions::new(
        labels,
        vec![0.0, NEVER, NEVER, 0.0, 0.0, 0.0, 0.0, NEVER, NEVER],
    )
    .unwrap();
    assert_eq!(
        semi_markov::posterior(&graph, &scores, &stuck).err(),
        Some(infeasible.clone())
    );
    assert_eq!(
        reference::enumerate_labelled(&graph, &scores, &stuck).err(),
        Some(infeasible)
    );
    // No NaN anywhere in a feasible model full of −∞.
    let mut scores = vec![NEVER; graph.len() * labels];
    scores[graph.index(Segment::new(0, 4)).unwrap() * labels] = -3.0;
    let result = semi_markov::posterior(&graph, &scores, &stuck).unwrap_err();
    assert_eq!(
        result,
        Error::Infeasible {
            segments: 10,
            labels
        }
    );
    let open = Transitions::new(
        labels,
        vec![0.0, NEVER, 0.0, NEVER, NEVER, NEVER, 0.0, NEVER, NEVER],
    )
    .unwrap();
    let result = semi_markov::posterior(&graph, &scores, &open).unwrap();
    assert_eq!(result.log_z, -3.0);
    assert!(result.marginals.iter().all(|p| !p.is_nan()));
    assert_eq!(
        result.marginal(graph.index(Segment::new(0, 4)).unwrap(), 0),
        1.0
    );
    assert!(result.expected_transitions.iter().all(|x| !x.is_nan()));
}

#[test]
fn overflowing_scores_are_a_typed_error() {
    let graph = graph_from_gaps(&[4], 4, None);
    let transitions = Transitions::neutral(2).unwrap();
    let scores = vec![1e308; graph.len() * 2];
    assert!(matches!(
        semi_markov::posterior(&graph, &scores, &transitions),
        Err(Error::NonFiniteLogZ { .. })
    ));
    assert!(matches!(
        most_probable(&graph, &scores, &transitions),
        Err(Error::NonFiniteScore { .. })
    ));
    assert!(matches!(
        filter(&graph, &scores, &transitions),
        Err(Error::NonFiniteLogZ { .. })
    ));
}

#[test]
fn bad_shapes_and_values_are_typed_errors() {
    let graph = graph_from_gaps(&[2, 2, 2], 2, None);
    let transitions = Transitions::neutral(3).unwrap();
    for wrong in [0, graph.len(), 3 * graph.len() - 1, 3 * graph.len() + 3] {
        let scores = vec![-1.0; wrong];
        let expected = Some(Error::ScoreShape {
            segments: graph.len(),
            labels: 3,
            expected: 3 * graph.len(),
            found: wrong,
        });
        assert_eq!(
            semi_markov::posterior(&graph, &scores, &transitions).err(),
            expected
        );
        assert_eq!(most_probable(&graph, &scores, &transitions).err(), expected);
        assert_eq!(filter(&graph, &scores, &transitions).err(), expected);
        assert_eq!(
            reference::enumerate_labelled(&graph, &scores, &transitions).err(),
            expected
        );
    }
    for value in [f64::NAN, f64::INFINITY] {
        let mut scores = vec![-1.0; 3 * graph.len()];
        scores[3 * 4 + 2] = value;
        let check = |outcome: Result<(), Error>| match outcome {
            Err(Error::InvalidScore {
                index,
                segment,
                label,
                ..
            }) => {
                assert_eq!((index, label), (14, 2));
                assert_eq!(segment, graph.segments()[4]);
            }
            other => panic!("expected InvalidScore, got {other:?}"),
        };
        check(semi_markov::posterior(&graph, &scores, &transitions).map(|_| ()));
        check(most_probable(&graph, &scores, &transitions).map(|_| ()));
        check(filter(&graph, &scores, &transitions).map(|_| ()));
        check(reference::enumerate_labelled(&graph, &scores, &transitions).map(|_| ()));
    }
    assert_eq!(Transitions::neutral(0), Err(Error::NoLabels));
    assert_eq!(
        Transitions::new(3, vec![0.0; 9]),
        Err(Error::TransitionShape {
            labels: 3,
            expected: 16,
            found: 9
        })
    );
    assert!(matches!(
        Transitions::new(1, vec![0.0, f64::NAN, 0.0, 0.0]),
        Err(Error::InvalidTransition { from: 0, to: 1, .. })
    ));
}

#[test]
fn long_banded_graph_is_consistent() {
    // N = 2000, L = 20, K = 4: forward and backward log Z agree (the built-in check
    // passes), α per sample sums to one, Viterbi stays within the span.
    let gaps: Vec<usize> = pseudo_random(11, 2000)
        .iter()
        .map(|u| 1 + (u * 5.0) as usize)
        .collect();
    let graph = graph_from_gaps(&gaps, 3, Some(20));
    let labels = 4;
    let log_scores = row_scores(&graph, labels, -10.0, 20.0, 12);
    let table: Vec<f64> = pseudo_random(13, 25).iter().map(|u| -3.0 * u).collect();
    let transitions = Transitions::new(labels, table).unwrap();
    let result = semi_markov::posterior(&graph, &log_scores, &transitions).unwrap();
    let mut covering = vec![0.0; graph.cuts().len()];
    for (segment, alpha) in graph.segments().iter().zip(&result.alpha) {
        for sample in graph.scored_rows(*segment) {
            covering[sample] += alpha;
        }
    }
    assert!(covering.iter().all(|t| (t - 1.0).abs() < 1e-8));
    let best = most_probable(&graph, &log_scores, &transitions).unwrap();
    assert!(best.log_score <= result.log_z);
    assert!(best.segments().iter().all(|s| s.skipped() <= 20));
}
