//! Conditioning on via points against dense Gaussian conditioning of the joint of `w` and the
//! observations.

mod common;

use common::{
    dense_step_features, gauss_solve, mat_to_rows, matmul_rows, random_promp, transpose_rows,
};
use faer::Mat;
use probseg_promp::{Basis, Error, Promp, ViaKind, ViaPoint};

fn diagonal(values: &[f64]) -> Mat<f64> {
    Mat::from_fn(values.len(), values.len(), |i, j| {
        if i == j { values[i] } else { 0.0 }
    })
}

/// Dense conditioning: joint `[w; y] ~ N([μ; Hᵀμ], [[Σ, ΣH], [HᵀΣ, HᵀΣH + Σ*]])`, then
/// `μ_{w|y} = μ + Σ_wy Σ_yy⁻¹ (y - μ_y)`, `Σ_{w|y} = Σ_ww - Σ_wy Σ_yy⁻¹ Σ_yw`, solved by
/// Gaussian elimination.
fn dense_condition(promp: &Promp, via: &[ViaPoint]) -> (Vec<f64>, Vec<Vec<f64>>) {
    let dims = promp.dims();
    let size = promp.mean().len();
    let m = via.len() * dims;
    // H: size × m, dense.
    let mut h = vec![vec![0.0; m]; size];
    for (k, point) in via.iter().enumerate() {
        let block = dense_step_features(
            promp.basis(),
            dims,
            point.phase(),
            point.kind() == ViaKind::Velocity,
        );
        for i in 0..size {
            for d in 0..dims {
                h[i][k * dims + d] = block[i][d];
            }
        }
    }
    let sigma = mat_to_rows(promp.covariance());
    let sigma_wy = matmul_rows(&sigma, &h);
    let mut sigma_yy = matmul_rows(&transpose_rows(&h), &sigma_wy);
    let mut residual = vec![vec![0.0]; m];
    for (k, point) in via.iter().enumerate() {
        for d in 0..dims {
            for e in 0..dims {
                sigma_yy[k * dims + d][k * dims + e] += point.covariance()[(d, e)];
            }
            let predicted: f64 = (0..size)
                .map(|i| h[i][k * dims + d] * promp.mean()[i])
                .sum();
            residual[k * dims + d][0] = point.value()[d] - predicted;
        }
    }
    let (solved, _, _) = gauss_solve(&sigma_yy, &residual);
    let shift = matmul_rows(&sigma_wy, &solved);
    let mean: Vec<f64> = (0..size).map(|i| promp.mean()[i] + shift[i][0]).collect();
    let (gain_t, _, _) = gauss_solve(&sigma_yy, &transpose_rows(&sigma_wy));
    let reduction = matmul_rows(&sigma_wy, &gain_t);
    let covariance = (0..size)
        .map(|i| (0..size).map(|j| sigma[i][j] - reduction[i][j]).collect())
        .collect();
    (mean, covariance)
}

#[test]
fn equals_dense_joint_conditioning() {
    let promp = random_promp(21, 3, 6);
    let via = vec![
        ViaPoint::position(0.0, vec![0.1, -0.2, 0.3], diagonal(&[1e-3, 2e-3, 1e-3])),
        ViaPoint::position(
            0.62,
            vec![1.0, 0.5, -1.0],
            Mat::from_fn(3, 3, |i, j| if i == j { 0.05 } else { 0.01 }),
        ),
        ViaPoint::velocity(1.0, vec![0.0, 2.0, -0.5], diagonal(&[0.1, 0.1, 0.1])),
    ];
    let conditioned = promp.condition(&via).unwrap();
    let (mean, covariance) = dense_condition(&promp, &via);
    for i in 0..mean.len() {
        assert!((conditioned.mean()[i] - mean[i]).abs() < 1e-8, "mean {i}");
        for j in 0..mean.len() {
            assert!((conditioned.covariance()[(i, j)] - covariance[i][j]).abs() < 1e-8);
        }
    }
    assert_eq!(conditioned.noise(), promp.noise());
    // Conditioning on them one at a time gives the same as all at once (independent Σ*).
    let mut sequential = promp.clone();
    for point in &via {
        sequential = sequential.condition(std::slice::from_ref(point)).unwrap();
    }
    for i in 0..mean.len() {
        assert!((sequential.mean()[i] - conditioned.mean()[i]).abs() < 1e-8);
    }
    // No via points: unchanged.
    assert_eq!(promp.condition(&[]).unwrap(), promp);
}

