//! The starts of ProbS's EM beyond the paper's (which continues from the EM-GMM baseline):
//! a library learned on a weighting of the segments, deterministic annealing of the
//! segmentation posterior, and perturbation restarts (iterated local search).

use super::context::Context;
use super::e_step::EStep;
use super::m_step::Mixture;
use super::{Em, Run};
use crate::error::{Error, Result};
use crate::params::ANNEALING_SCHEDULE;
use crate::results::{Ending, Iteration};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use segment_graph::{CutPrior, Segment, SegmentGraph};
use std::time::Instant;

/// Mixed into [`Params::seed`](crate::Params::seed) for the restarts, so that they draw apart
/// from G-means.
const RESTART_SEED: u64 = 0x7265_7374_6172_7473;

impl Em<'_> {
    /// The first library of a start: learned with weights `alpha` on the segmentations `map`,
    /// its E-step, and the history record (iteration 1) saying how it was made.
    pub(crate) fn learn_on(
        &self,
        alpha: &[f64],
        map: &[Vec<Segment>],
        started: Instant,
        note: String,
    ) -> Result<(Mixture, EStep, Iteration)> {
        let mixture = self.m_step(alpha, map, None, false, 0)?;
        let e = self.e_step(&mixture)?;
        let record = start_record(&e, &mixture, started, note);
        Ok((mixture, e, record))
    }

    /// The first library of a labelled start ([`Params::fit_from_labelled`]): the
    /// semi-Markov M-step with `γ` one-hot on the given segments and labels and the
    /// transitions counted from the label sequences, its E-step, and the history record
    /// (iteration 1). `labels` are checked by `input::given_labels`: one per segment, every
    /// one of `0..K` used.
    ///
    /// [`Params::fit_from_labelled`]: crate::Params::fit_from_labelled
    pub(crate) fn learn_labelled(
        &self,
        segmentations: &[Vec<Segment>],
        labels: &[Vec<usize>],
        started: Instant,
    ) -> Result<(Mixture, EStep, Iteration)> {
        let k_count = labels.iter().flatten().max().map_or(1, |&k| k + 1);
        let labelled: Vec<Vec<(Segment, usize)>> = segmentations
            .iter()
            .zip(labels)
            .map(|(segments, labels)| {
                segments
                    .iter()
                    .copied()
                    .zip(labels.iter().copied())
                    .collect()
            })
            .collect();
        // The given segmentations were checked against the maximum span.
        let mixture = self
            .labelled_m_step(&labelled, k_count, 1, None)?
            .expect("a given segment is one of its graph's");
        let e = self.e_step(&mixture)?;
        let record = start_record(
            &e,
            &mixture,
            started,
            "start: semi-Markov library learned on the given labelled segmentation".into(),
        );
        Ok((mixture, e, record))
    }

    /// The library of [`Start::Annealed`]: EM from `mixture` converged at every `β` of
    /// [`ANNEALING_SCHEDULE`] in turn, its untempered E-step, and the history record
    /// (iteration 1) that says how many tempered iterations it took.
    pub(crate) fn anneal(
        &self,
        mut mixture: Mixture,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Iteration)> {
        let started = Instant::now();
        let mut stages = Vec::with_capacity(ANNEALING_SCHEDULE.len());
        for beta in ANNEALING_SCHEDULE {
            let e = self.tempered_e_step(&mixture, beta)?;
            let mut stage = Vec::new();
            // Progress sees the tempered iterations too, marked as such (they are not part of
            // the history: their objective is the tempered one).
            let mut tempered = |record: &Iteration| {
                let mut record = record.clone();
                record.note = Some(match record.note.take() {
                    Some(note) => format!("annealing at β = {beta}: {note}"),
                    None => format!("annealing at β = {beta}"),
                });
                record.tempered = Some(beta);
                progress(&record);
            };
            let ending;
            (mixture, _, ending) =
                self.tempered_iterate(mixture, e, beta, &mut stage, &mut tempered)?;
            // A stopped stage's last record is the M-step it rejected.
            let (count, outcome) = match ending {
                Ending::Stopped => (stage.len() - 1, "then stopped"),
                Ending::IterationCap => (stage.len(), "the cap"),
                Ending::TimeLimit => (stage.len(), "the time limit"),
                Ending::Converged | Ending::NoIterations => (stage.len(), "converged"),
            };
            stages.push(format!("β = {beta}: {count} iterations, {outcome}"));
        }
        let e = self.e_step(&mixture)?;
        let note = format!(
            "start: deterministic annealing from the EM-GMM baseline, the segmentation posterior tempered ({})",
            stages.join("; ")
        );
        let record = start_record(&e, &mixture, started, note);
        Ok((mixture, e, record))
    }

    /// [`Params::restarts`] rounds of iterated local search: EM from the best run's most
    /// probable segmentation with every candidate cut flipped with probability
    /// [`Params::restart_flip`]; a run whose final objective is higher replaces `best`. Returns
    /// the round of the last replacement.
    pub(crate) fn restart(
        &self,
        baseline: &Iteration,
        best: &mut Run,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<Option<usize>> {
        let context = &self.context;
        let mut kept = None;
        let mut rng = StdRng::seed_from_u64(self.params.seed ^ RESTART_SEED);
        for round in 1..=self.params.search.restarts {
            if self.out_of_time() {
                break;
            }
            let started = Instant::now();
            let segmentation: Vec<Vec<Segment>> = best
                .e
                .map
                .iter()
                .zip(&context.graphs)
                .map(|(segments, graph)| {
                    perturbed(graph, segments, self.params.search.restart_flip, &mut rng)
                })
                .collect();
            let alpha = segmentation_weights(context, &segmentation);
            let note = format!(
                "restart {round} of {}: library learned on the best run's segmentation with each candidate cut flipped with probability {} (best objective {:.6e})",
                self.params.search.restarts, self.params.search.restart_flip, best.objective
            );
            let (mixture, e, record) = self.learn_on(&alpha, &segmentation, started, note)?;
            progress(&record);
            let mut history = vec![baseline.clone(), record];
            let (mixture, e, ending) = self.iterate(mixture, e, &mut history, progress)?;
            let (mixture, e, ending) = self.staged(mixture, e, ending, &mut history, progress)?;
            let (mixture, e, ending) = if self.searches_each_start() {
                self.semi_markov_search(mixture, e, ending, &mut history, progress)?
            } else {
                (mixture, e, ending)
            };
            let run = self.finish(best.start, mixture, e, history, ending)?;
            if run.objective > best.objective {
                *best = run;
                kept = Some(round);
            }
        }
        Ok(kept)
    }
}

