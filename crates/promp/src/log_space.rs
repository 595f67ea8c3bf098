//! Sums of probabilities held as logarithms, for the crates that work in log space (the
//! segment graph's messages, the mixtures' responsibilities, the E-step's `log p(s | Θ)`).

/// `ln Σ_i exp(values_i)`, exact for any magnitude: with `m = max_i values_i` it computes
/// `m + ln Σ_i exp(values_i − m)`, so the largest term is `exp(0) = 1` and none overflows or
/// underflows to a zero sum (probabilities of `exp(-10⁶)` add up correctly).
///
/// `−∞` (a sum of zero probabilities) for no values or when every value is `−∞`; `+∞` when one
/// value is `+∞`; NaN when a value is NaN and the others are finite.
///
/// ```
/// // exp(-1e6) underflows to 0, its logarithm does not.
/// let values = [-1e6, -1e6 + 2f64.ln()];
/// assert!((probseg_promp::log_sum_exp(&values) - (-1e6 + 3f64.ln())).abs() < 1e-9);
/// assert_eq!(probseg_promp::log_sum_exp(&[]), f64::NEG_INFINITY);
/// ```
#[inline]
pub fn log_sum_exp(values: &[f64]) -> f64 {
    log_sum_exp_iter(values.iter().copied())
}

/// [`log_sum_exp`] of values computed on the fly, without collecting them: the iterator is
/// walked twice (once for the maximum, once for the sum), so it should be cheap to clone and
/// to evaluate, e.g. a `map` over slices. Same result, bit for bit, as [`log_sum_exp`] of the
/// collected values.
///
/// ```
/// let factors = [-3.0, -1.0];
/// let messages = [-2.0, -4.0];
/// let sum = probseg_promp::log_sum_exp_iter(factors.iter().zip(&messages).map(|(f, m)| f + m));
/// assert_eq!(sum, probseg_promp::log_sum_exp(&[-5.0, -5.0]));
/// ```
#[inline]
pub fn log_sum_exp_iter(values: impl Iterator<Item = f64> + Clone) -> f64 {
    let max = values.clone().fold(f64::NEG_INFINITY, f64::max);
    if !max.is_finite() {
        return max;
    }
    max + values.map(|value| (value - max).exp()).sum::<f64>().ln()
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn log_sum_exp_matches_the_direct_sum(values in prop::collection::vec(-30.0f64..30.0, 1..20)) {
            // In this range exp neither overflows nor underflows: sum the probabilities.
            let direct = values.iter().map(|v| v.exp()).sum::<f64>().ln();
            let log_space = log_sum_exp(&values);
            prop_assert!((log_space - direct).abs() <= 1e-12 * direct.abs().max(1.0));
            prop_assert_eq!(log_space, log_sum_exp_iter(values.iter().copied()));
        }

        #[test]
        fn log_sum_exp_is_shift_equivariant(values in prop::collection::vec(-30.0f64..30.0, 1..20), shift in -1e6f64..1e6) {
            // ln Σ exp(v + c) = c + ln Σ exp(v), also where exp(v + c) under- or overflows.
            let shifted: Vec<f64> = values.iter().map(|v| v + shift).collect();
            let expected = shift + values.iter().map(|v| v.exp()).sum::<f64>().ln();
            prop_assert!((log_sum_exp(&shifted) - expected).abs() <= 1e-9 * expected.abs().max(1.0));
        }
    }

    #[test]
    fn log_sum_exp_is_exact_far_below_underflow() {
        let values = [-1e6, -1e6 + 2f64.ln()];
        assert_eq!(values[0].exp(), 0.0); // probability space would underflow
        let expected = -1e6 + 3f64.ln();
        assert!((log_sum_exp(&values) - expected).abs() < 1e-9);
        assert!((log_sum_exp_iter(values.iter().copied()) - expected).abs() < 1e-9);
        assert_eq!(log_sum_exp_iter(std::iter::empty()), f64::NEG_INFINITY);
    }

    #[test]
    fn zero_and_infinite_probabilities() {
        assert_eq!(log_sum_exp(&[]), f64::NEG_INFINITY);
        assert_eq!(log_sum_exp(&[f64::NEG_INFINITY; 3]), f64::NEG_INFINITY);
        // A zero probability does not change the sum.
        assert_eq!(log_sum_exp(&[f64::NEG_INFINITY, -2.5]), -2.5);
        assert_eq!(log_sum_exp(&[1.0, f64::INFINITY]), f64::INFINITY);
        assert!(log_sum_exp(&[1.0, f64::NAN]).is_nan());
    }
}
