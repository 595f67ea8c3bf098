//! The one segment scorer: `c · log p(s | θ_k)` of a segment `s` under every primitive `k`,
//! used alike by training (the E-step), [`Library::segment_log_likelihood`](crate::Library::segment_log_likelihood),
//! leave-one-out cross-validation and everything that applies a library to new data. The
//! library file stores the scorer it was trained with, so a library is always scored the way
//! it was learned.
//!
//! The paper's likelihood is the unnumbered product before Eq. 3, `p(s | θ) = Π_t N(s_t |
//! φ_tᵀ μ, φ_tᵀ Σ φ_t + Σ_y)`; Eq. 4 mixes it over the library, `p(s | Θ) = Σ_k λ_k p(s | θ_k)`.
//! Which rows of a segment are scored, and the calibration weight `c`, are set out in
//! `docs/conventions.md`, "Scored rows" and "Likelihood weight c".

use crate::error::{Error, Result};
use faer::{Mat, MatRef};
use promp::fine::{FinePart, Geometry, SegmentStats};
use promp::{BATCH_LANES, Promp, RbfBasis, SegmentBatch, StepFeatures, StepMarginals};
use serde::{Deserialize, Serialize};
use std::ops::Range;
use std::sync::Arc;

/// How a segment is scored under one primitive.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[cfg_attr(feature = "cli", derive(clap::ValueEnum))]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Likelihood {
    /// The paper: `p(s|θ) = Π_t N(s_t | φ_tᵀ μ, φ_tᵀ Σ φ_t + Σ_y)`, time steps independent.
    PerStep,
    /// The per-step likelihood of the part of the segment its basis represents, and the rest
    /// under one noise for every primitive (beyond the paper): with `ŵ` the segment's
    /// projection (Eq. 1) and `r_t = s_t − φ_tᵀ ŵ`, `log p(s|θ) = Σ_t log N(φ_tᵀ ŵ | φ_tᵀ μ,
    /// φ_tᵀ Σ φ_t + Σ_y) + Σ_t log N(r_t | 0, σ_r²)` ([`SegmentScorer::residual_noise`]). A
    /// broad primitive then cannot excuse what the basis misses.
    #[cfg_attr(
        feature = "cli",
        value(
            help = "The per-step likelihood of what the basis represents of a segment, and its residual under one noise for every primitive (beyond the paper): a broad primitive cannot excuse what the basis misses"
        )
    )]
    Split,
    /// The whole segment as one Gaussian (beyond the paper; `promp::fine`): the weights `ŵ`
    /// of its projection under the primitive's `N(μ_k, Σ_k)`, what a finer basis adds beyond
    /// `Φ` under the primitive's own mean fine shape, misfit and amplitude, and the rest as
    /// white noise `σ²` shared by every primitive ([`SegmentScorer::fine`],
    /// [`FineShapeModel::log_densities`]). Learned with the semi-Markov model only (the paper
    /// model's starts before it score per step).
    #[cfg_attr(
        feature = "cli",
        value(
            help = "The whole segment as one Gaussian (beyond the paper): its coarse weights under the primitive's distribution, what a finer basis adds under the primitive's mean fine shape, misfit and amplitude, and the rest as white noise; semi-Markov model only"
        )
    )]
    FineShape,
}

/// Scores segments under a library: the likelihood, its weight `c` and which rows count.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SegmentScorer {
    /// How a segment is scored under one primitive.
    pub likelihood: Likelihood,
    /// The weight `c` of every segment's log-likelihood, `c · log p(s|θ_k)` (the paper has
    /// `c = 1`; its calibration is set out with the likelihood settings of the run).
    pub weight: f64,
    /// Every segment is expressed relative to its first sample, which is then not scored.
    pub translation_invariant: bool,
    /// `σ_r²` per dimension of [`Likelihood::Split`]: the mean squared projection residual of
    /// the training segments between consecutive candidate cuts, at least `Σ_y`. Empty for the
    /// other likelihoods.
    #[serde(default)]
    pub residual_noise: Vec<f64>,
    /// What [`Likelihood::FineShape`] scores beyond the primitives' ProMPs; `None` for the
    /// other likelihoods.
    #[serde(default)]
    pub fine: Option<FineShapeModel>,
}

/// The most functions of a [`FineShapeModel::basis`] a library may hold: each geometry
/// holds `B_f × B_f` values per length.
pub const MAX_FINE_FUNCTIONS: usize = 1024;

