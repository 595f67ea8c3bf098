//! The marginal likelihood of a segment (experimental, beyond the paper): the exact density of
//! `s_d = Φ w_d + Φ₂ v_d + e_d` per output dimension `d`, with the primitive's weights `w ~
//! N(μ_k, Σ_k)` on the basis `Φ` (`B` functions), a smooth misfit `v_d ~ N(0, τ_d² I)` on a
//! finer basis `Φ₂` (`B₂` functions) shared by every primitive, and white noise `e_d ~ N(0,
//! σ_d² I)`, `τ_d² = q σ_d²`.
//!
//! With `R_d = σ_d² R₀`, `R₀ = I + q Φ₂ Φ₂ᵀ` (the misfit and noise of one dimension) and the
//! generalised least-squares projection `ŵ_d = G₀⁻¹ Φᵀ R₀⁻¹ s_d`, `G₀ = Φᵀ R₀⁻¹ Φ`, the
//! density factors exactly into a part that is the same for every primitive and one that is
//! not:
//!
//! `log p(s | θ_k) = Σ_d ρ_d(s) + log N(ŵ | μ_k, Σ_k + diag_d(σ_d² G₀⁻¹))`,
//! `ρ_d(s) = −½ [(m − B) ln(2π σ_d²) + ln |R₀| + ln |G₀| + (s_dᵀ R₀⁻¹ s_d − ŵ_dᵀ G₀ ŵ_d) / σ_d²]`
//!
//! over the `m` scored rows. A segment's shape variation is counted once (in `ŵ`), the
//! projection noise `σ_d² G₀⁻¹` is the covariance floor of every primitive, and what the basis
//! misses costs about `(B₂/2) ln(q m)` nats per dimension if smooth instead of `m` samples'
//! worth. Everything but `s` depends on the segment length only, and is computed once per
//! length with Woodbury: `R₀⁻¹ = I − Φ₂ M⁻¹ Φ₂ᵀ`, `M = I/q + Φ₂ᵀ Φ₂`, `ln |R₀| = B₂ ln q +
//! ln |M|`.

use promp::linalg::{cholesky_in_place, half_log_det, solve_lower, solve_lower_transpose};
use promp::{Basis, RbfBasis};
use std::ops::Range;

/// The parameters of the misfit model shared by every primitive.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Smooth {
    /// `B₂`, the number of functions of the misfit basis `Φ₂`.
    pub fine_count: usize,
    /// Width of the misfit basis relative to its centre spacing.
    pub fine_width: f64,
    /// `q = τ² / σ²`.
    pub ratio: f64,
    /// Ridge added to `G₀` (keeps segments shorter than the basis scorable).
    pub ridge: f64,
}

/// What the marginal likelihood needs of one segment length (and scored rows).
#[derive(Debug, Clone)]
pub struct MarginalLength {
    coarse: usize,
    fine: usize,
    rows: Range<usize>,
    /// `Φ` (`n × B`, row-major).
    phi: Vec<f64>,
    /// `Φ₂` (`n × B₂`, row-major).
    phi2: Vec<f64>,
    /// Cholesky factor of `M = I/q + Φ₂ᵀ Φ₂` over the scored rows.
    m_chol: Vec<f64>,
    /// `Φᵀ Φ₂` over the scored rows (`B × B₂`).
    cross: Vec<f64>,
    /// Cholesky factor of `G₀ + εI`.
    g_chol: Vec<f64>,
    /// `(G₀ + εI)⁻¹`.
    g_inv: Vec<f64>,
    /// `ln |R₀| + ln |G₀ + εI|`.
    log_dets: f64,
}

