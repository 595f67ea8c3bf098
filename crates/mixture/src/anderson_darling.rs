//! Anderson–Darling normality test with estimated mean and variance (the test G-means uses).

use statrs::function::erf::erfc;

use crate::error::{Error, Result};

/// Result of an Anderson–Darling test for normality.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AndersonDarling {
    /// Sample size (for the weighted test: Kish's effective size `(Σw)² / Σw²`, rounded down).
    pub n: usize,
    /// `A² = −n − (1/n) Σ_i (2i−1) [ln Φ(z_(i)) + ln(1 − Φ(z_(n+1−i)))]`, with the sample
    /// standardised by its mean and its `ddof = 1` standard deviation (as scipy's
    /// `anderson(x).statistic`).
    pub a2: f64,
    /// Stephens' small-sample correction `A*² = A² (1 + 4/n − 25/n²)`; compare with the
    /// critical value (1.8692 for α = 0.0001).
    pub a2_star: f64,
}

/// `ln Φ(x)` for the standard normal CDF, accurate in both tails (no underflow).
///
/// Uses `ln(1 − Φ(−x))` for `x > 6`, `ln(erfc(−x/√2)/2)` for `−20 < x ≤ 6`, and the asymptotic
/// series `ln Φ(x) = −x²/2 − ln(−x) − ln √(2π) + ln(1 − 1/x² + 3/x⁴ − 15/x⁶ + …)` below.
pub fn log_normal_cdf(x: f64) -> f64 {
    const SQRT_2: f64 = std::f64::consts::SQRT_2;
    if x.is_nan() {
        return f64::NAN;
    }
    if x > 6.0 {
        let upper = 0.5 * erfc(x / SQRT_2);
        return (-upper).ln_1p();
    }
    if x > -20.0 {
        return (0.5 * erfc(-x / SQRT_2)).ln();
    }
    let z = 1.0 / (x * x);
    // 1 - z + 3z^2 - 15z^3 + 105z^4 - 945z^5 + 10395z^6
    let mut term = 1.0;
    let mut series = 1.0;
    for k in 1..=6 {
        term *= -((2 * k - 1) as f64) * z;
        series += term;
    }
    -0.5 * x * x - (-x).ln() - 0.5 * (2.0 * std::f64::consts::PI).ln() + series.ln()
}

fn check_sample(sample: &[f64]) -> Result<()> {
    for (row, &value) in sample.iter().enumerate() {
        if !value.is_finite() {
            return Err(Error::NonFinite {
                what: "sample",
                row,
                column: 0,
            });
        }
    }
    Ok(())
}

/// Anderson–Darling test of `sample` against a normal with estimated mean and variance.
///
/// Errors: [`Error::NonFinite`], [`Error::TooFewPoints`] (fewer than 2 values),
/// [`Error::ZeroVariance`] (all values equal).
pub fn anderson_darling(sample: &[f64]) -> Result<AndersonDarling> {
    check_sample(sample)?;
    let n = sample.len();
    if n < 2 {
        return Err(Error::TooFewPoints {
            required: 2,
            found: n,
        });
    }
    let nf = n as f64;
    let mean = sample.iter().sum::<f64>() / nf;
    let variance = sample.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (nf - 1.0);
    let std = variance.sqrt();
    if std <= 0.0 || !std.is_finite() {
        return Err(Error::ZeroVariance);
    }
    let mut sorted = sample.to_vec();
    sorted.sort_by(f64::total_cmp);
    let standardised: Vec<f64> = sorted.iter().map(|x| (x - mean) / std).collect();
    let mut sum = 0.0;
    for i in 0..n {
        let lower = log_normal_cdf(standardised[i]);
        let upper = log_normal_cdf(-standardised[n - 1 - i]);
        sum += (2.0 * (i as f64) + 1.0) / nf * (lower + upper);
    }
    let a2 = -nf - sum;
    Ok(AndersonDarling {
        n,
        a2,
        a2_star: stephens(a2, nf),
    })
}

/// `A*² = A² (1 + 4/n − 25/n²)`.
fn stephens(a2: f64, n: f64) -> f64 {
    a2 * (1.0 + 4.0 / n - 25.0 / (n * n))
}

