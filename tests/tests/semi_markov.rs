//! The semi-Markov model (the default) on the generators with exact answers: the true
//! segmentation, the true number of primitives and consistent labels; its history (EM at a
//! fixed size never lowers `log p`; every accepted change of size raised the objective); its
//! library's durations; and independence of the thread count.

use datasets::Task;
use eval::metrics::normalized_mutual_information;
use probs::{Event, Fit, Params, SegmentModel};
use segment_graph::Cuts;

/// The task's trajectories with the generator's own candidate cuts.
fn prepared(task: &Task) -> (Vec<probs::Trajectory>, Vec<Cuts>) {
    let trajectories = task.trajectories();
    let cuts = task
        .demonstrations
        .iter()
        .map(|d| {
            Cuts::new(
                d.trajectory.len(),
                d.candidate_cuts
                    .clone()
                    .expect("the generator gives candidates"),
            )
            .unwrap()
        })
        .collect();
    (trajectories, cuts)
}

/// Per-sample labels of a fit's most probable segmentations and of the truth, pooled.
fn labels(task: &Task, fit: &Fit) -> (Vec<usize>, Vec<usize>) {
    let (mut truth, mut found) = (Vec::new(), Vec::new());
    for (demo, segmentation) in task.demonstrations.iter().zip(&fit.probs.segmentations) {
        truth.extend(demo.sample_labels().unwrap());
        let rows = demo.trajectory.len();
        let mut row_labels = vec![0; rows];
        for segment in &segmentation.segments {
            for label in &mut row_labels[segment.start..=segment.end] {
                *label = segment.primitive;
            }
        }
        found.extend(row_labels);
    }
    (truth, found)
}

/// The defaults recover the truth exactly: every cut, the number of primitives and labels
/// that agree with the truth's (NMI 1).
fn assert_exact(task: &Task) -> Fit {
    let (trajectories, cuts) = prepared(task);
    let fit = Params::default().fit(&trajectories, &cuts).unwrap();
    for (demo, segmentation) in task.demonstrations.iter().zip(&fit.probs.segmentations) {
        assert_eq!(
            Some(&segmentation.cuts),
            demo.true_cuts.as_ref(),
            "{}: {}",
            task.name,
            demo.trajectory.name
        );
    }
    assert_eq!(
        fit.probs.library.len(),
        task.label_names.len(),
        "{}: {:#?}",
        task.name,
        fit.history
    );
    let (truth, found) = labels(task, &fit);
    let nmi = normalized_mutual_information(&truth, &found).unwrap();
    assert!(nmi > 1.0 - 1e-9, "{}: NMI {nmi}", task.name);
    fit
}

#[test]
fn phases_in_a_fixed_order_are_found_exactly() {
    let task = datasets::ordered_phases(1);
    let fit = assert_exact(&task);
    // The library's durations are the phases': each primitive's median within 10 % of the
    // mean true length of the segments it labels.
    let library = &fit.probs.library;
    let model = library.semi_markov.as_ref().expect("a semi-Markov library");
    for (k, duration) in model.durations.iter().enumerate() {
        let lengths: Vec<f64> = fit
            .probs
            .segmentations
            .iter()
            .flat_map(|s| s.segments.iter())
            .filter(|s| s.primitive == k)
            .map(|s| (s.end - s.start) as f64)
            .collect();
        let mean = lengths.iter().sum::<f64>() / lengths.len() as f64;
        let median = duration.log_mean.exp();
        assert!(
            (median - mean).abs() < 0.1 * mean,
            "primitive {k}: median {median}, mean {mean}"
        );
    }
    // The order is learned: every phase is followed by the next with probability > 0.8.
    let k = library.len();
    let order: Vec<usize> = fit.probs.segmentations[0]
        .segments
        .iter()
        .map(|s| s.primitive)
        .collect();
    for pair in order.windows(2) {
        let p = model.transitions[pair[0] * (k + 1) + pair[1]];
        assert!(p > 0.8, "{pair:?}: {p}");
    }
}

#[test]
fn swings_between_waits_are_found_exactly() {
    assert_exact(&datasets::swings_with_waits(1));
}

#[test]
fn fixed_size_em_never_lowers_the_objective_and_size_changes_pay() {
    let task = datasets::ordered_phases(2);
    let (trajectories, cuts) = prepared(&task);
    let fit = Params::default().fit(&trajectories, &cuts).unwrap();
    let start = fit
        .history
        .iter()
        .position(|it| {
            it.note
                .as_deref()
                .is_some_and(|n| n.starts_with("start: semi-Markov"))
        })
        .expect("the semi-Markov stage is in the history");
    let mut moves = 0;
    for pair in fit.history[start..].windows(2) {
        let moved = pair[1].events.iter().find_map(|e| match e {
            Event::LibraryMove { gain, from, to, .. } => Some((*gain, *from, *to)),
            _ => None,
        });
        if let Some((gain, from, to)) = moved {
            moves += 1;
            assert!(gain > 0.0, "{:#?}", pair[1]);
            assert_eq!((from, to), (pair[0].primitives, pair[1].primitives));
            continue;
        }
        let stopped = pair[1]
            .events
            .iter()
            .any(|e| matches!(e, Event::Stopped { .. }));
        if pair[0].primitives == pair[1].primitives && !stopped {
            let (a, b) = (pair[0].log_likelihood, pair[1].log_likelihood);
            assert!(
                b >= a - 1e-9 * a.abs().max(1.0),
                "{a} -> {b}: {:#?}",
                pair[1]
            );
        }
    }
    assert!(moves > 0, "the search moved: {:#?}", fit.history);
}

#[test]
fn results_do_not_depend_on_threads_and_the_paper_model_stays_available() {
    let task = datasets::ordered_phases(3);
    let (trajectories, cuts) = prepared(&task);
    let one = Params::default()
        .threads(Some(1))
        .fit(&trajectories, &cuts)
        .unwrap();
    let two = Params::default()
        .threads(Some(2))
        .fit(&trajectories, &cuts)
        .unwrap();
    assert_eq!(one.probs.segmentations, two.probs.segmentations);
    assert_eq!(one.probs.library.semi_markov, two.probs.library.semi_markov);
    let paper = Params::default()
        .model(SegmentModel::Paper)
        .fit(&trajectories, &cuts)
        .unwrap();
    assert!(paper.probs.library.semi_markov.is_none());
    assert!(one.probs.library.semi_markov.is_some());
    // The fine-shape likelihood (whose M-step fits the primitives in parallel) alike, to the
    // bit.
    let fine = |threads| {
        Params::default()
            .likelihood(probs::Likelihood::FineShape)
            .threads(Some(threads))
            .fit(&trajectories, &cuts)
            .unwrap()
    };
    let (one, two) = (fine(1), fine(2));
    assert_eq!(one.probs.segmentations, two.probs.segmentations);
    assert_eq!(one.objective.to_bits(), two.objective.to_bits());
    assert_eq!(one.probs.library.scorer, two.probs.library.scorer);
}
