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

/// The error of a scale matrix `what` that is not positive definite.
fn not_definite(what: &str) -> Error {
    Error::InvalidParameter {
        name: "scale",
        reason: format!("{what} of the normal–inverse-Wishart is not positive definite"),
    }
}

/// What the posterior needs of weighted points: `n = Σ w`, the weighted mean `x̄` and the
/// scatter `S = Σ w (x − x̄)(x − x̄)ᵀ` (`p × p` row-major), computed once for every prior.
struct Sums {
    n: f64,
    mean: Vec<f64>,
    scatter: Vec<f64>,
}

impl Sums {
    fn of<'a>(p: usize, points: impl IntoIterator<Item = (&'a [f64], f64)> + Clone) -> Sums {
        let n: f64 = points.clone().into_iter().map(|(_, w)| w).sum();
        let mut mean = vec![0.0; p];
        let mut scatter = vec![0.0; p * p];
        if n <= 0.0 {
            return Sums { n, mean, scatter };
        }
        for (x, w) in points.clone() {
            mean.iter_mut().zip(x).for_each(|(m, v)| *m += w * v / n);
        }
        for (x, w) in points {
            for i in 0..p {
                let di = w * (x[i] - mean[i]);
                for (s, (xj, mj)) in scatter[i * p..(i + 1) * p]
                    .iter_mut()
                    .zip(x.iter().zip(&mean))
                {
                    *s += di * (xj - mj);
                }
            }
        }
        Sums { n, mean, scatter }
    }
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
        self.posterior_of(&Sums::of(self.dims(), points))
    }

    /// [`NormalInverseWishart::posterior`] from the points' [`Sums`].
    fn posterior_of(&self, sums: &Sums) -> NormalInverseWishart {
        let p = self.dims();
        let Sums {
            n,
            ref mean,
            ref scatter,
        } = *sums;
        if n <= 0.0 {
            return self.clone();
        }
        let (kappa, dof) = (self.kappa + n, self.dof + n);
        let mut scale: Vec<f64> = self.scale.iter().zip(scatter).map(|(a, b)| a + b).collect();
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
        let prior_det = ln_det(&self.scale, p).ok_or_else(|| not_definite("Ψ₀"))?;
        self.log_evidence_of(&Sums::of(p, points), prior_det)
    }

    /// [`NormalInverseWishart::log_evidence`] from the points' [`Sums`] and `ln |Ψ₀|`.
    fn log_evidence_of(&self, sums: &Sums, prior_det: f64) -> Result<f64> {
        let p = self.dims();
        let n = sums.n;
        let posterior = self.posterior_of(sums);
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

/// The prior's `κ₀` in [`pooled_prior`]: the pooled mean holds a hundredth of a point.
pub const POOLED_KAPPA: f64 = 0.01;

/// The grid of [`pooled_prior`]'s strength `f = ν₀ − p − 1`: how many points' worth of the
/// pooled within-class covariance the prior holds.
pub const POOLED_FACTORS: [f64; 8] = [1.0, 2.0, 5.0, 20.0, 100.0, 500.0, 2000.0, 10000.0];

/// One weighted point of a class in [`pooled_prior`]: the least-squares weights `ŵ` of a
/// segment (`D·B`, dimension-major), the unit covariance `G⁻¹` of their projection noise
/// (`B × B`, the same in every dimension) and the point's weight.
#[derive(Debug, Clone, Copy)]
pub struct PooledMember<'a> {
    /// `ŵ`.
    pub point: &'a [f64],
    /// `G⁻¹`, row-major.
    pub g_inv: &'a [f64],
    /// How many points this one counts for.
    pub weight: f64,
}

/// The prior [`pooled_prior`] chose, its total evidence and its strength `f`.
#[derive(Debug, Clone)]
pub struct PooledPrior {
    /// `NIW(μ₀, κ₀, f·C, p + 1 + f)`.
    pub prior: NormalInverseWishart,
    /// `Σ_k ln p(X_k)` of the classes under it.
    pub evidence: f64,
    /// `f`.
    pub factor: f64,
}

