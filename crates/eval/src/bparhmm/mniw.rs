//! Matrix-normal inverse-Wishart (MNIW) prior of the vector autoregressive emissions
//! (Fox et al. 2014, Sec. 3.2 and Supplement): `Σ ~ IW(ν, S)`, `A | Σ ~ MN(M, Σ, K⁻¹)`, and the
//! emission `y_t = A ỹ_t + e_t`, `e_t ~ N(0, Σ)`, `ỹ_t = [y_{t−1}; …; y_{t−r}]`.
//!
//! All matrices are row-major flat buffers; `d = D` (observation dimension) and
//! `m = D·r` (regressor dimension). Every determinant is a Cholesky log-determinant.

use mixture::ln_multivariate_gamma;
use promp::linalg::{cholesky_in_place, half_log_det, solve_lower, solve_lower_transpose};
use rand::{Rng, RngExt};
use rand_distr::{Distribution, Gamma, StandardNormal};

const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Sufficient statistics of the regression pairs `(ỹ_t, y_t)` assigned to one behaviour.
#[derive(Clone, Debug)]
pub(crate) struct Stats {
    pub(crate) d: usize,
    pub(crate) m: usize,
    /// Number of pairs.
    pub(crate) count: f64,
    /// `Σ ỹ ỹᵀ` (`m × m`).
    pub(crate) sxx: Vec<f64>,
    /// `Σ y ỹᵀ` (`d × m`).
    pub(crate) syx: Vec<f64>,
    /// `Σ y yᵀ` (`d × d`).
    pub(crate) syy: Vec<f64>,
}

impl Stats {
    pub(crate) fn new(d: usize, m: usize) -> Self {
        Stats {
            d,
            m,
            count: 0.0,
            sxx: vec![0.0; m * m],
            syx: vec![0.0; d * m],
            syy: vec![0.0; d * d],
        }
    }

    /// Adds one pair (`x` = regressor `ỹ_t`, `y` = observation `y_t`); only the lower
    /// triangles of the symmetric blocks are accumulated.
    pub(crate) fn add(&mut self, x: &[f64], y: &[f64]) {
        let (d, m) = (self.d, self.m);
        self.count += 1.0;
        for i in 0..m {
            let xi = x[i];
            let row = &mut self.sxx[i * m..i * m + i + 1];
            for (entry, &xj) in row.iter_mut().zip(&x[..=i]) {
                *entry += xi * xj;
            }
        }
        for i in 0..d {
            let yi = y[i];
            let row = &mut self.syx[i * m..(i + 1) * m];
            for (entry, &xj) in row.iter_mut().zip(x) {
                *entry += yi * xj;
            }
            let row = &mut self.syy[i * d..i * d + i + 1];
            for (entry, &yj) in row.iter_mut().zip(&y[..=i]) {
                *entry += yi * yj;
            }
        }
    }
}

/// One behaviour's emission parameters `θ = (A, Σ)`, with `Σ` held by its Cholesky factor.
#[derive(Clone, Debug)]
pub(crate) struct Emission {
    pub(crate) d: usize,
    pub(crate) m: usize,
    /// Autoregressive matrix `A` (`d × m`).
    pub(crate) a: Vec<f64>,
    /// Lower Cholesky factor of the noise covariance `Σ`.
    pub(crate) sigma_chol: Vec<f64>,
    /// `−½ ln|Σ| − D/2 ln 2π`.
    log_normaliser: f64,
}

impl Emission {
    /// From `A` and the Cholesky factor of `Σ`.
    pub(crate) fn new(d: usize, m: usize, a: Vec<f64>, sigma_chol: Vec<f64>) -> Self {
        let log_normaliser = -half_log_det(&sigma_chol, d) - 0.5 * d as f64 * LN_2PI;
        Emission {
            d,
            m,
            a,
            sigma_chol,
            log_normaliser,
        }
    }

