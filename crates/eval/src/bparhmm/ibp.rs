//! The two-parameter Indian buffet process (Ghahramani, Griffiths & Sollich 2007), the
//! marginal of the beta process feature prior of Fox et al. 2014 (Sec. 3.1), with mass `γ`
//! and concentration `c`.

use statrs::function::gamma::ln_gamma;
use std::collections::HashMap;

/// `Σ_{i=1}^{N} c / (c + i − 1)`: the expected number of features is `γ` times this.
pub(crate) fn harmonic(sequences: usize, concentration: f64) -> f64 {
    (0..sequences)
        .map(|i| concentration / (concentration + i as f64))
        .sum()
}

/// `ln P([F] | γ, c)` of the equivalence class (left-ordered form) of a binary feature
/// matrix whose columns are given by `columns` (each of length `N`; all-zero columns are
/// ignored):
/// `K₊ ln(γ c) − Σ_h ln K_h! − γ Σ_i c/(c+i−1) + Σ_k [ln Γ(m_k) + ln Γ(N − m_k + c) − ln Γ(N + c)]`,
/// `K_h` the number of columns with history `h`.
pub(crate) fn log_prior(
    columns: &[Vec<bool>],
    sequences: usize,
    mass: f64,
    concentration: f64,
) -> f64 {
    let n = sequences as f64;
    let mut histories: HashMap<&[bool], usize> = HashMap::new();
    let mut value = 0.0;
    let mut used = 0usize;
    for column in columns {
        let m = column.iter().filter(|&&b| b).count();
        if m == 0 {
            continue;
        }
        used += 1;
        *histories.entry(column.as_slice()).or_default() += 1;
        value += ln_gamma(m as f64) + ln_gamma(n - m as f64 + concentration)
            - ln_gamma(n + concentration);
    }
    let repeats: f64 = histories
        .values()
        .map(|&count| ln_gamma(count as f64 + 1.0))
        .sum();
    value + used as f64 * (mass * concentration).ln()
        - repeats
        - mass * harmonic(sequences, concentration)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn ln_poisson(k: usize, lambda: f64) -> f64 {
        k as f64 * lambda.ln() - lambda - ln_gamma(k as f64 + 1.0)
    }

    fn ln_choose(n: usize, k: usize) -> f64 {
        ln_gamma(n as f64 + 1.0) - ln_gamma(k as f64 + 1.0) - ln_gamma((n - k) as f64 + 1.0)
    }

    /// Columns for given counts of each history (histories are the non-zero bit patterns of
    /// `n` sequences, pattern `p` has bit `i` set when sequence `i` has the feature).
    fn columns_from_counts(n: usize, counts: &[usize]) -> Vec<Vec<bool>> {
        let mut columns = Vec::new();
        for (index, &count) in counts.iter().enumerate() {
            let pattern = index + 1;
            for _ in 0..count {
                columns.push((0..n).map(|i| pattern >> i & 1 == 1).collect());
            }
        }
        columns
    }

    /// N = 2 from the generative process: customer 1 takes Poisson(γ) dishes; customer 2
    /// takes each with probability 1/(1 + c) and Poisson(γc/(1 + c)) new ones. The counts of
    /// the histories (1,0), (0,1), (1,1) identify the class.
    #[test]
    fn two_sequences_match_the_generative_process() {
        for &(mass, concentration) in &[(1.0f64, 1.0f64), (2.3, 0.4), (0.7, 5.0)] {
            for n10 in 0..6 {
                for n01 in 0..6 {
                    for n11 in 0..6 {
                        let first = n10 + n11;
                        let expected = ln_poisson(first, mass)
                            + ln_choose(first, n11)
                            + n11 as f64 * (1.0f64 / (1.0 + concentration)).ln()
                            + n10 as f64 * (concentration / (1.0f64 + concentration)).ln()
                            + ln_poisson(n01, mass * concentration / (1.0 + concentration));
                        // Patterns: 1 = (1,0), 2 = (0,1), 3 = (1,1).
                        let columns = columns_from_counts(2, &[n10, n01, n11]);
                        let ours = log_prior(&columns, 2, mass, concentration);
                        assert!(
                            (ours - expected).abs() < 1e-10,
                            "({n10},{n01},{n11}): {ours} vs {expected}"
                        );
                    }
                }
            }
        }
    }

    /// N = 3: the class probabilities over every combination of history counts (up to a
    /// truncation whose tail is negligible) sum to one, and the mean number of features is
    /// `γ Σ_i c/(c + i − 1)`.
    #[test]
    fn three_sequences_sum_to_one_with_the_right_mean() {
        let (mass, concentration): (f64, f64) = (0.4, 1.7);
        let max = 6;
        let mut total = 0.0;
        let mut mean_features = 0.0;
        let mut counts = [0usize; 7];
        let combinations = (max + 1usize).pow(7);
        for mut code in 0..combinations {
            for c in counts.iter_mut() {
                *c = code % (max + 1);
                code /= max + 1;
            }
            let columns = columns_from_counts(3, &counts);
            let p = log_prior(&columns, 3, mass, concentration).exp();
            total += p;
            mean_features += p * columns.len() as f64;
        }
        assert!((total - 1.0).abs() < 1e-6, "total {total}");
        let expected = mass * harmonic(3, concentration);
        assert!(
            (mean_features - expected).abs() < 1e-4,
            "{mean_features} vs {expected}"
        );
    }

    #[test]
    fn empty_columns_are_ignored() {
        let with_empty = vec![vec![true, false], vec![false, false]];
        let without = vec![vec![true, false]];
        assert_eq!(
            log_prior(&with_empty, 2, 1.0, 1.0),
            log_prior(&without, 2, 1.0, 1.0)
        );
    }
}