/// What [`Likelihood::FineShape`] adds to a library (`promp::fine`): a finer basis, every
/// primitive's fine part on what that basis adds beyond the primitives' own, and the white
/// noise of the rest.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FineShapeModel {
    /// The finer basis `F`.
    pub basis: RbfBasis,
    /// The fine part `η_k, β_k, a_k²` of every primitive, in library order.
    pub parts: Vec<FinePart>,
    /// `σ_d²`: the white noise of every primitive, per dimension.
    pub noise: Vec<f64>,
}

impl FineShapeModel {
    /// The geometry of a segment's scored rows `scored` of `n` (phases `t / (n − 1)`) under
    /// the primitives' basis `coarse` and [`FineShapeModel::basis`].
    pub fn geometry(&self, coarse: &RbfBasis, n: usize, scored: Range<usize>) -> Geometry {
        Geometry::of_rows(coarse, &self.basis, n, scored)
    }

    /// `out[k] = log p(s | θ_k)` of a segment with statistics `stats` in `geometry` under
    /// every primitive of `promps` (with [`FineShapeModel::parts`] in the same order): the
    /// factorised density `log N(ŵ | μ_k, Σ_k) + log N(Vᵀs | M η_k, …) + remainder(σ²)`
    /// ([`Promp::weight_log_density`], [`FinePart::log_density`],
    /// [`SegmentStats::remainder_log_density`]); `−∞` under every primitive where the scored
    /// rows do not determine the weights ([`Geometry::determines_weights`]: too few of them
    /// for the basis), which the model cannot score.
    ///
    /// # Errors
    /// [`Error::Promp`] when a segment's weights are not finite.
    pub fn log_densities<'p>(
        &self,
        promps: impl IntoIterator<Item = &'p Promp>,
        stats: &SegmentStats,
        geometry: &Geometry,
        out: &mut [f64],
    ) -> Result<()> {
        let energies = self.mean_energies(geometry);
        self.log_densities_given(promps, stats, geometry, &energies, out)
    }

    /// [`FinePart::mean_energies`] of every primitive in `geometry`: what
    /// [`FineShapeModel::log_densities_given`] needs once per geometry.
    pub fn mean_energies(&self, geometry: &Geometry) -> Vec<Vec<f64>> {
        let parts: Vec<&FinePart> = self.parts.iter().collect();
        FinePart::mean_energies_of(&parts, geometry)
    }

    /// [`FineShapeModel::log_densities`] with the geometry's
    /// [`FineShapeModel::mean_energies`] given.
    ///
    /// # Errors
    /// As [`FineShapeModel::log_densities`].
    pub fn log_densities_given<'p>(
        &self,
        promps: impl IntoIterator<Item = &'p Promp>,
        stats: &SegmentStats,
        geometry: &Geometry,
        mean_energies: &[Vec<f64>],
        out: &mut [f64],
    ) -> Result<()> {
        // Too few rows for the weights: not a segment of the model.
        if !geometry.determines_weights() {
            out.fill(f64::NEG_INFINITY);
            return Ok(());
        }
        let coarse = promps
            .into_iter()
            .map(|promp| {
                promp
                    .weight_log_density(&stats.weights)
                    .map_err(|source| Error::Promp {
                        context: "a segment's weights".into(),
                        source: Box::new(source),
                    })
            })
            .collect::<Result<Vec<f64>>>()?;
        self.log_densities_with_coarse(&coarse, stats, geometry, mean_energies, out);
        Ok(())
    }

    /// [`FineShapeModel::log_densities_given`] with each primitive's coarse term `log N(ŵ |
    /// μ_k, Σ_k)` given (`coarse[k]`, e.g. from [`Promp::weight_log_densities`] for many
    /// segments at once): adds the fine part and the remainder; `−∞` where the scored rows
    /// do not determine the weights.
    pub fn log_densities_with_coarse(
        &self,
        coarse: &[f64],
        stats: &SegmentStats,
        geometry: &Geometry,
        mean_energies: &[Vec<f64>],
        out: &mut [f64],
    ) {
        if !geometry.determines_weights() {
            out.fill(f64::NEG_INFINITY);
            return;
        }
        let remainder = stats.remainder_log_density(geometry, &self.noise);
        for (((value, &coarse), part), energies) in out
            .iter_mut()
            .zip(coarse)
            .zip(&self.parts)
            .zip(mean_energies)
        {
            let (fine, _, _) = part.log_density_given(stats, geometry, &self.noise, energies);
            *value = coarse + fine + remainder;
        }
    }

    /// Checks the model against a library of `primitives` over `dims` dimensions.
    ///
    /// # Errors
    /// A one-line message naming what is wrong.
    pub fn check(&self, primitives: usize, dims: usize) -> std::result::Result<(), String> {
        let bf = self.basis.count();
        // Every geometry holds `B_f × B_f` values: the fine basis is bounded before anything
        // of its size is allocated.
        if bf > MAX_FINE_FUNCTIONS {
            return Err(format!(
                "the fine-shape model's basis has {bf} functions, more than {MAX_FINE_FUNCTIONS}"
            ));
        }
        if self.parts.len() != primitives {
            return Err(format!(
                "the fine-shape model has {} fine parts for {primitives} primitives",
                self.parts.len()
            ));
        }
        if self.noise.len() != dims || self.noise.iter().any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err(format!(
                "the fine-shape model has {} noise values (positive, finite) for {dims} columns",
                self.noise.len()
            ));
        }
        for (k, part) in self.parts.iter().enumerate() {
            let finite = |values: &[f64]| values.iter().all(|v| v.is_finite());
            if part.eta.len() != dims * bf || part.beta.len() != dims || part.a2.len() != dims {
                return Err(format!(
                    "primitive {k}: its fine part has {} mean values, {} loadings and {} misfits; {dims} columns over {bf} fine functions need {}, {dims} and {dims}",
                    part.eta.len(),
                    part.beta.len(),
                    part.a2.len(),
                    dims * bf
                ));
            }
            if !(finite(&part.eta) && finite(&part.beta) && finite(&part.a2))
                || part.a2.iter().any(|v| *v < 0.0)
            {
                return Err(format!(
                    "primitive {k}: its fine part holds a value that is not finite or a negative misfit"
                ));
            }
        }
        Ok(())
    }
}

