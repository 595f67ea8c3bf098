//! The normal–inverse-Wishart prior of a Gaussian's mean and covariance (conjugate; Murphy
//! 2007, "Conjugate Bayesian analysis of the Gaussian distribution", §9): `μ | Σ ~ N(μ₀,
//! Σ/κ₀)`, `Σ ~ IW(Ψ₀, ν₀)`. Its posterior after weighted points and its evidence, the
//! points' density with `μ` and `Σ` integrated out. A weight `w` counts a point `w` times,
//! exactly so for whole weights.

use crate::error::{Error, Result};
use promp::linalg::{cholesky_in_place, half_log_det};

/// Multivariate log-gamma `ln Γ_p(a) = p(p−1)/4 ln π + Σ_{j=1}^{p} ln Γ(a + (1 − j)/2)`.
pub fn ln_multivariate_gamma(a: f64, p: usize) -> f64 {
    let p_f = p as f64;
    p_f * (p_f - 1.0) / 4.0 * std::f64::consts::PI.ln()
        + (1..=p)
            .map(|j| statrs::function::gamma::ln_gamma(a + (1.0 - j as f64) / 2.0))
            .sum::<f64>()
}

/// A normal–inverse-Wishart distribution over the mean and covariance of a `p`-dimensional
/// Gaussian.
#[derive(Debug, Clone, PartialEq)]
pub struct NormalInverseWishart {
    /// `μ₀`.
    pub mean: Vec<f64>,
    /// `κ₀ > 0`: how many points' worth the mean holds.
    pub kappa: f64,
    /// `Ψ₀`, `p × p` row-major, positive definite.
    pub scale: Vec<f64>,
    /// `ν₀ > p − 1`: how many points' worth the covariance holds.
    pub dof: f64,
}

/// `ln |A|` of a symmetric positive definite `p × p` matrix (Cholesky), or `None`.
fn ln_det(matrix: &[f64], p: usize) -> Option<f64> {
    let mut c = matrix.to_vec();
    cholesky_in_place(&mut c, p).then(|| 2.0 * half_log_det(&c, p))
}

impl NormalInverseWishart {
    /// The dimension `p`.
    pub fn dims(&self) -> usize {
        self.mean.len()
    }

    /// The posterior after `points` with `weights` (`n = Σ w`, `x̄` and `S` the weighted mean
    /// and scatter): `κ_n = κ₀ + n`, `ν_n = ν₀ + n`, `μ_n = (κ₀ μ₀ + n x̄)/κ_n`, `Ψ_n = Ψ₀ + S
    /// + κ₀ n/κ_n (x̄ − μ₀)(x̄ − μ₀)ᵀ`.
    pub fn posterior<'a>(
        &self,
        points: impl IntoIterator<Item = (&'a [f64], f64)> + Clone,
    ) -> NormalInverseWishart {
        let p = self.dims();
        let n: f64 = points.clone().into_iter().map(|(_, w)| w).sum();
        if n <= 0.0 {
            return self.clone();
        }
        let mut mean = vec![0.0; p];
        for (x, w) in points.clone() {
            mean.iter_mut().zip(x).for_each(|(m, v)| *m += w * v / n);
        }
        let (kappa, dof) = (self.kappa + n, self.dof + n);
        let mut scale = self.scale.clone();
        for (x, w) in points {
            for i in 0..p {
                let di = x[i] - mean[i];
                for j in 0..p {
                    scale[i * p + j] += w * di * (x[j] - mean[j]);
                }
            }
        }
        let shrink = self.kappa * n / kappa;
        for i in 0..p {
            for j in 0..p {
                scale[i * p + j] += shrink * (mean[i] - self.mean[i]) * (mean[j] - self.mean[j]);
            }
        }
        let posterior_mean = (0..p)
            .map(|i| (self.kappa * self.mean[i] + n * mean[i]) / kappa)
            .collect();
        NormalInverseWishart {
            mean: posterior_mean,
            kappa,
            scale,
            dof,
        }
    }

    /// `ln p(x_1 … x_n)` of weighted `points`, `μ` and `Σ` integrated out: `−(np/2) ln π +
    /// ln Γ_p(ν_n/2) − ln Γ_p(ν₀/2) + (ν₀/2) ln |Ψ₀| − (ν_n/2) ln |Ψ_n| + (p/2) ln(κ₀/κ_n)`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] when `Ψ₀` or `Ψ_n` is not positive definite.
    pub fn log_evidence<'a>(
        &self,
        points: impl IntoIterator<Item = (&'a [f64], f64)> + Clone,
    ) -> Result<f64> {
        let p = self.dims();
        let n: f64 = points.clone().into_iter().map(|(_, w)| w).sum();
        let posterior = self.posterior(points);
        let not_definite = |what: &str| Error::InvalidParameter {
            name: "scale",
            reason: format!("{what} of the normal–inverse-Wishart is not positive definite"),
        };
        let prior_det = ln_det(&self.scale, p).ok_or_else(|| not_definite("Ψ₀"))?;
        let posterior_det = ln_det(&posterior.scale, p).ok_or_else(|| not_definite("Ψ_n"))?;
        Ok(-0.5 * n * p as f64 * std::f64::consts::PI.ln()
            + ln_multivariate_gamma(posterior.dof / 2.0, p)
            - ln_multivariate_gamma(self.dof / 2.0, p)
            + 0.5 * self.dof * prior_det
            - 0.5 * posterior.dof * posterior_det
            + 0.5 * p as f64 * (self.kappa / posterior.kappa).ln())
    }

