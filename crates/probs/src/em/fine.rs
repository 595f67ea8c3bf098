//! The fine-shape likelihood in the semi-Markov EM ([`Likelihood::FineShape`], beyond the
//! paper; the model in `promp::fine`): a segment labelled `k` scores
//!
//! `log N(ŵ | μ_k, Σ_k) + log N(Vᵀs | M η_k, …) + remainder(σ²)`
//!
//! with the primitive's coarse weights `N(μ_k, Σ_k)`, its fine part `η_k, β_k, a_k²` and the
//! white noise `σ²` of every primitive. The M-step is the `γ`-weighted fit of each: `μ_k,
//! Σ_k` the posterior means under a normal–inverse-Wishart prior centred on the pooled
//! within-class covariance (whose strength is chosen by the weighted evidence), the fine parts
//! by [`FinePart::fit`] warm-started from the previous library, `σ²` from the remainders.
//! The objective that compares libraries integrates the coarse weights out of the most
//! probable labelled segmentations (their normal–inverse-Wishart evidence), and the fine
//! means `η_k` too (their Gaussian evidence, [`promp::fine::eta_occam`]), and charges `½ ln N`
//! per other parameter.
//!
//! [`Likelihood::FineShape`]: crate::Likelihood::FineShape

use super::Em;
use super::context::Context;
use super::e_step::EStep;
use super::m_step::{ALPHA_FLOOR, Mixture};
use crate::error::{Error, Result};
use crate::scorer::FineShapeModel;
use faer::Mat;
use mixture::{NormalInverseWishart, PooledMember};
use promp::fine::{
    DEFAULT_FINE_COUNT, DEFAULT_FINE_WIDTH, Direction, FineFit, FinePart, Geometry, Member,
    SegmentStats,
};
use promp::{Promp, RbfBasis};
use rayon::prelude::*;
use std::collections::BTreeMap;

/// EM iterations of a fine part per M-step from a warm start, and from none.
const WARM_ITERATIONS: usize = 20;
const COLD_ITERATIONS: usize = 200;

/// Segments per triangular solve of the coarse terms (`Em::coarse_scores`): a fixed size, so
/// that the blocks, and with them the result, do not depend on the number of threads.
const COARSE_BLOCK: usize = 256;

/// What the fine-shape likelihood needs of every candidate segment, fixed for the run.
pub(crate) struct FineContext {
    /// The finer basis.
    basis: RbfBasis,
    /// One geometry per (length, scored rows).
    geometries: Vec<Geometry>,
    /// The geometry of every global segment.
    geometry_of: Vec<usize>,
    /// The statistics of every global segment.
    stats: Vec<SegmentStats>,
}

impl FineContext {
    /// The geometries and statistics of every segment of `context` (its scored rows of its
    /// shape, at the phases `t / (n − 1)`), under its basis and a finer basis of
    /// [`DEFAULT_FINE_COUNT`] functions.
    pub(crate) fn prepare(context: &Context<'_>) -> Result<FineContext> {
        let fine = RbfBasis::new(DEFAULT_FINE_COUNT, DEFAULT_FINE_WIDTH).map_err(|source| {
            Error::Promp {
                context: "fine basis".into(),
                source: Box::new(source),
            }
        })?;
        let total = context.lengths.len();
        let mut keys: BTreeMap<(usize, usize, usize), usize> = BTreeMap::new();
        let mut geometry_of = Vec::with_capacity(total);
        for g in 0..total {
            let (t, k) = context.owner[g];
            let range = context.scored(t, context.graphs[t].segments()[k]);
            let next = keys.len();
            let index = *keys
                .entry((context.lengths[g], range.start, range.end))
                .or_insert(next);
            geometry_of.push(index);
        }
        let mut ordered: Vec<((usize, usize, usize), usize)> = keys.into_iter().collect();
        ordered.sort_by_key(|&(_, index)| index);
        let geometries: Vec<Geometry> = ordered
            .par_iter()
            .map(|&((n, start, end), _)| Geometry::of_rows(&context.basis, &fine, n, start..end))
            .collect();
        let dims = context.dims();
        let stats = (0..total)
            .into_par_iter()
            .map(|g| {
                let (t, k) = context.owner[g];
                let segment = context.graphs[t].segments()[k];
                let (start, _) = context.graphs[t].rows(segment);
                let range = context.scored(t, segment);
                let data = context.data.get(t);
                geometries[geometry_of[g]].stats(dims, |i, d| {
                    context.scorer.shape_at(data, start, range.start + i, d)
                })
            })
            .collect();
        Ok(FineContext {
            basis: fine,
            geometries,
            geometry_of,
            stats,
        })
    }