impl MarginalLength {
    /// The per-length quantities for segments of `n` rows whose rows `rows` are scored.
    ///
    /// # Errors
    /// A message when a matrix is not positive definite (fewer scored rows than `B` and no
    /// ridge).
    pub fn new(
        coarse: &RbfBasis,
        smooth: &Smooth,
        n: usize,
        rows: Range<usize>,
    ) -> Result<MarginalLength, String> {
        let fine_basis = RbfBasis::new(smooth.fine_count, smooth.fine_width)
            .map_err(|e| format!("misfit basis: {e}"))?;
        let (b, b2) = (coarse.count(), smooth.fine_count);
        let mut phi = vec![0.0; n * b];
        let mut phi2 = vec![0.0; n * b2];
        for t in 0..n {
            let z = promp::phase(t, n);
            coarse.eval(z, &mut phi[t * b..(t + 1) * b]);
            fine_basis.eval(z, &mut phi2[t * b2..(t + 1) * b2]);
        }
        let mut gram = vec![0.0; b * b];
        let mut m = vec![0.0; b2 * b2];
        let mut cross = vec![0.0; b * b2];
        for t in rows.clone() {
            let (f, g) = (&phi[t * b..(t + 1) * b], &phi2[t * b2..(t + 1) * b2]);
            for i in 0..b {
                for j in 0..b {
                    gram[i * b + j] += f[i] * f[j];
                }
                for j in 0..b2 {
                    cross[i * b2 + j] += f[i] * g[j];
                }
            }
            for i in 0..b2 {
                for j in 0..b2 {
                    m[i * b2 + j] += g[i] * g[j];
                }
            }
        }
        for i in 0..b2 {
            m[i * b2 + i] += 1.0 / smooth.ratio;
        }
        if !cholesky_in_place(&mut m, b2) {
            return Err(format!(
                "I/q + Φ₂ᵀΦ₂ is not positive definite at length {n}"
            ));
        }
        let log_det_r0 = b2 as f64 * smooth.ratio.ln() + 2.0 * half_log_det(&m, b2);
        // X = M⁻¹ Φ₂ᵀ Φ (B₂ × B), then G₀ = ΦᵀΦ − (ΦᵀΦ₂) X.
        let mut x: Vec<f64> = (0..b2 * b)
            .map(|idx| cross[(idx % b) * b2 + idx / b])
            .collect();
        solve_lower(&m, b2, &mut x, b);
        solve_lower_transpose(&m, b2, &mut x, b);
        let mut g = gram;
        for i in 0..b {
            for j in 0..b {
                let correction: f64 = (0..b2).map(|l| cross[i * b2 + l] * x[l * b + j]).sum();
                g[i * b + j] -= correction;
            }
        }
        // Symmetrise against rounding, then add the ridge.
        for i in 0..b {
            for j in 0..i {
                let mean = 0.5 * (g[i * b + j] + g[j * b + i]);
                g[i * b + j] = mean;
                g[j * b + i] = mean;
            }
            g[i * b + i] += smooth.ridge;
        }
        let mut g_chol = g;
        if !cholesky_in_place(&mut g_chol, b) {
            return Err(format!(
                "ΦᵀR₀⁻¹Φ is not positive definite at length {n} (raise basis.ridge)"
            ));
        }
        let mut g_inv = vec![0.0; b * b];
        for i in 0..b {
            g_inv[i * b + i] = 1.0;
        }
        solve_lower(&g_chol, b, &mut g_inv, b);
        solve_lower_transpose(&g_chol, b, &mut g_inv, b);
        let log_dets = log_det_r0 + 2.0 * half_log_det(&g_chol, b);
        Ok(MarginalLength {
            coarse: b,
            fine: b2,
            rows,
            phi,
            phi2,
            m_chol: m,
            cross,
            g_chol,
            g_inv,
            log_dets,
        })
    }

    /// `(G₀ + εI)⁻¹` (`B × B`, row-major): the projection noise per unit `σ²`.
    pub fn projection_noise(&self) -> &[f64] {
        &self.g_inv
    }

