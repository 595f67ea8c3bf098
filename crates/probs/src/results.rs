//! What a fit returns: the library with its segmentations ([`Model`]), the per-iteration
//! history ([`Iteration`]) with its typed [`Event`]s, and how EM ended ([`Ending`]).

use crate::library::Library;
use crate::params::Start;
pub use crate::segmentation::{AssignedSegment, TrajectorySegmentation};
use serde::{Deserialize, Serialize};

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
    /// What changed the library size, or stopped the run, in this iteration.
    #[serde(default)]
    pub events: Vec<Event>,
    /// The iteration in words: how a start's first library was made, or [`Iteration::events`]
    /// rendered ([`Event::describe`]).
    pub note: Option<String>,
    /// `β` of a tempered iteration of [`Start::Annealed`], which only the progress callback
    /// sees ([`Params::fit_with_progress`](crate::Params::fit_with_progress)); `None` for every record of [`Fit::history`].
    #[serde(default)]
    pub tempered: Option<f64>,
}

/// A typed record of what changed the library size, or ended the run, in one EM iteration
/// ([`Iteration::events`]); [`Event::describe`] renders the notes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Event {
    /// G-means proposed another size and the M-step at that size did not lower the objective:
    /// the library went from `from` to `to` primitives (`to < proposed` when the weighted
    /// EM-GMM then dropped `dropped` components that lost their weight).
    SizeChanged {
        /// Size before.
        from: usize,
        /// G-means' proposal.
        proposed: usize,
        /// Size after.
        to: usize,
        /// Components the weighted EM-GMM dropped from the proposal.
        dropped: usize,
        /// Change of `Σ log p(τ|Θ)`.
        gain: f64,
    },
    /// G-means proposed another size, which would have lowered the objective by `loss`; the
    /// M-step was redone at the current size (`kept`: the size it kept, `None` when the
    /// weighted EM-GMM then dropped components, [`Event::ComponentsDropped`]).
    ProposalRejected {
        /// G-means' proposal.
        proposed: usize,
        /// How much the proposal would have lowered the objective.
        loss: f64,
        /// Whether the objective included the library's BIC cost.
        penalised: bool,
        /// The size kept.
        kept: Option<usize>,
    },
    /// The weighted EM-GMM of an M-step at the current size dropped `dropped` components that
    /// lost their weight: the smaller library is taken.
    ComponentsDropped {
        /// Size before.
        from: usize,
        /// Size after.
        to: usize,
        /// Components dropped.
        dropped: usize,
        /// Change of `Σ log p(τ|Θ)`.
        change: f64,
    },
    /// The semi-Markov model's search changed the library size: `action` on the converged
    /// library, then EM, raised the objective minus the library's BIC cost by `gain`.
    LibraryMove {
        /// What was done.
        action: LibraryMove,
        /// Size before.
        from: usize,
        /// Size after.
        to: usize,
        /// Change of `Σ log p(τ|Θ)` minus the library's BIC cost.
        gain: f64,
    },
    /// The M-step at the current size would have lowered the objective from `from` to `to`:
    /// the previous library was kept and the run ended ([`Ending::Stopped`]).
    Stopped {
        /// Objective before.
        from: f64,
        /// Objective the M-step would have reached.
        to: f64,
    },
}

/// A move of the semi-Markov model's search over library sizes ([`Event::LibraryMove`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LibraryMove {
    /// The primitive was split in two (2-means on its segments' weights).
    Split(usize),
    /// The primitive was removed (its segments re-labelled by the next E-step).
    Remove(usize),
    /// The primitive's segments were cut in two in time, at the candidate nearest to
    /// `percent` % of each segment's length: the first parts keep the primitive, the second
    /// parts make a new one (an under-segmented primitive that covers two phases).
    Divide {
        /// The primitive.
        primitive: usize,
        /// Where each segment is cut, in per cent of its length.
        percent: u8,
    },
    /// Every segment of `first` directly followed by one of `second` was joined with it
    /// into one segment of `first` (the inverse of [`LibraryMove::Divide`]: two primitives,
    /// or two runs of one, that cover one phase).
    Join {
        /// The primitive that keeps the joined segments.
        first: usize,
        /// The primitive whose segments after `first` were joined to them.
        second: usize,
    },
}

