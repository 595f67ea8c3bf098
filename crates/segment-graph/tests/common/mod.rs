//! Helpers shared by the integration tests.

use probseg_segment_graph::{Cuts, SegmentGraph};

/// Uniform pseudo-random numbers in `[0, 1)` for fixed test inputs (a tiny LCG: no dependence
/// on the code under test).
pub fn pseudo_random(seed: u64, count: usize) -> Vec<f64> {
    let mut state = seed;
    (0..count)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (state >> 11) as f64 / (1u64 << 53) as f64
        })
        .collect()
}

/// A graph whose interior cuts lie `gaps` rows apart (from row 0), with `last_gap` rows after
/// the last one.
pub fn graph_from_gaps(gaps: &[usize], last_gap: usize, max_span: Option<usize>) -> SegmentGraph {
    let mut interior = Vec::with_capacity(gaps.len());
    let mut at = 0;
    for gap in gaps {
        at += gap;
        interior.push(at);
    }
    SegmentGraph::new(Cuts::new(at + last_gap + 1, interior).unwrap(), max_span).unwrap()
}

/// Scores `log_scores[s·K + k] = per_row · (scored rows of s) − spread · u` for every segment
/// `s` and label `k < labels`, `u` uniform in `[0, 1)` from `seed`.
#[allow(dead_code)] // only the semi-Markov tests use it
pub fn row_scores(
    graph: &SegmentGraph,
    labels: usize,
    per_row: f64,
    spread: f64,
    seed: u64,
) -> Vec<f64> {
    let noise = pseudo_random(seed, graph.len() * labels);
    graph
        .segments()
        .iter()
        .enumerate()
        .flat_map(|(s, &segment)| {
            let rows = graph.scored_rows(segment).len() as f64;
            let noise = &noise;
            (0..labels).map(move |k| per_row * rows - spread * noise[s * labels + k])
        })
        .collect()
}
