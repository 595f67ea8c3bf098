//! The primitive: a Gaussian over basis weights (paper, Eq. 2) with its trajectory-level
//! operations: fitting and the per-step likelihood here, conditioning on via points in
//! `conditioning.rs`, sampling in `sampling.rs`.

use std::ops::Range;

use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, MatRef, Par};
use serde::{Deserialize, Serialize};

use crate::basis::{RbfBasis, StepFeatures, feature_matrix};
use crate::error::{Error, Result, check_finite_matrix, check_finite_slice};
use crate::gaussian::{check_symmetric, cholesky_lower, symmetrised};
use crate::marginals::StepMarginals;

mod conditioning;
mod moments;
mod sampling;

pub(crate) use moments::multiply_add;
use moments::{Products, packed_blocks, pair_blocks};

pub use conditioning::{ViaKind, ViaPoint};

/// Default covariance regularisation of [`FitOptions::new`].
pub const DEFAULT_REGULARIZATION: f64 = 1e-6;

/// Default observation noise variance of [`FitOptions::new`] (every dimension).
pub const DEFAULT_NOISE: f64 = 1e-4;

/// A Probabilistic Movement Primitive: `w ~ N(μ, Σ)` over the `D·B` basis weights (Eq. 2, full
/// covariance across dimensions and basis functions), and a diagonal observation noise
/// `Σ_y = diag(σ²_1, …, σ²_D)`.
///
/// At phase `z` the trajectory is `y(z) = Φ(z)ᵀ w + ε_y`, `Φ(z) = I_D ⊗ φ(z)`, so
/// `y(z) ~ N(Φ(z)ᵀ μ, Φ(z)ᵀ Σ Φ(z) + Σ_y)`. The paper omits `Σ_y`; without it that `D × D`
/// covariance is singular whenever `Σ` is rank-deficient (`docs/conventions.md`, "Observation noise").
///
/// Operations return new primitives and never mutate. Serialized as basis, dims, mean,
/// covariance (row-major) and noise; deserialization re-validates everything.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "PrompParts", into = "PrompParts")]
pub struct Promp {
    basis: RbfBasis,
    dims: usize,
    mean: Vec<f64>,
    covariance: Mat<f64>,
    /// Lower Cholesky factor of `covariance`.
    cholesky: Mat<f64>,
    noise: Vec<f64>,
    /// `covariance` as packed blocks for the step covariances, see [`packed_blocks`]:
    /// `B(B+1)/2 × D(D+1)/2`, one column per `(d, e ≤ d)`.
    step_blocks: Mat<f64>,
    /// `step_blocks` folded onto the `2B − 1` products of the basis, see [`pair_blocks`].
    pair_blocks: Mat<f64>,
    /// `cholesky` laid out for [`Promp::weight_log_density`].
    weight_factor: PackedLower,
}

/// A lower triangular factor `L` packed row by row (row `i` holds its `i + 1` values from
/// column 0) with `Σ_i ln L_ii`: the forward substitution of [`Promp::weight_log_density`]
/// reads each row contiguously and takes no logarithm per call.
#[derive(Clone, Debug, PartialEq)]
struct PackedLower {
    rows: Vec<f64>,
    half_log_det: f64,
}

impl PackedLower {
    fn new(lower: MatRef<'_, f64>) -> PackedLower {
        let size = lower.nrows();
        let mut rows = Vec::with_capacity(size * (size + 1) / 2);
        let mut half_log_det = 0.0;
        for i in 0..size {
            rows.extend((0..=i).map(|k| lower[(i, k)]));
            half_log_det += lower[(i, i)].ln();
        }
        PackedLower { rows, half_log_det }
    }
}

/// The serialized form of a [`Promp`].
#[derive(Serialize, Deserialize)]
struct PrompParts {
    basis: RbfBasis,
    dims: usize,
    mean: Vec<f64>,
    #[serde(with = "crate::serde_mat")]
    covariance: Mat<f64>,
    noise: Vec<f64>,
}

