//! Over-segmentation property: on concatenated minimum-jerk strokes (random durations,
//! amplitudes, directions, 2-D or 3-D) with Gaussian position noise, every true boundary has a
//! speed-minimum candidate within 4 samples (`velocity-extrema:kind=minima`, Gaussian σ = 2).

mod common;

use common::strokes;
use faer::Mat;
use probseg_heuristics::{Candidates, ExtremaKind, Heuristic, Smoothing};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, Normal};

/// Tolerance in samples between a true boundary and its nearest candidate. Between
/// neighbouring strokes of very different peak speed (1.875 A / T for a minimum-jerk stroke)
/// the speed minimum is lopsided, and smoothing moves it into the slower stroke's flat part:
/// proptest found 4 samples (peak speeds 0.15 and 0.017, and 0.016 and 0.052); 20 000 cases
/// pass at 4.
const TOLERANCE: usize = 4;

/// Per stroke: duration (samples), amplitude, unnormalised direction.
type StrokeSpec = (usize, f64, Vec<f64>);

fn stroke_strategy() -> impl Strategy<Value = (usize, Vec<StrokeSpec>, u64)> {
    (2usize..=3).prop_flat_map(|dims| {
        (
            Just(dims),
            prop::collection::vec(
                (
                    20usize..=60,
                    0.5f64..2.0,
                    prop::collection::vec(-1.0f64..1.0, dims),
                ),
                2..8,
            ),
            any::<u64>(),
        )
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(512))]

    #[test]
    fn every_boundary_has_a_nearby_speed_minimum((dims, specs, seed) in stroke_strategy()) {
        let durations: Vec<usize> = specs.iter().map(|s| s.0).collect();
        let displacements: Vec<Vec<f64>> = specs
            .iter()
            .map(|(_, amplitude, direction)| {
                let norm = direction.iter().map(|v| v * v).sum::<f64>().sqrt().max(1e-3);
                let mut d: Vec<f64> = direction.iter().map(|v| amplitude * v / norm).collect();
                if norm <= 1e-3 {
                    d[0] = *amplitude;
                }
                d
            })
            .collect();
        let (clean, boundaries) = strokes(&durations, &displacements, 0);
        let mut rng = StdRng::seed_from_u64(seed);
        let noise = Normal::new(0.0, 2e-3).unwrap();
        let noisy = Mat::from_fn(clean.nrows(), dims, |t, d| clean[(t, d)] + noise.sample(&mut rng));
        let candidates = Candidates::new(vec![Heuristic::VelocityExtrema {
            kind: ExtremaKind::Minima,
            prominence: 0.05,
            dims: None,
        }])
        .smoothing(Smoothing::Gaussian { sigma: 2.0 })
        .min_gap(2);
        let cuts = candidates.find(noisy.as_ref(), 0.01).unwrap();
        for &boundary in &boundaries {
            let nearest = cuts.interior().iter().map(|c| c.abs_diff(boundary)).min();
            prop_assert!(
                nearest.is_some_and(|n| n <= TOLERANCE),
                "boundary {} has no candidate within {} samples: cuts {:?}, boundaries {:?}",
                boundary, TOLERANCE, cuts.interior(), boundaries
            );
        }
    }
}