    /// `ŵ` (dimension-major, `D·B`) of a segment whose column `d` at row `t` is `shape(t, d)`,
    /// and `Σ_d ρ_d(s)` (the module's formula) for the per-dimension noises `sigma2`.
    pub fn project(
        &self,
        shape: impl Fn(usize, usize) -> f64,
        sigma2: &[f64],
        weights: &mut [f64],
    ) -> f64 {
        let (b, b2) = (self.coarse, self.fine);
        let m_rows = self.rows.len() as f64;
        let mut density = 0.0;
        let mut a = vec![0.0; b];
        let mut f = vec![0.0; b2];
        for (d, &s2) in sigma2.iter().enumerate() {
            a.iter_mut().for_each(|v| *v = 0.0);
            f.iter_mut().for_each(|v| *v = 0.0);
            let mut yy = 0.0;
            for t in self.rows.clone() {
                let y = shape(t, d);
                yy += y * y;
                for (i, v) in a.iter_mut().enumerate() {
                    *v += self.phi[t * b + i] * y;
                }
                for (i, v) in f.iter_mut().enumerate() {
                    *v += self.phi2[t * b2 + i] * y;
                }
            }
            // M⁻¹ Φ₂ᵀ s.
            let mut mf = f.clone();
            solve_lower(&self.m_chol, b2, &mut mf, 1);
            solve_lower_transpose(&self.m_chol, b2, &mut mf, 1);
            let y_r_y = yy - f.iter().zip(&mf).map(|(x, y)| x * y).sum::<f64>();
            // u = Φᵀ R₀⁻¹ s = Φᵀ s − (ΦᵀΦ₂) M⁻¹ Φ₂ᵀ s.
            let u: Vec<f64> = (0..b)
                .map(|i| a[i] - (0..b2).map(|l| self.cross[i * b2 + l] * mf[l]).sum::<f64>())
                .collect();
            let mut w = u.clone();
            solve_lower(&self.g_chol, b, &mut w, 1);
            solve_lower_transpose(&self.g_chol, b, &mut w, 1);
            let quadratic = y_r_y - u.iter().zip(&w).map(|(x, y)| x * y).sum::<f64>();
            weights[d * b..(d + 1) * b].copy_from_slice(&w);
            density -= 0.5
                * ((m_rows - b as f64) * (2.0 * std::f64::consts::PI * s2).ln()
                    + self.log_dets
                    + quadratic.max(0.0) / s2);
        }
        density
    }
}

/// `log N(ŵ | μ, Σ + diag_d(σ_d² G₀⁻¹))` for every primitive `(μ, Σ)` (`Σ` row-major `D·B`
/// square): the primitive-dependent part of the marginal likelihood at one length, prepared
/// once per (length, primitive) as a Cholesky factor.
#[derive(Debug, Clone)]
pub struct MarginalPrimitive {
    mean: Vec<f64>,
    lower: Vec<f64>,
}

impl MarginalPrimitive {
    /// Factors `Σ + diag_d(σ_d² G₀⁻¹)`; `None` if it is not positive definite.
    pub fn new(
        length: &MarginalLength,
        mean: &[f64],
        covariance: impl Fn(usize, usize) -> f64,
        sigma2: &[f64],
    ) -> Option<MarginalPrimitive> {
        let b = length.coarse;
        let size = mean.len();
        let mut lower = vec![0.0; size * size];
        for i in 0..size {
            for j in 0..size {
                lower[i * size + j] = covariance(i, j);
            }
        }
        for (d, s2) in sigma2.iter().enumerate() {
            for i in 0..b {
                for j in 0..b {
                    lower[(d * b + i) * size + d * b + j] += s2 * length.g_inv[i * b + j];
                }
            }
        }
        cholesky_in_place(&mut lower, size).then(|| MarginalPrimitive {
            mean: mean.to_vec(),
            lower,
        })
    }

