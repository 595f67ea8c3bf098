//! Sampling: deterministic for a seed, sample moments approach the model's.

mod common;

use common::random_promp;
use probseg_promp::{Basis, Error};
use rand::SeedableRng;
use rand::rngs::StdRng;

#[test]
fn deterministic_for_a_seed() {
    let promp = random_promp(41, 2, 3);
    let a = promp.sample_weights(&mut StdRng::seed_from_u64(5), 10);
    let b = promp.sample_weights(&mut StdRng::seed_from_u64(5), 10);
    let c = promp.sample_weights(&mut StdRng::seed_from_u64(6), 10);
    assert_eq!(a, b);
    assert_ne!(a, c);
    assert_eq!((a.nrows(), a.ncols()), (10, 6));
    let t1 = promp
        .sample_trajectory(&mut StdRng::seed_from_u64(7), 25, true)
        .unwrap();
    let t2 = promp
        .sample_trajectory(&mut StdRng::seed_from_u64(7), 25, true)
        .unwrap();
    assert_eq!(t1, t2);
    assert!(matches!(
        promp.sample_trajectory(&mut StdRng::seed_from_u64(7), 1, true),
        Err(Error::TooShort { .. })
    ));
}

#[test]
fn noiseless_trajectory_is_the_basis_applied_to_a_weight_sample() {
    let promp = random_promp(42, 3, 4);
    let n = 12;
    let weights = promp.sample_weights(&mut StdRng::seed_from_u64(9), 1);
    let trajectory = promp
        .sample_trajectory(&mut StdRng::seed_from_u64(9), n, false)
        .unwrap();
    let mut phi = vec![0.0; 4];
    for t in 0..n {
        promp.basis().eval(t as f64 / (n - 1) as f64, &mut phi);
        for d in 0..3 {
            let expected: f64 = (0..4).map(|b| phi[b] * weights[(0, d * 4 + b)]).sum();
            assert!((trajectory[(t, d)] - expected).abs() < 1e-12);
        }
    }
}

#[test]
fn sample_moments_approach_the_model() {
    let promp = random_promp(43, 2, 3);
    let count = 40_000;
    let samples = promp.sample_weights(&mut StdRng::seed_from_u64(10), count);
    let size = 6;
    let sigma = promp.covariance();
    let mean: Vec<f64> = (0..size)
        .map(|k| (0..count).map(|i| samples[(i, k)]).sum::<f64>() / count as f64)
        .collect();
    for k in 0..size {
        let standard_error = (sigma[(k, k)] / count as f64).sqrt();
        assert!(
            (mean[k] - promp.mean()[k]).abs() < 5.0 * standard_error,
            "mean {k}"
        );
    }
    for i in 0..size {
        for j in 0..size {
            let empirical: f64 = (0..count)
                .map(|r| (samples[(r, i)] - mean[i]) * (samples[(r, j)] - mean[j]))
                .sum::<f64>()
                / (count - 1) as f64;
            // Var of a sample covariance entry of a Gaussian: (Σ_ii Σ_jj + Σ_ij²) / N.
            let standard_error =
                ((sigma[(i, i)] * sigma[(j, j)] + sigma[(i, j)].powi(2)) / count as f64).sqrt();
            assert!(
                (empirical - sigma[(i, j)]).abs() < 5.0 * standard_error,
                "cov {i},{j}"
            );
        }
    }
    // Trajectories with noise: the per-step variance matches Φ_tᵀ Σ Φ_t + Σ_y.
    let n = 5;
    let mut rng = StdRng::seed_from_u64(11);
    let trajectories: Vec<_> = (0..20_000)
        .map(|_| promp.sample_trajectory(&mut rng, n, true).unwrap())
        .collect();
    let covariances = promp.step_covariances(n).unwrap();
    let means = promp.mean_trajectory(n).unwrap();
    let m = trajectories.len() as f64;
    for t in 0..n {
        for d in 0..2 {
            let sample_mean: f64 = trajectories.iter().map(|y| y[(t, d)]).sum::<f64>() / m;
            let variance: f64 = trajectories
                .iter()
                .map(|y| (y[(t, d)] - sample_mean).powi(2))
                .sum::<f64>()
                / (m - 1.0);
            let expected = covariances[t][(d, d)];
            assert!((sample_mean - means[(t, d)]).abs() < 5.0 * (expected / m).sqrt());
            assert!(
                (variance - expected).abs() < 5.0 * expected * (2.0 / m).sqrt(),
                "t={t} d={d}"
            );
        }
    }
}
