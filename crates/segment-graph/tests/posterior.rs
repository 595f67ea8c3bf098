//! The E-step against brute-force enumeration of every segmentation (Eq. 11), its
//! invariants as properties, sampling, extreme scores and typed errors.
//!
//! Tolerances. Double precision represents a log-score of magnitude `M` only to about
//! `2.2e-16 · M` absolute, so every tolerance below is relative to
//! `S = 1 + (N + 1) · max_s |log f(s)|`, a bound on the magnitude of any segmentation's
//! score: `log Z`, the MAP score and each `α_s` (a probability, `exp` of a difference of such
//! numbers; absolute error) agree to `1e-14 · S` (measured worst over 2000 random cases:
//! `4.4e-16 · S` for `log Z`, `3.0e-16 · S` for `α`).

mod common;

use common::{graph_from_gaps, pseudo_random};
use probseg_segment_graph::reference::{self, Enumeration};
use probseg_segment_graph::{
    CutPrior, Cuts, Error, Segment, SegmentGraph, most_probable, posterior, sample,
};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;

/// Bound `S` on the magnitude of any segmentation's score (see the module doc).
fn score_scale(graph: &SegmentGraph, log_factors: &[f64]) -> f64 {
    let max = log_factors.iter().fold(0.0_f64, |m, f| m.max(f.abs()));
    1.0 + (graph.cuts().count() + 1) as f64 * max
}

/// A random graph (`N ≤ 12`, random spacing, optional maximum span) with random
/// log-factors uniform in `[−scale, 0]`, the scale drawn from 1 to 1e5.
fn graph_and_factors() -> impl Strategy<Value = (SegmentGraph, Vec<f64>)> {
    (
        prop::collection::vec(1usize..4, 0..=12),
        1usize..4,
        prop::option::of(0usize..13),
        prop::sample::select(vec![1.0, 10.0, 1e3, 1e5]),
    )
        .prop_flat_map(|(gaps, last_gap, max_span, scale)| {
            let graph = graph_from_gaps(&gaps, last_gap, max_span);
            let count = graph.len();
            (
                Just(graph),
                prop::collection::vec(-scale..=0.0_f64, count..=count),
            )
        })
}

fn assert_matches_enumeration(graph: &SegmentGraph, log_factors: &[f64]) -> Enumeration {
    let scale = score_scale(graph, log_factors);
    let exact = reference::enumerate(graph, log_factors).unwrap();
    let result = posterior(graph, log_factors).unwrap();
    assert!(
        (result.log_z - exact.log_z).abs() <= 1e-14 * scale,
        "log Z {} vs enumeration {}",
        result.log_z,
        exact.log_z
    );
    assert_eq!(result.alpha.len(), graph.len());
    for (k, (alpha, expected)) in result.alpha.iter().zip(&exact.alpha).enumerate() {
        assert!(
            (alpha - expected).abs() <= 1e-14 * scale,
            "α of {:?}: {alpha} vs enumeration {expected}",
            graph.segments()[k]
        );
    }
    exact
}