impl SegmentScorer {
    /// The rows of a segment's shape (of `n` rows) that its likelihood scores, so that every
    /// sample is scored exactly once along a segmentation: rows `0 .. n−1` (the last row is the
    /// next segment's first), all rows for the trajectory's `last` segment, and rows `1 .. n`
    /// for translation-invariant segments (row 0 is the origin, zero by construction).
    pub fn scored_rows(&self, n: usize, last: bool) -> Range<usize> {
        if self.translation_invariant {
            1..n
        } else if last {
            0..n
        } else {
            0..n - 1
        }
    }

    /// Calls `f` with the rows `start ..= end` of a trajectory as the segment's shape: a view
    /// of the rows, or a copy relative to the first sample when translation invariant.
    pub fn with_shape<R>(
        &self,
        data: MatRef<'_, f64>,
        start: usize,
        end: usize,
        f: impl FnOnce(MatRef<'_, f64>) -> R,
    ) -> R {
        let n = end - start + 1;
        if self.translation_invariant {
            let relative = Mat::from_fn(n, data.ncols(), |i, d| self.shape_at(data, start, i, d));
            f(relative.as_ref())
        } else {
            f(data.subrows(start, n))
        }
    }

    /// Row `i`, column `d` of the shape of the segment starting at row `start` of a
    /// trajectory: the sample itself, or relative to the segment's first sample when
    /// translation invariant (what [`SegmentScorer::with_shape`] passes on).
    pub fn shape_at(&self, data: MatRef<'_, f64>, start: usize, i: usize, d: usize) -> f64 {
        if self.translation_invariant {
            data[(start + i, d)] - data[(start, d)]
        } else {
            data[(start + i, d)]
        }
    }

    /// `Σ_{t ∈ scored} (s_{t,d} − φ_tᵀ ŵ_d)²` per dimension: the squared residual of a segment's
    /// projection `ŵ` (`D·B` weights, dimension-major) over its scored rows, `features` the
    /// `n × B` features of its length.
    pub fn squared_residuals(
        features: MatRef<'_, f64>,
        shape: MatRef<'_, f64>,
        projection: &[f64],
        scored: Range<usize>,
    ) -> Vec<f64> {
        let mut residual = vec![0.0; shape.ncols()];
        for i in scored {
            for (d, r) in residual.iter_mut().enumerate() {
                *r += (shape[(i, d)] - fitted(features, projection, i, d)).powi(2);
            }
        }
        residual
    }

    /// `Σ_t Σ_d log N(r_{t,d} | 0, σ_r²_d)` of a segment's projection residual from its
    /// [`SegmentScorer::squared_residuals`] over `scored` rows (the residual term of
    /// [`Likelihood::Split`]).
    pub fn residual_log_density(&self, squared_residuals: &[f64], scored: usize) -> f64 {
        self.residual_noise
            .iter()
            .enumerate()
            .map(|(d, v)| {
                -0.5 * (scored as f64 * (2.0 * std::f64::consts::PI * v).ln()
                    + squared_residuals[d] / v)
            })
            .sum()
    }

    /// A scorer for the segments of `n` rows under `primitives`: the features and the
    /// per-step marginals are computed once per (length, primitive).
    ///
    /// # Errors
    /// [`Error::Promp`] when a marginal cannot be computed.
    pub fn at_length<'a>(
        &'a self,
        primitives: impl IntoIterator<Item = &'a Promp>,
        basis: &RbfBasis,
        n: usize,
    ) -> Result<LengthScorer<'a>> {
        let features = StepFeatures::new(basis, n).map_err(|e| wrap(n, e))?;
        self.at_length_with(primitives, Arc::new(features))
    }

    /// [`SegmentScorer::at_length`] with the features of the length given (computed once and
    /// shared by every scorer of that length: they depend only on the basis and `n`).
    ///
    /// # Errors
    /// [`Error::Promp`] when a marginal cannot be computed.
    pub fn at_length_with<'a>(
        &'a self,
        primitives: impl IntoIterator<Item = &'a Promp>,
        features: Arc<StepFeatures>,
    ) -> Result<LengthScorer<'a>> {
        let n = features.len();
        let primitives: Vec<&Promp> = primitives.into_iter().collect();
        let marginals = primitives
            .iter()
            .map(|p| p.marginals_at(&features))
            .collect::<std::result::Result<Vec<_>, _>>()
            .map_err(|e| wrap(n, e))?;
        let fine = match (self.likelihood, &self.fine) {
            (Likelihood::FineShape, None) => {
                return Err(Error::config(
                    "likelihood",
                    "a fine-shape scorer needs its fine-shape model",
                ));
            }
            (Likelihood::FineShape, Some(model)) => {
                let coarse = primitives.first().map(|p| p.basis().clone());
                let mut geometries: Vec<AtRange> = Vec::new();
                if let Some(coarse) = &coarse {
                    for last in [false, true] {
                        let range = self.scored_rows(n, last);
                        if geometries.iter().all(|g| g.range != range) {
                            let geometry = model.geometry(coarse, n, range.clone());
                            let energies = model.mean_energies(&geometry);
                            geometries.push(AtRange {
                                range,
                                geometry,
                                energies,
                            });
                        }
                    }
                }
                Some(FineAtLength {
                    model,
                    primitives,
                    geometries,
                })
            }
            _ => None,
        };
        Ok(LengthScorer {
            scorer: self,
            features,
            marginals,
            fine,
        })
    }
}

