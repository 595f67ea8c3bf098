//! Small dense kernels on row-major `n × n` buffers for the `D × D` and `Dr × Dr` matrices of
//! the MNIW model.
//!
//! The matrices here are tiny (2 × 2 to 24 × 24) and are factorised thousands of times per
//! sweep; a hand-written Cholesky on a flat buffer avoids the per-call allocation and dispatch
//! of a general library, which dominates at these sizes. faer is the reference in the tests.

/// In-place lower Cholesky factor `A = L Lᵀ` of a symmetric positive definite row-major
/// `n × n` matrix (only the lower triangle is read; the upper triangle is zeroed).
/// Returns `false` when `A` is not (numerically) positive definite.
pub(crate) fn cholesky_in_place(a: &mut [f64], n: usize) -> bool {
    for j in 0..n {
        let mut diagonal = a[j * n + j];
        for k in 0..j {
            diagonal -= a[j * n + k] * a[j * n + k];
        }
        if !(diagonal > 0.0 && diagonal.is_finite()) {
            return false;
        }
        let diagonal = diagonal.sqrt();
        a[j * n + j] = diagonal;
        for i in j + 1..n {
            let mut sum = a[i * n + j];
            for k in 0..j {
                sum -= a[i * n + k] * a[j * n + k];
            }
            a[i * n + j] = sum / diagonal;
        }
        for i in 0..j {
            a[i * n + j] = 0.0;
        }
    }
    true
}

/// `Σ ln L_ii` of a lower Cholesky factor: half the log-determinant of `L Lᵀ`.
pub(crate) fn half_log_det(l: &[f64], n: usize) -> f64 {
    (0..n).map(|i| l[i * n + i].ln()).sum()
}

/// Solves `L X = B` in place; `B` is row-major `n × columns`.
pub(crate) fn solve_lower(l: &[f64], n: usize, b: &mut [f64], columns: usize) {
    for i in 0..n {
        for k in 0..i {
            let factor = l[i * n + k];
            if factor != 0.0 {
                for c in 0..columns {
                    b[i * columns + c] -= factor * b[k * columns + c];
                }
            }
        }
        let diagonal = l[i * n + i];
        for c in 0..columns {
            b[i * columns + c] /= diagonal;
        }
    }
}

/// Solves `Lᵀ X = B` in place; `B` is row-major `n × columns`.
pub(crate) fn solve_lower_transpose(l: &[f64], n: usize, b: &mut [f64], columns: usize) {
    for i in (0..n).rev() {
        for k in i + 1..n {
            let factor = l[k * n + i];
            if factor != 0.0 {
                for c in 0..columns {
                    b[i * columns + c] -= factor * b[k * columns + c];
                }
            }
        }
        let diagonal = l[i * n + i];
        for c in 0..columns {
            b[i * columns + c] /= diagonal;
        }
    }
}

/// Multivariate log-gamma `ln Γ_D(a) = D(D−1)/4 ln π + Σ_{j=1}^{D} ln Γ(a + (1 − j)/2)`.
pub(crate) fn ln_multivariate_gamma(a: f64, d: usize) -> f64 {
    let d_f = d as f64;
    d_f * (d_f - 1.0) / 4.0 * std::f64::consts::PI.ln()
        + (1..=d)
            .map(|j| statrs::function::gamma::ln_gamma(a + (1.0 - j as f64) / 2.0))
            .sum::<f64>()
}

#[cfg(test)]
mod tests {
    use super::*;
    use faer::linalg::solvers::Solve;
    use faer::{Mat, Side};
    use proptest::prelude::*;

    fn spd(n: usize, values: &[f64]) -> Vec<f64> {
        // A = B Bᵀ + n I from arbitrary B.
        let b = Mat::from_fn(n, n, |i, j| values[(i * n + j) % values.len()]);
        let a = &b * b.transpose() + Mat::<f64>::identity(n, n) * (n as f64);
        (0..n * n).map(|k| a[(k / n, k % n)]).collect()
    }

    proptest! {
        #[test]
        fn cholesky_and_solves_match_faer(n in 1usize..7, values in prop::collection::vec(-2.0f64..2.0, 49), rhs in prop::collection::vec(-3.0f64..3.0, 21)) {
            let a = spd(n, &values);
            let mut l = a.clone();
            prop_assert!(cholesky_in_place(&mut l, n));
            let a_mat = Mat::from_fn(n, n, |i, j| a[i * n + j]);
            let llt = a_mat.llt(Side::Lower).unwrap();
            let reference = llt.L();
            for i in 0..n { for j in 0..n {
                let expected = if j <= i { reference[(i, j)] } else { 0.0 };
                prop_assert!((l[i * n + j] - expected).abs() < 1e-10);
            }}
            let log_det = 2.0 * half_log_det(&l, n);
            let expected_log_det = a_mat.determinant().ln();
            prop_assert!((log_det - expected_log_det).abs() < 1e-9);
            // L Lᵀ x = b by two triangular solves against faer's solve.
            let columns = 3;
            let mut b: Vec<f64> = (0..n * columns).map(|k| rhs[k % rhs.len()]).collect();
            let b_mat = Mat::from_fn(n, columns, |i, c| b[i * columns + c]);
            solve_lower(&l, n, &mut b, columns);
            solve_lower_transpose(&l, n, &mut b, columns);
            let x = llt.solve(&b_mat);
            for i in 0..n { for c in 0..columns {
                prop_assert!((b[i * columns + c] - x[(i, c)]).abs() < 1e-9);
            }}
        }
    }

    #[test]
    fn non_positive_definite_is_rejected() {
        let mut a = vec![1.0, 2.0, 2.0, 1.0];
        assert!(!cholesky_in_place(&mut a, 2));
        let mut nan = vec![f64::NAN];
        assert!(!cholesky_in_place(&mut nan, 1));
    }

    #[test]
    fn multivariate_gamma_reduces_to_gamma_and_recursion() {
        let a = 3.7;
        assert!((ln_multivariate_gamma(a, 1) - statrs::function::gamma::ln_gamma(a)).abs() < 1e-12);
        // Γ_2(a) = √π Γ(a) Γ(a − 1/2).
        let expected = std::f64::consts::PI.sqrt().ln()
            + statrs::function::gamma::ln_gamma(a)
            + statrs::function::gamma::ln_gamma(a - 0.5);
        assert!((ln_multivariate_gamma(a, 2) - expected).abs() < 1e-12);
    }
}
