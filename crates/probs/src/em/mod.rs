//! ProbS's EM (Algorithm 1), one responsibility per file:
//!
//! | file | what |
//! |---|---|
//! | `mod.rs` | the entry points ([`Params::fit`], [`Params::fit_from`]) and Algorithm 1's outline: iteration 0 (the EM-GMM baseline), the starts, the restarts |
//! | `input.rs` | checks of the trajectories, cuts and given segmentations |
//! | `context.rs` | the prepared context: preprocessing, segment graphs, cut priors (Eq. 8), projections `W` (Eq. 19) |
//! | `e_step.rs` | the E-step: `f(s)`, `α` (Eq. 12), `log Z` (Eq. 11), the most probable segmentation |
//! | `m_step.rs` | the M-step: G-means and the weighted EM-GMM on `W` (Eqs. 20–22) |
//! | `iterate.rs` | the loop, its library-size rules and typed [`Event`](crate::Event)s |
//! | `starts.rs` | the starts beyond the paper: weighted segments, annealing, restarts |
//! | `fine.rs` | the fine-shape likelihood's scores, M-step and objective (semi-Markov model) |
//! | `semi_markov.rs` | the semi-Markov model's E- and M-steps: durations, transitions, `γ` |
//! | `moves.rs` | the semi-Markov model's EM at a fixed size and its search over sizes (split, divide, remove) by the penalised objective |
//! | `assemble.rs` | the [`Library`](crate::Library) and segmentations of a result |
//!
//! Every segment is scored by the one [`SegmentScorer`](crate::SegmentScorer). With the
//! semi-Markov model (the default) the paper model's EM from each start is followed by the
//! semi-Markov EM from its library; the best start's is then searched over library sizes
//! (with the fine-shape likelihood, every start's before they are compared).

mod assemble;
mod context;
mod e_step;
mod fine;
mod input;
mod iterate;
mod m_step;
mod moves;
mod semi_markov;
mod starts;

use crate::data::Trajectory;
use crate::error::{Error, Result};
use crate::params::{Likelihood, Params, SegmentModel, Start};
use crate::results::{Ending, Fit, Iteration, Profile};
use context::{Context, all_cuts_segmentation};
use e_step::EStep;
use m_step::Mixture;
use segment_graph::{Cuts, Segment};
use starts::{random_segmentation_weights, segmentation_weights};
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::Instant;

/// One run's settings and prepared context; the steps of EM are its methods, one file each.
pub(crate) struct Em<'a> {
    params: &'a Params,
    context: Context<'a>,
    /// Segment scores of the primitives met most recently.
    shapes: e_step::ShapeCache,
    /// The same for the fine-shape likelihood: by primitive, fine part and noise.
    fine_shapes: e_step::ShapeCache<fine::ScoreKey>,
    /// Time spent in E- and M-steps.
    timers: Timers,
    /// When [`EmSettings::time_limit`](crate::params::EmSettings::time_limit) runs out.
    deadline: Option<Instant>,
}

impl Em<'_> {
    /// Whether every start's (and restart's) library is searched over sizes
    /// ([`Em::semi_markov_search`]) before the runs are compared, rather than only the best's:
    /// with the semi-Markov model and the fine-shape likelihood, whose search moves each start
    /// by far more than the starts differ before it.
    pub(crate) fn searches_each_start(&self) -> bool {
        self.params.model == SegmentModel::SemiMarkov
            && self.params.likelihood.kind == Likelihood::FineShape
            && self.params.em.max_iterations > 0
    }

    /// The cut prior's cost per segment (Eq. 8, "Cut prior as a cost per segment") of
    /// `mixture`'s model: [`Params::segment_cost`] for the paper model and the per-step and
    /// split likelihoods, none with the fine-shape likelihood. Its density is one of the
    /// segment's values (`c = 1`), which pays for every segment's coarse weights through
    /// their evidence, and the semi-Markov durations model how many segments there are; the
    /// per-segment cost, a description-length calibration of the composite per-step
    /// likelihood, would charge every segment a second time (`docs/conventions.md`).
    pub(crate) fn segment_cost_of(&self, mixture: &Mixture) -> f64 {
        if mixture.fine.is_some() {
            0.0
        } else {
            self.context.segment_cost
        }
    }

    /// Whether the time limit has run out.
    pub(crate) fn out_of_time(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }
}