    /// `ln N(y | A x, Σ)`; `residual` is a scratch buffer of length `d` (the per-step
    /// reference for [`Emission::log_likelihood_series`]).
    #[cfg(test)]
    pub(crate) fn log_likelihood(&self, x: &[f64], y: &[f64], residual: &mut [f64]) -> f64 {
        let (d, m) = (self.d, self.m);
        for i in 0..d {
            let row = &self.a[i * m..(i + 1) * m];
            let prediction: f64 = row.iter().zip(x).map(|(a, x)| a * x).sum();
            residual[i] = y[i] - prediction;
        }
        // Forward substitution L u = e, accumulating |u|².
        let mut squared = 0.0;
        for i in 0..d {
            let mut value = residual[i];
            for k in 0..i {
                value -= self.sigma_chol[i * d + k] * residual[k];
            }
            value /= self.sigma_chol[i * d + i];
            residual[i] = value;
            squared += value * value;
        }
        self.log_normaliser - 0.5 * squared
    }
}

impl Emission {
    /// `ln N(y_t | A x_t, Σ)` for a whole sequence stored by columns: `xt` is `m × steps`
    /// (regressor `j` of every step contiguous), `yt` is `d × steps`. Same arithmetic as
    /// [`Emission::log_likelihood`] arranged over contiguous time series so that it
    /// vectorises. `residual` is scratch (`d × steps`); the result is written to `out`.
    pub(crate) fn log_likelihood_series(
        &self,
        xt: &[f64],
        yt: &[f64],
        steps: usize,
        residual: &mut Vec<f64>,
        out: &mut Vec<f64>,
    ) {
        let (d, m) = (self.d, self.m);
        residual.clear();
        residual.extend_from_slice(&yt[..d * steps]);
        for i in 0..d {
            let row = &mut residual[i * steps..(i + 1) * steps];
            for j in 0..m {
                let coefficient = self.a[i * m + j];
                let regressor = &xt[j * steps..(j + 1) * steps];
                for (r, x) in row.iter_mut().zip(regressor) {
                    *r -= coefficient * x;
                }
            }
        }
        // Forward substitution L U = E row block by row block.
        for i in 0..d {
            let (done, rest) = residual.split_at_mut(i * steps);
            let row = &mut rest[..steps];
            for k in 0..i {
                let factor = self.sigma_chol[i * d + k];
                let solved = &done[k * steps..(k + 1) * steps];
                for (r, u) in row.iter_mut().zip(solved) {
                    *r -= factor * u;
                }
            }
            let inverse = 1.0 / self.sigma_chol[i * d + i];
            row.iter_mut().for_each(|r| *r *= inverse);
        }
        out.clear();
        out.resize(steps, self.log_normaliser);
        for i in 0..d {
            let row = &residual[i * steps..(i + 1) * steps];
            for (o, u) in out.iter_mut().zip(row) {
                *o -= 0.5 * u * u;
            }
        }
    }
}

/// MNIW distribution `Σ ~ IW(ν, S)`, `A | Σ ~ MN(M, Σ, K⁻¹)` (row covariance `Σ`, column
/// covariance `K⁻¹`), used both as the prior and as posteriors.
#[derive(Clone, Debug)]
pub(crate) struct Mniw {
    pub(crate) d: usize,
    pub(crate) m: usize,
    /// Degrees of freedom `ν`.
    pub(crate) nu: f64,
    /// Lower Cholesky factor of the scale `S` (`d × d`).
    pub(crate) scale_chol: Vec<f64>,
    /// Mean `M` (`d × m`).
    pub(crate) mean: Vec<f64>,
    /// Column precision `K` (`m × m`, full symmetric).
    pub(crate) precision: Vec<f64>,
    /// Lower Cholesky factor of `K`.
    pub(crate) precision_chol: Vec<f64>,
    /// `S` itself (full symmetric), kept for posterior updates.
    pub(crate) scale: Vec<f64>,
}

impl Mniw {
    /// Builds the distribution; `None` when `S` or `K` is not positive definite or `ν ≤ D − 1`.
    pub(crate) fn new(
        d: usize,
        m: usize,
        nu: f64,
        scale: Vec<f64>,
        mean: Vec<f64>,
        precision: Vec<f64>,
    ) -> Option<Self> {
        if nu.is_nan() || nu <= d as f64 - 1.0 || nu.is_infinite() {
            return None;
        }
        let mut scale_chol = scale.clone();
        let mut precision_chol = precision.clone();
        if !cholesky_in_place(&mut scale_chol, d) || !cholesky_in_place(&mut precision_chol, m) {
            return None;
        }
        Some(Mniw {
            d,
            m,
            nu,
            scale_chol,
            mean,
            precision,
            precision_chol,
            scale,
        })
    }