impl TryFrom<PrompParts> for Promp {
    type Error = Error;
    fn try_from(parts: PrompParts) -> Result<Self> {
        Promp::new(
            parts.basis,
            parts.dims,
            parts.mean,
            parts.covariance,
            parts.noise,
        )
    }
}

impl From<Promp> for PrompParts {
    fn from(promp: Promp) -> Self {
        PrompParts {
            basis: promp.basis,
            dims: promp.dims,
            mean: promp.mean,
            covariance: promp.covariance,
            noise: promp.noise,
        }
    }
}

/// Options of [`Promp::fit`]; a checked builder (checked by `fit`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// `r ≥ 0` added to the diagonal of the fitted `Σ` (`Σ + r I`), so that a primitive learnt
    /// from fewer samples than weights stays positive definite. In the weights' units squared.
    pub regularization: f64,
    /// Observation noise variance `σ²_d > 0` per dimension (`Σ_y`), length `D`.
    pub noise: Vec<f64>,
}

impl FitOptions {
    /// [`DEFAULT_REGULARIZATION`] and [`DEFAULT_NOISE`] for each of `dims` dimensions.
    pub fn new(dims: usize) -> FitOptions {
        FitOptions {
            regularization: DEFAULT_REGULARIZATION,
            noise: vec![DEFAULT_NOISE; dims],
        }
    }

    /// Sets the covariance regularisation `r`.
    pub fn regularization(mut self, regularization: f64) -> FitOptions {
        self.regularization = regularization;
        self
    }

    /// Sets the observation noise variances (one per dimension).
    pub fn noise(mut self, noise: Vec<f64>) -> FitOptions {
        self.noise = noise;
        self
    }
}

fn check_noise(noise: &[f64], dims: usize) -> Result<()> {
    if noise.len() != dims {
        return Err(Error::DimensionMismatch {
            what: "noise",
            expected: dims,
            found: noise.len(),
        });
    }
    for (dimension, &value) in noise.iter().enumerate() {
        if !(value.is_finite() && value > 0.0) {
            return Err(Error::InvalidNoise { dimension, value });
        }
    }
    Ok(())
}

fn check_len(n: usize) -> Result<()> {
    if n < 2 {
        Err(Error::TooShort {
            what: "trajectory",
            rows: n,
        })
    } else {
        Ok(())
    }
}

impl Promp {
    /// A primitive from its parts: `D = dims`, `μ = mean` (length `D·B`, dimension-major),
    /// `Σ = covariance` (`D·B × D·B`), `Σ_y = diag(noise)` (length `D`).
    ///
    /// # Errors
    /// [`Error::ZeroDimensions`], [`Error::DimensionMismatch`] for wrong shapes,
    /// [`Error::NonFinite`] for NaN/infinite entries, [`Error::NotPositiveDefinite`] if `Σ` is
    /// not symmetric positive definite (checked by Cholesky), [`Error::InvalidNoise`] for a
    /// noise variance that is not positive and finite.
    pub fn new(
        basis: RbfBasis,
        dims: usize,
        mean: Vec<f64>,
        covariance: Mat<f64>,
        noise: Vec<f64>,
    ) -> Result<Promp> {
        if dims == 0 {
            return Err(Error::ZeroDimensions { what: "primitive" });
        }
        // Saturating: sizes read from a file may be absurd; no mean has usize::MAX entries.
        let size = dims.saturating_mul(basis.count());
        if mean.len() != size {
            return Err(Error::DimensionMismatch {
                what: "mean",
                expected: size,
                found: mean.len(),
            });
        }
        check_finite_slice("mean", &mean)?;
        check_symmetric("covariance", covariance.as_ref(), size)?;
        check_noise(&noise, dims)?;
        let covariance = symmetrised(covariance.as_ref());
        let cholesky = cholesky_lower(covariance.as_ref()).ok_or(Error::NotPositiveDefinite {
            what: "covariance",
            index: None,
        })?;
        let step_blocks = packed_blocks(covariance.as_ref(), dims, basis.count());
        let pair_blocks = pair_blocks(step_blocks.as_ref(), &basis);
        let weight_factor = PackedLower::new(cholesky.as_ref());
        Ok(Promp {
            basis,
            dims,
            mean,
            covariance,
            cholesky,
            noise,
            step_blocks,
            pair_blocks,
            weight_factor,
        })
    }

