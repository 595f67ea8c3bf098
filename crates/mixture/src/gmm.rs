//! The Gaussian mixture model `p(w | Θ) = Σ_k λ_k N(w | μ_k, Σ_k)` (Eq. 21).

use faer::linalg::triangular_solve::solve_lower_triangular_in_place;
use faer::{Mat, MatMut, MatRef, Par, Side};
use promp::log_sum_exp;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::data::{Points, points_from};
use crate::error::{Error, Result};

/// Points per block in the batched E-step (keeps the `p × block` work buffer in cache).
const BLOCK: usize = 512;

/// A full-covariance Gaussian mixture: weights `λ_k`, means `μ_k`, covariances `Σ_k`, with
/// the lower Cholesky factors `Σ_k = L_k L_kᵀ` cached for the densities.
///
/// Serialises as `{weights, means, covariances}` (covariances as rows); deserialising
/// re-validates and refactorises.
#[derive(Clone, Debug, Serialize, Deserialize)]
#[serde(into = "MixtureData", try_from = "MixtureData")]
pub struct GaussianMixture {
    weights: Vec<f64>,
    means: Vec<Vec<f64>>,
    covariances: Vec<Mat<f64>>,
    cholesky: Vec<Mat<f64>>,
    /// `ln λ_k − Σ_i ln L_ii − (p/2) ln 2π`, the constant part of each log joint.
    log_constants: Vec<f64>,
}

/// Plain serialisable form of a [`GaussianMixture`].
#[derive(Clone, Debug, Serialize, Deserialize)]
struct MixtureData {
    weights: Vec<f64>,
    means: Vec<Vec<f64>>,
    covariances: Vec<Vec<Vec<f64>>>,
}

impl From<GaussianMixture> for MixtureData {
    fn from(model: GaussianMixture) -> Self {
        let covariances = model
            .covariances
            .iter()
            .map(|c| {
                (0..c.nrows())
                    .map(|i| (0..c.ncols()).map(|j| c[(i, j)]).collect())
                    .collect()
            })
            .collect();
        MixtureData {
            weights: model.weights,
            means: model.means,
            covariances,
        }
    }
}

impl TryFrom<MixtureData> for GaussianMixture {
    type Error = Error;
    fn try_from(data: MixtureData) -> Result<Self> {
        let mut covariances = Vec::with_capacity(data.covariances.len());
        for (component, rows) in data.covariances.iter().enumerate() {
            let p = rows.len();
            for row in rows {
                if row.len() != p {
                    return Err(Error::NotSymmetric { component });
                }
            }
            covariances.push(Mat::from_fn(p, p, |i, j| rows[i][j]));
        }
        GaussianMixture::new(data.weights, data.means, covariances)
    }
}

/// Lower Cholesky factor of `covariance`, or `None` if it is not positive definite.
pub(crate) fn cholesky(covariance: MatRef<'_, f64>) -> Option<Mat<f64>> {
    let llt = covariance.llt(Side::Lower).ok()?;
    let factor = llt.L().to_owned();
    let p = factor.nrows();
    for i in 0..p {
        let d = factor[(i, i)];
        if !d.is_finite() || d <= 0.0 {
            return None;
        }
    }
    Some(factor)
}

