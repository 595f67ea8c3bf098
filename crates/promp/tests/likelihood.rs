//! Per-step likelihood against a dense, naive evaluation of the same marginals.

mod common;

use common::{dense_marginal, naive_log_density, random_promp};
use faer::Mat;
use probseg_promp::{Error, Promp};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

fn naive_log_likelihood(promp: &Promp, segment: &Mat<f64>, scored: std::ops::Range<usize>) -> f64 {
    let n = segment.nrows();
    scored
        .map(|t| {
            let (mean, cov) = dense_marginal(promp, t as f64 / (n - 1) as f64);
            let x: Vec<f64> = (0..promp.dims()).map(|d| segment[(t, d)]).collect();
            naive_log_density(&x, &mean, &cov)
        })
        .sum()
}

#[test]
fn equals_dense_naive_evaluation() {
    for (seed, dims, count, n) in [(1, 1, 4, 9), (2, 3, 5, 23), (3, 7, 10, 60), (4, 2, 1, 5)] {
        let promp = random_promp(seed, dims, count);
        let mut rng = StdRng::seed_from_u64(seed + 100);
        let segment = promp.sample_trajectory(&mut rng, n, true).unwrap();
        let marginals = promp.marginals(n).unwrap();
        for scored in [0..n, 1..n, 3..n - 1, 2..2] {
            let expected = naive_log_likelihood(&promp, &segment, scored.clone());
            let fast = marginals.log_likelihood(segment.as_ref(), scored.clone());
            let checked = promp
                .log_likelihood(segment.as_ref(), scored.clone())
                .unwrap();
            let tolerance = 1e-9 * (1.0 + expected.abs());
            assert!((fast - expected).abs() < tolerance, "{fast} vs {expected}");
            assert!((checked - expected).abs() < tolerance);
        }
        // Means, covariances and log-determinants step by step.
        let means = promp.mean_trajectory(n).unwrap();
        let covariances = promp.step_covariances(n).unwrap();
        assert_eq!(covariances.len(), n);
        for t in 0..n {
            let (mean, cov) = dense_marginal(&promp, t as f64 / (n - 1) as f64);
            let (_, log_det, _) = common::gauss_solve(&cov, &vec![vec![0.0]; dims]);
            assert!((marginals.log_det(t) - log_det).abs() < 1e-9 * (1.0 + log_det.abs()));
            for d in 0..dims {
                assert!((means[(t, d)] - mean[d]).abs() < 1e-12);
                assert!((marginals.mean(t)[d] - mean[d]).abs() < 1e-12);
                for e in 0..dims {
                    assert!((covariances[t][(d, e)] - cov[d][e]).abs() < 1e-11);
                }
            }
            let lower = marginals.cholesky(t);
            for d in 0..dims {
                for e in 0..dims {
                    let product: f64 = (0..dims)
                        .map(|k| lower[d * dims + k] * lower[e * dims + k])
                        .sum();
                    assert!((product - cov[d][e]).abs() < 1e-10);
                }
            }
        }
    }
}

#[test]
fn many_dimensions_use_the_heap_path_and_still_agree() {
    let (dims, count, n) = (66, 1, 4);
    let promp = random_promp(7, dims, count);
    let mut rng = StdRng::seed_from_u64(8);
    let segment = Mat::<f64>::from_fn(n, dims, |_, _| StandardNormal.sample(&mut rng));
    let expected = naive_log_likelihood(&promp, &segment, 0..n);
    let fast = promp
        .marginals(n)
        .unwrap()
        .log_likelihood(segment.as_ref(), 0..n);
    assert!((fast - expected).abs() < 1e-8 * (1.0 + expected.abs()));
}