    /// Fits `μ, Σ` to weight samples `weights` (rows = samples `w_i`, `D·B` columns) with
    /// sample weights `α_i ≥ 0` (e.g. the segment weights `α_w` of the M-step):
    ///
    /// `μ = Σ_i α_i w_i / Σ_i α_i`, `Σ = Σ_i α_i (w_i - μ)(w_i - μ)ᵀ / Σ_i α_i + r I`
    ///
    /// (the maximum-likelihood estimate, so integer weights act exactly like repeated rows),
    /// with `r = options.regularization` and `Σ_y = diag(options.noise)`.
    ///
    /// # Errors
    /// [`Error::NoSamples`] if there are no rows or the weights sum to zero,
    /// [`Error::InvalidSampleWeight`], [`Error::InvalidParameter`] for a bad regularisation,
    /// [`Error::DimensionMismatch`], [`Error::NonFinite`], [`Error::NotPositiveDefinite`] (e.g.
    /// fewer samples than weights with `r = 0`) and the errors of [`Promp::new`].
    pub fn fit(
        basis: RbfBasis,
        dims: usize,
        weights: MatRef<'_, f64>,
        sample_weights: &[f64],
        options: &FitOptions,
    ) -> Result<Promp> {
        if dims == 0 {
            return Err(Error::ZeroDimensions { what: "primitive" });
        }
        let size = dims * basis.count();
        if weights.ncols() != size {
            return Err(Error::DimensionMismatch {
                what: "weight columns",
                expected: size,
                found: weights.ncols(),
            });
        }
        if sample_weights.len() != weights.nrows() {
            return Err(Error::DimensionMismatch {
                what: "sample weights",
                expected: weights.nrows(),
                found: sample_weights.len(),
            });
        }
        let regularization = options.regularization;
        if !(regularization.is_finite() && regularization >= 0.0) {
            return Err(Error::InvalidParameter {
                name: "regularization",
                value: regularization,
                reason: "must be finite and non-negative",
            });
        }
        check_noise(&options.noise, dims)?;
        for (index, &value) in sample_weights.iter().enumerate() {
            if !(value.is_finite() && value >= 0.0) {
                return Err(Error::InvalidSampleWeight { index, value });
            }
        }
        check_finite_matrix("weights", weights)?;
        let total: f64 = sample_weights.iter().sum();
        if !(total > 0.0 && total.is_finite()) {
            return Err(Error::NoSamples);
        }
        let samples = weights.nrows();
        let mut mean = vec![0.0; size];
        for i in 0..samples {
            let alpha = sample_weights[i] / total;
            for (k, slot) in mean.iter_mut().enumerate() {
                *slot += alpha * weights[(i, k)];
            }
        }
        let centred = Mat::<f64>::from_fn(samples, size, |i, k| {
            (sample_weights[i] / total).sqrt() * (weights[(i, k)] - mean[k])
        });
        let mut covariance = Mat::<f64>::zeros(size, size);
        matmul(
            covariance.as_mut(),
            Accum::Replace,
            centred.transpose(),
            centred.as_ref(),
            1.0,
            Par::Seq,
        );
        for k in 0..size {
            covariance[(k, k)] += regularization;
        }
        Promp::new(basis, dims, mean, covariance, options.noise.clone())
    }

    /// The basis.
    pub fn basis(&self) -> &RbfBasis {
        &self.basis
    }

    /// Number of dimensions `D`.
    pub fn dims(&self) -> usize {
        self.dims
    }

