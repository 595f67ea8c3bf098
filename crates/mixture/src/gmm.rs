//! The Gaussian mixture model `p(w | Θ) = Σ_k λ_k N(w | μ_k, Σ_k)` (Eq. 21).

use faer::{Mat, MatMut, MatRef, Side};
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
    /// Batched: [`LANES`] points at a time, one per vector lane, `z = L_k⁻¹ (x − μ_k)` by one
    /// forward substitution over `L_k` for all of them (fused multiply-adds); the Mahalanobis
    /// term is `‖z‖²`. Every point is computed by the same operations whatever its tile or the
    /// number of threads.
    pub(crate) fn log_joint(&self, points: &Points, mut out: MatMut<'_, f64>) {
        let dim = self.dim();
        let k_count = self.k();
        // Each factor's rows packed (row `i` holds `L_i0 … L_i,i−1`), and `1 / L_ii`.
        let factors: Vec<(Vec<f64>, Vec<f64>)> = self
            .cholesky
            .iter()
            .map(|l| {
                let packed = (0..dim)
                    .flat_map(|i| (0..i).map(move |j| l[(i, j)]))
                    .collect();
                let inverse_diagonal = (0..dim).map(|i| 1.0 / l[(i, i)]).collect();
                (packed, inverse_diagonal)
            })
            .collect();
        // Blocks of points in parallel, each into its own buffer.
        let starts: Vec<usize> = (0..points.n).step_by(BLOCK).collect();
        let blocks: Vec<Vec<f64>> = starts
            .par_iter()
            .map(|&start| {
                let end = (start + BLOCK).min(points.n);
                let mut values = vec![0.0; (end - start) * k_count];
                let mut tile = vec![[0.0; LANES]; dim];
                let mut whitened = vec![[0.0; LANES]; dim];
                let arch = pulp::Arch::new();
                for first in (start..end).step_by(LANES) {
                    let count = LANES.min(end - first);
                    for (j, lanes) in tile.iter_mut().enumerate() {
                        for (m, lane) in lanes.iter_mut().enumerate() {
                            // Unused lanes repeat the first point (finite, then ignored).
                            let i = first + if m < count { m } else { 0 };
                            *lane = points.values[i * dim + j];
                        }
                    }
                    for k in 0..k_count {
                        let constant = self.log_constants[k];
                        let offset = (first - start) * k_count + k;
                        if constant == f64::NEG_INFINITY {
                            for m in 0..count {
                                values[offset + m * k_count] = f64::NEG_INFINITY;
                            }
                            continue;
                        }
                        let squared = arch.dispatch(Mahalanobis {
                            tile: &tile,
                            whitened: &mut whitened,
                            mean: &self.means[k],
                            packed: &factors[k].0,
                            inverse_diagonal: &factors[k].1,
                        });
                        for m in 0..count {
                            values[offset + m * k_count] = constant - 0.5 * squared[m];
                        }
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

/// Points per tile of [`GaussianMixture::log_joint`], each in its own lane of plain arrays that
/// the compiler vectorises (two AVX2 registers of four): enough independent lanes to hide
/// the latency of the multiply-adds.
const LANES: usize = 8;

/// `‖L⁻¹ (x − μ)‖²` of the [`LANES`] points of a tile (`tile[j][m]` is coordinate `j` of point
/// `m`) by forward substitution, as an operation `pulp` compiles once per instruction set (it
/// turns on the instruction set's features, so that the lanes vectorise and `mul_add` is one
/// instruction; on a CPU without FMA it is the C library's correctly rounded `fma`, slower but
/// the same numbers on glibc).
struct Mahalanobis<'a> {
    tile: &'a [[f64; LANES]],
    /// Work space, `dim` rows.
    whitened: &'a mut [[f64; LANES]],
    mean: &'a [f64],
    /// Rows of `L` below the diagonal, packed.
    packed: &'a [f64],
    inverse_diagonal: &'a [f64],
}

impl pulp::WithSimd for Mahalanobis<'_> {
    type Output = [f64; LANES];

    #[inline(always)]
    fn with_simd<S: pulp::Simd>(self, _simd: S) -> [f64; LANES] {
        let dim = self.mean.len();
        let whitened = self.whitened;
        let mut squared = [0.0; LANES];
        let mut row = 0;
        for i in 0..dim {
            let mut value = [0.0; LANES];
            for m in 0..LANES {
                value[m] = self.tile[i][m] - self.mean[i];
            }
            // Four partial sums, so that the multiply-adds do not wait on each other.
            let mut partial = [[0.0; LANES]; 4];
            let lower = &self.packed[row..row + i];
            let mut ls = lower.chunks_exact(4);
            let mut ws = whitened[..i].chunks_exact(4);
            for (l, w) in ls.by_ref().zip(ws.by_ref()) {
                for (q, sum) in partial.iter_mut().enumerate() {
                    for m in 0..LANES {
                        sum[m] = l[q].mul_add(w[q][m], sum[m]);
                    }
                }
            }
            for (l, w) in ls.remainder().iter().zip(ws.remainder()) {
                for m in 0..LANES {
                    partial[0][m] = l.mul_add(w[m], partial[0][m]);
                }
            }
            for m in 0..LANES {
                value[m] -= (partial[0][m] + partial[1][m]) + (partial[2][m] + partial[3][m]);
            }
            row += i;
            let scale = self.inverse_diagonal[i];
            for m in 0..LANES {
                value[m] *= scale;
                squared[m] = value[m].mul_add(value[m], squared[m]);
            }
            whitened[i] = value;
        }
        squared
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

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand::rngs::StdRng;
    use rand_distr::{Distribution, StandardNormal};

    /// `ln N(x | μ, Σ)` by Gaussian elimination with partial pivoting on the dense `Σ`
    /// (`ln |Σ|` from the pivots, the Mahalanobis term from the solve): independent of the
    /// Cholesky factor and of the batched substitution.
    fn dense_log_normal(x: &[f64], mean: &[f64], covariance: &Mat<f64>) -> f64 {
        let p = x.len();
        let mut a: Vec<Vec<f64>> = (0..p)
            .map(|i| {
                let mut row: Vec<f64> = (0..p).map(|j| covariance[(i, j)]).collect();
                row.push(x[i] - mean[i]);
                row
            })
            .collect();
        let mut log_det = 0.0;
        for c in 0..p {
            let pivot = (c..p)
                .max_by(|&r, &s| a[r][c].abs().total_cmp(&a[s][c].abs()))
                .unwrap();
            a.swap(c, pivot);
            log_det += a[c][c].abs().ln();
            for r in c + 1..p {
                let f = a[r][c] / a[c][c];
                for j in c..=p {
                    a[r][j] -= f * a[c][j];
                }
            }
        }
        let mut y = vec![0.0; p];
        for r in (0..p).rev() {
            let tail: f64 = (r + 1..p).map(|j| a[r][j] * y[j]).sum();
            y[r] = (a[r][p] - tail) / a[r][r];
        }
        let quadratic: f64 = (0..p).map(|i| (x[i] - mean[i]) * y[i]).sum();
        -0.5 * (p as f64 * (2.0 * std::f64::consts::PI).ln() + log_det + quadratic)
    }

    /// The batched log density against a dense reference, summed over components by a plain
    /// log-sum-exp: dimensions across the lane count, point counts that leave partial tiles
    /// and blocks.
    #[test]
    fn log_density_matches_a_dense_reference() {
        let mut rng = StdRng::seed_from_u64(5);
        let mut normal = || -> f64 { StandardNormal.sample(&mut rng) };
        for (dim, k, n) in [(1, 2, 3), (5, 3, 37), (13, 2, BLOCK + 11)] {
            let means: Vec<Vec<f64>> = (0..k)
                .map(|_| (0..dim).map(|_| normal()).collect())
                .collect();
            let covariances: Vec<Mat<f64>> = (0..k)
                .map(|_| {
                    let a = Mat::from_fn(dim, dim, |_, _| normal());
                    Mat::from_fn(dim, dim, |i, j| {
                        (0..dim).map(|m| a[(i, m)] * a[(j, m)]).sum::<f64>()
                            + if i == j { 0.5 } else { 0.0 }
                    })
                })
                .collect();
            // The first component without weight (its log constant is −∞).
            let total = (k * (k - 1) / 2) as f64;
            let weights: Vec<f64> = (0..k).map(|w| w as f64 / total).collect();
            let model =
                GaussianMixture::new(weights.clone(), means.clone(), covariances.clone()).unwrap();
            let points = Mat::from_fn(n, dim, |_, _| 2.0 * normal());
            let density = model.log_density(points.as_ref()).unwrap();
            for (i, &found) in density.iter().enumerate() {
                let x: Vec<f64> = (0..dim).map(|j| points[(i, j)]).collect();
                let terms: Vec<f64> = (0..k)
                    .map(|c| weights[c].ln() + dense_log_normal(&x, &means[c], &covariances[c]))
                    .collect();
                let expected = log_sum_exp(&terms);
                assert!(
                    (found - expected).abs() <= 1e-9 * expected.abs().max(1.0),
                    "dim {dim}, point {i}: {found} against {expected}"
                );
            }
        }
    }
}
