//! The E-step: the factor `f(s) = p(c_s) p(s | Θ)` of every segment (defined with Eq. 11;
//! `p(s | Θ)` by Eq. 4 through the [`SegmentScorer`](crate::SegmentScorer)), in log space;
//! then by message passing over each trajectory's segment graph the posterior weights `α_s`
//! (Eq. 12), `log Z` (Eq. 11; `log p(τ | Θ)` of Eq. 6 up to the constant `log p_c`) and the
//! most probable segmentation.

use super::m_step::Mixture;
use super::{Em, Step};
use crate::error::{Error, Result};
use crate::scorer::{LengthScorer, Likelihood, Projected};
use promp::{BATCH_LANES, SegmentBatch};
use promp::{Promp, log_sum_exp};
use rayon::prelude::*;
use segment_graph::Segment;
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};

/// The result of one E-step.
#[derive(Clone)]
pub(crate) struct EStep {
    /// `α_s` of every global segment (Eq. 12).
    pub(crate) alpha: Vec<f64>,
    /// The most probable segmentation of every trajectory.
    pub(crate) map: Vec<Vec<Segment>>,
    /// Best primitive for every global segment.
    pub(crate) best: Vec<usize>,
    /// `log p(s|Θ)` of every global segment (weighted by `c`, untempered); the tests check
    /// the tempered posterior against it.
    #[cfg_attr(not(test), allow(dead_code))]
    pub(crate) log_score: Vec<f64>,
    /// `log Z` of every trajectory (of the tempered posterior when tempered).
    pub(crate) log_z: Vec<f64>,
    /// `c · log p(s | θ_k)` of every global segment and primitive, `[g · K + k]`.
    pub(crate) shape: Vec<f64>,
    /// What the semi-Markov model adds (`None` for the paper's model).
    pub(crate) semi_markov: Option<SemiMarkovStep>,
}

/// The semi-Markov E-step's posterior over labels.
#[derive(Clone)]
pub(crate) struct SemiMarkovStep {
    /// `γ_{s,k}`: the posterior probability that segment `s` is in the segmentation with label
    /// `k`, `[g · K + k]` (`Σ_k γ_{s,k} = α_s`).
    pub(crate) gamma: Vec<f64>,
    /// Expected transition counts summed over the trajectories, `(K+1) × (K+1)` with START
    /// row and END column `K`.
    pub(crate) transitions: Vec<f64>,
    /// The labels of the most probable labelled segmentation, one per segment of `map`.
    pub(crate) labels: Vec<Vec<usize>>,
    /// `log f` of every trajectory's most probable labelled segmentation: the log joint
    /// probability of the trajectory and that segmentation (up to the cut prior's constant;
    /// tempered when the E-step is).
    pub(crate) map_log_score: Vec<f64>,
}

impl EStep {
    /// `Σ_τ log Z_τ`: the objective (Eq. 6), or its tempered version.
    pub(crate) fn total(&self) -> f64 {
        self.log_z.iter().sum()
    }

    /// Active interior cuts of every most probable segmentation.
    pub(crate) fn active_cuts(&self) -> Vec<usize> {
        self.map.iter().map(|s| s.len() - 1).collect()
    }
}