    /// The posterior mean of `Σ`, `Ψ / (ν − p − 1)` (needs `ν > p + 1`).
    pub fn expected_covariance(&self) -> Vec<f64> {
        let factor = 1.0 / (self.dof - self.dims() as f64 - 1.0);
        self.scale.iter().map(|v| v * factor).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use promp::linalg::solve_lower;
    use rand::rngs::StdRng;
    use rand::{RngExt, SeedableRng};
    use statrs::function::gamma::ln_gamma;
    use std::f64::consts::PI;

    #[test]
    fn multivariate_gamma_reduces_to_gamma_and_recursion() {
        let a = 3.7;
        assert!((ln_multivariate_gamma(a, 1) - ln_gamma(a)).abs() < 1e-12);
        // Γ_2(a) = √π Γ(a) Γ(a − 1/2).
        let expected = PI.sqrt().ln() + ln_gamma(a) + ln_gamma(a - 0.5);
        assert!((ln_multivariate_gamma(a, 2) - expected).abs() < 1e-12);
    }

    /// Log-density of the multivariate Student-t `t_ν(μ, S)` at `x`.
    fn student_t(x: &[f64], mu: &[f64], scale: &[f64], nu: f64) -> f64 {
        let p = x.len();
        let mut chol = scale.to_vec();
        assert!(cholesky_in_place(&mut chol, p));
        let mut r: Vec<f64> = x.iter().zip(mu).map(|(a, b)| a - b).collect();
        solve_lower(&chol, p, &mut r, 1);
        ln_gamma((nu + p as f64) / 2.0)
            - ln_gamma(nu / 2.0)
            - 0.5 * p as f64 * (nu * PI).ln()
            - half_log_det(&chol, p)
            - 0.5 * (nu + p as f64) * (1.0 + r.iter().map(|v| v * v).sum::<f64>() / nu).ln()
    }

    fn prior() -> NormalInverseWishart {
        NormalInverseWishart {
            mean: vec![0.3, -0.2, 0.1],
            kappa: 0.5,
            scale: vec![2.0, 0.3, 0.0, 0.3, 1.5, 0.2, 0.0, 0.2, 1.0],
            dof: 5.5,
        }
    }

    /// The evidence equals the product of the posterior predictives (Student-t, Murphy 2007
    /// Eq. 258), one point after the other.
    #[test]
    fn the_evidence_is_the_chain_of_predictives() {
        let mut rng = StdRng::seed_from_u64(5);
        let prior = prior();
        let p = prior.dims();
        let points: Vec<Vec<f64>> = (0..6)
            .map(|_| (0..p).map(|_| rng.random_range(-2.0..2.0)).collect())
            .collect();
        let mut chain = 0.0;
        for n in 0..points.len() {
            let post = prior.posterior(points[..n].iter().map(|x| (x.as_slice(), 1.0)));
            let dof = post.dof - p as f64 + 1.0;
            let scale: Vec<f64> = post
                .scale
                .iter()
                .map(|v| v * (post.kappa + 1.0) / (post.kappa * dof))
                .collect();
            chain += student_t(&points[n], &post.mean, &scale, dof);
        }
        let evidence = prior
            .log_evidence(points.iter().map(|x| (x.as_slice(), 1.0)))
            .unwrap();
        assert!(
            (evidence - chain).abs() < 1e-9 * chain.abs(),
            "{evidence} against {chain}"
        );
    }

    /// A weight of 2 counts a point twice; a weight of 0 leaves it out.
    #[test]
    fn weights_count_points() {
        let prior = prior();
        let (a, b, c) = ([0.5, 1.0, -0.5], [1.5, -1.0, 0.2], [9.0, 9.0, 9.0]);
        let weighted = prior
            .log_evidence([(&a[..], 2.0), (&b[..], 1.0), (&c[..], 0.0)])
            .unwrap();
        let repeated = prior
            .log_evidence([(&a[..], 1.0), (&a[..], 1.0), (&b[..], 1.0)])
            .unwrap();
        assert!((weighted - repeated).abs() < 1e-10, "{weighted} {repeated}");
    }

    /// The posterior mean of `Σ` from many points drawn from a Gaussian is near its
    /// covariance, and a scale that is not definite is an error.
    #[test]
    fn the_posterior_covariance_and_errors() {
        let mut rng = StdRng::seed_from_u64(9);
        let mut prior = prior();
        let points: Vec<Vec<f64>> = (0..20_000)
            .map(|_| {
                let (u, v): (f64, f64) = (rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
                vec![u, u + 0.5 * v, 0.1]
            })
            .collect();
        let post = prior.posterior(points.iter().map(|x| (x.as_slice(), 1.0)));
        let cov = post.expected_covariance();
        // Uniform(−1, 1) has variance 1/3.
        assert!((cov[0] - 1.0 / 3.0).abs() < 0.02, "{cov:?}");
        assert!((cov[1] - 1.0 / 3.0).abs() < 0.02, "{cov:?}");
        assert!((cov[4] - (1.0 / 3.0 + 0.25 / 3.0)).abs() < 0.02, "{cov:?}");
        prior.scale = vec![0.0; 9];
        assert!(prior.log_evidence([(&[0.0, 0.0, 0.0][..], 1.0)]).is_err());
    }
}
