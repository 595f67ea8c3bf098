//! The semi-Markov model's E- and M-steps ([`SegmentModel::SemiMarkov`]): a segment `s`
//! labelled `k` scores `c · log p(s | θ_k) + log p(d_s | k) + log p(c_s)` and consecutive
//! labels `log A[k', k]`; the forward–backward over (cut, primitive)
//! ([`segment_graph::semi_markov`]) gives `γ_{s,k}`, the expected transitions and `log Z`,
//! Viterbi the most probable labelled segmentation. The M-step is the exact weighted
//! maximum-likelihood step of that model on the projections `W` (the ProMPs as Eqs. 20–22
//! with `γ` in place of `α_s β_{k,s}`), durations and transitions from the expected counts
//! with weak priors.
//!
//! [`SegmentModel::SemiMarkov`]: crate::SegmentModel::SemiMarkov

use super::e_step::{EStep, SemiMarkovStep, argmax};
use super::m_step::{ALPHA_FLOOR, Mixture, weighted_covariance};
use super::{Em, Step};
use crate::duration::Duration;
use crate::error::{Error, Result};
use promp::{Promp, log_sum_exp};
use rayon::prelude::*;
use segment_graph::{Transitions, semi_markov};

/// Dirichlet pseudo-count added to every expected transition count (START → END excepted)
/// before the rows are normalised: a transition never seen keeps a small probability.
pub(crate) const TRANSITION_PSEUDO_COUNT: f64 = 0.5;

/// What the semi-Markov model adds to a library: durations and transitions.
#[derive(Clone, Debug)]
pub(crate) struct Order {
    /// `log A`, `(K+1) × (K+1)` with START row and END column `K`.
    pub(crate) transitions: Transitions,
    /// The duration of every primitive.
    pub(crate) durations: Vec<Duration>,
}

impl Order {
    /// `log A` from expected counts `(K+1) × (K+1)` plus [`TRANSITION_PSEUDO_COUNT`]: every
    /// row normalised over the labels and END, the START row over the labels.
    pub(crate) fn transitions_from(labels: usize, counts: &[f64]) -> Result<Transitions> {
        // The library's table smooths and normalises its rows by the same rule.
        let smoothed = crate::transitions::Transitions {
            primitives: labels,
            counts: counts.to_vec(),
        };
        let mut table = Vec::with_capacity(counts.len());
        for from in 0..=labels {
            let row = smoothed.probabilities(from, TRANSITION_PSEUDO_COUNT)?;
            table.extend(row.iter().map(|p| p.ln()));
        }
        Transitions::new(labels, table).map_err(|source| Error::Graph {
            context: "transitions".into(),
            source: Box::new(source),
        })
    }
}

