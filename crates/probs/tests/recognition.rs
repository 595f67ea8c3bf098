//! Using a semi-Markov library on trajectories: `Library::segment` reproduces training's
//! labelled segmentation and `log Z` on the training demonstrations (from the file, through
//! the library's own preprocessing and scorer), and `Library::recognize`'s filtered label
//! probabilities agree with the offline posterior at the last cut point; for both likelihoods
//! a semi-Markov library is learned with.

mod common;

use probseg::{Library, Likelihood, Params, SegmentModel};

/// The likelihoods a semi-Markov library can be learned with.
fn likelihoods() -> [Params; 2] {
    [
        Params::default(),
        Params::default().likelihood(Likelihood::FineShape),
    ]
}

#[test]
fn a_library_segments_its_training_data_as_training_did() {
    for params in likelihoods() {
        segments_its_training_data_as_training_did(params);
    }
}

fn segments_its_training_data_as_training_did(params: Params) {
    let task = common::synthetic(10, 5, 4);
    let cuts = task.cuts();
    let fit = params.fit(&task.trajectories, &cuts).unwrap();
    let library =
        Library::from_json(fit.probs.library.to_json().as_bytes(), "x.json".as_ref()).unwrap();
    for ((trajectory, cut), trained) in task
        .trajectories
        .iter()
        .zip(&cuts)
        .zip(&fit.probs.segmentations)
    {
        let found = library.segment(trajectory.data.as_ref(), cut).unwrap();
        assert_eq!(found.segmentation.cuts, trained.cuts, "{}", trajectory.name);
        assert_eq!(found.segmentation.segments, trained.segments);
        // The filter at the last cut point is the offline posterior of the last label.
        let online = library.recognize(trajectory.data.as_ref(), cut).unwrap();
        let labels = library.len();
        let last = found.graph.point_count() - 1;
        let offline = &found.posterior.end_marginals[last * labels..(last + 1) * labels];
        for (a, b) in online.final_label_at(last).iter().zip(offline) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        // Every filtered row is a distribution over the primitives.
        for j in 1..=last {
            let sum: f64 = online.boundary_label_at(j).iter().sum();
            assert!(
                (sum - 1.0).abs() < 1e-9 || sum == 0.0,
                "cut point {j}: {sum}"
            );
        }
        // Online uses only the past: the same trajectory cut short at a candidate gives the
        // same filtered rows up to it.
        let j = cut.interior().len() / 2 + 1;
        let end = cut.point(j);
        let prefix_data = trajectory.data.subrows(0, end + 1).to_owned();
        let prefix_cuts =
            segment_graph::Cuts::new(end + 1, cut.interior()[..j - 1].to_vec()).unwrap();
        let prefix = library
            .recognize(prefix_data.as_ref(), &prefix_cuts)
            .unwrap();
        for i in 1..j {
            for (a, b) in prefix
                .boundary_label_at(i)
                .iter()
                .zip(online.boundary_label_at(i))
            {
                assert!((a - b).abs() < 1e-9, "cut point {i}: {a} vs {b}");
            }
        }
    }
}

#[test]
fn a_paper_library_is_refused_by_name() {
    let task = common::synthetic(6, 3, 2);
    let cuts = task.cuts();
    let fit = Params::default()
        .model(SegmentModel::Paper)
        .fit(&task.trajectories, &cuts)
        .unwrap();
    let error = fit
        .probs
        .library
        .segment(task.trajectories[0].data.as_ref(), &cuts[0])
        .unwrap_err();
    assert!(error.to_string().contains("semi-markov"), "{error}");
    // Cuts of another trajectory's length are refused with both lengths.
    let wrong = segment_graph::Cuts::new(5, vec![]).unwrap();
    let error = fit
        .probs
        .library
        .recognize(task.trajectories[0].data.as_ref(), &wrong)
        .unwrap_err();
    let rows = task.trajectories[0].len();
    assert!(
        error.to_string().contains("5 rows") && error.to_string().contains(&rows.to_string()),
        "{error}"
    );
}

#[test]
fn recognition_per_sample_is_online_and_ends_at_the_offline_posterior() {
    for params in likelihoods() {
        recognition_per_sample_ends_at_the_offline_posterior(params);
    }
}

