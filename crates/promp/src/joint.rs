//! The exact marginal likelihood of a whole segment under a primitive, with the correlation
//! between time steps that the shared weights induce (beyond the paper, which treats the steps
//! as independent).

use crate::error::{Error, Result, check_finite_matrix};
use crate::promp::Promp;
use faer::linalg::solvers::Solve;
use faer::{Mat, MatRef, Side};

/// `ln(2π)`.
const LN_2PI: f64 = 1.837_877_066_409_345_5;

/// Everything the joint likelihood needs for one `(rows, primitive)` pair.
///
/// With the weights integrated out, a segment `s` (its rows stacked per dimension) is
/// `N(s | Φ μ, Φ Σ Φᵀ + Σ_y ⊗ I_n)`, `Φ = I_D ⊗ F` for the `n × B` feature rows `F`. By the
/// matrix determinant lemma and Woodbury, with `Σ = L Lᵀ`, `A = Φᵀ Σ_y⁻¹ Φ` and the Cholesky
/// factor of `C = I + Lᵀ A L`:
///
/// `ln p(s|θ) = -½ [n D ln 2π + n Σ_d ln σ²_d + ln det C + rᵀ Σ_y⁻¹ r − uᵀ C⁻¹ u]`,
/// `r = s − Φ μ`, `u = Lᵀ Φᵀ Σ_y⁻¹ r`.
///
/// `ln det C` penalises every segment for the freedom of its weights (an Occam factor that the
/// per-step product of the paper does not have), so a finer segmentation must explain the
/// data better by more than the cost of its extra weight vectors. No inverse is formed: `C`
/// is factored once per `(rows, primitive)` and each segment costs `O(n D B + (D B)²)`.
#[derive(Clone, Debug)]
pub struct JointMarginal {
    dims: usize,
    size: usize,
    features: Mat<f64>,
    mean: Vec<f64>,
    noise: Vec<f64>,
    factor: Mat<f64>,
    chol_c: faer::linalg::solvers::Llt<f64>,
    constant: f64,
}

impl Promp {
    /// The joint marginal for the given feature rows (`n × B`, the rows of the segment that
    /// are scored, their phases over the whole segment).
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `features.ncols()` is not `B`, [`Error::NonFinite`] for
    /// a non-finite feature, [`Error::NotPositiveDefinite`] if `C` cannot be factored.
    pub fn joint_marginal(&self, features: MatRef<'_, f64>) -> Result<JointMarginal> {
        let size = self.basis().count();
        if features.ncols() != size {
            return Err(Error::DimensionMismatch {
                what: "feature columns",
                expected: size,
                found: features.ncols(),
            });
        }
        check_finite_matrix("features", features)?;
        let dims = self.dims();
        let n = features.nrows();
        let width = dims * size;
        let gram = features.transpose() * features;
        let factor = self.covariance_cholesky().to_owned();
        // A L, A block diagonal with blocks FᵀF / σ²_d.
        let mut al = Mat::<f64>::zeros(width, width);
        for d in 0..dims {
            let block = self.noise()[d].recip() * &gram;
            let rows = factor.subrows(d * size, size);
            let product = &block * rows;
            al.subrows_mut(d * size, size).copy_from(&product);
        }
        let mut c = factor.transpose() * &al;
        for i in 0..width {
            c[(i, i)] += 1.0;
        }
        // Symmetrise against round-off before factoring.
        let c = crate::gaussian::symmetrised(c.as_ref());
        let chol_c = c.llt(Side::Lower).map_err(|_| Error::NotPositiveDefinite {
            what: "joint marginal I + Lᵀ A L",
            index: None,
        })?;
        let l = chol_c.L();
        let log_det_c: f64 = (0..width).map(|i| 2.0 * l[(i, i)].ln()).sum();
        let log_noise: f64 = self.noise().iter().map(|v| v.ln()).sum();
        let constant = -0.5 * (n as f64 * (dims as f64 * LN_2PI + log_noise) + log_det_c);
        Ok(JointMarginal {
            dims,
            size,
            features: features.to_owned(),
            mean: self.mean().to_vec(),
            noise: self.noise().to_vec(),
            factor,
            chol_c,
            constant,
        })
    }
}

impl JointMarginal {
    /// Number of rows `n` it scores.
    pub fn len(&self) -> usize {
        self.features.nrows()
    }

    /// Whether it scores no rows.
    pub fn is_empty(&self) -> bool {
        self.features.nrows() == 0
    }