#[test]
fn conditioned_mean_passes_through_the_via_point_as_its_covariance_vanishes() {
    let promp = random_promp(22, 2, 8);
    let size = promp.basis().count();
    let mut phi = vec![0.0; size];
    let target = [0.7, -1.3];
    let mut previous_error = f64::INFINITY;
    for variance in [1e-2, 1e-4, 1e-6, 1e-8, 1e-10] {
        let via = [ViaPoint::position(
            0.37,
            target.to_vec(),
            diagonal(&[variance, variance]),
        )];
        let conditioned = promp.condition(&via).unwrap();
        promp.basis().eval(0.37, &mut phi);
        let error = (0..2)
            .map(|d| {
                let value: f64 = (0..size)
                    .map(|b| phi[b] * conditioned.mean()[d * size + b])
                    .sum();
                (value - target[d]).abs()
            })
            .fold(0.0, f64::max);
        assert!(error <= previous_error);
        previous_error = error;
    }
    assert!(previous_error < 1e-7, "{previous_error}");
    // A velocity via point with tiny covariance fixes the mean's derivative.
    let via = [ViaPoint::velocity(
        0.8,
        vec![3.0, -2.0],
        diagonal(&[1e-10, 1e-10]),
    )];
    let conditioned = promp.condition(&via).unwrap();
    promp.basis().deriv(0.8, &mut phi);
    for (d, expected) in [3.0, -2.0].iter().enumerate() {
        let value: f64 = (0..size)
            .map(|b| phi[b] * conditioned.mean()[d * size + b])
            .sum();
        assert!((value - expected).abs() < 1e-6);
    }
    // The conditioned primitive's own per-step variance at that phase is now tiny (only Σ_y).
    let n = 101; // phase 0.37 is step 37
    let position = [ViaPoint::position(
        0.37,
        target.to_vec(),
        diagonal(&[1e-10, 1e-10]),
    )];
    let covariances = promp
        .condition(&position)
        .unwrap()
        .step_covariances(n)
        .unwrap();
    for d in 0..2 {
        assert!((covariances[37][(d, d)] - promp.noise()[d]).abs() < 1e-8);
    }
}

#[test]
fn bad_via_points_are_typed_errors() {
    let promp = random_promp(23, 2, 4);
    let ok = diagonal(&[1e-2, 1e-2]);
    for phase in [-0.1, 1.1, f64::NAN] {
        let via = [
            ViaPoint::position(0.5, vec![0.0, 0.0], ok.clone()),
            ViaPoint::position(phase, vec![0.0, 0.0], ok.clone()),
        ];
        assert!(matches!(
            promp.condition(&via),
            Err(Error::InvalidPhase { index: 1, .. })
        ));
    }
    let wrong_len = [ViaPoint::position(0.5, vec![0.0], ok.clone())];
    assert!(matches!(
        promp.condition(&wrong_len),
        Err(Error::DimensionMismatch { .. })
    ));
    let nan_value = [ViaPoint::position(0.5, vec![0.0, f64::NAN], ok.clone())];
    assert!(matches!(
        promp.condition(&nan_value),
        Err(Error::NonFinite { .. })
    ));
    let wrong_cov = [ViaPoint::position(0.5, vec![0.0, 0.0], diagonal(&[1.0]))];
    assert!(matches!(
        promp.condition(&wrong_cov),
        Err(Error::DimensionMismatch { .. })
    ));
    let indefinite = Mat::from_fn(2, 2, |i, j| if i == j { 1.0 } else { 2.0 });
    let via = [
        ViaPoint::position(0.5, vec![0.0, 0.0], ok.clone()),
        ViaPoint::velocity(0.5, vec![0.0, 0.0], indefinite),
    ];
    assert!(matches!(
        promp.condition(&via),
        Err(Error::NotPositiveDefinite { index: Some(1), .. })
    ));
    let asymmetric = Mat::from_fn(2, 2, |i, j| {
        if i == j {
            1.0
        } else if i < j {
            0.5
        } else {
            0.0
        }
    });
    let via = [ViaPoint::position(0.5, vec![0.0, 0.0], asymmetric)];
    assert!(matches!(
        promp.condition(&via),
        Err(Error::NotPositiveDefinite { index: Some(0), .. })
    ));
    let zero = [ViaPoint::position(
        0.5,
        vec![0.0, 0.0],
        diagonal(&[0.0, 0.0]),
    )];
    assert!(matches!(
        promp.condition(&zero),
        Err(Error::NotPositiveDefinite { .. })
    ));
}