/// The history record (iteration 1) of a start's first library and its E-step.
pub(crate) fn start_record(
    e: &EStep,
    mixture: &Mixture,
    started: Instant,
    note: String,
) -> Iteration {
    Iteration {
        iteration: 1,
        log_likelihood: e.total(),
        primitives: mixture.promps.len(),
        active_cuts: e.active_cuts(),
        seconds: started.elapsed().as_secs_f64(),
        events: Vec::new(),
        note: Some(note),
        tempered: None,
    }
}

/// `segments` (a segmentation of `graph`) with every interior candidate cut flipped (active
/// ↔ inactive) with probability `flip`; where the result would skip more candidate cuts than
/// the graph's maximum span allows, the cuts at the span limit are made active.
pub(crate) fn perturbed(
    graph: &SegmentGraph,
    segments: &[Segment],
    flip: f64,
    rng: &mut StdRng,
) -> Vec<Segment> {
    let interior = graph.cuts().count();
    let mut active = vec![false; interior + 2];
    for segment in segments {
        active[segment.end] = true;
    }
    for point in active.iter_mut().take(interior + 1).skip(1) {
        if rng.random_bool(flip) {
            *point = !*point;
        }
    }
    active[0] = true;
    active[interior + 1] = true;
    let mut out = Vec::new();
    let mut start = 0;
    for end in 1..=interior + 1 {
        let too_long = graph.max_span().is_some_and(|l| end - start > l + 1);
        if too_long {
            out.push(Segment {
                start,
                end: end - 1,
            });
            start = end - 1;
        }
        if active[end] {
            out.push(Segment { start, end });
            start = end;
        }
    }
    out
}

/// `α` of every segment under a uniform distribution over segmentations (every candidate cut
/// active with probability 1/2, the same likelihood for every segment; Eq. 12 with flat
/// factors): a segment skipping `j` candidate cuts weighs `2^{-(j+2)}` when both its ends are
/// candidate cuts and `2^{-(j+1)}` when one is an end of the trajectory, so short segments
/// dominate; those below [`ALPHA_FLOOR`](super::m_step::ALPHA_FLOOR) (skipping about 28 cuts or more) are left out.
pub(crate) fn random_segmentation_weights(graphs: &[SegmentGraph]) -> Result<Vec<f64>> {
    let mut alpha = Vec::with_capacity(graphs.iter().map(SegmentGraph::len).sum());
    let flat = CutPrior::new(0.5).map_err(|source| Error::Graph {
        context: "uniform cut prior".into(),
        source: Box::new(source),
    })?;
    for (t, graph) in graphs.iter().enumerate() {
        let posterior =
            segment_graph::posterior(graph, &graph.log_priors(&flat)).map_err(|source| {
                Error::Graph {
                    context: format!("uniform segmentation weights of trajectory {t}"),
                    source: Box::new(source),
                }
            })?;
        alpha.extend(posterior.alpha);
    }
    Ok(alpha)
}

/// `α = 1` for the segments of the given segmentations, 0 for all others.
pub(crate) fn segmentation_weights(context: &Context, segmentations: &[Vec<Segment>]) -> Vec<f64> {
    let mut alpha = vec![0.0; context.lengths.len()];
    for (t, segments) in segmentations.iter().enumerate() {
        for segment in segments {
            alpha[context.global(t, *segment)] = 1.0;
        }
    }
    alpha
}
