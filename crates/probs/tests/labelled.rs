//! The labelled start (`Params::fit_from_labelled`), the fine-shape model's cut prior and the
//! search's join move.

mod common;

use probseg::{Error, Event, LibraryMove, Likelihood, Params, SegmentModel};
use std::collections::BTreeMap;

/// One label per true segment of `task`, renamed `0..K` in the order they first appear.
fn compact(labels: &[Vec<usize>]) -> Vec<Vec<usize>> {
    let mut names: Vec<usize> = Vec::new();
    labels
        .iter()
        .map(|labels| {
            labels
                .iter()
                .map(|&l| {
                    names.iter().position(|&n| n == l).unwrap_or_else(|| {
                        names.push(l);
                        names.len() - 1
                    })
                })
                .collect()
        })
        .collect()
}

#[test]
fn a_labelled_start_keeps_the_given_classes() {
    // Without iterations the library is the M-step on the given classes: one primitive per
    // label, every segment scored best by its own class's primitive, for both likelihoods.
    let task = common::synthetic(12, 5, 7);
    let cuts = task.cuts();
    let labels = compact(&task.labels);
    for likelihood in [Likelihood::PerStep, Likelihood::FineShape] {
        let fit = Params::default()
            .likelihood(likelihood)
            .max_iterations(0)
            .fit_from_labelled(&task.trajectories, &cuts, &task.true_cuts, &labels)
            .unwrap();
        assert_eq!(fit.probs.library.len(), 3, "{likelihood:?}");
        let mut primitive_of: BTreeMap<usize, usize> = BTreeMap::new();
        for (segmentation, (truth, labels)) in fit
            .probs
            .segmentations
            .iter()
            .zip(task.true_cuts.iter().zip(&labels))
        {
            assert_eq!(&segmentation.cuts, truth, "{likelihood:?}");
            for (segment, &label) in segmentation.segments.iter().zip(labels) {
                let primitive = *primitive_of.entry(label).or_insert(segment.primitive);
                assert_eq!(
                    segment.primitive, primitive,
                    "{likelihood:?}: label {label}"
                );
            }
        }
        assert_eq!(primitive_of.len(), 3, "{likelihood:?}: {primitive_of:?}");
    }
}

#[test]
fn a_labelled_start_checks_its_labels() {
    let task = common::synthetic(4, 3, 1);
    let cuts = task.cuts();
    let labels = compact(&task.labels);
    let fit = |params: Params, labels: &[Vec<usize>]| {
        params.fit_from_labelled(&task.trajectories, &cuts, &task.true_cuts, labels)
    };
    // A label missing for a segment names the trajectory.
    let mut short = labels.clone();
    short[2].pop();
    match fit(Params::default(), &short) {
        Err(Error::Trajectory { index, message, .. }) => {
            assert_eq!(index, 2);
            assert!(message.contains("labels for the 3 segments"), "{message}");
        }
        other => panic!("expected a trajectory error, got {other:?}"),
    }
    // A label list too few.
    let error = fit(Params::default(), &labels[..3]).unwrap_err();
    assert!(error.to_string().contains("3 label lists for 4"), "{error}");
    // Labels that skip one.
    let mut skipping = labels.clone();
    for labels in &mut skipping {
        for l in labels.iter_mut() {
            *l *= 2;
        }
    }
    let error = fit(Params::default(), &skipping).unwrap_err();
    assert!(error.to_string().contains("label 1 is not used"), "{error}");
    // A label beyond every segment.
    let mut huge = labels.clone();
    huge[0][0] = usize::MAX;
    assert!(matches!(
        fit(Params::default(), &huge),
        Err(Error::Trajectory { index: 0, .. })
    ));
    // The paper model has no labelled start.
    let error = fit(Params::default().model(SegmentModel::Paper), &labels).unwrap_err();
    assert!(error.to_string().contains("semi-Markov"), "{error}");
}

#[test]
fn the_fine_shape_model_has_no_cut_prior() {
    // A fine-shape segment's density is one of its values and the durations model how many
    // segments there are: the cut prior's cost does not enter its objective or its library,
    // while it does enter the per-step model's.
    let task = common::synthetic(8, 5, 4);
    let cuts = task.cuts();
    let labels = compact(&task.labels);
    let objective = |likelihood: Likelihood, p_cut: f64| {
        let fit = Params::default()
            .likelihood(likelihood)
            .p_cut(Some(p_cut))
            .max_iterations(0)
            .fit_from_labelled(&task.trajectories, &cuts, &task.true_cuts, &labels)
            .unwrap();
        let cost = fit.probs.library.semi_markov.as_ref().unwrap().segment_cost;
        assert_eq!(cost, fit.segment_cost);
        (fit.objective, cost, fit.probs.log_likelihood())
    };
    let (fine_a, cost_a, log_p_a) = objective(Likelihood::FineShape, 1e-6);
    let (fine_b, cost_b, log_p_b) = objective(Likelihood::FineShape, 0.3);
    assert_eq!((cost_a, cost_b), (0.0, 0.0));
    assert!(
        (fine_a - fine_b).abs() <= 1e-9 * fine_a.abs(),
        "{fine_a} {fine_b}"
    );
    assert!(
        (log_p_a - log_p_b).abs() <= 1e-9 * log_p_a.abs(),
        "{log_p_a} {log_p_b}"
    );
    let (step_a, cost_a, _) = objective(Likelihood::PerStep, 1e-6);
    let (step_b, cost_b, _) = objective(Likelihood::PerStep, 0.3);
    assert!(cost_a > cost_b && cost_b > 0.0, "{cost_a} {cost_b}");
    // Along the truth (5 segments skipping the 5 false candidates of each demonstration)
    // Eq. 8 gives `5 ln(1 − p) + 5 ln p` per demonstration beyond the constant `p`: the
    // cheaper cut raises the objective by that much (the most probable segmentations are the
    // truth under both).
    let eq8 = |p: f64| 8.0 * (5.0 * (1.0 - p).ln() + 5.0 * p.ln());
    let expected = eq8(0.3) - eq8(1e-6);
    assert!(
        ((step_b - step_a) - expected).abs() < 1e-6 * step_a.abs(),
        "{step_a} {step_b}: {expected}"
    );
}

