//! The short paths a user of the crate takes: a primitive from demonstrations in one call
//! ([`Promp::imitate`], like `ProMP.imitate` of the Python library `movement_primitives`), its
//! mean and variance at a phase or a time ([`Promp::mean_at`], [`Promp::var_at`],
//! [`Promp::mean_at_time`], [`Promp::var_at_time`]) and via points from plain slices
//! ([`ViaPoint::position_with_variances`], [`ViaPoint::velocity_with_variances`]).

use faer::{Mat, MatRef};

use crate::basis::Basis;
use crate::error::{Error, Result};
use crate::projection::Projector;
use crate::promp::{FitOptions, Promp, ViaPoint};
use crate::{DEFAULT_RIDGE, RbfBasis};

/// A diagonal `D × D` covariance from its variances.
fn diagonal(variances: &[f64]) -> Mat<f64> {
    Mat::from_fn(variances.len(), variances.len(), |i, j| {
        if i == j { variances[i] } else { 0.0 }
    })
}

impl ViaPoint {
    /// A position via point `y(phase) = value` with independent variances per dimension
    /// (`Σ* = diag(variances)`), without building a matrix.
    ///
    /// ```
    /// use probseg_promp::ViaPoint;
    /// let via = ViaPoint::position_with_variances(1.0, &[0.3, -0.2], &[1e-6, 1e-6]);
    /// assert_eq!(via.covariance()[(1, 1)], 1e-6);
    /// assert_eq!(via.covariance()[(0, 1)], 0.0);
    /// ```
    pub fn position_with_variances(phase: f64, value: &[f64], variances: &[f64]) -> ViaPoint {
        ViaPoint::position(phase, value.to_vec(), diagonal(variances))
    }

    /// A velocity via point `dy/dz (phase) = value` (per unit phase) with independent variances
    /// per dimension.
    pub fn velocity_with_variances(phase: f64, value: &[f64], variances: &[f64]) -> ViaPoint {
        ViaPoint::velocity(phase, value.to_vec(), diagonal(variances))
    }
}

