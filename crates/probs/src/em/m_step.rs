//! The M-step (Algorithm 1): G-means on the projections of the current most probable
//! segmentation gives the library size `K` and a labelling; a weighted EM-GMM on all
//! projections `W` with weights `α` (Eqs. 19–22) gives the library. Beyond the paper: the
//! optional learned noise, covariance prior and G-means on mean shapes ([`Extensions`]).
//!
//! [`Extensions`]: crate::params::Extensions

use super::semi_markov::Order;
use super::{Em, Step};
use crate::error::{Error, Result};
use faer::Mat;
use mixture::{GMeans, Init, WeightedEm};
use promp::Promp;
use rayon::prelude::*;
use segment_graph::Segment;

/// Segments whose weight `α` is below this are left out of the M-step's weighted EM: their
/// total contribution to the weighted log-likelihood is negligible next to the segments kept.
pub(crate) const ALPHA_FLOOR: f64 = 1e-9;

/// A library as EM uses it: ProMPs and log mixing weights.
#[derive(Clone)]
pub(crate) struct Mixture {
    /// One ProMP per primitive.
    pub(crate) promps: Vec<Promp>,
    /// `log λ_k`.
    pub(crate) log_weights: Vec<f64>,
    /// The mixture over the weights it was made from.
    pub(crate) gmm: mixture::GaussianMixture,
    /// The size the M-step started from: G-means' `K`, or the current size when it was kept.
    pub(crate) proposed: usize,
    /// Components the weighted EM-GMM dropped from that start because they lost their weight.
    pub(crate) dropped: usize,
    /// Durations and transitions of the semi-Markov model (`None`: the paper's model).
    pub(crate) order: Option<Order>,
    /// The fine parts and noise of the fine-shape likelihood (`None`: the segment scorer's).
    pub(crate) fine: Option<crate::scorer::FineShapeModel>,
}

