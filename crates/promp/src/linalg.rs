//! Small dense kernels on flat row-major `size × size` buffers: a Cholesky factorisation, the
//! log-determinant it gives and the two triangular solves with its factor.
//!
//! For matrices of a few to a few dozen rows that are factorised very often (the `D × D`
//! per-step covariances of [`crate::StepMarginals`], the MNIW matrices of the BP-AR-HMM
//! baseline in `probseg-eval`): a loop on a flat buffer avoids the allocation and dispatch of a
//! general library, which dominate at these sizes. Larger matrices go through faer, which is
//! the reference in the tests.

/// In-place lower Cholesky factor `A = L Lᵀ` of a symmetric positive definite row-major
/// `size × size` matrix (Cholesky–Banachiewicz, row by row). Only the lower triangle is read;
/// on success the lower triangle holds `L` and the strict upper triangle is zeroed.
///
/// Returns `false` when `A` is not (numerically) positive definite: a pivot that is not
/// positive and finite (NaN entries included). The buffer is then partly overwritten.
///
/// ```
/// use probseg_promp::linalg::cholesky_in_place;
/// // [[4, 2], [2, 5]] = L Lᵀ with L = [[2, 0], [1, 2]].
/// let mut matrix = [4.0, 2.0, 2.0, 5.0];
/// assert!(cholesky_in_place(&mut matrix, 2));
/// assert_eq!(matrix, [2.0, 0.0, 1.0, 2.0]);
/// assert!(!cholesky_in_place(&mut [1.0, 2.0, 2.0, 1.0], 2)); // indefinite
/// ```
///
/// # Panics
/// If `matrix` holds fewer than `size²` values.
#[inline]
pub fn cholesky_in_place(matrix: &mut [f64], size: usize) -> bool {
    debug_assert_eq!(matrix.len(), size * size);
    for j in 0..size {
        let mut diagonal = matrix[j * size + j];
        for k in 0..j {
            diagonal -= matrix[j * size + k] * matrix[j * size + k];
        }
        if !(diagonal > 0.0 && diagonal.is_finite()) {
            return false;
        }
        let pivot = diagonal.sqrt();
        matrix[j * size + j] = pivot;
        for i in (j + 1)..size {
            let mut value = matrix[i * size + j];
            for k in 0..j {
                value -= matrix[i * size + k] * matrix[j * size + k];
            }
            matrix[i * size + j] = value / pivot;
        }
        for k in (j + 1)..size {
            matrix[j * size + k] = 0.0;
        }
    }
    true
}

/// `Σ_i ln L_ii` of a lower Cholesky factor (row-major `size × size`): half the
/// log-determinant of `L Lᵀ`.
///
/// # Panics
/// If `lower` holds fewer than `size²` values.
#[inline]
pub fn half_log_det(lower: &[f64], size: usize) -> f64 {
    (0..size).map(|i| lower[i * size + i].ln()).sum()
}

/// Solves `L X = B` in place by forward substitution: `lower` is a lower triangular
/// row-major `size × size` factor (its strict upper triangle is not read), `rhs` holds `B`
/// (row-major `size × columns`) and is overwritten by `X`.
///
/// # Panics
/// If `lower` holds fewer than `size²` values or `rhs` fewer than `size · columns`.
#[inline]
pub fn solve_lower(lower: &[f64], size: usize, rhs: &mut [f64], columns: usize) {
    for i in 0..size {
        for k in 0..i {
            let factor = lower[i * size + k];
            if factor != 0.0 {
                for c in 0..columns {
                    rhs[i * columns + c] -= factor * rhs[k * columns + c];
                }
            }
        }
        let diagonal = lower[i * size + i];
        for c in 0..columns {
            rhs[i * columns + c] /= diagonal;
        }
    }
}

/// Solves `Lᵀ X = B` in place by back substitution, with `lower`, `rhs` and the panics as in
/// [`solve_lower`]. After [`solve_lower`], this completes the solve of `L Lᵀ X = B`.
#[inline]
pub fn solve_lower_transpose(lower: &[f64], size: usize, rhs: &mut [f64], columns: usize) {
    for i in (0..size).rev() {
        for k in i + 1..size {
            let factor = lower[k * size + i];
            if factor != 0.0 {
                for c in 0..columns {
                    rhs[i * columns + c] -= factor * rhs[k * columns + c];
                }
            }
        }
        let diagonal = lower[i * size + i];
        for c in 0..columns {
            rhs[i * columns + c] /= diagonal;
        }
    }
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
        let mut zero = vec![0.0];
        assert!(!cholesky_in_place(&mut zero, 1));
    }

    #[test]
    fn only_the_lower_triangle_is_read() {
        // The upper triangle holds garbage: the factor is that of the symmetric lower part.
        let mut matrix = [4.0, 99.0, 2.0, 5.0];
        assert!(cholesky_in_place(&mut matrix, 2));
        assert_eq!(matrix, [2.0, 0.0, 1.0, 2.0]);
    }
}