/// Weighted Anderson–Darling test.
///
/// The sample is standardised with the weighted mean and the weighted standard deviation with
/// the reliability-weights correction `Σw(x−m)² / (V₁ − V₂/V₁)` (`V₁ = Σw`, `V₂ = Σw²`;
/// `ddof = 1` for equal weights). The statistic is the exact integral
/// `A² = n_e ∫ (F_w(x) − Φ(x))² / (Φ(1−Φ)) dΦ` of the *weighted* empirical CDF `F_w`, which
/// evaluates to `n_e (−1 + Σ_i [ln u_i (S²_{i−1} − S²_i) + ln(1−u_i)((1−S_i)² − (1−S_{i−1})²)])`
/// with `u_i = Φ(z_(i))` and `S_i` the cumulative normalised weights; `n_e = V₁²/V₂` (Kish's
/// effective sample size) is also the `n` of Stephens' correction. For equal weights this is
/// exactly [`anderson_darling`]; scaling all weights by a constant changes nothing. Zero
/// weights are ignored.
pub fn anderson_darling_weighted(sample: &[f64], weights: &[f64]) -> Result<AndersonDarling> {
    check_sample(sample)?;
    crate::data::check_weights(weights, sample.len())?;
    let mut pairs: Vec<(f64, f64)> = sample
        .iter()
        .zip(weights)
        .filter(|(_, w)| **w > 0.0)
        .map(|(x, w)| (*x, *w))
        .collect();
    if pairs.len() < 2 {
        return Err(Error::TooFewPoints {
            required: 2,
            found: pairs.len(),
        });
    }
    pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let v1: f64 = pairs.iter().map(|p| p.1).sum();
    let v2: f64 = pairs.iter().map(|p| p.1 * p.1).sum();
    let mean = pairs.iter().map(|p| p.0 * p.1).sum::<f64>() / v1;
    let variance = pairs
        .iter()
        .map(|p| p.1 * (p.0 - mean) * (p.0 - mean))
        .sum::<f64>()
        / (v1 - v2 / v1);
    let std = variance.sqrt();
    if std <= 0.0 || !std.is_finite() {
        return Err(Error::ZeroVariance);
    }
    let n_effective = v1 * v1 / v2;
    let mut sum = 0.0;
    let mut cumulative_before = 0.0;
    let mut accumulated = 0.0;
    let last = pairs.len() - 1;
    for (i, (x, w)) in pairs.iter().enumerate() {
        accumulated += w;
        let cumulative = if i == last { 1.0 } else { accumulated / v1 };
        let z = (x - mean) / std;
        let lower = log_normal_cdf(z);
        let upper = log_normal_cdf(-z);
        sum += lower * (cumulative_before * cumulative_before - cumulative * cumulative)
            + upper
                * ((1.0 - cumulative) * (1.0 - cumulative)
                    - (1.0 - cumulative_before) * (1.0 - cumulative_before));
        cumulative_before = cumulative;
    }
    let a2 = n_effective * (-1.0 + sum);
    Ok(AndersonDarling {
        n: n_effective.floor() as usize,
        a2,
        a2_star: stephens(a2, n_effective),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use statrs::distribution::{ContinuousCDF, Normal};

    #[test]
    fn log_cdf_matches_statrs_in_the_body() {
        let normal = Normal::standard();
        for i in -100..=100 {
            let x = i as f64 * 0.1;
            let expected = normal.cdf(x).ln();
            assert!(
                (log_normal_cdf(x) - expected).abs() < 1e-12 * expected.abs().max(1.0),
                "{x}"
            );
        }
    }

    #[test]
    fn log_cdf_asymptotic_branch_agrees_with_erfc() {
        // erfc is still representable at -25 and -30: compare both branches there.
        for x in [-20.5, -25.0, -30.0, -37.0] {
            let direct = (0.5 * erfc(-x / std::f64::consts::SQRT_2)).ln();
            assert!(
                (log_normal_cdf(x) - direct).abs() < 1e-12 * direct.abs(),
                "{x}"
            );
        }
        assert!(log_normal_cdf(-100.0).is_finite());
        assert!(log_normal_cdf(40.0) == 0.0 || log_normal_cdf(40.0) > -1e-300);
    }

    #[test]
    fn errors() {
        assert!(matches!(
            anderson_darling(&[1.0]),
            Err(Error::TooFewPoints { .. })
        ));
        assert!(matches!(
            anderson_darling(&[2.0, 2.0, 2.0]),
            Err(Error::ZeroVariance)
        ));
        assert!(matches!(
            anderson_darling(&[1.0, f64::NAN]),
            Err(Error::NonFinite { row: 1, .. })
        ));
        assert!(matches!(
            anderson_darling_weighted(&[1.0, 2.0], &[1.0, -1.0]),
            Err(Error::InvalidWeight { index: 1, .. })
        ));
        assert!(matches!(
            anderson_darling_weighted(&[1.0, 2.0, 3.0], &[1.0, 0.0, 0.0]),
            Err(Error::TooFewPoints { .. })
        ));
    }

    #[test]
    fn weighted_is_invariant_to_the_scale_of_the_weights() {
        let x = [0.3, -1.2, 2.2, 0.7, -0.4, 1.9, -2.5, 0.1];
        let w = [1.0, 2.0, 1.0, 3.0, 1.0, 2.0, 1.0, 1.0];
        let weighted = anderson_darling_weighted(&x, &w).unwrap();
        let scaled: Vec<f64> = w.iter().map(|v| v * 7.5).collect();
        let weighted_scaled = anderson_darling_weighted(&x, &scaled).unwrap();
        assert!((weighted.a2 - weighted_scaled.a2).abs() < 1e-12);
    }
}
