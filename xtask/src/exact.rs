//! The generators with an exact answer ([`EXACT`]): one draw scored against its truth
//! ([`ExactDraw`]), printed by `cargo xtask score --synthetic` and tabulated in the REPORT's
//! section "Generators with exact answers" with issue 18's goals (boundary F1 ≥ 0.99, the true
//! number of primitives, consistent labels, and the defaults' answer at least the objective of
//! EM started from the truth).

use crate::progress::say;
use crate::tasks::{EXACT, Generator, cell, fit_from_truth, label_scores, prepare};
use probs::Params;
use std::fmt::Write as _;
use std::time::Instant;

/// Label NMI at or above which the labels of a draw count as consistent with the truth.
pub(crate) const CONSISTENT_NMI: f64 = 0.99;

/// One draw of a generator with an exact answer, fitted with one set of settings.
pub(crate) struct ExactDraw {
    pub(crate) f1: f64,
    pub(crate) cuts: f64,
    pub(crate) true_cuts: f64,
    pub(crate) primitives: usize,
    pub(crate) true_primitives: usize,
    pub(crate) nmi: f64,
    pub(crate) hamming: f64,
    pub(crate) log_likelihood: f64,
    pub(crate) seconds: f64,
    /// The objective of the answer (`Fit::objective`).
    pub(crate) answer: f64,
    /// With the oracle: the objective of the true segmentation (no EM) and of EM from it.
    pub(crate) truth: Option<(f64, f64)>,
    /// With the oracle: whether the answer's most probable labelled segmentations are those
    /// of EM from the truth (labels up to renaming).
    pub(crate) same_as_truth: Option<bool>,
}

/// Whether two fits' most probable labelled segmentations are the same: the same cuts in
/// every trajectory, and labels that one renaming maps onto each other.
pub(crate) fn same_labelled(
    a: &[probs::TrajectorySegmentation],
    b: &[probs::TrajectorySegmentation],
) -> bool {
    let mut renaming = std::collections::BTreeMap::new();
    let mut used = std::collections::BTreeMap::new();
    a.len() == b.len()
        && a.iter().zip(b).all(|(x, y)| {
            x.cuts == y.cuts
                && x.segments.len() == y.segments.len()
                && x.segments.iter().zip(&y.segments).all(|(s, t)| {
                    *renaming.entry(s.primitive).or_insert(t.primitive) == t.primitive
                        && *used.entry(t.primitive).or_insert(s.primitive) == s.primitive
                })
        })
}

impl ExactDraw {
    /// Draws `generate(seed)`, fits it with `params` and scores the answer; with `oracle`
    /// also the true segmentation and EM started from it.
    pub(crate) fn new(
        generate: Generator,
        name: &str,
        seed: u64,
        params: &Params,
        oracle: bool,
    ) -> Result<Self, String> {
        let task = generate(seed);
        let (trajectories, cuts) = prepare(&task, "curvature", false)?;
        let started = Instant::now();
        let fit = params
            .fit(&trajectories, &cuts)
            .map_err(|e| format!("{name} seed {seed}: {e}"))?;
        let scores = cell(&task, &fit, started.elapsed().as_secs_f64());
        // `cell` scored the labels already; only a failure is scored again, for its message.
        let (nmi, hamming) = scores.nmi.zip(scores.hamming).map_or_else(
            || label_scores(&task, &fit).map(|(nmi, hamming, _)| (nmi, hamming)),
            Ok,
        )?;
        let true_cuts = crate::tasks::mean_true_cuts(&task);
        let (truth, same_as_truth) = if oracle {
            let before = fit_from_truth(&task, &trajectories, &cuts, params, 0)?;
            let after = fit_from_truth(
                &task,
                &trajectories,
                &cuts,
                params,
                params.em.max_iterations,
            )?;
            (
                Some((before.objective, after.objective)),
                Some(same_labelled(
                    &fit.probs.segmentations,
                    &after.probs.segmentations,
                )),
            )
        } else {
            (None, None)
        };
        Ok(Self {
            f1: scores.f1,
            cuts: scores.cuts,
            true_cuts,
            primitives: scores.primitives,
            true_primitives: true_primitives(&task),
            nmi,
            hamming,
            log_likelihood: scores.log_likelihood,
            seconds: scores.seconds,
            answer: fit.objective,
            truth,
            same_as_truth,
        })
    }

    /// Whether the answer's objective reaches that of EM from the truth (`None` without the
    /// oracle).
    pub(crate) fn reaches(&self) -> Option<bool> {
        self.truth
            .map(|(_, em)| crate::objectives::at_least(self.answer, em))
    }

    /// Whether the answer scores no higher than what the truth reaches (the true segmentation
    /// or EM from it), to rounding, or is EM from the truth's labelled segmentation (then it is
    /// the truth, with a library EM from the truth did not reach) (`None` without the oracle).
    pub(crate) fn truth_highest(&self) -> Option<bool> {
        let same = self.same_as_truth == Some(true);
        self.truth
            .map(|(truth, em)| same || crate::objectives::at_least(truth.max(em), self.answer))
    }

    /// Whether the draw meets issue 18's goal: boundary F1 ≥ 0.99, the true number of
    /// primitives and consistent labels.
    pub(crate) fn exact(&self) -> bool {
        self.f1 >= 0.99 && self.primitives == self.true_primitives && self.nmi >= CONSISTENT_NMI
    }
}