impl Event {
    /// The event in words, as the history's notes give it.
    pub fn describe(&self) -> String {
        match self {
            Self::SizeChanged {
                from,
                proposed,
                to,
                dropped,
                gain,
            } => {
                let dropped = if *dropped > 0 {
                    format!(
                        " (the weighted EM-GMM dropped {dropped} of them, which lost their weight)"
                    )
                } else {
                    String::new()
                };
                format!(
                    "library size {from} -> {to}: G-means on the most probable segmentation's segments proposed {proposed}{dropped}; log p rose by {gain:.3e}"
                )
            }
            Self::ProposalRejected {
                proposed,
                loss,
                penalised,
                kept,
            } => {
                let mut note = format!(
                    "G-means proposed {proposed} primitives; rejected, it would lower the objective by {loss:.3e}{}",
                    if *penalised {
                        " (log p minus the library's BIC cost)"
                    } else {
                        ""
                    }
                );
                if let Some(kept) = kept {
                    note.push_str(&format!("; kept {kept}"));
                }
                note
            }
            Self::ComponentsDropped {
                from,
                to,
                dropped,
                change,
            } => format!(
                "library size {from} -> {to}: the weighted EM-GMM dropped {dropped} components that lost their weight; log p changed by {change:.3e}"
            ),
            Self::LibraryMove {
                action,
                from,
                to,
                gain,
            } => {
                let action = match action {
                    LibraryMove::Split(k) => format!("split primitive {k}"),
                    LibraryMove::Remove(k) => format!("removed primitive {k}"),
                    LibraryMove::Divide { primitive, percent } => {
                        format!("divided primitive {primitive}'s segments in time at {percent} %")
                    }
                    LibraryMove::Join { first, second } => format!(
                        "joined every segment of primitive {first} with a following one of primitive {second}"
                    ),
                };
                format!(
                    "library size {from} -> {to}: {action}; log p minus the library's BIC cost rose by {gain:.3e}"
                )
            }
            Self::Stopped { from, to } => format!(
                "stopped: the M-step would lower log p by {:.3e} (from {from:.9e} to {to:.9e}); kept the previous library",
                from - to
            ),
        }
    }

    /// The events of one iteration in words, joined by `; ` (`None` without events).
    pub fn describe_all(events: &[Event]) -> Option<String> {
        (!events.is_empty()).then(|| {
            events
                .iter()
                .map(Event::describe)
                .collect::<Vec<_>>()
                .join("; ")
        })
    }
}

/// How the EM run that was kept ended ([`Fit::ending`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
#[non_exhaustive]
pub enum Ending {
    /// No EM iteration was asked for ([`EmSettings::max_iterations`](crate::params::EmSettings::max_iterations) = 0): the result is the
    /// first library and its E-step.
    NoIterations,
    /// The most probable segmentations and the library size stopped changing, and the
    /// objective changed by at most [`EmSettings::tolerance`](crate::params::EmSettings::tolerance) relative to its size: a fixed point
    /// of EM.
    Converged,
    /// An M-step at the current size would have lowered the objective, so the previous
    /// library was kept: not a fixed point of EM (the last history record says by how much).
    Stopped,
    /// [`EmSettings::max_iterations`](crate::params::EmSettings::max_iterations) M-steps were made without either of the above.
    IterationCap,
    /// [`EmSettings::time_limit`](crate::params::EmSettings::time_limit) ran out: the best
    /// library found by then is returned (at an iteration's or a move's end; iteration 0 and
    /// the first start always run), and which it is depends on the machine's speed.
    TimeLimit,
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
    /// `Σ_τ log Z_τ`: the objective of ProbS, `Σ_τ log p(τ | Θ)` (Eq. 6) up to a constant,
    /// with every segmentation summed out (Eq. 11's normaliser).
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

/// The result of [`Params::fit`](crate::Params::fit).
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
    /// The restart round ([`SearchSettings::restarts`](crate::params::SearchSettings::restarts), from 1) whose run was kept; `None`: a start's.
    pub restart: Option<usize>,
    /// How the kept run's EM ended.
    pub ending: Ending,
    /// The weight `c` given to every segment log-likelihood
    /// ([`Params::effective_likelihood_weight`](crate::Params::effective_likelihood_weight)); `log p` in [`Fit::history`] and
    /// [`Model::log_likelihood`] is `c`-weighted.
    pub likelihood_weight: f64,
    /// The cut prior's cost per segment in nats ([`Params::segment_cost`](crate::Params::segment_cost)).
    pub segment_cost: f64,
    /// The objective the kept run maximised, which compares libraries of different sizes: for
    /// the semi-Markov model the integrated completed likelihood (`Σ_τ log f` of the most
    /// probable labelled segmentations) minus the library's BIC cost; for the paper's model
    /// [`Model::log_likelihood`] (minus the BIC cost with
    /// [`Extensions::library_penalty`](crate::params::Extensions::library_penalty)).
    pub objective: f64,
    /// Total wall-clock seconds.
    pub seconds: f64,
    /// Where the time went: preparation, E-steps and M-steps.
    pub profile: Profile,
}

/// Wall-clock seconds of one fit by step ([`Fit::profile`]), summed over every step of every
/// start, restart and search move (the starts run one after another, so the sums add up to at
/// most [`Fit::seconds`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Profile {
    /// Checking the input, building the segment graphs and projecting every segment (Eq. 19).
    pub prepare_seconds: f64,
    /// The E-steps: segment scores, message passing, posteriors.
    pub e_step_seconds: f64,
    /// Number of E-steps.
    pub e_steps: usize,
    /// The M-steps: G-means and the weighted EM-GMM, or the semi-Markov model's closed form.
    pub m_step_seconds: f64,
    /// Number of M-steps.
    pub m_steps: usize,
}