    /// `ln N(s | Φ μ, Φ Σ Φᵀ + Σ_y ⊗ I)` for `rows` (`n × D`, the scored rows of a segment).
    ///
    /// # Panics
    /// If `rows` is not `n × D` (a programming error: the caller groups segments by length).
    pub fn log_likelihood(&self, rows: MatRef<'_, f64>) -> f64 {
        assert_eq!(rows.nrows(), self.len(), "rows of the joint marginal");
        assert_eq!(rows.ncols(), self.dims, "dimensions of the joint marginal");
        let (n, size) = (self.len(), self.size);
        let mut quadratic = 0.0;
        let mut b = Mat::<f64>::zeros(self.dims * size, 1);
        for d in 0..self.dims {
            let inverse_noise = self.noise[d].recip();
            let mu = &self.mean[d * size..(d + 1) * size];
            for t in 0..n {
                let fit: f64 = (0..size).map(|k| self.features[(t, k)] * mu[k]).sum();
                let r = rows[(t, d)] - fit;
                quadratic += r * r * inverse_noise;
                for k in 0..size {
                    b[(d * size + k, 0)] += self.features[(t, k)] * r * inverse_noise;
                }
            }
        }
        let u = self.factor.transpose() * &b;
        let solved = self.chol_c.solve(&u);
        let correction: f64 = (0..u.nrows()).map(|i| u[(i, 0)] * solved[(i, 0)]).sum();
        self.constant - 0.5 * (quadratic - correction)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::basis::{RbfBasis, feature_matrix};

    /// Dense reference: build the `nD × nD` covariance and evaluate the Gaussian by Cholesky.
    fn dense(promp: &Promp, features: MatRef<'_, f64>, rows: MatRef<'_, f64>) -> f64 {
        let (n, dims, size) = (features.nrows(), promp.dims(), features.ncols());
        let total = n * dims;
        let phi = Mat::from_fn(total, dims * size, |i, j| {
            let (d, t) = (i / n, i % n);
            if j / size == d {
                features[(t, j % size)]
            } else {
                0.0
            }
        });
        let mut cov = &phi * promp.covariance() * phi.transpose();
        for i in 0..total {
            cov[(i, i)] += promp.noise()[i / n];
        }
        let mean = &phi * Mat::from_fn(dims * size, 1, |i, _| promp.mean()[i]);
        let r = Mat::from_fn(total, 1, |i, _| rows[(i % n, i / n)] - mean[(i, 0)]);
        let llt = cov.llt(Side::Lower).unwrap();
        let l = llt.L();
        let log_det: f64 = (0..total).map(|i| 2.0 * l[(i, i)].ln()).sum();
        let solved = llt.solve(&r);
        let quad: f64 = (0..total).map(|i| r[(i, 0)] * solved[(i, 0)]).sum();
        -0.5 * (total as f64 * LN_2PI + log_det + quad)
    }

    #[test]
    fn equals_the_dense_gaussian() {
        let basis = RbfBasis::new(4, 0.5).unwrap();
        let dims = 2;
        let width = dims * 4;
        let mean: Vec<f64> = (0..width).map(|i| (i as f64 * 0.7).sin()).collect();
        let a = Mat::from_fn(width, width, |i, j| ((i * 3 + j * 5) % 7) as f64 * 0.1);
        let mut cov = &a * a.transpose();
        for i in 0..width {
            cov[(i, i)] += 0.05;
        }
        let promp = Promp::new(basis.clone(), dims, mean, cov, vec![0.01, 0.03]).unwrap();
        for n in [2, 5, 17] {
            let features = feature_matrix(&basis, n).unwrap();
            let rows = Mat::from_fn(n, dims, |t, d| (t as f64 * 0.3 + d as f64).cos());
            let joint = promp.joint_marginal(features.as_ref()).unwrap();
            let got = joint.log_likelihood(rows.as_ref());
            let want = dense(&promp, features.as_ref(), rows.as_ref());
            assert!(
                (got - want).abs() <= 1e-9 * want.abs().max(1.0),
                "n {n}: {got} vs {want}"
            );
        }
    }

    #[test]
    fn a_subset_of_rows_is_scored_with_its_own_phases() {
        let basis = RbfBasis::new(3, 0.5).unwrap();
        let promp = Promp::new(
            basis.clone(),
            1,
            vec![0.0, 1.0, 0.5],
            Mat::from_fn(3, 3, |i, j| if i == j { 0.2 } else { 0.05 }),
            vec![0.02],
        )
        .unwrap();
        let features = feature_matrix(&basis, 9).unwrap();
        let scored = features.subrows(1, 8);
        let rows = Mat::from_fn(8, 1, |t, _| t as f64 * 0.1);
        let got = promp
            .joint_marginal(scored)
            .unwrap()
            .log_likelihood(rows.as_ref());
        let want = dense(&promp, scored, rows.as_ref());
        assert!((got - want).abs() <= 1e-9 * want.abs().max(1.0));
    }

    #[test]
    fn wrong_feature_width_is_an_error() {
        let basis = RbfBasis::new(3, 0.5).unwrap();
        let promp = Promp::new(
            basis,
            1,
            vec![0.0; 3],
            Mat::from_fn(3, 3, |i, j| if i == j { 1.0 } else { 0.0 }),
            vec![0.1],
        )
        .unwrap();
        let features = Mat::<f64>::zeros(4, 2);
        assert!(matches!(
            promp.joint_marginal(features.as_ref()),
            Err(Error::DimensionMismatch { .. })
        ));
    }
}
