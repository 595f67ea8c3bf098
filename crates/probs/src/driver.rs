//! The ProbS EM driver (Algorithm 1): iteration 0 is the EM-GMM baseline, then E-steps
//! (segment weights `α` by message passing, Eq. 12) alternate with M-steps (G-means and a
//! weighted EM-GMM on the projections of all segments, Eqs. 19–22).

use crate::data::Trajectory;
use crate::error::{Error, Result};
use crate::library::{DurationStats, FORMAT_VERSION, Library, Preprocessing, Primitive};
use crate::params::{ANNEALING_SCHEDULE, GMeansOn, Likelihood, Params, Start};
use crate::sequencing::Transitions;
use faer::Mat;
use mixture::{GMeans, Init, WeightedEm};
use promp::{Projector, Promp, RbfBasis};
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};
use rayon::prelude::*;
use segment_graph::{CutPrior, Cuts, Segment, SegmentGraph};
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::time::Instant;

/// Segments whose weight `α` is below this are left out of the M-step's weighted EM: their
/// total contribution to the weighted log-likelihood is negligible next to the segments kept.
const ALPHA_FLOOR: f64 = 1e-9;

/// With [`Params::learn_noise`], the learned observation noise of a dimension is at least this
/// fraction of the data's variance in that dimension (keeps `Σ_y` positive for segments the
/// basis represents exactly).
const LEARNED_NOISE_FLOOR: f64 = 1e-6;

/// Mixed into [`Params::seed`] for the restarts, so that they draw apart from G-means.
const RESTART_SEED: u64 = 0x7265_7374_6172_7473;

/// One segment of a most probable segmentation with the primitive that explains it best.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct AssignedSegment {
    /// First row (0-based, inclusive).
    pub start: usize,
    /// Last row (inclusive; the next segment starts here).
    pub end: usize,
    /// Index of the primitive in the library.
    pub primitive: usize,
}

/// The most probable segmentation `S*` of one trajectory under the final library.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrajectorySegmentation {
    /// Active interior cuts (rows).
    pub cuts: Vec<usize>,
    /// Its segments in order.
    pub segments: Vec<AssignedSegment>,
    /// `log p(τ | Θ)`, the log normaliser `log Z` of the trajectory (Eq. 11).
    pub log_likelihood: f64,
}

/// What happened in one iteration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Iteration {
    /// 0 for the EM-GMM baseline.
    pub iteration: usize,
    /// `Σ_τ log p(τ | Θ)` with the library of this iteration.
    pub log_likelihood: f64,
    /// Library size `|M|`.
    pub primitives: usize,
    /// Active cuts of the most probable segmentation of each trajectory.
    pub active_cuts: Vec<usize>,
    /// Wall-clock seconds of this iteration.
    pub seconds: f64,
    /// Why the library size changed, or why the run stopped here.
    pub note: Option<String>,
    /// `β` of a tempered iteration of [`Start::Annealed`], which only the progress callback
    /// sees ([`Params::fit_with_progress`]); `None` for every record of [`Fit::history`].
    #[serde(default)]
    pub tempered: Option<f64>,
}

/// How the EM run that was kept ended ([`Fit::ending`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Ending {
    /// No EM iteration was asked for ([`Params::max_iterations`] = 0): the result is the
    /// first library and its E-step.
    NoIterations,
    /// The most probable segmentations and the library size stopped changing, and the
    /// objective changed by at most [`Params::tolerance`] relative to its size: a fixed point
    /// of EM.
    Converged,
    /// An M-step at the current size would have lowered the objective, so the previous
    /// library was kept: not a fixed point of EM (the last history record says by how much).
    Stopped,
    /// [`Params::max_iterations`] M-steps were made without either of the above.
    IterationCap,
}

/// A learned library with the segmentations that come with it.
#[derive(Debug, Clone)]
pub struct Model {
    /// The library.
    pub library: Library,
    /// Most probable segmentation of every trajectory.
    pub segmentations: Vec<TrajectorySegmentation>,
}

impl Model {
    /// `Σ_τ log p(τ | Θ)` (Eq. 6): the objective of ProbS summed over the trajectories.
    pub fn log_likelihood(&self) -> f64 {
        self.segmentations.iter().map(|s| s.log_likelihood).sum()
    }

    /// Active cuts per trajectory of the most probable segmentations (Fig. 7a), averaged over
    /// the trajectories (0 without any).
    pub fn mean_cuts(&self) -> f64 {
        let kept: usize = self.segmentations.iter().map(|s| s.cuts.len()).sum();
        kept as f64 / self.segmentations.len().max(1) as f64
    }
}

/// The result of [`Params::fit`].
#[derive(Debug, Clone)]
pub struct Fit {
    /// ProbS's library and segmentations.
    pub probs: Model,
    /// The EM-GMM baseline (iteration 0: all candidate cuts active).
    pub baseline: Model,
    /// Candidate cuts of every trajectory.
    pub candidates: Vec<Vec<usize>>,
    /// Per-iteration history of the run that was kept (iteration 0 first).
    pub history: Vec<Iteration>,
    /// The start that was kept (the one the winning restart descends from, if any).
    pub start: Start,
    /// The restart round ([`Params::restarts`], from 1) whose run was kept; `None`: a start's.
    pub restart: Option<usize>,
    /// How the kept run's EM ended.
    pub ending: Ending,
    /// The weight `c` given to every segment log-likelihood
    /// ([`Params::effective_likelihood_weight`]); `log p` in [`Fit::history`] and
    /// [`Model::log_likelihood`] is `c`-weighted.
    pub likelihood_weight: f64,
    /// The cut prior's cost per segment in nats ([`Params::segment_cost`]).
    pub segment_cost: f64,
    /// Total wall-clock seconds.
    pub seconds: f64,
}

/// Everything that does not change between iterations: preprocessed data, graphs, priors and
/// the projections `W` of all segments (Eq. 19).
struct Context {
    data: Vec<Mat<f64>>,
    graphs: Vec<SegmentGraph>,
    log_priors: Vec<Vec<f64>>,
    /// First global segment index of each trajectory.
    offsets: Vec<usize>,
    /// All projections, one row per segment of every trajectory (global order).
    projections: Mat<f64>,
    /// Shape length (rows) of every global segment.
    lengths: Vec<usize>,
    /// Squared residuals `Σ_t (s_{t,d} − φ_tᵀ w_d)²` of every global segment's projection
    /// over its scored rows, per dimension (segments × D): what the basis cannot represent.
    /// Only with [`Params::learn_noise`] or [`Likelihood::Split`], the users.
    residuals: Option<Mat<f64>>,
    /// Number of scored rows of every global segment.
    scored_counts: Vec<usize>,
    /// Global segment indices grouped by shape length.
    by_length: Vec<(usize, Vec<usize>)>,
    /// (trajectory, local segment index) of each global segment.
    owner: Vec<(usize, usize)>,
    basis: RbfBasis,
    noise: Vec<f64>,
    /// Features at `max(B, 2)` evenly spaced phases: maps weights to mean shapes for G-means.
    shape_features: Mat<f64>,
    /// Lower bound of the learned noise, per dimension.
    noise_floor: Vec<f64>,
    regularization: f64,
    preprocessing: Preprocessing,
    /// The weight `c` of every segment log-likelihood ([`Params::likelihood_weight`]).
    likelihood_weight: f64,
    /// The cut prior's cost per segment in nats ([`Params::segment_cost`]).
    segment_cost: f64,
    /// `σ_r²` per dimension of [`Likelihood::Split`] (what `residual_log_density` was made
    /// with; the tests check it by hand).
    #[cfg_attr(not(test), allow(dead_code))]
    residual_noise: Vec<f64>,
    /// `Σ_t log N(r_t | 0, σ_r²)` of every global segment's projection residual (only with
    /// [`Likelihood::Split`]).
    residual_log_density: Vec<f64>,
}

/// The result of one E-step.
#[derive(Clone)]
struct EStep {
    alpha: Vec<f64>,
    map: Vec<Vec<Segment>>,
    /// Best primitive for every global segment.
    best: Vec<usize>,
    /// `log p(s|Θ)` of every global segment (weighted by `c`, untempered); the tests check
    /// the tempered posterior against it.
    #[cfg_attr(not(test), allow(dead_code))]
    log_score: Vec<f64>,
    /// `log Z` of every trajectory (of the tempered posterior when tempered).
    log_z: Vec<f64>,
}

impl EStep {
    fn total(&self) -> f64 {
        self.log_z.iter().sum()
    }

    fn active_cuts(&self) -> Vec<usize> {
        self.map.iter().map(|s| s.len() - 1).collect()
    }
}

