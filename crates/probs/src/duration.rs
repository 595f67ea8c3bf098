//! The duration model of a primitive in the semi-Markov model: log-normal in samples.

use serde::{Deserialize, Serialize};

/// Pseudo-segments of the prior on every primitive's log-duration variance: the M-step's
/// `σ²` is `(Σ γ (ln d − μ)² + n₀ σ₀²) / (Σ γ + n₀)` with `n₀ = 1` (a weak prior, one
/// segment's worth) ...
pub const DURATION_PRIOR_SEGMENTS: f64 = 1.0;

/// ... centred on `σ₀ = 0.5`: durations within a factor of about 1.6 either way of the median.
pub const DURATION_PRIOR_STD: f64 = 0.5;

/// The duration of a primitive's segments: `ln d ~ N(μ, σ²)` for a segment of `n` rows, whose
/// duration is `d = n − 1` samples (`d · dt` seconds; consecutive segments share their cut
/// row, so the durations of a segmentation add up to the trajectory's).
///
/// The semi-Markov E-step scores `log p(d | k)` by the log-normal density in units of samples,
/// `−ln d − ln σ − ½ ln 2π − (ln d − μ)² / (2σ²)`: the probability of a duration of `d`
/// samples to within the density's variation over one sample, so it does not depend on the
/// sampling interval's unit (as a density in seconds would: `−ln dt` per segment, which would
/// act as a cost per segment).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Duration {
    /// `μ`: the mean of `ln d` (`d` in samples); `exp(μ)` is the median duration.
    pub log_mean: f64,
    /// `σ > 0`: the standard deviation of `ln d`.
    pub log_std: f64,
}

impl Duration {
    /// `log p(d)` of a duration of `samples ≥ 1` samples (see the type's doc).
    pub fn log_probability(&self, samples: f64) -> f64 {
        let x = samples.ln();
        let z = (x - self.log_mean) / self.log_std;
        -x - self.log_std.ln() - 0.5 * (2.0 * std::f64::consts::PI).ln() - 0.5 * z * z
    }

    /// The median duration in seconds for the sampling interval `dt`.
    pub fn median_seconds(&self, dt: f64) -> f64 {
        self.log_mean.exp() * dt
    }

    /// The weighted maximum a-posteriori fit of `(samples, weight)` pairs: `μ = Σ w ln d /
    /// Σ w` and `σ² = (Σ w (ln d − μ)² + n₀ σ₀²) / (Σ w + n₀)` ([`DURATION_PRIOR_SEGMENTS`],
    /// [`DURATION_PRIOR_STD`]). Without weight, `μ` is `fallback` (the log of a typical
    /// duration) and `σ = σ₀`.
    pub fn fit(weighted: impl Iterator<Item = (f64, f64)> + Clone, fallback: f64) -> Self {
        let (mut total, mut sum) = (0.0, 0.0);
        for (d, w) in weighted.clone() {
            total += w;
            sum += w * d.ln();
        }
        let log_mean = if total > 0.0 { sum / total } else { fallback };
        let spread: f64 = weighted.map(|(d, w)| w * (d.ln() - log_mean).powi(2)).sum();
        let n0 = DURATION_PRIOR_SEGMENTS;
        let variance = (spread + n0 * DURATION_PRIOR_STD * DURATION_PRIOR_STD) / (total + n0);
        Self {
            log_mean,
            log_std: variance.sqrt(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_probability_is_the_log_normal_density() {
        // statrs' log-normal density, an independent implementation.
        use statrs::distribution::{Continuous, LogNormal};
        let duration = Duration {
            log_mean: 3.2,
            log_std: 0.3,
        };
        let reference = LogNormal::new(3.2, 0.3).unwrap();
        for d in [1.0, 10.0, 24.5, 60.0, 400.0] {
            let expected = reference.ln_pdf(d);
            assert!((duration.log_probability(d) - expected).abs() < 1e-12);
        }
    }

    #[test]
    fn the_density_in_samples_sums_to_about_one_over_whole_samples() {
        let duration = Duration {
            log_mean: 40f64.ln(),
            log_std: 0.2,
        };
        let total: f64 = (1..2000)
            .map(|d| duration.log_probability(d as f64).exp())
            .sum();
        assert!((total - 1.0).abs() < 1e-3, "{total}");
    }

    #[test]
    fn fit_is_the_weighted_map_estimate() {
        let data = [(20.0, 1.0), (30.0, 0.5), (25.0, 2.0)];
        let fit = Duration::fit(data.iter().copied(), 0.0);
        let total = 3.5;
        let mean = (20f64.ln() + 0.5 * 30f64.ln() + 2.0 * 25f64.ln()) / total;
        let spread = (20f64.ln() - mean).powi(2)
            + 0.5 * (30f64.ln() - mean).powi(2)
            + 2.0 * (25f64.ln() - mean).powi(2);
        let variance = (spread + 0.25) / (total + 1.0);
        assert!((fit.log_mean - mean).abs() < 1e-12);
        assert!((fit.log_std - variance.sqrt()).abs() < 1e-12);
        let empty = Duration::fit(std::iter::empty(), 2.0);
        assert_eq!(empty.log_mean, 2.0);
        assert!((empty.log_std - DURATION_PRIOR_STD).abs() < 1e-15);
    }
}