    /// The first trajectory of `context` with no segmentation into segments whose scored rows
    /// determine their weights ([`Geometry::determines_weights`]): the fine-shape likelihood
    /// scores no segmentation of it.
    pub(crate) fn unsegmentable(&self, context: &Context<'_>) -> Option<usize> {
        context.graphs.iter().enumerate().position(|(t, graph)| {
            // Which cut points a segmentation of scorable segments reaches from the first;
            // segments come ordered by start, so a point is settled before any leaves it.
            let mut reached = vec![false; graph.point_count()];
            reached[0] = true;
            for (k, segment) in graph.segments().iter().enumerate() {
                let g = context.offsets[t] + k;
                if reached[segment.start]
                    && self.geometries[self.geometry_of[g]].determines_weights()
                {
                    reached[segment.end] = true;
                }
            }
            !reached[graph.point_count() - 1]
        })
    }

    /// Global segment `g` as a [`Member`] of weight 1.
    #[cfg(test)]
    pub(crate) fn member_of(&self, g: usize) -> Member<'_> {
        self.member(g, 1.0)
    }

    fn member(&self, g: usize, weight: f64) -> Member<'_> {
        Member {
            stats: &self.stats[g],
            geometry: &self.geometries[self.geometry_of[g]],
            weight,
        }
    }
}

/// Everything a primitive's fine-shape scores depend on: the key of [`Em::fine_scores`]'
/// cache.
#[derive(Clone, PartialEq)]
pub(crate) struct ScoreKey {
    promp: Promp,
    part: FinePart,
    noise: Vec<f64>,
}

/// What [`Em::fine_m_step`] gives every kept primitive: the mean and covariance of its
/// coarse weights, and the fine library.
pub(crate) struct FineStep {
    pub(crate) means: Vec<Vec<f64>>,
    pub(crate) covariances: Vec<faer::Mat<f64>>,
    pub(crate) library: FineShapeModel,
}