/// Nanoseconds and counts of the E- and M-steps of one [`Em`] ([`Profile`]).
#[derive(Default)]
pub(crate) struct Timers {
    e_nanos: AtomicU64,
    e_count: AtomicU64,
    m_nanos: AtomicU64,
    m_count: AtomicU64,
}

/// Which step [`Timers::time`] times.
#[derive(Clone, Copy)]
pub(crate) enum Step {
    E,
    M,
}

impl Timers {
    /// Runs `f`, adding its wall-clock time to `step`'s.
    pub(crate) fn time<R>(&self, step: Step, f: impl FnOnce() -> R) -> R {
        let started = Instant::now();
        let result = f();
        let nanos = u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let (total, count) = match step {
            Step::E => (&self.e_nanos, &self.e_count),
            Step::M => (&self.m_nanos, &self.m_count),
        };
        total.fetch_add(nanos, Ordering::Relaxed);
        count.fetch_add(1, Ordering::Relaxed);
        result
    }

    /// The profile so far, with `prepare_seconds` of preparation.
    fn profile(&self, prepare_seconds: f64) -> Profile {
        let seconds = |n: &AtomicU64| n.load(Ordering::Relaxed) as f64 * 1e-9;
        let count = |n: &AtomicU64| n.load(Ordering::Relaxed) as usize;
        Profile {
            prepare_seconds,
            e_step_seconds: seconds(&self.e_nanos),
            e_steps: count(&self.e_count),
            m_step_seconds: seconds(&self.m_nanos),
            m_steps: count(&self.m_count),
        }
    }
}

/// One EM run: its objective (minus the library cost), where it started, its library, last
/// E-step and history, and how it ended.
pub(crate) struct Run {
    objective: f64,
    start: Start,
    mixture: Mixture,
    e: EStep,
    history: Vec<Iteration>,
    ending: Ending,
}

impl Em<'_> {
    /// The [`Run`] of an EM that ended with `mixture` and `e`, scored by the objective the
    /// starts and restarts are compared on (`Σ log Z` minus the library cost).
    fn finish(
        &self,
        start: Start,
        mixture: Mixture,
        e: EStep,
        history: Vec<Iteration>,
        ending: Ending,
    ) -> Result<Run> {
        Ok(Run {
            objective: self.penalised(&mixture, &e)?,
            start,
            mixture,
            e,
            history,
            ending,
        })
    }
}

impl Em<'_> {
    /// After the paper model's EM from one start: with the semi-Markov model, its first
    /// library from the paper model's (`Em::semi_markov_start`) and its EM at that size;
    /// otherwise the paper model's result unchanged.
    fn staged(
        &self,
        mixture: Mixture,
        e: EStep,
        ending: Ending,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        if self.params.model != SegmentModel::SemiMarkov {
            return Ok((mixture, e, ending));
        }
        let started = Instant::now();
        let first = self.semi_markov_start(&mixture, &e, history.len())?;
        let first_e = self.e_step(&first)?;
        let mut record = iterate::record(history.len(), &first, &first_e, started, Vec::new());
        record.note = Some(
            "start: semi-Markov model (durations and transitions) from the paper model's library"
                .into(),
        );
        progress(&record);
        history.push(record);
        self.semi_markov_iterate(first, first_e, history, progress)
    }
}

impl Params {
    /// Learns a library from `trajectories` with the candidate cuts `cuts` (one per
    /// trajectory): Algorithm 1.
    ///
    /// # Errors
    /// [`Error::Config`] for bad settings, [`Error::Trajectory`] / [`Error::Cuts`] naming the
    /// trajectory for bad input, and the wrapped errors of the lower crates.
    pub fn fit(&self, trajectories: &[Trajectory], cuts: &[Cuts]) -> Result<Fit> {
        self.fit_with_progress(trajectories, cuts, &mut |_| {})
    }