impl Em<'_> {
    /// M-step (Algorithm 1): G-means on the projections of the current most probable
    /// segmentation gives `K` and the labelling `L` (each `w` labelled by its nearest centre);
    /// a weighted EM-GMM on all `W` with weights `α` (Eq. 22) gives the library. When G-means
    /// keeps the current size, EM continues from the current model instead, so that the
    /// weighted likelihood cannot fall.
    pub(crate) fn m_step(
        &self,
        alpha: &[f64],
        map: &[Vec<Segment>],
        current: Option<&Mixture>,
        keep_size: bool,
        iteration: usize,
    ) -> Result<Mixture> {
        self.timers.time(Step::M, || {
            let context = &self.context;
            let map_rows: Vec<usize> = map
                .iter()
                .enumerate()
                .flat_map(|(t, segments)| segments.iter().map(move |s| context.global(t, *s)))
                .collect();
            let map_points = context.projection_rows(&map_rows)?;
            let gmeans = GMeans::new()
                .critical_value(self.params.mixture.critical_value)
                .split_starts(self.params.extensions.gmeans_split_starts)
                .min_cluster_size(self.params.mixture.min_cluster_size)
                .max_k(self.params.mixture.max_primitives)
                .seed(self.params.seed.wrapping_add(iteration as u64));
            let active: Vec<usize> = (0..alpha.len())
                .filter(|&g| alpha[g] > ALPHA_FLOOR)
                .collect();
            let points = context.projection_rows(&active)?;
            let weights: Vec<f64> = active.iter().map(|&g| alpha[g]).collect();
            let (init, proposed) = match current {
                Some(mixture) if keep_size => (Init::Model(mixture.gmm.clone()), mixture.gmm.k()),
                _ => self.gmeans_init(
                    &gmeans,
                    map_points.as_ref(),
                    points.as_ref(),
                    current,
                    iteration,
                )?,
            };
            let em = WeightedEm::new()
                .tolerance(self.params.mixture.em_tolerance)
                .max_iterations(self.params.mixture.em_max_iterations)
                .regularization(context.regularization);
            let fit = em
                .fit(points.as_ref(), &weights, init)
                .map_err(|source| Error::Mixture {
                    context: format!("weighted EM-GMM, iteration {iteration}"),
                    source: Box::new(source),
                })?;
            let dropped = fit.dropped.len();
            let gmm = fit.model;
            let dims = context.dims();
            let noise = if self.params.extensions.learn_noise {
                self.learned_noise(&active, &weights, &points, &gmm, iteration)?
            } else {
                vec![context.noise.clone(); gmm.k()]
            };
            let pooled = (self.params.extensions.covariance_prior > 0.0)
                .then(|| weighted_covariance(&points, &weights));
            let total: f64 = weights.iter().sum();
            let mut promps = Vec::with_capacity(gmm.k());
            for (c, noise) in noise.into_iter().enumerate() {
                let covariance = match &pooled {
                    Some(pooled) => {
                        let (own, n0) =
                            (gmm.covariance(c), self.params.extensions.covariance_prior);
                        let nk = gmm.weights()[c] * total;
                        Mat::from_fn(own.nrows(), own.ncols(), |i, j| {
                            (nk * own[(i, j)] + n0 * pooled[(i, j)]) / (nk + n0)
                        })
                    }
                    None => gmm.covariance(c).to_owned(),
                };
                let promp = Promp::new(
                    context.basis.clone(),
                    dims,
                    gmm.mean(c).to_vec(),
                    covariance,
                    noise,
                )
                .map_err(|source| Error::Promp {
                    context: format!("primitive {c}, iteration {iteration}"),
                    source: Box::new(source),
                })?;
                promps.push(promp);
            }
            let log_weights = gmm.weights().iter().map(|w| w.ln()).collect();
            Ok(Mixture {
                promps,
                log_weights,
                gmm,
                proposed,
                dropped,
                order: None,
                fine: None,
            })
        })
    }

    /// G-means on the most probable segmentation's projections gives `K` and the initial labelling; when it keeps the current size, EM continues from
    /// the current model instead.
    fn gmeans_init(
        &self,
        gmeans: &GMeans,
        map_points: faer::MatRef<'_, f64>,
        points: faer::MatRef<'_, f64>,
        current: Option<&Mixture>,
        iteration: usize,
    ) -> Result<(Init, usize)> {
        let context = &self.context;
        // G-means compares segments by their mean shapes `Φ w` at fixed phases, not by raw
        // weights: overlapping basis functions make some weight directions ill-determined, and
        // their amplified noise would otherwise dominate the split test.
        let shapes = self.params.extensions.gmeans_on_shapes.then(|| {
            (
                to_shapes(map_points, &context.shape_features),
                to_shapes(points, &context.shape_features),
            )
        });
        let (map_points, points) = match &shapes {
            Some((map_shapes, shapes)) => (map_shapes.as_ref(), shapes.as_ref()),
            None => (map_points, points),
        };
        let width = points.ncols();
        let clusters = gmeans
            .fit(map_points, None)
            .map_err(|source| Error::Mixture {
                context: format!("G-means, iteration {iteration}"),
                source: Box::new(source),
            })?;
        let centers = &clusters.centers;
        let k = centers.nrows();
        let init = match current {
            Some(mixture) if mixture.gmm.k() == k => Init::Model(mixture.gmm.clone()),
            _ => Init::Labels(
                (0..points.nrows())
                    .into_par_iter()
                    .map(|i| {
                        (0..k)
                            .map(|c| {
                                (0..width)
                                    .map(|j| (points[(i, j)] - centers[(c, j)]).powi(2))
                                    .sum::<f64>()
                            })
                            .enumerate()
                            .fold(
                                (0, f64::INFINITY),
                                |acc, (c, d)| if d < acc.1 { (c, d) } else { acc },
                            )
                            .0
                    })
                    .collect(),
            ),
        };
        Ok((init, k))
    }

    /// The observation noise `Σ_y` of every primitive (beyond the paper): the weighted mean
    /// squared residual of the projections, `σ²_{k,d} = Σ_w α_w β_{k,w} Σ_t (s_{t,d} −
    /// φ_tᵀ w_d)² / Σ_w α_w β_{k,w} n_w`, at least the learned-noise floor of the data's
    /// variance. It is the maximum-
    /// likelihood noise of the ProMP `s_t = φ_tᵀ w + ε`, so what the basis cannot represent is
    /// modelled as noise instead of being charged as misfit at a tiny fixed `Σ_y`.
    fn learned_noise(
        &self,
        active: &[usize],
        weights: &[f64],
        points: &Mat<f64>,
        gmm: &mixture::GaussianMixture,
        iteration: usize,
    ) -> Result<Vec<Vec<f64>>> {
        let context = &self.context;
        let dims = context.dims();
        let residuals = context
            .residuals
            .as_ref()
            .expect("residuals are computed when learning the noise");
        let log_r = gmm
            .log_responsibilities(points.as_ref())
            .map_err(|source| Error::Mixture {
                context: format!("responsibilities, iteration {iteration}"),
                source: Box::new(source),
            })?;
        let mut noise = Vec::with_capacity(gmm.k());
        for c in 0..gmm.k() {
            let mut sum = vec![0.0; dims];
            let mut count = 0.0;
            for (i, &g) in active.iter().enumerate() {
                let weight = weights[i] * log_r[(i, c)].exp();
                if weight > 0.0 {
                    for (d, s) in sum.iter_mut().enumerate() {
                        *s += weight * residuals[(g, d)];
                    }
                    count += weight * context.scored_counts[g] as f64;
                }
            }
            noise.push(
                sum.iter()
                    .zip(&context.noise_floor)
                    .map(|(s, floor)| {
                        if count > 0.0 {
                            (s / count).max(*floor)
                        } else {
                            *floor
                        }
                    })
                    .collect(),
            );
        }
        Ok(noise)
    }
}

/// The weighted covariance `Σ w_i (x_i − x̄)(x_i − x̄)ᵀ / Σ w_i` of the rows of `points`
/// (`x̄` the weighted mean).
pub(crate) fn weighted_covariance(points: &Mat<f64>, weights: &[f64]) -> Mat<f64> {
    let (n, width) = (points.nrows(), points.ncols());
    let total: f64 = weights.iter().sum();
    let mean: Vec<f64> = (0..width)
        .map(|j| (0..n).map(|i| weights[i] * points[(i, j)]).sum::<f64>() / total)
        .collect();
    let centred = Mat::from_fn(n, width, |i, j| {
        weights[i].sqrt() * (points[(i, j)] - mean[j])
    });
    let mut out = centred.transpose() * &centred;
    for j in 0..width {
        for i in 0..width {
            out[(i, j)] /= total;
        }
    }
    out
}

/// Each row of weights `w` (dimension-major, `w[d·B + b]`) as its mean shape at fixed phases,
/// `y[d·M + m] = Σ_b F[m, b] w[d·B + b]` (`F`: `M × B`).
pub(crate) fn to_shapes(points: faer::MatRef<'_, f64>, features: &Mat<f64>) -> Mat<f64> {
    let (m, b) = (features.nrows(), features.ncols());
    let dims = points.ncols() / b;
    Mat::from_fn(points.nrows(), dims * m, |i, j| {
        let (d, row) = (j / m, j % m);
        (0..b)
            .map(|k| features[(row, k)] * points[(i, d * b + k)])
            .sum()
    })
}