/// A library as the driver uses it: ProMPs and log mixing weights.
#[derive(Clone)]
struct Mixture {
    promps: Vec<Promp>,
    log_weights: Vec<f64>,
    gmm: mixture::GaussianMixture,
    /// The size the M-step started from: G-means' `K`, or the current size when it was kept.
    proposed: usize,
    /// Components the weighted EM-GMM dropped from that start because they lost their weight.
    dropped: usize,
}

/// One EM run: its objective (minus the library cost), where it started, its library, last
/// E-step and history, and how it ended.
struct Run {
    objective: f64,
    start: Start,
    mixture: Mixture,
    e: EStep,
    history: Vec<Iteration>,
    ending: Ending,
}

impl Params {
    /// Learns a library from `trajectories` with the candidate cuts `cuts` (one per trajectory).
    ///
    /// # Errors
    /// [`Error::Config`] for bad settings, [`Error::Trajectory`] / [`Error::Cuts`] naming the
    /// trajectory for bad input, and the wrapped errors of the lower crates.
    pub fn fit(&self, trajectories: &[Trajectory], cuts: &[Cuts]) -> Result<Fit> {
        self.fit_with_progress(trajectories, cuts, &mut |_| {})
    }

    /// [`Params::fit`] calling `progress` after every iteration (with [`Start::Annealed`], also
    /// after every tempered one: its [`Iteration::tempered`] is its `β`, its note starts with
    /// `annealing at β`, its `iteration` counts
    /// from 0 at every `β` and its `log_likelihood` is the tempered objective `log Z_β`; those
    /// are not in [`Fit::history`]).
    ///
    /// # Errors
    /// As [`Params::fit`].
    pub fn fit_with_progress(
        &self,
        trajectories: &[Trajectory],
        cuts: &[Cuts],
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<Fit> {
        self.validate()?;
        check_input(trajectories, cuts)?;
        self.pool()?
            .install(|| self.run(trajectories, cuts, None, progress))
    }

    /// The worker pool of [`Params::threads`].
    fn pool(&self) -> Result<rayon::ThreadPool> {
        let mut builder = rayon::ThreadPoolBuilder::new();
        if let Some(threads) = self.threads {
            builder = builder.num_threads(threads);
        }
        builder
            .build()
            .map_err(|e| Error::config("threads", e.to_string()))
    }

    /// ProbS's EM started from a given segmentation instead of [`Params::start`] (which is
    /// ignored): the first library is learned on the segments of `initial` (one list of active
    /// interior cuts per trajectory, each one of that trajectory's candidate cuts; the end
    /// points are implicit), then EM alternates as in
    /// [`Params::fit`]. With `max_iterations = 0` the result is that library and its E-step,
    /// which scores a segmentation (e.g. a ground truth) under ProbS's objective.
    ///
    /// # Errors
    /// As [`Params::fit`], [`Error::Config`] when `initial` does not have one entry per
    /// trajectory, and [`Error::Trajectory`] naming the trajectory when an initial cut is not
    /// one of its candidates or the cuts are not increasing.
    pub fn fit_from(
        &self,
        trajectories: &[Trajectory],
        cuts: &[Cuts],
        initial: &[Vec<usize>],
    ) -> Result<Fit> {
        self.fit_from_with_progress(trajectories, cuts, initial, &mut |_| {})
    }

    /// [`Params::fit_from`] calling `progress` after every iteration.
    ///
    /// # Errors
    /// As [`Params::fit_from`].
    pub fn fit_from_with_progress(
        &self,
        trajectories: &[Trajectory],
        cuts: &[Cuts],
        initial: &[Vec<usize>],
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<Fit> {
        self.validate()?;
        check_input(trajectories, cuts)?;
        if initial.len() != cuts.len() {
            return Err(Error::config(
                "initial",
                format!(
                    "{} initial segmentations for {} trajectories",
                    initial.len(),
                    cuts.len()
                ),
            ));
        }
        let mut segmentations = Vec::with_capacity(initial.len());
        for (t, (active, candidates)) in initial.iter().zip(cuts).enumerate() {
            let mut points = vec![0];
            for &cut in active {
                let index =
                    candidates
                        .interior()
                        .binary_search(&cut)
                        .map_err(|_| Error::Trajectory {
                            index: t,
                            name: trajectories[t].name.clone(),
                            message: format!("initial cut {cut} is not one of its candidate cuts"),
                        })?;
                if index < *points.last().expect("non-empty") {
                    return Err(Error::Trajectory {
                        index: t,
                        name: trajectories[t].name.clone(),
                        message: format!("initial cuts are not strictly increasing at {cut}"),
                    });
                }
                points.push(index + 1);
            }
            points.push(candidates.interior().len() + 1);
            if let Some(limit) = self.max_span
                && let Some(w) = points.windows(2).find(|w| w[1] - w[0] - 1 > limit)
            {
                return Err(Error::Trajectory {
                    index: t,
                    name: trajectories[t].name.clone(),
                    message: format!(
                        "initial cuts leave a segment over {} candidate cuts (from row {} to row {}), more than max_span = {limit}",
                        w[1] - w[0] - 1,
                        candidates.point(w[0]),
                        candidates.point(w[1])
                    ),
                });
            }
            segmentations.push(
                points
                    .windows(2)
                    .map(|w| Segment {
                        start: w[0],
                        end: w[1],
                    })
                    .collect::<Vec<_>>(),
            );
        }
        self.pool()?
            .install(|| self.run(trajectories, cuts, Some(segmentations), progress))
    }

    fn run(
        &self,
        trajectories: &[Trajectory],
        cuts: &[Cuts],
        initial: Option<Vec<Vec<Segment>>>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<Fit> {
        let clock = Instant::now();
        let context = self.prepare(trajectories, cuts)?;

        // Iteration 0: the EM-GMM baseline, all candidate cuts active.
        let started = Instant::now();
        let all_cuts: Vec<Vec<Segment>> =
            context.graphs.iter().map(all_cuts_segmentation).collect();
        let alpha0 = segmentation_weights(&context, &all_cuts);
        let baseline_mixture = self.m_step(&context, &alpha0, &all_cuts, None, false, 0)?;
        let baseline_e = self.e_step(&context, &baseline_mixture)?;
        let baseline_record = Iteration {
            iteration: 0,
            log_likelihood: baseline_e.total(),
            primitives: baseline_mixture.promps.len(),
            active_cuts: all_cuts.iter().map(|s| s.len() - 1).collect(),
            seconds: started.elapsed().as_secs_f64(),
            note: Some("EM-GMM baseline: all candidate cuts active".into()),
            tempered: None,
        };
        progress(&baseline_record);
        let baseline_assignment = EStep {
            alpha: alpha0,
            map: all_cuts.clone(),
            ..baseline_e.clone()
        };
        let baseline = self.model(
            &context,
            trajectories,
            &baseline_mixture,
            &baseline_assignment,
        );

        let starts: Vec<Start> = match self.start {
            _ if initial.is_some() => vec![Start::Given],
            // Without iterations there is nothing to continue from the second start, nor
            // anything to anneal.
            Start::Best if self.max_iterations > 0 => {
                vec![
                    Start::AllCuts,
                    Start::AllSegments,
                    Start::RandomSegmentation,
                ]
            }
            Start::Best => vec![Start::AllCuts],
            Start::Annealed if self.max_iterations == 0 => vec![Start::AllCuts],
            other => vec![other],
        };
        let mut best: Option<Run> = None;
        for start in starts {
            let mut history = vec![baseline_record.clone()];
            // A start other than the baseline: a library learned with weights `alpha` on the
            // segmentations `map`, then its E-step.
            let (mixture, e) = match start {
                Start::AllSegments | Start::RandomSegmentation | Start::Given => {
                    let started = Instant::now();
                    let (alpha, map, note) = if start == Start::RandomSegmentation {
                        (
                            random_segmentation_weights(&context.graphs)?,
                            all_cuts.as_slice(),
                            "start: library fitted on all segments, each weighted by its probability in a uniformly random segmentation",
                        )
                    } else if start == Start::Given {
                        let given = initial
                            .as_deref()
                            .expect("a given start has a segmentation");
                        (
                            segmentation_weights(&context, given),
                            given,
                            "start: library learned on the given segmentation",
                        )
                    } else {
                        (
                            vec![1.0; context.lengths.len()],
                            all_cuts.as_slice(),
                            "start: library fitted on all segments with uniform weights",
                        )
                    };
                    let (mixture, e, record) =
                        self.learn_on(&context, &alpha, map, started, note.into())?;
                    progress(&record);
                    history.push(record);
                    (mixture, e)
                }
                Start::Annealed => {
                    let (mixture, e, record) =
                        self.anneal(&context, baseline_mixture.clone(), progress)?;
                    progress(&record);
                    history.push(record);
                    (mixture, e)
                }
                _ => (baseline_mixture.clone(), baseline_e.clone()),
            };
            let (mixture, e, ending) =
                self.iterate(&context, mixture, e, &mut history, progress)?;
            let objective = e.total() - self.library_cost(&context, &mixture, &e);
            if best.as_ref().is_none_or(|b| objective > b.objective) {
                best = Some(Run {
                    objective,
                    start,
                    mixture,
                    e,
                    history,
                    ending,
                });
            }
        }
        let mut best = best.expect("at least one start");
        let restart = if initial.is_none() && self.max_iterations > 0 {
            self.restart(&context, &baseline_record, &mut best, progress)?
        } else {
            None
        };
        let Run {
            start,
            mixture,
            e,
            history,
            ending,
            ..
        } = best;
        let probs = self.model(&context, trajectories, &mixture, &e);
        Ok(Fit {
            probs,
            baseline,
            candidates: cuts.iter().map(|c| c.interior().to_vec()).collect(),
            history,
            start,
            restart,
            ending,
            likelihood_weight: context.likelihood_weight,
            segment_cost: context.segment_cost,
            seconds: clock.elapsed().as_secs_f64(),
        })
    }

    /// The first library of a start: learned with weights `alpha` on the segmentations `map`,
    /// its E-step, and the history record (iteration 1) saying how it was made.
    fn learn_on(
        &self,
        context: &Context,
        alpha: &[f64],
        map: &[Vec<Segment>],
        started: Instant,
        note: String,
    ) -> Result<(Mixture, EStep, Iteration)> {
        let mixture = self.m_step(context, alpha, map, None, false, 0)?;
        let e = self.e_step(context, &mixture)?;
        let record = start_record(&e, &mixture, started, note);
        Ok((mixture, e, record))
    }

    /// The library of [`Start::Annealed`]: EM from `mixture` converged at every `β` of
    /// [`ANNEALING_SCHEDULE`] in turn, its untempered E-step, and the history record
    /// (iteration 1) that says how many tempered iterations it took.
    fn anneal(
        &self,
        context: &Context,
        mut mixture: Mixture,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Iteration)> {
        let started = Instant::now();
        let mut stages = Vec::with_capacity(ANNEALING_SCHEDULE.len());
        for beta in ANNEALING_SCHEDULE {
            let e = self.tempered_e_step(context, &mixture, beta)?;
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
                self.tempered_iterate(context, mixture, e, beta, &mut stage, &mut tempered)?;
            // A stopped stage's last record is the M-step it rejected.
            let (count, outcome) = match ending {
                Ending::Stopped => (stage.len() - 1, "then stopped"),
                Ending::IterationCap => (stage.len(), "the cap"),
                Ending::Converged | Ending::NoIterations => (stage.len(), "converged"),
            };
            stages.push(format!("β = {beta}: {count} iterations, {outcome}"));
        }
        let e = self.e_step(context, &mixture)?;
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
    fn restart(
        &self,
        context: &Context,
        baseline: &Iteration,
        best: &mut Run,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<Option<usize>> {
        let mut kept = None;
        let mut rng = StdRng::seed_from_u64(self.seed ^ RESTART_SEED);
        for round in 1..=self.restarts {
            let started = Instant::now();
            let segmentation: Vec<Vec<Segment>> = best
                .e
                .map
                .iter()
                .zip(&context.graphs)
                .map(|(segments, graph)| perturbed(graph, segments, self.restart_flip, &mut rng))
                .collect();
            let alpha = segmentation_weights(context, &segmentation);
            let note = format!(
                "restart {round} of {}: library learned on the best run's segmentation with each candidate cut flipped with probability {} (best objective {:.6e})",
                self.restarts, self.restart_flip, best.objective
            );
            let (mixture, e, record) =
                self.learn_on(context, &alpha, &segmentation, started, note)?;
            progress(&record);
            let mut history = vec![baseline.clone(), record];
            let (mixture, e, ending) = self.iterate(context, mixture, e, &mut history, progress)?;
            let objective = e.total() - self.library_cost(context, &mixture, &e);
            if objective > best.objective {
                *best = Run {
                    objective,
                    start: best.start,
                    mixture,
                    e,
                    history,
                    ending,
                };
                kept = Some(round);
            }
        }
        Ok(kept)
    }

    /// Alternates M- and E-steps from `(mixture, e)` until converged. G-means proposes the
    /// library size in every M-step; a proposal that changes the size is accepted only when it
    /// does not lower `Σ log p(τ|Θ)`, otherwise the M-step is redone at the current size. An
    /// M-step that lowers the objective at the current size ends the run. So the objective
    /// never decreases from one iteration to the next at a fixed size, nor across a change
    /// G-means proposes. The one other change: the weighted EM-GMM drops a component whose
    /// weight vanishes; the smaller library is taken (a choice, see the code) and the
    /// iteration's note says so with the change of the objective.
    fn iterate(
        &self,
        context: &Context,
        mixture: Mixture,
        e: EStep,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        self.tempered_iterate(context, mixture, e, 1.0, history, progress)
    }

    /// [`Params::iterate`] with every E-step tempered by `beta` ([`Params::tempered_e_step`]);
    /// the objective that never decreases is then the tempered one.
    fn tempered_iterate(
        &self,
        context: &Context,
        mut mixture: Mixture,
        mut e: EStep,
        beta: f64,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        if self.max_iterations == 0 {
            return Ok((mixture, e, Ending::NoIterations));
        }
        for _ in 0..self.max_iterations {
            let iteration = history.len();
            let started = Instant::now();
            let previous = e.total();
            let noise = 1e-9 * previous.abs().max(1.0);
            let mut next_mixture =
                self.m_step(context, &e.alpha, &e.map, Some(&mixture), false, iteration)?;
            let mut next_e = self.tempered_e_step(context, &next_mixture, beta)?;
            let mut note = None;
            let current = mixture.promps.len();
            let dropped_note = |m: &Mixture| {
                if m.dropped > 0 {
                    format!(
                        " (the weighted EM-GMM dropped {} of them, which lost their weight)",
                        m.dropped
                    )
                } else {
                    String::new()
                }
            };
            let mut accepted_change = false;
            if next_mixture.proposed != current {
                // The tempered objective is `log Z_β − β · cost`.
                let gain = next_e.total()
                    - beta * self.library_cost(context, &next_mixture, &next_e)
                    - (previous - beta * self.library_cost(context, &mixture, &e));
                if gain >= -noise {
                    accepted_change = true;
                    note = Some(format!(
                        "library size {current} -> {}: G-means on the {} proposed {}{}; log p rose by {:.3e}",
                        next_mixture.promps.len(),
                        self.gmeans_source(),
                        next_mixture.proposed,
                        dropped_note(&next_mixture),
                        next_e.total() - previous
                    ));
                } else {
                    note = Some(format!(
                        "G-means proposed {} primitives; rejected, it would lower the objective by {:.3e}{}",
                        next_mixture.proposed,
                        -gain,
                        if self.library_penalty {
                            " (log p minus the library's BIC cost)"
                        } else {
                            ""
                        },
                    ));
                    next_mixture =
                        self.m_step(context, &e.alpha, &e.map, Some(&mixture), true, iteration)?;
                    next_e = self.tempered_e_step(context, &next_mixture, beta)?;
                }
            }
            let objective = next_e.total();
            let same_size = next_mixture.promps.len() == current;
            // An M-step at the current size can still shrink the library: the weighted
            // EM-GMM drops components that lose their weight. The history says so.
            if !accepted_change {
                let kept = if same_size {
                    format!("kept {current}")
                } else {
                    format!(
                        "library size {current} -> {}: the weighted EM-GMM dropped {} components that lost their weight; log p changed by {:.3e}",
                        next_mixture.promps.len(),
                        next_mixture.dropped,
                        objective - previous
                    )
                };
                note = match note {
                    Some(n) => Some(format!("{n}; {kept}")),
                    None if !same_size => Some(kept),
                    None => None,
                };
            }
            // An M-step at the current size that lowers the objective ends the run with the
            // previous library. Components the EM-GMM dropped are removed even when that lowers
            // it (as in the paper's EM-GMM): stopping there instead ends table tennis at a lower
            // final objective (7.93e3 against 8.01e3).
            let lowered = !accepted_change && same_size && objective < previous - noise;
            if lowered {
                let record = Iteration {
                    iteration,
                    log_likelihood: previous,
                    primitives: mixture.promps.len(),
                    active_cuts: e.active_cuts(),
                    seconds: started.elapsed().as_secs_f64(),
                    note: Some(format!(
                        "{}stopped: the M-step would lower log p by {:.3e} (from {previous:.9e} to {objective:.9e}); kept the previous library",
                        note.map(|n| format!("{n}; ")).unwrap_or_default(),
                        previous - objective
                    )),
                    tempered: None,
                };
                progress(&record);
                history.push(record);
                return Ok((mixture, e, Ending::Stopped));
            }
            let stable = same_size && next_e.map == e.map;
            let small = (objective - previous).abs() <= self.tolerance * previous.abs().max(1.0);
            let record = Iteration {
                iteration,
                log_likelihood: objective,
                primitives: next_mixture.promps.len(),
                active_cuts: next_e.active_cuts(),
                seconds: started.elapsed().as_secs_f64(),
                note,
                tempered: None,
            };
            progress(&record);
            history.push(record);
            mixture = next_mixture;
            e = next_e;
            if stable && small {
                return Ok((mixture, e, Ending::Converged));
            }
        }
        Ok((mixture, e, Ending::IterationCap))
    }

    /// The BIC cost of the library, `(P/2) ln N`: `P = K (DB + DB(DB+1)/2 + 1) − 1`
    /// parameters of `K` full-covariance primitives, `N` segments in the most probable
    /// segmentations. Zero unless [`Params::library_penalty`].
    fn library_cost(&self, context: &Context, mixture: &Mixture, e: &EStep) -> f64 {
        if !self.library_penalty {
            return 0.0;
        }
        let width = context.projections.ncols() as f64;
        let k = mixture.promps.len() as f64;
        let parameters = k * (width + width * (width + 1.0) / 2.0 + 1.0) - 1.0;
        let segments: usize = e.map.iter().map(Vec::len).sum();
        0.5 * parameters * (segments.max(1) as f64).ln()
    }

    /// `log p(c_s)` (Eq. 8) of every segment of every graph for the `p_c` whose cost per
    /// segment is `cost = ln((1 − p_c)/p_c)` nats ([`CutPrior::from_cost`]).
    fn log_priors(&self, graphs: &[SegmentGraph], cost: f64) -> Result<Vec<Vec<f64>>> {
        let prior = CutPrior::from_cost(cost).map_err(|source| Error::Graph {
            context: "cut prior".into(),
            source: Box::new(source),
        })?;
        Ok(graphs.iter().map(|g| g.log_priors(&prior)).collect())
    }

    /// Which segments G-means runs on, for the notes of the history.
    fn gmeans_source(&self) -> &'static str {
        match self.gmeans_on {
            GMeansOn::MostProbable => "most probable segmentation's segments",
            GMeansOn::Weighted => "α-weighted segments",
        }
    }

    /// Validates the input, preprocesses the data and projects every segment (Eq. 1, Eq. 19).
    fn prepare(&self, trajectories: &[Trajectory], cuts: &[Cuts]) -> Result<Context> {
        let dims = trajectories[0].dims();
        let preprocessing = self.preprocessing(trajectories);
        let data: Vec<Mat<f64>> = trajectories
            .iter()
            .map(|t| Mat::from_fn(t.len(), dims, |i, d| preprocessing.apply(d, t.data[(i, d)])))
            .collect();
        let variance = per_dimension_variance(&data);
        let mean_variance = variance.iter().sum::<f64>() / dims as f64;
        let noise: Vec<f64> = variance
            .iter()
            .map(|v| self.noise * v.max(1e-12 * mean_variance.max(1e-300)))
            .collect();
        let noise_floor: Vec<f64> = variance
            .iter()
            .map(|v| LEARNED_NOISE_FLOOR * v.max(1e-12 * mean_variance.max(1e-300)))
            .collect();
        let regularization = self.regularization * mean_variance.max(1e-300);

        let samples: usize = trajectories.iter().map(Trajectory::len).sum();
        let candidate_segments: usize = cuts.iter().map(|c| c.interior().len() + 1).sum();
        let mean_segment_length = samples as f64 / candidate_segments as f64;
        let segment_cost = self.segment_cost(dims, mean_segment_length);
        let mut graphs = Vec::with_capacity(cuts.len());
        for (index, (trajectory, cut)) in trajectories.iter().zip(cuts).enumerate() {
            let graph =
                SegmentGraph::new(cut.clone(), self.max_span).map_err(|source| Error::Cuts {
                    index,
                    name: trajectory.name.clone(),
                    source: Box::new(source),
                })?;
            graphs.push(graph);
        }
        let log_priors = self.log_priors(&graphs, segment_cost)?;
        let mut offsets = Vec::with_capacity(graphs.len());
        let mut owner = Vec::new();
        let mut lengths = Vec::new();
        for (t, graph) in graphs.iter().enumerate() {
            offsets.push(owner.len());
            for (k, segment) in graph.segments().iter().enumerate() {
                let (start, end) = graph.rows(*segment);
                owner.push((t, k));
                lengths.push(end - start + 1);
            }
        }
        let basis =
            RbfBasis::new(self.basis_count, self.basis_width).map_err(|source| Error::Promp {
                context: "basis".into(),
                source: Box::new(source),
            })?;
        let projector =
            Projector::new(basis.clone(), self.ridge).map_err(|source| Error::Promp {
                context: "projection".into(),
                source: Box::new(source),
            })?;
        let width = dims * self.basis_count;
        let mut groups: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (g, &n) in lengths.iter().enumerate() {
            groups.entry(n).or_default().push(g);
        }
        // The features of every segment length, once per length, for the projection
        // residuals (only learned noise uses them).
        let mut residual_features: BTreeMap<usize, Mat<f64>> = BTreeMap::new();
        let want_residuals = self.learn_noise || self.likelihood == Likelihood::Split;
        if want_residuals {
            for &n in groups.keys() {
                let features = promp::feature_matrix(&basis, n).map_err(|source| Error::Promp {
                    context: format!("features of length {n}"),
                    source: Box::new(source),
                })?;
                residual_features.insert(n, features);
            }
        }
        let rows: Vec<(Vec<f64>, Vec<f64>, usize)> = owner
            .par_iter()
            .map(|&(t, k)| {
                let graph = &graphs[t];
                let segment = graph.segments()[k];
                let (start, end) = graph.rows(segment);
                let n = end - start + 1;
                let operator = projector.operator(n).expect("length >= 2 by construction");
                let range = self.scored(graph, segment);
                let mut w = vec![0.0; width];
                let mut residual = vec![0.0; dims];
                with_segment_shape(
                    data[t].as_ref(),
                    start,
                    end,
                    self.translation_invariant,
                    |shape| {
                        operator.project_into(shape, &mut w);
                        let Some(features) = residual_features.get(&n) else {
                            return;
                        };
                        for i in range.clone() {
                            for (d, r) in residual.iter_mut().enumerate() {
                                let fit = fitted(features.as_ref(), &w, i, d);
                                *r += (shape[(i, d)] - fit).powi(2);
                            }
                        }
                    },
                );
                (w, residual, range.len())
            })
            .collect();
        let projections = Mat::from_fn(rows.len(), width, |i, j| rows[i].0[j]);
        let residuals = want_residuals.then(|| Mat::from_fn(rows.len(), dims, |i, d| rows[i].1[d]));
        // σ_r² of the split likelihood: the mean squared residual of the segments between
        // consecutive candidate cuts, at least the observation noise.
        let mut residual_noise = noise.clone();
        if want_residuals {
            let mut sums = vec![0.0; dims];
            let mut count = 0usize;
            for (t, graph) in graphs.iter().enumerate() {
                for segment in all_cuts_segmentation(graph) {
                    let g = offsets[t] + graph.index(segment).expect("segment of this graph");
                    for (sum, r) in sums.iter_mut().zip(&rows[g].1) {
                        *sum += r;
                    }
                    count += rows[g].2;
                }
            }
            for (v, sum) in residual_noise.iter_mut().zip(&sums) {
                *v = v.max(sum / count.max(1) as f64);
            }
        }
        // Every segment's residual under N(0, σ_r²): fixed for the run, so once here rather
        // than in every E-step.
        let residual_log_density: Vec<f64> = match &residuals {
            Some(residuals) if self.likelihood == Likelihood::Split => (0..rows.len())
                .map(|g| {
                    let scored = rows[g].2 as f64;
                    residual_noise
                        .iter()
                        .enumerate()
                        .map(|(d, v)| {
                            -0.5 * (scored * (2.0 * std::f64::consts::PI * v).ln()
                                + residuals[(g, d)] / v)
                        })
                        .sum()
                })
                .collect(),
            _ => Vec::new(),
        };
        let scored_counts = rows.iter().map(|r| r.2).collect();
        let shape_features =
            promp::feature_matrix(&basis, self.basis_count.max(2)).map_err(|source| {
                Error::Promp {
                    context: "shape features".into(),
                    source: Box::new(source),
                }
            })?;
        Ok(Context {
            data,
            graphs,
            log_priors,
            offsets,
            projections,
            lengths,
            residuals,
            scored_counts,
            by_length: groups.into_iter().collect(),
            owner,
            basis,
            noise,
            shape_features,
            noise_floor,
            regularization,
            preprocessing,
            likelihood_weight: self.effective_likelihood_weight(mean_segment_length),
            segment_cost,
            residual_noise,
            residual_log_density,
        })
    }

    fn preprocessing(&self, trajectories: &[Trajectory]) -> Preprocessing {
        let dims = trajectories[0].dims();
        let mut pre = Preprocessing::identity(dims);
        pre.translation_invariant = self.translation_invariant;
        if self.scale {
            let raw: Vec<Mat<f64>> = trajectories.iter().map(|t| t.data.clone()).collect();
            let (mean, variance) = per_dimension_moments(&raw);
            for d in 0..dims {
                pre.offset[d] = mean[d];
                pre.scale[d] = if variance[d] > 0.0 {
                    variance[d].sqrt()
                } else {
                    1.0
                };
            }
        }
        pre
    }

    fn scored(&self, graph: &SegmentGraph, segment: Segment) -> std::ops::Range<usize> {
        let (start, end) = graph.rows(segment);
        scored_rows(
            end - start + 1,
            segment.end == graph.cuts().count() + 1,
            self.translation_invariant,
        )
    }

    /// E-step: `log p(s|Θ) = logsumexp_k(log λ_k + Σ_t log p(s_t|θ_k))` for every segment,
    /// grouped by length so the per-step marginals of each (length, primitive) are computed
    /// once; then `α` (Eq. 12), `log Z` and the most probable segmentation per trajectory.
    fn e_step(&self, context: &Context, mixture: &Mixture) -> Result<EStep> {
        self.tempered_e_step(context, mixture, 1.0)
    }

    /// The E-step with the posterior over segmentations tempered by `β = beta`: with the
    /// factors `f_s = log p(s|Θ) + log p(c_s)` of Eq. 10 (`log p(s|Θ) = logsumexp_k(log λ_k +
    /// c Σ_t log p(s_t|θ_k))`), `α_s = Σ_{S∋s} exp(β Σ_{s'∈S} f_{s'}) / Z_β` and `log Z_β = log
    /// Σ_S exp(β Σ_{s∈S} f_s)`, by message passing; `β = 1` is the E-step. The most probable
    /// segmentation and `log p(s|Θ)` do not depend on `β`.
    fn tempered_e_step(&self, context: &Context, mixture: &Mixture, beta: f64) -> Result<EStep> {
        let k_count = mixture.promps.len();
        let scored: Vec<Vec<(usize, f64, usize)>> = context
            .by_length
            .par_iter()
            .map(|(n, members)| -> Result<Vec<(usize, f64, usize)>> {
                // The features depend only on the length: once for every primitive.
                let wrap = |source| Error::Promp {
                    context: format!("marginals of length {n}"),
                    source: Box::new(source),
                };
                let features = promp::feature_matrix(&context.basis, *n).map_err(wrap)?;
                let marginals = if self.likelihood != Likelihood::Joint {
                    mixture
                        .promps
                        .iter()
                        .map(|p| p.marginals_with_features(features.as_ref()))
                        .collect::<std::result::Result<Vec<_>, _>>()
                        .map_err(wrap)?
                } else {
                    Vec::new()
                };
                let mut out = Vec::with_capacity(members.len());
                let mut per_k = vec![0.0; k_count];
                // Joint marginals per scored range (at most two per length).
                let mut joint: Vec<(std::ops::Range<usize>, Vec<promp::JointMarginal>)> =
                    Vec::new();
                for &g in members {
                    let (t, k) = context.owner[g];
                    let graph = &context.graphs[t];
                    let segment = graph.segments()[k];
                    let (start, end) = graph.rows(segment);
                    let range = self.scored(graph, segment);
                    let data = context.data[t].as_ref();
                    if self.likelihood == Likelihood::Joint {
                        let slot = match joint.iter().position(|(r, _)| *r == range) {
                            Some(slot) => slot,
                            None => {
                                let rows = features.subrows(range.start, range.len());
                                let built = mixture
                                    .promps
                                    .iter()
                                    .map(|p| p.joint_marginal(rows))
                                    .collect::<std::result::Result<Vec<_>, _>>()
                                    .map_err(wrap)?;
                                joint.push((range.clone(), built));
                                joint.len() - 1
                            }
                        };
                        with_segment_shape(data, start, end, self.translation_invariant, |shape| {
                            let rows = shape.subrows(range.start, range.len());
                            for (c, m) in joint[slot].1.iter().enumerate() {
                                per_k[c] = mixture.log_weights[c]
                                    + context.likelihood_weight * m.log_likelihood(rows);
                            }
                        });
                    } else if self.likelihood == Likelihood::Split {
                        let represented = split_parts(context, g, features.as_ref());
                        let residual = context.residual_log_density[g];
                        for (c, m) in marginals.iter().enumerate() {
                            per_k[c] = mixture.log_weights[c]
                                + context.likelihood_weight
                                    * (m.log_likelihood(represented.as_ref(), range.clone())
                                        + residual);
                        }
                    } else {
                        with_segment_shape(data, start, end, self.translation_invariant, |shape| {
                            for (c, m) in marginals.iter().enumerate() {
                                per_k[c] = mixture.log_weights[c]
                                    + context.likelihood_weight
                                        * m.log_likelihood(shape, range.clone());
                            }
                        });
                    }
                    let (best, _) =
                        per_k
                            .iter()
                            .enumerate()
                            .fold(
                                (0, f64::NEG_INFINITY),
                                |acc, (c, &v)| if v > acc.1 { (c, v) } else { acc },
                            );
                    out.push((g, log_sum_exp(&per_k), best));
                }
                Ok(out)
            })
            .collect::<Result<Vec<_>>>()?;
        let total = context.lengths.len();
        let mut log_score = vec![0.0; total];
        let mut best = vec![0; total];
        for group in scored {
            for (g, score, b) in group {
                log_score[g] = score;
                best[g] = b;
            }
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
        })
    }

    /// M-step (Algorithm 1): G-means on the projections of the current most probable
    /// segmentation gives `K` and the labelling `L` (each `w` labelled by its nearest centre);
    /// a weighted EM-GMM on all `W` with weights `α` (Eq. 22) gives the library. When G-means
    /// keeps the current size, EM continues from the current model instead, so that the
    /// weighted likelihood cannot fall.
    fn m_step(
        &self,
        context: &Context,
        alpha: &[f64],
        map: &[Vec<Segment>],
        current: Option<&Mixture>,
        keep_size: bool,
        iteration: usize,
    ) -> Result<Mixture> {
        let map_rows: Vec<usize> = map
            .iter()
            .enumerate()
            .flat_map(|(t, segments)| {
                let graph = &context.graphs[t];
                segments.iter().map(move |s| {
                    context.offsets[t] + graph.index(*s).expect("segment of this graph")
                })
            })
            .collect();
        let width = context.projections.ncols();
        let map_points = Mat::from_fn(map_rows.len(), width, |i, j| {
            context.projections[(map_rows[i], j)]
        });
        let gmeans = GMeans::new()
            .critical_value(self.critical_value)
            .split_starts(self.gmeans_split_starts)
            .min_cluster_size(self.min_cluster_size)
            .max_k(self.max_primitives)
            .seed(self.seed.wrapping_add(iteration as u64));
        let active: Vec<usize> = (0..alpha.len())
            .filter(|&g| alpha[g] > ALPHA_FLOOR)
            .collect();
        let points = Mat::from_fn(active.len(), width, |i, j| {
            context.projections[(active[i], j)]
        });
        let weights: Vec<f64> = active.iter().map(|&g| alpha[g]).collect();
        let (init, proposed) = match current {
            Some(mixture) if keep_size => (Init::Model(mixture.gmm.clone()), mixture.gmm.k()),
            _ => self.gmeans_init(
                context,
                &gmeans,
                map_points.as_ref(),
                points.as_ref(),
                &weights,
                current,
                iteration,
            )?,
        };
        let em = WeightedEm::new()
            .tolerance(self.em_tolerance)
            .max_iterations(self.em_max_iterations)
            .regularization(context.regularization);
        let fit = em
            .fit(points.as_ref(), &weights, init)
            .map_err(|source| Error::Mixture {
                context: format!("weighted EM-GMM, iteration {iteration}"),
                source: Box::new(source),
            })?;
        let dropped = fit.dropped.len();
        let gmm = fit.model;
        let dims = context.data[0].ncols();
        let noise = if self.learn_noise {
            self.learned_noise(context, &active, &weights, &points, &gmm, iteration)?
        } else {
            vec![context.noise.clone(); gmm.k()]
        };
        let pooled = (self.covariance_prior > 0.0).then(|| weighted_covariance(&points, &weights));
        let total: f64 = weights.iter().sum();
        let mut promps = Vec::with_capacity(gmm.k());
        for (c, noise) in noise.into_iter().enumerate() {
            let covariance = match &pooled {
                Some(pooled) => {
                    let (own, n0) = (gmm.covariance(c), self.covariance_prior);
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
        })
    }

    /// G-means on the most probable segmentation's projections (or on all, `α`-weighted)
    /// gives `K` and the initial labelling; when it keeps the current size, EM continues from
    /// the current model instead.
    #[allow(clippy::too_many_arguments)]
    fn gmeans_init(
        &self,
        context: &Context,
        gmeans: &GMeans,
        map_points: faer::MatRef<'_, f64>,
        points: faer::MatRef<'_, f64>,
        weights: &[f64],
        current: Option<&Mixture>,
        iteration: usize,
    ) -> Result<(Init, usize)> {
        // G-means compares segments by their mean shapes `Φ w` at fixed phases, not by raw
        // weights: overlapping basis functions make some weight directions ill-determined, and
        // their amplified noise would otherwise dominate the split test.
        let shapes = self.gmeans_on_shapes.then(|| {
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
        let clusters = match self.gmeans_on {
            GMeansOn::MostProbable => gmeans.fit(map_points, None),
            GMeansOn::Weighted => gmeans.fit(points, Some(weights)),
        }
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
    /// φ_tᵀ w_d)² / Σ_w α_w β_{k,w} n_w`, at least [`LEARNED_NOISE_FLOOR`] of the data's
    /// variance. It is the maximum-
    /// likelihood noise of the ProMP `s_t = φ_tᵀ w + ε`, so what the basis cannot represent is
    /// modelled as noise instead of being charged as misfit at a tiny fixed `Σ_y`.
    fn learned_noise(
        &self,
        context: &Context,
        active: &[usize],
        weights: &[f64],
        points: &Mat<f64>,
        gmm: &mixture::GaussianMixture,
        iteration: usize,
    ) -> Result<Vec<Vec<f64>>> {
        let dims = context.data[0].ncols();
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

    /// The library and segmentations of a mixture and its E-step.
    fn model(
        &self,
        context: &Context,
        trajectories: &[Trajectory],
        mixture: &Mixture,
        e: &EStep,
    ) -> Model {
        let mut lengths: Vec<Vec<usize>> = vec![Vec::new(); mixture.promps.len()];
        let mut segmentations = Vec::with_capacity(e.map.len());
        for (t, segments) in e.map.iter().enumerate() {
            let graph = &context.graphs[t];
            let mut assigned = Vec::with_capacity(segments.len());
            for segment in segments {
                let g = context.offsets[t] + graph.index(*segment).expect("segment of this graph");
                let (start, end) = graph.rows(*segment);
                let primitive = e.best[g];
                lengths[primitive].push(end - start + 1);
                assigned.push(AssignedSegment {
                    start,
                    end,
                    primitive,
                });
            }
            let cuts = assigned.iter().skip(1).map(|s| s.start).collect();
            segmentations.push(TrajectorySegmentation {
                cuts,
                segments: assigned,
                log_likelihood: e.log_z[t],
            });
        }
        let primitives = mixture
            .promps
            .iter()
            .zip(mixture.gmm.weights())
            .zip(&lengths)
            .map(|((promp, &weight), lengths)| Primitive {
                weight,
                promp: promp.clone(),
                duration: DurationStats::from_lengths(lengths),
            })
            .collect();
        let library = Library {
            format_version: FORMAT_VERSION,
            columns: trajectories[0].columns.clone(),
            dt: trajectories[0].dt,
            preprocessing: context.preprocessing.clone(),
            basis: context.basis.clone(),
            ridge: self.ridge,
            transitions: Transitions::count(mixture.promps.len(), &segmentations)
                .expect("primitive ids come from this mixture"),
            training: trajectories.iter().map(|t| t.name.clone()).collect(),
            primitives,
        };
        Model {
            library,
            segmentations,
        }
    }
}

/// `Φ ŵ` of global segment `g` (`n × D`, `features` of its length): the part of its shape the
/// basis represents.
fn split_parts(context: &Context, g: usize, features: faer::MatRef<'_, f64>) -> Mat<f64> {
    let w: Vec<f64> = (0..context.projections.ncols())
        .map(|j| context.projections[(g, j)])
        .collect();
    Mat::from_fn(features.nrows(), context.data[0].ncols(), |i, d| {
        fitted(features, &w, i, d)
    })
}

/// `φ_iᵀ w_d`: dimension `d` of the projection `w` (`D·B` weights, dimension-major) at row `i`
/// of `features` (`n × B`).
fn fitted(features: faer::MatRef<'_, f64>, w: &[f64], i: usize, d: usize) -> f64 {
    let count = features.ncols();
    (0..count)
        .map(|b| features[(i, b)] * w[d * count + b])
        .sum()
}

/// The history record (iteration 1) of a start's first library and its E-step.
fn start_record(e: &EStep, mixture: &Mixture, started: Instant, note: String) -> Iteration {
    Iteration {
        iteration: 1,
        log_likelihood: e.total(),
        primitives: mixture.promps.len(),
        active_cuts: e.active_cuts(),
        seconds: started.elapsed().as_secs_f64(),
        note: Some(note),
        tempered: None,
    }
}

/// Calls `f` with the rows `start ..= end` of a trajectory as the segment's shape: a view of
/// the rows, or a copy relative to the first sample when `translation_invariant` (the only
/// case that needs one: the E-step calls this for every segment in every iteration).
pub(crate) fn with_segment_shape<R>(
    data: faer::MatRef<'_, f64>,
    start: usize,
    end: usize,
    translation_invariant: bool,
    f: impl FnOnce(faer::MatRef<'_, f64>) -> R,
) -> R {
    let n = end - start + 1;
    if translation_invariant {
        let relative = Mat::from_fn(n, data.ncols(), |i, d| {
            data[(start + i, d)] - data[(start, d)]
        });
        f(relative.as_ref())
    } else {
        f(data.subrows(start, n))
    }
}

/// The rows of a segment's shape (of `n` rows) that its likelihood scores, so that every sample
/// is scored exactly once along a segmentation (`algorithm-notes.md`, "Entities"): rows
/// `0 .. n−1` (the last row is the next segment's first), all rows for the trajectory's last
/// segment, and rows `1 .. n` for translation-invariant segments (row 0 is the origin).
pub(crate) fn scored_rows(
    n: usize,
    last: bool,
    translation_invariant: bool,
) -> std::ops::Range<usize> {
    if translation_invariant {
        1..n
    } else if last {
        0..n
    } else {
        0..n - 1
    }
}

/// The segmentation with every candidate cut active.
fn all_cuts_segmentation(graph: &SegmentGraph) -> Vec<Segment> {
    (0..=graph.cuts().count())
        .map(|i| Segment {
            start: i,
            end: i + 1,
        })
        .collect()
}

/// `segments` (a segmentation of `graph`) with every interior candidate cut flipped (active
/// ↔ inactive) with probability `flip`; where the result would skip more candidate cuts than
/// the graph's maximum span allows, the cuts at the span limit are made active.
fn perturbed(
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
/// dominate; those below [`ALPHA_FLOOR`] (skipping about 28 cuts or more) are left out.
fn random_segmentation_weights(graphs: &[SegmentGraph]) -> Result<Vec<f64>> {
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

/// The weighted covariance `Σ w_i (x_i − x̄)(x_i − x̄)ᵀ / Σ w_i` of the rows of `points`
/// (`x̄` the weighted mean).
fn weighted_covariance(points: &Mat<f64>, weights: &[f64]) -> Mat<f64> {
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

/// `α = 1` for the segments of the given segmentations, 0 for all others.
fn segmentation_weights(context: &Context, segmentations: &[Vec<Segment>]) -> Vec<f64> {
    let mut alpha = vec![0.0; context.lengths.len()];
    for (t, segments) in segmentations.iter().enumerate() {
        for segment in segments {
            alpha[context.offsets[t]
                + context.graphs[t]
                    .index(*segment)
                    .expect("segment of this graph")] = 1.0;
        }
    }
    alpha
}

/// Each row of weights `w` (dimension-major, `w[d·B + b]`) as its mean shape at fixed phases,
/// `y[d·M + m] = Σ_b F[m, b] w[d·B + b]` (`F`: `M × B`).
fn to_shapes(points: faer::MatRef<'_, f64>, features: &Mat<f64>) -> Mat<f64> {
    let (m, b) = (features.nrows(), features.ncols());
    let dims = points.ncols() / b;
    Mat::from_fn(points.nrows(), dims * m, |i, j| {
        let (d, row) = (j / m, j % m);
        (0..b)
            .map(|k| features[(row, k)] * points[(i, d * b + k)])
            .sum()
    })
}

pub(crate) fn log_sum_exp(values: &[f64]) -> f64 {
    let max = values.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if max == f64::NEG_INFINITY {
        return max;
    }
    max + values.iter().map(|v| (v - max).exp()).sum::<f64>().ln()
}

fn per_dimension_moments(data: &[Mat<f64>]) -> (Vec<f64>, Vec<f64>) {
    let dims = data[0].ncols();
    let count: usize = data.iter().map(|m| m.nrows()).sum();
    let mut mean = vec![0.0; dims];
    for m in data {
        for i in 0..m.nrows() {
            for d in 0..dims {
                mean[d] += m[(i, d)];
            }
        }
    }
    mean.iter_mut().for_each(|v| *v /= count as f64);
    let mut variance = vec![0.0; dims];
    for m in data {
        for i in 0..m.nrows() {
            for d in 0..dims {
                variance[d] += (m[(i, d)] - mean[d]).powi(2);
            }
        }
    }
    variance
        .iter_mut()
        .for_each(|v| *v /= count.saturating_sub(1).max(1) as f64);
    (mean, variance)
}

fn per_dimension_variance(data: &[Mat<f64>]) -> Vec<f64> {
    per_dimension_moments(data).1
}

/// Checks the trajectories and cuts before any work.
fn check_input(trajectories: &[Trajectory], cuts: &[Cuts]) -> Result<()> {
    if trajectories.is_empty() {
        return Err(Error::NoTrajectories);
    }
    let dims = trajectories[0].dims();
    let bad = |index: usize, message: String| {
        Err(Error::Trajectory {
            index,
            name: trajectories[index].name.clone(),
            message,
        })
    };
    if cuts.len() != trajectories.len() {
        return Err(Error::config(
            "cuts",
            format!(
                "{} cut lists for {} trajectories",
                cuts.len(),
                trajectories.len()
            ),
        ));
    }
    for (index, trajectory) in trajectories.iter().enumerate() {
        if trajectory.dims() == 0 {
            return bad(index, "no dimensions".into());
        }
        if trajectory.dims() != dims {
            return bad(
                index,
                format!(
                    "{} dimensions, but trajectory 0 has {dims}",
                    trajectory.dims()
                ),
            );
        }
        if trajectory.columns.len() != trajectory.dims() {
            return bad(
                index,
                format!(
                    "{} column names for {} dimensions",
                    trajectory.columns.len(),
                    trajectory.dims()
                ),
            );
        }
        if trajectory.len() < 2 {
            return bad(
                index,
                format!(
                    "{} samples: a trajectory needs at least 2",
                    trajectory.len()
                ),
            );
        }
        if !(trajectory.dt.is_finite() && trajectory.dt > 0.0) {
            return bad(
                index,
                format!("sampling interval {} is not positive", trajectory.dt),
            );
        }
        for t in 0..trajectory.len() {
            for d in 0..dims {
                if !trajectory.data[(t, d)].is_finite() {
                    return bad(
                        index,
                        format!(
                            "non-finite value at row {t}, column {}",
                            trajectory.columns[d]
                        ),
                    );
                }
            }
        }
        if cuts[index].len() != trajectory.len() {
            return bad(
                index,
                format!(
                    "cut candidates are for {} samples, the trajectory has {}",
                    cuts[index].len(),
                    trajectory.len()
                ),
            );
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Every segmentation of a graph, by brute force over the subsets of its candidate cuts.
    fn all_segmentations(graph: &SegmentGraph) -> Vec<Vec<Segment>> {
        let m = graph.cuts().count();
        (0..1usize << m)
            .filter_map(|mask| {
                let mut points = vec![0];
                points.extend((1..=m).filter(|i| mask >> (i - 1) & 1 == 1));
                points.push(m + 1);
                let segments: Vec<Segment> = points
                    .windows(2)
                    .map(|w| Segment {
                        start: w[0],
                        end: w[1],
                    })
                    .collect();
                segments
                    .iter()
                    .all(|s| graph.index(*s).is_some())
                    .then_some(segments)
            })
            .collect()
    }

    /// Three smooth 2-D trajectories of 60 rows with 2–4 candidate cuts each: the defaults,
    /// their context and the library of the all-cuts segmentation.
    fn small_problem() -> (Params, Context, Mixture) {
        let params = Params::default();
        let (trajectories, cuts) = small_trajectories();
        let context = params.prepare(&trajectories, &cuts).unwrap();
        let all: Vec<Vec<Segment>> = context.graphs.iter().map(all_cuts_segmentation).collect();
        let alpha = segmentation_weights(&context, &all);
        let mixture = params
            .m_step(&context, &alpha, &all, None, false, 0)
            .unwrap();
        (params, context, mixture)
    }

    /// The trajectories and candidate cuts of [`small_problem`].
    fn small_trajectories() -> (Vec<Trajectory>, Vec<Cuts>) {
        let trajectories: Vec<Trajectory> = (0..3)
            .map(|i| {
                let phase = 0.4 * i as f64;
                let data = Mat::from_fn(60, 2, |t, d| {
                    let x = t as f64 / 59.0;
                    if d == 0 {
                        (6.0 * x + phase).sin()
                    } else {
                        (x * (3.0 + phase)).cos() * x
                    }
                });
                Trajectory::new(format!("t{i}"), data)
            })
            .collect();
        let cuts: Vec<Cuts> = [vec![12, 25, 37, 48], vec![10, 30, 45], vec![20, 40]]
            .into_iter()
            .map(|c| Cuts::new(60, c).unwrap())
            .collect();
        (trajectories, cuts)
    }

    #[test]
    fn a_component_without_weight_is_dropped_and_reported() {
        // The library of the all-cuts segmentation plus a component far from every segment:
        // the weighted EM-GMM of an M-step that keeps the size must drop it, and count it (the
        // notes built from the count: `builtin_tasks.rs`, on table tennis).
        let (params, context, mixture) = small_problem();
        let e = params.e_step(&context, &mixture).unwrap();
        let k = mixture.promps.len();
        let far: Vec<f64> = mixture.gmm.mean(0).iter().map(|m| m + 1e6).collect();
        let mut weights: Vec<f64> = mixture.gmm.weights().iter().map(|w| w * 0.99).collect();
        weights.push(0.01);
        let mut means: Vec<Vec<f64>> = (0..k).map(|c| mixture.gmm.mean(c).to_vec()).collect();
        means.push(far.clone());
        let mut covariances: Vec<Mat<f64>> = (0..k)
            .map(|c| mixture.gmm.covariance(c).to_owned())
            .collect();
        covariances.push(mixture.gmm.covariance(0).to_owned());
        let gmm = mixture::GaussianMixture::new(weights, means, covariances).unwrap();
        let mut promps = mixture.promps.clone();
        promps.push(
            Promp::new(
                context.basis.clone(),
                2,
                far,
                mixture.gmm.covariance(0).to_owned(),
                context.noise.clone(),
            )
            .unwrap(),
        );
        let padded = Mixture {
            promps,
            log_weights: gmm.weights().iter().map(|w| w.ln()).collect(),
            gmm,
            proposed: k + 1,
            dropped: 0,
        };
        let next = params
            .m_step(&context, &e.alpha, &e.map, Some(&padded), true, 1)
            .unwrap();
        assert_eq!(
            (next.proposed, next.dropped, next.promps.len()),
            (k + 1, 1, k)
        );
    }

    #[test]
    fn split_likelihood_by_hand() {
        // Independent computation for every segment: the per-step density of `Φ ŵ` under each
        // primitive (promp's marginals), plus the residual `s − Φ ŵ` of the raw rows under
        // N(0, σ_r²), weighted by c and summed out over the primitives.
        let (_, _, mixture) = small_problem();
        let params = Params::default().likelihood(Likelihood::Split);
        let (trajectories, cuts) = small_trajectories();
        let context = params.prepare(&trajectories, &cuts).unwrap();
        let e = params.e_step(&context, &mixture).unwrap();
        let dims = 2;
        for (g, &(t, k)) in context.owner.iter().enumerate() {
            let graph = &context.graphs[t];
            let segment = graph.segments()[k];
            let (start, end) = graph.rows(segment);
            let n = end - start + 1;
            let range = params.scored(graph, segment);
            let features = promp::feature_matrix(&context.basis, n).unwrap();
            let b = features.ncols();
            let w = |d: usize, j: usize| context.projections[(g, d * b + j)];
            let fit = |i: usize, d: usize| (0..b).map(|j| features[(i, j)] * w(d, j)).sum::<f64>();
            let represented = Mat::from_fn(n, dims, fit);
            let data = &context.data[t];
            let mut residual = 0.0;
            for i in range.clone() {
                for d in 0..dims {
                    let shape = data[(start + i, d)] - data[(start, d)];
                    let v = context.residual_noise[d];
                    let r = shape - fit(i, d);
                    residual += -0.5 * ((2.0 * std::f64::consts::PI * v).ln() + r * r / v);
                }
            }
            let per_k: Vec<f64> = mixture
                .promps
                .iter()
                .zip(&mixture.log_weights)
                .map(|(p, lw)| {
                    let m = p.marginals_with_features(features.as_ref()).unwrap();
                    lw + context.likelihood_weight
                        * (m.log_likelihood(represented.as_ref(), range.clone()) + residual)
                })
                .collect();
            let expected = log_sum_exp(&per_k);
            let got = e.log_score[g];
            assert!(
                (got - expected).abs() <= 1e-9 * expected.abs().max(1.0),
                "segment {g}: {got} vs {expected}"
            );
        }
        // σ_r² is the candidate segments' mean squared residual, at least Σ_y.
        for d in 0..dims {
            assert!(context.residual_noise[d] >= context.noise[d]);
        }
    }

    #[test]
    fn tempered_iterations_never_lower_the_tempered_objective() {
        let (params, context, mixture) = small_problem();
        for beta in [0.1, 0.5] {
            let e = params.tempered_e_step(&context, &mixture, beta).unwrap();
            let first = e.total();
            let mut history = Vec::new();
            let (_, last, ending) = params
                .tempered_iterate(
                    &context,
                    mixture.clone(),
                    e,
                    beta,
                    &mut history,
                    &mut |_| {},
                )
                .unwrap();
            assert!(!history.is_empty());
            let mut previous = first;
            for record in &history {
                let noise = 1e-9 * previous.abs().max(1.0);
                assert!(
                    record.log_likelihood >= previous - noise,
                    "β {beta}: {history:#?}"
                );
                previous = record.log_likelihood;
            }
            // The records are the tempered objective: the last one is log Z_β of the result.
            assert!((last.total() - previous).abs() <= 1e-9 * previous.abs().max(1.0));
            // The ending agrees with the history: a stopped run's last note says so, and a
            // run cut short by the cap used every iteration.
            let stopped_note = history
                .last()
                .and_then(|r| r.note.as_deref())
                .is_some_and(|n| n.contains("stopped:"));
            assert_eq!(
                stopped_note,
                ending == Ending::Stopped,
                "β {beta}: {history:#?}"
            );
            if ending == Ending::IterationCap {
                assert_eq!(history.len(), params.max_iterations);
            }
        }
    }

    #[test]
    fn tempered_posterior_is_the_enumerated_posterior_to_the_power_beta() {
        // Independent computation: every segmentation S of each trajectory enumerated, with
        // weight exp(β Σ_{s∈S} (log p(s|Θ) + log p(c_s))), normalised by brute force.
        let (params, context, mixture) = small_problem();
        let untempered = params.e_step(&context, &mixture).unwrap();
        for beta in [0.05, 0.3, 1.0] {
            let e = params.tempered_e_step(&context, &mixture, beta).unwrap();
            assert_eq!(e.log_score, untempered.log_score);
            assert_eq!(e.map, untempered.map);
            for (t, graph) in context.graphs.iter().enumerate() {
                let offset = context.offsets[t];
                let factor = |s: &Segment| {
                    let k = graph.index(*s).unwrap();
                    e.log_score[offset + k] + context.log_priors[t][k]
                };
                let segmentations = all_segmentations(graph);
                let weights: Vec<f64> = segmentations
                    .iter()
                    .map(|s| beta * s.iter().map(factor).sum::<f64>())
                    .collect();
                let log_z = log_sum_exp(&weights);
                assert!((e.log_z[t] - log_z).abs() < 1e-9 * log_z.abs().max(1.0));
                for (k, segment) in graph.segments().iter().enumerate() {
                    let expected: f64 = segmentations
                        .iter()
                        .zip(&weights)
                        .filter(|(s, _)| s.contains(segment))
                        .map(|(_, w)| (w - log_z).exp())
                        .sum();
                    let got = e.alpha[offset + k];
                    assert!(
                        (got - expected).abs() < 1e-9,
                        "β {beta}, {segment:?}: {got} vs {expected}"
                    );
                }
                // The most probable segmentation does not depend on β > 0.
                let best = segmentations
                    .iter()
                    .zip(&weights)
                    .max_by(|a, b| a.1.total_cmp(b.1))
                    .unwrap()
                    .0;
                assert_eq!(&e.map[t], best);
            }
        }
    }

    #[test]
    fn weighted_covariance_by_hand() {
        // Points (0, 0), (2, 0), (0, 4) with weights 1, 1, 2: mean (0.5, 2); the covariance
        // is Σ w (x − x̄)(x − x̄)ᵀ / 4.
        let points = Mat::from_fn(3, 2, |i, j| [[0.0, 0.0], [2.0, 0.0], [0.0, 4.0]][i][j]);
        let c = weighted_covariance(&points, &[1.0, 1.0, 2.0]);
        let expected = [[0.75, -1.0], [-1.0, 4.0]];
        for (i, row) in expected.iter().enumerate() {
            for (j, &value) in row.iter().enumerate() {
                assert!((c[(i, j)] - value).abs() < 1e-12, "{i},{j}: {}", c[(i, j)]);
            }
        }
    }

    #[test]
    fn random_segmentation_weights_are_segment_frequencies() {
        // Independent computation: the fraction of the 2^m equally likely segmentations that
        // contain each segment.
        let graph =
            SegmentGraph::new(Cuts::new(40, vec![5, 11, 20, 26, 33]).unwrap(), None).unwrap();
        let alpha = random_segmentation_weights(std::slice::from_ref(&graph)).unwrap();
        let all = all_segmentations(&graph);
        assert_eq!(all.len(), 32);
        for (k, segment) in graph.segments().iter().enumerate() {
            let count = all.iter().filter(|s| s.contains(segment)).count();
            let expected = count as f64 / all.len() as f64;
            assert!(
                (alpha[k] - expected).abs() < 1e-12,
                "{segment:?}: {} vs {expected}",
                alpha[k]
            );
        }
    }

    #[test]
    fn perturbed_segmentations_are_segmentations_of_the_graph() {
        // With every cut flipped, the perturbation is the complement of the active cuts; with
        // a maximum span, the cuts at the span limit are added back.
        let cuts = Cuts::new(60, vec![5, 11, 20, 26, 33, 40, 47, 52]).unwrap();
        let free = SegmentGraph::new(cuts.clone(), None).unwrap();
        let start = vec![Segment { start: 0, end: 2 }, Segment { start: 2, end: 9 }];
        let mut rng = StdRng::seed_from_u64(1);
        let flipped = perturbed(&free, &start, 1.0, &mut rng);
        let ends: Vec<usize> = flipped.iter().map(|s| s.end).collect();
        assert_eq!(ends, vec![1, 3, 4, 5, 6, 7, 8, 9]);
        let limited = SegmentGraph::new(cuts, Some(2)).unwrap();
        let whole = vec![Segment { start: 0, end: 9 }];
        let mut rng = StdRng::seed_from_u64(2);
        for flip in [0.01, 0.3, 1.0] {
            for _ in 0..50 {
                let p = perturbed(&limited, &whole, flip, &mut rng);
                assert_eq!(p.first().unwrap().start, 0);
                assert_eq!(p.last().unwrap().end, 9);
                assert!(p.windows(2).all(|w| w[0].end == w[1].start));
                assert!(p.iter().all(|s| limited.index(*s).is_some()), "{p:?}");
            }
        }
    }

    #[test]
    fn shapes_are_the_mean_trajectories_at_fixed_phases() {
        // Independent computation: `Promp::mean_trajectory` evaluates `Φ μ` itself.
        let basis = RbfBasis::new(5, 1.0).unwrap();
        let (dims, b) = (3, 5);
        let weights = Mat::from_fn(2, dims * b, |i, j| ((i * 7 + j * 3) % 11) as f64 - 5.0);
        let features = promp::feature_matrix(&basis, b).unwrap();
        let shapes = to_shapes(weights.as_ref(), &features);
        for i in 0..2 {
            let mean: Vec<f64> = (0..dims * b).map(|j| weights[(i, j)]).collect();
            let identity = Mat::from_fn(dims * b, dims * b, |r, c| f64::from(u8::from(r == c)));
            let promp = Promp::new(basis.clone(), dims, mean, identity, vec![1.0; dims]).unwrap();
            let trajectory = promp.mean_trajectory(b).unwrap();
            for m in 0..b {
                for d in 0..dims {
                    let got = shapes[(i, d * b + m)];
                    assert!(
                        (got - trajectory[(m, d)]).abs() < 1e-12,
                        "{got} vs {}",
                        trajectory[(m, d)]
                    );
                }
            }
        }
    }
}