impl Em<'_> {
    /// The E-step ([`Em::tempered_e_step`] at `β = 1`).
    pub(crate) fn e_step(&self, mixture: &Mixture) -> Result<EStep> {
        self.tempered_e_step(mixture, 1.0)
    }

    /// The E-step with the posterior over segmentations tempered by `β = beta`: with the
    /// log-factors `f_s = log f(s) = log p(s|Θ) + log p(c_s)` (`log p(s|Θ) = logsumexp_k(log λ_k + c log
    /// p(s|θ_k))`), `α_s = Σ_{S∋s} exp(β Σ_{s'∈S} f_{s'}) / Z_β` and `log Z_β = log Σ_S exp(β
    /// Σ_{s∈S} f_s)`, by message passing; `β = 1` is the E-step. The segments are scored in
    /// groups of one length, so the per-step marginals of each (length, primitive) are
    /// computed once. The most probable segmentation and `log p(s|Θ)` do not depend on `β`.
    pub(crate) fn tempered_e_step(&self, mixture: &Mixture, beta: f64) -> Result<EStep> {
        self.timers
            .time(Step::E, || self.untimed_e_step(mixture, beta))
    }

    /// [`Em::tempered_e_step`] without its timer.
    fn untimed_e_step(&self, mixture: &Mixture, beta: f64) -> Result<EStep> {
        if let Some(order) = &mixture.order {
            return self.semi_markov_e_step(mixture, order, beta);
        }
        let context = &self.context;
        let k_count = mixture.promps.len();
        let shape = self.shape_scores(mixture)?;
        let total = context.lengths.len();
        let mut log_score = vec![0.0; total];
        let mut best = vec![0; total];
        let mut per_k = vec![0.0; k_count];
        for g in 0..total {
            for (k, v) in per_k.iter_mut().enumerate() {
                *v = mixture.log_weights[k] + shape[g * k_count + k];
            }
            log_score[g] = log_sum_exp(&per_k);
            best[g] = argmax(&per_k);
        }
        let per_trajectory: Vec<(Vec<f64>, Vec<Segment>, f64)> = context
            .graphs
            .par_iter()
            .enumerate()
            .map(|(t, graph)| -> Result<(Vec<f64>, Vec<Segment>, f64)> {
                let offset = context.offsets[t];
                let factors: Vec<f64> = (0..graph.len())
                    .map(|k| beta * (log_score[offset + k] + context.log_priors[t][k]))
                    .collect();
                let wrap = |source: segment_graph::Error| Error::Graph {
                    context: format!("trajectory {t}"),
                    source: Box::new(source),
                };
                let posterior = segment_graph::posterior(graph, &factors).map_err(wrap)?;
                let map = segment_graph::most_probable(graph, &factors).map_err(wrap)?;
                Ok((posterior.alpha, map.segments, posterior.log_z))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut alpha = Vec::with_capacity(total);
        let mut map = Vec::with_capacity(per_trajectory.len());
        let mut log_z = Vec::with_capacity(per_trajectory.len());
        for (a, m, z) in per_trajectory {
            alpha.extend(a);
            map.push(m);
            log_z.push(z);
        }
        Ok(EStep {
            alpha,
            map,
            best,
            log_score,
            log_z,
            shape,
            semi_markov: None,
        })
    }

    /// `c · log p(s | θ_k)` of every global segment `s` and primitive `k` (Eq. 4's terms
    /// without `log λ_k`, through the [`SegmentScorer`](crate::SegmentScorer)), laid out
    /// `[g · K + k]`. A primitive's scores depend on nothing else of the library, so those of
    /// a primitive this EM has scored before come from its [`ShapeCache`] (the search's moves
    /// share every primitive they do not touch); the others are scored in groups of one
    /// length, so the per-step marginals of each (length, primitive) are computed once.
    pub(crate) fn shape_scores(&self, mixture: &Mixture) -> Result<Vec<f64>> {
        let total = self.context.lengths.len();
        self.shapes.scores(&mixture.promps, total, |missing| {
            let promps: Vec<&Promp> = missing.iter().map(|&k| &mixture.promps[k]).collect();
            self.score_shapes(&promps)
        })
    }

    /// `c · log p(s | θ)` of every global segment under each of `promps`, `[g · P + p]`.
    fn score_shapes(&self, promps: &[&Promp]) -> Result<Vec<f64>> {
        let context = &self.context;
        let k_count = promps.len();
        let split = context.scorer.likelihood == Likelihood::Split;
        let zeros = vec![0.0; k_count];
        // Per length: its segments and their scores, `K` per segment, in one buffer (not one
        // allocation per segment: fleets have millions of segments).
        let scored: Vec<(Vec<usize>, Vec<f64>)> = context
            .by_length
            .par_iter()
            .enumerate()
            .map(|(index, (n, members))| -> Result<(Vec<usize>, Vec<f64>)> {
                let scorer = context.length_scorer(index, promps.iter().copied())?;
                if !split {
                    return self.score_length_in_batches(&scorer, *n, members, k_count);
                }
                // The split likelihood: every segment alone, with its kept projection.
                let mut values = vec![0.0; members.len() * k_count];
                for (&g, per_k) in members.iter().zip(values.chunks_mut(k_count)) {
                    let (t, k) = context.owner[g];
                    let segment = context.graphs[t].segments()[k];
                    let (start, end) = context.graphs[t].rows(segment);
                    let range = context.scored(t, segment);
                    let projected = Projected {
                        weights: context.projections.stored_row(g),
                        residual_log_density: context.residual_log_density[g],
                    };
                    context
                        .scorer
                        .with_shape(context.data.get(t), start, end, |shape| {
                            scorer.score(shape, range, Some(projected), &zeros, per_k)
                        })?;
                }
                Ok((members.clone(), values))
            })
            .collect::<Result<Vec<_>>>()?;
        let mut shape = vec![0.0; context.lengths.len() * k_count];
        for (members, values) in scored {
            for (&g, per_k) in members.iter().zip(values.chunks(k_count)) {
                shape[g * k_count..(g + 1) * k_count].copy_from_slice(per_k);
            }
        }
        Ok(shape)
    }
}

impl Em<'_> {
    /// The per-step scores of the segments `members` (all of `n` rows) under the primitives
    /// of `scorer`, [`BATCH_LANES`] segments with the same scored rows at a time: the segments
    /// `g` and, `K` per segment in the same order, `c · log p(s_g | θ_k)`.
    fn score_length_in_batches(
        &self,
        scorer: &LengthScorer<'_>,
        n: usize,
        members: &[usize],
        k_count: usize,
    ) -> Result<(Vec<usize>, Vec<f64>)> {
        let context = &self.context;
        let zeros = vec![0.0; k_count];
        // The members by their scored rows (a trajectory's last segment may score one more).
        let mut by_rows: Vec<(std::ops::Range<usize>, Vec<usize>)> = Vec::new();
        for &g in members {
            let (t, k) = context.owner[g];
            let range = context.scored(t, context.graphs[t].segments()[k]);
            match by_rows.iter_mut().find(|(r, _)| *r == range) {
                Some((_, list)) => list.push(g),
                None => by_rows.push((range, vec![g])),
            }
        }
        let dims = context.dims();
        let mut batch = SegmentBatch::new(n, dims);
        let mut values = vec![0.0; BATCH_LANES * k_count];
        let mut out = (
            Vec::with_capacity(members.len()),
            Vec::with_capacity(members.len() * k_count),
        );
        for (range, list) in by_rows {
            for chunk in list.chunks(BATCH_LANES) {
                batch.clear();
                for &g in chunk {
                    let (t, k) = context.owner[g];
                    let (start, _) = context.graphs[t].rows(context.graphs[t].segments()[k]);
                    // The rows as `SegmentScorer::shape_at` gives them.
                    batch.push_rows(
                        context.data.get(t),
                        start,
                        context.scorer.translation_invariant,
                    );
                }
                scorer.score_batch(&batch, range.clone(), &zeros, &mut values)?;
                out.0.extend_from_slice(chunk);
                out.1.extend_from_slice(&values[..chunk.len() * k_count]);
            }
        }
        Ok(out)
    }
}