impl Em<'_> {
    fn fine_context(&self) -> &FineContext {
        self.context
            .fine
            .as_ref()
            .expect("the fine-shape likelihood prepares its context")
    }

    /// `log p(s | θ_k)` of every global segment and primitive under the fine-shape
    /// likelihood ([`FineShapeModel::log_densities`], as a library applied to new data scores
    /// them), `[g · K + k]`.
    ///
    /// A primitive's scores depend on nothing else of the library but the noise, so those of a
    /// (primitive, fine part, noise) this EM has scored before come from its cache (the
    /// search's moves share every primitive they do not touch).
    pub(crate) fn fine_scores(&self, mixture: &Mixture, fine: &FineShapeModel) -> Result<Vec<f64>> {
        let context = self.fine_context();
        let k_count = mixture.promps.len();
        let total = self.context.lengths.len();
        let keys: Vec<ScoreKey> = (0..k_count)
            .map(|k| ScoreKey {
                promp: mixture.promps[k].clone(),
                part: fine.parts[k].clone(),
                noise: fine.noise.clone(),
            })
            .collect();
        self.fine_shapes.scores(&keys, total, |missing| {
            let model = FineShapeModel {
                basis: fine.basis.clone(),
                parts: missing.iter().map(|&k| fine.parts[k].clone()).collect(),
                noise: fine.noise.clone(),
            };
            let promps: Vec<&Promp> = missing.iter().map(|&k| &mixture.promps[k]).collect();
            // What depends only on (geometry, primitive), once.
            let energies: Vec<Vec<Vec<f64>>> = context
                .geometries
                .par_iter()
                .map(|geometry| model.mean_energies(geometry))
                .collect();
            // The coarse terms `log N(ŵ | μ_k, Σ_k)`, one triangular solve per primitive and
            // block of segments (of a fixed size: the same result for any number of threads).
            let coarse = self.coarse_scores(&promps)?;
            let mut scored = vec![0.0; total * missing.len()];
            scored
                .par_chunks_mut(missing.len())
                .enumerate()
                .for_each(|(g, out)| {
                    let member = context.member(g, 1.0);
                    model.log_densities_with_coarse(
                        &coarse[g * missing.len()..(g + 1) * missing.len()],
                        member.stats,
                        member.geometry,
                        &energies[context.geometry_of[g]],
                        out,
                    )
                });
            Ok(scored)
        })
    }

    /// `log N(ŵ_g | μ_k, Σ_k)` of every global segment `g` under every primitive of `promps`,
    /// `[g · K + k]` ([`Promp::weight_log_densities`] on blocks of [`COARSE_BLOCK`]
    /// segments); 0 for a segment whose scored rows do not determine its weights (scored
    /// `−∞` whatever its coarse term).
    fn coarse_scores(&self, promps: &[&Promp]) -> Result<Vec<f64>> {
        let context = self.fine_context();
        let total = self.context.lengths.len();
        let k_count = promps.len();
        let starts: Vec<usize> = (0..total).step_by(COARSE_BLOCK).collect();
        let blocks = starts
            .par_iter()
            .map(|&start| {
                let end = (start + COARSE_BLOCK).min(total);
                let size = context.stats[start].weights.len();
                let determined =
                    |g: usize| context.geometries[context.geometry_of[g]].determines_weights();
                let weights = Mat::from_fn(size, end - start, |i, j| {
                    let g = start + j;
                    if determined(g) {
                        context.stats[g].weights[i]
                    } else {
                        0.0
                    }
                });
                let mut block = vec![0.0; (end - start) * k_count];
                for (k, promp) in promps.iter().enumerate() {
                    let values =
                        promp
                            .weight_log_densities(weights.as_ref())
                            .map_err(|source| Error::Promp {
                                context: format!("the weights of segments {start}..{end}"),
                                source: Box::new(source),
                            })?;
                    for (j, value) in values.into_iter().enumerate() {
                        block[j * k_count + k] = if determined(start + j) { value } else { 0.0 };
                    }
                }
                Ok(block)
            })
            .collect::<Result<Vec<Vec<f64>>>>()?;
        Ok(blocks.into_iter().flatten().collect())
    }

    /// The white noise `σ_d²`: the remainders' energy over their rows, each segment weighted
    /// by `α_s = Σ_k γ_{s,k}`, at least the run's observation noise floor.
    fn fine_noise(&self, alpha: &[f64]) -> Vec<f64> {
        let context = self.fine_context();
        let dims = self.context.dims();
        let (mut energy, mut rows) = (vec![0.0; dims], 0.0);
        for (g, &a) in alpha.iter().enumerate() {
            if a <= ALPHA_FLOOR {
                continue;
            }
            let member = context.member(g, a);
            rows += a * member.geometry.free_rows() as f64;
            for (e, r) in energy.iter_mut().zip(&member.stats.rss) {
                *e += a * r;
            }
        }
        energy
            .iter()
            .zip(&self.context.noise_floor)
            .map(|(e, floor)| (e / rows.max(1.0)).max(floor.max(1e-14)))
            .collect()
    }

    /// The fine-shape M-step's coarse weights and fine parts for the primitives `kept` from
    /// `γ` (`[g · labels + k]`): per primitive its mean and covariance (posterior means under
    /// the normal–inverse-Wishart prior of [`mixture::pooled_prior`]), and its fine part warm-started
    /// from `previous` (its part of the same index, when it has one); and `σ²`.
    pub(crate) fn fine_m_step(
        &self,
        gamma: &[f64],
        labels: usize,
        kept: &[usize],
        previous: Option<&FineShapeModel>,
    ) -> Result<FineStep> {
        let context = self.fine_context();
        let total = self.context.lengths.len();
        let alpha: Vec<f64> = (0..total)
            .map(|g| (0..labels).map(|k| gamma[g * labels + k]).sum())
            .collect();
        let sigma2 = self.fine_noise(&alpha);
        let classes: Vec<Vec<(usize, f64)>> = kept
            .iter()
            .map(|&k| {
                (0..total)
                    .map(|g| (g, gamma[g * labels + k]))
                    .filter(|&(_, w)| w > ALPHA_FLOOR)
                    .collect()
            })
            .collect();
        let (prior, _) = self.pooled_prior(&classes, &sigma2)?;
        let p = prior.dims();
        // Each primitive's fit is its own, so the primitives run in parallel (the result does
        // not depend on the threads).
        type Fitted = (Vec<f64>, faer::Mat<f64>, FinePart);
        let fitted: Vec<Fitted> = classes
            .par_iter()
            .zip(kept)
            .map(|(class, &k)| {
                let posterior = prior.posterior(
                    class
                        .iter()
                        .map(|&(g, w)| (context.stats[g].weights.as_slice(), w)),
                );
                let covariance = posterior.expected_covariance();
                let members: Vec<Member<'_>> =
                    class.iter().map(|&(g, w)| context.member(g, w)).collect();
                let start = previous.and_then(|f| f.parts.get(k)).cloned();
                let settings = FineFit {
                    max_iterations: if start.is_some() {
                        WARM_ITERATIONS
                    } else {
                        COLD_ITERATIONS
                    },
                    ..FineFit::default()
                };
                (
                    posterior.mean,
                    faer::Mat::from_fn(p, p, |i, j| covariance[i * p + j]),
                    FinePart::fit(&members, &sigma2, start, settings).1,
                )
            })
            .collect();
        let mut means = Vec::with_capacity(kept.len());
        let mut covariances = Vec::with_capacity(kept.len());
        let mut parts = Vec::with_capacity(kept.len());
        for (mean, covariance, part) in fitted {
            means.push(mean);
            covariances.push(covariance);
            parts.push(part);
        }
        Ok(FineStep {
            means,
            covariances,
            library: FineShapeModel {
                basis: context.basis.clone(),
                parts,
                noise: sigma2,
            },
        })
    }

    /// The normal–inverse-Wishart prior of the coarse weights shared by weighted `classes`
    /// (global segment, weight), [`mixture::pooled_prior`]: that prior and its evidence.
    fn pooled_prior(
        &self,
        classes: &[Vec<(usize, f64)>],
        sigma2: &[f64],
    ) -> Result<(NormalInverseWishart, f64)> {
        let context = self.fine_context();
        let members: Vec<Vec<PooledMember<'_>>> = classes
            .iter()
            .map(|class| {
                class
                    .iter()
                    .map(|&(g, weight)| PooledMember {
                        point: &context.stats[g].weights,
                        g_inv: context.geometries[context.geometry_of[g]].g_inv(),
                        weight,
                    })
                    .collect()
            })
            .collect();
        let chosen = mixture::pooled_prior(&members, sigma2).map_err(|source| Error::Mixture {
            context: "the coarse weights' prior".into(),
            source: Box::new(source),
        })?;
        Ok((chosen.prior, chosen.evidence))
    }

    /// The fine-shape objective of `(mixture, e)`: the most probable labelled segmentations'
    /// `Σ log f` with each segment's coarse term `log N(ŵ | μ_k, Σ_k)` replaced by its class's
    /// normal–inverse-Wishart evidence (the coarse weights integrated out, so that a primitive
    /// pays for its `μ_k, Σ_k` through the evidence), minus the fine means' Occam factors
    /// ([`promp::fine::eta_occam`]: `η_k` integrated out under `N(0, τ_d² I)`, at the
    /// least-cost `τ_d²` of each dimension, so that a primitive pays for its fine mean by
    /// what its segments determine of it rather than `½ ln N` per value), minus `½ ln N`
    /// per other parameter: per primitive `2D` for `β` and `a²`, 2 for its duration, `K`
    /// for its transitions, `K − 1` starts, `D` noises and `D` prior variances (`N` the
    /// segments).
    pub(crate) fn fine_penalised(&self, mixture: &Mixture, e: &EStep) -> Result<f64> {
        let context = self.fine_context();
        let step = e
            .semi_markov
            .as_ref()
            .expect("a semi-Markov library has a semi-Markov E-step");
        let fine = mixture
            .fine
            .as_ref()
            .expect("a fine-shape library has its fine parts");
        let k_count = mixture.promps.len();
        let mut classes: Vec<Vec<(usize, f64)>> = vec![Vec::new(); k_count];
        let mut plug_in = 0.0;
        for (t, segments) in e.map.iter().enumerate() {
            for (segment, &label) in segments.iter().zip(&step.labels[t]) {
                let g = self.context.global(t, *segment);
                classes[label].push((g, 1.0));
                plug_in += mixture.promps[label]
                    .weight_log_density(&context.stats[g].weights)
                    .map_err(|source| Error::Promp {
                        context: format!("segment {g}'s weights"),
                        source: Box::new(source),
                    })?;
            }
        }
        // The fine means' Occam factors: each class's information spectra at its part, one
        // prior variance per dimension shared by the classes.
        let spectra: Vec<Vec<Vec<Direction>>> = classes
            .iter()
            .enumerate()
            .filter(|(_, class)| !class.is_empty())
            .map(|(label, class)| {
                let members: Vec<Member<'_>> =
                    class.iter().map(|&(g, w)| context.member(g, w)).collect();
                fine.parts[label]
                    .information_spectra(&members, &fine.noise)
                    .map_err(|source| Error::Promp {
                        context: format!("primitive {label}'s fine mean"),
                        source: Box::new(source),
                    })
            })
            .collect::<Result<_>>()?;
        let occam = promp::fine::library_occam(&spectra);
        classes.retain(|c| !c.is_empty());
        let (_, evidence) = self.pooled_prior(&classes, &fine.noise)?;
        let dims = self.context.dims() as f64;
        let k = classes.len() as f64;
        // Per primitive `β_d` and `a_d²`, its duration (2), transitions with the end (`K`);
        // `K − 1` starts; per dimension `σ_d²` and the fine means' prior variance `τ_d²`.
        let parameters = 2.0 * dims * k + 2.0 * k + k * k + (k - 1.0) + 2.0 * dims;
        let segments: usize = e.map.iter().map(Vec::len).sum();
        let fit: f64 = step.map_log_score.iter().sum();
        Ok(fit - plug_in + evidence - occam - 0.5 * parameters * (segments.max(1) as f64).ln())
    }
}
