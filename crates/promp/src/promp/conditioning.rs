//! Conditioning a primitive on via points (Paraschos et al. 2013): the desired observations
//! [`ViaPoint`] and [`Promp::condition`].

use faer::linalg::matmul::matmul;
use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Accum, Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use super::Promp;
use crate::basis::Basis;
use crate::error::{Error, Result, check_finite_slice};
use crate::gaussian::{check_symmetric, cholesky_lower, symmetrised};

/// What a [`ViaPoint`] observes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub enum ViaKind {
    /// The position `y(z) = Φ(z)ᵀ w`.
    Position,
    /// The velocity per unit phase `dy/dz = Φ'(z)ᵀ w` (multiply a velocity per time step by
    /// `n - 1` to get it).
    Velocity,
}

/// A desired observation `y* ~ N(value, covariance)` at a phase, for [`Promp::condition`].
/// Validated when used.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ViaPoint {
    kind: ViaKind,
    phase: f64,
    value: Vec<f64>,
    #[serde(with = "crate::serde_mat")]
    covariance: Mat<f64>,
}

impl ViaPoint {
    /// A position via point: `y(phase) = value` with covariance `Σ*` (`D × D`).
    pub fn position(phase: f64, value: Vec<f64>, covariance: Mat<f64>) -> ViaPoint {
        ViaPoint {
            kind: ViaKind::Position,
            phase,
            value,
            covariance,
        }
    }

    /// A velocity via point: `dy/dz (phase) = value` (per unit phase) with covariance `Σ*`,
    /// using the basis derivative.
    pub fn velocity(phase: f64, value: Vec<f64>, covariance: Mat<f64>) -> ViaPoint {
        ViaPoint {
            kind: ViaKind::Velocity,
            phase,
            value,
            covariance,
        }
    }

    /// Position or velocity.
    pub fn kind(&self) -> ViaKind {
        self.kind
    }

    /// The phase `z ∈ [0, 1]`.
    pub fn phase(&self) -> f64 {
        self.phase
    }

    /// The desired value (length `D`).
    pub fn value(&self) -> &[f64] {
        &self.value
    }

    /// Its covariance `Σ*` (`D × D`).
    pub fn covariance(&self) -> MatRef<'_, f64> {
        self.covariance.as_ref()
    }
}

impl Promp {
    /// Observation matrix column block for one via point: `D·B × D`, column `d` holds `φ(z)`
    /// (or `φ'(z)`) in rows `d·B .. (d+1)·B`.
    fn write_observation(&self, via: &ViaPoint, columns: &mut Mat<f64>, offset: usize) {
        let size = self.basis.count();
        let mut values = vec![0.0; size];
        match via.kind {
            ViaKind::Position => self.basis.eval(via.phase, &mut values),
            ViaKind::Velocity => self.basis.deriv(via.phase, &mut values),
        }
        for d in 0..self.dims {
            for b in 0..size {
                columns[(d * size + b, offset + d)] = values[b];
            }
        }
    }