#[test]
fn hot_path_returns_nan_and_checked_path_errors_on_bad_shapes() {
    let promp = random_promp(9, 2, 4);
    let marginals = promp.marginals(10).unwrap();
    assert_eq!(marginals.len(), 10);
    assert_eq!(marginals.dims(), 2);
    assert!(!marginals.is_empty());
    let good = Mat::<f64>::zeros(10, 2);
    assert!(marginals.log_likelihood(good.as_ref(), 0..10).is_finite());
    assert_eq!(marginals.log_likelihood(good.as_ref(), 4..4), 0.0);
    assert!(
        marginals
            .log_likelihood(Mat::<f64>::zeros(9, 2).as_ref(), 0..9)
            .is_nan()
    );
    assert!(
        marginals
            .log_likelihood(Mat::<f64>::zeros(10, 3).as_ref(), 0..10)
            .is_nan()
    );
    assert!(marginals.log_likelihood(good.as_ref(), 0..11).is_nan());
    #[allow(clippy::reversed_empty_ranges)]
    let reversed = 5..3;
    assert!(
        marginals
            .log_likelihood(good.as_ref(), reversed.clone())
            .is_nan()
    );
    assert!(matches!(
        marginals.checked_log_likelihood(Mat::<f64>::zeros(9, 2).as_ref(), 0..9),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        marginals.checked_log_likelihood(good.as_ref(), reversed),
        Err(Error::InvalidRange { .. })
    ));
    assert!(matches!(
        promp.log_likelihood(good.as_ref(), 0..11),
        Err(Error::InvalidRange {
            start: 0,
            end: 11,
            rows: 10
        })
    ));
    assert!(matches!(
        promp.log_likelihood(Mat::<f64>::zeros(10, 3).as_ref(), 0..10),
        Err(Error::DimensionMismatch { .. })
    ));
    for rows in [0, 1] {
        assert!(matches!(
            promp.log_likelihood(Mat::<f64>::zeros(rows, 2).as_ref(), 0..rows),
            Err(Error::TooShort { .. })
        ));
        assert!(matches!(promp.marginals(rows), Err(Error::TooShort { .. })));
        assert!(matches!(
            promp.mean_trajectory(rows),
            Err(Error::TooShort { .. })
        ));
        assert!(matches!(
            promp.step_covariances(rows),
            Err(Error::TooShort { .. })
        ));
    }
    let mut bad = good.clone();
    bad[(7, 1)] = f64::NAN;
    assert!(matches!(
        promp.log_likelihood(bad.as_ref(), 0..10),
        Err(Error::NonFinite {
            row: 7,
            column: 1,
            ..
        })
    ));
    bad[(7, 1)] = f64::INFINITY;
    assert!(matches!(
        promp.log_likelihood(bad.as_ref(), 0..10),
        Err(Error::NonFinite { .. })
    ));
}

#[test]
fn the_mean_trajectory_is_the_most_likely_segment() {
    let promp = random_promp(11, 3, 6);
    let n = 30;
    let mean = promp.mean_trajectory(n).unwrap();
    let best = promp.log_likelihood(mean.as_ref(), 0..n).unwrap();
    let marginals = promp.marginals(n).unwrap();
    let expected: f64 = (0..n)
        .map(|t| -0.5 * (3.0 * (std::f64::consts::TAU).ln() + marginals.log_det(t)))
        .sum();
    assert!((best - expected).abs() < 1e-9 * expected.abs());
    let mut shifted = mean.clone();
    shifted[(5, 1)] += 0.1;
    assert!(promp.log_likelihood(shifted.as_ref(), 0..n).unwrap() < best);
}

