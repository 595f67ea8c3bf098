//! Eq. 1 (ridge projection) against independent dense computations.

mod common;

use std::sync::Arc;

use common::{gauss_solve, max_abs_diff};
use faer::Mat;
use probseg_promp::{Basis, Error, ProjectionOperator, Projector, RbfBasis};
use proptest::prelude::*;
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

/// `y_t[d] = φ(z_t)ᵀ w_d`, evaluated point by point.
fn trajectory_from_weights(basis: &RbfBasis, weights: &[f64], dims: usize, n: usize) -> Mat<f64> {
    let size = basis.count();
    let mut phi = vec![0.0; size];
    let mut out = Mat::zeros(n, dims);
    for t in 0..n {
        basis.eval(t as f64 / (n - 1) as f64, &mut phi);
        for d in 0..dims {
            out[(t, d)] = (0..size).map(|b| phi[b] * weights[d * size + b]).sum();
        }
    }
    out
}

#[test]
fn reconstructs_known_weights() {
    let mut rng = StdRng::seed_from_u64(1);
    let basis = RbfBasis::new(8, 0.5).unwrap();
    let dims = 3;
    let weights: Vec<f64> = (0..dims * 8)
        .map(|_| StandardNormal.sample(&mut rng))
        .collect();
    for n in [8, 20, 60, 333] {
        let trajectory = trajectory_from_weights(&basis, &weights, dims, n);
        let exact = Projector::new(basis.clone(), 0.0).unwrap();
        let projected = exact.project(trajectory.as_ref()).unwrap();
        assert!(max_abs_diff(&projected, &weights) < 1e-8, "n = {n}");
        // A tiny ridge barely moves it.
        let ridged = Projector::new(basis.clone(), 1e-10).unwrap();
        let projected = ridged.project(trajectory.as_ref()).unwrap();
        assert!(max_abs_diff(&projected, &weights) < 1e-5, "n = {n}");
    }
}

#[test]
fn equals_dense_block_diagonal_normal_equations() {
    let mut rng = StdRng::seed_from_u64(2);
    let basis = RbfBasis::new(5, 0.8).unwrap();
    let (dims, n, size) = (3, 17, 5);
    let segment = Mat::<f64>::from_fn(n, dims, |_, _| StandardNormal.sample(&mut rng));
    for ridge in [0.0, 1e-6, 0.5, 10.0] {
        // Dense Φ (n·D × D·B), block diagonal, and vec(s) stacked dimension by dimension.
        let mut phi = vec![0.0; size];
        let mut dense = vec![vec![0.0; dims * size]; n * dims];
        for t in 0..n {
            basis.eval(t as f64 / (n - 1) as f64, &mut phi);
            for d in 0..dims {
                for b in 0..size {
                    dense[d * n + t][d * size + b] = phi[b];
                }
            }
        }
        let stacked: Vec<Vec<f64>> = (0..n * dims)
            .map(|k| vec![segment[(k % n, k / n)]])
            .collect();
        let transposed = common::transpose_rows(&dense);
        let mut normal = common::matmul_rows(&transposed, &dense);
        for k in 0..dims * size {
            normal[k][k] += ridge;
        }
        let rhs = common::matmul_rows(&transposed, &stacked);
        let (solution, _, _) = gauss_solve(&normal, &rhs);
        let expected: Vec<f64> = solution.iter().map(|row| row[0]).collect();
        let projector = Projector::new(basis.clone(), ridge).unwrap();
        let projected = projector.project(segment.as_ref()).unwrap();
        assert!(
            max_abs_diff(&projected, &expected) < 1e-9,
            "ridge {ridge}: {projected:?} vs {expected:?}"
        );
    }
}

#[test]
fn strided_views_and_project_into_agree() {
    let mut rng = StdRng::seed_from_u64(3);
    let trajectory = Mat::<f64>::from_fn(100, 4, |_, _| StandardNormal.sample(&mut rng));
    let projector = Projector::default();
    // A row-major view with non-unit row stride.
    let transposed = trajectory.transpose().to_owned();
    let view = transposed.as_ref().transpose().subrows(10, 30);
    let owned = trajectory.as_ref().subrows(10, 30).to_owned();
    let a = projector.project(view).unwrap();
    let b = projector.project(owned.as_ref()).unwrap();
    assert!(max_abs_diff(&a, &b) < 1e-13);
    let operator = projector.operator(30).unwrap();
    let mut out = vec![f64::NAN; 4 * 10];
    operator.project_into(view, &mut out);
    assert!(max_abs_diff(&a, &out) < 1e-13);
    let mut checked = vec![0.0; 40];
    projector.project_into(view, &mut checked).unwrap();
    assert_eq!(checked, out);
    assert!(matches!(
        projector.project_into(view, &mut [0.0; 39]),
        Err(Error::DimensionMismatch { .. })
    ));
    assert_eq!(operator.len(), 30);
    assert!(!operator.is_empty());
    assert_eq!(operator.basis_count(), 10);
    assert_eq!(
        operator.matrix().nrows() * operator.matrix().ncols(),
        10 * 30
    );
}

#[test]
fn operator_is_cached_once_per_length() {
    let projector = Projector::default();
    let first = projector.operator(40).unwrap();
    let second = projector.operator(40).unwrap();
    assert!(Arc::ptr_eq(&first, &second));
    projector.operator(41).unwrap();
    assert_eq!(projector.cached_len(), 2);
    let direct = ProjectionOperator::new(projector.basis(), 40, projector.ridge()).unwrap();
    assert_eq!(*first, direct);
    let cloned = projector.clone();
    assert_eq!(cloned.cached_len(), 2);
}