    /// Conditions on several via points at once (Bayesian Gaussian update). With the stacked
    /// observation matrix `H = [H_1 … H_m]` (`H_k = I_D ⊗ φ(z_k)`, or `φ'(z_k)` for velocities),
    /// stacked values `y*` and block-diagonal `Σ* = diag(Σ*_1, …, Σ*_m)`:
    ///
    /// `S = Hᵀ Σ H + Σ*`, `μ' = μ + Σ H S⁻¹ (y* - Hᵀ μ)`, `Σ' = Σ - Σ H S⁻¹ Hᵀ Σ`
    ///
    /// (Paraschos et al. 2013). The observation noise `Σ_y` is not added to `S`: `Σ*` is the
    /// desired spread of the via point itself. Computed with the Cholesky factor of `S`;
    /// `Σ_y` is kept. An empty `via` returns a copy. Near-exact via points leave `Σ'` singular in
    /// the directions they fix; when round-off makes it indefinite, a jitter of at most
    /// `1e-8 ×` the mean prior variance is added to its diagonal.
    ///
    /// # Errors
    /// [`Error::InvalidPhase`] (phase outside `[0, 1]`), [`Error::DimensionMismatch`],
    /// [`Error::NonFinite`], [`Error::NotPositiveDefinite`] (a `Σ*_k` with its index, `S`, or a
    /// conditioned `Σ'` still indefinite after the jitter — use a larger `Σ*`).
    pub fn condition(&self, via: &[ViaPoint]) -> Result<Promp> {
        if via.is_empty() {
            return Ok(self.clone());
        }
        let dims = self.dims;
        let size = self.weights_len();
        for (index, point) in via.iter().enumerate() {
            if !(point.phase.is_finite() && (0.0..=1.0).contains(&point.phase)) {
                return Err(Error::InvalidPhase {
                    index,
                    phase: point.phase,
                });
            }
            if point.value.len() != dims {
                return Err(Error::DimensionMismatch {
                    what: "via point value",
                    expected: dims,
                    found: point.value.len(),
                });
            }
            check_finite_slice("via point value", &point.value)?;
            check_symmetric("via point covariance", point.covariance.as_ref(), dims).map_err(
                |error| match error {
                    Error::NotPositiveDefinite { what, .. } => Error::NotPositiveDefinite {
                        what,
                        index: Some(index),
                    },
                    other => other,
                },
            )?;
            if cholesky_lower(point.covariance.as_ref()).is_none() {
                return Err(Error::NotPositiveDefinite {
                    what: "via point covariance",
                    index: Some(index),
                });
            }
        }
        let observations = via.len() * dims;
        let mut observation = Mat::<f64>::zeros(size, observations);
        for (k, point) in via.iter().enumerate() {
            self.write_observation(point, &mut observation, k * dims);
        }
        // Σ H (D·B × m).
        let mut gain_numerator = Mat::<f64>::zeros(size, observations);
        matmul(
            gain_numerator.as_mut(),
            Accum::Replace,
            self.covariance.as_ref(),
            observation.as_ref(),
            1.0,
            Par::Seq,
        );
        // S = Hᵀ Σ H + Σ*.
        let mut innovation = Mat::<f64>::zeros(observations, observations);
        matmul(
            innovation.as_mut(),
            Accum::Replace,
            observation.transpose(),
            gain_numerator.as_ref(),
            1.0,
            Par::Seq,
        );
        let mut residual = Mat::<f64>::zeros(observations, 1);
        for (k, point) in via.iter().enumerate() {
            for d in 0..dims {
                for e in 0..dims {
                    innovation[(k * dims + d, k * dims + e)] += point.covariance[(d, e)];
                }
                let predicted: f64 = (0..size)
                    .map(|i| observation[(i, k * dims + d)] * self.mean[i])
                    .sum();
                residual[(k * dims + d, 0)] = point.value[d] - predicted;
            }
        }
        let innovation = symmetrised(innovation.as_ref());
        let lower = cholesky_lower(innovation.as_ref()).ok_or(Error::NotPositiveDefinite {
            what: "innovation covariance",
            index: None,
        })?;
        // Whitened gain: M = L⁻¹ Hᵀ Σ (m × D·B) and whitened residual L⁻¹ r.
        let mut whitened_gain = gain_numerator.transpose().to_owned();
        solve_lower_triangular_in_place(lower.as_ref(), whitened_gain.as_mut(), Par::Seq);
        solve_lower_triangular_in_place(lower.as_ref(), residual.as_mut(), Par::Seq);
        // μ' = μ + Mᵀ (L⁻¹ r), Σ' = Σ - Mᵀ M.
        let mut mean = self.mean.clone();
        for (i, slot) in mean.iter_mut().enumerate() {
            for j in 0..observations {
                *slot += whitened_gain[(j, i)] * residual[(j, 0)];
            }
        }
        let mut covariance = self.covariance.clone();
        matmul(
            covariance.as_mut(),
            Accum::Add,
            whitened_gain.transpose(),
            whitened_gain.as_ref(),
            -1.0,
            Par::Seq,
        );
        // Exact via points leave Σ' singular in the directions they fix, and round-off can make
        // it slightly indefinite there. Symmetrise, and if the Cholesky factorisation fails add
        // a jitter of at most 1e-8 × the mean prior variance to the diagonal.
        let size = covariance.nrows();
        let scale = (0..size).map(|i| self.covariance[(i, i)]).sum::<f64>() / size as f64;
        let covariance = symmetrised(covariance.as_ref());
        let mut last = None;
        for jitter in [0.0, 1e-12, 1e-10, 1e-8] {
            let mut candidate = covariance.clone();
            for i in 0..size {
                candidate[(i, i)] += jitter * scale;
            }
            match Promp::new(
                self.basis.clone(),
                dims,
                mean.clone(),
                candidate,
                self.noise.clone(),
            ) {
                Ok(promp) => return Ok(promp),
                Err(Error::NotPositiveDefinite { .. }) => {
                    last = Some(Error::NotPositiveDefinite {
                        what: "conditioned covariance",
                        index: None,
                    })
                }
                Err(other) => return Err(other),
            }
        }
        Err(last.expect("at least one attempt"))
    }
}