#[test]
fn weight_log_density_equals_gaussian_elimination() {
    use common::mat_to_rows;
    for (seed, dims, count) in [(5, 1, 3), (6, 2, 5), (7, 4, 6)] {
        let promp = random_promp(seed, dims, count);
        let cov = mat_to_rows(promp.covariance());
        let mut rng = StdRng::seed_from_u64(seed + 7);
        for _ in 0..5 {
            let w: Vec<f64> = promp
                .mean()
                .iter()
                .map(|m| {
                    let z: f64 = StandardNormal.sample(&mut rng);
                    m + 0.3 * z
                })
                .collect::<Vec<f64>>();
            let expected = naive_log_density(&w, promp.mean(), &cov);
            let fast = promp.weight_log_density(&w).unwrap();
            assert!(
                (fast - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                "{fast} vs {expected}"
            );
        }
        let short = vec![0.0; promp.mean().len() - 1];
        assert!(matches!(
            promp.weight_log_density(&short),
            Err(Error::DimensionMismatch { .. })
        ));
        let mut bad = promp.mean().to_vec();
        bad[0] = f64::NAN;
        assert!(matches!(
            promp.weight_log_density(&bad),
            Err(Error::NonFinite { row: 0, .. })
        ));
    }
}

#[test]
fn weight_log_densities_of_many_columns_equal_gaussian_elimination() {
    use common::mat_to_rows;
    for (seed, dims, count, columns) in [(21, 1, 3, 1), (22, 2, 5, 7), (23, 7, 8, 300)] {
        let promp = random_promp(seed, dims, count);
        let cov = mat_to_rows(promp.covariance());
        let size = promp.mean().len();
        let mut rng = StdRng::seed_from_u64(seed + 7);
        let weights = Mat::from_fn(size, columns, |i, _| {
            let z: f64 = StandardNormal.sample(&mut rng);
            promp.mean()[i] + 0.3 * z
        });
        let values = promp.weight_log_densities(weights.as_ref()).unwrap();
        assert_eq!(values.len(), columns);
        for (j, value) in values.iter().enumerate() {
            let w: Vec<f64> = (0..size).map(|i| weights[(i, j)]).collect();
            let expected = naive_log_density(&w, promp.mean(), &cov);
            assert!(
                (value - expected).abs() < 1e-9 * (1.0 + expected.abs()),
                "column {j}: {value} vs {expected}"
            );
        }
        let short = Mat::<f64>::zeros(size - 1, 2);
        assert!(matches!(
            promp.weight_log_densities(short.as_ref()),
            Err(Error::DimensionMismatch { .. })
        ));
        let mut bad = weights.clone();
        bad[(0, columns - 1)] = f64::NAN;
        let failed = promp.weight_log_densities(bad.as_ref());
        assert!(
            matches!(failed, Err(Error::NonFinite { row, .. }) if row == columns - 1),
            "{failed:?}"
        );
    }
}

#[test]
fn batch_equals_one_segment_at_a_time_bit_for_bit() {
    use probseg_promp::{BATCH_LANES, SegmentBatch};
    for (seed, dims, count, n) in [(11, 1, 4, 9), (12, 3, 5, 23), (13, 7, 8, 60)] {
        let promp = random_promp(seed, dims, count);
        let marginals = promp.marginals(n).unwrap();
        let mut rng = StdRng::seed_from_u64(seed + 3);
        // A full batch and a partial one.
        for segments in [BATCH_LANES, 5] {
            let rows: Vec<Mat<f64>> = (0..segments)
                .map(|_| promp.sample_trajectory(&mut rng, n, true).unwrap())
                .collect();
            let mut batch = SegmentBatch::new(n, dims);
            for r in &rows {
                batch.push(|t, d| r[(t, d)]);
            }
            assert_eq!(batch.count(), segments);
            // The same rows pushed from a trajectory (absolute and relative to their first
            // row) score as the closures that compute them.
            let joined = Mat::from_fn(segments * n, dims, |i, d| rows[i / n][(i % n, d)]);
            for relative in [false, true] {
                let mut by_closure = SegmentBatch::new(n, dims);
                let mut by_rows = SegmentBatch::new(n, dims);
                for (s, r) in rows.iter().enumerate() {
                    let base: Vec<f64> = (0..dims).map(|d| r[(0, d)]).collect();
                    by_closure.push(|t, d| {
                        if relative {
                            r[(t, d)] - base[d]
                        } else {
                            r[(t, d)]
                        }
                    });
                    by_rows.push_rows(joined.as_ref(), s * n, relative);
                }
                let (mut a, mut b) = (vec![0.0; BATCH_LANES], vec![0.0; BATCH_LANES]);
                marginals.log_likelihood_batch(&by_closure, 0..n, &mut a);
                marginals.log_likelihood_batch(&by_rows, 0..n, &mut b);
                for m in 0..segments {
                    assert_eq!(
                        a[m].to_bits(),
                        b[m].to_bits(),
                        "segment {m}, relative {relative}"
                    );
                }
            }
            for scored in [0..n, 1..n, 2..n - 1, 3..3] {
                let mut out = vec![f64::NAN; BATCH_LANES];
                marginals.log_likelihood_batch(&batch, scored.clone(), &mut out);
                for (m, r) in rows.iter().enumerate() {
                    let single = marginals.log_likelihood(r.as_ref(), scored.clone());
                    assert_eq!(out[m].to_bits(), single.to_bits(), "segment {m}");
                }
                // Lanes past the batch are not written.
                assert!(out[segments..].iter().all(|v| v.is_nan()));
            }
        }
    }
}