    /// [`Params::fit`] calling `progress` after every iteration (with [`Start::Annealed`], also
    /// after every tempered one: its [`Iteration::tempered`] is its `β`, its note starts with
    /// `annealing at β`, its `iteration` counts from 0 at every `β` and its `log_likelihood`
    /// is the tempered objective `log Z_β`; those are not in [`Fit::history`]).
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
        input::check(trajectories, cuts)?;
        self.pool()?
            .install(|| caught(|| run(self, trajectories, cuts, None, progress)))
    }

    /// ProbS's EM started from a given segmentation instead of [`SearchSettings::start`]
    /// (which is ignored): the first library is learned on the segments of `initial` (one list
    /// of active interior cuts per trajectory, each one of that trajectory's candidate cuts;
    /// the end points are implicit), then EM alternates as in [`Params::fit`]. With
    /// `max_iterations = 0` the result is that library and its E-step, which scores a
    /// segmentation (e.g. a ground truth) under ProbS's objective.
    ///
    /// [`SearchSettings::start`]: crate::params::SearchSettings::start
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
        input::check(trajectories, cuts)?;
        let segmentations = input::given_segmentations(self, trajectories, cuts, initial)?;
        let given = Given {
            segmentations,
            labels: None,
        };
        self.pool()?
            .install(|| caught(|| run(self, trajectories, cuts, Some(given), progress)))
    }

    /// ProbS's semi-Markov EM started from a given *labelled* segmentation: the first library
    /// is the semi-Markov M-step on the segments of `initial` (as in [`Params::fit_from`]) with
    /// `labels[t][i]` the primitive of trajectory `t`'s `i`-th segment (the labels `0..K`,
    /// each used), and the transitions counted from the label sequences. EM at that size and
    /// the search over library sizes follow, as after every start. With
    /// `max_iterations = 0` the result scores the labelled segmentation (e.g. a ground truth
    /// with its classes) under the objective, with no G-means in between.
    ///
    /// # Errors
    /// As [`Params::fit_from`], and [`Error::Config`] with the paper model (which has no
    /// labelled start), labels that are not `0..K` each used, or more labels than
    /// [`MixtureSettings::max_primitives`]; [`Error::Trajectory`] naming the trajectory whose
    /// labels do not match its segments.
    ///
    /// [`MixtureSettings::max_primitives`]: crate::params::MixtureSettings::max_primitives
    pub fn fit_from_labelled(
        &self,
        trajectories: &[Trajectory],
        cuts: &[Cuts],
        initial: &[Vec<usize>],
        labels: &[Vec<usize>],
    ) -> Result<Fit> {
        self.fit_from_labelled_with_progress(trajectories, cuts, initial, labels, &mut |_| {})
    }

    /// [`Params::fit_from_labelled`] calling `progress` after every iteration.
    ///
    /// # Errors
    /// As [`Params::fit_from_labelled`].
    pub fn fit_from_labelled_with_progress(
        &self,
        trajectories: &[Trajectory],
        cuts: &[Cuts],
        initial: &[Vec<usize>],
        labels: &[Vec<usize>],
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<Fit> {
        self.validate()?;
        if self.model != SegmentModel::SemiMarkov {
            return Err(Error::config(
                "model",
                "a labelled start needs the semi-Markov model",
            ));
        }
        input::check(trajectories, cuts)?;
        let segmentations = input::given_segmentations(self, trajectories, cuts, initial)?;
        let k = input::given_labels(trajectories, &segmentations, labels)?;
        if let Some(cap) = self.mixture.max_primitives.filter(|&cap| k > cap) {
            return Err(Error::config(
                "mixture.max_primitives",
                format!("the labelled start has {k} primitives, more than the limit of {cap}"),
            ));
        }
        let given = Given {
            segmentations,
            labels: Some(labels.to_vec()),
        };
        self.pool()?
            .install(|| caught(|| run(self, trajectories, cuts, Some(given), progress)))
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
}

/// `f()`, with a panic inside it (in any worker: rayon carries it to the caller) returned as
/// [`Error::Worker`]. faer reports a failed allocation by panicking; nothing the fit holds is
/// used after a panic, so no broken state is observed.
fn caught<T>(f: impl FnOnce() -> Result<T>) -> Result<T> {
    std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)).unwrap_or_else(|payload| {
        let message = payload
            .downcast_ref::<&str>()
            .map(|s| (*s).to_string())
            .or_else(|| payload.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "a panic without a message".to_string());
        Err(Error::Worker { message })
    })
}

/// A start given to [`Params::fit_from`] or [`Params::fit_from_labelled`]: one list of
/// segments per trajectory, and with the latter one label per segment.
struct Given {
    segmentations: Vec<Vec<Segment>>,
    labels: Option<Vec<Vec<usize>>>,
}

