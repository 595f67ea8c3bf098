//! Independent dense reference computations shared by the integration tests. Nothing here
//! uses the crate's own linear algebra: plain loops and Gaussian elimination with partial
//! pivoting.
#![allow(dead_code)]

use faer::Mat;
use probseg_promp::{Basis, Promp, RbfBasis};
use rand::SeedableRng;
use rand::rngs::StdRng;
use rand_distr::{Distribution, StandardNormal};

/// Solves `a x = b` (square, dense, row-major `Vec<Vec<_>>`) by Gaussian elimination with
/// partial pivoting; returns `(x, ln |det a|, sign det a)`.
pub fn gauss_solve(a: &[Vec<f64>], b: &[Vec<f64>]) -> (Vec<Vec<f64>>, f64, f64) {
    let n = a.len();
    let m = b[0].len();
    let mut a: Vec<Vec<f64>> = a.to_vec();
    let mut b: Vec<Vec<f64>> = b.to_vec();
    let mut log_det = 0.0;
    let mut sign = 1.0;
    for col in 0..n {
        let pivot = (col..n)
            .max_by(|&i, &j| a[i][col].abs().partial_cmp(&a[j][col].abs()).unwrap())
            .unwrap();
        if pivot != col {
            a.swap(pivot, col);
            b.swap(pivot, col);
            sign = -sign;
        }
        let p = a[col][col];
        assert!(p != 0.0, "singular");
        log_det += p.abs().ln();
        if p < 0.0 {
            sign = -sign;
        }
        for row in (col + 1)..n {
            let factor = a[row][col] / p;
            for k in col..n {
                a[row][k] -= factor * a[col][k];
            }
            for k in 0..m {
                b[row][k] -= factor * b[col][k];
            }
        }
    }
    let mut x = vec![vec![0.0; m]; n];
    for k in 0..m {
        for row in (0..n).rev() {
            let mut value = b[row][k];
            for j in (row + 1)..n {
                value -= a[row][j] * x[j][k];
            }
            x[row][k] = value / a[row][row];
        }
    }
    (x, log_det, sign)
}

/// Naive `ln N(x | mean, cov)` with Gaussian elimination.
pub fn naive_log_density(x: &[f64], mean: &[f64], cov: &[Vec<f64>]) -> f64 {
    let d = x.len();
    let r: Vec<Vec<f64>> = (0..d).map(|i| vec![x[i] - mean[i]]).collect();
    let (solved, log_det, sign) = gauss_solve(cov, &r);
    assert!(sign > 0.0);
    let quad: f64 = (0..d).map(|i| r[i][0] * solved[i][0]).sum();
    -0.5 * (d as f64 * (2.0 * std::f64::consts::PI).ln() + log_det + quad)
}

pub fn mat_to_rows(m: faer::MatRef<'_, f64>) -> Vec<Vec<f64>> {
    (0..m.nrows())
        .map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect())
        .collect()
}

pub fn matmul_rows(a: &[Vec<f64>], b: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let (n, k, m) = (a.len(), b.len(), b[0].len());
    (0..n)
        .map(|i| {
            (0..m)
                .map(|j| (0..k).map(|l| a[i][l] * b[l][j]).sum())
                .collect()
        })
        .collect()
}

pub fn transpose_rows(a: &[Vec<f64>]) -> Vec<Vec<f64>> {
    (0..a[0].len())
        .map(|j| (0..a.len()).map(|i| a[i][j]).collect())
        .collect()
}

/// Dense `Φ_t` (`D·B × D`) at phase `z`: block diagonal `I_D ⊗ φ(z)`.
pub fn dense_step_features(
    basis: &RbfBasis,
    dims: usize,
    z: f64,
    derivative: bool,
) -> Vec<Vec<f64>> {
    let size = basis.count();
    let mut phi = vec![0.0; size];
    if derivative {
        basis.deriv(z, &mut phi);
    } else {
        basis.eval(z, &mut phi);
    }
    let mut out = vec![vec![0.0; dims]; dims * size];
    for d in 0..dims {
        for b in 0..size {
            out[d * size + b][d] = phi[b];
        }
    }
    out
}

/// A random symmetric positive definite matrix `A Aᵀ / k + shift I`.
pub fn random_spd(rng: &mut StdRng, size: usize, shift: f64) -> Mat<f64> {
    let a = Mat::<f64>::from_fn(size, size, |_, _| StandardNormal.sample(rng));
    Mat::from_fn(size, size, |i, j| {
        (0..size).map(|k| a[(i, k)] * a[(j, k)]).sum::<f64>() / size as f64
            + if i == j { shift } else { 0.0 }
    })
}

/// A random primitive with `dims` dimensions and `count` basis functions.
pub fn random_promp(seed: u64, dims: usize, count: usize) -> Promp {
    random_promp_of_width(seed, dims, count, 0.5)
}

/// [`random_promp`] over a basis of `count` functions of `width` (in centre spacings).
pub fn random_promp_of_width(seed: u64, dims: usize, count: usize, width: f64) -> Promp {
    let mut rng = StdRng::seed_from_u64(seed);
    let basis = RbfBasis::new(count, width).unwrap();
    let size = dims * count;
    let mean: Vec<f64> = (0..size).map(|_| StandardNormal.sample(&mut rng)).collect();
    let covariance = random_spd(&mut rng, size, 0.05);
    let noise: Vec<f64> = (0..dims).map(|d| 0.01 * (1.0 + d as f64)).collect();
    Promp::new(basis, dims, mean, covariance, noise).unwrap()
}

pub fn max_abs_diff(a: &[f64], b: &[f64]) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

/// Dense per-step mean `Φ_tᵀ μ` and covariance `Φ_tᵀ Σ Φ_t + Σ_y`, with `Φ_t = I_D ⊗ φ(z)`.
pub fn dense_marginal(promp: &Promp, z: f64) -> (Vec<f64>, Vec<Vec<f64>>) {
    let dims = promp.dims();
    let features = dense_step_features(promp.basis(), dims, z, false);
    let features_t = transpose_rows(&features);
    let mean_column: Vec<Vec<f64>> = promp.mean().iter().map(|m| vec![*m]).collect();
    let mean: Vec<f64> = matmul_rows(&features_t, &mean_column)
        .iter()
        .map(|r| r[0])
        .collect();
    let sigma = mat_to_rows(promp.covariance());
    let mut cov = matmul_rows(&matmul_rows(&features_t, &sigma), &features);
    for d in 0..dims {
        cov[d][d] += promp.noise()[d];
    }
    (mean, cov)
}