impl Em<'_> {
    /// The semi-Markov E-step, tempered by `β`: every (segment, label) log-factor and every
    /// `log A` entry multiplied by `β` ([`Em::tempered_e_step`]). `log_score` holds each
    /// segment's `logsumexp_k (c · log p(s|θ_k) + log p(d_s|k))`, `best` the label of highest
    /// `γ_{s,k}`.
    pub(crate) fn semi_markov_e_step(
        &self,
        mixture: &Mixture,
        order: &Order,
        beta: f64,
    ) -> Result<EStep> {
        let context = &self.context;
        let k_count = mixture.promps.len();
        let shape = match &mixture.fine {
            Some(fine) => self.fine_scores(mixture, fine)?,
            None => self.shape_scores(mixture)?,
        };
        let total = context.lengths.len();
        let graph_error = |t: usize| {
            move |source: segment_graph::Error| Error::Graph {
                context: format!("trajectory {t}"),
                source: Box::new(source),
            }
        };
        let tempered = Transitions::new(
            k_count,
            order
                .transitions
                .log_table()
                .iter()
                .map(|v| beta * v)
                .collect(),
        )
        .map_err(graph_error(0))?;
        let durations: Vec<f64> = (0..total)
            .flat_map(|g| {
                let d = (context.lengths[g] - 1) as f64;
                order.durations.iter().map(move |m| m.log_probability(d))
            })
            .collect();
        // Without the cut prior for the fine-shape likelihood (`Em::segment_cost_of`).
        let cut_prior = mixture.fine.is_none();
        type PerTrajectory = (
            semi_markov::LabelledPosterior,
            semi_markov::LabelledSegmentation,
        );
        let per_trajectory: Vec<PerTrajectory> = context
            .graphs
            .par_iter()
            .enumerate()
            .map(|(t, graph)| -> Result<PerTrajectory> {
                let offset = context.offsets[t];
                let scores: Vec<f64> = (0..graph.len() * k_count)
                    .map(|i| {
                        let (s, g) = (i / k_count, offset * k_count + i);
                        let prior = if cut_prior {
                            context.log_priors[t][s]
                        } else {
                            0.0
                        };
                        beta * (shape[g] + durations[g] + prior)
                    })
                    .collect();
                let posterior =
                    semi_markov::posterior(graph, &scores, &tempered).map_err(graph_error(t))?;
                let map = semi_markov::most_probable(graph, &scores, &tempered)
                    .map_err(graph_error(t))?;
                Ok((posterior, map))
            })
            .collect::<Result<Vec<_>>>()?;
        let width = k_count + 1;
        let mut step = SemiMarkovStep {
            gamma: Vec::with_capacity(total * k_count),
            transitions: vec![0.0; width * width],
            labels: Vec::with_capacity(per_trajectory.len()),
            map_log_score: Vec::with_capacity(per_trajectory.len()),
        };
        let (mut alpha, mut map, mut log_z) = (Vec::with_capacity(total), Vec::new(), Vec::new());
        for (posterior, best) in per_trajectory {
            step.gamma.extend(&posterior.marginals);
            alpha.extend(&posterior.alpha);
            for (sum, x) in step
                .transitions
                .iter_mut()
                .zip(&posterior.expected_transitions)
            {
                *sum += x;
            }
            log_z.push(posterior.log_z);
            map.push(best.segments());
            step.labels.push(best.labels());
            step.map_log_score.push(best.log_score);
        }
        let mut per_k = vec![0.0; k_count];
        let (mut log_score, mut best) = (vec![0.0; total], vec![0; total]);
        for g in 0..total {
            for (k, v) in per_k.iter_mut().enumerate() {
                *v = shape[g * k_count + k] + durations[g * k_count + k];
            }
            log_score[g] = log_sum_exp(&per_k);
            best[g] = argmax(&step.gamma[g * k_count..(g + 1) * k_count]);
        }
        Ok(EStep {
            alpha,
            map,
            best,
            log_score,
            log_z,
            shape,
            semi_markov: Some(step),
        })
    }

    /// The semi-Markov M-step from `γ` (`[g · K + k]`) and the expected transition counts:
    /// every primitive's ProMP is the `γ_{·,k}`-weighted mean and covariance of the
    /// projections `W` (plus the covariance regularisation), its duration the weighted fit of
    /// [`Duration::fit`], `log A` by [`Order::transitions_from`], and the reported weights
    /// `λ_k ∝ Σ_s γ_{s,k}`. A primitive whose expected segment count is below
    /// [`ALPHA_FLOOR`] is dropped (with its row and column of the counts). With the
    /// fine-shape likelihood the weights' means and covariances, the fine parts and the noise
    /// are [`Em::fine_m_step`]'s, its fine parts warm-started from `previous`'s.
    pub(crate) fn semi_markov_m_step(
        &self,
        gamma: &[f64],
        counts: &[f64],
        labels: usize,
        iteration: usize,
        previous: Option<&Mixture>,
    ) -> Result<Mixture> {
        self.timers.time(Step::M, || {
            let context = &self.context;
            let total = context.lengths.len();
            let width = context.projections.width;
            // A primitive's mass counts only the segments the M-step uses (`γ` above the floor),
            // so a kept primitive always has segments to be estimated from.
            let mass: Vec<f64> = (0..labels)
                .map(|k| {
                    (0..total)
                        .map(|g| gamma[g * labels + k])
                        .filter(|&w| w > ALPHA_FLOOR)
                        .sum()
                })
                .collect();
            let kept: Vec<usize> = (0..labels).filter(|&k| mass[k] > ALPHA_FLOOR).collect();
            if kept.is_empty() {
                return Err(Error::config(
                    "model",
                    format!("semi-Markov M-step {iteration}: no primitive has any weight"),
                ));
            }
            let all_mass: f64 = kept.iter().map(|&k| mass[k]).sum();
            let typical = {
                let lengths: f64 = context.lengths.iter().map(|&n| ((n - 1) as f64).ln()).sum();
                lengths / total as f64
            };
            let (fine_moments, fine) = match &context.fine {
                Some(_) => {
                    let step = self.fine_m_step(
                        gamma,
                        labels,
                        &kept,
                        previous.and_then(|m| m.fine.as_ref()),
                    )?;
                    (Some((step.means, step.covariances)), Some(step.library))
                }
                None => (None, None),
            };
            let mut promps = Vec::with_capacity(kept.len());
            let mut means = Vec::with_capacity(kept.len());
            let mut covariances = Vec::with_capacity(kept.len());
            let mut durations = Vec::with_capacity(kept.len());
            for (index, &k) in kept.iter().enumerate() {
                let active: Vec<usize> = (0..total)
                    .filter(|&g| gamma[g * labels + k] > ALPHA_FLOOR)
                    .collect();
                let weights: Vec<f64> = active.iter().map(|&g| gamma[g * labels + k]).collect();
                let (mean, covariance) = match &fine_moments {
                    Some((means, covariances)) => {
                        (means[index].clone(), covariances[index].clone())
                    }
                    None => {
                        let points = context.projection_rows(&active)?;
                        let sum: f64 = weights.iter().sum();
                        let mean: Vec<f64> = (0..width)
                            .map(|j| {
                                (0..active.len())
                                    .map(|i| weights[i] * points[(i, j)])
                                    .sum::<f64>()
                                    / sum
                            })
                            .collect();
                        let mut covariance = weighted_covariance(&points, &weights);
                        for j in 0..width {
                            covariance[(j, j)] += context.regularization;
                        }
                        (mean, covariance)
                    }
                };
                durations.push(Duration::fit(
                    active
                        .iter()
                        .zip(&weights)
                        .map(|(&g, &w)| ((context.lengths[g] - 1) as f64, w)),
                    typical,
                ));
                let promp = Promp::new(
                    context.basis.clone(),
                    context.dims(),
                    mean.clone(),
                    covariance.clone(),
                    context.noise.clone(),
                )
                .map_err(|source| Error::Promp {
                    context: format!("primitive {k}, semi-Markov iteration {iteration}"),
                    source: Box::new(source),
                })?;
                promps.push(promp);
                means.push(mean);
                covariances.push(covariance);
            }
            let old_width = labels + 1;
            let new_labels = kept.len();
            let index = |i: usize| {
                if i == labels {
                    new_labels
                } else {
                    kept.iter().position(|&k| k == i).expect("kept")
                }
            };
            let mut kept_counts = vec![0.0; (new_labels + 1) * (new_labels + 1)];
            let states: Vec<usize> = kept.iter().copied().chain([labels]).collect();
            for &from in &states {
                for &to in &states {
                    kept_counts[index(from) * (new_labels + 1) + index(to)] =
                        counts[from * old_width + to];
                }
            }
            let weights: Vec<f64> = kept.iter().map(|&k| mass[k] / all_mass).collect();
            let gmm = mixture::GaussianMixture::new(weights.clone(), means, covariances).map_err(
                |source| Error::Mixture {
                    context: format!("semi-Markov M-step {iteration}"),
                    source: Box::new(source),
                },
            )?;
            Ok(Mixture {
                promps,
                log_weights: weights.iter().map(|w| w.ln()).collect(),
                gmm,
                proposed: labels,
                dropped: labels - new_labels,
                order: Some(Order {
                    transitions: Order::transitions_from(new_labels, &kept_counts)?,
                    durations,
                }),
                fine,
            })
        })
    }

    /// The semi-Markov model's first library from a paper-model result `(mixture, e)`:
    /// `γ_{s,k} = α_s · r_{s,k}` with `r` the responsibilities of Eq. 4's mixture for the
    /// segment, and the transitions counted from the most probable segmentation labelled by
    /// its best primitives.
    pub(crate) fn semi_markov_start(
        &self,
        mixture: &Mixture,
        e: &EStep,
        iteration: usize,
    ) -> Result<Mixture> {
        let k_count = mixture.promps.len();
        let total = self.context.lengths.len();
        let mut gamma = vec![0.0; total * k_count];
        let mut per_k = vec![0.0; k_count];
        for g in 0..total {
            for (k, v) in per_k.iter_mut().enumerate() {
                *v = mixture.log_weights[k] + e.shape[g * k_count + k];
            }
            let norm = log_sum_exp(&per_k);
            for k in 0..k_count {
                gamma[g * k_count + k] = e.alpha[g] * (per_k[k] - norm).exp();
            }
        }
        let mut counts = crate::transitions::Transitions::empty(k_count);
        for (t, segments) in e.map.iter().enumerate() {
            counts.add_sequence(
                segments
                    .iter()
                    .map(|segment| e.best[self.context.global(t, *segment)]),
            );
        }
        self.semi_markov_m_step(&gamma, &counts.counts, k_count, iteration, None)
    }
}