impl Promp {
    /// A primitive learned from demonstrations in one call: each demonstration (rows = time,
    /// one column per dimension, any number of rows ≥ 2) is projected onto `basis` by the ridge
    /// projection of Eq. 1 with ridge [`DEFAULT_RIDGE`], and [`Promp::fit`] fits `μ, Σ`
    /// (Eq. 2) to the weights with equal sample weights and `options`.
    ///
    /// ```
    /// use faer::Mat;
    /// use probseg_promp::{FitOptions, Promp, RbfBasis};
    ///
    /// let demo = |n: usize, lift: f64| {
    ///     Mat::from_fn(n, 1, |t, _| lift + (3.0 * t as f64 / (n - 1) as f64).sin())
    /// };
    /// let demos = [demo(40, 0.0), demo(55, 0.2), demo(70, 0.1)];
    /// let primitive = Promp::imitate(
    ///     RbfBasis::new(6, 0.5)?,
    ///     &demos.iter().map(|d| d.as_ref()).collect::<Vec<_>>(),
    ///     &FitOptions::new(1).regularization(1e-4),
    /// )?;
    /// // The mean at the end of the movement is the demonstrations' mean end, sin 3 + 0.1,
    /// // to the accuracy of six basis functions.
    /// assert!((primitive.mean_at(1.0)[0] - (3f64.sin() + 0.1)).abs() < 5e-2);
    /// # Ok::<(), probseg_promp::Error>(())
    /// ```
    ///
    /// # Errors
    /// [`Error::NoSamples`] without demonstrations, [`Error::DimensionMismatch`] when they do
    /// not all have the columns of the first (or `options.noise` has another length),
    /// [`Error::TooShort`] for a demonstration of fewer than 2 rows, and those of
    /// [`Promp::fit`] (e.g. fewer demonstrations than weights with `regularization = 0`).
    pub fn imitate(
        basis: RbfBasis,
        demonstrations: &[MatRef<'_, f64>],
        options: &FitOptions,
    ) -> Result<Promp> {
        let first = demonstrations.first().ok_or(Error::NoSamples)?;
        let dims = first.ncols();
        let size = dims * basis.count();
        let projector = Projector::new(basis.clone(), DEFAULT_RIDGE)?;
        let mut weights = Mat::<f64>::zeros(demonstrations.len(), size);
        let mut row = vec![0.0; size];
        for (i, demonstration) in demonstrations.iter().enumerate() {
            if demonstration.ncols() != dims {
                return Err(Error::DimensionMismatch {
                    what: "demonstration columns",
                    expected: dims,
                    found: demonstration.ncols(),
                });
            }
            projector.project_into(*demonstration, &mut row)?;
            for (k, &w) in row.iter().enumerate() {
                weights[(i, k)] = w;
            }
        }
        let equal = vec![1.0; demonstrations.len()];
        Promp::fit(basis, dims, weights.as_ref(), &equal, options)
    }

    /// The mean position `Φ(z)ᵀ μ` at phase `z ∈ [0, 1]`, one value per dimension.
    pub fn mean_at(&self, phase: f64) -> Vec<f64> {
        let size = self.basis().count();
        let mut features = vec![0.0; size];
        self.basis().eval(phase, &mut features);
        self.mean()
            .chunks_exact(size)
            .map(|weights| weights.iter().zip(&features).map(|(w, f)| w * f).sum())
            .collect()
    }

    /// The variance of the position at phase `z` per dimension, including the observation noise:
    /// the diagonal of `Φ(z)ᵀ Σ Φ(z) + Σ_y`.
    pub fn var_at(&self, phase: f64) -> Vec<f64> {
        let size = self.basis().count();
        let mut features = vec![0.0; size];
        self.basis().eval(phase, &mut features);
        let covariance = self.covariance();
        (0..self.dims())
            .map(|d| {
                let block = d * size;
                let mut value = self.noise()[d];
                for b in 0..size {
                    for c in 0..size {
                        value += features[b] * covariance[(block + b, block + c)] * features[c];
                    }
                }
                value
            })
            .collect()
    }

    /// [`Promp::mean_at`] at time `t` of a movement lasting `duration` (phase `t / duration`,
    /// clamped to `[0, 1]`), in the units of both.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `duration` is positive and finite.
    pub fn mean_at_time(&self, t: f64, duration: f64) -> Result<Vec<f64>> {
        Ok(self.mean_at(time_phase(t, duration)?))
    }

    /// [`Promp::var_at`] at time `t` of a movement lasting `duration`.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `duration` is positive and finite.
    pub fn var_at_time(&self, t: f64, duration: f64) -> Result<Vec<f64>> {
        Ok(self.var_at(time_phase(t, duration)?))
    }
}

/// The phase of time `t` in a movement of `duration`, clamped to `[0, 1]`.
fn time_phase(t: f64, duration: f64) -> Result<f64> {
    if !(duration.is_finite() && duration > 0.0) {
        return Err(Error::InvalidParameter {
            name: "duration",
            value: duration,
            reason: "must be positive and finite",
        });
    }
    Ok((t / duration).clamp(0.0, 1.0))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn demo(n: usize, lift: f64, bend: f64) -> Mat<f64> {
        Mat::from_fn(n, 2, |t, d| {
            let z = t as f64 / (n - 1) as f64;
            if d == 0 {
                lift + (2.5 * z).sin()
            } else {
                bend * z * z - lift
            }
        })
    }

    #[test]
    fn imitate_equals_projecting_and_fitting_by_hand() {
        let demos = [demo(30, 0.0, 1.0), demo(45, 0.3, 0.8), demo(61, -0.2, 1.3)];
        let basis = RbfBasis::new(5, 0.5).unwrap();
        let options = FitOptions::new(2)
            .regularization(1e-4)
            .noise(vec![1e-3, 2e-3]);
        let views: Vec<MatRef<'_, f64>> = demos.iter().map(|d| d.as_ref()).collect();
        let once = Promp::imitate(basis.clone(), &views, &options).unwrap();
        // The manual path: project each, stack, fit with equal weights.
        let projector = Projector::new(basis.clone(), DEFAULT_RIDGE).unwrap();
        let rows: Vec<Vec<f64>> = demos
            .iter()
            .map(|d| projector.project(d.as_ref()).unwrap())
            .collect();
        let weights = Mat::from_fn(3, 10, |i, k| rows[i][k]);
        let manual = Promp::fit(basis, 2, weights.as_ref(), &[1.0; 3], &options).unwrap();
        assert_eq!(once, manual);
    }

    #[test]
    fn imitate_refuses_what_it_cannot_fit() {
        let basis = RbfBasis::new(4, 0.5).unwrap();
        let options = FitOptions::new(2);
        assert!(matches!(
            Promp::imitate(basis.clone(), &[], &options),
            Err(Error::NoSamples)
        ));
        let narrow = Mat::<f64>::zeros(10, 1);
        let wide = demo(10, 0.0, 1.0);
        assert!(matches!(
            Promp::imitate(basis, &[wide.as_ref(), narrow.as_ref()], &options),
            Err(Error::DimensionMismatch { .. })
        ));
    }

    #[test]
    fn mean_and_variance_at_a_phase_agree_with_the_per_step_ones() {
        let demos = [demo(30, 0.0, 1.0), demo(45, 0.3, 0.8), demo(61, -0.2, 1.3)];
        let views: Vec<MatRef<'_, f64>> = demos.iter().map(|d| d.as_ref()).collect();
        let options = FitOptions::new(2).regularization(1e-3);
        let primitive = Promp::imitate(RbfBasis::new(5, 0.5).unwrap(), &views, &options).unwrap();
        let n = 21;
        let means = primitive.mean_trajectory(n).unwrap();
        let covariances = primitive.step_covariances(n).unwrap();
        for t in 0..n {
            let z = t as f64 / (n - 1) as f64;
            let (mean, var) = (primitive.mean_at(z), primitive.var_at(z));
            for d in 0..2 {
                assert!((mean[d] - means[(t, d)]).abs() < 1e-12, "t {t} d {d}");
                assert!(
                    (var[d] - covariances[t][(d, d)]).abs() < 1e-12,
                    "t {t} d {d}"
                );
            }
            // Time: a movement of 2 s sampled at the same phases.
            let at_time = primitive.mean_at_time(2.0 * z, 2.0).unwrap();
            assert_eq!(at_time, mean);
        }
        assert_eq!(
            primitive.var_at_time(5.0, 2.0).unwrap(),
            primitive.var_at(1.0)
        );
        assert!(primitive.mean_at_time(0.5, 0.0).is_err());
    }

    #[test]
    fn a_via_point_from_slices_conditions_like_one_from_a_matrix() {
        let demos = [demo(30, 0.0, 1.0), demo(45, 0.3, 0.8), demo(61, -0.2, 1.3)];
        let views: Vec<MatRef<'_, f64>> = demos.iter().map(|d| d.as_ref()).collect();
        let primitive = Promp::imitate(
            RbfBasis::new(5, 0.5).unwrap(),
            &views,
            &FitOptions::new(2).regularization(1e-3),
        )
        .unwrap();
        let from_slices = ViaPoint::position_with_variances(0.5, &[0.4, 0.1], &[1e-6, 1e-6]);
        let from_matrix = ViaPoint::position(
            0.5,
            vec![0.4, 0.1],
            Mat::from_fn(2, 2, |i, j| if i == j { 1e-6 } else { 0.0 }),
        );
        let conditioned = primitive.condition(&[from_slices]).unwrap();
        assert_eq!(conditioned, primitive.condition(&[from_matrix]).unwrap());
        let at = conditioned.mean_at(0.5);
        assert!(
            (at[0] - 0.4).abs() < 1e-3 && (at[1] - 0.1).abs() < 1e-3,
            "{at:?}"
        );
    }
}
