//! Small dense Gaussian helpers: symmetry checks and Cholesky factors.

use faer::{Mat, MatRef, Side};

use crate::error::{Error, Result};

/// Relative tolerance of the symmetry check.
const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// Checks that `matrix` is square of size `size`, finite and symmetric up to round-off.
pub(crate) fn check_symmetric(
    what: &'static str,
    matrix: MatRef<'_, f64>,
    size: usize,
) -> Result<()> {
    if matrix.nrows() != size {
        return Err(Error::DimensionMismatch {
            what,
            expected: size,
            found: matrix.nrows(),
        });
    }
    if matrix.ncols() != size {
        return Err(Error::DimensionMismatch {
            what,
            expected: size,
            found: matrix.ncols(),
        });
    }
    crate::error::check_finite_matrix(what, matrix)?;
    let mut scale = 0.0f64;
    for j in 0..size {
        for i in 0..size {
            scale = scale.max(matrix[(i, j)].abs());
        }
    }
    for j in 0..size {
        for i in 0..j {
            if (matrix[(i, j)] - matrix[(j, i)]).abs() > SYMMETRY_TOLERANCE * scale {
                return Err(Error::NotPositiveDefinite { what, index: None });
            }
        }
    }
    Ok(())
}

/// `(A + Aᵀ) / 2`.
pub(crate) fn symmetrised(matrix: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(matrix.nrows(), matrix.ncols(), |i, j| {
        0.5 * (matrix[(i, j)] + matrix[(j, i)])
    })
}

/// The lower Cholesky factor `L` of `matrix = L Lᵀ`, or `None` if it is not positive definite.
pub(crate) fn cholesky_lower(matrix: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let llt = matrix.llt(Side::Lower).ok()?;
    let lower = llt.L();
    let factor = Mat::from_fn(matrix.nrows(), matrix.ncols(), |i, j| {
        if j <= i { lower[(i, j)] } else { 0.0 }
    });
    let positive = (0..factor.nrows()).all(|i| factor[(i, i)] > 0.0 && factor[(i, i)].is_finite());
    positive.then_some(factor)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn step_cholesky_reconstructs_and_agrees_with_faer() {
        use crate::marginals::StepMarginals;
        let size = 5;
        let base = Mat::<f64>::from_fn(size, size, |i, j| ((i * 7 + j * 3) % 5) as f64 - 1.5);
        let spd = Mat::<f64>::from_fn(size, size, |i, j| {
            (0..size).map(|k| base[(i, k)] * base[(j, k)]).sum::<f64>()
                + if i == j { 0.5 } else { 0.0 }
        });
        let packed: Vec<f64> = (0..size * size)
            .map(|k| spd[(k / size, k % size)])
            .collect();
        // Two steps: the matrix and 4 times it (L doubles, ln det grows by size · ln 4).
        let steps: Vec<f64> = packed
            .iter()
            .copied()
            .chain(packed.iter().map(|v| 4.0 * v))
            .collect();
        let marginals =
            StepMarginals::from_covariances(size, 2, vec![0.0; 2 * size], steps).unwrap();
        let faer_lower = cholesky_lower(spd.as_ref()).unwrap();
        let faer_log_det: f64 = (0..size).map(|i| 2.0 * faer_lower[(i, i)].ln()).sum();
        for (t, scale) in [(0, 1.0), (1, 2.0)] {
            let lower = marginals.cholesky(t);
            for i in 0..size {
                for j in 0..size {
                    assert!((lower[i * size + j] - scale * faer_lower[(i, j)]).abs() < 1e-12);
                    let product: f64 = (0..size)
                        .map(|k| lower[i * size + k] * lower[j * size + k])
                        .sum();
                    assert!((product - scale * scale * spd[(i, j)]).abs() < 1e-11);
                }
            }
            let expected = faer_log_det + size as f64 * (scale * scale).ln();
            assert!((marginals.log_det(t) - expected).abs() < 1e-12);
        }
        let indefinite = vec![1.0, 0.0, 0.0, 1.0, 1.0, 2.0, 2.0, 1.0];
        assert_eq!(
            StepMarginals::from_covariances(2, 2, vec![0.0; 4], indefinite),
            Err(1)
        );
        assert_eq!(
            StepMarginals::from_covariances(1, 1, vec![0.0], vec![f64::NAN]),
            Err(0)
        );
        assert!(
            cholesky_lower(Mat::from_fn(2, 2, |i, j| [[1.0, 2.0], [2.0, 1.0]][i][j]).as_ref())
                .is_none()
        );
    }

    #[test]
    fn symmetry_check() {
        let symmetric = Mat::from_fn(2, 2, |i, j| [[2.0, 1.0], [1.0, 2.0]][i][j]);
        assert!(check_symmetric("m", symmetric.as_ref(), 2).is_ok());
        let skew = Mat::from_fn(2, 2, |i, j| [[2.0, 1.0], [0.0, 2.0]][i][j]);
        assert!(matches!(
            check_symmetric("m", skew.as_ref(), 2),
            Err(Error::NotPositiveDefinite { .. })
        ));
        assert!(matches!(
            check_symmetric("m", symmetric.as_ref(), 3),
            Err(Error::DimensionMismatch { .. })
        ));
    }
}
