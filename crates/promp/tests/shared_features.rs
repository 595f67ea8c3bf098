//! `Promp::marginals_with_features` (one feature matrix shared by several primitives) against
//! `Promp::marginals` and a dense, naive evaluation of the per-step marginals; its shape checks.

mod common;

use common::{dense_marginal, random_promp};
use faer::Mat;
use promp::{Error, Promp, RbfBasis, feature_matrix};

#[test]
fn shared_features_equal_marginals_and_the_dense_reference() {
    // The E-step shapes (D = 2, B = 8, long segments; D = 7, B = 10) and small odd ones (tile
    // remainders, B = 1).
    for (seed, dims, count, n) in [
        (11, 2, 8, 700),
        (12, 7, 10, 60),
        (13, 3, 5, 13),
        (14, 1, 1, 2),
        (15, 4, 3, 9),
    ] {
        let promp = random_promp(seed, dims, count);
        let features = feature_matrix(promp.basis(), n).unwrap();
        let shared = promp.marginals_with_features(features.as_ref()).unwrap();
        assert_eq!(shared, promp.marginals(n).unwrap());
        assert_eq!((shared.len(), shared.dims()), (n, dims));
        for t in 0..n {
            let (mean, cov) = dense_marginal(&promp, t as f64 / (n - 1) as f64);
            let lower = shared.cholesky(t);
            let scale = (0..dims).map(|d| cov[d][d]).fold(0.0, f64::max);
            for d in 0..dims {
                // Relative to the largest product that enters the mean.
                let magnitude: f64 = (0..count)
                    .map(|b| (features[(t, b)] * promp.mean()[d * count + b]).abs())
                    .sum();
                assert!(
                    (shared.mean(t)[d] - mean[d]).abs() <= 1e-12 * magnitude.max(1e-300),
                    "seed {seed} t {t} d {d}: {} vs {}",
                    shared.mean(t)[d],
                    mean[d]
                );
                for e in 0..dims {
                    let product: f64 = (0..dims)
                        .map(|k| lower[d * dims + k] * lower[e * dims + k])
                        .sum();
                    assert!(
                        (product - cov[d][e]).abs() <= 1e-12 * scale,
                        "seed {seed} t {t} ({d}, {e}): {product} vs {}",
                        cov[d][e]
                    );
                    if e > d {
                        assert_eq!(lower[d * dims + e], 0.0);
                    }
                }
            }
        }
    }
}

#[test]
fn one_feature_matrix_serves_several_primitives() {
    let n = 37;
    let primitives: Vec<Promp> = (0..3).map(|seed| random_promp(20 + seed, 2, 6)).collect();
    let features = feature_matrix(primitives[0].basis(), n).unwrap();
    for promp in &primitives {
        assert_eq!(promp.basis(), primitives[0].basis());
        assert_eq!(
            promp.marginals_with_features(features.as_ref()).unwrap(),
            promp.marginals(n).unwrap()
        );
    }
}

#[test]
fn wrong_feature_shapes_are_typed_errors() {
    let promp = random_promp(30, 2, 5);
    for columns in [4, 6, 0] {
        let features = Mat::<f64>::zeros(10, columns);
        assert_eq!(
            promp.marginals_with_features(features.as_ref()),
            Err(Error::DimensionMismatch {
                what: "feature columns",
                expected: 5,
                found: columns,
            })
        );
    }
    // The features of another basis size.
    let other = feature_matrix(&RbfBasis::new(6, 0.5).unwrap(), 10).unwrap();
    assert!(matches!(
        promp.marginals_with_features(other.as_ref()),
        Err(Error::DimensionMismatch { found: 6, .. })
    ));
    for rows in [0, 1] {
        let features = Mat::<f64>::zeros(rows, 5);
        assert!(matches!(
            promp.marginals_with_features(features.as_ref()),
            Err(Error::TooShort { rows: r, .. }) if r == rows
        ));
    }
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let mut features = feature_matrix(promp.basis(), 10).unwrap();
        features[(7, 3)] = bad;
        assert!(matches!(
            promp.marginals_with_features(features.as_ref()),
            Err(Error::NonFinite {
                row: 7,
                column: 3,
                ..
            })
        ));
    }
}