    /// `log N(ŵ | μ, Σ + diag_d(σ_d² G₀⁻¹))`.
    pub fn log_density(&self, weights: &[f64]) -> f64 {
        let size = self.mean.len();
        let mut z: Vec<f64> = weights.iter().zip(&self.mean).map(|(a, m)| a - m).collect();
        solve_lower(&self.lower, size, &mut z, 1);
        let quadratic: f64 = z.iter().map(|v| v * v).sum();
        -0.5 * (size as f64 * (2.0 * std::f64::consts::PI).ln() + quadratic)
            - half_log_det(&self.lower, size)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::Mat;

    /// The dense density `N(vec s | vec(Φ μ), Cov)` of the model over the scored rows, by
    /// building the `mD × mD` covariance `Φ Σ Φᵀ (per dimension pair) + σ_d² (I + q Φ₂Φ₂ᵀ)`
    /// and a Cholesky factor of it.
    fn dense(
        coarse: &RbfBasis,
        smooth: &Smooth,
        n: usize,
        rows: Range<usize>,
        shape: &Mat<f64>,
        mean: &[f64],
        cov: &Mat<f64>,
        sigma2: &[f64],
    ) -> f64 {
        let dims = shape.ncols();
        let b = coarse.count();
        let fine = RbfBasis::new(smooth.fine_count, smooth.fine_width).unwrap();
        let phi = promp::feature_matrix(coarse, n).unwrap();
        let phi2 = promp::feature_matrix(&fine, n).unwrap();
        let rows: Vec<usize> = rows.collect();
        let m = rows.len();
        let size = m * dims;
        let mut c = vec![0.0; size * size];
        let mut y = vec![0.0; size];
        for d in 0..dims {
            for (i, &t) in rows.iter().enumerate() {
                let mu: f64 = (0..b).map(|j| phi[(t, j)] * mean[d * b + j]).sum();
                y[d * m + i] = shape[(t, d)] - mu;
                for e in 0..dims {
                    for (j, &u) in rows.iter().enumerate() {
                        let mut v = 0.0;
                        for p in 0..b {
                            for r in 0..b {
                                v += phi[(t, p)] * cov[(d * b + p, e * b + r)] * phi[(u, r)];
                            }
                        }
                        if d == e {
                            let smooth_part: f64 = (0..smooth.fine_count)
                                .map(|l| phi2[(t, l)] * phi2[(u, l)])
                                .sum();
                            v += sigma2[d] * smooth.ratio * smooth_part;
                            if i == j {
                                v += sigma2[d];
                            }
                        }
                        c[(d * m + i) * size + e * m + j] = v;
                    }
                }
            }
        }
        assert!(cholesky_in_place(&mut c, size));
        solve_lower(&c, size, &mut y, 1);
        -0.5 * (size as f64 * (2.0 * std::f64::consts::PI).ln()
            + y.iter().map(|v| v * v).sum::<f64>())
            - half_log_det(&c, size)
    }

    #[test]
    fn factored_density_equals_the_dense_gaussian() {
        let coarse = RbfBasis::new(4, 1.0).unwrap();
        let smooth = Smooth {
            fine_count: 7,
            fine_width: 1.0,
            ratio: 3.0,
            ridge: 0.0,
        };
        let (n, dims) = (17, 2);
        let size = dims * coarse.count();
        let shape = Mat::from_fn(n, dims, |t, d| {
            ((t * (d + 2)) as f64 * 0.37).sin() + 0.1 * d as f64
        });
        let mean: Vec<f64> = (0..size).map(|i| 0.2 * (i as f64).cos()).collect();
        let a = Mat::from_fn(size, size, |i, j| ((i * 3 + j * 5) % 7) as f64 * 0.05 - 0.1);
        let cov = Mat::from_fn(size, size, |i, j| {
            (0..size).map(|l| a[(i, l)] * a[(j, l)]).sum::<f64>() + if i == j { 0.05 } else { 0.0 }
        });
        let sigma2 = [0.02, 0.07];
        for rows in [1..n, 0..n, 0..n - 1] {
            let length = MarginalLength::new(&coarse, &smooth, n, rows.clone()).unwrap();
            let mut w = vec![0.0; size];
            let residual = length.project(|t, d| shape[(t, d)], &sigma2, &mut w);
            let primitive =
                MarginalPrimitive::new(&length, &mean, |i, j| cov[(i, j)], &sigma2).unwrap();
            let factored = residual + primitive.log_density(&w);
            let reference = dense(&coarse, &smooth, n, rows, &shape, &mean, &cov, &sigma2);
            assert!(
                (factored - reference).abs() < 1e-8 * reference.abs().max(1.0),
                "{factored} vs {reference}"
            );
        }
    }
}