/// [`SegmentScorer`] prepared for one segment length and one library.
pub struct LengthScorer<'a> {
    scorer: &'a SegmentScorer,
    features: Arc<StepFeatures>,
    /// The per-step marginals of every primitive at this length.
    marginals: Vec<StepMarginals>,
    /// What [`Likelihood::FineShape`] needs at this length.
    fine: Option<FineAtLength<'a>>,
}

/// [`FineShapeModel`] at one length: the primitives and the geometry of both scored ranges
/// (the last segment of a trajectory scores one row more unless translation invariant).
struct FineAtLength<'a> {
    model: &'a FineShapeModel,
    primitives: Vec<&'a Promp>,
    geometries: Vec<AtRange>,
}

/// The geometry of one scored range and [`FineShapeModel::mean_energies`] in it.
struct AtRange {
    range: Range<usize>,
    geometry: Geometry,
    energies: Vec<Vec<f64>>,
}

/// What [`Likelihood::Split`] needs of a segment besides its shape: its projection `ŵ` and the
/// log-density of its residual ([`SegmentScorer::residual_log_density`]).
#[derive(Debug, Clone, Copy)]
pub struct Projected<'a> {
    /// `ŵ`, `D·B` weights, dimension-major.
    pub weights: &'a [f64],
    /// `Σ_t log N(r_t | 0, σ_r²)`.
    pub residual_log_density: f64,
}