#[test]
fn the_search_joins_a_phase_cut_in_two() {
    // Start from the truth with every segment of the first class cut at its false candidate,
    // the second halves a class of their own: the search joins them back, to the truth and
    // its three primitives.
    let task = common::synthetic(12, 5, 7);
    let cuts = task.cuts();
    let labels = compact(&task.labels);
    let extra = 3;
    let mut initial = Vec::new();
    let mut split_labels = Vec::new();
    for ((truth, labels), candidates) in task.true_cuts.iter().zip(&labels).zip(&task.candidates) {
        let bounds: Vec<usize> = std::iter::once(0)
            .chain(truth.iter().copied())
            .chain(std::iter::once(usize::MAX))
            .collect();
        let (mut kept, mut named) = (Vec::new(), Vec::new());
        for (i, &label) in labels.iter().enumerate() {
            named.push(label);
            if label == 0 {
                let inside = candidates
                    .iter()
                    .copied()
                    .find(|&c| c > bounds[i] && c < bounds[i + 1])
                    .expect("a false candidate inside every segment");
                kept.push(inside);
                named.push(extra);
            }
            if i < truth.len() {
                kept.push(truth[i]);
            }
        }
        initial.push(kept);
        split_labels.push(named);
    }
    let fit = Params::default()
        .likelihood(Likelihood::FineShape)
        .fit_from_labelled(&task.trajectories, &cuts, &initial, &split_labels)
        .unwrap();
    for (segmentation, truth) in fit.probs.segmentations.iter().zip(&task.true_cuts) {
        assert_eq!(&segmentation.cuts, truth, "history: {:#?}", fit.history);
    }
    assert_eq!(fit.probs.library.len(), 3);
    let joined = fit.history.iter().flat_map(|r| &r.events).any(|e| {
        matches!(
            e,
            Event::LibraryMove {
                action: LibraryMove::Join { .. },
                ..
            }
        )
    });
    assert!(joined, "no join in {:#?}", fit.history);
}

#[test]
fn the_fine_shape_model_does_not_score_segments_too_short_for_their_weights() {
    // Candidates two rows apart around every true cut of a draw: with those, a segment of
    // fewer scored rows than the basis's 8 functions would be one of the model's under the
    // regularised Jacobian; none is.
    let mut task = common::synthetic(8, 3, 5);
    for (candidates, truth) in task.candidates.iter_mut().zip(&task.true_cuts) {
        for &cut in truth {
            candidates.extend([cut - 3, cut + 3]);
        }
        candidates.sort_unstable();
        candidates.dedup();
    }
    let fit = Params::default()
        .likelihood(Likelihood::FineShape)
        .fit(&task.trajectories, &task.cuts())
        .unwrap();
    for (segmentation, truth) in fit.probs.segmentations.iter().zip(&task.true_cuts) {
        for segment in &segmentation.segments {
            assert!(segment.end - segment.start >= 8, "{segmentation:?}");
        }
        assert_eq!(&segmentation.cuts, truth);
    }
    // A trajectory with no such segmentation is refused by name, in training and when the
    // library is applied.
    let mut short = task.trajectories.clone();
    short[3] = probseg::Trajectory::new("tiny", short[3].data.subrows(0, 6).to_owned());
    let mut cuts = task.cuts();
    cuts[3] = segment_graph::Cuts::new(6, vec![]).unwrap();
    match Params::default()
        .likelihood(Likelihood::FineShape)
        .fit(&short, &cuts)
    {
        Err(Error::Trajectory {
            index,
            name,
            message,
        }) => {
            assert_eq!((index, name.as_str()), (3, "tiny"));
            assert!(
                message.contains("fine-shape likelihood scores none"),
                "{message}"
            );
        }
        other => panic!("expected a trajectory error, got {other:?}"),
    }
    let applied = fit
        .probs
        .library
        .segment(short[3].data.as_ref(), &cuts[3])
        .unwrap_err();
    assert!(matches!(applied, Error::Graph { .. }), "{applied}");
}