fn assert_map_matches(graph: &SegmentGraph, log_factors: &[f64], exact: &Enumeration) {
    let tolerance = 1e-14 * score_scale(graph, log_factors);
    let best = most_probable(graph, log_factors).unwrap();
    assert!((best.log_score - exact.most_probable.log_score).abs() <= tolerance);
    // A chain from cut point 0 to N + 1 of the graph's segments, with the score it claims.
    assert_eq!(best.segments.first().unwrap().start, 0);
    assert_eq!(best.segments.last().unwrap().end, graph.point_count() - 1);
    for pair in best.segments.windows(2) {
        assert_eq!(pair[0].end, pair[1].start);
    }
    let rescored: f64 = best
        .segments
        .iter()
        .map(|&s| log_factors[graph.index(s).expect("segment of the graph")])
        .sum();
    assert!((rescored - best.log_score).abs() <= tolerance);
    // The same segmentation as the enumeration's unless the runner-up is within rounding.
    let mut scores: Vec<f64> = reference::segmentations(graph)
        .unwrap()
        .iter()
        .map(|segments| {
            segments
                .iter()
                .map(|&s| log_factors[graph.index(s).unwrap()])
                .sum()
        })
        .collect();
    scores.sort_by(|a, b| b.total_cmp(a));
    if scores.len() < 2 || scores[0] - scores[1] > 2.0 * tolerance {
        assert_eq!(best.segments, exact.most_probable.segments);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    /// log Z, every α_s and the MAP segmentation equal brute-force enumeration (restricted to
    /// the segmentations that respect the maximum span, when there is one).
    #[test]
    fn matches_brute_force_enumeration((graph, log_factors) in graph_and_factors()) {
        let exact = assert_matches_enumeration(&graph, &log_factors);
        assert_map_matches(&graph, &log_factors, &exact);
        if graph.max_span().is_none_or(|l| l >= graph.cuts().count()) {
            prop_assert_eq!(exact.count, 1usize << graph.cuts().count());
        }
    }

    /// α ∈ [0, 1]; for every sample the α of the segments scoring it sum to one; the forward
    /// and backward messages meet at every cut point (`log_forward[k] + log_backward[k] ≤ log Z`).
    #[test]
    fn alpha_is_a_distribution_per_sample((graph, log_factors) in graph_and_factors()) {
        let result = posterior(&graph, &log_factors).unwrap();
        let tolerance = 1e-14 * score_scale(&graph, &log_factors) * graph.point_count() as f64;
        for &alpha in &result.alpha {
            prop_assert!((0.0..=1.0).contains(&alpha));
        }
        let mut covering = vec![0.0; graph.cuts().len()];
        for (segment, alpha) in graph.segments().iter().zip(&result.alpha) {
            for sample in graph.scored_rows(*segment) {
                covering[sample] += alpha;
            }
        }
        for (sample, total) in covering.iter().enumerate() {
            prop_assert!((total - 1.0).abs() <= tolerance, "sample {}: Σα = {}", sample, total);
        }
        prop_assert_eq!(result.log_forward[0], 0.0);
        prop_assert_eq!(*result.log_backward.last().unwrap(), 0.0);
        let forward_z = *result.log_forward.last().unwrap();
        prop_assert_eq!(result.log_z, forward_z);
        let limit = result.log_z + 1e-14 * score_scale(&graph, &log_factors);
        for (f, b) in result.log_forward.iter().zip(&result.log_backward) {
            prop_assert!(f + b <= limit);
        }
    }

    /// Adding `c` per scored sample (`c · |scored_rows(s)|` to each factor) adds `c · T` to
    /// every segmentation, so log Z shifts by `c · T` and α is unchanged; the same with the
    /// translation-invariant rows (`c · (T − 1)`). A constant per *segment* is not such an
    /// invariance: segmentations differ in their number of segments.
    #[test]
    fn per_sample_shift_leaves_alpha_unchanged(
        (graph, log_factors) in graph_and_factors(),
        shift in -100.0..100.0_f64,
    ) {
        let result = posterior(&graph, &log_factors).unwrap();
        let samples = graph.cuts().len() as f64;
        for (rows_of, total) in [(0, samples), (1, samples - 1.0)] {
            let shifted: Vec<f64> = graph
                .segments()
                .iter()
                .zip(&log_factors)
                .map(|(&s, f)| {
                    let rows = if rows_of == 0 { graph.scored_rows(s) } else { graph.relative_scored_rows(s) };
                    f + shift * rows.len() as f64
                })
                .collect();
            let moved = posterior(&graph, &shifted).unwrap();
            let scale = score_scale(&graph, &shifted).max(score_scale(&graph, &log_factors));
            prop_assert!((moved.log_z - (result.log_z + shift * total)).abs() <= 1e-14 * scale);
            for (a, b) in moved.alpha.iter().zip(&result.alpha) {
                prop_assert!((a - b).abs() <= 1e-14 * scale);
            }
            let best = most_probable(&graph, &shifted).unwrap();
            let before = most_probable(&graph, &log_factors).unwrap();
            prop_assert!((best.log_score - (before.log_score + shift * total)).abs() <= 1e-14 * scale);
        }
    }

    /// Sampling always yields a valid chain of the graph's segments whose score is its
    /// factors' sum; `Posterior::sample` draws the same as `sample` for the same seed.
    #[test]
    fn samples_are_valid_segmentations((graph, log_factors) in graph_and_factors(), seed in any::<u64>()) {
        let result = posterior(&graph, &log_factors).unwrap();
        let mut rng = StdRng::seed_from_u64(seed);
        let mut again = StdRng::seed_from_u64(seed);
        for _ in 0..5 {
            let drawn = sample(&graph, &log_factors, &mut rng).unwrap();
            let reused = result.sample(&graph, &log_factors, &mut again).unwrap();
            prop_assert_eq!(&drawn, &reused);
            prop_assert_eq!(drawn.segments[0].start, 0);
            prop_assert_eq!(drawn.segments.last().unwrap().end, graph.point_count() - 1);
            let mut score = 0.0;
            for (k, s) in drawn.segments.iter().enumerate() {
                if k > 0 {
                    prop_assert_eq!(drawn.segments[k - 1].end, s.start);
                }
                score += log_factors[graph.index(*s).unwrap()];
            }
            prop_assert!((score - drawn.log_score).abs() <= 1e-14 * score_scale(&graph, &log_factors));
            let cuts = drawn.cuts(&graph);
            prop_assert_eq!(cuts.len(), drawn.segments.len() - 1);
            prop_assert!(cuts.iter().all(|c| graph.cuts().interior().contains(c)));
        }
    }
}

#[test]
fn empirical_segment_frequencies_converge_to_alpha() {
    for max_span in [None, Some(2)] {
        frequencies_converge(max_span);
    }
}

fn frequencies_converge(max_span: Option<usize>) {
    let graph = graph_from_gaps(&[2, 1, 3, 2, 1, 2], 2, max_span);
    let log_factors: Vec<f64> = pseudo_random(7, graph.len())
        .iter()
        .map(|u| -3.0 * u)
        .collect();
    let result = posterior(&graph, &log_factors).unwrap();
    let draws = 40_000;
    let mut counts = vec![0usize; graph.len()];
    let mut rng = StdRng::seed_from_u64(2024);
    for _ in 0..draws {
        for segment in result
            .sample(&graph, &log_factors, &mut rng)
            .unwrap()
            .segments
        {
            counts[graph.index(segment).unwrap()] += 1;
        }
    }
    let mut informative = 0;
    for (k, (&count, &alpha)) in counts.iter().zip(&result.alpha).enumerate() {
        let frequency = count as f64 / draws as f64;
        let sigma = (alpha * (1.0 - alpha) / draws as f64).sqrt();
        assert!(
            (frequency - alpha).abs() <= 5.0 * sigma + 1e-4,
            "segment {:?}: frequency {frequency} vs α {alpha}",
            graph.segments()[k]
        );
        if alpha > 0.05 && alpha < 0.95 {
            informative += 1;
        }
    }
    assert!(informative >= 5, "the test needs non-trivial α");
}

#[test]
fn prior_only_closed_form() {
    // With f(s) = p(c_s) alone, Σ_S ∏ p(c_s) = p_c, and α_{i,j} is the probability that cuts
    // i and j are active (each with p_c; the end points always) and the c_s between are not.
    let graph = graph_from_gaps(&[1, 2, 1, 1, 3], 1, None);
    let n = graph.cuts().count();
    for p_cut in [0.1, 0.5, 0.8] {
        let prior = CutPrior::new(p_cut).unwrap();
        let result = posterior(&graph, &graph.log_priors(&prior)).unwrap();
        assert!((result.log_z - prior.log_p_cut()).abs() < 1e-13);
        assert!((result.log_z - p_cut.ln()).abs() < 1e-13);
        for (segment, alpha) in graph.segments().iter().zip(&result.alpha) {
            let ends_active = [segment.start, segment.end]
                .iter()
                .filter(|&&k| k != 0 && k != n + 1)
                .count();
            let expected =
                p_cut.powi(ends_active as i32) * (1.0 - p_cut).powi(segment.skipped() as i32);
            assert!((alpha - expected).abs() < 1e-13, "{segment:?}");
        }
    }
}

#[test]
fn one_cut_at_minus_a_million_closed_form() {
    // N = 1; factors s01, s02, s12 = −1e6, −2e6 + ln 3, −1e6: Z = e^{−2e6} (1 + 3).
    let graph = graph_from_gaps(&[4], 4, None);
    let factors = [-1e6, -2e6 + 3f64.ln(), -1e6];
    assert_eq!(factors[0].exp(), 0.0, "probability space underflows");
    let result = posterior(&graph, &factors).unwrap();
    assert!((result.log_z - (-2e6 + 4f64.ln())).abs() < 1e-9);
    assert!((result.alpha[1] - 0.75).abs() < 1e-9);
    assert!((result.alpha[0] - 0.25).abs() < 1e-9);
    assert!((result.alpha[2] - 0.25).abs() < 1e-9);
    let best = most_probable(&graph, &factors).unwrap();
    assert_eq!(best.segments, vec![Segment::new(0, 2)]);
}

#[test]
fn scores_of_minus_a_million_match_log_space_enumeration() {
    // Realistic likelihoods: about −1e6 per scored sample plus noise of a few nats, so every
    // segmentation scores near −1e6 · T and α is far from 0 and 1 — all of it far below
    // 1e-300 in probability.
    for (seed, max_span) in [(1, None), (2, Some(3)), (3, None)] {
        let graph = graph_from_gaps(&[1; 11], 1, max_span);
        let noise = pseudo_random(seed, graph.len());
        let log_factors: Vec<f64> = graph
            .segments()
            .iter()
            .zip(&noise)
            .map(|(&s, u)| -1e6 * graph.scored_rows(s).len() as f64 - 4.0 * u)
            .collect();
        assert!(log_factors.iter().all(|f| *f <= -1e6));
        let exact = assert_matches_enumeration(&graph, &log_factors);
        assert_map_matches(&graph, &log_factors, &exact);
        let non_trivial = exact
            .alpha
            .iter()
            .filter(|a| **a > 0.01 && **a < 0.99)
            .count();
        assert!(non_trivial >= 5, "α should be non-trivial");
        // An absolute statement for these magnitudes (S ≈ 1.5e8).
        let result = posterior(&graph, &log_factors).unwrap();
        for (a, b) in result.alpha.iter().zip(&exact.alpha) {
            assert!((a - b).abs() < 1e-8);
        }
    }
}

#[test]
fn map_ties_go_to_the_earliest_start() {
    // All factors equal: every segmentation ties; both Viterbi and the enumeration pick the
    // single segment s_{0,N+1}.
    let graph = graph_from_gaps(&[1, 1, 1], 1, None);
    let factors = vec![0.0; graph.len()];
    let best = most_probable(&graph, &factors).unwrap();
    assert_eq!(best.segments, vec![Segment::new(0, 4)]);
    assert_eq!(
        reference::enumerate(&graph, &factors)
            .unwrap()
            .most_probable,
        best
    );
    // With a maximum span of 1: the chain that starts each last segment earliest.
    let graph = graph_from_gaps(&[1, 1, 1], 1, Some(1));
    let factors = vec![0.0; graph.len()];
    let best = most_probable(&graph, &factors).unwrap();
    assert_eq!(best.segments, vec![Segment::new(0, 2), Segment::new(2, 4)]);
}

#[test]
fn overflowing_factors_are_a_typed_error() {
    let graph = graph_from_gaps(&[4], 4, None);
    let factors = [1e308, 1e308, 1e308];
    assert!(matches!(
        posterior(&graph, &factors),
        Err(Error::NonFiniteLogZ { .. })
    ));
    assert!(matches!(
        most_probable(&graph, &factors),
        Err(Error::NonFiniteScore { .. })
    ));
    let mut rng = StdRng::seed_from_u64(1);
    assert!(matches!(
        sample(&graph, &factors, &mut rng),
        Err(Error::NonFiniteLogZ { .. })
    ));
}

#[test]
fn bad_cuts_and_trajectories_are_typed_errors() {
    assert_eq!(Cuts::new(1, vec![]), Err(Error::TooShort { len: 1 }));
    assert_eq!(Cuts::new(0, vec![]), Err(Error::TooShort { len: 0 }));
    assert!(matches!(
        Cuts::new(10, vec![4, 2]),
        Err(Error::Unsorted {
            position: 1,
            cut: 2,
            previous: 4
        })
    ));
    assert!(matches!(
        Cuts::new(10, vec![2, 2]),
        Err(Error::Unsorted { position: 1, .. })
    ));
    assert!(matches!(
        Cuts::new(10, vec![3, 9]),
        Err(Error::OutOfRange {
            position: 1,
            cut: 9,
            ..
        })
    ));
    assert!(matches!(
        Cuts::new(10, vec![0, 3]),
        Err(Error::OutOfRange { position: 0, .. })
    ));
    // The shortest trajectory holds one segment and one segmentation.
    let graph = SegmentGraph::new(Cuts::new(2, vec![]).unwrap(), None).unwrap();
    let result = posterior(&graph, &[-3.0]).unwrap();
    assert_eq!(result.log_z, -3.0);
    assert_eq!(result.alpha, vec![1.0]);
}

#[test]
fn bad_factors_and_parameters_are_typed_errors() {
    let graph = graph_from_gaps(&[2, 2, 2], 2, None);
    let good = vec![-1.0; graph.len()];
    let mut rng = StdRng::seed_from_u64(3);
    for wrong in [graph.len() - 1, graph.len() + 1, 0] {
        let factors = vec![-1.0; wrong];
        let expected = Some(Error::FactorCount {
            expected: graph.len(),
            found: wrong,
        });
        assert_eq!(posterior(&graph, &factors).err(), expected);
        assert_eq!(most_probable(&graph, &factors).err(), expected);
        assert_eq!(sample(&graph, &factors, &mut rng).err(), expected);
        assert_eq!(reference::enumerate(&graph, &factors).err(), expected);
        let result = posterior(&graph, &good).unwrap();
        assert_eq!(result.sample(&graph, &factors, &mut rng).err(), expected);
    }
    for value in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut factors = good.clone();
        factors[4] = value;
        let check = |outcome: Result<(), Error>| match outcome {
            Err(Error::NonFiniteFactor { index, segment, .. }) => {
                assert_eq!(index, 4);
                assert_eq!(segment, graph.segments()[4]);
            }
            other => panic!("expected NonFiniteFactor, got {other:?}"),
        };
        check(posterior(&graph, &factors).map(|_| ()));
        check(most_probable(&graph, &factors).map(|_| ()));
        check(sample(&graph, &factors, &mut rng).map(|_| ()));
        check(reference::enumerate(&graph, &factors).map(|_| ()));
    }
    for p_cut in [0.0, 1.0, -1e-9, 1.0 + 1e-9, f64::NAN] {
        assert!(matches!(
            CutPrior::new(p_cut),
            Err(Error::InvalidCutProbability { .. })
        ));
    }
}

#[test]
fn long_banded_graph_is_consistent() {
    // N = 2000 with L = 20: forward and backward log Z agree (the built-in check passes),
    // α per sample sums to one, and MAP/sampling run on the banded graph.
    let gaps: Vec<usize> = pseudo_random(11, 2000)
        .iter()
        .map(|u| 1 + (u * 5.0) as usize)
        .collect();
    let graph = graph_from_gaps(&gaps, 3, Some(20));
    let log_factors: Vec<f64> = graph
        .segments()
        .iter()
        .zip(pseudo_random(12, graph.len()))
        .map(|(&s, u)| -10.0 * graph.scored_rows(s).len() as f64 - 20.0 * u)
        .collect();
    let result = posterior(&graph, &log_factors).unwrap();
    let mut covering = vec![0.0; graph.cuts().len()];
    for (segment, alpha) in graph.segments().iter().zip(&result.alpha) {
        for sample in graph.scored_rows(*segment) {
            covering[sample] += alpha;
        }
    }
    assert!(covering.iter().all(|t| (t - 1.0).abs() < 1e-8));
    let best = most_probable(&graph, &log_factors).unwrap();
    assert!(best.log_score <= result.log_z);
    assert!(best.segments.iter().all(|s| s.skipped() <= 20));
}