    /// Conjugate posterior given the pairs summarised by `stats`:
    /// `K_n = XXᵀ + K`, `M_n = (YXᵀ + MK) K_n⁻¹`, `ν_n = ν + n`,
    /// `S_n = S + YYᵀ + MKMᵀ − M_n K_n M_nᵀ` (Fox et al. 2014, Supplement).
    pub(crate) fn posterior(&self, stats: &Stats) -> Option<Mniw> {
        let (d, m) = (self.d, self.m);
        // K_n (full symmetric from the accumulated lower triangle).
        let mut precision = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..=i {
                let value = stats.sxx[i * m + j] + self.precision[i * m + j];
                precision[i * m + j] = value;
                precision[j * m + i] = value;
            }
        }
        let mut precision_chol = precision.clone();
        if !cholesky_in_place(&mut precision_chol, m) {
            return None;
        }
        // MK (d × m) and S_yx = YXᵀ + MK.
        let mut mk = vec![0.0; d * m];
        for i in 0..d {
            for j in 0..m {
                mk[i * m + j] = (0..m)
                    .map(|k| self.mean[i * m + k] * self.precision[k * m + j])
                    .sum();
            }
        }
        // W = L_n⁻¹ S_yxᵀ (m × d).
        let mut w = vec![0.0; m * d];
        for j in 0..m {
            for i in 0..d {
                w[j * d + i] = stats.syx[i * m + j] + mk[i * m + j];
            }
        }
        solve_lower(&precision_chol, m, &mut w, d);
        // S_n = S + YYᵀ + MKMᵀ − WᵀW.
        let mut scale = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..=i {
                let yy = stats.syy[i * d + j];
                let mkm: f64 = (0..m).map(|k| mk[i * m + k] * self.mean[j * m + k]).sum();
                let wtw: f64 = (0..m).map(|k| w[k * d + i] * w[k * d + j]).sum();
                let value = self.scale[i * d + j] + yy + mkm - wtw;
                scale[i * d + j] = value;
                scale[j * d + i] = value;
            }
        }
        // M_nᵀ = L_n⁻ᵀ W (m × d).
        solve_lower_transpose(&precision_chol, m, &mut w, d);
        let mut mean = vec![0.0; d * m];
        for i in 0..d {
            for j in 0..m {
                mean[i * m + j] = w[j * d + i];
            }
        }
        let mut scale_chol = scale.clone();
        if !cholesky_in_place(&mut scale_chol, d) {
            return None;
        }
        Some(Mniw {
            d,
            m,
            nu: self.nu + stats.count,
            scale_chol,
            mean,
            precision,
            precision_chol,
            scale,
        })
    }

    /// `ln p(Y | X)` with `θ` integrated out, from this prior and its `posterior` after `count`
    /// pairs: `−nD/2 ln π + ln Γ_D(ν_n/2) − ln Γ_D(ν/2) + ν/2 ln|S| − ν_n/2 ln|S_n|
    /// + D/2 (ln|K| − ln|K_n|)`.
    pub(crate) fn log_marginal(&self, posterior: &Mniw, count: f64) -> f64 {
        let (d, m) = (self.d, self.m);
        let d_f = d as f64;
        -0.5 * count * d_f * std::f64::consts::PI.ln()
            + ln_multivariate_gamma(posterior.nu / 2.0, d)
            - ln_multivariate_gamma(self.nu / 2.0, d)
            + self.nu * half_log_det(&self.scale_chol, d)
            - posterior.nu * half_log_det(&posterior.scale_chol, d)
            + d_f
                * (half_log_det(&self.precision_chol, m)
                    - half_log_det(&posterior.precision_chol, m))
    }

    /// Log density of `θ = (A, Σ)`: `ln IW(Σ; ν, S) + ln MN(A; M, Σ, K⁻¹)`.
    pub(crate) fn log_density(&self, theta: &Emission) -> f64 {
        let (d, m) = (self.d, self.m);
        let d_f = d as f64;
        let m_f = m as f64;
        let half_log_det_sigma = half_log_det(&theta.sigma_chol, d);
        // tr(Σ⁻¹ S) = ‖L_Σ⁻¹ L_S‖²_F.
        let mut buffer = self.scale_chol.clone();
        solve_lower(&theta.sigma_chol, d, &mut buffer, d);
        let trace_scale: f64 = buffer.iter().map(|v| v * v).sum();
        let log_iw = self.nu * half_log_det(&self.scale_chol, d)
            - 0.5 * self.nu * d_f * std::f64::consts::LN_2
            - ln_multivariate_gamma(self.nu / 2.0, d)
            - (self.nu + d_f + 1.0) * half_log_det_sigma
            - 0.5 * trace_scale;
        // tr(Σ⁻¹ (A − M) K (A − M)ᵀ) = ‖L_Σ⁻¹ (A − M) L_K‖²_F.
        let mut product = vec![0.0; d * m];
        for i in 0..d {
            for j in 0..m {
                product[i * m + j] = (j..m)
                    .map(|k| {
                        (theta.a[i * m + k] - self.mean[i * m + k]) * self.precision_chol[k * m + j]
                    })
                    .sum();
            }
        }
        solve_lower(&theta.sigma_chol, d, &mut product, m);
        let trace_mean: f64 = product.iter().map(|v| v * v).sum();
        let log_mn = -0.5 * d_f * m_f * LN_2PI + d_f * half_log_det(&self.precision_chol, m)
            - m_f * half_log_det_sigma
            - 0.5 * trace_mean;
        log_iw + log_mn
    }

    /// Draws `θ = (A, Σ)`: Bartlett decomposition for `Σ⁻¹ ~ W(ν, S⁻¹)`, i.e.
    /// `Σ = (L_S B⁻ᵀ)(L_S B⁻ᵀ)ᵀ`, then `A = M + L_Σ G L_K⁻¹` with `G` standard normal.
    pub(crate) fn sample<R: Rng + ?Sized>(&self, rng: &mut R) -> Emission {
        let (d, m) = (self.d, self.m);
        let mut bartlett = vec![0.0; d * d];
        for i in 0..d {
            let shape = (self.nu - i as f64) / 2.0;
            let chi_square = Gamma::new(shape, 2.0)
                .map(|g| g.sample(rng))
                .unwrap_or(f64::MIN_POSITIVE);
            bartlett[i * d + i] = chi_square.max(f64::MIN_POSITIVE).sqrt();
            for j in 0..i {
                bartlett[i * d + j] = rng.sample(StandardNormal);
            }
        }
        // X = B⁻¹ L_Sᵀ (d × d); Σ = Xᵀ X.
        let mut x = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                x[i * d + j] = self.scale_chol[j * d + i];
            }
        }
        solve_lower(&bartlett, d, &mut x, d);
        let mut sigma = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..=i {
                let value: f64 = (0..d).map(|k| x[k * d + i] * x[k * d + j]).sum();
                sigma[i * d + j] = value;
                sigma[j * d + i] = value;
            }
        }
        let mut sigma_chol = sigma;
        if !cholesky_in_place(&mut sigma_chol, d) {
            // Only reachable through floating-point breakdown: fall back to the scale's factor.
            sigma_chol = self.scale_chol.clone();
        }
        // Hᵀ = L_K⁻ᵀ Gᵀ (m × d).
        let mut h = vec![0.0; m * d];
        for value in h.iter_mut() {
            *value = rng.sample(StandardNormal);
        }
        solve_lower_transpose(&self.precision_chol, m, &mut h, d);
        let mut a = self.mean.clone();
        for i in 0..d {
            for j in 0..m {
                let noise: f64 = (0..=i).map(|k| sigma_chol[i * d + k] * h[j * d + k]).sum();
                a[i * m + j] += noise;
            }
        }
        Emission::new(d, m, a, sigma_chol)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::{DenseSolveCore, Solve};
    use faer::{Mat, Side};
    use rand::SeedableRng;
    use rand::rngs::StdRng;

    /// A random prior and data set of dimension `d`, order `r`.
    fn problem(d: usize, r: usize, n: usize, seed: u64) -> (Mniw, Vec<Vec<f64>>, Vec<Vec<f64>>) {
        let m = d * r;
        let mut rng = StdRng::seed_from_u64(seed);
        let mut scale = vec![0.0; d * d];
        for i in 0..d {
            for j in 0..d {
                scale[i * d + j] = if i == j { 0.5 + i as f64 * 0.1 } else { 0.05 };
            }
        }
        let mut precision = vec![0.0; m * m];
        for i in 0..m {
            for j in 0..m {
                precision[i * m + j] = if i == j { 2.0 + i as f64 } else { 0.3 };
            }
        }
        let mean: Vec<f64> = (0..d * m).map(|k| 0.1 * k as f64 - 0.2).collect();
        let prior = Mniw::new(d, m, d as f64 + 2.5, scale, mean, precision).unwrap();
        let xs: Vec<Vec<f64>> = (0..n)
            .map(|_| {
                (0..m)
                    .map(|_| rng.sample::<f64, _>(StandardNormal))
                    .collect()
            })
            .collect();
        let ys: Vec<Vec<f64>> = xs
            .iter()
            .map(|x| {
                (0..d)
                    .map(|i| 0.7 * x[i % m] + 0.3 * rng.sample::<f64, _>(StandardNormal))
                    .collect()
            })
            .collect();
        (prior, xs, ys)
    }

    fn to_mat(values: &[f64], rows: usize, cols: usize) -> Mat<f64> {
        Mat::from_fn(rows, cols, |i, j| values[i * cols + j])
    }

    fn ln_det(a: &Mat<f64>) -> f64 {
        a.determinant().ln()
    }

    /// Direct evaluation of the posterior and the log marginal with faer, explicit inverses
    /// and determinants (the textbook formulas, Fox 2009 thesis App. F).
    fn direct(prior: &Mniw, xs: &[Vec<f64>], ys: &[Vec<f64>]) -> (Mat<f64>, Mat<f64>, f64) {
        let (d, m, n) = (prior.d, prior.m, xs.len());
        let x = Mat::from_fn(m, n, |i, t| xs[t][i]);
        let y = Mat::from_fn(d, n, |i, t| ys[t][i]);
        let k0 = to_mat(&prior.precision, m, m);
        let s0 = to_mat(&prior.scale, d, d);
        let m0 = to_mat(&prior.mean, d, m);
        let sxx = &x * x.transpose() + &k0;
        let syx = &y * x.transpose() + &m0 * &k0;
        let syy = &y * y.transpose() + &m0 * &k0 * m0.transpose();
        let sxx_inverse = sxx.llt(Side::Lower).unwrap().inverse();
        let mean = &syx * &sxx_inverse;
        let s_n = &s0 + &syy - &syx * &sxx_inverse * syx.transpose();
        let nu_n = prior.nu + n as f64;
        let d_f = d as f64;
        let log_marginal = -(n as f64) * d_f / 2.0 * std::f64::consts::PI.ln()
            + ln_multivariate_gamma(nu_n / 2.0, d)
            - ln_multivariate_gamma(prior.nu / 2.0, d)
            + prior.nu / 2.0 * ln_det(&s0)
            - nu_n / 2.0 * ln_det(&s_n)
            + d_f / 2.0 * (ln_det(&k0) - ln_det(&sxx));
        (mean, s_n, log_marginal)
    }

    fn stats_of(prior: &Mniw, xs: &[Vec<f64>], ys: &[Vec<f64>]) -> Stats {
        let mut stats = Stats::new(prior.d, prior.m);
        for (x, y) in xs.iter().zip(ys) {
            stats.add(x, y);
        }
        stats
    }

    #[test]
    fn posterior_and_marginal_match_direct_formulas() {
        for &(d, r) in &[(1, 1), (2, 1), (2, 2), (3, 2)] {
            let (prior, xs, ys) = problem(d, r, 37, 11 + d as u64);
            let stats = stats_of(&prior, &xs, &ys);
            let posterior = prior.posterior(&stats).unwrap();
            let (mean, s_n, log_marginal) = direct(&prior, &xs, &ys);
            let m = d * r;
            for i in 0..d {
                for j in 0..m {
                    assert!((posterior.mean[i * m + j] - mean[(i, j)]).abs() < 1e-10);
                }
                for j in 0..d {
                    assert!((posterior.scale[i * d + j] - s_n[(i, j)]).abs() < 1e-9);
                }
            }
            assert_eq!(posterior.nu, prior.nu + 37.0);
            let ours = prior.log_marginal(&posterior, stats.count);
            assert!(
                (ours - log_marginal).abs() < 1e-8,
                "d={d} r={r}: {ours} vs {log_marginal}"
            );
        }
    }

    /// D = 1, r = 1: integrate `a` analytically (Gaussian) and σ² numerically against the
    /// inverse-gamma `IG(ν/2, S/2)` — an independent route to `p(y | x)`.
    #[test]
    fn scalar_marginal_matches_numerical_integration() {
        let (prior, xs, ys) = problem(1, 1, 12, 5);
        let stats = stats_of(&prior, &xs, &ys);
        let posterior = prior.posterior(&stats).unwrap();
        let ours = prior.log_marginal(&posterior, stats.count);
        let (nu, s, k, m0) = (prior.nu, prior.scale[0], prior.precision[0], prior.mean[0]);
        let n = xs.len();
        // y | σ² ~ N(m0 x, σ² (I + x xᵀ / k)).
        let x = Mat::from_fn(n, 1, |t, _| xs[t][0]);
        let covariance_unit = Mat::<f64>::identity(n, n) + &x * x.transpose() * (1.0 / k);
        let residual = Mat::from_fn(n, 1, |t, _| ys[t][0] - m0 * xs[t][0]);
        let llt = covariance_unit.llt(Side::Lower).unwrap();
        let quadratic = (residual.transpose() * llt.solve(&residual))[(0, 0)];
        let log_det_unit = ln_det(&covariance_unit);
        let log_integrand = |log_sigma2: f64| {
            let sigma2 = log_sigma2.exp();
            let log_lik = -0.5 * n as f64 * (2.0 * std::f64::consts::PI * sigma2).ln()
                - 0.5 * log_det_unit
                - 0.5 * quadratic / sigma2;
            let (shape, rate) = (nu / 2.0, s / 2.0);
            let log_ig = shape * rate.ln()
                - statrs::function::gamma::ln_gamma(shape)
                - (shape + 1.0) * sigma2.ln()
                - rate / sigma2;
            log_lik + log_ig + log_sigma2 // Jacobian of σ² = e^u
        };
        // Trapezoid in u = ln σ² over a wide range, in log space.
        let (lo, hi, steps) = (-15.0f64, 10.0f64, 200_000);
        let h = (hi - lo) / steps as f64;
        let values: Vec<f64> = (0..=steps)
            .map(|i| log_integrand(lo + i as f64 * h))
            .collect();
        let peak = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let sum: f64 = values
            .iter()
            .enumerate()
            .map(|(i, v)| {
                let w = if i == 0 || i == steps { 0.5 } else { 1.0 };
                w * (v - peak).exp()
            })
            .sum();
        let numeric = peak + (sum * h).ln();
        assert!((ours - numeric).abs() < 1e-6, "{ours} vs {numeric}");
    }

    /// Candidate's formula: for any θ, ln p(Y) = Σ ln N(y_t | θ) + ln p(θ) − ln p(θ | Y);
    /// ties the marginal, both densities, the posterior and the emission likelihood together.
    #[test]
    fn candidate_formula_holds_for_arbitrary_parameters() {
        for &(d, r) in &[(1, 1), (2, 2), (3, 1)] {
            let (prior, xs, ys) = problem(d, r, 25, 3 + r as u64);
            let stats = stats_of(&prior, &xs, &ys);
            let posterior = prior.posterior(&stats).unwrap();
            let log_marginal = prior.log_marginal(&posterior, stats.count);
            let mut rng = StdRng::seed_from_u64(9);
            let mut residual = vec![0.0; d];
            for _ in 0..5 {
                let theta = prior.sample(&mut rng);
                let log_lik: f64 = xs
                    .iter()
                    .zip(&ys)
                    .map(|(x, y)| theta.log_likelihood(x, y, &mut residual))
                    .sum();
                let candidate = log_lik + prior.log_density(&theta) - posterior.log_density(&theta);
                assert!((candidate - log_marginal).abs() < 1e-8);
            }
        }
    }

    #[test]
    fn emission_log_likelihood_matches_dense_gaussian() {
        let (prior, xs, ys) = problem(3, 2, 4, 8);
        let mut rng = StdRng::seed_from_u64(1);
        let theta = prior.sample(&mut rng);
        let (d, m) = (3, 6);
        let l = to_mat(&theta.sigma_chol, d, d);
        let sigma = &l * l.transpose();
        let sigma_inverse = sigma.llt(Side::Lower).unwrap().inverse();
        let a = to_mat(&theta.a, d, m);
        for (x, y) in xs.iter().zip(&ys) {
            let xv = Mat::from_fn(m, 1, |i, _| x[i]);
            let e = Mat::from_fn(d, 1, |i, _| y[i]) - &a * &xv;
            let expected = -0.5 * (d as f64) * LN_2PI
                - 0.5 * ln_det(&sigma)
                - 0.5 * (e.transpose() * &sigma_inverse * &e)[(0, 0)];
            let mut residual = vec![0.0; d];
            assert!((theta.log_likelihood(x, y, &mut residual) - expected).abs() < 1e-10);
        }
        let steps = xs.len();
        let xt: Vec<f64> = (0..m).flat_map(|j| xs.iter().map(move |x| x[j])).collect();
        let yt: Vec<f64> = (0..d).flat_map(|i| ys.iter().map(move |y| y[i])).collect();
        let (mut scratch, mut series) = (Vec::new(), Vec::new());
        theta.log_likelihood_series(&xt, &yt, steps, &mut scratch, &mut series);
        let mut residual = vec![0.0; d];
        for (t, (x, y)) in xs.iter().zip(&ys).enumerate() {
            assert!((series[t] - theta.log_likelihood(x, y, &mut residual)).abs() < 1e-10);
        }
    }

    /// Monte Carlo moments of the sampler: E[Σ] = S/(ν − D − 1), E[A] = M,
    /// Cov(vec A) = E[Σ] ⊗ K⁻¹ entrywise for one entry.
    #[test]
    fn samples_have_the_mniw_moments() {
        let (base, _, _) = problem(2, 1, 1, 2);
        let (d, m) = (2, 2);
        let prior = Mniw::new(
            d,
            m,
            10.0,
            base.scale.clone(),
            base.mean.clone(),
            base.precision.clone(),
        )
        .unwrap();
        let mut rng = StdRng::seed_from_u64(77);
        let draws = 40_000;
        let mut sigma_mean = [0.0; 4];
        let mut a_mean = [0.0; 4];
        let mut a00_sq = 0.0;
        for _ in 0..draws {
            let theta = prior.sample(&mut rng);
            let l = &theta.sigma_chol;
            for i in 0..d {
                for j in 0..d {
                    let s: f64 = (0..d).map(|k| l[i * d + k] * l[j * d + k]).sum();
                    sigma_mean[i * d + j] += s / draws as f64;
                }
            }
            for k in 0..d * m {
                a_mean[k] += theta.a[k] / draws as f64;
            }
            a00_sq += (theta.a[0] - prior.mean[0]).powi(2) / draws as f64;
        }
        let factor = prior.nu - d as f64 - 1.0;
        for k in 0..4 {
            let expected = prior.scale[k] / factor;
            assert!(
                (sigma_mean[k] - expected).abs() < 0.05 * prior.scale[0] / factor + 0.02,
                "Σ[{k}] {} vs {expected}",
                sigma_mean[k]
            );
            assert!((a_mean[k] - prior.mean[k]).abs() < 0.02);
        }
        // Var(A_00) = E[Σ_00] (K⁻¹)_00.
        let k = to_mat(&prior.precision, m, m);
        let k_inverse = k.llt(Side::Lower).unwrap().inverse();
        let expected = prior.scale[0] / factor * k_inverse[(0, 0)];
        assert!(
            (a00_sq - expected).abs() < 0.1 * expected,
            "{a00_sq} vs {expected}"
        );
    }
}
