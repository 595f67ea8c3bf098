//! The semi-Markov model's loop and its search over library sizes: EM at a fixed size until
//! it converges, then moves — split a primitive in two, divide its segments in time, remove
//! one, and with the fine-shape likelihood join a primitive's segments with the next — each
//! screened by an EM iteration; the best runs EM to the end and is taken if it
//! raises the objective (ICL minus the library's BIC cost), until none does. G-means only
//! proposes the first size (through the paper-model start); the objective decides every
//! change.

use super::Em;
use super::e_step::EStep;
use super::m_step::{ALPHA_FLOOR, Mixture};
use crate::error::{Error, Result};
use crate::results::{Ending, Event, Iteration, LibraryMove};
use crate::transitions::Transitions;
use mixture::KMeans;
use segment_graph::Segment;
use std::time::Instant;

/// Where [`LibraryMove::Divide`] cuts a primitive's segments, in per cent of their length.
const DIVIDE_AT: [u8; 3] = [33, 50, 67];

/// EM iterations a move of [`Em::semi_markov_search`] gets before the moves are compared.
const SCREENING_ITERATIONS: usize = 1;

impl Em<'_> {
    /// The objective that compares libraries (of the starts, and of the semi-Markov search's
    /// sizes): the paper's model `Σ log Z` minus the library cost; the semi-Markov model the
    /// integrated completed likelihood (ICL, Biernacki, Celeux & Govaert 2000): `Σ_τ log f`
    /// of the most probable labelled segmentations minus the library's BIC cost. ICL is BIC
    /// with the entropy of the posterior over segmentations and labels subtracted, so a
    /// primitive that only makes the segmentations ambiguous (raising `log Z` through
    /// alternatives to the most probable one) is not paid for
    /// (`docs/conventions.md`, "Library cost"). With the fine-shape likelihood it is
    /// [`Em::fine_penalised`].
    ///
    /// # Errors
    /// [`Error::Mixture`] when the fine-shape objective's prior cannot be evaluated.
    pub(crate) fn penalised(&self, mixture: &Mixture, e: &EStep) -> Result<f64> {
        if mixture.fine.is_some() {
            return self.fine_penalised(mixture, e);
        }
        let fit = match &e.semi_markov {
            Some(step) => step.map_log_score.iter().sum(),
            None => e.total(),
        };
        Ok(fit - self.library_cost(mixture, e))
    }

    /// Semi-Markov EM at a fixed size from `(mixture, e)`: M-step from the E-step's `γ` and
    /// expected transitions, E-step, until the labelled most probable segmentations are
    /// unchanged and the objective changed by at most the tolerance (`Converged`), an M-step
    /// lowers the objective (`Stopped`, the previous library kept), or the iteration cap. A
    /// primitive that loses all its weight is dropped ([`Event::ComponentsDropped`]).
    pub(crate) fn semi_markov_iterate(
        &self,
        mixture: Mixture,
        e: EStep,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        self.semi_markov_iterate_at_most(
            mixture,
            e,
            self.params.em.max_iterations,
            history,
            progress,
        )
    }

    /// [`Em::semi_markov_iterate`] with at most `max_iterations` iterations.
    fn semi_markov_iterate_at_most(
        &self,
        mut mixture: Mixture,
        mut e: EStep,
        max_iterations: usize,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        let settings = &self.params.em;
        if max_iterations == 0 {
            return Ok((mixture, e, Ending::NoIterations));
        }
        for _ in 0..max_iterations {
            if self.out_of_time() {
                return Ok((mixture, e, Ending::TimeLimit));
            }
            let iteration = history.len();
            let started = Instant::now();
            let previous = e.total();
            let noise = 1e-9 * previous.abs().max(1.0);
            let step = e
                .semi_markov
                .as_ref()
                .expect("a semi-Markov library has a semi-Markov E-step");
            let next_mixture = self.semi_markov_m_step(
                &step.gamma,
                &step.transitions,
                mixture.promps.len(),
                iteration,
                Some(&mixture),
            )?;
            let next_e = self.e_step(&next_mixture)?;
            let objective = next_e.total();
            let current = mixture.promps.len();
            let same_size = next_mixture.promps.len() == current;
            let mut events = Vec::new();
            if !same_size {
                events.push(Event::ComponentsDropped {
                    from: current,
                    to: next_mixture.promps.len(),
                    dropped: next_mixture.dropped,
                    change: objective - previous,
                });
            } else if objective < previous - noise {
                events.push(Event::Stopped {
                    from: previous,
                    to: objective,
                });
                let record = super::iterate::record(iteration, &mixture, &e, started, events);
                progress(&record);
                history.push(record);
                return Ok((mixture, e, Ending::Stopped));
            }
            let stable = same_size
                && next_e.map == e.map
                && next_e.semi_markov.as_ref().map(|s| &s.labels)
                    == e.semi_markov.as_ref().map(|s| &s.labels);
            let small =
                (objective - previous).abs() <= settings.tolerance * previous.abs().max(1.0);
            let record = super::iterate::record(iteration, &next_mixture, &next_e, started, events);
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

    /// From a converged semi-Markov `(mixture, e)`: try every move (split, divide in time,
    /// remove a primitive; with the fine-shape likelihood also [`joins`]), each screened by
    /// [`SCREENING_ITERATIONS`] EM iterations; the best by [`Em::penalised`] then runs
    /// [`Em::semi_markov_iterate`] to the end and is taken if it raises the objective by more
    /// than EM's tolerance (relative); repeat until no move does. Deterministic: moves are
    /// tried in a fixed order and ties (to a relative 1e-9) keep the earlier one. The accepted
    /// move's iterations join `history`, its first record carrying [`Event::LibraryMove`].
    pub(crate) fn semi_markov_search(
        &self,
        mut mixture: Mixture,
        mut e: EStep,
        mut ending: Ending,
        history: &mut Vec<Iteration>,
        progress: &mut (dyn FnMut(&Iteration) + Send),
    ) -> Result<(Mixture, EStep, Ending)> {
        if self.params.em.max_iterations == 0 {
            return Ok((mixture, e, ending));
        }
        let cap = self.params.mixture.max_primitives.unwrap_or(usize::MAX);
        loop {
            if self.out_of_time() {
                return Ok((mixture, e, Ending::TimeLimit));
            }
            let current = self.penalised(&mixture, &e)?;
            let k = mixture.promps.len();
            let mut actions: Vec<LibraryMove> = Vec::new();
            if k < cap {
                actions.extend((0..k).map(LibraryMove::Split));
                for primitive in 0..k {
                    actions.extend(
                        DIVIDE_AT
                            .iter()
                            .map(|&percent| LibraryMove::Divide { primitive, percent }),
                    );
                }
            }
            if k > 1 {
                actions.extend((0..k).map(LibraryMove::Remove));
            }
            // Joins only where the objective judges them (`docs/experiments.md`, "Merge and
            // join moves": under the per-step likelihood a joined phase pays).
            if mixture.fine.is_some() {
                actions.extend(joins(&e, k));
            }
            // Every move is screened by a few iterations; the best one then runs to the end.
            type Candidate = (LibraryMove, f64, Mixture, EStep, Vec<Iteration>);
            let mut best: Option<Candidate> = None;
            for action in actions {
                if self.out_of_time() {
                    return Ok((mixture, e, Ending::TimeLimit));
                }
                let Some(start) = self.moved(&mixture, &e, action, history.len())? else {
                    continue;
                };
                let start_e = self.e_step(&start)?;
                let mut trial = Vec::new();
                let (m, e2, _) = self.semi_markov_iterate_at_most(
                    start,
                    start_e,
                    SCREENING_ITERATIONS,
                    &mut trial,
                    &mut |_| {},
                )?;
                let score = self.penalised(&m, &e2)?;
                // Moves that reach the same library (up to its labels) tie to round-off: the
                // earlier one is kept unless the later is better by more than that.
                if best
                    .as_ref()
                    .is_none_or(|b| score > b.1 + 1e-9 * b.1.abs().max(1.0))
                {
                    best = Some((action, score, m, e2, trial));
                }
            }
            let Some((action, _, m, e2, mut trial)) = best else {
                return Ok((mixture, e, ending));
            };
            let (m, e2, end) = self.semi_markov_iterate(m, e2, &mut trial, &mut |_| {})?;
            let score = self.penalised(&m, &e2)?;
            // A gain within EM's own convergence tolerance is no gain: EM stops that close to
            // a fixed point, and moves that only trade such gains (a divide the next M-step
            // undoes, say) would repeat without end.
            let tolerance = self.params.em.tolerance.max(1e-9);
            if score <= current + tolerance * current.abs().max(1.0) {
                return Ok((mixture, e, ending));
            }
            let first = history.len();
            for (i, mut record) in trial.into_iter().enumerate() {
                record.iteration = first + i;
                if i == 0 {
                    record.events.insert(
                        0,
                        Event::LibraryMove {
                            action,
                            from: k,
                            to: m.promps.len(),
                            gain: score - current,
                        },
                    );
                    record.note = Event::describe_all(&record.events);
                }
                progress(&record);
                history.push(record);
            }
            (mixture, e, ending) = (m, e2, end);
        }
    }

    /// The library after `action`, before EM: the M-step from the E-step's `γ` with the
    /// primitive's column zeroed (removal) or divided between two new labels by a weighted
    /// 2-means on its segments' projections (split; the transitions counted from the most
    /// probable labelled segmentations with the split primitive's segments relabelled).
    /// `None` when a split finds no two groups.
    fn moved(
        &self,
        mixture: &Mixture,
        e: &EStep,
        action: LibraryMove,
        iteration: usize,
    ) -> Result<Option<Mixture>> {
        let context = &self.context;
        let step = e
            .semi_markov
            .as_ref()
            .expect("a semi-Markov library has a semi-Markov E-step");
        let k_count = mixture.promps.len();
        let total = context.lengths.len();
        let width = k_count + 1;
        match action {
            LibraryMove::Remove(k) => {
                let mut gamma = step.gamma.clone();
                for g in 0..total {
                    gamma[g * k_count + k] = 0.0;
                }
                let mut counts = step.transitions.clone();
                for i in 0..width {
                    counts[i * width + k] = 0.0;
                    counts[k * width + i] = 0.0;
                }
                self.semi_markov_m_step(&gamma, &counts, k_count, iteration, Some(mixture))
                    .map(Some)
            }
            LibraryMove::Split(k) => {
                let active: Vec<usize> = (0..total)
                    .filter(|&g| step.gamma[g * k_count + k] > ALPHA_FLOOR)
                    .collect();
                if active.len() < 2 {
                    return Ok(None);
                }
                let weights: Vec<f64> = active
                    .iter()
                    .map(|&g| step.gamma[g * k_count + k])
                    .collect();
                let points = context.projection_rows(&active)?;
                let fit = KMeans::new(2)
                    .seed(self.params.seed.wrapping_add(iteration as u64))
                    .fit(points.as_ref(), Some(&weights))
                    .map_err(|source| Error::Mixture {
                        context: format!("splitting primitive {k}"),
                        source: Box::new(source),
                    })?;
                if !fit.labels.contains(&0) || !fit.labels.contains(&1) {
                    return Ok(None);
                }
                let labels = k_count + 1;
                let mut side = vec![0usize; total];
                let mut gamma = vec![0.0; total * labels];
                for g in 0..total {
                    gamma[g * labels..g * labels + k_count]
                        .copy_from_slice(&step.gamma[g * k_count..(g + 1) * k_count]);
                }
                for (i, &g) in active.iter().enumerate() {
                    if fit.labels[i] == 1 {
                        gamma[g * labels + k_count] = gamma[g * labels + k];
                        gamma[g * labels + k] = 0.0;
                        side[g] = 1;
                    }
                }
                let mut counts = Transitions::empty(labels);
                for (t, segments) in e.map.iter().enumerate() {
                    counts.add_sequence(segments.iter().zip(&step.labels[t]).map(
                        |(segment, &label)| {
                            if label == k && side[context.global(t, *segment)] == 1 {
                                k_count
                            } else {
                                label
                            }
                        },
                    ));
                }
                self.semi_markov_m_step(&gamma, &counts.counts, labels, iteration, Some(mixture))
                    .map(Some)
            }
            LibraryMove::Join { first, second } => {
                // The most probable labelled segmentations with every `first` segment and the
                // `second` one right after it made one `first` segment, then the M-step.
                let mut joined = false;
                let mut all = Vec::with_capacity(e.map.len());
                for (segments, labels) in e.map.iter().zip(&step.labels) {
                    let mut labelled: Vec<(Segment, usize)> = Vec::with_capacity(segments.len());
                    let mut i = 0;
                    while i < segments.len() {
                        if labels[i] == first && i + 1 < segments.len() && labels[i + 1] == second {
                            labelled.push((
                                Segment::new(segments[i].start, segments[i + 1].end),
                                first,
                            ));
                            joined = true;
                            i += 2;
                        } else {
                            labelled.push((segments[i], labels[i]));
                            i += 1;
                        }
                    }
                    all.push(labelled);
                }
                if !joined {
                    return Ok(None);
                }
                // A joined segment longer than the maximum span makes no segmentation: `None`.
                self.labelled_m_step(&all, k_count, iteration, Some(mixture))
            }
            LibraryMove::Divide { primitive, percent } => {
                // The most probable labelled segmentations with every `primitive` segment cut
                // at its candidate nearest to `percent` %, then the M-step on them.
                let mut divided = false;
                let mut all = Vec::with_capacity(e.map.len());
                for (t, segments) in e.map.iter().enumerate() {
                    let graph = &context.graphs[t];
                    let mut labelled = Vec::with_capacity(segments.len() + 1);
                    for (segment, &label) in segments.iter().zip(&step.labels[t]) {
                        let inside = segment.start + 1..segment.end;
                        if label != primitive || inside.is_empty() {
                            labelled.push((*segment, label));
                            continue;
                        }
                        let (first, last) = graph.rows(*segment);
                        let target =
                            first as f64 + f64::from(percent) / 100.0 * (last - first) as f64;
                        let middle = inside
                            .min_by(|&a, &b| {
                                let da = (graph.cuts().point(a) as f64 - target).abs();
                                let db = (graph.cuts().point(b) as f64 - target).abs();
                                da.total_cmp(&db)
                            })
                            .expect("a segment with interior candidates");
                        labelled.push((Segment::new(segment.start, middle), primitive));
                        labelled.push((Segment::new(middle, segment.end), k_count));
                        divided = true;
                    }
                    all.push(labelled);
                }
                if !divided {
                    return Ok(None);
                }
                // Both parts of a segment are segments of its graph.
                let moved = self.labelled_m_step(&all, k_count + 1, iteration, Some(mixture))?;
                Ok(Some(moved.expect("a part of a segment is a segment")))
            }
        }
    }

    /// The semi-Markov M-step on labelled segmentations (one list of `(segment, label)` per
    /// trajectory, labels below `labels`): `γ` one-hot on them and the transitions counted
    /// from their label sequences. `None` when a segment is not one of its trajectory's
    /// graph (longer than the maximum span).
    pub(crate) fn labelled_m_step(
        &self,
        labelled: &[Vec<(Segment, usize)>],
        labels: usize,
        iteration: usize,
        previous: Option<&Mixture>,
    ) -> Result<Option<Mixture>> {
        let context = &self.context;
        let mut gamma = vec![0.0; context.lengths.len() * labels];
        let mut counts = Transitions::empty(labels);
        for (t, segments) in labelled.iter().enumerate() {
            for &(segment, label) in segments {
                let Some(index) = context.graphs[t].index(segment) else {
                    return Ok(None);
                };
                gamma[(context.offsets[t] + index) * labels + label] += 1.0;
            }
            counts.add_sequence(segments.iter().map(|&(_, label)| label));
        }
        self.semi_markov_m_step(&gamma, &counts.counts, labels, iteration, previous)
            .map(Some)
    }
}

/// The [`LibraryMove::Join`]s worth screening in `e`'s most probable labelled segmentations:
/// every pair `(a, b)` where `b` follows at least half of `a`'s segments (`a = b` included: a
/// phase cut in two runs of one primitive), in the order of `a` then `b`.
fn joins(e: &EStep, k_count: usize) -> Vec<LibraryMove> {
    let Some(step) = e.semi_markov.as_ref() else {
        return Vec::new();
    };
    let mut occurrences = vec![0usize; k_count];
    let mut followed = vec![0usize; k_count * k_count];
    for labels in &step.labels {
        for (i, &a) in labels.iter().enumerate() {
            occurrences[a] += 1;
            if let Some(&b) = labels.get(i + 1) {
                followed[a * k_count + b] += 1;
            }
        }
    }
    let mut moves = Vec::new();
    for first in 0..k_count {
        for second in 0..k_count {
            let count = followed[first * k_count + second];
            if count > 0 && 2 * count >= occurrences[first] {
                moves.push(LibraryMove::Join { first, second });
            }
        }
    }
    moves
}