#[test]
fn shared_between_threads_gives_identical_results() {
    let projector = Projector::default();
    let mut rng = StdRng::seed_from_u64(4);
    let segments: Vec<Mat<f64>> = (0..16)
        .map(|i| Mat::from_fn(20 + i % 5, 3, |_, _| StandardNormal.sample(&mut rng)))
        .collect();
    let sequential: Vec<Vec<f64>> = segments
        .iter()
        .map(|s| Projector::default().project(s.as_ref()).unwrap())
        .collect();
    let parallel: Vec<Vec<f64>> = std::thread::scope(|scope| {
        let handles: Vec<_> = segments
            .iter()
            .map(|s| scope.spawn(|| projector.project(s.as_ref()).unwrap()))
            .collect();
        handles.into_iter().map(|h| h.join().unwrap()).collect()
    });
    assert_eq!(sequential, parallel);
}

#[test]
fn bad_input_is_a_typed_error() {
    let projector = Projector::default();
    let mut segment = Mat::<f64>::zeros(10, 2);
    segment[(3, 1)] = f64::NAN;
    assert!(matches!(
        projector.project(segment.as_ref()),
        Err(Error::NonFinite {
            row: 3,
            column: 1,
            ..
        })
    ));
    segment[(3, 1)] = f64::NEG_INFINITY;
    assert!(matches!(
        projector.project(segment.as_ref()),
        Err(Error::NonFinite { row: 3, .. })
    ));
    for rows in [0, 1] {
        assert!(matches!(
            projector.project(Mat::<f64>::zeros(rows, 2).as_ref()),
            Err(Error::TooShort { .. })
        ));
    }
    assert!(matches!(
        projector.project(Mat::<f64>::zeros(10, 0).as_ref()),
        Err(Error::ZeroDimensions { .. })
    ));
    for ridge in [-1e-9, f64::NAN, f64::INFINITY] {
        assert!(matches!(
            Projector::new(RbfBasis::default(), ridge),
            Err(Error::InvalidRidge { .. })
        ));
    }
    assert!(matches!(projector.operator(1), Err(Error::TooShort { .. })));
    // No ridge and fewer steps than basis functions: singular normal equations.
    let exact = Projector::new(RbfBasis::new(10, 0.5).unwrap(), 0.0).unwrap();
    assert!(matches!(
        exact.project(Mat::<f64>::zeros(5, 1).as_ref()),
        Err(Error::SingularProjection { len: 5 })
    ));
    // With a ridge, the same is fine.
    assert!(projector.project(Mat::<f64>::zeros(5, 1).as_ref()).is_ok());
}

#[test]
fn serde_round_trip() {
    let projector = Projector::new(RbfBasis::new(7, 0.3).unwrap(), 1e-4).unwrap();
    let text = serde_json::to_string(&projector).unwrap();
    let back: Projector = serde_json::from_str(&text).unwrap();
    assert_eq!(back.basis(), projector.basis());
    assert_eq!(back.ridge(), projector.ridge());
    assert!(
        serde_json::from_str::<Projector>(r#"{"basis":{"count":3,"width":1.0},"ridge":-1.0}"#)
            .is_err()
    );
    assert!(
        serde_json::from_str::<Projector>(r#"{"basis":{"count":0,"width":1.0},"ridge":1.0}"#)
            .is_err()
    );
}

/// A smooth shape: a few random low-frequency sinusoids plus a quadratic.
fn shape(coefficients: &[f64; 6], z: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    coefficients[0] * (tau * 0.5 * z).sin()
        + coefficients[1] * (tau * z).cos()
        + coefficients[2] * (tau * 1.5 * z + 0.3).sin()
        + coefficients[3] * z * z
        + coefficients[4] * z
        + coefficients[5]
}

/// Duration invariance tolerance: one shape sampled at `n` steps projects to weights within
/// `DURATION_TOLERANCE / n · Σ|coefficients|` of the weights of the same shape sampled densely
/// (2000 steps): 5 % of the amplitude at 40 steps, 0.5 % at 400. Exact invariance holds only
/// for shapes inside the span of the basis (see `reconstructs_known_weights`); otherwise the
/// uniform grid, which includes both end points, weights the ends by `O(1/n)`.
const DURATION_TOLERANCE: f64 = 2.0;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]
    #[test]
    fn projection_is_duration_invariant(
        coefficients in proptest::array::uniform6(-2.0f64..2.0),
        n in 40usize..=400,
    ) {
        let projector = Projector::default();
        let sample = |steps: usize| {
            Mat::from_fn(steps, 2, |t, d| {
                let z = t as f64 / (steps - 1) as f64;
                if d == 0 { shape(&coefficients, z) } else { shape(&coefficients, 1.0 - z) }
            })
        };
        let reference = projector.project(sample(2000).as_ref()).unwrap();
        let projected = projector.project(sample(n).as_ref()).unwrap();
        let amplitude: f64 = coefficients.iter().map(|c| c.abs()).sum();
        let difference = max_abs_diff(&projected, &reference);
        prop_assert!(
            difference <= DURATION_TOLERANCE / n as f64 * amplitude,
            "n = {}: difference {} (amplitude {})", n, difference, amplitude
        );
    }
}