/// Scores of every segment under the primitives an EM has scored most recently, so that a
/// primitive met again (unchanged by a search move, or by a screening M-step from the same
/// posterior) is not scored again. Looked up by equality of everything the scores depend on
/// (`K`: the primitive; for the fine-shape likelihood also its fine part and the noise), so a
/// hit is exactly what scoring would give. Holds at most [`ShapeCache::BUDGET`] scores in all.
pub(crate) struct ShapeCache<K = Promp> {
    entries: Mutex<VecDeque<(K, Arc<Vec<f64>>)>>,
}

impl<K> Default for ShapeCache<K> {
    fn default() -> Self {
        Self {
            entries: Mutex::new(VecDeque::new()),
        }
    }
}

impl<K: PartialEq + Clone> ShapeCache<K> {
    /// Scores the cache may hold (8 bytes each): 64 MB.
    const BUDGET: usize = 8 << 20;

    /// The scores `[g · K + k]` of every one of `total` segments under the primitives `keys`:
    /// the cached columns, and the others from `score(missing)`, which gives `[g · m + i]` for
    /// the `m` primitives `missing` (indices into `keys`, in order); those are cached.
    pub(crate) fn scores(
        &self,
        keys: &[K],
        total: usize,
        score: impl FnOnce(&[usize]) -> Result<Vec<f64>>,
    ) -> Result<Vec<f64>> {
        let mut columns: Vec<Option<Arc<Vec<f64>>>> =
            keys.iter().map(|key| self.get(key)).collect();
        let missing: Vec<usize> = (0..keys.len()).filter(|&k| columns[k].is_none()).collect();
        if !missing.is_empty() {
            let scored = score(&missing)?;
            let m = missing.len();
            for (i, &k) in missing.iter().enumerate() {
                let column = Arc::new((0..total).map(|g| scored[g * m + i]).collect::<Vec<_>>());
                self.insert(&keys[k], Arc::clone(&column));
                columns[k] = Some(column);
            }
        }
        Ok(interleave(&columns, total))
    }

    /// The scores of `promp`, if it is cached.
    fn get(&self, promp: &K) -> Option<Arc<Vec<f64>>> {
        let entries = self
            .entries
            .lock()
            .expect("the cache lock is never poisoned");
        entries
            .iter()
            .find(|(cached, _)| cached == promp)
            .map(|(_, column)| Arc::clone(column))
    }

    /// Caches the scores of `promp`, dropping the oldest entries past the budget.
    fn insert(&self, promp: &K, column: Arc<Vec<f64>>) {
        let capacity = Self::BUDGET / column.len().max(1);
        if capacity == 0 {
            return;
        }
        let mut entries = self
            .entries
            .lock()
            .expect("the cache lock is never poisoned");
        while entries.len() >= capacity {
            entries.pop_front();
        }
        entries.push_back((promp.clone(), column));
    }
}

/// The scores `[g · K + k]` of every one of `total` segments from one column per primitive,
/// every column filled.
fn interleave(columns: &[Option<Arc<Vec<f64>>>], total: usize) -> Vec<f64> {
    let k_count = columns.len();
    let mut shape = vec![0.0; total * k_count];
    for (k, column) in columns.iter().enumerate() {
        let column = column.as_ref().expect("every primitive is scored");
        for (g, &value) in column.iter().enumerate() {
            shape[g * k_count + k] = value;
        }
    }
    shape
}

/// The index of the largest value (the first of equal ones).
pub(crate) fn argmax(values: &[f64]) -> usize {
    values
        .iter()
        .enumerate()
        .fold(
            (0, f64::NEG_INFINITY),
            |acc, (c, &v)| if v > acc.1 { (c, v) } else { acc },
        )
        .0
}