/// The most probable labelled segmentations of a semi-Markov E-step, its labels renamed in the
/// order they first appear (so two runs that differ only by the primitives' order compare
/// equal).
fn canonical_labelling(e: &EStep) -> Vec<Vec<(Segment, usize)>> {
    let labels = e.semi_markov.as_ref().map(|s| s.labels.as_slice());
    let mut names: Vec<usize> = Vec::new();
    e.map
        .iter()
        .enumerate()
        .map(|(t, segments)| {
            segments
                .iter()
                .enumerate()
                .map(|(i, &segment)| {
                    let label = labels.map_or(0, |l| l[t][i]);
                    let name = names.iter().position(|&n| n == label).unwrap_or_else(|| {
                        names.push(label);
                        names.len() - 1
                    });
                    (segment, name)
                })
                .collect()
        })
        .collect()
}

/// Algorithm 1: iteration 0 is the EM-GMM baseline (all candidate cuts active); EM then runs
/// from every start of [`SearchSettings::start`](crate::params::SearchSettings::start) (or
/// from the `initial` segmentation), the run with the highest objective is kept, and the
/// optional restarts try to improve on it.
fn run(
    params: &Params,
    trajectories: &[Trajectory],
    cuts: &[Cuts],
    initial: Option<Given>,
    progress: &mut (dyn FnMut(&Iteration) + Send),
) -> Result<Fit> {
    let clock = Instant::now();
    // Sizes from the input, checked before anything is allocated for them.
    let dims = trajectories.first().map_or(0, Trajectory::dims);
    crate::limits::check_width(dims, params.basis.count)?;
    let budget = params
        .memory_limit
        .unwrap_or_else(crate::limits::default_budget);
    crate::limits::check_memory(params, dims, cuts, u128::from(budget))?;
    let em = Em {
        params,
        context: Context::prepare(params, trajectories, cuts)?,
        shapes: Default::default(),
        fine_shapes: Default::default(),
        timers: Timers::default(),
        deadline: params
            .em
            .time_limit
            .map(|seconds| clock + std::time::Duration::from_secs_f64(seconds)),
    };
    let prepare_seconds = clock.elapsed().as_secs_f64();
    let context = &em.context;
    let max_iterations = params.em.max_iterations;

    // Iteration 0: the EM-GMM baseline, all candidate cuts active.
    let started = Instant::now();
    let all_cuts: Vec<Vec<Segment>> = context.graphs.iter().map(all_cuts_segmentation).collect();
    let alpha0 = segmentation_weights(context, &all_cuts);
    let baseline_mixture = em.m_step(&alpha0, &all_cuts, None, false, 0)?;
    let baseline_e = em.e_step(&baseline_mixture)?;
    let baseline_record = Iteration {
        iteration: 0,
        log_likelihood: baseline_e.total(),
        primitives: baseline_mixture.promps.len(),
        active_cuts: all_cuts.iter().map(|s| s.len() - 1).collect(),
        seconds: started.elapsed().as_secs_f64(),
        events: Vec::new(),
        note: Some("EM-GMM baseline: all candidate cuts active".into()),
        tempered: None,
    };
    progress(&baseline_record);
    let baseline_assignment = EStep {
        alpha: alpha0,
        map: all_cuts.clone(),
        ..baseline_e.clone()
    };
    let baseline = em.model(trajectories, &baseline_mixture, &baseline_assignment);

    let starts: Vec<Start> = match params.search.start {
        _ if initial.is_some() => vec![Start::Given],
        // Without iterations there is nothing to continue from the second start, nor anything
        // to anneal.
        Start::Best if max_iterations > 0 => {
            let mut starts = vec![
                Start::AllCuts,
                Start::AllSegments,
                Start::RandomSegmentation,
            ];
            if params.likelihood.kind == Likelihood::FineShape {
                starts.push(Start::Annealed);
            }
            starts
        }
        Start::Best => vec![Start::AllCuts],
        Start::Annealed if max_iterations == 0 => vec![Start::AllCuts],
        other => vec![other],
    };
    // With the fine-shape likelihood every start's library is searched over sizes before the
    // starts are compared: the search moves each by far more than the starts differ before it.
    // A start whose semi-Markov EM ends in a labelled segmentation already searched is not
    // searched again.
    let search_each = em.searches_each_start();
    let mut searched: Vec<Vec<Vec<(Segment, usize)>>> = Vec::new();
    let mut best: Option<Run> = None;
    for start in starts {
        if best.is_some() && em.out_of_time() {
            break;
        }
        let mut history = vec![baseline_record.clone()];
        // A labelled start begins with the semi-Markov model; every other with the paper's.
        let labelled = initial.as_ref().and_then(|given| given.labels.as_ref());
        // A start other than the baseline: a library learned with weights `alpha` on the
        // segmentations `map` (or on the labelled ones), then its E-step.
        let (mixture, e) = match start {
            Start::Given if labelled.is_some() => {
                let given = initial.as_ref().expect("a given start has a segmentation");
                let labels = labelled.expect("checked");
                let (mixture, e, record) =
                    em.learn_labelled(&given.segmentations, labels, Instant::now())?;
                progress(&record);
                history.push(record);
                (mixture, e)
            }
            Start::AllSegments | Start::RandomSegmentation | Start::Given => {
                let started = Instant::now();
                let (alpha, map, note) = match start {
                    Start::RandomSegmentation => (
                        random_segmentation_weights(&context.graphs)?,
                        all_cuts.as_slice(),
                        "start: library fitted on all segments, each weighted by its probability in a uniformly random segmentation",
                    ),
                    Start::Given => {
                        let given = &initial
                            .as_ref()
                            .expect("a given start has a segmentation")
                            .segmentations;
                        (
                            segmentation_weights(context, given),
                            given.as_slice(),
                            "start: library learned on the given segmentation",
                        )
                    }
                    _ => (
                        vec![1.0; context.lengths.len()],
                        all_cuts.as_slice(),
                        "start: library fitted on all segments with uniform weights",
                    ),
                };
                let (mixture, e, record) = em.learn_on(&alpha, map, started, note.into())?;
                progress(&record);
                history.push(record);
                (mixture, e)
            }
            Start::Annealed => {
                let (mixture, e, record) = em.anneal(baseline_mixture.clone(), progress)?;
                progress(&record);
                history.push(record);
                (mixture, e)
            }
            _ => (baseline_mixture.clone(), baseline_e.clone()),
        };
        let (mixture, e, ending) = if labelled.is_some() {
            em.semi_markov_iterate(mixture, e, &mut history, progress)?
        } else {
            let (mixture, e, ending) = em.iterate(mixture, e, &mut history, progress)?;
            em.staged(mixture, e, ending, &mut history, progress)?
        };
        let (mixture, e, ending) = if search_each {
            let labelled = canonical_labelling(&e);
            if searched.contains(&labelled) {
                (mixture, e, ending)
            } else {
                searched.push(labelled);
                em.semi_markov_search(mixture, e, ending, &mut history, progress)?
            }
        } else {
            (mixture, e, ending)
        };
        let run = em.finish(start, mixture, e, history, ending)?;
        if best.as_ref().is_none_or(|b| run.objective > b.objective) {
            best = Some(run);
        }
    }
    let mut best = best.expect("at least one start");
    let restart = if initial.is_none() && max_iterations > 0 {
        em.restart(&baseline_record, &mut best, progress)?
    } else {
        None
    };
    let Run {
        start,
        mixture,
        e,
        mut history,
        ending,
        ..
    } = best;
    let (mixture, e, ending) = if params.model == SegmentModel::SemiMarkov && !search_each {
        em.semi_markov_search(mixture, e, ending, &mut history, progress)?
    } else {
        (mixture, e, ending)
    };
    let probs = em.model(trajectories, &mixture, &e);
    let objective = em.penalised(&mixture, &e)?;
    Ok(Fit {
        probs,
        baseline,
        candidates: cuts.iter().map(|c| c.interior().to_vec()).collect(),
        history,
        start,
        restart,
        ending,
        likelihood_weight: context.scorer.weight,
        segment_cost: em.segment_cost_of(&mixture),
        objective,
        seconds: clock.elapsed().as_secs_f64(),
        profile: em.timers.profile(prepare_seconds),
    })
}

#[cfg(test)]
mod fine_tests;
#[cfg(test)]
mod semi_markov_tests;
#[cfg(test)]
mod tests;
