//! Weighted EM for full-covariance Gaussian mixtures (Eq. 20–22 and the updates below them).

use faer::linalg::matmul::triangular::{BlockStructure, matmul};
use faer::{Accum, Mat, MatMut, MatRef, Par};
use rayon::prelude::*;

use crate::data::{Points, check_weights, points_from};
use crate::error::{Error, Result};
use crate::gmm::{GaussianMixture, cholesky, row_log_sum_exp};

/// Points per block when accumulating the weighted Gram matrices.
const GRAM_BLOCK: usize = 1024;

/// Where EM starts.
#[derive(Clone, Debug)]
pub enum Init {
    /// A hard labelling (one label per point, `0..K`): the first M-step uses one-hot
    /// responsibilities. `K` is the largest label plus one; labels that receive no weight are
    /// dropped components.
    Labels(Vec<usize>),
    /// Responsibilities `β_{k,w}` (`n × K`, finite, `≥ 0`, rows normally summing to one),
    /// used as given by the first M-step.
    Responsibilities(Mat<f64>),
    /// A model: EM starts with an E-step.
    Model(GaussianMixture),
}

/// Weighted EM parameters (builder); `fit` checks them.
///
/// Defaults: tolerance `1e-3` (absolute, on the weighted mean log-likelihood, as
/// scikit-learn's `tol`), at most 100 iterations, covariance regularisation `1e-6` (added to
/// the diagonal, an absolute value, as scikit-learn's `reg_covar`), and components whose share
/// of the total weight `Σ_w α_w β_{k,w} / Σ_w α_w` is at most `1e-10` are dropped.
#[derive(Clone, Debug)]
pub struct WeightedEm {
    tolerance: f64,
    max_iterations: usize,
    regularization: f64,
    min_component_weight: f64,
}

impl Default for WeightedEm {
    fn default() -> Self {
        Self::new()
    }
}

/// The result of [`WeightedEm::fit`].
#[derive(Clone, Debug)]
pub struct EmFit {
    /// The fitted mixture (after the last M-step).
    pub model: GaussianMixture,
    /// Weighted mean log-likelihood `Σ_w α_w ln p(w | Θ) / Σ_w α_w` (Eq. 20 divided by the total
    /// weight) of `model`.
    pub log_likelihood: f64,
    /// `history[t]` is the weighted mean log-likelihood of the model entering iteration `t`
    /// (computed by its E-step); non-decreasing up to rounding and the regularisation.
    pub history: Vec<f64>,
    /// Number of E+M iterations run (the M-step from an initial labelling is not counted).
    pub iterations: usize,
    /// Whether the change of the log-likelihood fell below the tolerance.
    pub converged: bool,
    /// Indices (in the initial numbering) of components dropped because they lost their weight.
    pub dropped: Vec<usize>,
}

/// One E-step followed by one M-step ([`WeightedEm::step`]).
#[derive(Clone, Debug)]
pub struct EmStep {
    /// The updated model.
    pub model: GaussianMixture,
    /// Weighted mean log-likelihood of the *input* model.
    pub log_likelihood: f64,
    /// Components of the input model that were dropped.
    pub dropped: Vec<usize>,
}

/// Points with positive weight, their weights and the original row of each.
struct Weighted {
    points: Points,
    weights: Vec<f64>,
    rows: Vec<usize>,
    total: f64,
}