impl LengthScorer<'_> {
    /// [`LengthScorer::score`] of every segment of `batch` (shapes as
    /// [`SegmentScorer::with_shape`] gives them, all with the scored rows `scored`) under the
    /// per-step likelihood, into `out[m · K + k]` for segment `m`: the same values as scoring
    /// each segment alone, computed a batch of segments at a time
    /// ([`StepMarginals::log_likelihood_batch`]).
    ///
    /// # Errors
    /// [`Error::Config`] for a likelihood other than [`Likelihood::PerStep`].
    pub fn score_batch(
        &self,
        batch: &SegmentBatch,
        scored: Range<usize>,
        log_weights: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        if self.scorer.likelihood != Likelihood::PerStep {
            return Err(Error::config(
                "likelihood",
                "only the per-step likelihood scores segments in batches",
            ));
        }
        let c = self.scorer.weight;
        let k_count = self.marginals.len();
        let mut values = [0.0; BATCH_LANES];
        for (k, m) in self.marginals.iter().enumerate() {
            m.log_likelihood_batch(batch, scored.clone(), &mut values);
            for (i, v) in values.iter().take(batch.count()).enumerate() {
                out[i * k_count + k] = log_weights[k] + c * v;
            }
        }
        Ok(())
    }

    /// The `n × B` features of this length.
    pub fn features(&self) -> MatRef<'_, f64> {
        self.features.features()
    }

    /// `out[k] = log λ_k + c · log p(s | θ_k)` for every primitive `k` (Eq. 4's terms; their
    /// log-sum-exp is `log p(s | Θ)`), with `log_weights[k] = log λ_k`, `shape` the segment's
    /// shape ([`SegmentScorer::with_shape`]) and `scored` its scored rows. `projected` is
    /// needed by [`Likelihood::Split`] only.
    ///
    /// # Errors
    /// [`Error::Config`] when the split likelihood is not given the projection.
    pub fn score(
        &self,
        shape: MatRef<'_, f64>,
        scored: Range<usize>,
        projected: Option<Projected<'_>>,
        log_weights: &[f64],
        out: &mut [f64],
    ) -> Result<()> {
        let c = self.scorer.weight;
        match self.scorer.likelihood {
            Likelihood::PerStep => {
                for (k, m) in self.marginals.iter().enumerate() {
                    out[k] = log_weights[k] + c * m.log_likelihood(shape, scored.clone());
                }
            }
            Likelihood::FineShape => {
                let fine = self
                    .fine
                    .as_ref()
                    .expect("a fine-shape scorer at a length has its model");
                let Some(first) = fine.primitives.first() else {
                    return Ok(());
                };
                let built;
                let at = match fine.geometries.iter().find(|g| g.range == scored) {
                    Some(at) => at,
                    None => {
                        let geometry =
                            fine.model
                                .geometry(first.basis(), shape.nrows(), scored.clone());
                        built = AtRange {
                            range: scored.clone(),
                            energies: fine.model.mean_energies(&geometry),
                            geometry,
                        };
                        &built
                    }
                };
                let stats = at
                    .geometry
                    .stats(shape.ncols(), |i, d| shape[(scored.start + i, d)]);
                fine.model.log_densities_given(
                    fine.primitives.iter().copied(),
                    &stats,
                    &at.geometry,
                    &at.energies,
                    out,
                )?;
                for (value, lw) in out.iter_mut().zip(log_weights) {
                    *value = lw + c * *value;
                }
            }
            Likelihood::Split => {
                let Some(projected) = projected else {
                    return Err(Error::config(
                        "likelihood",
                        "the split likelihood scores a segment from its projection",
                    ));
                };
                let features = self.features.features();
                let represented = Mat::from_fn(features.nrows(), shape.ncols(), |i, d| {
                    fitted(features, projected.weights, i, d)
                });
                for (k, m) in self.marginals.iter().enumerate() {
                    out[k] = log_weights[k]
                        + c * (m.log_likelihood(represented.as_ref(), scored.clone())
                            + projected.residual_log_density);
                }
            }
        }
        Ok(())
    }
}

fn wrap(n: usize, source: promp::Error) -> Error {
    Error::Promp {
        context: format!("marginals of length {n}"),
        source: Box::new(source),
    }
}

/// `φ_iᵀ w_d`: dimension `d` of the projection `w` (`D·B` weights, dimension-major) at row `i`
/// of `features` (`n × B`).
pub(crate) fn fitted(features: MatRef<'_, f64>, w: &[f64], i: usize, d: usize) -> f64 {
    let count = features.ncols();
    (0..count)
        .map(|b| features[(i, b)] * w[d * count + b])
        .sum()
}
