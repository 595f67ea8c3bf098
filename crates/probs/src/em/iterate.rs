//! Algorithm 1's loop: M-step, E-step, repeat until converged; the library-size rules, and the
//! typed [`Event`]s that say what changed the size or ended the run.

use super::Em;
use super::e_step::EStep;
use super::m_step::Mixture;
use crate::error::Result;
use crate::results::{Ending, Event, Iteration};
use std::time::Instant;

impl Em<'_> {
    /// Alternates M- and E-steps from `(mixture, e)` until converged (Algorithm 1). G-means
    /// proposes the library size in every M-step; a proposal that changes the size is accepted
    /// only when it does not lower `Σ log p(τ|Θ)`, otherwise the M-step is redone at the
    /// current size. An M-step that lowers the objective at the current size ends the run. So
    /// the objective never decreases from one iteration to the next at a fixed size, nor across
    /// a change G-means proposes. The one other change: the weighted EM-GMM drops a component
    /// whose weight vanishes; the smaller library is taken (as in the paper's EM-GMM) and the
    /// iteration records [`Event::ComponentsDropped`] with the change of the objective.
    pub(crate) fn iterate(
        &self,
        mixture: Mixture,
        e: EStep,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        self.tempered_iterate(mixture, e, 1.0, history, progress)
    }

    /// [`Em::iterate`] with every E-step tempered by `beta` ([`Em::tempered_e_step`]); the
    /// objective that never decreases is then the tempered one, `log Z_β − β · cost`.
    pub(crate) fn tempered_iterate(
        &self,
        mut mixture: Mixture,
        mut e: EStep,
        beta: f64,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        let settings = &self.params.em;
        if settings.max_iterations == 0 {
            return Ok((mixture, e, Ending::NoIterations));
        }
        for _ in 0..settings.max_iterations {
            if self.out_of_time() {
                return Ok((mixture, e, Ending::TimeLimit));
            }
            let iteration = history.len();
            let started = Instant::now();
            let previous = e.total();
            let noise = 1e-9 * previous.abs().max(1.0);
            let mut next_mixture =
                self.m_step(&e.alpha, &e.map, Some(&mixture), false, iteration)?;
            let mut next_e = self.tempered_e_step(&next_mixture, beta)?;
            let mut events = Vec::new();
            let current = mixture.promps.len();
            let mut accepted_change = false;
            if next_mixture.proposed != current {
                let gain = next_e.total()
                    - beta * self.library_cost(&next_mixture, &next_e)
                    - (previous - beta * self.library_cost(&mixture, &e));
                if gain >= -noise {
                    accepted_change = true;
                    events.push(Event::SizeChanged {
                        from: current,
                        proposed: next_mixture.proposed,
                        to: next_mixture.promps.len(),
                        dropped: next_mixture.dropped,
                        gain: next_e.total() - previous,
                    });
                } else {
                    events.push(Event::ProposalRejected {
                        proposed: next_mixture.proposed,
                        loss: -gain,
                        penalised: self.params.extensions.library_penalty,
                        kept: None,
                    });
                    next_mixture =
                        self.m_step(&e.alpha, &e.map, Some(&mixture), true, iteration)?;
                    next_e = self.tempered_e_step(&next_mixture, beta)?;
                }
            }
            let objective = next_e.total();
            let same_size = next_mixture.promps.len() == current;
            // An M-step at the current size can still shrink the library: the weighted EM-GMM
            // drops components that lose their weight.
            if !accepted_change {
                if same_size {
                    if let Some(Event::ProposalRejected { kept, .. }) = events.last_mut() {
                        *kept = Some(current);
                    }
                } else {
                    events.push(Event::ComponentsDropped {
                        from: current,
                        to: next_mixture.promps.len(),
                        dropped: next_mixture.dropped,
                        change: objective - previous,
                    });
                }
            }
            // An M-step at the current size that lowers the objective ends the run with the
            // previous library. Components the EM-GMM dropped are removed even when that
            // lowers it (as in the paper's EM-GMM; `docs/experiments.md` has the comparison).
            if !accepted_change && same_size && objective < previous - noise {
                events.push(Event::Stopped {
                    from: previous,
                    to: objective,
                });
                let record = record(iteration, &mixture, &e, started, events);
                progress(&record);
                history.push(record);
                return Ok((mixture, e, Ending::Stopped));
            }
            let stable = same_size && next_e.map == e.map;
            let small =
                (objective - previous).abs() <= settings.tolerance * previous.abs().max(1.0);
            let record = record(iteration, &next_mixture, &next_e, started, events);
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
    /// parameters of `K` full-covariance primitives (semi-Markov: `K (DB + D(D+1)/2 · (2B − 1)
    /// + 2) + K² + K − 1`, what the per-step likelihood identifies, with the durations and
    /// transitions; `docs/conventions.md`, "Library cost"), `N` segments in the most probable
    /// segmentations. Zero for the paper's model unless
    /// [`Extensions::library_penalty`](crate::params::Extensions::library_penalty).
    pub(crate) fn library_cost(&self, mixture: &Mixture, e: &EStep) -> f64 {
        let semi_markov = mixture.order.is_some();
        if !semi_markov && !self.params.extensions.library_penalty {
            return 0.0;
        }
        let width = self.context.projections.width as f64;
        let k = mixture.promps.len() as f64;
        let parameters = if mixture.order.is_some() {
            // Per primitive what the likelihood can identify: the mean (DB), the per-step
            // covariances `C_t` — per pair of dimensions a quadratic form in `φ(z)`, whose
            // products of Gaussian basis functions span 2B − 1 functions of the phase — and a
            // duration (μ, σ); the transitions' K rows of K free entries and the START
            // row's K − 1 (`docs/conventions.md`, "Library cost").
            let dims = self.context.dims() as f64;
            let count = self.params.basis.count as f64;
            let covariance =
                (dims * (dims + 1.0) / 2.0 * (2.0 * count - 1.0)).min(width * (width + 1.0) / 2.0);
            k * (width + covariance + 2.0) + k * k + k - 1.0
        } else {
            k * (width + width * (width + 1.0) / 2.0 + 1.0) - 1.0
        };
        let segments: usize = e.map.iter().map(Vec::len).sum();
        0.5 * parameters * (segments.max(1) as f64).ln()
    }
}

/// The history record of an iteration that ends with `mixture` and its E-step `e`.
pub(crate) fn record(
    iteration: usize,
    mixture: &Mixture,
    e: &EStep,
    started: Instant,
    events: Vec<Event>,
) -> Iteration {
    Iteration {
        iteration,
        log_likelihood: e.total(),
        primitives: mixture.promps.len(),
        active_cuts: e.active_cuts(),
        seconds: started.elapsed().as_secs_f64(),
        note: Event::describe_all(&events),
        events,
        tempered: None,
    }
}