/// Number of distinct true segment labels in the task.
pub(crate) fn true_primitives(task: &datasets::Task) -> usize {
    let labels: std::collections::BTreeSet<usize> = task
        .demonstrations
        .iter()
        .flat_map(|d| d.segment_labels.iter().flatten().copied())
        .collect();
    labels.len()
}

/// Per generator: the draws meeting the goal, and those whose answer reaches EM from the
/// truth, out of all draws; `option` names the setting the draws were fitted with when it is
/// not the run's (`None`: the run's settings).
pub(crate) struct ExactSummary {
    pub(crate) option: Option<&'static str>,
    pub(crate) rows: Vec<(&'static str, usize, usize, usize)>,
}

/// The REPORT's section on the generators with exact answers: every generator drawn with
/// seeds `1..=seeds`, fitted with `params`, with the truth under the objective. `option`
/// names what `params` changes from the run's settings (a section of its own, after the
/// defaults' one).
pub(crate) fn section(
    params: &Params,
    seeds: u64,
    option: Option<&'static str>,
) -> Result<(String, ExactSummary), String> {
    let drawn = if seeds == 1 {
        "generator seed 1".to_string()
    } else {
        format!("generator seeds 1–{seeds}")
    };
    let mut text = match option {
        None => format!(
            "## Generators with exact answers\n\nSynthetic tasks whose true segmentation and labels are known exactly, each with its own candidate cuts (the true cuts plus 1–2 random false cuts inside every true segment, so boundary F1 1 is reachable), drawn with {drawn} and fitted with the run's settings. Goal (issue 18): boundary F1 ≥ 0.99, the true number of primitives and consistent labels (label NMI ≥ {CONSISTENT_NMI}) on every draw, and under the objective the truth (EM started from it) scores at least as high as the answer, which reaches it. An answer whose labelled segmentation is that of EM from the truth counts as the truth whatever their libraries score: it is the same segmentation with a library EM from the truth did not reach.\n\n"
        ),
        Some(option) => format!(
            "## Generators with exact answers, with `{option}`\n\nThe same draws fitted with the run's settings and `{option}` (an option, not the defaults), under that option's objective; the same goal.\n\n"
        ),
    };
    text.push_str("| generator | seed | boundary F1 | cuts (truth) | K (truth) | label NMI | truth | EM from the truth | answer | answer reaches EM from the truth | truth highest |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
    let mut summary = ExactSummary {
        option,
        rows: Vec::new(),
    };
    for (generate, name) in EXACT {
        let (mut exact, mut reached) = (0, 0);
        for seed in 1..=seeds {
            say(format!(
                "generators with exact answers{}: {name}, seed {seed}",
                option.map_or(String::new(), |o| format!(", {o}"))
            ));
            let draw = ExactDraw::new(generate, name, seed, params, true)?;
            let (truth, em) = draw.truth.expect("drawn with the oracle");
            let yes = |b: Option<bool>| if b == Some(true) { "yes" } else { "**no**" };
            let _ = writeln!(
                text,
                "| {name} | {seed} | {:.3} | {:.2} ({:.2}) | {} ({}) | {:.3} | {truth:.4e} | {em:.4e} | {:.4e} | {} | {} |",
                draw.f1,
                draw.cuts,
                draw.true_cuts,
                draw.primitives,
                draw.true_primitives,
                draw.nmi,
                draw.answer,
                yes(draw.reaches()),
                yes(draw.truth_highest()),
            );
            exact += usize::from(draw.exact());
            reached += usize::from(draw.reaches() == Some(true));
        }
        summary.rows.push((name, exact, reached, seeds as usize));
    }
    text.push('\n');
    Ok((text, summary))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A segmentation of one trajectory from its segments `(start, end, primitive)`.
    fn labelled(segments: &[(usize, usize, usize)]) -> probs::TrajectorySegmentation {
        probs::TrajectorySegmentation {
            cuts: segments[1..].iter().map(|s| s.0).collect(),
            segments: segments
                .iter()
                .map(|&(start, end, primitive)| probs::AssignedSegment {
                    start,
                    end,
                    primitive,
                })
                .collect(),
            log_likelihood: 0.0,
        }
    }

    #[test]
    fn the_same_labelled_segmentation_is_the_same_up_to_renaming_only() {
        let a = [
            labelled(&[(0, 5, 0), (5, 9, 1)]),
            labelled(&[(0, 3, 1), (3, 9, 2)]),
        ];
        // The labels renamed 0 → 2, 1 → 0, 2 → 1.
        let renamed = [
            labelled(&[(0, 5, 2), (5, 9, 0)]),
            labelled(&[(0, 3, 0), (3, 9, 1)]),
        ];
        assert!(same_labelled(&a, &renamed));
        // Two labels of `a` made one: no renaming maps one onto the other, either way.
        let merged = [
            labelled(&[(0, 5, 0), (5, 9, 1)]),
            labelled(&[(0, 3, 1), (3, 9, 1)]),
        ];
        assert!(!same_labelled(&a, &merged));
        assert!(!same_labelled(&merged, &a));
        // Another cut.
        let moved = [
            labelled(&[(0, 5, 0), (5, 9, 1)]),
            labelled(&[(0, 4, 1), (4, 9, 2)]),
        ];
        assert!(!same_labelled(&a, &moved));
        assert!(!same_labelled(&a, &a[..1]));
    }

    #[test]
    fn true_primitives_count_distinct_labels() {
        assert_eq!(true_primitives(&datasets::swings_with_waits(1)), 3);
        assert_eq!(true_primitives(&datasets::ordered_phases(1)), 4);
    }
}