/// The empirical-Bayes normal–inverse-Wishart prior shared by the classes of a labelled
/// set of segments: `μ₀` the weighted mean of every point, `κ₀` [`POOLED_KAPPA`], and
/// `Ψ₀ / (ν₀ − p − 1) = C`, the pooled within-class covariance plus the mean projection
/// noise `σ²⊗G⁻¹` (which keeps `C` definite when a class has fewer points than weights),
/// with `ν₀ = p + 1 + f` and `f` the one of [`POOLED_FACTORS`] of the highest total evidence
/// `Σ_k ln p(X_k)` (type-II maximum likelihood over the grid; the first on a tie).
///
/// # Errors
/// [`Error::InvalidParameter`] when there is no point with a positive weight, when a point's
/// or `G⁻¹`'s size does not match `sigma2`, or when `C` is not positive definite.
pub fn pooled_prior(classes: &[Vec<PooledMember<'_>>], sigma2: &[f64]) -> Result<PooledPrior> {
    let invalid = |reason: String| Error::InvalidParameter {
        name: "classes",
        reason,
    };
    let first = classes
        .iter()
        .flatten()
        .next()
        .ok_or_else(|| invalid("no class has a point".into()))?;
    let p = first.point.len();
    let dims = sigma2.len();
    if dims == 0 || p % dims != 0 {
        return Err(invalid(format!(
            "{p} weights do not split into {dims} dimensions"
        )));
    }
    let b = p / dims;
    if let Some(bad) = classes
        .iter()
        .flatten()
        .find(|m| m.point.len() != p || m.g_inv.len() != b * b)
    {
        return Err(invalid(format!(
            "a point of {} weights and G⁻¹ of {} entries among points of {p} and G⁻¹ of {}",
            bad.point.len(),
            bad.g_inv.len(),
            b * b
        )));
    }
    let total: f64 = classes.iter().flatten().map(|m| m.weight).sum();
    if total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return Err(invalid(format!("the points' weights sum to {total}")));
    }
    let mut mean0 = vec![0.0; p];
    for m in classes.iter().flatten() {
        for (a, x) in mean0.iter_mut().zip(m.point) {
            *a += m.weight * x / total;
        }
    }
    let mut pooled = vec![0.0; p * p];
    for class in classes {
        let n: f64 = class.iter().map(|m| m.weight).sum();
        if n <= 0.0 {
            continue;
        }
        let mut mean = vec![0.0; p];
        for m in class {
            for (a, x) in mean.iter_mut().zip(m.point) {
                *a += m.weight * x / n;
            }
        }
        for m in class {
            let x = m.point;
            for i in 0..p {
                for j in 0..p {
                    pooled[i * p + j] += m.weight * (x[i] - mean[i]) * (x[j] - mean[j]) / total;
                }
            }
        }
    }
    for m in classes.iter().flatten() {
        for (d, &s2) in sigma2.iter().enumerate() {
            for i in 0..b {
                for j in 0..b {
                    pooled[(d * b + i) * p + d * b + j] +=
                        m.weight * s2 * m.g_inv[i * b + j] / total;
                }
            }
        }
    }
    // Each class's sums and `ln |Ψ|` once for the whole grid: `ln |fΨ| = p ln f + ln |Ψ|`.
    let sums: Vec<Sums> = classes
        .iter()
        .map(|class| Sums::of(p, class.iter().map(|m| (m.point, m.weight))))
        .collect();
    let pooled_det = ln_det(&pooled, p).ok_or_else(|| not_definite("Ψ₀"))?;
    let mut best: Option<PooledPrior> = None;
    for factor in POOLED_FACTORS {
        let prior = NormalInverseWishart {
            mean: mean0.clone(),
            kappa: POOLED_KAPPA,
            scale: pooled.iter().map(|v| v * factor).collect(),
            dof: p as f64 + 1.0 + factor,
        };
        let prior_det = p as f64 * factor.ln() + pooled_det;
        let mut evidence = 0.0;
        for class in &sums {
            evidence += prior.log_evidence_of(class, prior_det)?;
        }
        if best.as_ref().is_none_or(|b| evidence > b.evidence) {
            best = Some(PooledPrior {
                prior,
                evidence,
                factor,
            });
        }
    }
    Ok(best.expect("a grid of prior strengths"))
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

    /// `C` from the classes' second moments (`Σ w x xᵀ − n x̄ x̄ᵀ`, a formula other than the
    /// centred sums) plus the noise, and the grid searched by hand: the same prior and
    /// evidence; a weight of 2 equals the point twice; bad sizes are errors.
    #[test]
    fn the_pooled_prior_is_the_grid_maximum_of_the_pooled_covariance() {
        let mut rng = StdRng::seed_from_u64(21);
        let (dims, b) = (2, 2);
        let p = dims * b;
        let g_inv = [0.5, 0.1, 0.1, 0.3];
        let sigma2 = [0.2, 0.05];
        let points: Vec<Vec<Vec<f64>>> = [3, 5]
            .iter()
            .map(|&n| {
                (0..n)
                    .map(|_| (0..p).map(|_| rng.random_range(-2.0..2.0)).collect())
                    .collect()
            })
            .collect();
        let classes: Vec<Vec<PooledMember<'_>>> = points
            .iter()
            .map(|class| {
                class
                    .iter()
                    .map(|x| PooledMember {
                        point: x,
                        g_inv: &g_inv,
                        weight: 1.0,
                    })
                    .collect()
            })
            .collect();
        let chosen = pooled_prior(&classes, &sigma2).unwrap();
        let all: Vec<&Vec<f64>> = points.iter().flatten().collect();
        let total = all.len() as f64;
        let mut covariance = vec![0.0; p * p];
        for class in &points {
            let n = class.len() as f64;
            let mean: Vec<f64> = (0..p)
                .map(|i| class.iter().map(|x| x[i]).sum::<f64>() / n)
                .collect();
            for i in 0..p {
                for j in 0..p {
                    let second: f64 = class.iter().map(|x| x[i] * x[j]).sum();
                    covariance[i * p + j] += (second - n * mean[i] * mean[j]) / total;
                }
            }
        }
        for d in 0..dims {
            for i in 0..b {
                for j in 0..b {
                    covariance[(d * b + i) * p + d * b + j] += sigma2[d] * g_inv[i * b + j];
                }
            }
        }
        let mean0: Vec<f64> = (0..p)
            .map(|i| all.iter().map(|x| x[i]).sum::<f64>() / total)
            .collect();
        let (evidence, factor) = POOLED_FACTORS
            .iter()
            .map(|&f| {
                let prior = NormalInverseWishart {
                    mean: mean0.clone(),
                    kappa: POOLED_KAPPA,
                    scale: covariance.iter().map(|v| v * f).collect(),
                    dof: p as f64 + 1.0 + f,
                };
                let evidence: f64 = points
                    .iter()
                    .map(|class| {
                        prior
                            .log_evidence(class.iter().map(|x| (x.as_slice(), 1.0)))
                            .unwrap()
                    })
                    .sum();
                (evidence, f)
            })
            .fold(
                (f64::NEG_INFINITY, 0.0),
                |a, b| if b.0 > a.0 { b } else { a },
            );
        assert_eq!(chosen.factor, factor);
        assert!((chosen.evidence - evidence).abs() < 1e-9 * evidence.abs());
        for (a, e) in chosen.prior.scale.iter().zip(&covariance) {
            assert!((a - e * factor).abs() < 1e-9 * (1.0 + e.abs() * factor));
        }
        // The first point of class 0 with weight 2 against it listed twice.
        let mut doubled = classes.clone();
        doubled[0][0].weight = 2.0;
        let mut repeated = classes.clone();
        repeated[0].push(classes[0][0]);
        let (a, b) = (
            pooled_prior(&doubled, &sigma2).unwrap(),
            pooled_prior(&repeated, &sigma2).unwrap(),
        );
        assert_eq!(a.factor, b.factor);
        assert!((a.evidence - b.evidence).abs() < 1e-9 * a.evidence.abs());
        assert!(pooled_prior(&[], &sigma2).is_err());
        assert!(pooled_prior(&classes, &[0.1, 0.1, 0.1]).is_err());
        let short = [1.0];
        let mut bad = classes.clone();
        bad[1][0].g_inv = &short;
        assert!(pooled_prior(&bad, &sigma2).is_err());
    }
}
