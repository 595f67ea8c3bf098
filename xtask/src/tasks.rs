//! What every task of `cargo xtask` runs on and how one fit is scored: the task table (the
//! built-in generators, then the real data), each task's trajectories with candidate cuts, the
//! boundary tolerance and the scores of a fit against the ground truth. `reproduce`, `score`
//! and `sweep` import from here (and from `sensitivity` and `seeds`), never from each other.

use datasets::Task;
use eval::metrics;
use probs::{Params, Trajectory};
use segment_graph::Cuts;
use std::path::Path;

/// Boundary tolerance (rows) of the ground-truth scores.
pub(crate) const TOLERANCE: usize = 3;

/// The tasks with ground truth: (task, heuristic, add the true boundaries to the candidates).
/// Real data that cannot be loaded is reported on stderr and left out.
pub(crate) fn truth_tasks(data_dir: Option<&Path>) -> Vec<(Task, &'static str, bool)> {
    let (tasks, missing) = tasks(data_dir, false);
    for m in missing {
        crate::progress::say(format!("not run: {m}"));
    }
    tasks
}

/// A seeded generator of a built-in task.
pub(crate) type Generator = fn(u64) -> Task;

/// The built-in tasks, in the order of [`tasks`]: generator, heuristic and the name of the
/// task the generator makes. The evaluation uses seed 1.
pub(crate) const BUILT_IN: [(Generator, &str, &str); 3] = [
    (datasets::writing, "curvature", "writing"),
    (
        datasets::chair_assembly,
        "velocity-extrema",
        "chair_assembly",
    ),
    (
        datasets::table_tennis,
        "low-velocity:threshold=0.03,at=edges",
        "table_tennis",
    ),
];

/// The generators with an exact answer (their demonstrations carry their candidate cuts), as
/// `score --synthetic` runs them: generator and the name of the task it makes.
pub(crate) const EXACT: [(Generator, &str); 3] = [
    (datasets::unordered_primitives, "unordered_primitives"),
    (datasets::ordered_phases, "ordered_phases"),
    (datasets::swings_with_waits, "swings_with_waits"),
];