fn recognition_per_sample_ends_at_the_offline_posterior(params: Params) {
    let task = common::synthetic(10, 5, 4);
    let cuts = task.cuts();
    let fit = params.fit(&task.trajectories, &cuts).unwrap();
    let library = &fit.probs.library;
    for (trajectory, cut) in task.trajectories.iter().zip(&cuts).take(3) {
        let online = library
            .recognize_samples(trajectory.data.as_ref(), cut)
            .unwrap();
        let rows = trajectory.len();
        assert_eq!(online.len(), rows);
        // Every row is a distribution over the primitives.
        for t in 0..rows {
            let sum: f64 = online.at(t).iter().sum();
            assert!((sum - 1.0).abs() < 1e-9, "row {t}: {sum}");
        }
        // The last sample: the offline posterior of the last segment's label.
        let offline = library.segment(trajectory.data.as_ref(), cut).unwrap();
        let labels = library.len();
        let last = offline.graph.point_count() - 1;
        let marginal = &offline.posterior.end_marginals[last * labels..(last + 1) * labels];
        for (a, b) in online.at(rows - 1).iter().zip(marginal) {
            assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        }
        // No look-ahead: the stream cut short 15 samples after a candidate gives the same
        // rows up to its own last one (which knows the stream ended).
        let j = cut.interior().len() / 2;
        let end = cut.interior()[j] + 15;
        let prefix_cuts = segment_graph::Cuts::new(end + 1, cut.interior()[..=j].to_vec()).unwrap();
        let prefix_data = trajectory.data.subrows(0, end + 1).to_owned();
        let prefix = library
            .recognize_samples(prefix_data.as_ref(), &prefix_cuts)
            .unwrap();
        for t in 0..end {
            for (a, b) in prefix.at(t).iter().zip(online.at(t)) {
                assert!((a - b).abs() < 1e-9, "row {t}: {a} vs {b}");
            }
        }
        // After the first true boundary's first 10 samples the running primitive is the
        // one the offline segmentation gives there.
        let boundary = task.true_cuts[0][0];
        let running = online.most_probable();
        let offline_label = offline
            .segmentation
            .segments
            .iter()
            .find(|s| s.start <= boundary + 10 && boundary + 10 <= s.end)
            .unwrap()
            .primitive;
        assert_eq!(running[boundary + 10], offline_label);
    }
}

#[test]
fn predict_prepares_and_cuts_a_demonstration_as_the_library_says() {
    let task = common::synthetic(10, 5, 4);
    let cuts = task.cuts();
    let fit = Params::default().fit(&task.trajectories, &cuts).unwrap();
    let mut library = fit.probs.library.clone();
    // Cuts were given: predicting needs them.
    let error = library.predict(&task.trajectories[0], 0, None).unwrap_err();
    assert!(error.to_string().contains("no heuristic"), "{error}");
    let (_, found) = library
        .predict(&task.trajectories[0], 0, Some(&cuts[0]))
        .unwrap();
    let same = |a: &probseg::TrajectorySegmentation, b: &probseg::TrajectorySegmentation| {
        assert_eq!((&a.cuts, &a.segments), (&b.cuts, &b.segments));
        assert!((a.log_likelihood - b.log_likelihood).abs() < 1e-9 * b.log_likelihood.abs());
    };
    same(&found.segmentation, &fit.probs.segmentations[0]);
    // Columns are selected by name, in the library's order.
    let mut swapped = task.trajectories[0].clone();
    let names = library.columns.clone();
    swapped.columns = vec![names[1].clone(), names[0].clone()];
    swapped.data = faer::Mat::from_fn(swapped.len(), 2, |t, d| {
        task.trajectories[0].data[(t, 1 - d)]
    });
    let (_, again) = library.predict(&swapped, 0, Some(&cuts[0])).unwrap();
    same(&again.segmentation, &fit.probs.segmentations[0]);
    let mut other = task.trajectories[0].clone();
    other.columns = vec!["a".into(), "b".into()];
    let error = library.predict(&other, 3, Some(&cuts[0])).unwrap_err();
    assert!(
        error.to_string().contains("trajectory 3")
            && error.to_string().contains(&format!("`{}`", names[0])),
        "{error}"
    );
    // A stored heuristic cuts it; an invalid one is refused when the library is loaded.
    library.application.heuristics = vec!["velocity-extrema".into()];
    let (candidates, _) = library.predict(&task.trajectories[0], 0, None).unwrap();
    assert!(candidates.count() > 0);
    library.application.heuristics = vec!["no-such-heuristic".into()];
    let error = Library::from_json(library.to_json().as_bytes(), "x.json".as_ref()).unwrap_err();
    assert!(error.to_string().contains("no-such-heuristic"), "{error}");
}