impl GaussianMixture {
    /// Builds a mixture after checking it: at least one component, equal dimensions, finite
    /// values, weights `≥ 0` summing to one within `1e-8` (they are then renormalised),
    /// symmetric (relative `1e-10`) positive-definite covariances.
    pub fn new(
        weights: Vec<f64>,
        means: Vec<Vec<f64>>,
        covariances: Vec<Mat<f64>>,
    ) -> Result<Self> {
        let k = weights.len();
        if k == 0 {
            return Err(Error::Empty {
                what: "mixture weights",
            });
        }
        if means.len() != k {
            return Err(Error::DimensionMismatch {
                what: "means",
                expected: k,
                found: means.len(),
            });
        }
        if covariances.len() != k {
            return Err(Error::DimensionMismatch {
                what: "covariances",
                expected: k,
                found: covariances.len(),
            });
        }
        let sum: f64 = weights.iter().sum();
        if weights.iter().any(|w| !w.is_finite() || *w < 0.0)
            || !sum.is_finite()
            || (sum - 1.0).abs() > 1e-8
        {
            return Err(Error::InvalidMixtureWeights { sum });
        }
        let dim = means[0].len();
        if dim == 0 {
            return Err(Error::DimensionMismatch {
                what: "mean",
                expected: 1,
                found: 0,
            });
        }
        let mut cholesky_factors = Vec::with_capacity(k);
        for component in 0..k {
            let mean = &means[component];
            if mean.len() != dim {
                return Err(Error::DimensionMismatch {
                    what: "mean",
                    expected: dim,
                    found: mean.len(),
                });
            }
            if let Some(column) = mean.iter().position(|v| !v.is_finite()) {
                return Err(Error::NonFinite {
                    what: "means",
                    row: component,
                    column,
                });
            }
            let covariance = &covariances[component];
            if covariance.nrows() != dim || covariance.ncols() != dim {
                return Err(Error::DimensionMismatch {
                    what: "covariance",
                    expected: dim,
                    found: if covariance.nrows() != dim {
                        covariance.nrows()
                    } else {
                        covariance.ncols()
                    },
                });
            }
            let mut scale: f64 = 0.0;
            for i in 0..dim {
                for j in 0..dim {
                    let value = covariance[(i, j)];
                    if !value.is_finite() {
                        return Err(Error::NonFinite {
                            what: "covariances",
                            row: component,
                            column: i * dim + j,
                        });
                    }
                    scale = scale.max(value.abs());
                }
            }
            for i in 0..dim {
                for j in 0..i {
                    if (covariance[(i, j)] - covariance[(j, i)]).abs() > 1e-10 * scale {
                        return Err(Error::NotSymmetric { component });
                    }
                }
            }
            cholesky_factors.push(
                cholesky(covariance.as_ref()).ok_or(Error::NotPositiveDefinite { component })?,
            );
        }
        let weights = weights.iter().map(|w| w / sum).collect();
        Ok(Self::from_parts(
            weights,
            means,
            covariances,
            cholesky_factors,
        ))
    }

    /// Assembles a checked model (used by the M-step, which factorises itself).
    pub(crate) fn from_parts(
        weights: Vec<f64>,
        means: Vec<Vec<f64>>,
        covariances: Vec<Mat<f64>>,
        cholesky: Vec<Mat<f64>>,
    ) -> Self {
        let dim = means[0].len();
        let half_log_two_pi = 0.5 * (2.0 * std::f64::consts::PI).ln();
        let log_constants = weights
            .iter()
            .zip(&cholesky)
            .map(|(w, l)| {
                let half_log_det: f64 = (0..dim).map(|i| l[(i, i)].ln()).sum();
                w.ln() - half_log_det - dim as f64 * half_log_two_pi
            })
            .collect();
        GaussianMixture {
            weights,
            means,
            covariances,
            cholesky,
            log_constants,
        }
    }

