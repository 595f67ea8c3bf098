//! Brute-force reference: Eq. 11 evaluated by enumerating every segmentation.
//!
//! Exponential in `N` (`2^N` segmentations), so refused for more than [`MAX_CUTS`] candidate
//! cuts. It shares nothing with the message passing of [`crate::posterior`] but the graph's
//! segment order ([`SegmentGraph::index`]); tests of this crate and of the EM driver compare
//! against it. All sums are done in log space (shifted by the best score), so factors of any
//! finite magnitude are handled exactly.

use crate::error::{Error, Result};
use crate::graph::{Segment, SegmentGraph};
use crate::messages::{Segmentation, check_factors};

/// Largest number of interior candidate cuts `N` the enumerator accepts (`2^20` ≈ 10⁶
/// segmentations).
pub const MAX_CUTS: usize = 20;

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
}
