//! Applying a learned library to held-out demonstrations of a built-in task (`Library::
//! predict`): the boundary F1 stays within 0.05 of the fit's own; and online recognition
//! (`Library::recognize_samples`) names the running primitive soon after each true boundary.
//! Run with `--nocapture` to see the figures (`docs/applying.md` records them), and
//! `--ignored` for the slower swings task.

use datasets::Task;
use eval::metrics::{boundary_scores_in_windows, label_matching};
use probs::{Params, Trajectory};
use segment_graph::Cuts;

/// The demonstrations `range` of `task` with the generator's candidate cuts, or for a task
/// without them the cuts of `heuristic` with the true cuts added (as the REPORT does for the
/// real letters: recognition is measured at the true boundaries).
fn part(
    task: &Task,
    range: std::ops::Range<usize>,
    heuristic: Option<&str>,
) -> (Vec<Trajectory>, Vec<Cuts>) {
    task.demonstrations[range]
        .iter()
        .map(|d| {
            let cuts = match (&d.candidate_cuts, heuristic) {
                (Some(known), _) => Cuts::new(d.trajectory.len(), known.clone()).unwrap(),
                (None, Some(spec)) => {
                    let finder = heuristics::Candidates::new(vec![spec.parse().unwrap()]);
                    let found = finder
                        .find(d.trajectory.data.as_ref(), d.trajectory.dt)
                        .unwrap();
                    heuristics::merge_cuts(&found, d.true_cuts.as_ref().unwrap()).unwrap()
                }
                (None, None) => panic!("{}: no candidate cuts", d.trajectory.name),
            };
            (d.trajectory.clone(), cuts)
        })
        .unzip()
}

/// Pooled boundary F1 (±3 rows, pauses as windows) of `found` cuts against the truth of the
/// demonstrations `range`.
fn f1(task: &Task, range: std::ops::Range<usize>, found: &[Vec<usize>]) -> f64 {
    let (mut tp, mut estimated, mut truth) = (0.0, 0, 0);
    for (demo, cuts) in task.demonstrations[range].iter().zip(found) {
        let windows = demo.true_windows().unwrap();
        let scores = boundary_scores_in_windows(&windows, cuts, 3);
        tp += scores.recall * windows.len() as f64;
        estimated += cuts.len();
        truth += windows.len();
    }
    let (precision, recall) = (tp / estimated.max(1) as f64, tp / truth.max(1) as f64);
    if precision + recall == 0.0 {
        0.0
    } else {
        2.0 * precision * recall / (precision + recall)
    }
}

/// Per-row labels of labelled segments over `rows` rows.
fn row_labels(segments: &[probs::AssignedSegment], rows: usize) -> Vec<usize> {
    let mut labels = vec![0; rows];
    for s in segments {
        labels[s.start..=s.end].fill(s.primitive);
    }
    labels
}

