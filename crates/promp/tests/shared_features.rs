//! The two evaluations of the per-step marginals, `Promp::marginals_at` (the basis' own
//! features, `2B − 1` products) and `Promp::marginals_with_features` (any features, `B(B+1)/2`
//! products), against a dense, naive evaluation; one feature matrix shared by several
//! primitives; the shape and basis checks.

mod common;

use common::{dense_marginal, random_promp, random_promp_of_width};
use faer::Mat;
use probseg_promp::{Error, Promp, RbfBasis, StepFeatures, feature_matrix};

#[test]
fn both_evaluations_equal_the_dense_reference() {
    // The E-step shapes (D = 2, B = 8, long segments; D = 7, B = 10), small odd ones (tile
    // remainders, B = 1, B = 2), many functions, and narrow and wide bases: the 2B − 1 pair
    // products of `marginals_at` rest on the basis' structure, so every width is checked.
    for (seed, dims, count, width, n) in [
        (11, 2, 8, 0.5, 700),
        (12, 7, 10, 0.5, 60),
        (13, 3, 5, 0.5, 13),
        (14, 1, 1, 0.5, 2),
        (15, 4, 3, 0.5, 9),
        (16, 2, 2, 0.5, 11),
        (17, 2, 40, 0.5, 300),
        (18, 3, 8, 0.2, 50),
        (19, 3, 8, 1.5, 50),
        (20, 2, 6, 4.0, 33),
    ] {
        let promp = random_promp_of_width(seed, dims, count, width);
        let features = feature_matrix(promp.basis(), n).unwrap();
        let general = promp.marginals_with_features(features.as_ref()).unwrap();
        let own = promp
            .marginals_at(&StepFeatures::new(promp.basis(), n).unwrap())
            .unwrap();
        assert_eq!(own, promp.marginals(n).unwrap());
        for marginals in [&general, &own] {
            assert_eq!((marginals.len(), marginals.dims()), (n, dims));
            for t in 0..n {
                let (mean, cov) = dense_marginal(&promp, t as f64 / (n - 1) as f64);
                let lower = marginals.cholesky(t);
                let scale = (0..dims).map(|d| cov[d][d]).fold(0.0, f64::max);
                for d in 0..dims {
                    // Relative to the largest product that enters the mean.
                    let magnitude: f64 = (0..count)
                        .map(|b| (features[(t, b)] * promp.mean()[d * count + b]).abs())
                        .sum();
                    assert!(
                        (marginals.mean(t)[d] - mean[d]).abs() <= 1e-12 * magnitude.max(1e-300),
                        "seed {seed} t {t} d {d}: {} vs {}",
                        marginals.mean(t)[d],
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
                let log_det: f64 = (0..dims).map(|d| 2.0 * lower[d * dims + d].ln()).sum();
                assert!((marginals.log_det(t) - log_det).abs() <= 1e-12 * log_det.abs().max(1.0));
            }
        }
    }
}

#[test]
fn one_feature_matrix_serves_several_primitives() {
    let n = 37;
    let primitives: Vec<Promp> = (0..3).map(|seed| random_promp(20 + seed, 2, 6)).collect();
    let features = StepFeatures::new(primitives[0].basis(), n).unwrap();
    for promp in &primitives {
        assert_eq!(promp.basis(), primitives[0].basis());
        assert_eq!(
            promp.marginals_at(&features).unwrap(),
            promp.marginals(n).unwrap()
        );
    }
}

#[test]
fn features_of_another_basis_are_refused() {
    let promp = random_promp(31, 2, 5);
    for other in [
        RbfBasis::new(6, 0.5).unwrap(),
        RbfBasis::new(5, 0.6).unwrap(),
    ] {
        let features = StepFeatures::new(&other, 10).unwrap();
        assert!(matches!(
            promp.marginals_at(&features),
            Err(Error::BasisMismatch { primitive: (5, w), .. }) if w == 0.5
        ));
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