impl WeightedEm {
    /// Default parameters (see the type's documentation).
    pub fn new() -> Self {
        WeightedEm {
            tolerance: 1e-3,
            max_iterations: 100,
            regularization: 1e-6,
            min_component_weight: 1e-10,
        }
    }
    /// Convergence threshold on the absolute change of the weighted mean log-likelihood.
    pub fn tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }
    /// Maximum number of iterations (≥ 1).
    pub fn max_iterations(mut self, max_iterations: usize) -> Self {
        self.max_iterations = max_iterations;
        self
    }
    /// `r` in `Σ_k + r I` (absolute, ≥ 0). With `r = 0`, fewer points than dimensions or
    /// identical points make a covariance singular: [`Error::NotPositiveDefinite`].
    pub fn regularization(mut self, regularization: f64) -> Self {
        self.regularization = regularization;
        self
    }
    /// Share of the total weight at or below which a component is dropped (in `[0, 1)`).
    pub fn min_component_weight(mut self, share: f64) -> Self {
        self.min_component_weight = share;
        self
    }

    fn check(&self) -> Result<()> {
        if !self.tolerance.is_finite() || self.tolerance < 0.0 {
            return Err(Error::InvalidParameter {
                name: "tolerance",
                reason: format!("must be finite and >= 0, got {}", self.tolerance),
            });
        }
        if self.max_iterations == 0 {
            return Err(Error::InvalidParameter {
                name: "max_iterations",
                reason: "must be at least 1".into(),
            });
        }
        if !self.regularization.is_finite() || self.regularization < 0.0 {
            return Err(Error::InvalidParameter {
                name: "regularization",
                reason: format!("must be finite and >= 0, got {}", self.regularization),
            });
        }
        if !(0.0..1.0).contains(&self.min_component_weight) {
            return Err(Error::InvalidParameter {
                name: "min_component_weight",
                reason: format!("must be in [0, 1), got {}", self.min_component_weight),
            });
        }
        Ok(())
    }

    fn prepare(points: MatRef<'_, f64>, weights: &[f64]) -> Result<Weighted> {
        let all = points_from(points)?;
        let total = check_weights(weights, all.n)?;
        let rows: Vec<usize> = (0..all.n).filter(|&i| weights[i] > 0.0).collect();
        let points = if rows.len() == all.n {
            all
        } else {
            all.select(&rows)
        };
        let weights = rows.iter().map(|&i| weights[i]).collect();
        Ok(Weighted {
            points,
            weights,
            rows,
            total,
        })
    }

    /// Fits a mixture to `points` (n × p) with sample weights `α_w` (finite, `≥ 0`, zero
    /// weights ignored) from `init`.
    ///
    /// Each iteration: E-step `ln β_{k,w}` in log space (log-sum-exp), then the M-step
    /// `λ_k = Σ α β / Σ α`, `μ_k = Σ α β w / Σ α β`, `Σ_k = Σ α β (w−μ_k)(w−μ_k)ᵀ / Σ α β + r I`.
    /// Stops when `|ℓ_t − ℓ_{t−1}| < tolerance` (checked after the M-step, as scikit-learn) or
    /// after `max_iterations`.
    pub fn fit(&self, points: MatRef<'_, f64>, weights: &[f64], init: Init) -> Result<EmFit> {
        self.check()?;
        let data = Self::prepare(points, weights)?;
        let n_all = points.nrows();
        let mut dropped = Vec::new();
        let (mut model, mut origin) = match init {
            Init::Model(model) => {
                if model.dim() != data.points.dim {
                    return Err(Error::DimensionMismatch {
                        what: "initial model dimension",
                        expected: data.points.dim,
                        found: model.dim(),
                    });
                }
                let origin = (0..model.k()).collect();
                (model, origin)
            }
            Init::Labels(labels) => {
                if labels.len() != n_all {
                    return Err(Error::DimensionMismatch {
                        what: "labels",
                        expected: n_all,
                        found: labels.len(),
                    });
                }
                let k = labels.iter().copied().max().unwrap_or(0) + 1;
                if k > n_all {
                    return Err(Error::TooManyComponents { k, n: n_all });
                }
                let mut weighted = Mat::<f64>::zeros(data.points.n, k);
                for (i, &row) in data.rows.iter().enumerate() {
                    weighted[(i, labels[row])] = data.weights[i];
                }
                let origin: Vec<usize> = (0..k).collect();
                self.m_step(&data, weighted.as_ref(), &origin, &mut dropped)?
            }
            Init::Responsibilities(responsibilities) => {
                if responsibilities.nrows() != n_all {
                    return Err(Error::DimensionMismatch {
                        what: "responsibilities (rows)",
                        expected: n_all,
                        found: responsibilities.nrows(),
                    });
                }
                let k = responsibilities.ncols();
                if k == 0 {
                    return Err(Error::DimensionMismatch {
                        what: "responsibilities (columns)",
                        expected: 1,
                        found: 0,
                    });
                }
                for component in 0..k {
                    for row in 0..n_all {
                        let value = responsibilities[(row, component)];
                        if !value.is_finite() || value < 0.0 {
                            return Err(Error::InvalidResponsibility {
                                row,
                                component,
                                value,
                            });
                        }
                    }
                }
                let weighted = Mat::from_fn(data.points.n, k, |i, c| {
                    data.weights[i] * responsibilities[(data.rows[i], c)]
                });
                let origin: Vec<usize> = (0..k).collect();
                self.m_step(&data, weighted.as_ref(), &origin, &mut dropped)?
            }
        };
        let mut history = Vec::new();
        let mut previous = f64::NEG_INFINITY;
        let mut converged = false;
        let mut iterations = 0;
        let mut joint = Mat::<f64>::zeros(data.points.n, model.k());
        while iterations < self.max_iterations {
            iterations += 1;
            let log_likelihood = e_step(&model, &data, &mut joint);
            history.push(log_likelihood);
            let (updated, updated_origin) =
                self.m_step(&data, joint.as_ref(), &origin, &mut dropped)?;
            model = updated;
            origin = updated_origin;
            if (log_likelihood - previous).abs() < self.tolerance {
                converged = true;
                break;
            }
            previous = log_likelihood;
        }
        let log_likelihood = e_step(&model, &data, &mut joint);
        dropped.sort_unstable();
        Ok(EmFit {
            model,
            log_likelihood,
            history,
            iterations,
            converged,
            dropped,
        })
    }

    /// One E-step and one M-step from `model` (what the benchmark times).
    pub fn step(
        &self,
        points: MatRef<'_, f64>,
        weights: &[f64],
        model: &GaussianMixture,
    ) -> Result<EmStep> {
        self.check()?;
        let data = Self::prepare(points, weights)?;
        if model.dim() != data.points.dim {
            return Err(Error::DimensionMismatch {
                what: "model dimension",
                expected: data.points.dim,
                found: model.dim(),
            });
        }
        let mut joint = Mat::<f64>::zeros(data.points.n, model.k());
        let log_likelihood = e_step(model, &data, &mut joint);
        let origin: Vec<usize> = (0..model.k()).collect();
        let mut dropped = Vec::new();
        let (model, _) = self.m_step(&data, joint.as_ref(), &origin, &mut dropped)?;
        Ok(EmStep {
            model,
            log_likelihood,
            dropped,
        })
    }

    /// The M-step from weighted responsibilities `α_w β_{k,w}` (n × K). Returns the model and
    /// the initial index of each of its components; dropped ones are appended to `dropped`.
    fn m_step(
        &self,
        data: &Weighted,
        weighted: MatRef<'_, f64>,
        origin: &[usize],
        dropped: &mut Vec<usize>,
    ) -> Result<(GaussianMixture, Vec<usize>)> {
        let dim = data.points.dim;
        let n = data.points.n;
        let mut component_weights = Vec::new();
        let mut means = Vec::new();
        let mut covariances = Vec::new();
        let mut factors = Vec::new();
        let mut kept = Vec::new();
        let block = GRAM_BLOCK.min(n);
        // Components in parallel, each computed exactly as alone; the results are taken in
        // component order.
        let fitted: Vec<Option<FittedComponent>> = (0..weighted.ncols())
            .into_par_iter()
            .map(|k| {
                let column = weighted.col(k);
                let nk: f64 = (0..n).map(|i| column[i]).sum();
                if nk.is_nan() || nk <= self.min_component_weight * data.total {
                    return None;
                }
                let mut mean = vec![0.0; dim];
                for i in 0..n {
                    let r = column[i];
                    if r != 0.0 {
                        for (m, x) in mean.iter_mut().zip(data.points.point(i)) {
                            *m += r * x;
                        }
                    }
                }
                mean.iter_mut().for_each(|m| *m /= nk);
                let mut covariance = Mat::<f64>::zeros(dim, dim);
                let mut buffer = vec![0.0; dim * block];
                let mut start = 0;
                while start < n {
                    let end = (start + block).min(n);
                    let count = end - start;
                    let work = &mut buffer[..dim * count];
                    for (offset, out) in work.chunks_exact_mut(dim).enumerate() {
                        let i = start + offset;
                        let scale = column[i].sqrt();
                        for ((o, x), m) in out.iter_mut().zip(data.points.point(i)).zip(&mean) {
                            *o = scale * (x - m);
                        }
                    }
                    let block_view = MatRef::from_column_major_slice(work, dim, count);
                    matmul(
                        covariance.as_mut(),
                        BlockStructure::TriangularLower,
                        Accum::Add,
                        block_view,
                        BlockStructure::Rectangular,
                        block_view.transpose(),
                        BlockStructure::Rectangular,
                        1.0,
                        Par::Seq,
                    );
                    start = end;
                }
                finish_covariance(covariance.as_mut(), nk, self.regularization);
                let factor = cholesky(covariance.as_ref());
                Some((nk, mean, covariance, factor))
            })
            .collect();
        for (k, component) in fitted.into_iter().enumerate() {
            let Some((nk, mean, covariance, factor)) = component else {
                dropped.push(origin[k]);
                continue;
            };
            let factor = factor.ok_or(Error::NotPositiveDefinite {
                component: origin[k],
            })?;
            component_weights.push(nk);
            means.push(mean);
            covariances.push(covariance);
            factors.push(factor);
            kept.push(origin[k]);
        }
        if kept.is_empty() {
            return Err(Error::AllComponentsDropped);
        }
        let sum: f64 = component_weights.iter().sum();
        component_weights.iter_mut().for_each(|w| *w /= sum);
        Ok((
            GaussianMixture::from_parts(component_weights, means, covariances, factors),
            kept,
        ))
    }
}