    /// Number of components `K = |M|`.
    pub fn k(&self) -> usize {
        self.weights.len()
    }
    /// Dimension `p` of the points.
    pub fn dim(&self) -> usize {
        self.means[0].len()
    }
    /// Mixture weights `λ_k` (sum to one).
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }
    /// Mean `μ_k`.
    pub fn mean(&self, k: usize) -> &[f64] {
        &self.means[k]
    }
    /// Covariance `Σ_k`.
    pub fn covariance(&self, k: usize) -> MatRef<'_, f64> {
        self.covariances[k].as_ref()
    }
    /// Lower Cholesky factor `L_k` of `Σ_k`.
    pub fn cholesky_factor(&self, k: usize) -> MatRef<'_, f64> {
        self.cholesky[k].as_ref()
    }

    fn check_points(&self, points: MatRef<'_, f64>) -> Result<Points> {
        if points.ncols() != self.dim() {
            return Err(Error::DimensionMismatch {
                what: "points (columns)",
                expected: self.dim(),
                found: points.ncols(),
            });
        }
        points_from(points)
    }

    /// `ln p(w | Θ) = logsumexp_k (ln λ_k + ln N(w | μ_k, Σ_k))` for every row (Eq. 21).
    pub fn log_density(&self, points: MatRef<'_, f64>) -> Result<Vec<f64>> {
        let points = self.check_points(points)?;
        let mut joint = Mat::<f64>::zeros(points.n, self.k());
        self.log_joint(&points, joint.as_mut());
        Ok(row_log_sum_exp(joint.as_ref()))
    }

    /// `ln β_{k,w} = ln λ_k N(w | θ_k) − ln p(w | Θ)`, an `n × K` matrix (rows sum to one in
    /// probability space).
    pub fn log_responsibilities(&self, points: MatRef<'_, f64>) -> Result<Mat<f64>> {
        let points = self.check_points(points)?;
        let mut joint = Mat::<f64>::zeros(points.n, self.k());
        self.log_joint(&points, joint.as_mut());
        let norm = row_log_sum_exp(joint.as_ref());
        for k in 0..self.k() {
            for i in 0..points.n {
                joint[(i, k)] -= norm[i];
            }
        }
        Ok(joint)
    }

    /// The most responsible component of every row (lowest index on ties).
    pub fn predict(&self, points: MatRef<'_, f64>) -> Result<Vec<usize>> {
        let points = self.check_points(points)?;
        let mut joint = Mat::<f64>::zeros(points.n, self.k());
        self.log_joint(&points, joint.as_mut());
        Ok((0..points.n)
            .map(|i| {
                let mut best = 0;
                for k in 1..self.k() {
                    if joint[(i, k)] > joint[(i, best)] {
                        best = k;
                    }
                }
                best
            })
            .collect())
    }

    /// Fills `out` (n × K) with `ln λ_k + ln N(x_i | μ_k, Σ_k)`.
    ///
    /// Batched: for a block of points and each component, `Z = L_k⁻¹ (X − μ_k)` by one
    /// triangular solve with many right-hand sides; the Mahalanobis term is `‖z_i‖²`.
    pub(crate) fn log_joint(&self, points: &Points, mut out: MatMut<'_, f64>) {
        let dim = self.dim();
        let k_count = self.k();
        // Blocks of points in parallel, each into its own buffer: every value is computed by
        // the same operations whatever the number of threads.
        let starts: Vec<usize> = (0..points.n).step_by(BLOCK).collect();
        let blocks: Vec<Vec<f64>> = starts
            .par_iter()
            .map(|&start| {
                let end = (start + BLOCK).min(points.n);
                let count = end - start;
                let source = &points.values[start * dim..end * dim];
                let mut values = vec![0.0; count * k_count];
                let mut work = vec![0.0; dim * count];
                for k in 0..k_count {
                    let constant = self.log_constants[k];
                    if constant == f64::NEG_INFINITY {
                        for i in 0..count {
                            values[i * k_count + k] = f64::NEG_INFINITY;
                        }
                        continue;
                    }
                    let mean = &self.means[k];
                    for (column, x) in work.chunks_exact_mut(dim).zip(source.chunks_exact(dim)) {
                        for ((z, xv), m) in column.iter_mut().zip(x).zip(mean) {
                            *z = xv - m;
                        }
                    }
                    solve_lower_triangular_in_place(
                        self.cholesky[k].as_ref(),
                        MatMut::from_column_major_slice_mut(&mut work, dim, count),
                        Par::Seq,
                    );
                    for (offset, column) in work.chunks_exact(dim).enumerate() {
                        let squared: f64 = column.iter().map(|z| z * z).sum();
                        values[offset * k_count + k] = constant - 0.5 * squared;
                    }
                }
                values
            })
            .collect();
        for (&start, values) in starts.iter().zip(&blocks) {
            for (offset, row) in values.chunks_exact(k_count.max(1)).enumerate() {
                for (k, v) in row.iter().enumerate() {
                    out[(start + offset, k)] = *v;
                }
            }
        }
    }
}

/// Row-wise log-sum-exp of an `n × K` matrix.
///
/// Rows in parallel, each by the same operations whatever the number of threads.
pub(crate) fn row_log_sum_exp(joint: MatRef<'_, f64>) -> Vec<f64> {
    let k = joint.ncols();
    (0..joint.nrows())
        .into_par_iter()
        .map_init(
            || vec![0.0; k],
            |row, i| {
                for c in 0..k {
                    row[c] = joint[(i, c)];
                }
                log_sum_exp(row)
            },
        )
        .collect()
}