    /// Number of weights `D·B`.
    pub fn weights_len(&self) -> usize {
        self.mean.len()
    }

    /// The weight mean `μ` (dimension-major, `μ[d·B + b]`).
    pub fn mean(&self) -> &[f64] {
        &self.mean
    }

    /// The weight covariance `Σ` (`D·B × D·B`).
    pub fn covariance(&self) -> MatRef<'_, f64> {
        self.covariance.as_ref()
    }

    /// The lower Cholesky factor `L` of `Σ = L Lᵀ`.
    pub fn covariance_cholesky(&self) -> MatRef<'_, f64> {
        self.cholesky.as_ref()
    }

    /// The observation noise variances `σ²_d` (`Σ_y` diagonal).
    pub fn noise(&self) -> &[f64] {
        &self.noise
    }

    /// The mean trajectory `Φ_tᵀ μ` for `n` steps, `n × D`.
    ///
    /// # Errors
    /// [`Error::TooShort`] if `n < 2`.
    pub fn mean_trajectory(&self, n: usize) -> Result<Mat<f64>> {
        check_len(n)?;
        let features = feature_matrix(&self.basis, n)?;
        Ok(self.mean_from_features(features.as_ref()))
    }

    fn mean_from_features(&self, features: MatRef<'_, f64>) -> Mat<f64> {
        let (n, dims) = (features.nrows(), self.dims);
        let (means, _) = self.step_moments(features, false);
        Mat::from_fn(n, dims, |t, d| means[t * dims + d])
    }

    /// The per-step covariances `Φ_tᵀ Σ Φ_t + Σ_y` (each `D × D`) for `n` steps.
    ///
    /// # Errors
    /// [`Error::TooShort`] if `n < 2`.
    pub fn step_covariances(&self, n: usize) -> Result<Vec<Mat<f64>>> {
        check_len(n)?;
        let features = feature_matrix(&self.basis, n)?;
        let (_, packed) = self.step_moments(features.as_ref(), true);
        let dims = self.dims;
        Ok((0..n)
            .map(|t| Mat::from_fn(dims, dims, |d, e| packed[t * dims * dims + d * dims + e]))
            .collect())
    }

    /// Everything the per-step likelihood of an `n`-step segment needs (means, Cholesky factors,
    /// log-determinants); compute once per `(n, primitive)` and score many segments with
    /// [`StepMarginals::log_likelihood`].
    ///
    /// Computes the [`StepFeatures`] of `n` steps and calls [`Self::marginals_at`]; when
    /// scoring one length under several primitives with the same basis, compute the features
    /// once and call that instead.
    ///
    /// # Errors
    /// [`Error::TooShort`] if `n < 2`, [`Error::NotPositiveDefinite`] (with the step index) if
    /// round-off made a step covariance indefinite.
    pub fn marginals(&self, n: usize) -> Result<StepMarginals> {
        check_len(n)?;
        self.marginals_at(&StepFeatures::new(&self.basis, n)?)
    }

    /// [`Self::marginals`] for the `n` steps of precomputed [`StepFeatures`] of this
    /// primitive's basis, so that one feature matrix serves every primitive sharing the basis
    /// (the E-step scores each segment length under all primitives). Per step `t`: mean
    /// `Φ_tᵀ μ` and the Cholesky factor of `C_t = Φ_tᵀ Σ Φ_t + Σ_y` (the per-step likelihood,
    /// the unnumbered product before the paper's Eq. 3, with `Σ_y`). Because the features are
    /// known to be the basis' own, `C_t` is evaluated from `2B − 1` products of basis functions
    /// instead of `B(B+1)/2` (`promp/moments.rs`); [`Self::marginals_with_features`] gives the
    /// same to round-off.
    ///
    /// # Errors
    /// [`Error::BasisMismatch`] if the features are of another basis,
    /// [`Error::NotPositiveDefinite`] (with the step index) if round-off made a step covariance
    /// indefinite.
    pub fn marginals_at(&self, features: &StepFeatures) -> Result<StepMarginals> {
        if features.basis() != &self.basis {
            return Err(Error::BasisMismatch {
                primitive: (self.basis.count(), self.basis.width()),
                features: (features.basis().count(), features.basis().width()),
            });
        }
        self.step_marginals(features.features(), Products::Pairs)
            .map_err(|t| Error::NotPositiveDefinite {
                what: "step covariance",
                index: Some(t),
            })
    }

    /// [`Self::marginals`] for `n = features.nrows()` steps from any `n × B` feature matrix
    /// (row `t` is `φ(z_t)ᵀ`), evaluating `C_t` from all `B(B+1)/2` products of the features.
    /// The features are used as given: passing a matrix that is not this basis' feature matrix
    /// gives the marginals of that other feature matrix. For the basis' own features
    /// [`Self::marginals_at`] is faster.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] if `features.ncols()` is not the basis count `B`,
    /// [`Error::TooShort`] if `features.nrows() < 2`, [`Error::NonFinite`] for a NaN or
    /// infinite feature, [`Error::NotPositiveDefinite`] (with the step index) if round-off made
    /// a step covariance indefinite.
    pub fn marginals_with_features(&self, features: MatRef<'_, f64>) -> Result<StepMarginals> {
        let size = self.basis.count();
        if features.ncols() != size {
            return Err(Error::DimensionMismatch {
                what: "feature columns",
                expected: size,
                found: features.ncols(),
            });
        }
        let n = features.nrows();
        if n < 2 {
            return Err(Error::TooShort {
                what: "feature matrix",
                rows: n,
            });
        }
        // A NaN or infinite feature makes its step's covariance non-finite, so the
        // factorisation fails there: only then scan the features for its location.
        self.step_marginals(features, Products::Outer).map_err(|t| {
            match check_finite_matrix("features", features) {
                Err(non_finite) => non_finite,
                Ok(()) => Error::NotPositiveDefinite {
                    what: "step covariance",
                    index: Some(t),
                },
            }
        })
    }

    /// `Σ_{t ∈ scored} ln N(s_t | Φ_tᵀ μ, Φ_tᵀ Σ Φ_t + Σ_y)`, the phase running over all
    /// `segment.nrows()` rows (paper: `p(s | θ) = Π_t p(s_t | θ)`, in log space).
    ///
    /// # Errors
    /// [`Error::TooShort`], [`Error::DimensionMismatch`] for the wrong number of columns,
    /// [`Error::InvalidRange`], [`Error::NonFinite`].
    pub fn log_likelihood(&self, segment: MatRef<'_, f64>, scored: Range<usize>) -> Result<f64> {
        if segment.nrows() < 2 {
            return Err(Error::TooShort {
                what: "segment",
                rows: segment.nrows(),
            });
        }
        self.marginals(segment.nrows())?
            .checked_log_likelihood(segment, scored)
    }

    /// `ln N(w | μ, Σ)`, the log-density of a weight vector `w` (`D·B` values, dimension-major)
    /// under the primitive's weight distribution (Eq. 2, `p(w; θ) = N(w | μ, Σ)`), from the
    /// stored Cholesky factor: `−½ (D·B ln 2π + ln |Σ| + ‖L⁻¹ (w − μ)‖²)`.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] unless `w` has `D·B` values, [`Error::NonFinite`] for a
    /// value that is not finite.
    pub fn weight_log_density(&self, w: &[f64]) -> Result<f64> {
        let size = self.mean.len();
        if w.len() != size {
            return Err(Error::DimensionMismatch {
                what: "weight vector",
                expected: size,
                found: w.len(),
            });
        }
        if let Some((row, &value)) = w.iter().enumerate().find(|(_, v)| !v.is_finite()) {
            return Err(Error::NonFinite {
                what: "weights",
                row,
                column: 0,
                value,
            });
        }
        let factor = &self.weight_factor;
        let mut z: Vec<f64> = w.iter().zip(&self.mean).map(|(a, m)| a - m).collect();
        let mut quadratic = 0.0;
        let mut offset = 0;
        for i in 0..size {
            let row = &factor.rows[offset..offset + i + 1];
            offset += i + 1;
            let mut value = z[i];
            for (l, zk) in row[..i].iter().zip(&z[..i]) {
                value -= l * zk;
            }
            value /= row[i];
            z[i] = value;
            quadratic += value * value;
        }
        Ok(
            -0.5 * (size as f64 * (2.0 * std::f64::consts::PI).ln() + quadratic)
                - factor.half_log_det,
        )
    }

    /// [`Promp::weight_log_density`] of every column of `weights` (`D·B` rows, one weight
    /// vector per column): `ln N(w_j | μ, Σ)` by one triangular solve `L⁻¹ (W − μ 1ᵀ)` for
    /// all columns, a matrix operation rather than one vector solve per column; the same
    /// values to rounding.
    ///
    /// # Errors
    /// [`Error::DimensionMismatch`] unless `weights` has `D·B` rows, [`Error::NonFinite`]
    /// naming the column (as its `row`) of a value that is not finite.
    pub fn weight_log_densities(&self, weights: MatRef<'_, f64>) -> Result<Vec<f64>> {
        use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
        let size = self.mean.len();
        if weights.nrows() != size {
            return Err(Error::DimensionMismatch {
                what: "weight vectors",
                expected: size,
                found: weights.nrows(),
            });
        }
        for j in 0..weights.ncols() {
            if let Some(i) = (0..size).find(|&i| !weights[(i, j)].is_finite()) {
                return Err(Error::NonFinite {
                    what: "weights",
                    row: j,
                    column: i,
                    value: weights[(i, j)],
                });
            }
        }
        let constant = -0.5 * size as f64 * (2.0 * std::f64::consts::PI).ln()
            - self.weight_factor.half_log_det;
        let mut z = Mat::from_fn(size, weights.ncols(), |i, j| weights[(i, j)] - self.mean[i]);
        solve_lower_triangular_in_place(self.cholesky.as_ref(), z.as_mut(), Par::Seq);
        Ok((0..z.ncols())
            .map(|j| constant - 0.5 * z.col(j).iter().map(|v| v * v).sum::<f64>())
            .collect())
    }

    /// The same primitive with `Σ` replaced by `factor · Σ` (`Σ_y` unchanged), e.g. to widen or
    /// narrow a primitive before execution.
    ///
    /// # Errors
    /// [`Error::InvalidParameter`] unless `factor` is positive and finite.
    pub fn scale_covariance(&self, factor: f64) -> Result<Promp> {
        if !(factor.is_finite() && factor > 0.0) {
            return Err(Error::InvalidParameter {
                name: "factor",
                value: factor,
                reason: "must be positive and finite",
            });
        }
        let covariance = Mat::from_fn(self.covariance.nrows(), self.covariance.ncols(), |i, j| {
            factor * self.covariance[(i, j)]
        });
        let root = factor.sqrt();
        let cholesky = Mat::from_fn(self.cholesky.nrows(), self.cholesky.ncols(), |i, j| {
            root * self.cholesky[(i, j)]
        });
        if check_finite_matrix("covariance", covariance.as_ref()).is_err() {
            return Err(Error::InvalidParameter {
                name: "factor",
                value: factor,
                reason: "scaled covariance overflows",
            });
        }
        let step_blocks = packed_blocks(covariance.as_ref(), self.dims, self.basis.count());
        let pair_blocks = pair_blocks(step_blocks.as_ref(), &self.basis);
        let weight_factor = PackedLower::new(cholesky.as_ref());
        Ok(Promp {
            basis: self.basis.clone(),
            dims: self.dims,
            mean: self.mean.clone(),
            covariance,
            cholesky,
            noise: self.noise.clone(),
            step_blocks,
            pair_blocks,
            weight_factor,
        })
    }
}