/// One component of an M-step: its weight `N_k`, mean, covariance and Cholesky factor (`None`
/// when the covariance is not positive definite).
type FittedComponent = (f64, Vec<f64>, Mat<f64>, Option<Mat<f64>>);

/// Divides the lower triangle by `nk`, mirrors it and adds `r` to the diagonal.
fn finish_covariance(mut covariance: MatMut<'_, f64>, nk: f64, regularization: f64) {
    let dim = covariance.nrows();
    for j in 0..dim {
        for i in j..dim {
            let value = covariance[(i, j)] / nk;
            covariance[(i, j)] = value;
            covariance[(j, i)] = value;
        }
        covariance[(j, j)] += regularization;
    }
}

/// E-step: fills `joint` with the weighted responsibilities `α_w β_{k,w}` and returns the
/// weighted mean log-likelihood of `model`.
fn e_step(model: &GaussianMixture, data: &Weighted, joint: &mut Mat<f64>) -> f64 {
    let n = data.points.n;
    if joint.ncols() != model.k() {
        *joint = Mat::zeros(n, model.k());
    }
    model.log_joint(&data.points, joint.as_mut());
    let norm = row_log_sum_exp(joint.as_ref());
    let mut sum = 0.0;
    let mut weight = 0.0;
    for i in 0..n {
        sum += data.weights[i] * norm[i];
        weight += data.weights[i];
    }
    // Columns in parallel, every value by the same operations whatever the thread count.
    let columns: Vec<_> = joint.as_mut().col_iter_mut().collect();
    columns.into_par_iter().for_each(|mut column| {
        for i in 0..n {
            column[i] = data.weights[i] * (column[i] - norm[i]).exp();
        }
    });
    sum / weight
}