/// Every task of the evaluation: the built-in ones, then the real data under `data_dir`
/// (with ground truth first; `fda` when `with_fda`), and a line for each that is missing.
pub(crate) fn tasks(
    data_dir: Option<&Path>,
    with_fda: bool,
) -> (Vec<(Task, &'static str, bool)>, Vec<String>) {
    let mut tasks: Vec<(Task, &'static str, bool)> = BUILT_IN
        .iter()
        .map(|&(generate, heuristic, _)| (generate(1), heuristic, false))
        .collect();
    let mut missing = Vec::new();
    let Some(dir) = data_dir else {
        missing.push(
            "no data directory: pass --data-dir or place the data in ../shared/datasets".into(),
        );
        return (tasks, missing);
    };
    match datasets::real_letter_words(&dir.join("character_trajectories"), 1) {
        Ok(task) => tasks.push((task, "curvature", true)),
        Err(e) => missing.push(format!("character_trajectories: {e}")),
    }
    match datasets::mocap6(&dir.join("mocap6")) {
        Ok(task) => tasks.push((task, "velocity-extrema", false)),
        Err(e) => missing.push(format!("mocap6: {e}")),
    }
    if with_fda {
        match datasets::fda(&dir.join("fda_handwriting")) {
            Ok(task) => tasks.push((task, "curvature", false)),
            Err(e) => missing.push(format!("fda_handwriting: {e}")),
        }
    }
    (tasks, missing)
}

/// The true cuts of every demonstration snapped to the nearest candidate within the
/// tolerance of the cut's window (its pause or wait, or the cut itself), true cuts without one
/// (or snapping to the previous one's candidate) dropped; and, where every demonstration has
/// them, its segments' true labels, renamed `0..K` in the order they first appear (a dropped
/// true cut joins its two segments under the first one's label).
pub(crate) fn snapped_truth(
    task: &Task,
    cuts: &[segment_graph::Cuts],
) -> (Vec<Vec<usize>>, Option<Vec<Vec<usize>>>) {
    let mut names: Vec<usize> = Vec::new();
    let mut name = |label: usize| {
        names.iter().position(|&n| n == label).unwrap_or_else(|| {
            names.push(label);
            names.len() - 1
        })
    };
    let mut all_cuts = Vec::new();
    let mut all_labels = Some(Vec::new());
    for (d, c) in task.demonstrations.iter().zip(cuts) {
        let centres = d.true_cuts.clone().unwrap_or_default();
        let windows = d.true_windows().unwrap_or_default();
        let true_labels = d
            .segment_labels
            .as_ref()
            .filter(|l| l.len() == centres.len() + 1);
        let mut labels = true_labels.map(|l| vec![name(l[0])]);
        let mut kept: Vec<usize> = Vec::new();
        for (i, (&t, &(first, last))) in centres.iter().zip(&windows).enumerate() {
            let snapped = c
                .interior()
                .iter()
                .copied()
                .filter(|&x| eval::metrics::window_distance((first, last), x) <= TOLERANCE)
                .min_by_key(|&x| x.abs_diff(t));
            if let Some(x) = snapped
                && kept.last().is_none_or(|&previous| x > previous)
            {
                kept.push(x);
                if let (Some(labels), Some(true_labels)) = (labels.as_mut(), true_labels) {
                    labels.push(name(true_labels[i + 1]));
                }
            }
        }
        all_cuts.push(kept);
        match (all_labels.as_mut(), labels) {
            (Some(all), Some(labels)) => all.push(labels),
            _ => all_labels = None,
        }
    }
    (all_cuts, all_labels)
}

/// ProbS with `params` and `iterations` EM iterations, started from the task's true
/// segmentation ([`snapped_truth`]); with the semi-Markov model and true labels from the
/// truth's own classes ([`Params::fit_from_labelled`], no G-means in between): with 0
/// iterations, the objective of the truth.
pub(crate) fn fit_from_truth(
    task: &Task,
    trajectories: &[probs::Trajectory],
    cuts: &[segment_graph::Cuts],
    params: &Params,
    iterations: usize,
) -> Result<probs::Fit, String> {
    let stage = crate::progress::Stage::new(if iterations == 0 {
        format!("{}: the true segmentation under the objective", task.name)
    } else {
        format!("{}: EM from the true segmentation", task.name)
    });
    let params = params.clone().max_iterations(iterations);
    let mut run = probs::progress::FitProgress::new(&params, true);
    let mut progress = |record: &probs::Iteration| {
        run.update(record);
        stage.report(
            Some(run.fraction(record.iteration, iterations)),
            format!(
                "{}, iteration {}, {} primitives",
                run.describe(),
                record.iteration,
                record.primitives
            ),
        );
    };
    let (initial, labels) = snapped_truth(task, cuts);
    match labels {
        Some(labels) if params.model == probs::SegmentModel::SemiMarkov => params
            .fit_from_labelled_with_progress(trajectories, cuts, &initial, &labels, &mut progress),
        _ => params.fit_from_with_progress(trajectories, cuts, &initial, &mut progress),
    }
    .map_err(|e| format!("{}: from the truth: {e}", task.name))
}

/// A task's demonstrations as trajectories, with candidate cuts: the demonstration's own
/// (`candidate_cuts`) where it has them, otherwise from `heuristic` (one spec, or several
/// joined by `+`, e.g. `curvature+velocity-extrema:kind=minima`); plus the true boundaries
/// when `add_truth`.
pub(crate) fn prepare(
    task: &Task,
    heuristic: &str,
    add_truth: bool,
) -> Result<(Vec<Trajectory>, Vec<Cuts>), String> {
    let trajectories = task.trajectories();
    let specs = heuristic
        .split('+')
        .map(|spec| {
            spec.trim()
                .parse::<heuristics::Heuristic>()
                .map_err(|e| format!("{spec}: {e}"))
        })
        .collect::<Result<Vec<_>, _>>()?;
    let finder = heuristics::Candidates::new(specs);
    let mut cuts = Vec::with_capacity(trajectories.len());
    for (t, demo) in trajectories.iter().zip(&task.demonstrations) {
        let mut c = match &demo.candidate_cuts {
            Some(known) => Cuts::new(t.len(), known.clone()).map_err(|e| e.to_string()),
            None => finder
                .find(t.data.as_ref(), t.dt)
                .map_err(|e| e.to_string()),
        }
        .map_err(|e| format!("{}: {e}", t.name))?;
        if add_truth && let Some(truth) = &demo.true_cuts {
            c = heuristics::merge_cuts(&c, truth).map_err(|e| format!("{}: {e}", t.name))?;
        }
        cuts.push(c);
    }
    Ok((trajectories, cuts))
}

/// Boundary scores of `cuts` (one list per demonstration) against the task's true boundaries
/// (the windows of [`datasets::Demonstration::true_windows`]; none for a demonstration
/// without truth), the demonstrations laid end to end.
pub(crate) fn boundary_scores<'a>(
    task: &Task,
    cuts: impl IntoIterator<Item = &'a Vec<usize>>,
) -> metrics::BoundaryScores {
    let (mut truth, mut estimate, mut offset) = (Vec::new(), Vec::new(), 0);
    for (demo, demo_cuts) in task.demonstrations.iter().zip(cuts) {
        truth.extend(
            demo.true_windows()
                .unwrap_or_default()
                .iter()
                .map(|&(first, last)| (first + offset, last + offset)),
        );
        estimate.extend(demo_cuts.iter().map(|c| c + offset));
        // A gap wider than the tolerance keeps cuts of different trajectories from matching.
        offset += demo.trajectory.data.nrows() + 10 * TOLERANCE;
    }
    metrics::boundary_scores_in_windows(&truth, &estimate, TOLERANCE)
}

/// Fraction of true boundaries (or their windows) with a candidate within the tolerance.
pub(crate) fn candidate_recall(task: &Task, cuts: &[segment_graph::Cuts]) -> Option<f64> {
    let mut found = 0usize;
    let mut total = 0usize;
    for (demo, c) in task.demonstrations.iter().zip(cuts) {
        for (first, last) in demo.true_windows()? {
            total += 1;
            if c.interior()
                .iter()
                .any(|&x| eval::metrics::window_distance((first, last), x) <= TOLERANCE)
            {
                found += 1;
            }
        }
    }
    (total > 0).then(|| found as f64 / total as f64)
}

/// The mean number of true cuts per demonstration.
pub(crate) fn mean_true_cuts(task: &Task) -> f64 {
    task.demonstrations
        .iter()
        .map(|d| d.true_cuts.as_ref().map_or(0, Vec::len))
        .sum::<usize>() as f64
        / task.demonstrations.len() as f64
}

/// Largest constant shift, in candidate positions, that [`shifted_boundary_scores`] tries.
pub(crate) const MAX_SHIFT: usize = 2;

/// Boundary scores of `cuts` (one list per demonstration, each cut one of its `candidates`)
/// after the best constant shift along the candidates, `|shift| ≤` [`MAX_SHIFT`]
/// (`metrics::best_shift_boundary_scores`): issue 18 accepts a consistent shift of the writing
/// task's joins, where a letter's lead-in or exit stroke can go to either letter. `None` when
/// a demonstration has no truth or a cut is not a candidate.
pub(crate) fn shifted_boundary_scores(
    task: &Task,
    cuts: &[Vec<usize>],
    candidates: &[Vec<usize>],
) -> Option<metrics::ShiftedBoundaryScores> {
    let truth: Vec<Vec<(usize, usize)>> = task
        .demonstrations
        .iter()
        .map(|d| d.true_windows())
        .collect::<Option<_>>()?;
    metrics::best_shift_boundary_scores(&truth, cuts, candidates, TOLERANCE, MAX_SHIFT).ok()
}

/// [`shifted_boundary_scores`] of a fit's cuts along its candidates.
pub(crate) fn shifted_scores_of(
    task: &Task,
    fit: &probs::Fit,
) -> Option<metrics::ShiftedBoundaryScores> {
    let estimate: Vec<Vec<usize>> = fit
        .probs
        .segmentations
        .iter()
        .map(|s| s.cuts.clone())
        .collect();
    shifted_boundary_scores(task, &estimate, &fit.candidates)
}

/// ProbS's scores on one task with one set of settings.
#[derive(Clone)]
pub(crate) struct Cell {
    pub f1: f64,
    pub precision: f64,
    pub recall: f64,
    pub cuts: f64,
    pub primitives: usize,
    pub bits_ratio: f64,
    pub log_likelihood: f64,
    /// The objective the run maximised (`Fit::objective`), which compares answers.
    pub objective: f64,
    pub seconds: f64,
    /// Per-sample label NMI against the truth, where the task labels every sample.
    pub nmi: Option<f64>,
    /// Per-sample Hungarian Hamming distance against the truth, where the task labels every
    /// sample.
    pub hamming: Option<f64>,
    /// The lowest Hamming distance a labelling with as many labels as the answer's could
    /// reach ([`metrics::hamming_floor`]), where the task labels every sample.
    pub hamming_floor: Option<f64>,
    /// Boundary F1 after the best constant shift along the candidates and that shift
    /// ([`shifted_boundary_scores`]), where the task has true boundaries.
    pub shifted: Option<(f64, isize)>,
}

/// Fits ProbS with `params` and scores it against the task's true cuts.
pub(crate) fn score(
    task: &Task,
    trajectories: &[Trajectory],
    cuts: &[Cuts],
    params: &Params,
) -> Result<Cell, String> {
    let stage = crate::progress::Stage::new(format!("{}: ProbS fit", task.name));
    let fit = params
        .fit_with_progress(
            trajectories,
            cuts,
            &mut crate::progress::fit_reporter(&stage, params),
        )
        .map_err(|e| e.to_string())?;
    let seconds = stage.seconds();
    drop(stage);
    if std::env::var_os("XTASK_HISTORY").is_some() {
        eprintln!("kept start {:?}", fit.start);
        for it in &fit.history {
            eprintln!(
                "  it {:>2}: log p {:.5e}  K {:>2}  cuts {:.2}  {}",
                it.iteration,
                it.log_likelihood,
                it.primitives,
                it.active_cuts.iter().sum::<usize>() as f64 / it.active_cuts.len() as f64,
                it.note.as_deref().unwrap_or("")
            );
        }
    }
    Ok(cell(task, &fit, seconds))
}

/// The scores of a fit that took `seconds` against the task's true cuts.
pub(crate) fn cell(task: &Task, fit: &probs::Fit, seconds: f64) -> Cell {
    let boundary = boundary_scores(task, fit.probs.segmentations.iter().map(|s| &s.cuts));
    let bits = |m: &probs::Model| {
        m.segmentations
            .iter()
            .map(|s| probs::encoding_bits(s.segments.len(), m.library.len()))
            .sum::<f64>()
    };
    let labels = label_scores(task, fit).ok();
    Cell {
        f1: boundary.f1,
        precision: boundary.precision,
        recall: boundary.recall,
        cuts: fit.probs.mean_cuts(),
        primitives: fit.probs.library.len(),
        bits_ratio: bits(&fit.probs) / bits(&fit.baseline).max(1.0),
        log_likelihood: fit.probs.log_likelihood(),
        objective: fit.objective,
        seconds,
        nmi: labels.map(|(nmi, _, _)| nmi),
        hamming: labels.map(|(_, hamming, _)| hamming),
        hamming_floor: labels.map(|(_, _, floor)| floor),
        shifted: shifted_scores_of(task, fit).map(|s| (s.scores.f1, s.shift)),
    }
}

/// The primitive of every row of a trajectory of `len` rows under its segmentation: segment
/// `start ..= end` gives its primitive to rows `start .. end` (`end` is the next segment's
/// start), the last segment also to its last row. Rows no segment covers get `usize::MAX`.
pub(crate) fn sample_primitives(
    segmentation: &probs::TrajectorySegmentation,
    len: usize,
) -> Vec<usize> {
    let mut labels = vec![usize::MAX; len];
    let last = segmentation.segments.len().saturating_sub(1);
    for (index, segment) in segmentation.segments.iter().enumerate() {
        let end = if index == last {
            segment.end + 1
        } else {
            segment.end
        };
        for label in &mut labels[segment.start.min(len)..end.min(len)] {
            *label = segment.primitive;
        }
    }
    labels
}

/// Per-sample label agreement of a fit with the task's truth, the demonstrations pooled:
/// (normalised mutual information, Hungarian-matched Hamming distance, and the least Hamming
/// distance any labelling with as many distinct labels could reach, [`metrics::hamming_floor`]).
pub(crate) fn label_scores(task: &Task, fit: &probs::Fit) -> Result<(f64, f64, f64), String> {
    let (mut truth, mut estimate) = (Vec::new(), Vec::new());
    for (demo, segmentation) in task.demonstrations.iter().zip(&fit.probs.segmentations) {
        let labels = demo
            .sample_labels()
            .ok_or_else(|| format!("{}: no per-sample truth", demo.trajectory.name))?;
        estimate.extend(sample_primitives(segmentation, labels.len()));
        truth.extend(labels);
    }
    let nmi =
        metrics::normalized_mutual_information(&truth, &estimate).map_err(|e| e.to_string())?;
    let hamming = metrics::hamming_distance(&truth, &estimate).map_err(|e| e.to_string())?;
    let distinct = estimate
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    let floor = metrics::hamming_floor(&truth, distinct).map_err(|e| e.to_string())?;
    Ok((nmi, hamming, floor))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sample_primitives_expand_segments_sharing_their_boundary_rows() {
        let segment = |start, end, primitive| probs::AssignedSegment {
            start,
            end,
            primitive,
        };
        let segmentation = probs::TrajectorySegmentation {
            cuts: vec![2, 5],
            segments: vec![segment(0, 2, 1), segment(2, 5, 0), segment(5, 7, 1)],
            log_likelihood: 0.0,
        };
        assert_eq!(
            sample_primitives(&segmentation, 8),
            vec![1, 1, 0, 0, 0, 1, 1, 1]
        );
        // Rows no segment covers are marked.
        assert_eq!(sample_primitives(&segmentation, 9)[8], usize::MAX);
    }

    #[test]
    fn exact_generators_bring_their_candidates_to_prepare() {
        for (generate, name) in EXACT {
            let task = generate(1);
            assert_eq!(task.name, name);
            let (_, cuts) = prepare(&task, "curvature", false).unwrap();
            for (c, demo) in cuts.iter().zip(&task.demonstrations) {
                assert_eq!(Some(c.interior()), demo.candidate_cuts.as_deref());
            }
        }
    }

    #[test]
    fn a_consistent_shift_of_the_joins_is_undone() {
        let task = datasets::writing(1);
        let (_, cuts) = prepare(&task, "curvature", false).unwrap();
        let (truth, labels) = snapped_truth(&task, &cuts);
        // One label per snapped segment, named 0..K in the order they appear.
        let labels = labels.expect("writing labels its letters");
        let mut seen = 0;
        for (cuts, labels) in truth.iter().zip(&labels) {
            assert_eq!(labels.len(), cuts.len() + 1);
            for &label in labels {
                assert!(label <= seen, "label {label} after {seen} names");
                seen = seen.max(label + 1);
            }
        }
        let candidates: Vec<Vec<usize>> = cuts.iter().map(|c| c.interior().to_vec()).collect();
        let strict = shifted_boundary_scores(&task, &truth, &candidates).unwrap();
        assert_eq!((strict.scores.f1, strict.shift), (1.0, 0));
        // Every join one candidate later (where there is a later one).
        let late: Vec<Vec<usize>> = truth
            .iter()
            .zip(&candidates)
            .map(|(t, c)| {
                t.iter()
                    .map(|x| {
                        let i = c.binary_search(x).unwrap();
                        c[(i + 1).min(c.len() - 1)]
                    })
                    .collect()
            })
            .collect();
        let moved = boundary_scores(&task, &late);
        let undone = shifted_boundary_scores(&task, &late, &candidates).unwrap();
        assert!(moved.f1 < 0.9, "strict F1 of the late joins {}", moved.f1);
        assert_eq!(undone.shift, -1);
        assert!(undone.scores.f1 > moved.f1 && undone.scores.f1 >= 0.95);
    }

    #[test]
    fn built_in_generators_make_the_tasks_they_are_named_for() {
        for (generate, _, name) in BUILT_IN {
            assert_eq!(generate(1).name, name);
        }
    }
}