/// Fits on the first half, predicts the second; returns (F1 fit, F1 held-out, delays): for
/// every true boundary of the held-out demonstrations, the samples after it until the
/// recognised running primitive (the most probable one) is the true one's (matched to the
/// library's labels on the training data), `None` if not within the next true segment.
fn held_out(task: &Task, heuristic: Option<&str>) -> (f64, f64, Vec<Option<usize>>) {
    let count = task.demonstrations.len();
    let half = count / 2;
    let (train, train_cuts) = part(task, 0..half, heuristic);
    let (test, test_cuts) = part(task, half..count, heuristic);
    let fit = Params::default().fit(&train, &train_cuts).unwrap();
    let library = &fit.probs.library;
    let fit_cuts: Vec<Vec<usize>> = fit
        .probs
        .segmentations
        .iter()
        .map(|s| s.cuts.clone())
        .collect();
    // Predicting the training data reproduces the fit.
    for (i, (t, c)) in train.iter().zip(&train_cuts).enumerate() {
        let (_, segmented) = library.predict(t, i, Some(c)).unwrap();
        let trained = &fit.probs.segmentations[i];
        assert_eq!(segmented.segmentation.cuts, trained.cuts);
        assert_eq!(segmented.segmentation.segments, trained.segments);
    }
    // The library's labels matched to the true ones on the training data.
    let (mut truth, mut found) = (Vec::new(), Vec::new());
    for (demo, s) in task.demonstrations[..half]
        .iter()
        .zip(&fit.probs.segmentations)
    {
        truth.extend(demo.sample_labels().unwrap());
        found.extend(row_labels(&s.segments, demo.trajectory.len()));
    }
    let matching = label_matching(&truth, &found).unwrap();
    let to_truth = |k: usize| matching.iter().find(|(e, _)| *e == k).map(|(_, t)| *t);
    let mut predicted = Vec::new();
    let mut delays = Vec::new();
    for (i, (t, c)) in test.iter().zip(&test_cuts).enumerate() {
        let (_, segmented) = library.predict(t, i, Some(c)).unwrap();
        predicted.push(segmented.segmentation.cuts);
        let (_, online) = library.recognize_trajectory(t, i, Some(c)).unwrap();
        let running = online.most_probable();
        let demo = &task.demonstrations[half + i];
        let labels = demo.sample_labels().unwrap();
        let bounds = demo.true_segments().unwrap();
        for segment in &bounds[1..] {
            let label = labels[segment.start];
            delays.push(
                segment
                    .clone()
                    .position(|row| to_truth(running[row]) == Some(label)),
            );
        }
    }
    (
        f1(task, 0..half, &fit_cuts),
        f1(task, half..count, &predicted),
        delays,
    )
}

/// Prints the figures; asserts the held-out F1 and, with `share`, the share of boundaries
/// recognised within 10 samples.
fn report(task: &Task, heuristic: Option<&str>, share_at_least: f64) {
    let (fit, held, delays) = held_out(task, heuristic);
    let within = delays.iter().filter(|d| d.is_some_and(|d| d <= 10)).count();
    let mut known: Vec<usize> = delays.iter().flatten().copied().collect();
    known.sort_unstable();
    let median = known.get(known.len() / 2).copied().unwrap_or(usize::MAX);
    let share = within as f64 / delays.len() as f64;
    eprintln!(
        "{}: boundary F1 fit {fit:.3}, held-out {held:.3}; recognised within 10 samples after {within} of {} true boundaries ({:.0} %), median delay {median}, max {:?}, never {}",
        task.name,
        delays.len(),
        100.0 * share,
        known.last(),
        delays.iter().filter(|d| d.is_none()).count()
    );
    assert!(
        held >= fit - 0.05,
        "{}: F1 {held} held out, {fit} fit",
        task.name
    );
    assert!(share >= share_at_least, "{}: {share}", task.name);
}

#[test]
fn ordered_phases_held_out() {
    report(&datasets::ordered_phases(4), None, 0.9);
}

/// A measurement (4 minutes in a debug build): swings start slowly out of a wait, and
/// forehand and backhand differ little in their first samples, so recognition takes longer
/// there (`docs/applying.md`). `cargo test -p probs-tests --test applying -- --ignored`.
#[test]
#[ignore = "a measurement; minutes in a debug build"]
fn swings_with_waits_held_out() {
    report(&datasets::swings_with_waits(4), None, 0.0);
}

/// The paper-like built-in tasks (their REPORT heuristics, true cuts added): a measurement.
/// `cargo test --release -p probs-tests --test applying -- --ignored --nocapture paper_like`.
#[test]
#[ignore = "a measurement; minutes in a debug build"]
fn paper_like_tasks_held_out() {
    report(&datasets::writing(1), Some("curvature"), 0.0);
    report(&datasets::chair_assembly(1), Some("velocity-extrema"), 0.0);
    report(&datasets::table_tennis_swings(1), Some("low-velocity"), 0.0);
}
