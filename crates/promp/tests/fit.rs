//! Weighted fitting against the unweighted fit on repeated rows.

mod common;

use faer::Mat;
use probseg_promp::{Error, FitOptions, Promp, RbfBasis};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

#[test]
fn weighted_fit_equals_unweighted_fit_on_repeated_rows() {
    let mut rng = StdRng::seed_from_u64(31);
    let basis = RbfBasis::new(3, 0.5).unwrap();
    let (dims, size) = (2, 6);
    let samples = Mat::<f64>::from_fn(8, size, |_, _| StandardNormal.sample(&mut rng));
    let counts = [1usize, 3, 0, 2, 1, 4, 2, 1];
    let mut repeated_rows = Vec::new();
    for (i, &count) in counts.iter().enumerate() {
        for _ in 0..count {
            repeated_rows.push(i);
        }
    }
    let repeated = Mat::from_fn(repeated_rows.len(), size, |r, k| {
        samples[(repeated_rows[r], k)]
    });
    let options = FitOptions::new(dims)
        .regularization(1e-3)
        .noise(vec![0.01, 0.02]);
    let weights: Vec<f64> = counts.iter().map(|&c| c as f64).collect();
    let weighted = Promp::fit(basis.clone(), dims, samples.as_ref(), &weights, &options).unwrap();
    let ones = vec![1.0; repeated.nrows()];
    let unweighted = Promp::fit(basis.clone(), dims, repeated.as_ref(), &ones, &options).unwrap();
    // Scaling all weights changes nothing.
    let scaled: Vec<f64> = weights.iter().map(|w| 0.37 * w).collect();
    let rescaled = Promp::fit(basis.clone(), dims, samples.as_ref(), &scaled, &options).unwrap();
    // And a naive two-pass mean / covariance over the repeated rows.
    let m = repeated.nrows() as f64;
    let naive_mean: Vec<f64> = (0..size)
        .map(|k| (0..repeated.nrows()).map(|r| repeated[(r, k)]).sum::<f64>() / m)
        .collect();
    for i in 0..size {
        assert!((weighted.mean()[i] - unweighted.mean()[i]).abs() < 1e-12);
        assert!((rescaled.mean()[i] - weighted.mean()[i]).abs() < 1e-12);
        assert!((weighted.mean()[i] - naive_mean[i]).abs() < 1e-12);
        for j in 0..size {
            let naive: f64 = (0..repeated.nrows())
                .map(|r| (repeated[(r, i)] - naive_mean[i]) * (repeated[(r, j)] - naive_mean[j]))
                .sum::<f64>()
                / m
                + if i == j { 1e-3 } else { 0.0 };
            assert!(
                (weighted.covariance()[(i, j)] - unweighted.covariance()[(i, j)]).abs() < 1e-12
            );
            assert!((rescaled.covariance()[(i, j)] - weighted.covariance()[(i, j)]).abs() < 1e-12);
            assert!((weighted.covariance()[(i, j)] - naive).abs() < 1e-12);
        }
    }
    assert_eq!(weighted.noise(), &[0.01, 0.02]);
}

#[test]
fn bad_fit_input_is_a_typed_error() {
    let basis = RbfBasis::new(2, 0.5).unwrap();
    let samples = Mat::<f64>::from_fn(5, 4, |i, k| {
        (i * 4 + k) as f64 * 0.1 + (i * k) as f64 * 0.03
    });
    let options = FitOptions::new(2);
    let ones = [1.0; 5];
    let fit =
        |w: &[f64], opts: &FitOptions| Promp::fit(basis.clone(), 2, samples.as_ref(), w, opts);
    assert!(fit(&ones, &options).is_ok());
    assert!(matches!(
        fit(&[1.0; 4], &options),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        fit(&[1.0, -1.0, 1.0, 1.0, 1.0], &options),
        Err(Error::InvalidSampleWeight { index: 1, .. })
    ));
    assert!(matches!(
        fit(&[1.0, 1.0, f64::NAN, 1.0, 1.0], &options),
        Err(Error::InvalidSampleWeight { index: 2, .. })
    ));
    assert!(matches!(fit(&[0.0; 5], &options), Err(Error::NoSamples)));
    assert!(matches!(
        Promp::fit(
            basis.clone(),
            2,
            Mat::<f64>::zeros(0, 4).as_ref(),
            &[],
            &options
        ),
        Err(Error::NoSamples)
    ));
    assert!(matches!(
        Promp::fit(
            basis.clone(),
            3,
            samples.as_ref(),
            &ones,
            &FitOptions::new(3)
        ),
        Err(Error::DimensionMismatch { .. })
    ));
    assert!(matches!(
        Promp::fit(basis.clone(), 0, samples.as_ref(), &ones, &options),
        Err(Error::ZeroDimensions { .. })
    ));
    for r in [-1.0, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            fit(&ones, &options.clone().regularization(r)),
            Err(Error::InvalidParameter { .. })
        ));
    }
    assert!(matches!(
        fit(&ones, &options.clone().noise(vec![0.1, 0.0])),
        Err(Error::InvalidNoise { dimension: 1, .. })
    ));
    assert!(matches!(
        fit(&ones, &options.clone().noise(vec![0.1])),
        Err(Error::DimensionMismatch { .. })
    ));
    let mut nan = samples.clone();
    nan[(2, 3)] = f64::INFINITY;
    assert!(matches!(
        Promp::fit(basis.clone(), 2, nan.as_ref(), &ones, &options),
        Err(Error::NonFinite {
            row: 2,
            column: 3,
            ..
        })
    ));
    // One sample, no regularisation: the covariance is zero, not positive definite.
    assert!(matches!(
        fit(
            &[1.0, 0.0, 0.0, 0.0, 0.0],
            &options.clone().regularization(0.0)
        ),
        Err(Error::NotPositiveDefinite { .. })
    ));
    // With regularisation, one sample is fine and its covariance is r I.
    let single = fit(
        &[0.0, 0.0, 2.0, 0.0, 0.0],
        &options.clone().regularization(0.5),
    )
    .unwrap();
    assert_eq!(
        single.mean(),
        &[
            samples[(2, 0)],
            samples[(2, 1)],
            samples[(2, 2)],
            samples[(2, 3)]
        ]
    );
    assert!(
        (single.covariance()[(1, 1)] - 0.5).abs() < 1e-15 && single.covariance()[(0, 1)] == 0.0
    );
}
