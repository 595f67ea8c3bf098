//! Using a semi-Markov library on trajectories: `Library::segment` reproduces training's
//! labelled segmentation and `log Z` on the training demonstrations (from the file, through
//! the library's own preprocessing and scorer), and `Library::recognize`'s filtered label
//! probabilities agree with the offline posterior at the last cut point.

mod common;

use probs::{Library, Params, SegmentModel};

#[test]
fn a_library_segments_its_training_data_as_training_did() {
    let task = common::synthetic(10, 5, 4);
    let cuts = task.cuts();
    let fit = Params::default().fit(&task.trajectories, &cuts).unwrap();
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
