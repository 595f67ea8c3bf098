//! Comparing objectives in the REPORT's words: values equal up to rounding are the same answer,
//! so that a rounding-level change in a kernel does not flip "above" and "below".

/// Objectives closer than this, relative, are the same answer up to rounding.
const SAME_OBJECTIVE: f64 = 1e-9;

/// Whether two finite objectives are equal up to [`SAME_OBJECTIVE`].
pub(crate) fn same(value: f64, other: f64) -> bool {
    value.is_finite()
        && other.is_finite()
        && (value - other).abs() <= SAME_OBJECTIVE * value.abs().max(other.abs())
}

/// Whether objective `value` is at least `other`, counting a difference within
/// [`SAME_OBJECTIVE`] (rounding, not another answer) as equal.
pub(crate) fn at_least(value: f64, other: f64) -> bool {
    value >= other || same(value, other)
}

/// How an objective `value` compares with `other`, in words: equal within [`SAME_OBJECTIVE`]
/// (rounding, not another answer) is "the same as".
pub(crate) fn relative_word(value: f64, other: f64) -> &'static str {
    if same(value, other) || value == other {
        "the same as"
    } else if value > other {
        "above"
    } else {
        "below"
    }
}

/// The annealed objective `value` against the defaults' answer and the truth, in words.
pub(crate) fn against_both(value: f64, defaults: f64, truth: f64) -> String {
    let (first, second) = (relative_word(value, defaults), relative_word(value, truth));
    if first == second {
        format!("{first} both")
    } else {
        format!("{first} the defaults' answer, {second} the truth")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reaching_allows_rounding_only() {
        assert!(at_least(-100.0, -100.0));
        assert!(at_least(-100.0 - 1e-8, -100.0));
        assert!(!at_least(-100.001, -100.0));
        assert!(at_least(5.0, -100.0));
    }

    #[test]
    fn objectives_equal_to_rounding_are_the_same_answer() {
        assert!(at_least(1.0, 1.0 + 1e-12) && at_least(2.0, 1.0) && !at_least(1.0, 2.0));
        // Infinite objectives are never "equal to rounding" of finite ones.
        assert!(!at_least(f64::NEG_INFINITY, 5.0) && at_least(5.0, f64::NEG_INFINITY));
        assert_eq!(relative_word(3.0, f64::NEG_INFINITY), "above");
        assert_eq!(relative_word(f64::INFINITY, f64::INFINITY), "the same as");
        assert_eq!(against_both(2.0, 1.0, 1.5), "above both");
        assert_eq!(against_both(1.0, 2.0, 1.5), "below both");
        assert_eq!(
            against_both(1.5007e4 * (1.0 + 1e-12), 1.5007e4, 1.452e4),
            "the same as the defaults' answer, above the truth"
        );
        assert_eq!(
            against_both(1.2, 1.0, 1.5),
            "above the defaults' answer, below the truth"
        );
    }
}