#[test]
fn scale_covariance_scales_sigma_only() {
    let promp = random_promp(24, 2, 5);
    let scaled = promp.scale_covariance(4.0).unwrap();
    let size = promp.mean().len();
    for i in 0..size {
        for j in 0..size {
            assert!((scaled.covariance()[(i, j)] - 4.0 * promp.covariance()[(i, j)]).abs() < 1e-12);
            let product: f64 = (0..size)
                .map(|k| {
                    scaled.covariance_cholesky()[(i, k)] * scaled.covariance_cholesky()[(j, k)]
                })
                .sum();
            assert!((product - scaled.covariance()[(i, j)]).abs() < 1e-10);
        }
    }
    assert_eq!(scaled.mean(), promp.mean());
    assert_eq!(scaled.noise(), promp.noise());
    for factor in [0.0, -1.0, f64::NAN, f64::INFINITY] {
        assert!(
            matches!(
                promp.scale_covariance(factor),
                Err(Error::InvalidParameter { .. })
            ),
            "{factor}"
        );
    }
    let huge = promp.scale_covariance(1e200).unwrap();
    assert!(matches!(
        huge.scale_covariance(1e200),
        Err(Error::InvalidParameter { .. })
    ));
}

/// A primitive fitted from few segments in many dimensions, conditioned almost exactly on a
/// start position and velocity (what sequencing does at every junction), stays a valid ProMP and
/// passes through the via point.
#[test]
fn near_exact_conditioning_of_a_rank_deficient_primitive_succeeds() {
    use rand::SeedableRng;
    use rand_distr::{Distribution, Normal};
    let (dims, count) = (12, 8);
    let basis = probseg_promp::RbfBasis::new(count, 1.0).unwrap();
    let mut rng = rand::rngs::StdRng::seed_from_u64(3);
    let normal = Normal::new(0.0, 1.0).unwrap();
    // Five weight samples in 96 dimensions: the sample covariance has rank 4.
    let weights = Mat::from_fn(5, dims * count, |_, _| normal.sample(&mut rng));
    let options = probseg_promp::FitOptions::new(dims)
        .regularization(1e-9)
        .noise(vec![1e-4; dims]);
    let primitive = Promp::fit(basis, dims, weights.as_ref(), &[1.0; 5], &options).unwrap();
    let tight = diagonal(&[1e-14; 12]);
    let start: Vec<f64> = (0..dims).map(|d| d as f64 * 0.1).collect();
    let via = [
        ViaPoint::position(0.0, start.clone(), tight.clone()),
        ViaPoint::velocity(0.0, vec![0.5; dims], tight),
    ];
    let conditioned = primitive
        .condition(&via)
        .expect("conditioning keeps a valid primitive");
    let mean = conditioned.mean_trajectory(50).unwrap();
    // Most of the 24 constraints lie where the prior has only the regularisation's variance
    // (1e-9), so Σ* = 1e-14 pulls the mean to within about 1e-5 of the residual, not exactly.
    for d in 0..dims {
        assert!(
            (mean[(0, d)] - start[d]).abs() < 1e-4,
            "dimension {d}: {} vs {}",
            mean[(0, d)],
            start[d]
        );
    }
}
